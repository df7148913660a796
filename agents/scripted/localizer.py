"""Localizers: where a guide that cannot see the navigator (the ``guide_blind`` rule) believes it is,
and :class:`BlindGuide`, which composes a localizer with any guide.

In a blind game each answer takes the guide two steps, told by ``obs["phase"]``: ``locate``, whose
action is the id of the viewpoint it believes the navigator is at, then ``answer``, from the look-ahead
of that viewpoint. :class:`BlindGuide` gives the first step to a localizer and the second to any guide
(template, seq2seq...), which answers as in a sighted game. The localizers (``--localizer NAME``):

- ``oracle`` (:class:`OracleLocalizer`): the true viewpoint (``infos["viewpoint"]``, privileged): a
  blind game with it is the sighted game;
- ``random`` (:class:`RandomLocalizer`): a uniform random viewpoint of the house, seeded per episode;
- ``filter`` (:class:`FilterLocalizer`): a Bayesian filter over the house's viewpoints that reads the
  questioner's descriptions (:func:`agents.scripted.language.parse_whereabouts`).
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.scripted.common import SlotPolicy, _as_float
from agents.scripted.language import Whereabouts, parse_whereabouts
from gameplay.policy import reset_pairs, slot_ids
from gameplay.state import LOCATE, TAG_DIRECTIONS
from scenarios.errors import ScenarioError

__all__ = ["BlindGuide", "OracleLocalizer", "RandomLocalizer", "FilterLocalizer", "House", "LocalizerError"]

#: Parsed houses by their text (the env hands out one string object per house; bounded).
_HOUSES: dict[str, House] = {}


class LocalizerError(ScenarioError):
    """An observation a localizer cannot read (not a blind guide's, or without what it needs)."""


class House:
    """A blind guide's house (``obs["house"]``, :func:`gameplay.observe.house_text`, parsed): ids,
    rooms, hop distances and ``seen[i, h, w, t]``: whether tag ``t`` is in direction word ``w``
    (:data:`gameplay.state.TAG_DIRECTIONS` order) of a navigator at viewpoint ``i`` facing heading
    ``h * 30`` degrees."""

    def __init__(self, text: str):
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import shortest_path

        d = json.loads(text)
        self.scan: str = d["scan"]
        self.ids: list[str] = list(d["viewpoints"])
        self.index = {v: i for i, v in enumerate(self.ids)}
        self.rooms = np.array(d["rooms"], dtype=object)
        self.room_names = frozenset(d["rooms"])
        self.tags = {t: i for i, t in enumerate(d["tags"])}
        self.words = {w: k for k, w in enumerate(TAG_DIRECTIONS)}
        n = len(self.ids)
        cols = np.zeros((n, 12, max(1, len(self.tags))), dtype=bool)
        for i, row in enumerate(d["views"]):
            for h, col in enumerate(row):
                cols[i, h, col] = True
        self.seen = np.stack(
            [
                functools.reduce(np.logical_or, [np.roll(cols, -k, axis=1) for k in ks], np.zeros_like(cols))
                for ks in TAG_DIRECTIONS.values()
            ],
            axis=2,
        )
        rows = [i for i, nb in enumerate(d["neighbours"]) for _ in nb]
        adj = csr_matrix(
            (np.ones(len(rows)), (rows, [j for nb in d["neighbours"] for j in nb])), shape=(n, n)
        )
        hops = shortest_path(adj, directed=False, unweighted=True)
        self.hops = np.where(np.isfinite(hops), hops, n + 1).astype(np.int32)

    @classmethod
    def of(cls, obs: Mapping[str, Any]) -> House:
        """The house of a blind guide's observation (parsed once per house)."""
        text = obs.get("house")
        if not isinstance(text, str) or not text:
            raise LocalizerError(
                "not a blind guide's observation (no 'house'): localizers play games with guide_blind=True"
            )
        house = _HOUSES.get(text)
        if house is None:
            if len(_HOUSES) > 128:
                _HOUSES.clear()
            house = _HOUSES[text] = cls(text)
        return house

    def spread(self, belief: np.ndarray, moves: int) -> np.ndarray:
        """The belief after ``moves`` moves: each viewpoint's mass spread evenly over the viewpoints
        within ``moves`` hops of it."""
        if moves <= 0:
            return belief
        near = self.hops <= moves
        return (belief / near.sum(axis=1)) @ near

    def log_likelihood(self, said: Whereabouts, eps: float, room_eps: float, miss: float) -> np.ndarray:
        """(N,) log P(description | viewpoint) at the viewpoint's best heading of the 12 (the guide does
        not know which way the navigator faces; the best heading keeps a description that fits one
        viewpoint exactly above every viewpoint it does not fit). The room said is the viewpoint's with
        ``1 - room_eps`` (else ``room_eps``); each object said in a direction is there with ``1 - eps``
        (else ``eps``); each object there but not said costs a factor ``miss`` (a description may leave
        objects out). Names the house does not know are ignored; a text that names neither a room nor
        objects is no evidence."""
        n = len(self.ids)
        out = np.zeros(n)
        if said.room is not None and said.room in self.room_names:
            out += np.where(self.rooms == said.room, math.log1p(-room_eps), math.log(room_eps))
        pairs = [
            (self.words[w], self.tags[t]) for w, names in said.seen.items() if w in self.words
            for t in names if t in self.tags
        ]  # fmt: skip
        if said.room is None and not said.seen:  # not a description: no evidence about objects
            return out
        told = np.zeros(self.seen.shape[2:], dtype=bool)
        for w, t in pairs:
            told[w, t] = True
        ll = np.zeros((n, 12))
        if pairs:
            ws, ts = zip(*pairs)
            hit = self.seen[:, :, list(ws), list(ts)]  # (N, 12, K)
            ll += np.where(hit, math.log1p(-eps), math.log(eps)).sum(axis=2)
        extra = (self.seen & ~told).sum(axis=(2, 3))  # (N, 12): objects in view that were not said
        ll += extra * math.log(miss)
        return out + ll.max(axis=1)


class BlindGuide:
    """A blind guide made of two policies: ``localizer`` plays the ``locate`` phase (a viewpoint id),
    ``answerer`` (any guide) the ``answer`` phase. An observation without ``phase`` (a sighted game)
    goes to the answerer. After each answer, a localizer with ``observe_answers(observations,
    answers, slots)`` is shown the answer phase's observations (the look-ahead it answered from)."""

    def __init__(self, localizer: Any, answerer: Any):
        self.localizer = localizer
        self.answerer = answerer

    @classmethod
    def behind_filter(cls, answerer: Any) -> BlindGuide:
        """``answerer`` behind a :class:`FilterLocalizer` with its defaults: the blind guide that the
        trainers' blind games play with (dagger ``blind_share``, finetune and the asking trainers'
        ``guide_blind``)."""
        return cls(FilterLocalizer(), answerer)

    @property
    def gathers_batch(self) -> bool:
        """As the answerer (a neural guide's batching; :class:`gameplay.play.BatchRunner`)."""
        return bool(getattr(self.answerer, "gathers_batch", False))

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        self.localizer.reset(seeds, slots)
        if self.answerer is not self.localizer:
            self.answerer.reset(seeds, slots)

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        slots = slot_ids(observations, slots)
        infos = list(infos) if infos is not None else [{} for _ in observations]
        out: list[Any] = [None] * len(observations)
        locate = [i for i, o in enumerate(observations) if o.get("phase") == LOCATE]
        answer = [i for i, o in enumerate(observations) if o.get("phase") != LOCATE]
        for which, policy in ((locate, self.localizer), (answer, self.answerer)):
            if not which:
                continue
            obs = [observations[i] for i in which]
            ids = [slots[i] for i in which]
            acts = policy.act(obs, [infos[i] for i in which], ids)
            for i, a in zip(which, acts):
                out[i] = a
            hook = getattr(self.localizer, "observe_answers", None)
            if policy is self.answerer and hook is not None:
                hook(obs, list(acts), ids)
        return out


class OracleLocalizer:
    """The true viewpoint, from the guide's privileged ``infos["viewpoint"]``: today's sighted guide."""

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        reset_pairs(seeds, slots)

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        if infos is None or any("viewpoint" not in (i or {}) for i in infos):
            raise LocalizerError(
                "the oracle localizer reads infos['viewpoint'], which the env gives the guide of a "
                "guide_blind game: pass the infos"
            )
        return [str(i["viewpoint"]) for i in infos]


class RandomLocalizer(SlotPolicy):
    """A uniform random viewpoint of the house at every answer, seeded per episode."""

    salt = 7

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        slots = self.slots_of(observations, slots)
        out = []
        for o, s in zip(observations, slots):
            ids = House.of(o).ids
            out.append(ids[int(self.slot_state(s).integers(len(ids)))])
        return out


@dataclass
class _Track:
    """One episode's filter state: the belief over viewpoints and the path the last answer gave."""

    belief: np.ndarray | None = None
    path: list[int] = field(default_factory=list)


class FilterLocalizer(SlotPolicy):
    """A Bayesian filter over the house's viewpoints; it answers with the most likely one.

    Prior: all mass on the start viewpoint (``obs["start"]``). At each question the belief is first
    moved by the moves the question reports (``n``): ``(1 - follow)`` of it spread over the viewpoints
    within ``n`` hops of each (:meth:`House.spread`) and ``follow`` of it on where the last answer's
    path leads after ``n`` moves (spread on for the moves past its end): a navigator mostly does as it
    was told. A question that does not say its moves mixes the belief half-and-half with a uniform one.
    Then it is weighed by the likelihood of the described room and objects
    (:meth:`House.log_likelihood` with ``eps``, ``room_eps``, ``miss``). A question that describes
    nothing leaves the moved belief as it is.
    """

    salt = 8

    def __init__(
        self,
        follow: float | str = 0.5,
        eps: float | str = 0.02,
        room_eps: float | str = 0.02,
        miss: float | str = 0.3,
        seed_offset: int | str = 0,
    ):
        super().__init__(seed_offset)
        self.follow = _as_float(follow, "follow")
        self.eps = _as_float(eps, "eps")
        self.room_eps = _as_float(room_eps, "room_eps")
        self.miss = _as_float(miss, "miss")
        if not 0.0 <= self.follow <= 1.0:
            raise ValueError(f"follow must be in [0, 1], not {self.follow}")
        for name in ("eps", "room_eps", "miss"):
            if not 0.0 < getattr(self, name) < 1.0:
                raise ValueError(f"{name} must be in (0, 1), not {getattr(self, name)}")

    def new_state(self, seed: int) -> _Track:
        return _Track()

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        slots = self.slots_of(observations, slots)
        out = []
        for o, s in zip(observations, slots):
            house = House.of(o)
            post = self.posterior(house, o, self.slot_state(s))
            out.append(house.ids[int(np.argmax(post))])
        return out

    def posterior(self, house: House, obs: Mapping[str, Any], track: _Track) -> np.ndarray:
        """Update ``track``'s belief with the question of ``obs``; returns it (sums to 1)."""
        n = len(house.ids)
        if track.belief is None or len(track.belief) != n:
            track.belief = np.zeros(n)
            track.belief[house.index.get(str(obs.get("start", "")), 0)] = 1.0
            track.path = []
        said = parse_whereabouts(str(obs.get("question", "")))
        prior = self.moved(house, track, said.moves)
        logp = np.log(np.maximum(prior, 1e-300)) + house.log_likelihood(
            said, self.eps, self.room_eps, self.miss
        )
        logp[prior <= 0] = -np.inf
        post = np.exp(logp - logp.max())
        track.belief = post / post.sum()
        return track.belief

    def moved(self, house: House, track: _Track, moves: int | None) -> np.ndarray:
        """The belief after the moves a question reports (see the class docstring)."""
        b = track.belief
        assert b is not None
        if moves is None:
            return 0.5 * b + 0.5 / len(b)
        out = house.spread(b, moves)
        if track.path and self.follow > 0:
            k = min(moves, len(track.path) - 1)
            told = np.zeros(len(b))
            told[track.path[k]] = 1.0
            out = (1.0 - self.follow) * out + self.follow * house.spread(told, moves - k)
        return out

    def observe_answers(
        self, observations: Sequence[Mapping[str, Any]], answers: Sequence[str], slots: Sequence[int]
    ) -> None:
        """Keep the path each answer gave (the look-ahead from the belief, ``obs["path"]``)."""
        for o, s in zip(observations, slots):
            house = House.of(o)
            start = house.index.get(str(o.get("belief", "")))
            if start is None:
                continue
            path = json.loads(o["path"]) if isinstance(o.get("path"), str) else {}
            steps = [house.index.get(str(step.get("viewpoint"))) for step in path.get("steps", [])]
            self.slot_state(s).path = [start, *[i for i in steps if i is not None]]
