"""Asking policies for general game-play: when should the navigator ASK before its next move?

Each implements :class:`gameplay.policy.AskingPolicy` (``reset(seeds, slots)``, ``should_ask(
observations, infos, slots, navigator) -> list[bool]``) and is built from its command-line argument
(``--asking every:4`` -> ``EveryK("4")``). :class:`AskingNavigator` wraps a navigator and an asking
policy into one navigator :class:`~gameplay.policy.Policy`.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from agents.scripted.common import SlotPolicy, action_space_of, ask_action
from scenarios.errors import ScenarioError

__all__ = [
    "AskingSpecError",
    "LearnedAskUnavailable",
    "NeverAsk",
    "AlwaysAsk",
    "EveryK",
    "RandomAsk",
    "UncertaintyAsk",
    "OracleAsk",
    "LearnedAsk",
    "RLAsk",
    "BudgetAsk",
    "AskingNavigator",
    "entropy",
]


class AskingSpecError(ScenarioError):
    """A malformed asking-policy argument (``every:0``, ``random:2``...)."""


class LearnedAskUnavailable(ScenarioError):
    """A learned asking head (``learned``, ``rl``) cannot be loaded here (no torch, or its module missing)."""


def _number(value: Any, name: str, kind: type = float) -> Any:
    try:
        return kind(value)
    except (TypeError, ValueError):
        raise AskingSpecError(f"{name}: expected a {kind.__name__}, got {value!r}") from None


def entropy(probs: np.ndarray) -> np.ndarray:
    """Row-wise entropy in nats of a (B, A) array of probabilities."""
    p = np.asarray(probs, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(p > 0, -p * np.log(p), 0.0)
    return terms.sum(axis=-1)


class _Stateless:
    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Nothing to reset."""


class NeverAsk(_Stateless):
    """Never asks."""

    def should_ask(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
        navigator: Any,
    ) -> list[bool]:
        return [False] * len(observations)


class AlwaysAsk(_Stateless):
    """Asks whenever it may (once per navigation step; the game truncates after ``max_turns``)."""

    def should_ask(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
        navigator: Any,
    ) -> list[bool]:
        return [True] * len(observations)


class EveryK:
    """Asks when ``k`` or more navigation steps have passed since its last question (and at the
    episode start): steps 0, k, 2k... when the navigator moves once a step, like regular game-play."""

    def __init__(self, k: str | int = 4):
        self.k = _number(k, "every:K", int)
        if self.k < 1:
            raise AskingSpecError(f"every:K: K must be >= 1, got {self.k}")
        self._last: dict[int, int] = {}

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        if slots is None:
            self._last = {}
            return
        for s in slots:
            self._last.pop(int(s), None)

    def should_ask(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
        navigator: Any,
    ) -> list[bool]:
        out = []
        for obs, slot in zip(observations, slots):
            step = int(obs["state"][0])
            last = self._last.get(int(slot))
            ask = last is None or step - last >= self.k
            if ask:
                self._last[int(slot)] = step
            out.append(ask)
        return out


class RandomAsk(SlotPolicy):
    """Asks with probability ``p`` at each chance (per-slot seeded generators)."""

    salt = 11

    def __init__(self, p: str | float = 0.25, seed_offset: int | str = 0):
        super().__init__(seed_offset)
        self.p = _number(p, "random:P")
        if not 0.0 <= self.p <= 1.0:
            raise AskingSpecError(f"random:P: P must be in [0, 1], got {self.p}")

    def should_ask(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
        navigator: Any,
    ) -> list[bool]:
        return [bool(self.slot_state(int(s)).random() < self.p) for s in slots]


def _no_distribution(navigator: Any) -> TypeError:
    return TypeError(
        f"the navigator {type(navigator).__name__} has no action distribution (no action_probs method); "
        "use an asking policy that does not need one (never, always, every:K, random:P)"
    )


def _action_probs(
    navigator: Any, observations: Sequence, infos: Sequence, slots: Sequence[int]
) -> np.ndarray:
    fn = getattr(navigator, "action_probs", None)
    if fn is None:
        raise _no_distribution(navigator)
    probs = np.asarray(fn(observations, infos, slots), dtype=np.float64)
    if probs.ndim != 2 or probs.shape[0] != len(observations):
        raise ValueError(
            f"{type(navigator).__name__}.action_probs returned shape {probs.shape}, expected (B, A)"
        )
    return probs


class UncertaintyAsk(_Stateless):
    """Asks when the entropy (nats) of the navigator's action distribution exceeds ``threshold``.

    Needs a navigator with ``action_probs(observations, infos, slots) -> (B, A)``.
    """

    def __init__(self, threshold: str | float = 1.0):
        self.threshold = _number(threshold, "uncertainty:T")

    def check_navigator(self, navigator: Any) -> None:
        """Raise TypeError early when the navigator has no action distribution."""
        if not hasattr(navigator, "action_probs"):
            raise _no_distribution(navigator)

    def should_ask(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
        navigator: Any,
    ) -> list[bool]:
        if not observations:
            return []
        h = entropy(_action_probs(navigator, observations, infos, slots))
        return [bool(x > self.threshold) for x in h]


class OracleAsk(_Stateless):
    """Asks when the navigator's next move would leave the shortest path (its intended action differs
    from ``info["oracle_action"]``). The intended action is ``navigator.peek(...)`` when the navigator
    has it (no state change), else the argmax of ``navigator.action_probs(...)``."""

    def check_navigator(self, navigator: Any) -> None:
        """Raise TypeError early when the navigator can say neither what it will do nor its distribution."""
        if not hasattr(navigator, "peek") and not hasattr(navigator, "action_probs"):
            raise TypeError(
                f"oracle asking needs to know the navigator's next move: {type(navigator).__name__} has "
                "neither peek() nor action_probs()"
            )

    def should_ask(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
        navigator: Any,
    ) -> list[bool]:
        if not observations:
            return []
        if infos is None or any(not isinstance(i, Mapping) or "oracle_action" not in i for i in infos):
            raise ValueError("oracle asking needs the navigator infos with 'oracle_action' from the game env")
        self.check_navigator(navigator)
        if hasattr(navigator, "peek"):
            intended = [int(a) for a in navigator.peek(observations, infos, slots)]
        else:
            intended = [int(a) for a in _action_probs(navigator, observations, infos, slots).argmax(axis=1)]
        return [a != int(i["oracle_action"]) for a, i in zip(intended, infos)]


_LEARNED_HELP = "the learned asking head needs torch and a checkpoint; train one with `gameplay train asker`"
_RL_HELP = (
    "the RL ask logit needs torch and a navigator fine-tuned with it; train one with "
    "`gameplay train finetune --navigator DIR --out RUN --set learn_asking=true`"
)


class _CheckpointAsk:
    """An asking policy read from a checkpoint: ``"CHECKPOINT[:THRESHOLD]"``, delegated to
    ``MODULE.FACTORY(checkpoint, threshold=...)`` (torch), imported only when one is built."""

    module, factory, usage, help = "agents.asking.head", "LearnedAsker", "learned", _LEARNED_HELP

    def __init__(self, spec: str = ""):
        checkpoint, threshold = str(spec), None
        head, sep, tail = checkpoint.rpartition(":")
        if sep and head:
            try:
                threshold = float(tail)
                checkpoint = head
            except ValueError:
                pass
        if not checkpoint:
            raise AskingSpecError(f"{self.usage}:CHECKPOINT[:THRESHOLD]: no checkpoint given; {self.help}")
        self.checkpoint, self.threshold = checkpoint, threshold
        try:
            module = importlib.import_module(self.module)
        except ModuleNotFoundError as exc:
            if exc.name in (self.module, "torch") or (exc.name or "").startswith("torch."):
                raise LearnedAskUnavailable(f"{self.help} ({exc})") from None
            raise
        kwargs = {} if threshold is None else {"threshold": threshold}
        self._impl = getattr(module, self.factory)(checkpoint, **kwargs)

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        self._impl.reset(seeds, slots)

    def check_navigator(self, navigator: Any) -> None:
        """Raise unless ``navigator`` is the one the head was trained on (AskingNavigator calls it at once)."""
        self._impl.check_navigator(navigator)

    def should_ask(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
        navigator: Any,
    ) -> list[bool]:
        return [bool(x) for x in self._impl.should_ask(observations, infos, slots, navigator)]


class LearnedAsk(_CheckpointAsk):
    """The learned asking head: ``"CHECKPOINT[:THRESHOLD]"``.

    Delegates to ``agents.asking.head.LearnedAsker(checkpoint, threshold=...)`` (torch), imported only here.
    """


class RLAsk(_CheckpointAsk):
    """The ask logit trained jointly with the navigator by ``gameplay train finetune`` with
    ``learn_asking: true``: ``"DIR[:THRESHOLD]"`` (DIR the run or its checkpoint; asks when
    sigmoid(logit) > THRESHOLD, default 0.5). Delegates to ``agents.asking.rl.RLAsker`` (torch)."""

    module, factory, usage, help = "agents.asking.rl", "RLAsker", "rl", _RL_HELP


class BudgetAsk:
    """At most ``budget`` questions per episode: ``asker`` decides while the episode has asked fewer.

    The count is the game's own (``obs["state"][1]``, questions asked so far), so the policy stops
    exactly where the env's ``question_budget`` rule would mask ASK. Built from ``NAME,budget=N``.
    """

    def __init__(self, asker: Any, budget: int | str):
        self.asker = asker
        self.budget = _number(budget, "budget=N", int)
        if self.budget < 0:
            raise AskingSpecError(f"budget=N: N must be >= 0, got {self.budget}")

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        self.asker.reset(seeds, slots)

    def check_navigator(self, navigator: Any) -> None:
        """The wrapped policy's check, if it has one."""
        check = getattr(self.asker, "check_navigator", None)
        if check is not None:
            check(navigator)

    def should_ask(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
        navigator: Any,
    ) -> list[bool]:
        live = [i for i, o in enumerate(observations) if int(o["state"][1]) < self.budget]
        out = [False] * len(observations)
        if live:
            says = self.asker.should_ask(
                [observations[i] for i in live], [infos[i] for i in live], [slots[i] for i in live], navigator
            )
            for i, yes in zip(live, says):
                out[i] = bool(yes)
        return out


class AskingNavigator:
    """A navigator policy that asks when ``asker`` says so (where ASK is legal) and otherwise lets
    ``navigator`` move. Only the observations where it does not ask go to ``navigator.act``, so the
    navigator's state advances only when it moves. ``reset`` resets both."""

    def __init__(self, navigator: Any, asker: Any, action_space: str | None = None):
        self.navigator = navigator
        self.asker = asker
        self.action_space = action_space
        check = getattr(asker, "check_navigator", None)
        if check is not None:
            check(navigator)

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        self.navigator.reset(seeds, slots)
        if self.asker is not self.navigator:
            self.asker.reset(seeds, slots)

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[int]:
        n = len(observations)
        slots = list(range(n)) if slots is None else [int(s) for s in slots]
        infos = [{}] * n if infos is None else list(infos)
        ask_idx = [ask_action(action_space_of(o, self.action_space)) for o in observations]
        can = [i for i in range(n) if observations[i]["action_mask"][ask_idx[i]]]
        actions: list[int | None] = [None] * n
        if can:
            says = self.asker.should_ask(
                [observations[i] for i in can],
                [infos[i] for i in can],
                [slots[i] for i in can],
                self.navigator,
            )
            if len(says) != len(can):
                raise ValueError(
                    f"{type(self.asker).__name__}.should_ask returned {len(says)} answers for {len(can)}"
                )
            for i, ask in zip(can, says):
                if ask:
                    actions[i] = ask_idx[i]
        rest = [i for i in range(n) if actions[i] is None]
        if rest:
            moves = self.navigator.act(
                [observations[i] for i in rest], [infos[i] for i in rest], [slots[i] for i in rest]
            )
            for i, a in zip(rest, moves):
                actions[i] = int(a)
        return actions  # type: ignore[return-value]
