"""Scripted navigators (numpy only): random, oracle (the shortest path, from the env's infos) and
dialog-following (reads the guide's answers with :func:`agents.scripted.language.parse_plan`)."""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agents.scripted.common import (
    SlotPolicy,
    _as_bool,
    _as_float,
    _as_int,
    action_space_of,
    ask_action,
    make_rng,
    stop_action,
)
from agents.scripted.language import (
    LONG_STEP_M,
    TURN_ANGLES,
    direction_word,
    parse_answers,
    parse_plan,
    parse_tags,
)
from gameplay.state import (
    FORWARD_CONE,
    T_DOWN,
    T_FORWARD,
    T_LEFT,
    T_RIGHT,
    T_UP,
    TURN,
    TURN_STEP,
    VIEWPOINT,
    turn_word,
)
from scenarios.graph import wrap_angle

__all__ = ["RandomNavigator", "OracleNavigator", "FollowerNavigator"]


def _direction_group(rel: float) -> str:
    """The tag group ("ahead", "left", "behind"...) of a heading relative to the current view."""
    w = turn_word(rel)
    return "ahead" if w == "straight" else ("behind" if w == "around" else w)


def _mixed(n: int, legal: Sequence[int], action: int, confidence: float) -> np.ndarray:
    """``confidence`` on ``action``, the rest spread evenly over the other legal actions."""
    p = np.zeros(n, dtype=np.float64)
    others = [a for a in legal if a != action]
    if not others:
        p[action] = 1.0
        return p
    p[action] = confidence
    p[others] = (1.0 - confidence) / len(others)
    return p


class RandomNavigator(SlotPolicy):
    """Uniform over the legal moves, never asks; stops with probability ``stop_prob`` (or when it
    cannot move)."""

    salt = 1

    def __init__(
        self, seed_offset: int | str = 0, stop_prob: float | str = 0.05, action_space: str | None = None
    ):
        super().__init__(seed_offset)
        self.stop_prob = _as_float(stop_prob, "stop_prob")
        if not 0.0 <= self.stop_prob <= 1.0:
            raise ValueError(f"stop_prob must be in [0, 1], not {self.stop_prob}")
        self.action_space = action_space

    def _moves(self, obs: Mapping[str, Any]) -> tuple[int, list[int]]:
        space = action_space_of(obs, self.action_space)
        mask = np.asarray(obs["action_mask"])
        if space == VIEWPOINT:
            moves = [int(a) for a in np.flatnonzero(mask[2:]) + 2]
        else:
            moves = [a for a in (T_LEFT, T_RIGHT, T_UP, T_DOWN, T_FORWARD) if mask[a]]
        return stop_action(space), moves

    def _draw(self, obs: Mapping[str, Any], rng: np.random.Generator) -> int:
        stop, moves = self._moves(obs)
        if not moves or rng.random() < self.stop_prob:
            return stop
        return moves[int(rng.integers(len(moves)))]

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[int]:
        slots = self.slots_of(observations, slots)
        return [self._draw(o, self.slot_state(s)) for o, s in zip(observations, slots)]

    def peek(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[int]:
        """The actions ``act`` would return now, without advancing any state."""
        slots = self.slots_of(observations, slots)
        return [self._draw(o, copy.deepcopy(self.slot_state(s))) for o, s in zip(observations, slots)]

    def action_probs(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> np.ndarray:
        """(B, A) probabilities of the actions (0 for illegal ones and ASK)."""
        rows = []
        for o in observations:
            stop, moves = self._moves(o)
            p = np.zeros(len(o["action_mask"]), dtype=np.float64)
            if moves:
                p[stop] = self.stop_prob
                p[moves] = (1.0 - self.stop_prob) / len(moves)
            else:
                p[stop] = 1.0
            rows.append(p)
        return np.stack(rows) if rows else np.zeros((0, 0))


class OracleNavigator:
    """Follows the shortest path to the closest goal viewpoint: plays ``info["oracle_action"]``
    (privileged information the env gives the navigator). Never asks."""

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Nothing to reset (the oracle has no state)."""

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[int]:
        if infos is None or len(infos) != len(observations):
            raise ValueError(
                "OracleNavigator needs the navigator's infos (with 'oracle_action') for each observation"
            )
        out = []
        for info in infos:
            if not isinstance(info, Mapping) or "oracle_action" not in info:
                raise ValueError(
                    f"OracleNavigator: info has no 'oracle_action' (got keys {sorted(info or {})}); "
                    "the oracle only works with the game env's navigator infos"
                )
            out.append(int(info["oracle_action"]))
        return out

    def peek(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[int]:
        """Same as :meth:`act` (the oracle has no state)."""
        return self.act(observations, infos, slots)

    def action_probs(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> np.ndarray:
        """One-hot on the oracle action."""
        acts = self.act(observations, infos, slots)
        p = np.zeros((len(acts), len(observations[0]["action_mask"]) if acts else 0))
        p[np.arange(len(acts)), acts] = 1.0
        return p


@dataclass
class _FollowerState:
    rng: np.random.Generator
    answers_seen: int = 0
    plan: list[tuple[str, bool]] = field(default_factory=list)  # (turn word, far) still to follow
    stop_at_end: bool = False
    following: bool = False  # executing a guide plan (else exploring)
    ref: float | None = None  # absolute heading the next planned turn is relative to
    pos: np.ndarray = field(default_factory=lambda: np.zeros(3))  # dead-reckoned position (m)
    nodes: list[np.ndarray] = field(default_factory=list)  # visited positions
    visits: list[int] = field(default_factory=list)
    node: int = -1
    moves: int = 0
    pending: float | None = None  # turn-based: absolute heading of the move being turned toward


class FollowerNavigator(SlotPolicy):
    """Follows the guide's last answer; explores when it has no plan.

    Reads the last answer of ``obs["dialog"]`` with :func:`parse_directions` into a plan (turn words,
    stop at the end or not) and at each step moves to the candidate whose heading, relative to the
    heading of its previous move, best matches the next planned turn. With the plan consumed it stops
    when the answer said so. With no plan (no answer yet, plan used up, an answer without directions,
    or ``use_dialog=False``) it explores: it tracks where it has been (positions dead-reckoned from the
    candidates' geometry) and prefers unvisited neighbours roughly straight ahead or toward the target
    when it is in view; it stops when the target is seen ahead after ``min_steps`` moves, or after
    ``give_up`` navigation steps.

    In turn-based mode it turns (left/right, 30 degrees a step) until the chosen neighbour is the one
    FORWARD reaches, then goes forward. ``action_probs`` and ``peek`` are pure (no state change).
    """

    salt = 2

    def __init__(
        self,
        use_dialog: bool | str = True,
        seed_offset: int | str = 0,
        min_steps: int | str = 2,
        give_up: int | str = 30,
        action_space: str | None = None,
    ):
        super().__init__(seed_offset)
        self.use_dialog = _as_bool(use_dialog, "use_dialog")
        self.min_steps = _as_int(min_steps, "min_steps")
        self.give_up = _as_int(give_up, "give_up")
        self.action_space = action_space

    def new_state(self, seed: int) -> _FollowerState:
        return _FollowerState(rng=make_rng(seed, self.seed_offset, self.salt))

    # ------------------------------------------------------------------ public API
    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[int]:
        slots = self.slots_of(observations, slots)
        return [self._step(o, self.slot_state(s))[0] for o, s in zip(observations, slots)]

    def peek(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[int]:
        """The actions ``act`` would return now, without changing any state."""
        slots = self.slots_of(observations, slots)
        return [self._step(o, copy.deepcopy(self.slot_state(s)))[0] for o, s in zip(observations, slots)]

    def action_probs(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> np.ndarray:
        """(B, A) action probabilities (ASK and illegal actions 0), without changing any state:
        peaked when following a plan, spread when exploring or unsure whether to stop."""
        slots = self.slots_of(observations, slots)
        rows = [self._step(o, copy.deepcopy(self.slot_state(s)))[1] for o, s in zip(observations, slots)]
        return np.stack(rows) if rows else np.zeros((0, 0))

    # ------------------------------------------------------------------ decisions
    def _step(self, obs: Mapping[str, Any], st: _FollowerState) -> tuple[int, np.ndarray]:
        """Decide, updating ``st`` as if the action is taken; returns (action, probabilities)."""
        space = action_space_of(obs, self.action_space)
        mask = np.asarray(obs["action_mask"])
        stop = stop_action(space)
        heading = float(obs["state"][2])
        self._orient(obs, st, heading)
        cand = np.asarray(obs["candidates"], dtype=np.float64)
        turns, options = _reachable(cand, mask, space)
        legal = [int(a) for a in np.flatnonzero(mask) if a != ask_action(space)]
        if not options:
            return stop, _mixed(len(mask), legal, stop, 1.0)
        abs_h = heading + cand[:, 0]
        chosen, conf, probs_opt = self._choose(obs, st, cand, options, abs_h, space)
        if chosen is None:
            return stop, _mixed(len(mask), legal, stop, conf)
        action, probs = _over_actions(space, chosen, conf, probs_opt, options, turns, len(mask), legal)
        if space == VIEWPOINT or action == T_FORWARD:  # commit
            self._moved(st, cand[chosen], float(obs["state"][3]), float(abs_h[chosen]))
        else:
            st.pending = float(abs_h[chosen])
        return int(action), probs

    def _orient(self, obs: Mapping[str, Any], st: _FollowerState, heading: float) -> None:
        """Place the start node and the heading turns are relative to (once); read a new answer."""
        if st.node < 0:
            st.node = self._visit(st, st.pos)
        if st.ref is None:
            st.ref = heading
        if self.use_dialog:
            self._read_dialog(str(obs.get("dialog", "")), st, heading)

    def _choose(
        self,
        obs: Mapping[str, Any],
        st: _FollowerState,
        cand: np.ndarray,
        options: list[int],
        abs_h: np.ndarray,
        space: str,
    ) -> tuple[int | None, float | None, np.ndarray | None]:
        """Where to go: (candidate, confidence, None) to keep turning toward the pending move,
        (candidate, None, probabilities over ``options``) for a new choice, (None, confidence, None)
        to stop."""
        if space == TURN and st.pending is not None:
            near = [k for k in options if abs(wrap_angle(abs_h[k] - st.pending)) < 1e-3]
            if near:
                return near[0], 0.9, None
            st.pending = None
        if st.following and not st.plan:
            if st.stop_at_end:
                st.following = st.stop_at_end = False
                return None, 0.9, None
            st.following = False
        if st.following:
            logits = self._plan_logits(abs_h[options], cand[options, 2], st)
        else:
            if self._explore_stops(obs, st, float(obs["state"][0])):
                return None, 0.6, None
            logits = self._explore_logits(cand, options, abs_h, obs, st)
        return options[int(np.argmax(logits))], None, _softmax(logits)

    def _read_dialog(self, dialog: str, st: _FollowerState, heading: float) -> None:
        answers = parse_answers(dialog)
        if len(answers) < st.answers_seen:  # a new dialog without reset
            st.answers_seen = 0
        if len(answers) > st.answers_seen:
            st.answers_seen = len(answers)
            plan, stop = parse_plan(answers[-1])
            st.plan, st.stop_at_end = plan, stop
            st.following = bool(plan) or stop
            st.ref = heading
            st.pending = None

    @staticmethod
    def _plan_logits(abs_headings: np.ndarray, distances: np.ndarray, st: _FollowerState) -> np.ndarray:
        word, far = st.plan[0]
        rel = wrap_angle(abs_headings - st.ref)
        err = np.abs(wrap_angle(rel - TURN_ANGLES[word]))
        match = np.array([direction_word(r) == word for r in rel], dtype=np.float64)
        length = ((distances >= LONG_STEP_M) == far).astype(np.float64)
        return -err / (math.pi / 6) + 2.0 * match + 1.0 * length

    def _explore_stops(self, obs: Mapping[str, Any], st: _FollowerState, steps: float) -> bool:
        if steps >= self.give_up:
            return True
        target = str(obs.get("target", ""))
        return st.moves >= self.min_steps and target in parse_tags(str(obs.get("tags", ""))).get("ahead", [])

    def _explore_logits(
        self,
        cand: np.ndarray,
        options: list[int],
        abs_h: np.ndarray,
        obs: Mapping[str, Any],
        st: _FollowerState,
    ) -> np.ndarray:
        target = str(obs.get("target", ""))
        seen_at = {g for g, names in parse_tags(str(obs.get("tags", ""))).items() if target in names}
        elev = float(obs["state"][3])
        out = np.empty(len(options))
        for i, k in enumerate(options):
            node = self._find(st, st.pos + _displacement(cand[k], elev, float(abs_h[k])))
            visits = st.visits[node] if node >= 0 else 0
            turn = abs(wrap_angle(abs_h[k] - st.ref)) / (math.pi / 2)
            toward = 1.0 if _direction_group(cand[k, 0]) in seen_at else 0.0
            out[i] = -1.5 * visits - turn + toward
        return out + 0.05 * st.rng.random(len(options))

    # ------------------------------------------------------------------ position tracking
    @staticmethod
    def _find(st: _FollowerState, p: np.ndarray) -> int:
        for i, q in enumerate(st.nodes):
            if float(np.abs(q - p).max()) < 0.3:
                return i
        return -1

    def _visit(self, st: _FollowerState, p: np.ndarray) -> int:
        i = self._find(st, p)
        if i < 0:
            st.nodes.append(p.copy())
            st.visits.append(0)
            i = len(st.nodes) - 1
        st.visits[i] += 1
        return i

    def _moved(self, st: _FollowerState, row: np.ndarray, elev: float, abs_heading: float) -> None:
        st.pos = st.pos + _displacement(row, elev, abs_heading)
        st.node = self._visit(st, st.pos)
        st.ref = abs_heading
        st.moves += 1
        st.pending = None
        if st.following and st.plan:
            st.plan.pop(0)


def _reachable(cand: np.ndarray, mask: np.ndarray, space: str) -> tuple[dict[int, int | None], list[int]]:
    """(turns to each valid candidate (turn-based only), the candidates the navigator can go to now)."""
    valid = np.flatnonzero(cand[:, 3] > 0.5)
    if space != TURN:
        return {}, [int(k) for k in valid]
    rel_valid = cand[valid, 0]
    turns = {int(k): _turns_to(rel_valid, i) for i, k in enumerate(valid)}
    options = [k for k in turns if turns[k] is not None]
    if mask[T_FORWARD] == 0:  # the rules disagree with our reading: only turn, never forward
        options = [k for k in options if turns[k] != 0]
    return turns, options


def _over_actions(
    space: str,
    chosen: int,
    conf: float | None,
    probs_opt: np.ndarray | None,
    options: list[int],
    turns: dict[int, int | None],
    n_act: int,
    legal: list[int],
) -> tuple[int, np.ndarray]:
    """The action that heads for candidate ``chosen``, and the probabilities over the navigator's
    actions: ``conf`` on it (the rest spread over ``legal``), or ``probs_opt`` mapped from the options."""
    if space == VIEWPOINT:
        action, slots = 2 + chosen, [2 + k for k in options]
    else:
        first = {k: _turn_action(turns[k]) for k in options}
        action, slots = first[chosen], [first[k] for k in options]
    if probs_opt is None:
        return action, _mixed(n_act, legal, action, conf)
    probs = np.zeros(n_act)
    for a, p in zip(slots, probs_opt):
        probs[a] += p
    return action, probs


def _displacement(row: np.ndarray, camera_elevation: float, abs_heading: float) -> np.ndarray:
    """Metres moved going to a candidate row [rel heading, rel elevation, distance, valid]."""
    e = float(row[1]) + camera_elevation
    d = float(row[2])
    h = d * math.cos(e)
    return np.array([h * math.sin(abs_heading), h * math.cos(abs_heading), d * math.sin(e)])


def _softmax(x: np.ndarray) -> np.ndarray:
    z = np.exp(x - x.max())
    return z / z.sum()


def _turns_to(rel: np.ndarray, i: int) -> int | None:
    """Turn-based: the fewest 30-degree turns (+ = right) after which FORWARD reaches ``rel[i]``'s
    candidate (the rules pick the candidate nearest the view centre within 30 degrees, the first on
    ties), or None when no heading reaches it unambiguously."""
    order = sorted(range(-6, 7), key=lambda j: (abs(j), 0 if j * rel[i] >= 0 else 1))
    for j in order:
        r = np.abs(wrap_angle(rel - j * TURN_STEP))
        ri = r[i]
        if ri > FORWARD_CONE - 1e-4:
            continue
        ok = True
        for m in range(len(r)):
            if m == i:
                continue
            tie = abs(r[m] - ri) <= 1e-7
            if not (r[m] > ri + 1e-4 or (tie and m > i)):
                ok = False
                break
        if ok:
            return j
    return None


def _turn_action(j: int) -> int:
    return T_FORWARD if j == 0 else (T_RIGHT if j > 0 else T_LEFT)
