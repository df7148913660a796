"""Baseline agents (numpy only): random, oracle and dialog-following navigators, a template guide and
questioner, and a random-answer guide.

Every policy is batched and keeps one state per *slot* (see :mod:`gameplay.policy`): ``reset(seeds,
slots)`` seeds a fresh state (and random generator) per slot, so results never depend on batching.

The template guide and the follower share a small language: each look-ahead step of the guide's
answer is one clause holding exactly one direction phrase (``straight``, ``slightly left``, ``left``,
``around``...), and the answer says ``stop`` only when the described path ends in the goal room.
:func:`parse_directions` reads it back (and reads human-like answers the same way).
"""

from __future__ import annotations

import copy
import json
import math
import re
import string
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gameplay.policy import reset_pairs, slot_ids
from gameplay.state import (
    ASK,
    FORWARD_CONE,
    STOP,
    T_ASK,
    T_DOWN,
    T_FORWARD,
    T_LEFT,
    T_RIGHT,
    T_STOP,
    T_UP,
    TURN,
    TURN_ACTIONS,
    TURN_STEP,
    VIEWPOINT,
    turn_word,
)
from scenarios.graph import wrap_angle

__all__ = [
    "RandomNavigator",
    "OracleNavigator",
    "FollowerNavigator",
    "TemplateGuide",
    "RandomAnswerGuide",
    "TemplateQuestioner",
    "SlotPolicy",
    "action_space_of",
    "ask_action",
    "stop_action",
    "parse_answers",
    "parse_directions",
    "parse_plan",
    "LONG_STEP_M",
    "direction_word",
    "parse_tags",
    "clean_text",
    "make_rng",
    "TURN_ANGLES",
    "DEFAULT_ANSWERS",
]

_MASK64 = (1 << 64) - 1
_PRINTABLE = frozenset(string.printable)
_MAX_UTTERANCE = 512

#: The angle (radians, + = right) each direction word of the guide stands for; the guide names a
#: relative heading by the nearest of these (:func:`direction_word`).
TURN_ANGLES: dict[str, float] = {
    "straight": 0.0,
    "slightly left": -math.pi / 4,
    "slightly right": math.pi / 4,
    "left": -math.pi / 2,
    "right": math.pi / 2,
    "sharp left": -3 * math.pi / 4,
    "sharp right": 3 * math.pi / 4,
    "around": math.pi,
}
_SYNONYMS = {"hard left": "sharp left", "hard right": "sharp right"}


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


def _turn_mask_matches(obs: Mapping[str, Any]) -> bool:
    mask = np.asarray(obs["action_mask"])
    cand = np.asarray(obs["candidates"], dtype=np.float64)
    elev = float(np.asarray(obs["state"])[3])
    rel = cand[cand[:, 3] > 0.5, 0]
    fwd = bool(len(rel)) and float(np.abs(rel).min()) <= FORWARD_CONE
    want = [1, 1, elev < TURN_STEP - 1e-6, elev > -TURN_STEP + 1e-6, fwd, 1]
    return len(mask) == len(TURN_ACTIONS) and [int(bool(m)) for m in mask[:6]] == [int(w) for w in want]


def _viewpoint_mask_matches(obs: Mapping[str, Any]) -> bool:
    mask = np.asarray(obs["action_mask"])
    n = int((np.asarray(obs["candidates"])[:, 3] > 0.5).sum())
    return bool(mask[STOP]) and bool(np.all(mask[2 : 2 + n] == 1)) and bool(np.all(mask[2 + n :] == 0))


def action_space_of(obs: Mapping[str, Any], action_space: str | None = None) -> str:
    """``"viewpoint"`` or ``"turn"``: the navigator action space a navigator observation belongs to.

    Told by the shapes (viewpoint selection has ``max_degree + 2`` actions, turn-based 7); when they
    agree (``max_degree == 5``) by which rules produce the mask. Pass ``action_space`` to skip this.
    """
    if action_space is not None:
        if action_space not in (VIEWPOINT, TURN):
            raise ValueError(f"action_space must be {VIEWPOINT!r} or {TURN!r}, not {action_space!r}")
        return action_space
    if "action_mask" not in obs:
        raise ValueError("not a navigator observation: it has no 'action_mask'")
    n, d = len(obs["action_mask"]), np.asarray(obs["candidates"]).shape[0]
    vp, tb = n == d + 2, n == len(TURN_ACTIONS)
    if vp != tb:
        return VIEWPOINT if vp else TURN
    if not vp:
        raise ValueError(f"action mask of length {n} fits neither action space (max_degree {d})")
    vp_ok, tb_ok = _viewpoint_mask_matches(obs), _turn_mask_matches(obs)
    if vp_ok != tb_ok:
        return VIEWPOINT if vp_ok else TURN
    raise ValueError(
        "cannot tell the action space from this observation (max_degree 5 gives 7 actions in both): "
        "pass action_space='viewpoint' or 'turn' to the policy"
    )


def ask_action(action_space: str) -> int:
    """The navigator's ASK action in that action space."""
    return ASK if action_space == VIEWPOINT else T_ASK


def stop_action(action_space: str) -> int:
    """The navigator's STOP action in that action space."""
    return STOP if action_space == VIEWPOINT else T_STOP


def parse_answers(dialog: str) -> list[str]:
    """The guide's answers in a dialog text (``"Q: ...\\nA: ...\\n"`` lines), oldest first."""
    return [line[3:] for line in dialog.split("\n") if line.startswith("A: ")]


_DIR_RE = re.compile(
    r"(?<!on your )(?<!on the )(?<!to your )(?<!all )"
    r"\b(slightly left|slightly right|sharp left|sharp right|hard left|hard right|left"
    r"|right(?!\s+(?:here|there|now|away|next to|in front|beside)\b)|around|straight)\b",
    re.IGNORECASE,
)
_STOP_RE = re.compile(r"(?<!don't )(?<!do not )(?<!not )\bstop\b", re.IGNORECASE)


_FAR_RE = re.compile(r"\b(long way|all the way)\b", re.IGNORECASE)
#: A step at least this long (metres) is "a long way" in the guide's answers.
LONG_STEP_M = 3.5


def parse_plan(answer: str) -> tuple[list[tuple[str, bool]], bool]:
    """Read a guide answer as ([(turn word, far), ...] in order, whether to stop at the end).

    ``far`` is set when the clause of that direction says "a long way" (a step of at least
    :data:`LONG_STEP_M` metres). Landmark phrases like "on your left" are not moves.
    """
    found = list(_DIR_RE.finditer(answer))
    steps = []
    for i, m in enumerate(found):
        end = found[i + 1].start() if i + 1 < len(found) else len(answer)
        word = m.group(1).lower()
        steps.append((_SYNONYMS.get(word, word), bool(_FAR_RE.search(answer, m.end(), end))))
    return steps, bool(_STOP_RE.search(answer))


def parse_directions(answer: str) -> tuple[list[str], bool]:
    """Read a guide answer as (turn words in order, whether to stop at the end).

    ``"Turn left, then go straight into the kitchen. The goal room is there, stop."`` gives
    ``(["left", "straight"], True)``.
    """
    steps, stop = parse_plan(answer)
    return [w for w, _ in steps], stop


def direction_word(rel_heading: float) -> str:
    """The guide's word for a relative heading (radians, + = right): the nearest of :data:`TURN_ANGLES`
    (straight within 22.5 degrees, slightly left/right, left/right, sharp left/right, around)."""
    d = math.degrees(float(wrap_angle(rel_heading)))
    a, side = abs(d), ("right" if d > 0 else "left")
    if a < 22.5:
        return "straight"
    if a < 67.5:
        return f"slightly {side}"
    if a < 112.5:
        return side
    if a < 157.5:
        return f"sharp {side}"
    return "around"


def parse_tags(tags: str) -> dict[str, list[str]]:
    """``"ahead: sofa, tv; left: fridge"`` -> ``{"ahead": ["sofa", "tv"], "left": ["fridge"]}``."""
    out: dict[str, list[str]] = {}
    for part in tags.split(";"):
        word, sep, names = part.partition(":")
        if sep:
            out[word.strip()] = [n.strip() for n in names.split(",") if n.strip()]
    return out


def clean_text(text: str, max_len: int = _MAX_UTTERANCE) -> str:
    """One line of printable text (whitespace runs become one space), cut at a word to ``max_len``."""
    text = str(text)
    if not text.isascii() or not text.isprintable():  # rare: replace what the env would refuse
        text = "".join(c if c in _PRINTABLE else " " for c in text)
    text = " ".join(text.split())
    if len(text) > max_len:
        cut = text[: max_len + 1].rsplit(" ", 1)[0] if " " in text[:max_len] else text[:max_len]
        text = cut[:max_len].rstrip()
    return text


def _article(name: str) -> str:
    return ("an " if name[:1].lower() in "aeiou" else "a ") + name


def _listing(items: Sequence[str]) -> str:
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def _direction_group(rel: float) -> str:
    """The tag group ("ahead", "left", "behind"...) of a heading relative to the current view."""
    w = turn_word(rel)
    return "ahead" if w == "straight" else ("behind" if w == "around" else w)


def _infos(infos: Sequence[Mapping[str, Any]] | None, n: int) -> list[Mapping[str, Any]]:
    return [{}] * n if infos is None else list(infos)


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


# ----------------------------------------------------------------------------- navigators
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
        n_act = len(mask)
        stop = stop_action(space)
        steps, heading = float(obs["state"][0]), float(obs["state"][2])
        if st.node < 0:
            st.node = self._visit(st, st.pos)
        if st.ref is None:
            st.ref = heading
        if self.use_dialog:
            self._read_dialog(str(obs.get("dialog", "")), st, heading)

        cand = np.asarray(obs["candidates"], dtype=np.float64)
        valid = np.flatnonzero(cand[:, 3] > 0.5)
        rel_valid = cand[valid, 0]
        if space == TURN:
            turns = {int(k): _turns_to(rel_valid, i) for i, k in enumerate(valid)}
            options = [k for k in turns if turns[k] is not None]
            if mask[T_FORWARD] == 0:  # the rules disagree with our reading: only turn, never forward
                options = [k for k in options if turns[k] != 0]
        else:
            turns = {}
            options = [int(k) for k in valid]
        legal = [int(a) for a in np.flatnonzero(mask) if a != ask_action(space)]
        if not options:
            return stop, _mixed(n_act, legal, stop, 1.0)
        abs_h = heading + cand[:, 0]

        chosen, conf = None, 0.9
        if space == TURN and st.pending is not None:
            near = [k for k in options if abs(wrap_angle(abs_h[k] - st.pending)) < 1e-3]
            chosen = near[0] if near else None
            if chosen is None:
                st.pending = None
        if chosen is None:
            if st.following and not st.plan:
                if st.stop_at_end:
                    st.following = st.stop_at_end = False
                    return stop, _mixed(n_act, legal, stop, 0.9)
                st.following = False
            if st.following:
                logits = self._plan_logits(abs_h[options], cand[options, 2], st)
            else:
                if self._explore_stops(obs, st, steps):
                    return stop, _mixed(n_act, legal, stop, 0.6)
                logits = self._explore_logits(cand, options, abs_h, obs, st)
            i = int(np.argmax(logits))
            chosen, probs_opt = options[i], _softmax(logits)
            conf = None
        else:
            probs_opt = None

        # probabilities over the navigator's actions
        if space == VIEWPOINT:
            action = 2 + chosen
            if probs_opt is None:
                probs = _mixed(n_act, legal, action, conf)
            else:
                probs = np.zeros(n_act)
                probs[[2 + k for k in options]] = probs_opt
        else:
            first = {k: _turn_action(turns[k]) for k in options}
            action = first[chosen]
            if probs_opt is None:
                probs = _mixed(n_act, legal, action, conf)
            else:
                probs = np.zeros(n_act)
                for k, p in zip(options, probs_opt):
                    probs[first[k]] += p

        # commit
        if space == VIEWPOINT or action == T_FORWARD:
            self._moved(st, cand[chosen], float(obs["state"][3]), float(abs_h[chosen]))
        else:
            st.pending = float(abs_h[chosen])
        return int(action), probs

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


# ----------------------------------------------------------------------------- guides
_STEP_PHRASES: dict[str, tuple[str, ...]] = {
    "straight": (
        "go straight",
        "walk straight ahead",
        "continue straight",
        "keep going straight",
        "head straight on",
    ),
    "slightly left": ("bear slightly left", "veer slightly left", "go slightly left"),
    "slightly right": ("bear slightly right", "veer slightly right", "go slightly right"),
    "left": ("turn left", "go left", "take a left", "make a left"),
    "right": ("turn right", "go right", "take a right", "make a right"),
    "sharp left": ("take a sharp left", "turn sharp left", "make a hard left"),
    "sharp right": ("take a sharp right", "turn sharp right", "make a hard right"),
    "around": ("turn around", "turn around and go back"),
}
_FAR = (" and go a long way", " and keep going a long way", " all the way")
_STAIRS = {
    "up": (" up the stairs", " and climb up the stairs"),
    "down": (" down the stairs", " and take the stairs down"),
}
_INTO = (" into {room}", " to {room}", " through the door into {room}")
_JOIN = (", then ", ". Then ", ", ", " and then ")
_GOAL_END = (
    "The goal room is there, stop.",
    "That is the goal room, stop there.",
    "You will find the {target} there, stop.",
    "Stop when you get there, that's the room with the {target}.",
)
_GOAL_END_LANDMARK = (
    "Stop by the {obj}, that's the goal room.",
    "You will see the {obj}. The goal room is there, stop.",
)
_NOT_YET = ("Then ask me again.", "Keep going from there.", "", "After that, ask me again.")
_LANDMARK = ("You will see the {obj}.", "You should see the {obj}.", "Look for the {obj}.")
_IN_GOAL = (
    "You're in the goal room, stop here.",
    "You are already in the goal room, stop here.",
    "This is the room with the {target}, stop here.",
)
_NO_PATH = ("Sorry, I can't see a way from here.",)


def _safe_word(name: str) -> bool:
    """A room or object name that cannot be mistaken for a direction or a stop."""
    return bool(name) and not _DIR_RE.search(name) and not _STOP_RE.search(name) and "unlabelled" not in name


def _room_phrase(room: str) -> str:
    return room if re.match(r"^(room|area) \d", room) else f"the {room}"


class TemplateGuide(SlotPolicy):
    """Answers from the look-ahead steps (``obs["path"]``) with direction and landmark templates.

    One clause per step (``"turn left"``, ``"go straight into the kitchen"``, ``"go straight up the
    stairs"``), joined with seeded variety; the answer ends with ``stop`` only when the path reaches
    the goal room, and is ``"You're in the goal room, stop here."`` (or a variant) inside it. Each
    step's direction is recoverable with :func:`parse_directions`.
    """

    salt = 3

    def __init__(self, seed_offset: int | str = 0, max_len: int | str = _MAX_UTTERANCE):
        super().__init__(seed_offset)
        self.max_len = _as_int(max_len, "max_len")

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        slots = self.slots_of(observations, slots)
        return [self.answer(o, self.slot_state(s)) for o, s in zip(observations, slots)]

    def answer(self, obs: Mapping[str, Any], rng: np.random.Generator) -> str:
        """The answer to one guide observation, drawing variety from ``rng``."""
        path = json.loads(obs["path"]) if isinstance(obs["path"], str) else obs["path"]
        target = clean_text(str(obs.get("target", "")), 64) or "target"
        here = path.get("here", {})
        pick = lambda options: options[int(rng.integers(len(options)))]  # noqa: E731
        if here.get("in_goal"):
            return clean_text(pick(_IN_GOAL).format(target=target), self.max_len)
        steps = list(path.get("steps", []))
        if not steps:
            return pick(_NO_PATH)
        for i, s in enumerate(steps):
            if s.get("in_goal"):
                steps, reached = steps[: i + 1], True
                break
        else:
            reached = False
        # draw every choice once, then write the longest version that fits
        dirs = [pick(_STEP_PHRASES[direction_word(float(s["rel_heading"]))]) for s in steps]
        stairs = [pick(_STAIRS[s["stairs"]]) if s.get("stairs") in _STAIRS else "" for s in steps]
        far = [pick(_FAR) if float(s.get("distance", 0.0)) >= LONG_STEP_M else "" for s in steps]
        into = [pick(_INTO) for _ in steps]
        joins = [pick(_JOIN) for _ in steps]
        last_objs = [o for o in steps[-1].get("objects", []) if _safe_word(o)]
        obj = clean_text(pick(last_objs), 64) if last_objs else ""
        if reached:
            end_tpl = pick(_GOAL_END_LANDMARK) if obj and rng.random() < 0.5 else pick(_GOAL_END)
        else:
            end_tpl = pick(_NOT_YET)
            if obj and rng.random() < 0.5:
                end_tpl = (pick(_LANDMARK) + " " + end_tpl).strip()
        ending = end_tpl.format(target=target, obj=obj)
        plain_ending = "Then stop." if reached else ""

        def write(n: int, rooms: bool, end: str) -> str:
            prev_room = here.get("room", "")
            parts = []
            for i in range(n):
                s = steps[i]
                clause = dirs[i] + stairs[i] + far[i]
                room = str(s.get("room", ""))
                if rooms and room != prev_room and _safe_word(room):
                    clause += into[i].format(room=_room_phrase(clean_text(room, 64)))
                prev_room = room
                parts.append(clause if i == 0 else joins[i] + clause)
            text = "".join(parts)
            text = text[:1].upper() + text[1:] + "."
            text = re.sub(r"\. (\w)", lambda m: ". " + m.group(1).upper(), text)
            return clean_text(f"{text} {end}".strip(), 10**6)

        for candidate in (write(len(steps), True, ending), write(len(steps), False, plain_ending)):
            if len(candidate) <= self.max_len:
                return candidate
        for n in range(len(steps) - 1, 0, -1):  # drop steps (and the stop) until it fits
            candidate = write(n, False, "")
            if len(candidate) <= self.max_len:
                return candidate
        return clean_text(dirs[0] + ".", self.max_len)


#: Plausible human-like guide answers, for the uninformative guide.
DEFAULT_ANSWERS: tuple[str, ...] = (
    "Go straight down the hallway.",
    "Turn left and go through the door.",
    "Turn right at the end of the hall.",
    "Turn around, you went the wrong way.",
    "Go upstairs and look in the bedrooms.",
    "Keep going, you are getting closer.",
    "It's in the room at the end of the hallway.",
    "Go back to the kitchen and take a left.",
    "Walk past the sofa and head toward the big window.",
    "Head into the bathroom next to the bedroom.",
    "You're close, it's in the next room.",
    "Go straight and then turn slightly right.",
    "Go down the stairs and walk toward the living room.",
    "Look for the door next to the painting.",
    "Sorry, I'm not sure. Try the other side of the house.",
    "Yes, keep going that way.",
)


class RandomAnswerGuide(SlotPolicy):
    """An uninformative guide: a random answer from a pool (default :data:`DEFAULT_ANSWERS`).

    ``answers`` is a list of strings, or a path to a text file (one answer a line) or a JSON list.
    """

    salt = 4

    def __init__(self, answers: Sequence[str] | str | None = None, seed_offset: int | str = 0):
        super().__init__(seed_offset)
        if answers is None:
            pool = list(DEFAULT_ANSWERS)
        elif isinstance(answers, str):
            pool = _read_answers(answers)
        else:
            pool = [str(a) for a in answers]
        pool = [clean_text(a) for a in pool]
        self.answers = [a for a in pool if a]
        if not self.answers:
            raise ValueError("RandomAnswerGuide: the answer pool is empty")

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        slots = self.slots_of(observations, slots)
        return [self.answers[int(self.slot_state(s).integers(len(self.answers)))] for s in slots]


def _read_answers(path: str) -> list[str]:
    from scenarios.errors import DataFileError

    p = Path(path).expanduser()
    if not p.is_file():
        raise DataFileError(p, "answer pool file not found")
    text = p.read_text(encoding="utf-8", errors="replace")
    if p.suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise DataFileError(p, f"not valid JSON ({exc})") from None
        if not isinstance(data, list) or not all(isinstance(a, str) for a in data):
            raise DataFileError(p, "expected a JSON list of answer strings")
        return data
    return [line for line in text.splitlines() if line.strip()]


# ----------------------------------------------------------------------------- questioner
class TemplateQuestioner(SlotPolicy):
    """Asks from a few templates conditioned on the target and what is in view (``obs["tags"]``)."""

    salt = 5

    def __init__(self, seed_offset: int | str = 0, max_len: int | str = _MAX_UTTERANCE):
        super().__init__(seed_offset)
        self.max_len = _as_int(max_len, "max_len")

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        slots = self.slots_of(observations, slots)
        return [self.question(o, self.slot_state(s)) for o, s in zip(observations, slots)]

    def question(self, obs: Mapping[str, Any], rng: np.random.Generator) -> str:
        """One question for one observation, drawing variety from ``rng``."""
        target = clean_text(str(obs.get("target", "")), 64) or "goal"
        tags = parse_tags(str(obs.get("tags", "")))
        ahead = [t for t in tags.get("ahead", []) if t != target]
        seen = [(d, t) for d, names in tags.items() for t in names if t != target]
        options = [
            f"Which way should I go to find the {target}?",
            f"Where is the {target}?",
            "Where should I go next?",
        ]
        if ahead:
            k = min(len(ahead), 2)
            names = [ahead[i] for i in sorted(rng.choice(len(ahead), size=k, replace=False))]
            options.append(f"I see {_listing([_article(n) for n in names])} ahead. Where is the {target}?")
        if seen:
            d, t = seen[int(rng.integers(len(seen)))]
            where = "ahead of me" if d == "ahead" else ("behind me" if d == "behind" else f"on my {d}")
            options.append(f"Should I go toward the {t} {where}?")
        if any(target in names for names in tags.values()):
            options.append(f"I can see {_article(target)}. Is it in the goal room?")
        return clean_text(options[int(rng.integers(len(options)))], self.max_len)
