"""Ask labels computed on the navigator's own game-play (DAgger for the asking head).

Two kinds, both from general game-play through :class:`gameplay.play.BatchRunner` with the frozen
navigator, the template questioner and guide:

* **teacher rules** (VNLA, Nguyen et al. 2019; HANNA, Nguyen & Daume 2019), each switchable
  (:class:`TeacherRules`); the label is 1 when any enabled rule fires at a step where the navigator may
  ask:

  - *wrong*: its argmax move differs from the oracle's (the next step of the shortest path);
  - *regress k*: it is farther from the goal than k navigation steps ago;
  - *revisit*: it stands on a node it stood on at an earlier step;
  - *entropy h*: the entropy of its move distribution is above h nats.

  The dialog of a rollout is driven by a named asking policy, or by the rules themselves (driver
  ``teacher``: ask exactly when the label says so), as VNLA trains its asker.
* **counterfactual value**: states are sampled from rollouts under a driver; from each, the game is
  played on twice with the same seed, once with an exchange at that step and once without, and then
  with the ``after`` policy (``never`` by default: the value of this one question). The value of asking
  is GP(ask) - GP(no ask), and the label is value > ``margin``. The navigator is greedy, so the two
  branches share every step before the fork.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from agents.asking.head import HeadInputs, attended_states
from agents.asking.policies import entropy

__all__ = [
    "TeacherRules",
    "RuleRecorder",
    "rule_rollouts",
    "asking_runner",
    "play_forks",
    "counterfactual_rollouts",
    "LabelledSteps",
]


@dataclass(frozen=True)
class TeacherRules:
    """Which teacher rules make an ask label (any that fires); 0 / False switches a rule off."""

    wrong: bool = True
    regress_k: int = 0
    revisit: bool = False
    entropy: float = 0.0

    def names(self) -> list[str]:
        """The enabled rules, as ``wrong``, ``regress:K``, ``revisit``, ``entropy:H``."""
        out = ["wrong"] if self.wrong else []
        out += [f"regress:{self.regress_k}"] if self.regress_k > 0 else []
        out += ["revisit"] if self.revisit else []
        out += [f"entropy:{self.entropy:g}"] if self.entropy > 0 else []
        return out


@dataclass
class LabelledSteps:
    """Decision steps: the frozen navigator's attended state (N, D), the ask label (N,), where each came
    from, and (counterfactual labels) the value of asking in metres of GP (N,) (NaN where none)."""

    x: torch.Tensor
    y: torch.Tensor
    game: list[str]
    value: torch.Tensor | None = None

    @staticmethod
    def empty(dim: int) -> LabelledSteps:
        return LabelledSteps(torch.zeros((0, dim)), torch.zeros(0), [])

    def __len__(self) -> int:
        return len(self.y)

    @property
    def positives(self) -> int:
        """Steps labelled 1 (targets above 0.5, so soft targets count by their side of it)."""
        return int((self.y > 0.5).sum())

    @staticmethod
    def cat(parts: Sequence[LabelledSteps], dim: int) -> LabelledSteps:
        """The steps of ``parts`` one after another (values kept when every part has them)."""
        if not parts:
            return LabelledSteps.empty(dim)
        values = [p.value for p in parts]
        return LabelledSteps(
            torch.cat([p.x for p in parts]),
            torch.cat([p.y for p in parts]),
            [g for p in parts for g in p.game],
            None if any(v is None for v in values) else torch.cat(values),  # type: ignore[arg-type]
        )


def _step_of(obs: Mapping[str, Any]) -> int:
    return int(obs["state"][0])  # navigation steps taken so far


class RuleRecorder:
    """An asking policy that records, at each step where the navigator may ask, its attended decoder state
    and the teacher-rule label, then lets ``driver`` decide (``driver=None``: ask when the label is 1)."""

    def __init__(self, rules: TeacherRules, driver: Any = None, inputs: HeadInputs | None = None):
        if not rules.names():
            raise ValueError("teacher rules: enable at least one (wrong, regress_k, revisit, entropy)")
        self.rules = rules
        self.driver = driver
        self.x: list[torch.Tensor] = []
        self.y: list[int] = []
        self.fired: dict[str, int] = {n: 0 for n in rules.names()}
        self._hist: dict[int, dict[int, tuple[int, float]]] = {}  # slot -> step -> (node, distance)
        self.inputs = inputs or HeadInputs()

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        slots = list(range(len(seeds))) if slots is None else list(slots)
        for s in slots:
            self._hist[int(s)] = {}
        self.inputs.reset(slots)
        if self.driver is not None:
            self.driver.reset(seeds, slots)

    def check_navigator(self, navigator: Any) -> None:
        if self.driver is not None and hasattr(self.driver, "check_navigator"):
            self.driver.check_navigator(navigator)

    def _fires(
        self, hist: dict[int, tuple[int, float]], step: int, probs: np.ndarray, wrong: bool
    ) -> list[str]:
        r = self.rules
        node, dist = hist[step]
        out = ["wrong"] if r.wrong and wrong else []
        before = hist.get(step - r.regress_k)
        if r.regress_k > 0 and before is not None and dist > before[1] + 1e-6:
            out.append(f"regress:{r.regress_k}")
        if r.revisit and any(n == node for t, (n, _) in hist.items() if t < step):
            out.append("revisit")
        if r.entropy > 0 and float(entropy(probs[None])[0]) > r.entropy:
            out.append(f"entropy:{r.entropy:g}")
        return out

    def should_ask(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
        navigator: Any,
    ) -> list[bool]:
        att, probs = attended_states(navigator, observations, slots)
        att = self.inputs(att, probs, observations, slots)
        labels = []
        for i, (obs, info) in enumerate(zip(observations, infos)):
            hist = self._hist.setdefault(int(slots[i]), {})
            step = _step_of(obs)
            hist[step] = (int(info["position"]), float(info["distance_to_goal"]))
            fired = self._fires(hist, step, probs[i], int(probs[i].argmax()) != int(info["oracle_action"]))
            for name in fired:
                self.fired[name] += 1
            self.x.append(att[i])
            self.y.append(int(bool(fired)))
            labels.append(bool(fired))
        if self.driver is None:
            return labels
        return list(self.driver.should_ask(observations, infos, slots, navigator))


def asking_runner(
    navigator: Any,
    asker: Any,
    games: Any,
    features: Any,
    max_steps: int,
    max_turns: int,
    batch: int,
    guide: Any = None,
    questioner: Any = None,
    guide_blind: bool = False,
) -> Any:
    """A :class:`~gameplay.play.BatchRunner` of general game-play (viewpoint actions) on ``games``:
    ``navigator`` asking when ``asker`` says so, with ``guide`` and ``questioner`` (template by default).
    With ``guide_blind`` the guide cannot see the navigator and answers behind the filter localizer
    (docs/localization.md)."""
    from agents.asking.policies import AskingNavigator
    from agents.scripted.guide import TemplateGuide
    from agents.scripted.localizer import BlindGuide
    from agents.scripted.questioner import TemplateQuestioner
    from gameplay.env import raw_env
    from gameplay.play import BatchRunner

    guide = TemplateGuide() if guide is None else guide
    lineup = {
        "navigator": AskingNavigator(navigator, asker),
        "questioner": TemplateQuestioner() if questioner is None else questioner,
        "guide": BlindGuide.behind_filter(guide) if guide_blind else guide,
    }

    def make_env() -> Any:
        return raw_env(
            games=games,
            features=features,
            mode="general",
            action_space="viewpoint",
            max_steps=max_steps,
            max_turns=max_turns,
            guide_blind=bool(guide_blind),
        )

    return BatchRunner(make_env, lineup, batch_size=max(1, batch))


@torch.no_grad()
def rule_rollouts(
    navigator: Any,
    games: Any,
    drivers: Sequence[str],
    rules: TeacherRules = TeacherRules(),
    seed: int = 0,
    max_steps: int = 40,
    max_turns: int = 20,
    batch_size: int = 16,
    features: Any = None,
    timing: bool = False,
    uncertainty: bool = False,
    guide_blind: bool = False,
) -> tuple[LabelledSteps, dict[str, int]]:
    """Teacher-rule labels from general game-play of ``navigator`` (a VisitronNavigatorPolicy) on every
    game of ``games``, once per driver (an asking-policy spec, or ``teacher``: the rules drive).
    Returns the labelled steps (h~, then the dialog clock with ``timing`` and the navigator's uncertainty
    with ``uncertainty``: :class:`~agents.asking.head.HeadInputs`) and how often each rule fired."""
    from gameplay.policy import resolve

    xs, ys, tags, fired = [], [], [], {n: 0 for n in rules.names()}
    for d, spec in enumerate(drivers):
        inputs = HeadInputs(timing, uncertainty)
        rec = RuleRecorder(rules, None if spec == "teacher" else resolve("asking", spec), inputs)
        episodes = [(g, (seed + 7919 * d) * 1_000_003 + g) for g in range(len(games))]
        runner = asking_runner(
            navigator,
            rec,
            games,
            features,
            max_steps,
            max_turns,
            min(batch_size, len(episodes)),
            guide_blind=guide_blind,
        )
        runner.run(episodes)
        xs += rec.x
        ys += rec.y
        tags += [f"{games.spec}/{spec}"] * len(rec.y)
        for k, v in rec.fired.items():
            fired[k] += v
    return _labelled(xs, ys, tags, navigator, HeadInputs(timing, uncertainty)), fired


def _labelled(
    xs: list, ys: list, tags: list[str], navigator: Any, inputs: HeadInputs, values: list | None = None
) -> LabelledSteps:
    dim = int(navigator.model.config.decoder_hidden) + inputs.extra
    x = torch.stack(xs) if xs else torch.zeros((0, dim))
    v = None if values is None else torch.tensor(values, dtype=torch.float32)
    return LabelledSteps(x, torch.tensor(ys, dtype=torch.float32), tags, v)


class _Fork:
    """Asks as ``before`` until the fork step of its episode, then (once) asks or not at the fork, then
    asks as ``after``. Records the attended state at the fork. Episodes are told apart by their seed."""

    def __init__(
        self, before: Any, after: Any, forks: Mapping[int, int], ask: bool, inputs: HeadInputs | None = None
    ):
        self.before, self.after, self.forks, self.ask = before, after, forks, ask
        self.states: dict[int, torch.Tensor] = {}  # seed -> attended state at the fork
        self._seed: dict[int, int] = {}
        self.inputs = inputs or HeadInputs()

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        slots = list(range(len(seeds))) if slots is None else list(slots)
        for s, sd in zip(slots, seeds):
            self._seed[int(s)] = int(sd)
        self.before.reset(seeds, slots)
        self.after.reset(seeds, slots)
        self.inputs.reset(slots)

    def should_ask(self, observations, infos, slots, navigator) -> list[bool]:  # noqa: ANN001
        out = [False] * len(observations)
        clock = self.inputs.clock(observations, slots)  # at every call
        groups: dict[str, list[int]] = {"before": [], "after": [], "fork": []}
        for i, obs in enumerate(observations):
            t, fork = _step_of(obs), self.forks[self._seed[int(slots[i])]]
            groups["before" if t < fork else ("fork" if t == fork else "after")].append(i)
        if groups["fork"]:
            idx = groups["fork"]
            att, probs = attended_states(navigator, [observations[i] for i in idx], [slots[i] for i in idx])
            att = self.inputs.assemble(att, probs, None if clock is None else clock[idx])
            for k, i in enumerate(idx):
                seed = self._seed[int(slots[i])]
                if seed not in self.states:  # the first decision at the fork step (before any exchange)
                    self.states[seed] = att[k]
                    out[i] = self.ask
        for name, pol in (("before", self.before), ("after", self.after)):
            idx = groups[name]
            if idx:
                says = pol.should_ask(
                    [observations[i] for i in idx],
                    [infos[i] for i in idx],
                    [slots[i] for i in idx],
                    navigator,
                )
                for i, yes in zip(idx, says):
                    out[i] = bool(yes)
        return out


@torch.no_grad()
def play_forks(
    navigator: Any,
    games: Any,
    episodes: Sequence[tuple[int, int]],
    forks: Mapping[int, int],
    before: Any,
    after: Any,
    ask: bool,
    features: Any = None,
    max_steps: int = 40,
    max_turns: int = 20,
    batch_size: int = 16,
    timing: bool = False,
    uncertainty: bool = False,
    guide_blind: bool = False,
) -> tuple[list[Any], dict[int, torch.Tensor]]:
    """Play each (game, seed) episode asking as ``before`` until its fork step ``forks[seed]``, there
    asking (``ask``) or not, then as ``after``. Returns the records (in order) and the attended state at
    each reached fork, by seed."""
    fork = _Fork(before, after, forks, ask, HeadInputs(timing, uncertainty))
    batch = max(1, min(batch_size, len(episodes)))
    runner = asking_runner(
        navigator, fork, games, features, max_steps, max_turns, batch, guide_blind=guide_blind
    )
    records = runner.run(episodes)
    return records, fork.states


@torch.no_grad()
def counterfactual_rollouts(
    navigator: Any,
    games: Any,
    drivers: Sequence[str],
    states_per_driver: int,
    after: str = "never",
    margin: float = 0.0,
    fork_max: int = 20,
    seed: int = 0,
    max_steps: int = 40,
    max_turns: int = 20,
    batch_size: int = 16,
    features: Any = None,
    timing: bool = False,
    uncertainty: bool = False,
    guide_blind: bool = False,
) -> LabelledSteps:
    """Value-of-asking labels: for ``states_per_driver`` (game, seed, fork step) draws per driver, play on
    with and without an exchange at the fork (same seed), then ``after``; value = GP(ask) - GP(no ask),
    label = value > ``margin``. Forks the episode never reaches (it ended, or ASK was not legal there) are
    dropped."""
    from gameplay.policy import resolve

    rules = dict(max_steps=max_steps, max_turns=max_turns, batch_size=batch_size)
    rules.update(timing=timing, uncertainty=uncertainty, guide_blind=guide_blind)
    xs, ys, values, tags = [], [], [], []
    for d, spec in enumerate(drivers):
        rng = np.random.default_rng([seed, d, 4243])
        n = int(states_per_driver)
        picks = rng.integers(len(games), size=n)
        seeds = [(seed + 7919 * d) * 1_000_003 + k for k in range(n)]  # one seed per fork: the key
        forks = dict(zip(seeds, (int(t) for t in rng.integers(fork_max, size=n))))
        episodes = [(int(g), s) for g, s in zip(picks, seeds)]
        gp, state = {}, {}
        for ask in (True, False):
            pols = (resolve("asking", spec), resolve("asking", after))
            recs, state[ask] = play_forks(navigator, games, episodes, forks, *pols, ask, features, **rules)
            gp[ask] = {s: float(r.metrics["gp"]) for (_, s), r in zip(episodes, recs)}
        for s in seeds:
            if s in state[False] and s in state[True]:
                v = gp[True][s] - gp[False][s]
                xs.append(state[False][s])
                ys.append(int(v > margin))
                values.append(v)
                tags.append(f"{games.spec}/{spec}/t{forks[s]}")
    return _labelled(xs, ys, tags, navigator, HeadInputs(timing, uncertainty), values)
