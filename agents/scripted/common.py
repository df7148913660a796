"""What the scripted agents share: seeded per-slot state, option parsing, and the navigator's action
space as the env states it.

Every policy is batched and keeps one state per *slot* (see :mod:`gameplay.policy`): ``reset(seeds,
slots)`` seeds a fresh state (and random generator) per slot, so results never depend on batching.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from gameplay.policy import reset_pairs, slot_ids
from gameplay.state import ASK, STOP, T_ASK, T_STOP, TURN, VIEWPOINT
from scenarios.errors import ScenarioError

__all__ = [
    "SlotPolicy",
    "ActionSpaceError",
    "action_space_of",
    "ask_action",
    "stop_action",
    "make_rng",
]

_MASK64 = (1 << 64) - 1


# ----------------------------------------------------------------------------- shared helpers
def make_rng(seed: int, offset: int = 0, salt: int = 0) -> np.random.Generator:
    """A generator determined by (seed, offset, salt); ``salt`` keeps different agents' streams apart."""
    return np.random.default_rng([int(salt) & _MASK64, int(offset) & _MASK64, int(seed) & _MASK64])


def _as_int(value: int | str, name: str) -> int:
    try:
        return int(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an integer, not {value!r}") from None


def _as_float(value: float | str, name: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, not {value!r}") from None


def _as_bool(value: bool | str, name: str) -> bool:
    if isinstance(value, str):
        low = value.strip().lower()
        if low in ("1", "true", "yes", "on", "dialog"):
            return True
        if low in ("0", "false", "no", "off", "none"):
            return False
        raise ValueError(f"{name} must be true or false, not {value!r}")
    return bool(value)


class ActionSpaceError(ScenarioError):
    """A navigator observation whose action space is unknown, or not the one the policy was built for."""


def action_space_of(obs: Mapping[str, Any], action_space: str | None = None) -> str:
    """``"viewpoint"`` or ``"turn"``: the navigator action space of a navigator observation.

    The env states it in ``obs["action_space"]``; ``action_space`` (a policy built for one space) must
    agree with it, and stands in for it only where an observation does not say. The space is never
    guessed from the length of the action mask (``max_degree`` 5 gives 7 actions in both).
    """
    if action_space is not None and action_space not in (VIEWPOINT, TURN):
        raise ActionSpaceError(f"action_space must be {VIEWPOINT!r} or {TURN!r}, not {action_space!r}")
    said = obs.get("action_space")
    if said is None:
        if action_space is not None:
            return action_space
        if "action_mask" not in obs:
            raise ActionSpaceError("not a navigator observation: it has no 'action_mask'")
        raise ActionSpaceError(
            "the navigator observation does not say its action space (no 'action_space' key): "
            "observe with gameplay.env, or pass action_space='viewpoint' or 'turn' to the policy"
        )
    if said not in (VIEWPOINT, TURN):
        raise ActionSpaceError(f"obs['action_space'] must be {VIEWPOINT!r} or {TURN!r}, not {said!r}")
    if action_space is not None and action_space != said:
        raise ActionSpaceError(
            f"the policy was built for the {action_space!r} action space, but the env plays {said!r}"
        )
    return str(said)


def ask_action(action_space: str) -> int:
    """The navigator's ASK action in that action space."""
    return ASK if action_space == VIEWPOINT else T_ASK


def stop_action(action_space: str) -> int:
    """The navigator's STOP action in that action space."""
    return STOP if action_space == VIEWPOINT else T_STOP


class SlotPolicy:
    """Base of the batched baselines: one state per slot, made by :meth:`new_state` from the seed.

    A slot that is acted in before any ``reset`` gets the state of seed 0.
    """

    #: keeps the random streams of different agent classes apart for the same seed
    salt = 0

    def __init__(self, seed_offset: int | str = 0):
        self.seed_offset = _as_int(seed_offset, "seed_offset")
        self._slots: dict[int, Any] = {}

    def new_state(self, seed: int) -> Any:
        """The per-slot state of a new episode (default: its random generator)."""
        return make_rng(seed, self.seed_offset, self.salt)

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Start episodes in ``slots`` (default 0..len(seeds)-1, forgetting every other slot)."""
        fresh, pairs = reset_pairs(seeds, slots)
        if fresh:
            self._slots = {}
        for s, seed in pairs:
            self._slots[s] = self.new_state(seed)

    def slot_state(self, slot: int) -> Any:
        st = self._slots.get(slot)
        if st is None:
            st = self._slots[slot] = self.new_state(0)
        return st

    slots_of = staticmethod(slot_ids)
