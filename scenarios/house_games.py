"""The games of a procedural house (:mod:`scenarios.procedural`, step 5): a target object in 2-3 rooms,
the goal one of those rooms, the start outside all of them and far from the goal.
"""

from __future__ import annotations

import math

import numpy as np

from scenarios.graph import NavGraph
from scenarios.house_layout import Room
from scenarios.scene import Game

__all__ = ["make_games"]


def make_games(
    seed: int,
    graph: NavGraph,
    vp_room: np.ndarray,
    rooms: list[Room],
    objs: dict[int, dict[str, np.ndarray]],
    n_games: int,
    rng: np.random.Generator,
) -> list[Game]:
    """Up to ``n_games`` games of house ``seed`` (fewer when too few starts are valid): a target object
    in 2-3 rooms, the goal region one of them; the start outside all of them, 4-35 hops from the goal,
    drawn with weight hops^3."""
    rooms_of: dict[str, list[int]] = {}
    for r in rooms:
        for name in sorted(objs[r.id]):
            rooms_of.setdefault(name, []).append(r.id)
    pairs = [
        (name, rid)
        for name, rids in sorted(rooms_of.items())
        if 2 <= len(rids) <= 3
        for rid in rids
        if rooms[rid].kind == "room"
    ]
    order = rng.permutation(len(pairs))
    pairs = [pairs[i] for i in order]
    if not pairs or n_games <= 0:
        return []
    hops = graph.hops
    used: set[tuple[str, int, int]] = set()
    games: list[Game] = []
    dead: set[int] = set()
    k = 0
    while len(games) < n_games and len(dead) < len(pairs):
        p = k % len(pairs)
        k += 1
        if p in dead:
            continue
        name, rid = pairs[p]
        goal = np.flatnonzero(vp_room == rid)
        outside = ~np.isin(vp_room, rooms_of[name])
        d = graph.dist[:, goal]
        closest = goal[np.argmin(d, axis=1)]
        h = hops[np.arange(len(vp_room)), closest].astype(np.int64)
        ok = outside & (h >= 4) & (h <= 35)
        for s in np.flatnonzero(ok):
            if (name, rid, int(s)) in used:
                ok[s] = False
        if not ok.any():
            dead.add(p)
            continue
        w = np.where(ok, h.astype(float) ** 3, 0.0)
        s = int(rng.choice(len(w), p=w / w.sum()))
        used.add((name, rid, s))
        ends = tuple(sorted(graph.ids[i] for i in goal))
        games.append(
            Game(
                game_id=f"proc:{seed}:{len(games)}",
                scan=graph.name,
                target=name,
                start=graph.ids[s],
                end_region=str(rid),
                end_panos=ends,
                start_heading=float(rng.uniform(0, 2 * math.pi)),
                source="procedural",
            )
        )
    return games
