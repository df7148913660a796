"""What each role observes of a game: the observation dicts of :class:`gameplay.env.raw_env`, built by a
plain class so that code playing bare :class:`~gameplay.state.GameState` games (the fine-tuning
trainer's lockstep rollouts) sees exactly what the env shows.

The navigator and questioner see the 36 per-view features, the relative candidates, the tags by
direction, ``state`` = (steps, questions, heading, elevation), the target and the dialog; the navigator
also gets ``action_mask`` and ``action_space``. The guide sees its look-ahead steps as numbers
(``lookahead`` x (relative heading, stairs, distance, in goal, valid)), the target, the dialog, the
question and the look-ahead path as text. The arrays are memoised per decision point and read-only.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gameplay.state import GameConfig, GameState, LookaheadPlan

__all__ = ["Observer"]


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
        return obs

    def clear(self) -> None:
        """Drop the memoised arrays."""
        self._cache.clear()
        self._guide_cache.clear()
        self._plan_rows.clear()

    def _guide_obs(self, st: GameState) -> dict:
        key = (st.game.game_id, st.pos, st.heading)
        cached = self._guide_cache.get(key)
        if cached is None:
            if len(self._guide_cache) > 20_000:
                self._guide_cache.clear()
            cached = self._guide_cache[key] = self._guide_numbers(st)
        return {
            "observation": cached[0],
            "target": st.game.target,
            "dialog": st.dialog_text,
            "question": st.question,
            "path": cached[1],
        }

    def _guide_numbers(self, st: GameState) -> tuple[np.ndarray, str]:
        """The look-ahead numbers and JSON at ``st``: what does not depend on the heading comes from
        the plan memoised per viewpoint (:meth:`GameState.lookahead_plan`); only the first turn is new."""
        plan = st.lookahead_plan()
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
