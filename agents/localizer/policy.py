"""The learned localizer as a policy (``--localizer learned:DIR``), and the DAgger localizer that
collects its training steps inside game-play.

:class:`LearnedLocalizer` plays a blind guide's ``locate`` phase: at each question it builds the
:class:`~agents.localizer.features.Step` of every episode that locates this round (from the episode's
:class:`~agents.localizer.features.Track`), scores all their viewpoints in one batched forward pass,
keeps the softmax as the episode's belief (the next question's prior starts from it, as the filter's
does) and answers with the most likely viewpoint. After each answer it keeps the path the answer gave
(``observe_answers``, called by :class:`agents.scripted.localizer.BlindGuide`).

:class:`DaggerLocalizer` (training) runs the learner and a driver (the Bayesian filter) side by side on
the same questions: the learner's steps are recorded with the true viewpoint (the guide's privileged
``infos["viewpoint"]``) as label, and each answer is located by the driver with probability ``beta``,
else by the learner, so the steps come from the states the learner itself leads the game to (DAgger,
Ross et al. 2011).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.localizer.features import HouseArrays, Step, Track, collate, house_arrays, make_step
from agents.localizer.model import LocalizerModel
from agents.scripted.common import SlotPolicy, make_rng
from agents.scripted.localizer import House
from gameplay.policy import reset_pairs, slot_ids
from scenarios.errors import ScenarioError

__all__ = ["LearnedLocalizer", "DaggerLocalizer", "load_localizer"]


def load_localizer(path: str | Path) -> LocalizerModel:
    """The model of a localizer checkpoint folder, or of a ``gameplay train localizer`` run folder
    (its ``best/``, else ``last/``)."""
    from agents.checkpoints import resolve_checkpoint

    return LocalizerModel.from_pretrained(resolve_checkpoint(path, "localizer"))


class LearnedLocalizer(SlotPolicy):
    """``learned:DIR``: the viewpoint the learned model finds most likely (see the module docstring).

    Args:
        checkpoint: a localizer checkpoint or training run folder (or pass ``model``).
        model: a :class:`LocalizerModel` (training shares the one it trains).
    """

    def __init__(self, checkpoint: str | Path | None = None, model: LocalizerModel | None = None):
        super().__init__(0)
        if model is None:
            if not checkpoint:
                raise ScenarioError("learned localizer: give a checkpoint (learned:DIR)")
            model = load_localizer(checkpoint)
        self.model = model
        self.last_steps: list[Step] = []

    def new_state(self, seed: int) -> Track:
        """A new episode's state: no belief yet (the first question starts it on the start viewpoint)."""
        return Track()

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        """The most likely viewpoint of each locating episode (its belief is kept for the next one)."""
        slots = self.slots_of(observations, slots)
        if not observations:
            return []
        for o in observations:
            House.of(o)  # a LocalizerError for an observation that is not a blind guide's
        houses = [house_arrays(str(o["house"])) for o in observations]
        tracks = [self.slot_state(s) for s in slots]
        steps = [make_step(o, t, self.model.config.follow) for o, t in zip(observations, tracks)]
        posts = self.posteriors(steps, {h.key: h for h in houses})
        for t, p in zip(tracks, posts):
            t.belief = p
        self.last_steps = steps
        return [h.house.ids[int(np.argmax(p))] for h, p in zip(houses, posts)]

    @torch.no_grad()
    def posteriors(self, steps: Sequence[Step], arrays: Mapping[str, HouseArrays]) -> list[np.ndarray]:
        """The model's belief (softmax over each house's viewpoints) at each step, one forward pass."""
        c = self.model.config
        batch, _ = collate(steps, arrays, c.tag_buckets)
        was = self.model.training
        self.model.eval()
        logits = self.model(batch)["logits"].double()
        self.model.train(was)
        probs = torch.softmax(logits, dim=-1).numpy()
        return [probs[i, : arrays[s.key].n] / probs[i, : arrays[s.key].n].sum() for i, s in enumerate(steps)]

    def observe_answers(
        self, observations: Sequence[Mapping[str, Any]], answers: Sequence[str], slots: Sequence[int]
    ) -> None:
        """Keep the path each answer gave (the look-ahead from the belief, ``obs["path"]``)."""
        for o, s in zip(observations, slots):
            _keep_path(o, self.slot_state(s))


def _keep_path(obs: Mapping[str, Any], track: Track) -> None:
    """Keep in ``track`` the path an answer gave: its believed viewpoint, then the look-ahead's steps."""
    house = House.of(obs)
    start = house.index.get(str(obs.get("belief", "")))
    if start is None:
        return
    path = json.loads(obs["path"]) if isinstance(obs.get("path"), str) else {}
    steps = [house.index.get(str(step.get("viewpoint"))) for step in path.get("steps", [])]
    track.path = [start, *[i for i in steps if i is not None]]


class DaggerLocalizer:
    """The learner and a driver localizing side by side; records the learner's labelled steps.

    Args:
        learner: the :class:`LearnedLocalizer` being trained.
        driver: the localizer that answers with probability ``beta`` (the Bayesian filter).
        beta: the driver's share of the answers (set it per round).
        seed: mixes the per-episode draws of who answers.
    """

    def __init__(self, learner: LearnedLocalizer, driver: Any, beta: float = 1.0, seed: int = 0):
        self.learner, self.driver = learner, driver
        self.beta, self.seed = float(beta), int(seed)
        self._rngs: dict[int, np.random.Generator] = {}
        self.steps: list[Step] = []
        self.texts: dict[str, str] = {}  # house key -> text, of the houses of the steps
        self.learner_answers = 0

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Start episodes (each with its own draws of who locates) in the learner and the driver."""
        fresh, pairs = reset_pairs(seeds, slots)
        if fresh:
            self._rngs = {}
        for s, seed in pairs:
            self._rngs[s] = make_rng(seed, self.seed, salt=31)
        self.learner.reset(seeds, slots)
        self.driver.reset(seeds, slots)

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        """Both locate; the learner's steps are recorded with their labels; one of them answers."""
        sl = slot_ids(observations, slots)
        if infos is None or any("viewpoint" not in (i or {}) for i in infos):
            raise ScenarioError(
                "DaggerLocalizer: the guide's infos have no 'viewpoint' (play guide_blind games)"
            )
        for o in observations:
            text = str(o["house"])
            self.texts.setdefault(house_arrays(text).key, text)
        learned = self.learner.act(observations, infos, sl)
        driven = self.driver.act(observations, infos, sl)
        out = []
        for o, info, s, step, a, b in zip(observations, infos, sl, self.learner.last_steps, learned, driven):
            label = House.of(o).index[str(info["viewpoint"])]
            self.steps.append(_labelled(step, label))
            use_learner = self._rngs.setdefault(s, make_rng(0, self.seed, salt=31)).random() >= self.beta
            self.learner_answers += int(use_learner)
            out.append(a if use_learner else b)
        return out

    def observe_answers(
        self, observations: Sequence[Mapping[str, Any]], answers: Sequence[str], slots: Sequence[int]
    ) -> None:
        """Both keep the path each answer gave."""
        self.learner.observe_answers(observations, answers, slots)
        self.driver.observe_answers(observations, answers, slots)

    def take(self) -> list[Step]:
        """The steps recorded so far (cleared)."""
        out, self.steps = self.steps, []
        return out


def _labelled(step: Step, label: int) -> Step:
    """``step`` with the true viewpoint's index as its label."""
    return dataclasses.replace(step, label=int(label))
