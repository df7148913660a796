"""The guide's look-ahead, fast: the next steps of the shortest path from a viewpoint, as the JSON the
guide observes (:meth:`gameplay.state.GameState.guide_path_text`), built once per viewpoint of a game
(:class:`LookaheadPlan`) so that a new heading costs a few string joins."""

from __future__ import annotations

import json
import math
import weakref
from dataclasses import dataclass
from typing import Any

from scenarios.graph import wrap_angle
from scenarios.scene import Scene

__all__ = ["LookaheadPlan", "turn_word", "make_plan", "edge_info", "edge_json", "JSON"]

JSON = json.JSONEncoder(separators=(",", ":"))
_json_str = json.encoder.encode_basestring_ascii  # a str as json.dumps writes it (ensure_ascii)
#: Per-house caches, keyed by the graph (weakly: they go with their house).
#: graph -> {(a, b): (heading, (viewpoint id, goal-independent facts of the step a -> b))}
_EDGE_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
#: graph -> {(a, b): the JSON fragments of the look-ahead step a -> b (:func:`edge_json`)}
_EDGE_JSON: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def turn_word(rel_heading: float) -> str:
    """Name a relative heading (radians, + = clockwise = right): straight, slightly left, left, around..."""
    d = math.degrees(wrap_angle(rel_heading))
    a = abs(d)
    side = "right" if d > 0 else "left"
    if a < 30:
        return "straight"
    if a < 60:
        return f"slightly {side}"
    if a < 135:
        return side
    return "around"


@dataclass(frozen=True, eq=False)  # hashed by identity: one plan per viewpoint and game
class LookaheadPlan:
    """What the guide's look-ahead from one viewpoint holds whatever the navigator's heading: the
    shortest path's next steps (the turn of each after the first is relative to the step before) and
    the JSON of :meth:`GameState.guide_path_text` in pieces around the first step's turn, the one part
    that depends on the heading. Built once per viewpoint of a game; a new heading costs a few string
    joins instead of the path, the room lookups and a JSON encoding."""

    steps: tuple[tuple[float, str, dict, bool], ...]
    "per step: its absolute heading, its viewpoint id, its goal-independent facts, whether it is in the goal region"
    rels: tuple[float, ...]
    "the turn (radians) of each step after the first from the heading of the step before"
    head: str
    "the JSON before the first step"
    first_json: tuple[str, str]
    "the first step's JSON before its turn word and after its ``rel_heading``"
    tail: str
    "the JSON after the first step"

    def first_rel(self, heading: float) -> float:
        """The first step's turn (radians) from ``heading`` (there must be a step)."""
        return float(wrap_angle(self.steps[0][0] - heading))

    def step_dicts(self, first_rel: float) -> list[dict]:
        """The steps as :meth:`GameState.lookahead_steps` gives them (fresh dicts)."""
        out = []
        for (_, vid, static, in_goal), rel in zip(self.steps, (first_rel, *self.rels)):
            step = {"viewpoint": vid, "turn": turn_word(rel), "rel_heading": round(rel, 4)}
            step.update(static)
            step["in_goal"] = in_goal
            out.append(step)
        return out

    def text(self, first_rel: float | None) -> str:
        """``json.dumps({"here": ..., "steps": ...}, separators=(",", ":"))`` with this first turn
        (None when there are no steps)."""
        if first_rel is None:
            return self.head + self.tail
        before, after = self.first_json
        return self.head + _step_json(before, first_rel, after) + self.tail


def _json_float(x: float) -> str:
    """A float as ``json.dumps`` writes it."""
    if x != x:
        return "NaN"
    if x in (math.inf, -math.inf):
        return "Infinity" if x > 0 else "-Infinity"
    return float.__repr__(x)


def _step_json(before: str, rel: float, after: str) -> str:
    """One look-ahead step's JSON from its fragments (:func:`edge_json`) and its turn."""
    return before + _json_str(turn_word(rel)) + ',"rel_heading":' + _json_float(round(rel, 4)) + after


def edge_info(scene: Scene, a: int, b: int) -> tuple[float, tuple[str, dict]]:
    """Heading and the goal-independent facts of the step a -> b (cached per house)."""
    g = scene.graph
    cache = _EDGE_CACHE.setdefault(g, {})
    hit = cache.get((a, b))
    if hit is None:
        dz = float(g.positions[b, 2] - g.positions[a, 2])
        vid = g.ids[b]
        static = {
            "stairs": "up" if dz > 1.0 else ("down" if dz < -1.0 else ""),
            "distance": round(float(g.dist[a, b]), 3),
            "room": scene.room_name(vid),
            "objects": list(scene.room_objects(vid)),
        }
        hit = cache[(a, b)] = (float(g.heading[a, b]), (vid, static))
    return hit


def edge_json(scene: Scene, a: int, b: int) -> tuple[str, str]:
    """The JSON of the step a -> b around its turn and its ``in_goal`` value: ``'{"viewpoint":ID,"turn":'``
    and ``',"stairs":...,"objects":[...],"in_goal":'`` (cached per house)."""
    cache = _EDGE_JSON.setdefault(scene.graph, {})
    hit = cache.get((a, b))
    if hit is None:
        _, (vid, static) = edge_info(scene, a, b)
        facts = JSON.encode(static)[1:-1]  # the dict's items, without its braces
        hit = cache[(a, b)] = ('{"viewpoint":' + _json_str(vid) + ',"turn":', "," + facts + ',"in_goal":')
    return hit


def make_plan(scene: Scene, path: list[int], in_goal: Any, here: dict) -> LookaheadPlan:
    """The plan of the shortest-path steps ``path`` (node indices, the viewpoint first); ``in_goal``
    flags the goal region's nodes, ``here`` is the JSON's ``"here"`` object."""
    steps, rels, jsons, heading = [], [], [], 0.0
    first_json = ("", "")
    for a, b in zip(path[:-1], path[1:]):
        h, (vid, static) = edge_info(scene, a, b)
        goal = bool(in_goal[b])
        before, after = edge_json(scene, a, b)
        after += "true}" if goal else "false}"
        if steps:
            rel = float(wrap_angle(h - heading))
            rels.append(rel)
            jsons.append("," + _step_json(before, rel, after))
        else:
            first_json = (before, after)
        steps.append((h, vid, static, goal))
        heading = h
    head = '{"here":' + JSON.encode(here) + ',"steps":['
    return LookaheadPlan(tuple(steps), tuple(rels), head, first_json, "".join(jsons) + "]}")
