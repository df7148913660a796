"""Collecting labelled states inside game-play: the DAgger navigator and the aggregate of its games.

:class:`DaggerNavigator` is an ordinary batched navigator policy, so the states come from the same
path that ``play`` and tournaments use (:class:`gameplay.play.BatchRunner` on the env, the partners and
the asking policy called batched). At each of its moves it

- asks the learner (a :class:`~agents.visitron.policy.VisitronNavigatorPolicy`) for its action
  distribution, one batched decoder step;
- executes the oracle's action with probability ``beta`` (per move), else the learner's (sampled, or
  argmax) -- DAgger's mixture policy ``beta * expert + (1 - beta) * learner`` (Ross et al. 2011);
- advances the learner's decoder past the executed action, as in play;
- records the state with the oracle's label: the env's ``oracle_action`` (the next hop of the
  shortest path to the closest goal viewpoint, STOP inside the goal region).

A game becomes one :class:`Trajectory`: its dialog states (:class:`Segment`: what the encoder read,
once per change of the dialog) and its moves (:class:`Move`). Cut at its dialog changes it gives
:class:`Piece` s, the units of the replay: a navigator with ``reset_on_dialog`` restarts its decoder
at each change, so a piece replays through the decoder exactly as play ran it
(:mod:`agents.dagger.batch`).
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.visitron.policy import pick_actions
from gameplay.policy import reset_pairs, slot_ids

__all__ = ["Segment", "Move", "Piece", "Trajectory", "DaggerNavigator", "Replay"]


@dataclass(frozen=True)
class Segment:
    """One dialog state, as the encoder reads it: the text and the panorama where it changed."""

    target: str
    dialog: str
    tags: str
    views: np.ndarray  # (36, F) the per-view features at the viewpoint where the dialog changed
    heading: float
    elevation: float


@dataclass(frozen=True)
class Move:
    """One navigator decision: what the decoder saw, the executed action and the oracle's label."""

    segment: int  # index into Trajectory.segments
    views: np.ndarray  # (36, F)
    candidates: np.ndarray  # (K, 4)
    state: np.ndarray  # (4,) steps, turns, heading, elevation
    mask: np.ndarray  # (A,) the env's action mask
    action: int
    label: int


@dataclass(frozen=True)
class Piece:
    """A dialog state and the moves made under it (until the dialog changed or the game ended)."""

    target: str
    segment: Segment
    moves: tuple[Move, ...]

    def observation(self, k: int) -> dict[str, Any]:
        """Move ``k`` as the env's navigator observation (what ``featurize_steps`` reads)."""
        m = self.moves[k]
        return {
            "observation": m.views,
            "candidates": m.candidates,
            "state": m.state,
            "target": self.target,
            "action_mask": m.mask,
        }


@dataclass
class Trajectory:
    """One game's labelled moves and the dialog states they were read under."""

    target: str = ""
    segments: list[Segment] = field(default_factory=list)
    moves: list[Move] = field(default_factory=list)
    expert_moves: int = 0

    def pieces(self) -> list[Piece]:
        """The game cut at its dialog changes."""
        by: dict[int, list[Move]] = {}
        for m in self.moves:
            by.setdefault(m.segment, []).append(m)
        return [Piece(self.target, self.segments[k], tuple(ms)) for k, ms in sorted(by.items())]


def _kept(a: Any) -> np.ndarray:
    """``a`` as an array safe to keep: the env's read-only cached arrays as they are, others copied."""
    arr = np.asarray(a)
    return arr if not arr.flags.writeable else arr.copy()


class DaggerNavigator:
    """The DAgger mixture policy over a learner, recording every state it visits with the oracle's label.

    Args:
        learner: a :class:`~agents.visitron.policy.VisitronNavigatorPolicy` (its ``decide`` and
            ``advance`` give one batched decoder step and advance it past a chosen action).
        beta: probability that a move is the oracle's (set it per round; 0 = the learner alone).
        sample: sample the learner's moves from its distribution (else argmax).
        seed: mixes the per-episode random streams.
    """

    def __init__(self, learner: Any, beta: float = 1.0, sample: bool = True, seed: int = 0):
        self.learner = learner
        self.action_space = learner.action_space
        self.beta = float(beta)
        self.sample = bool(sample)
        self.seed = int(seed)
        self._rngs: dict[int, np.random.Generator] = {}
        self._open: dict[int, Trajectory] = {}
        self.finished: list[Trajectory] = []

    # ------------------------------------------------------------------ Policy protocol
    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        fresh, pairs = reset_pairs(seeds, slots)
        if fresh:
            self._close(list(self._open))
            self._rngs = {}
        else:
            self._close([s for s, _ in pairs if s in self._open])
        for s, seed in pairs:
            self._rngs[s] = np.random.default_rng([23, self.seed & 0xFFFFFFFF, int(seed) & 0xFFFFFFFF])
            self._open[s] = Trajectory()
        self.learner.reset(seeds, slots)

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[int]:
        if not observations:
            return []
        sl = slot_ids(observations, slots)
        labels = [_label(i, infos) for i in range(len(sl))]
        probs, step, out = self.learner.decide(observations, sl)
        actions = []
        for i, s in enumerate(sl):
            rng = self._rng(s)
            expert = rng.random() < self.beta
            a = labels[i] if expert else pick_actions(probs[i : i + 1], [rng] if self.sample else None)[0]
            actions.append(a)
            self._record(s, observations[i], a, labels[i], expert)
        self.learner.advance(sl, observations, step, out, actions)
        return actions

    def action_probs(self, observations: Sequence[Mapping[str, Any]], infos: Any = None, slots: Any = None):
        """The learner's (B, A) action probabilities; pure (for asking policies that read them)."""
        return self.learner.action_probs(observations, infos, slots)

    def peek(self, observations: Sequence[Mapping[str, Any]], infos: Any = None, slots: Any = None):
        """The learner's argmax actions, without advancing any state."""
        return self.learner.peek(observations, infos, slots)

    # ------------------------------------------------------------------ recording
    def take(self) -> list[Trajectory]:
        """The trajectories finished so far and those still open (closed now); clears both."""
        self._close(list(self._open))
        out, self.finished = self.finished, []
        return out

    def _rng(self, s: int) -> np.random.Generator:
        if s not in self._rngs:
            self._rngs[s] = np.random.default_rng([23, self.seed & 0xFFFFFFFF, 0])
        return self._rngs[s]

    def _record(self, s: int, obs: Mapping[str, Any], action: int, label: int, expert: bool) -> None:
        tr = self._open.setdefault(s, Trajectory())
        target, dialog = str(obs.get("target", "")), str(obs.get("dialog", ""))
        last = tr.segments[-1] if tr.segments else None
        if last is None or (last.target, last.dialog) != (target, dialog):
            st = np.asarray(obs["state"], dtype=np.float64)
            views = _kept(obs["observation"])
            seg = Segment(target, dialog, str(obs.get("tags", "")), views, float(st[2]), float(st[3]))
            tr.segments.append(seg)
        tr.target = target
        tr.moves.append(
            Move(
                segment=len(tr.segments) - 1,
                views=_kept(obs["observation"]),
                candidates=_kept(obs["candidates"]),
                state=np.array(obs["state"], dtype=np.float32),
                mask=np.array(obs["action_mask"], dtype=np.int8),
                action=int(action),
                label=int(label),
            )
        )
        tr.expert_moves += int(expert)

    def _close(self, slots: Iterable[int]) -> None:
        for s in slots:
            tr = self._open.pop(s, None)
            if tr is not None and tr.moves:
                self.finished.append(tr)


def _label(i: int, infos: Sequence[Mapping[str, Any]] | None) -> int:
    info = infos[i] if infos is not None else {}
    if "oracle_action" not in info:
        raise ValueError(
            "DaggerNavigator: the navigator's info has no 'oracle_action'; play it on the env's "
            "navigator infos (BatchRunner passes them)"
        )
    return int(info["oracle_action"])


class Replay:
    """The aggregate of labelled dialog states (DAgger's dataset D), the newest ``capacity`` kept.

    A unit is one :class:`Piece`: a dialog state and the moves made under it, the example the
    navigator is trained on (its decoder restarts at each dialog change, ``reset_on_dialog``).

    The pieces share their read-only arrays by content (a viewpoint's panorama, seen by many games, is
    kept once), so the replay, and its copy in a checkpoint (:meth:`pieces`, :meth:`load`: pickling
    keeps shared arrays shared), grows with the viewpoints visited rather than the moves made."""

    def __init__(self, capacity: int):
        self.items: deque[Piece] = deque(maxlen=max(1, int(capacity)))
        self._arrays: dict[tuple, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.items)

    def _shared(self, a: np.ndarray) -> np.ndarray:
        if a.flags.writeable:  # not ours to share
            return a
        key = (a.dtype.str, a.shape, hashlib.blake2b(a.tobytes(), digest_size=16).digest())
        return self._arrays.setdefault(key, a)

    def _add(self, piece: Piece) -> None:
        seg = dataclasses.replace(piece.segment, views=self._shared(piece.segment.views))
        moves = tuple(
            dataclasses.replace(m, views=self._shared(m.views), candidates=self._shared(m.candidates))
            for m in piece.moves
        )
        self.items.append(Piece(piece.target, seg, moves))

    def extend(self, trajectories: Iterable[Trajectory]) -> None:
        for tr in trajectories:
            for piece in tr.pieces():
                self._add(piece)

    def pieces(self) -> list[Piece]:
        """The pieces, oldest first (what :meth:`load` takes back)."""
        return list(self.items)

    def load(self, pieces: Iterable[Piece]) -> None:
        """Append saved pieces (unpickled: their arrays are made read-only again, and shared)."""
        for piece in pieces:
            for a in (piece.segment.views, *(x for m in piece.moves for x in (m.views, m.candidates))):
                a.flags.writeable = False
            self._add(piece)

    def moves(self) -> int:
        return sum(len(p.moves) for p in self.items)

    def sample(self, rng: np.random.Generator, n: int) -> list[Piece]:
        """``n`` pieces drawn uniformly with replacement."""
        idx = rng.integers(len(self.items), size=n)
        return [self.items[int(i)] for i in idx]
