"""What each role observes of a game: the observation dicts of :class:`gameplay.env.raw_env`, built by a
plain class so that code playing bare :class:`~gameplay.state.GameState` games (the fine-tuning
trainer's lockstep rollouts) sees exactly what the env shows.

The navigator and questioner see the 36 per-view features, the relative candidates, the tags by
direction, ``state`` = (steps, questions, heading, elevation), the target and the dialog; the navigator
also gets ``action_mask`` and ``action_space``. The guide sees its look-ahead steps as numbers
(``lookahead`` x (relative heading, stairs, distance, in goal, valid)), the target, the dialog, the
question and the look-ahead path as text. The arrays are memoised per decision point and read-only.

With ``guide_blind`` the guide is not told where the navigator is. Its observation adds ``phase``
(``"locate"``: say where the navigator is; ``"answer"``: answer), ``belief`` (the viewpoint it
located, in the answer phase), ``scan``, ``start`` (the start viewpoint) and ``house``
(:func:`house_text`: the house's viewpoints, rooms, edges and object tags by heading); the look-ahead
(``observation``, ``path``) is the one from the believed viewpoint in the answer phase, and empty while
it locates. The questioner also gets ``room`` (the navigator's room) and ``moves`` (the moves since
the last answer), so that it can describe where the navigator is.
"""

from __future__ import annotations

import json
import weakref
from typing import Any

import numpy as np

from gameplay.state import GameConfig, GameState, LookaheadPlan
from scenarios.scene import Scene

__all__ = ["Observer", "house_text", "EMPTY_PATH"]

#: The blind guide's look-ahead text while it locates (no viewpoint to plan from yet).
EMPTY_PATH = '{"here":{},"steps":[]}'
#: a scene's graph -> the scene's :func:`house_text`
_HOUSE_TEXT: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def house_text(scene: Scene) -> str:
    """The house as a blind guide sees it, JSON (built once per house): ``scan``; per viewpoint, in
    graph order, ``viewpoints`` (ids), ``rooms`` (room names), ``positions`` (x, y, z metres),
    ``neighbours`` (indices into ``viewpoints``) and ``views`` (12 lists, one per absolute heading
    ``h * 30`` degrees, of the object tags seen that way at any elevation, as indices into ``tags``,
    the house's sorted tag names)."""
    text = _HOUSE_TEXT.get(scene.graph)
    if text is None:
        g = scene.graph
        columns = [[sorted(set().union(*views[h::12])) for h in range(12)] for views in scene.view_tags]
        tags = sorted({t for row in columns for col in row for t in col})
        index = {t: i for i, t in enumerate(tags)}
        text = _HOUSE_TEXT[scene.graph] = json.dumps(
            {
                "scan": scene.name,
                "viewpoints": list(g.ids),
                "rooms": [scene.room_name(v) for v in g.ids],
                "positions": [[round(float(x), 3) for x in row] for row in g.positions],
                "neighbours": [[int(j) for j in g.adj[i]] for i in range(len(g))],
                "tags": tags,
                "views": [[[index[t] for t in col] for col in row] for row in columns],
            },
            separators=(",", ":"),
        )
    return text


class Observer:
    """Builds the observation of any role at any :class:`GameState` of games with these ``features``
    and ``config``; one observer may serve many games at once (its caches are keyed by place)."""

    def __init__(self, features: Any, config: GameConfig):
        self.features = features
        self.config = config
        self._cache: dict[tuple, tuple[np.ndarray, str, np.ndarray]] = {}
        self._guide_cache: dict[tuple, tuple[np.ndarray, str]] = {}
        # a plan -> the numbers of its later steps, and its first step's numbers after the turn
        self._plan_rows: dict[LookaheadPlan, tuple[np.ndarray, tuple[float, ...] | None]] = {}
        self._empty: np.ndarray | None = None  # the blind guide's look-ahead numbers while it locates

    def observe(self, st: GameState, agent: str) -> dict:
        """The observation dict of ``agent`` ("navigator", "questioner" or "guide") at ``st``."""
        if agent == "guide":
            return self._guide_obs(st)
        key = (st.game.scan, st.pos, st.heading, st.elevation)
        cached = self._cache.get(key)
        if cached is None:
            cached = (
                st.relative_candidates(),
                st.tags_by_direction(),
                self.features.views(st.game.scan, st.viewpoint),
            )
            cached[0].flags.writeable = False
            if len(self._cache) > 50_000:
                self._cache.clear()
            self._cache[key] = cached
        obs = {
            "observation": cached[2],
            "candidates": cached[0],
            "state": np.array([st.steps, st.turns, st.heading, st.elevation], dtype=np.float32),
            "target": st.game.target,
            "dialog": st.dialog_text,
            "tags": cached[1],
        }
        if agent == "navigator":
            obs["action_mask"] = st.action_mask()
            obs["action_space"] = self.config.action_space
        elif self.config.guide_blind:  # the questioner tells a guide that cannot see where it is
            obs["room"] = st.scene.room_name(st.viewpoint)
            obs["moves"] = st.moves_since_answer
        return obs

    def clear(self) -> None:
        """Drop the memoised arrays."""
        self._cache.clear()
        self._guide_cache.clear()
        self._plan_rows.clear()

    def lookahead(self, st: GameState, pos: int | None = None) -> tuple[np.ndarray, str]:
        """The guide's look-ahead (numbers, JSON) from the navigator's viewpoint, or from node ``pos``
        with the navigator's heading (memoised per place)."""
        pos = st.pos if pos is None else pos
        key = (st.game.game_id, pos, st.heading)
        cached = self._guide_cache.get(key)
        if cached is None:
            if len(self._guide_cache) > 20_000:
                self._guide_cache.clear()
            cached = self._guide_cache[key] = self._guide_numbers(st, pos)
        return cached

    def _guide_obs(self, st: GameState) -> dict:
        if self.config.guide_blind:
            return self._blind_guide_obs(st)
        cached = self.lookahead(st)
        return {
            "observation": cached[0],
            "target": st.game.target,
            "dialog": st.dialog_text,
            "question": st.question,
            "path": cached[1],
        }

    def _blind_guide_obs(self, st: GameState) -> dict:
        """The guide's observation when it does not see the navigator (see the module's docstring)."""
        if st.belief is None:  # locating: nothing to plan from yet
            if self._empty is None:
                self._empty = np.zeros((self.config.lookahead, 5), dtype=np.float32)
                self._empty.flags.writeable = False
            numbers, path, belief = self._empty, EMPTY_PATH, ""
        else:
            (numbers, path), belief = self.lookahead(st, st.belief), st.graph.ids[st.belief]
        return {
            "observation": numbers,
            "target": st.game.target,
            "dialog": st.dialog_text,
            "question": st.question,
            "path": path,
            "phase": st.guide_step,
            "belief": belief,
            "scan": st.game.scan,
            "start": st.game.start,
            "house": house_text(st.scene),
        }

    def _guide_numbers(self, st: GameState, pos: int | None = None) -> tuple[np.ndarray, str]:
        """The look-ahead numbers and JSON from node ``pos`` (default: the navigator's), with the
        navigator's heading: what does not depend on the heading comes from the plan memoised per
        viewpoint (:meth:`GameState.lookahead_plan`); only the first turn is new."""
        plan = st.lookahead_plan(pos)
        cached = self._plan_rows.get(plan)
        if cached is None:
            if len(self._plan_rows) > 20_000:
                self._plan_rows.clear()
            cached = self._plan_rows[plan] = self._rows(plan)
        rows, first = cached
        num = rows.copy()
        rel = None
        if first is not None:
            rel = plan.first_rel(st.heading)
            num[0] = (round(rel, 4), *first)
        num.flags.writeable = False
        return num, plan.text(rel)

    def _rows(self, plan: LookaheadPlan) -> tuple[np.ndarray, tuple[float, ...] | None]:
        """The numbers of the plan's steps after the first, and the first step's numbers after its turn."""
        num = np.zeros((self.config.lookahead, 5), dtype=np.float32)
        cols = [
            (_stairs(static), static["distance"], float(in_goal), 1.0) for _, _, static, in_goal in plan.steps
        ]
        for k, rel in enumerate(plan.rels, start=1):
            num[k] = (round(rel, 4), *cols[k])
        return num, (cols[0] if cols else None)


def _stairs(static: dict) -> float:
    """A step's stairs as a number: +1 up, -1 down, 0 level."""
    return {"up": 1.0, "down": -1.0}.get(static["stairs"], 0.0)
