"""Partners and asking schedules mixed per episode: one policy object that, at each episode's reset,
draws one of its members by weight (seeded by the episode's seed) and routes that slot to it.

Mix specs are ``;``-separated ``NAME=WEIGHT`` items, names as on the command line::

    template=0.8; random-answer=0.1; seq2seq:runs/guide=0.1
    every:1; every:2; every:4=2; random:0.2; never

A missing weight is 1. The draw of a slot depends only on (its seed, the mix's salt), so the same
episode gets the same partners however the episodes are batched.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from gameplay.policy import reset_pairs, resolve, slot_ids
from scenarios.errors import ScenarioError

__all__ = ["parse_mix", "MixedPolicy", "MixedAsker", "mixed"]


def parse_mix(spec: str, what: str) -> list[tuple[str, float]]:
    """``"a=2; b"`` -> ``[("a", 2.0), ("b", 1.0)]``; a bad item is an error naming ``what`` and it."""
    items = []
    for raw in str(spec).split(";"):
        part = raw.strip()
        if not part:
            continue
        name, sep, weight = part.rpartition("=")
        if not sep:
            name, weight = part, "1"
        try:
            w = float(weight)
        except ValueError:
            raise ScenarioError(f"{what}: weight {weight!r} of {name!r} is not a number") from None
        if w < 0 or not np.isfinite(w):
            raise ScenarioError(f"{what}: weight of {name!r} must be >= 0, not {w}")
        items.append((name.strip(), w))
    if not items or sum(w for _, w in items) <= 0:
        raise ScenarioError(f"{what}: {spec!r} names no policy with a positive weight")
    return items


class MixedPolicy:
    """Routes each slot to one member policy, drawn by weight at the slot's reset.

    Args:
        members: the policies (each batched, :class:`gameplay.policy.Policy`).
        weights: their draw weights.
        names: their names (for :meth:`member_of`).
        salt: mixes the draw, so that two mixes with the same seeds draw independently.
    """

    def __init__(
        self, members: Sequence[Any], weights: Sequence[float], names: Sequence[str] = (), salt: str = ""
    ):
        if len(members) != len(weights) or not members:
            raise ValueError("MixedPolicy: give one weight per member, and at least one member")
        p = np.asarray(weights, dtype=np.float64)
        self.members = list(members)
        self.names = list(names) or [type(m).__name__ for m in members]
        self.cum = np.cumsum(p / p.sum())
        self.salt = zlib.crc32(salt.encode())
        self._which: dict[int, int] = {}

    def draw(self, seed: int) -> int:
        """The member index an episode with ``seed`` plays with."""
        u = np.random.default_rng([self.salt, int(seed) & 0xFFFFFFFF]).random()
        return int(min(np.searchsorted(self.cum, u, side="right"), len(self.members) - 1))

    def member_of(self, slot: int) -> str:
        """The name of the member playing in ``slot``."""
        return self.names[self._which.get(int(slot), 0)]

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        fresh, pairs = reset_pairs(seeds, slots)
        if fresh:
            self._which = {}
            for m in self.members:
                m.reset([], None)
        by: dict[int, tuple[list[int], list[int]]] = {}
        for s, seed in pairs:
            k = self._which[s] = self.draw(seed)
            by.setdefault(k, ([], []))[0].append(seed)
            by[k][1].append(s)
        for k, (sds, sls) in by.items():
            self.members[k].reset(sds, sls)

    def _groups(self, sl: Sequence[int]) -> dict[int, list[int]]:
        groups: dict[int, list[int]] = {}
        for i, s in enumerate(sl):
            groups.setdefault(self._which.get(s, 0), []).append(i)
        return groups

    def _route(self, method: str, observations: Sequence[Any], infos: Any, slots: Any, *extra: Any) -> list:
        sl = slot_ids(observations, slots)
        infos = [{}] * len(sl) if infos is None else list(infos)
        out: list[Any] = [None] * len(sl)
        for k, idx in self._groups(sl).items():
            got = getattr(self.members[k], method)(
                [observations[i] for i in idx], [infos[i] for i in idx], [sl[i] for i in idx], *extra
            )
            for i, a in zip(idx, got):
                out[i] = a
        return out

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[Any]:
        return self._route("act", observations, infos, slots)


class MixedAsker(MixedPolicy):
    """A :class:`MixedPolicy` of asking policies (``should_ask``), one schedule per episode."""

    def check_navigator(self, navigator: Any) -> None:
        for m in self.members:
            check = getattr(m, "check_navigator", None)
            if check is not None:
                check(navigator)

    def should_ask(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
        navigator: Any,
    ) -> list[bool]:
        return [bool(a) for a in self._route("should_ask", observations, infos, slots, navigator)]


def mixed(role: str, spec: str, salt: str = "", **options: Any) -> MixedPolicy:
    """A per-episode mix of the ``role`` policies named in ``spec`` (see the module docstring)."""
    items = parse_mix(spec, f"{role} mix")
    members = [resolve(role, name, **options) for name, _ in items]
    cls = MixedAsker if role == "asking" else MixedPolicy
    return cls(members, [w for _, w in items], [n for n, _ in items], salt=salt or role)
