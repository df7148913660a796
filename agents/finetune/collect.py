"""Collecting the training episodes of ``gameplay train finetune``: in this process, or on Ray rollout workers.

An update's batch of episodes, each ``(game index, env seed, sample seed)``, is cut into
``rollout_workers`` contiguous chunks (:func:`chunks`; 0 workers: the batch is one chunk).
:class:`LocalCollector` plays the chunks one after another with the trainer's own :class:`Player`;
:class:`RayCollector` plays each chunk on a :class:`RolloutWorker` actor, which holds its own partners,
games and copy of the navigator and heads (built from the checkpoint the trainer loaded) and is sent the
trainable weights (:meth:`Player.weights`: the decoder side of the navigator, the heads, co-trained
partners) before each collection. Each episode samples from its own generator, seeded with its sample
seed (:mod:`agents.finetune.rollout`), so the same chunks give the same episodes bit for bit in either
backend. Both return :class:`~agents.finetune.rollout.Played` records, all that the losses and the
logged metrics read, so the trainer's code after collection is the same.

Ray collection needs ``keep="inputs"`` (PPO): A2C backpropagates through each episode, whose autograd
graph cannot leave the process that played it. Co-trained partners work with either backend: their
REINFORCE step re-scores the kept utterances in the trainer (:func:`~agents.finetune.partners.utterance_logps`).
Ray is used as the tournament's backend uses it (:mod:`gameplay.tournament.runner`): no dashboard, no
worker logs on the driver, a local instance with one CPU per worker unless ``ray_address`` names a
cluster (or one is already running), shut down only if started here.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import torch

from agents.finetune.builders import (
    _learners,
    _make_games,
    blind_partners,
    load_heads,
    make_partners,
    reward_terms,
)
from agents.finetune.config import GameplayTrainConfig
from agents.finetune.partners import LearnablePartner
from agents.finetune.rollout import GameplayHeads, Played, RewardTerms, play_batch
from agents.visitron.model import VisitronNavigator
from gameplay.tournament.runner import start_ray
from scenarios.errors import ScenarioError

__all__ = [
    "Episode",
    "chunks",
    "Player",
    "WorkerSpec",
    "RolloutWorker",
    "LocalCollector",
    "RayCollector",
    "import_ray",
]

#: A training episode: (game index, env seed, sample seed of its own generator).
Episode = tuple[int, int, int]


def chunks(episodes: Sequence[Episode], n: int) -> list[list[Episode]]:
    """``episodes`` cut into ``n`` contiguous chunks, the first ``len % n`` one longer (some may be empty)."""
    q, r = divmod(len(episodes), n)
    out, start = [], 0
    for i in range(n):
        end = start + q + (i < r)
        out.append(list(episodes[start:end]))
        start = end
    return out


@dataclass
class Player:
    """What plays training episodes: the navigator and heads, the partners (with the co-trained
    ``learners`` among them), the training games and the play settings."""

    model: VisitronNavigator
    tok: Any
    heads: GameplayHeads
    partners: dict[str, Any]
    learners: dict[str, LearnablePartner]
    train_set: tuple[Any, Any, Any]
    learn_asking: bool
    keep: str
    terms: RewardTerms

    def play(self, episodes: Sequence[Episode]) -> list[Played]:
        """Play ``episodes`` in lockstep, each sampling from a generator seeded with its sample seed."""
        rngs = [torch.Generator().manual_seed(int(s)) for _, _, s in episodes]
        pairs = [(int(g), int(seed)) for g, seed, _ in episodes]
        slots = play_batch(
            self.model, self.tok, self.heads, self.partners, *self.train_set, pairs, rngs,
            self.learn_asking, self.keep, self.terms,
        )  # fmt: skip
        return [Played.of(s) for s in slots]

    def weights(self) -> dict[str, dict[str, torch.Tensor]]:
        """The weights that training changes: the navigator's trainable parameters, the heads, and each
        co-trained partner's model (by role)."""
        trainable = {n for n, p in self.model.named_parameters() if p.requires_grad}
        nav = {k: v for k, v in self.model.state_dict().items() if k in trainable}
        out = {"navigator": nav, "heads": self.heads.state_dict()}
        out.update({role: p.model.state_dict() for role, p in self.learners.items()})
        return out

    def load(self, weights: dict[str, dict[str, torch.Tensor]]) -> None:
        """Take the weights of :meth:`weights` (the navigator's others stay as loaded)."""
        unexpected = self.model.load_state_dict(weights["navigator"], strict=False).unexpected_keys
        if unexpected:
            raise ValueError(f"navigator weights with unknown keys: {unexpected[:3]}")
        self.heads.load_state_dict(weights["heads"])
        for role, p in self.learners.items():
            p.model.load_state_dict(weights[role])


@dataclass(frozen=True)
class WorkerSpec:
    """How a rollout worker builds its :class:`Player` as the trainer built its own."""

    cfg: GameplayTrainConfig
    navigator: str  # the checkpoint the trainer loaded (the frozen encoder side comes from here)
    guide: str
    questioner: str
    data_dir: str | None
    keep: str
    cwd: str  # the trainer's working directory, so relative specs resolve as there


def build_player(spec: WorkerSpec) -> Player:
    """A fresh :class:`Player` of ``spec``: the navigator and heads of its checkpoint, the partners by
    name (co-trained ones wrapped to sample), the training games."""
    from agents.text import load_tokenizer

    cfg = spec.cfg
    model = VisitronNavigator.from_pretrained(spec.navigator)
    tok = load_tokenizer(spec.navigator)
    heads = load_heads(spec.navigator, model.config.decoder_hidden, cfg.ask_timing, cfg.ask_uncertainty)
    partners = make_partners(spec.guide, spec.questioner)
    names = {"guide": spec.guide, "questioner": spec.questioner}
    learners = _learners(cfg, partners, names, torch.Generator())  # they sample with per-episode rngs
    blind_partners(cfg, partners)
    train_set = _make_games(cfg.train_games, spec.data_dir, cfg)
    return Player(
        model, tok, heads, partners, learners, train_set, cfg.learn_asking, spec.keep, reward_terms(cfg)
    )


class RolloutWorker:
    """A rollout worker (a Ray actor): its own :class:`Player`, playing chunks under the weights sent."""

    def __init__(self, spec: WorkerSpec):
        if os.path.isdir(spec.cwd):
            os.chdir(spec.cwd)
        torch.set_num_threads(max(1, spec.cfg.threads))  # as the trainer: the same float kernels
        self.player = build_player(spec)

    def play(self, weights: dict[str, dict[str, torch.Tensor]], episodes: Sequence[Episode]) -> list[Played]:
        """Load ``weights``, then play ``episodes``."""
        self.player.load(weights)
        return self.player.play(episodes)


class LocalCollector:
    """Collection in this process: the chunks one after another (0 workers: the batch in one)."""

    def __init__(self, workers: int = 0):
        self.workers = max(1, int(workers))

    def collect(self, player: Player, episodes: Sequence[Episode]) -> list[Played]:
        """The played episodes, in input order."""
        return [p for c in chunks(episodes, self.workers) if c for p in player.play(c)]

    def close(self) -> None:
        """Nothing to release."""


def import_ray() -> Any:
    """The ``ray`` module, or a one-line ScenarioError saying how to get it."""
    try:
        import ray
    except ImportError as exc:
        raise ScenarioError(
            f"rollout_backend: ray needs ray ({exc}): pip install 'cvdn-gameplay[ray]' (or pip install ray), "
            "or use rollout_backend: local"
        ) from None
    return ray


class RayCollector:
    """Collection on ``workers`` Ray actors, one chunk each (module docstring)."""

    def __init__(self, spec: WorkerSpec, workers: int, address: str = ""):
        ray = self._ray = import_ray()
        self._started = start_ray(ray, workers, address)
        actor = ray.remote(num_cpus=1)(RolloutWorker)
        self.actors = [actor.remote(spec) for _ in range(workers)]

    def collect(self, player: Player, episodes: Sequence[Episode]) -> list[Played]:
        """Send ``player``'s current weights to every actor, play a chunk on each; in input order."""
        ray = self._ray
        ref = ray.put(player.weights())
        parts = zip(self.actors, chunks(episodes, len(self.actors)))
        futures = [a.play.remote(ref, c) for a, c in parts if c]
        return [p for part in ray.get(futures) for p in part]

    def close(self) -> None:
        """Stop the actors, and Ray itself if it was started here."""
        for a in self.actors:
            self._ray.kill(a)
        self.actors = []
        if self._started:
            self._ray.shutdown()
