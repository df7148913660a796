"""Procedural houses: the embedded default scenario set (nothing to download).

A procedural house imitates what the game needs from a Matterport3D scan with its CVDN annotations:
named rooms, a navigation graph whose statistics look like the real ones, objects in rooms, what each
of the 36 views of each viewpoint sees, and CVDN-style games whose target object is in 2-3 rooms (the
ambiguity that makes the Navigator ask).

How a house is made (all randomness from ``numpy.random.default_rng(seed)``, so a seed is a house):

1. Floor plan. A rectangular footprint is cut by a hallway (straight, stopping short of an open end
   block, or T-shaped with a second hallway); the remaining blocks are split recursively (guillotine
   cuts on a 0.5 m grid, rooms at least 2.5 m wide) until the house has ``n_rooms`` rooms. Some houses
   (``n_rooms >= 10``) get a second floor ~3 m up with the same hallways, joined by a stairwell. The
   plan is then flipped/rotated at random.
2. Rooms get types by size (living room, kitchen, bedroom, bathroom, closet, ...; upper floors are
   mostly bedrooms and bathrooms). Doors: every room opens on a hallway it touches (small rooms next to
   a bedroom may open into the bedroom instead); rooms that touch no hallway open on a connected
   neighbour; some extra doors and wide openings (kitchen/dining/living) are added.
3. Viewpoints on a jittered grid (cells of at most ``spacing`` metres) inside each room, camera height
   1.5 m above the floor; edges to grid neighbours, some diagonals and some longer lines of sight
   within a room, and through doors (nearest viewpoints on both sides). Stairs are a chain of three
   viewpoints (bottom, landing, top) with longer edges.
4. Objects from the CVDN vocabulary, drawn per room type from :data:`ROOM_OBJECTS`, each at a 3-D
   position in its room; objects are repeated across rooms until enough names are in 2-3 rooms.
   ``view_tags``: an object is seen from a viewpoint in the view (30 degree heading bucket x elevation
   -30/0/+30) that contains its direction, when it is in the same room, or in a room joined by a door
   and within :data:`SEE_THROUGH_DOOR_M` metres (a stand-in for line of sight).
5. Games: the target is an object in 2-3 rooms, the goal region one of those rooms, the end panoramas
   its viewpoints; the start is outside every room containing the target, 4-35 hops from the nearest
   goal viewpoint, drawn with weight hops^3 (far preferred; CVDN's median is 18 hops, these houses
   being smaller give a median of 8).

Figures (seeds 0-99 vs the 90 Matterport3D scans, :func:`house_statistics`, medians over houses):
viewpoints 94.5 vs 102; mean degree 3.97 vs 3.88; max degree 8 vs 9; mean edge length 2.13 m vs
2.13 m; rooms 10.5 vs 20.5 CVDN regions; 15 of the 100 houses have two floors. Generating the 100
houses takes about 1.3 s on one CPU core.

The steps live in their own modules: :mod:`scenarios.house_layout` (1-2), :mod:`scenarios.house_viewpoints`
(3), :mod:`scenarios.house_objects` (4) and :mod:`scenarios.house_games` (5); :func:`generate_house`
runs them in this order on one generator and assembles the :class:`~scenarios.scene.Scene`.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from scenarios.errors import ScenarioError
from scenarios.graph import NavGraph
from scenarios.house_games import make_games
from scenarios.house_layout import FLOOR_HEIGHT, Room, assign_types, floor_plan, make_doors, transform
from scenarios.house_objects import ROOM_OBJECTS, ROOM_TYPES, SEE_THROUGH_DOOR_M, place_objects, view_tags
from scenarios.house_viewpoints import CAMERA_HEIGHT, door_edges, viewpoints
from scenarios.scene import Scene

__all__ = [
    "ROOM_TYPES",
    "ROOM_OBJECTS",
    "SEE_THROUGH_DOOR_M",
    "CAMERA_HEIGHT",
    "FLOOR_HEIGHT",
    "generate_house",
    "house_statistics",
]


# ----------------------------------------------------------------------------- the house
def generate_house(
    seed: int,
    n_rooms: int | None = None,
    n_games: int = 8,
    spacing: float = 2.0,
    n_floors: int | None = None,
) -> Scene:
    """A procedural house (``kind="procedural"``, name ``proc-<seed>``), identical for the same arguments.

    Args:
        seed: the house; all randomness comes from ``numpy.random.default_rng(seed)``.
        n_rooms: rooms including hallways and stairs, at least 5 (8 with two floors); default 5-14
            drawn from the seed.
        n_games: how many games to define (fewer when the house has too few valid starts).
        spacing: largest distance between grid viewpoints inside a room, metres.
        n_floors: 1 or 2 (default: 2 for about a quarter of the houses with 10 or more rooms).
    """
    if spacing <= 0.5:
        raise ScenarioError(f"spacing must be > 0.5 m, got {spacing}")
    rng = np.random.default_rng(seed)
    n, n_floors = _house_size(n_rooms, n_floors, rng)
    rooms, plan, doors, floor_z = _plan(n, n_floors, rng)
    pos, vp_room, vp_floor, edges = viewpoints(rooms, plan, floor_z, spacing, rng)
    through_doors, door_adj = door_edges(doors, len(rooms), floor_z, pos, vp_room, vp_floor, rng)
    graph, pos, vp_room = _shuffled_graph(seed, pos, vp_room, edges + through_doors, rng)
    objs = place_objects(rooms, floor_z, rng, min_candidates=min(max(n_games, 1), 6))
    tags = _house_view_tags(rooms, objs, pos, vp_room, door_adj)
    games = make_games(seed, graph, vp_room, rooms, objs, n_games, rng)
    ids = graph.ids
    return Scene(
        name=graph.name,
        graph=graph,
        region_of={ids[k]: str(int(vp_room[k])) for k in range(len(ids))},
        region_label={str(r.id): r.type for r in rooms},
        region_objects={str(r.id): tuple(sorted(objs[r.id])) for r in rooms},
        view_tags=tags,
        games=games,
        kind="procedural",
        layout=_layout(rooms, doors, floor_z, plan),
    )


def _house_size(n_rooms: int | None, n_floors: int | None, rng: np.random.Generator) -> tuple[int, int]:
    """(rooms, floors) of the house: the arguments, or drawn when not given (the draws are made either
    way, so that a house does not change with them)."""
    n = int(rng.integers(5, 15)) if n_rooms is None else int(n_rooms)
    floors_draw = rng.random()
    if n_floors is None:
        n_floors = 2 if n >= 10 and floors_draw < 0.25 else 1
    if n_floors not in (1, 2):
        raise ScenarioError(f"n_floors must be 1 or 2, got {n_floors}")
    if n < (5 if n_floors == 1 else 8):
        raise ScenarioError(f"n_rooms={n} is too few for {n_floors} floor(s)")
    return n, n_floors


def _plan(
    n: int, n_floors: int, rng: np.random.Generator
) -> tuple[list[Room], dict, list[dict], list[float]]:
    """Steps 1-2: the rooms (typed), the plan's figures, the doors, and the height of each floor."""
    rooms, plan = floor_plan(n, n_floors, rng)
    transform(rooms, plan, rng)
    assign_types(rooms, n_floors, rng)
    doors = make_doors(rooms, n_floors, plan, rng)
    floor_z = [0.0] + [FLOOR_HEIGHT + float(rng.uniform(-0.2, 0.4)) for _ in range(n_floors - 1)]
    return rooms, plan, doors, floor_z


def _shuffled_graph(
    seed: int, pos: np.ndarray, vp_room: np.ndarray, edges: list[tuple[int, int]], rng: np.random.Generator
) -> tuple[NavGraph, np.ndarray, np.ndarray]:
    """The navigation graph, with the viewpoints in a random order so that ids say nothing about rooms;
    (graph, positions, room ids) in the new order."""
    perm = rng.permutation(len(pos))  # new index k holds old viewpoint perm[k]
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    pos, vp_room = pos[perm], vp_room[perm]
    edges = [(int(inv[a]), int(inv[b])) for a, b in edges]
    name = f"proc-{seed}"
    ids = [f"p{seed}-{k:03d}" for k in range(len(pos))]
    graph = NavGraph(name, ids, pos, edges, source=f"procedural:{seed}")
    if not np.isfinite(graph.dist[0]).all():
        raise ScenarioError(f"{name}: procedural graph is not connected (a generator bug)")
    return graph, pos, vp_room


def _house_view_tags(
    rooms: list[Room],
    objs: dict[int, dict[str, np.ndarray]],
    pos: np.ndarray,
    vp_room: np.ndarray,
    door_adj: np.ndarray,
) -> list[list[tuple[str, ...]]]:
    """What each view of each viewpoint sees of the objects ``objs`` (per room id: name -> position)."""
    obj_names: list[str] = []
    obj_rooms: list[int] = []
    obj_pos: list[np.ndarray] = []
    for r in rooms:
        for oname in sorted(objs[r.id]):
            obj_names.append(oname)
            obj_rooms.append(r.id)
            obj_pos.append(objs[r.id][oname])
    return view_tags(
        pos,
        vp_room,
        np.array(obj_pos).reshape(-1, 3),
        np.array(obj_rooms, dtype=np.int64),
        obj_names,
        door_adj,
    )


def _layout(rooms: list[Room], doors: list[dict], floor_z: list[float], plan: dict) -> dict:
    """The floor plan kept for rendering (:attr:`scenarios.scene.Scene.layout`)."""
    n_floors = len(floor_z)
    counts: dict[str, int] = {}
    layout_rooms = []
    for r in rooms:
        counts[r.type] = counts.get(r.type, 0) + 1
        label = r.type if counts[r.type] == 1 else f"{r.type} {counts[r.type]}"
        layout_rooms.append(
            {
                "id": str(r.id),
                "type": r.type,
                "name": label,
                "x0": r.x0,
                "y0": r.y0,
                "x1": r.x1,
                "y1": r.y1,
                "floor": r.floor,
            }
        )
    return {
        "rooms": layout_rooms,
        "doors": [
            {
                "x": d["x"],
                "y": d["y"],
                "floor": d["floor"],
                "rooms": tuple(str(i) for i in d["rooms"]),
                "wide": d["wide"],
            }
            for d in doors
        ],
        "floors": [{"index": f, "z": z} for f, z in enumerate(floor_z)],
        "stairs": [
            {"region": str(r.id), "x0": r.x0, "y0": r.y0, "x1": r.x1, "y1": r.y1, "floors": (0, n_floors - 1)}
            for r in rooms
            if r.kind == "stairs"
        ],
        "footprint": (0.0, 0.0, plan["width"], plan["depth"]),
        "hallway": plan["variant"],
    }


def house_statistics(scenes: Iterable[Scene]) -> dict[str, dict[str, float]]:
    """Summary of houses (procedural or real) for comparing them: per-house figures
    (viewpoints, mean degree over connected viewpoints, max degree, mean edge length, rooms, games)
    each as min / median / mean / max over houses, plus ``houses``: {"count": n}."""
    rows: dict[str, list[float]] = {
        k: [] for k in ("viewpoints", "mean_degree", "max_degree", "mean_edge_length", "rooms", "games")
    }
    for sc in scenes:
        st = sc.graph.stats()
        for k in ("viewpoints", "mean_degree", "max_degree", "mean_edge_length"):
            rows[k].append(float(st[k]))
        rows["rooms"].append(float(len(sc.region_label)))
        rows["games"].append(float(len(sc.games)))
    out: dict[str, dict[str, float]] = {"houses": {"count": float(len(rows["games"]))}}
    for k, v in rows.items():
        a = np.array(v) if v else np.zeros(1)
        out[k] = {
            "min": float(a.min()),
            "median": float(np.median(a)),
            "mean": float(a.mean()),
            "max": float(a.max()),
        }
    return out
