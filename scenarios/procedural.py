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
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from scenarios.errors import ScenarioError
from scenarios.graph import NavGraph
from scenarios.scene import N_VIEWS, Game, Scene

__all__ = [
    "ROOM_TYPES",
    "ROOM_OBJECTS",
    "SEE_THROUGH_DOOR_M",
    "generate_house",
    "house_statistics",
]

#: Objects in a room joined by a door are seen from up to this distance (metres).
SEE_THROUGH_DOOR_M = 6.0
#: Camera height above the floor, as in Matterport3D viewpoints.
CAMERA_HEIGHT = 1.5
FLOOR_HEIGHT = 3.0
MIN_SIDE = 2.5  # narrowest room, metres
GRID = 0.5  # floor-plan coordinates are multiples of this
MIN_WALL_FOR_DOOR = 1.0

#: Room types and the objects each may hold, with the probability that a room of that type holds it.
#: Names are from the CVDN object vocabulary (``house_obj_regions.json``).
ROOM_OBJECTS: dict[str, tuple[tuple[str, float], ...]] = {
    "kitchen": (
        ("fridge", 0.9), ("stove", 0.8), ("sink", 0.85), ("microwave", 0.5), ("dishwasher", 0.4),
        ("faucet", 0.4), ("pot", 0.5), ("bowl", 0.35), ("plate", 0.25), ("papertowel", 0.4),
        ("trashcan", 0.4), ("stool", 0.45), ("bottle", 0.3), ("teapot", 0.15), ("clock", 0.2),
        ("plant", 0.15), ("vase", 0.15), ("basket", 0.1),
    ),
    "bathroom": (
        ("toilet", 0.9), ("sink", 0.85), ("towel", 0.8), ("toiletpaper", 0.6), ("faucet", 0.4),
        ("soap", 0.35), ("shampoo", 0.2), ("mat", 0.3), ("trashcan", 0.3), ("toiletbrush", 0.2),
        ("basin", 0.15), ("scale", 0.1), ("tissue", 0.2), ("bottle", 0.2), ("plant", 0.1), ("picture", 0.15),
    ),
    "bedroom": (
        ("bed", 0.95), ("nightstand", 0.8), ("lamp", 0.6), ("pillow", 0.6), ("dresser", 0.45),
        ("wardrobe", 0.3), ("chestofdrawer", 0.2), ("tv", 0.3), ("rug", 0.25), ("picture", 0.3),
        ("painting", 0.25), ("clock", 0.15), ("cushion", 0.2), ("book", 0.2), ("plant", 0.15),
        ("desk", 0.15), ("doll", 0.05), ("toy", 0.08), ("mat", 0.1),
    ),
    "living room": (
        ("sofa", 0.9), ("tv", 0.7), ("cushion", 0.5), ("lamp", 0.5), ("floorlamp", 0.15), ("rug", 0.4),
        ("fireplace", 0.4), ("plant", 0.45), ("vase", 0.35), ("painting", 0.4), ("picture", 0.3),
        ("bookcase", 0.25), ("book", 0.25), ("ottoman", 0.3), ("piano", 0.08), ("statue", 0.2),
        ("candle", 0.15), ("clock", 0.2), ("chandelier", 0.1), ("guitar", 0.05), ("photo", 0.2),
    ),
    "family room": (
        ("sofa", 0.85), ("tv", 0.7), ("cushion", 0.4), ("lamp", 0.4), ("pillow", 0.3), ("toy", 0.2),
        ("rug", 0.35), ("book", 0.25), ("bookcase", 0.3), ("plant", 0.3), ("ottoman", 0.3),
        ("guitar", 0.08), ("easel", 0.05), ("screen", 0.15), ("airconditioner", 0.1), ("fireplace", 0.2),
    ),
    "dining room": (
        ("chandelier", 0.45), ("plate", 0.4), ("bowl", 0.3), ("vase", 0.45), ("candle", 0.3),
        ("plant", 0.3), ("painting", 0.4), ("displaycase", 0.15), ("picture", 0.3), ("clock", 0.2),
        ("teapot", 0.1), ("rug", 0.3), ("stool", 0.15), ("statue", 0.1),
    ),
    "office": (
        ("desk", 0.9), ("computer", 0.5), ("screen", 0.4), ("lamp", 0.45), ("bookcase", 0.5),
        ("book", 0.5), ("telephone", 0.3), ("phone", 0.15), ("box", 0.3), ("trashcan", 0.35),
        ("plant", 0.25), ("clock", 0.2), ("picture", 0.25), ("chest", 0.15), ("watercooler", 0.05),
    ),
    "laundry room": (
        ("washingmachine", 0.9), ("clothesdryer", 0.6), ("basket", 0.5), ("bucket", 0.35),
        ("hanger", 0.3), ("sink", 0.35), ("towel", 0.4), ("ladder", 0.15), ("trashcan", 0.25),
        ("pipe", 0.2), ("soap", 0.25), ("heater", 0.15),
    ),
    "closet": (
        ("hanger", 0.6), ("shoe", 0.4), ("box", 0.45), ("coatrack", 0.15), ("basket", 0.25),
        ("chest", 0.25), ("wardrobe", 0.2), ("mat", 0.1), ("bucket", 0.1),
    ),
    "hallway": (
        ("painting", 0.5), ("picture", 0.45), ("photo", 0.3), ("plant", 0.35), ("vase", 0.25),
        ("sconce", 0.2), ("lamp", 0.2), ("rug", 0.3), ("mat", 0.2), ("firealarm", 0.25),
        ("fireextinguisher", 0.1), ("clock", 0.1), ("coatrack", 0.1), ("sign", 0.05), ("statue", 0.15),
        ("skylight", 0.1), ("chest", 0.1), ("heater", 0.1),
    ),
    "stairs": (
        ("painting", 0.35), ("picture", 0.3), ("photo", 0.2), ("plant", 0.2), ("sconce", 0.2),
        ("rug", 0.15), ("skylight", 0.15),
    ),
}  # fmt: skip
ROOM_TYPES: tuple[str, ...] = tuple(ROOM_OBJECTS)

#: Typical floor area (m^2) used to match room types to the rectangles of a plan (biggest to biggest).
_TYPICAL_AREA = {
    "living room": 32.0, "family room": 28.0, "dining room": 22.0, "kitchen": 20.0, "bedroom": 17.0,
    "office": 13.0, "laundry room": 8.0, "bathroom": 7.5, "closet": 4.0,
}  # fmt: skip
_SMALL_TYPES = ("closet", "bathroom", "laundry room")
# Which room types to use, in order of priority, for a one-floor house and for the floors of a two-floor one.
_PRIORITY_SINGLE = (
    "living room", "kitchen", "bathroom", "bedroom", "dining room", "bedroom", "office",
    "bathroom", "closet", "laundry room", "bedroom", "family room", "closet", "bathroom", "bedroom",
)  # fmt: skip
_PRIORITY_GROUND = (
    "living room", "kitchen", "dining room", "bathroom", "office", "family room", "laundry room",
    "closet", "bedroom", "bathroom", "closet",
)  # fmt: skip
_PRIORITY_UPPER = (
    "bedroom", "bathroom", "bedroom", "closet", "bedroom", "office", "bathroom", "closet", "bedroom",
    "laundry room", "family room",
)  # fmt: skip
#: Objects that any room may hold (used when repeating objects so that enough are in 2-3 rooms).
_GENERIC = (
    "plant",
    "vase",
    "painting",
    "picture",
    "photo",
    "lamp",
    "clock",
    "rug",
    "trashcan",
    "box",
    "basket",
    "mat",
)
_OPEN_PAIRS = {("dining room", "kitchen"), ("dining room", "living room"), ("kitchen", "living room")}
# Height of an object's centre above the floor (metres): (low, high) of a uniform draw.
_HEIGHT = {
    "chandelier": (2.4, 2.7), "skylight": (2.8, 3.0), "firealarm": (2.6, 2.8), "sconce": (1.8, 2.0),
    "airconditioner": (2.1, 2.4), "painting": (1.5, 1.9), "picture": (1.4, 1.8), "photo": (1.3, 1.7),
    "clock": (1.7, 2.0), "sign": (1.9, 2.2), "rug": (0.0, 0.05), "mat": (0.0, 0.05), "shoe": (0.05, 0.15),
    "scale": (0.02, 0.08), "toy": (0.1, 0.4), "bucket": (0.1, 0.3), "trashcan": (0.2, 0.4),
    "basket": (0.15, 0.5), "pool": (0.0, 0.1), "fireplace": (0.4, 0.8), "bed": (0.4, 0.6),
    "toilet": (0.3, 0.5), "ottoman": (0.2, 0.4),
}  # fmt: skip
_DEFAULT_HEIGHT = (0.4, 1.2)

# Intra-room edges beyond the 4-neighbour grid. Each room draws an openness o in [0, 1) (furniture
# blocks fewer lines of sight in open rooms); with it, diagonals (1, 1), skips (2, 0) and knight
# moves (2, 1) are kept with probability base + slope * o. Tuned so that the degree and edge-length
# statistics match the real scans (see the module docstring).
_EDGE_P = {"diagonal": (0.05, 0.55), "skip": (0.0, 0.35), "knight": (0.0, 0.2)}
_OPEN_TYPES = ("living room", "family room", "dining room", "kitchen", "hallway")


@dataclass
class _Room:
    id: int
    kind: str  # "room", "hallway" or "stairs"
    x0: float
    y0: float
    x1: float
    y1: float
    floor: int
    type: str = ""

    @property
    def area(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0)

    @property
    def w(self) -> float:
        return self.x1 - self.x0

    @property
    def h(self) -> float:
        return self.y1 - self.y0


def _snap(v: float) -> float:
    return round(v / GRID) * GRID


# ----------------------------------------------------------------------------- floor plan
def _split_blocks(
    blocks: list[tuple[float, float, float, float]], k: int, rng: np.random.Generator
) -> list[tuple[float, float, float, float]]:
    """Guillotine-split rectangles until there are k of them (or none can be split)."""
    leaves = list(blocks)
    while len(leaves) < k:
        sides = np.array([max(x1 - x0, y1 - y0) for x0, y0, x1, y1 in leaves])
        areas = np.array([(x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in leaves])
        ok = sides >= 2 * MIN_SIDE - 1e-9
        if not ok.any():
            break
        w = np.where(ok, areas**2, 0.0)
        i = int(rng.choice(len(leaves), p=w / w.sum()))
        x0, y0, x1, y1 = leaves.pop(i)
        horizontal_cut = (y1 - y0) > (x1 - x0) or ((y1 - y0) == (x1 - x0) and rng.random() < 0.5)
        lo, hi = (y0, y1) if horizontal_cut else (x0, x1)
        if hi - lo < 2 * MIN_SIDE - 1e-9:  # the longer side is the other one
            horizontal_cut = not horizontal_cut
            lo, hi = (y0, y1) if horizontal_cut else (x0, x1)
        if rng.random() < 0.4:  # a narrow strip (bathroom, closet, laundry) along one side
            strip = _snap(rng.uniform(MIN_SIDE, MIN_SIDE + 0.75))
            cut = lo + strip if rng.random() < 0.5 else hi - strip
        else:
            cut = _snap(rng.uniform(lo + MIN_SIDE, hi - MIN_SIDE))
        cut = min(max(cut, lo + MIN_SIDE), hi - MIN_SIDE)
        if horizontal_cut:
            leaves += [(x0, y0, x1, cut), (x0, cut, x1, y1)]
        else:
            leaves += [(x0, y0, cut, y1), (cut, y0, x1, y1)]
    return leaves


def _floor_plan(n_rooms: int, n_floors: int, rng: np.random.Generator) -> tuple[list[_Room], dict]:
    """Rooms (rectangles with kind and floor) of a house, before types and doors."""
    hw = float(rng.choice([2.0, 2.5]))  # hallway width
    stairs = n_floors > 1
    below_stairs = stairs and rng.random() < 0.6  # a small room behind the stairwell
    # Variants of the hallway: straight across, stopping short of an open end block, or a T.
    n_corr_opts = []
    for variant in ("straight", "end", "tee"):
        corridors = 2 if variant == "tee" else 1
        blocks = (2 if variant == "straight" else 3) + (1 if below_stairs else 0)
        leaves = n_rooms - corridors * n_floors - (1 if stairs else 0)
        per_floor = [leaves - leaves // 2, leaves // 2] if n_floors > 1 else [leaves]
        if min(per_floor) >= blocks:
            n_corr_opts.append((variant, per_floor))
    if not n_corr_opts:
        below_stairs = False
        leaves = n_rooms - n_floors - (1 if stairs else 0)
        per_floor = [leaves - leaves // 2, leaves // 2] if n_floors > 1 else [leaves]
        if min(per_floor) < 2:
            raise ScenarioError(f"n_rooms={n_rooms} is too few for {n_floors} floor(s)")
        n_corr_opts = [("straight", per_floor)]
    weights = np.array([{"straight": 1.0, "end": 1.0, "tee": 1.2}[v] for v, _ in n_corr_opts])
    variant, per_floor = n_corr_opts[int(rng.choice(len(n_corr_opts), p=weights / weights.sum()))]
    room_area = rng.uniform(20.0, 34.0)
    leaf_area = max(per_floor) * room_area
    # Depth of the blocks on both sides of the hallway, so that the footprint is not too elongated.
    inner = min(max(math.sqrt(leaf_area / rng.uniform(1.0, 2.0)), 8.5), 20.0)
    d_bot = max(_snap(inner * rng.uniform(0.4, 0.6)), 5.0 if below_stairs else 4.5)
    d_top = max(_snap(inner - d_bot), 4.0)
    depth = d_bot + hw + d_top
    end_w = _snap(rng.uniform(4.5, 7.0)) if variant == "end" else 0.0
    length = (leaf_area - end_w * depth) / (depth - hw)
    if variant == "tee":
        length += hw * d_top / (depth - hw)
    min_length = max(6.0, 2 * MIN_SIDE + hw if variant == "tee" else 0.0, 4.0 + MIN_SIDE if stairs else 0.0)
    length = max(_snap(length), min_length)
    width = length + end_w
    hy0, hy1 = d_bot, d_bot + hw
    corridors = [(0.0, hy0, length, hy1)]
    top = [(0.0, hy1, length, depth)]
    if variant == "tee":
        vx = _snap(rng.uniform(MIN_SIDE, length - hw - MIN_SIDE))
        corridors.append((vx, hy1, vx + hw, depth))
        top = [(0.0, hy1, vx, depth), (vx + hw, hy1, length, depth)]
    stair_rect = None
    bottom = [(0.0, 0.0, length, hy0)]
    if stairs:
        sw = 5.0 if length >= 5.0 + MIN_SIDE else 4.0
        sd = MIN_SIDE if below_stairs else d_bot
        stair_rect = (0.0, hy0 - sd, sw, hy0)
        bottom = [(sw, 0.0, length, hy0)] + ([(0.0, 0.0, sw, hy0 - sd)] if below_stairs else [])
    end = [(length, 0.0, width, depth)] if variant == "end" else []
    rooms: list[_Room] = []
    for f in range(n_floors):
        for c in corridors:
            rooms.append(_Room(len(rooms), "hallway", *c, floor=f, type="hallway"))
        if f == 0 and stair_rect is not None:
            rooms.append(_Room(len(rooms), "stairs", *stair_rect, floor=0, type="stairs"))
        for leaf in _split_blocks(bottom + top + end, per_floor[f], rng):
            rooms.append(_Room(len(rooms), "room", *leaf, floor=f))
    return rooms, {"width": width, "depth": depth, "stairs": stair_rect, "variant": variant}


def _transform(rooms: list[_Room], plan: dict, rng: np.random.Generator) -> None:
    """Flip and/or rotate the plan by a random symmetry of the rectangle (in place)."""
    fx, fy, swap = (bool(b) for b in rng.integers(0, 2, size=3))
    w, d = plan["width"], plan["depth"]

    def tr(x0: float, y0: float, x1: float, y1: float) -> tuple[float, float, float, float]:
        if fx:
            x0, x1 = w - x1, w - x0
        if fy:
            y0, y1 = d - y1, d - y0
        if swap:
            x0, y0, x1, y1 = y0, x0, y1, x1
        return x0, y0, x1, y1

    for r in rooms:
        r.x0, r.y0, r.x1, r.y1 = tr(r.x0, r.y0, r.x1, r.y1)
    if plan["stairs"] is not None:
        plan["stairs"] = tr(*plan["stairs"])
        plan["stairs_axis_x"] = not swap
        plan["stairs_flip"] = fx  # the flight ran along x; after a swap that axis is y
    if swap:
        plan["width"], plan["depth"] = d, w


def _assign_types(rooms: list[_Room], n_floors: int, rng: np.random.Generator) -> None:
    """Room types by floor and size: the chosen types sorted by typical area go to rooms sorted by area."""
    for f in range(n_floors):
        leaves = [r for r in rooms if r.floor == f and r.kind == "room"]
        prio = _PRIORITY_SINGLE if n_floors == 1 else (_PRIORITY_GROUND if f == 0 else _PRIORITY_UPPER)
        k = len(leaves)
        head = min(3, k)
        chosen = list(prio[:head])
        rest = list(prio[head:])
        while len(chosen) < k:
            if not rest:
                rest = list(prio)
            chosen.append(rest.pop(int(rng.integers(0, min(3, len(rest))))))
        noise = rng.uniform(0.75, 1.3, size=k)
        by_size = sorted(range(k), key=lambda i: -_TYPICAL_AREA[chosen[i]] * noise[i])
        order = sorted(range(k), key=lambda i: -leaves[i].area)
        alt = ("office", "family room", "bedroom") if n_floors > 1 and f == 0 else ("bedroom", "office")
        n_alt = 0
        for ri, ti in zip(order, by_size):
            t, area = chosen[ti], leaves[ri].area
            if t == "closet" and area > 9.0:
                t = "bathroom"
            if t in _SMALL_TYPES and area > 16.0:  # no small room left for it: a plausible big type
                t = alt[n_alt % len(alt)]
                n_alt += 1
            leaves[ri].type = t


# ----------------------------------------------------------------------------- doors
def _shared_wall(a: _Room, b: _Room) -> tuple[str, float, float, float] | None:
    """('v', x, y_lo, y_hi) or ('h', y, x_lo, x_hi) when a and b share a wall long enough for a door."""
    eps = 1e-6
    if abs(a.x1 - b.x0) < eps or abs(b.x1 - a.x0) < eps:
        lo, hi = max(a.y0, b.y0), min(a.y1, b.y1)
        if hi - lo >= MIN_WALL_FOR_DOOR - eps:
            return ("v", a.x1 if abs(a.x1 - b.x0) < eps else a.x0, lo, hi)
    if abs(a.y1 - b.y0) < eps or abs(b.y1 - a.y0) < eps:
        lo, hi = max(a.x0, b.x0), min(a.x1, b.x1)
        if hi - lo >= MIN_WALL_FOR_DOOR - eps:
            return ("h", a.y1 if abs(a.y1 - b.y0) < eps else a.y0, lo, hi)
    return None


def _door_point(wall: tuple[str, float, float, float], rng: np.random.Generator) -> tuple[float, float]:
    orient, c, lo, hi = wall
    t = float(rng.uniform(lo + 0.5, hi - 0.5)) if hi - lo > 1.0 else (lo + hi) / 2
    return (c, t) if orient == "v" else (t, c)


def _make_doors(rooms: list[_Room], n_floors: int, plan: dict, rng: np.random.Generator) -> list[dict]:
    """Doors between rooms so that every room is reachable; some extra doors and wide openings."""
    doors: list[dict] = []
    pairs_done: set[tuple[int, int]] = set()

    def add(a: _Room, b: _Room, wall: tuple, wide: bool = False) -> None:
        x, y = _door_point(wall, rng)
        doors.append({"x": x, "y": y, "floor": a.floor, "rooms": (a.id, b.id), "wide": wide})
        pairs_done.add((min(a.id, b.id), max(a.id, b.id)))

    for f in range(n_floors):
        on = [r for r in rooms if r.floor == f and r.kind != "stairs"]
        walls: dict[tuple[int, int], tuple] = {}
        for i, a in enumerate(on):
            for b in on[i + 1 :]:
                w = _shared_wall(a, b)
                if w is not None:
                    walls[(a.id, b.id)] = w
                    walls[(b.id, a.id)] = w

        def nbrs(r: _Room, on: list[_Room] = on, walls: dict = walls) -> list[_Room]:
            return [o for o in on if (r.id, o.id) in walls]

        corridors = [r for r in on if r.kind == "hallway"]
        for i, a in enumerate(corridors):  # hallways of a T meet
            for b in corridors[i + 1 :]:
                if (a.id, b.id) in walls:
                    add(a, b, walls[(a.id, b.id)], wide=True)
        connected = {r.id for r in corridors}
        leaves = [r for r in on if r.kind == "room"]
        for r in leaves:
            halls = [o for o in nbrs(r) if o.kind == "hallway"]
            if not halls:
                continue
            beds = [o for o in nbrs(r) if o.type == "bedroom"]
            if r.type in ("closet", "bathroom") and beds and rng.random() < 0.4:
                continue  # en-suite: opens into the bedroom below
            h = max(halls, key=lambda o: walls[(r.id, o.id)][3] - walls[(r.id, o.id)][2])
            add(
                r,
                h,
                walls[(r.id, h.id)],
                wide=r.type in ("living room", "family room") and rng.random() < 0.5,
            )
            connected.add(r.id)
        while len(connected) < len(on):
            progress = False
            for r in leaves:
                if r.id in connected:
                    continue
                cand = [o for o in nbrs(r) if o.id in connected]
                if not cand:
                    continue
                pref = [o for o in cand if o.type == "bedroom"] if r.type in ("closet", "bathroom") else []
                o = (pref or cand)[int(rng.integers(0, len(pref or cand)))]
                add(r, o, walls[(r.id, o.id)])
                connected.add(r.id)
                progress = True
            if not progress:  # cannot happen for a partition of a rectangle; guard anyway
                raise ScenarioError("procedural floor plan with an unreachable room")
        for i, a in enumerate(leaves):
            for b in leaves[i + 1 :]:
                key = (min(a.id, b.id), max(a.id, b.id))
                if (a.id, b.id) not in walls or key in pairs_done:
                    continue
                pair = tuple(sorted((a.type, b.type)))
                if pair in _OPEN_PAIRS and rng.random() < 0.7:
                    add(a, b, walls[(a.id, b.id)], wide=True)
                elif a.type not in _SMALL_TYPES and b.type not in _SMALL_TYPES and rng.random() < 0.15:
                    add(a, b, walls[(a.id, b.id)])
    stairs = [r for r in rooms if r.kind == "stairs"]
    if stairs:
        s = stairs[0]
        for f in range(n_floors):
            hall = next(
                r for r in rooms if r.floor == f and r.kind == "hallway" and _shared_wall(s, r) is not None
            )
            orient, c, lo, hi = _shared_wall(s, hall)  # type: ignore[misc]
            # Bottom of the flight near one end of the stairwell, top near the other.
            end_lo = f == 0 if not plan.get("stairs_flip") else f == 1
            t = lo + 0.9 if end_lo else hi - 0.9
            x, y = (c, t) if orient == "v" else (t, c)
            doors.append({"x": x, "y": y, "floor": f, "rooms": (s.id, hall.id), "wide": False})
    return doors


# ----------------------------------------------------------------------------- viewpoints and edges
def _room_viewpoints(
    r: _Room, z: float, spacing: float, rng: np.random.Generator
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Jittered grid positions inside a room and its intra-room edges (local indices)."""
    nx = max(1, math.ceil(r.w / spacing - 0.1))
    ny = max(1, math.ceil(r.h / spacing - 0.1))
    cx, cy = r.w / nx, r.h / ny
    gi, gj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    gi, gj = gi.ravel(), gj.ravel()
    jit = rng.uniform(-0.3, 0.3, size=(len(gi), 2))
    x = r.x0 + (gi + 0.5 + jit[:, 0]) * cx
    y = r.y0 + (gj + 0.5 + jit[:, 1]) * cy
    x = np.clip(x, r.x0 + 0.35, r.x1 - 0.35)
    y = np.clip(y, r.y0 + 0.35, r.y1 - 0.35)
    pos = np.column_stack([x, y, np.full(len(gi), z)])
    di = gi[None, :] - gi[:, None]
    dj = gj[None, :] - gj[:, None]
    a, b = np.nonzero(np.triu(np.ones((len(gi), len(gi)), dtype=bool), 1))
    ai, aj = np.abs(di[a, b]), np.abs(dj[a, b])
    o = rng.random() ** (0.4 if r.type in _OPEN_TYPES else 2.0)
    p = {k: b + s * o for k, (b, s) in _EDGE_P.items()}
    u = rng.random(len(a))
    keep = (ai + aj == 1) | ((ai == 1) & (aj == 1) & (u < p["diagonal"]))
    keep |= (((ai == 2) & (aj == 0)) | ((ai == 0) & (aj == 2))) & (u < p["skip"])
    keep |= (((ai == 2) & (aj == 1)) | ((ai == 1) & (aj == 2))) & (u < p["knight"])
    return pos, list(zip(a[keep].tolist(), b[keep].tolist()))


def _place_objects(
    rooms: list[_Room], floor_z: list[float], rng: np.random.Generator, min_candidates: int
) -> dict[int, dict[str, np.ndarray]]:
    """Objects per room with 3-D positions; repeat objects across rooms until at least
    ``min_candidates`` names are in 2-3 rooms (possible game targets)."""
    objs: dict[int, dict[str, np.ndarray]] = {r.id: {} for r in rooms}

    def put(r: _Room, name: str) -> None:
        m = 0.35
        x = rng.uniform(r.x0 + m, r.x1 - m)
        y = rng.uniform(r.y0 + m, r.y1 - m)
        if rng.random() < 0.6:  # most furniture stands against a wall
            side = int(rng.integers(0, 4))
            x = (r.x0 + m, r.x1 - m, x, x)[side]
            y = (y, y, r.y0 + m, r.y1 - m)[side]
        lo, hi = _HEIGHT.get(name, _DEFAULT_HEIGHT)
        z = floor_z[max(r.floor, 0)] + rng.uniform(lo, hi)
        if r.kind == "stairs":
            z += (floor_z[-1] - floor_z[0]) / 2
        objs[r.id][name] = np.array([x, y, z])

    for r in rooms:
        table = ROOM_OBJECTS[r.type]
        u = rng.random(len(table))
        for (name, p), ui in zip(table, u):
            if ui < p:
                put(r, name)
    targetable = [r for r in rooms if r.kind == "room"]

    def can_hold(r: _Room, name: str) -> bool:
        return name not in objs[r.id] and (
            name in _GENERIC or any(n == name for n, _ in ROOM_OBJECTS[r.type])
        )

    for _ in range(50):
        counts: dict[str, int] = {}
        for r in rooms:
            for name in objs[r.id]:
                counts[name] = counts.get(name, 0) + 1
        if sum(1 for c in counts.values() if 2 <= c <= 3) >= min_candidates:
            break
        # Repeat an object that is in one room only, in another room that may hold it ...
        options = [(n, r) for n, c in sorted(counts.items()) if c == 1 for r in targetable if can_hold(r, n)]
        if options:
            name, r = options[int(rng.integers(0, len(options)))]
            put(r, name)
            continue
        # ... or put a new name in two rooms.
        fresh = sorted({n for r in targetable for n, _ in ROOM_OBJECTS[r.type]} - set(counts)) + sorted(
            set(_GENERIC) - set(counts)
        )
        placed = False
        for i in rng.permutation(len(fresh)):
            hosts = [r for r in targetable if can_hold(r, fresh[i])]
            if len(hosts) >= 2:
                for j in rng.choice(len(hosts), size=2, replace=False):
                    put(hosts[int(j)], fresh[i])
                placed = True
                break
        if not placed:
            break
    return objs


def _view_tags(
    vp_pos: np.ndarray,
    vp_room: np.ndarray,
    obj_pos: np.ndarray,
    obj_room: np.ndarray,
    obj_name: list[str],
    door_adj: np.ndarray,
) -> list[list[tuple[str, ...]]]:
    """Per viewpoint, 36 sorted tuples of the object names seen in each view (same binning as
    :func:`scenarios.scene.view_index`)."""
    n = len(vp_pos)
    out: list[list[set[str]]] = [[set() for _ in range(N_VIEWS)] for _ in range(n)]
    if len(obj_pos):
        d = obj_pos[None, :, :] - vp_pos[:, None, :]
        horiz = np.hypot(d[..., 0], d[..., 1])
        dist = np.hypot(horiz, d[..., 2])
        vis = (vp_room[:, None] == obj_room[None, :]) | (
            door_adj[vp_room][:, obj_room] & (dist <= SEE_THROUGH_DOOR_M)
        )
        heading = np.arctan2(d[..., 0], d[..., 1])
        h = np.round((heading % (2 * math.pi)) / (math.pi / 6)).astype(np.int64) % 12
        elev = np.arctan2(d[..., 2], horiz)
        e = np.where(elev < -math.pi / 12, 0, np.where(elev > math.pi / 12, 2, 1))
        view = 12 * e + h
        for i, j in zip(*np.nonzero(vis)):
            out[i][view[i, j]].add(obj_name[j])
    return [[tuple(sorted(s)) for s in row] for row in out]


# ----------------------------------------------------------------------------- games
def _make_games(
    seed: int,
    graph: NavGraph,
    vp_room: np.ndarray,
    rooms: list[_Room],
    objs: dict[int, dict[str, np.ndarray]],
    n_games: int,
    rng: np.random.Generator,
) -> list[Game]:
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
    n = int(rng.integers(5, 15)) if n_rooms is None else int(n_rooms)
    floors_draw = rng.random()
    if n_floors is None:
        n_floors = 2 if n >= 10 and floors_draw < 0.25 else 1
    if n_floors not in (1, 2):
        raise ScenarioError(f"n_floors must be 1 or 2, got {n_floors}")
    if n < (5 if n_floors == 1 else 8):
        raise ScenarioError(f"n_rooms={n} is too few for {n_floors} floor(s)")
    rooms, plan = _floor_plan(n, n_floors, rng)
    _transform(rooms, plan, rng)
    _assign_types(rooms, n_floors, rng)
    doors = _make_doors(rooms, n_floors, plan, rng)
    floor_z = [0.0] + [FLOOR_HEIGHT + float(rng.uniform(-0.2, 0.4)) for _ in range(n_floors - 1)]

    # Viewpoints and intra-room edges.
    positions: list[np.ndarray] = []
    vp_room_l: list[np.ndarray] = []
    vp_floor_l: list[np.ndarray] = []
    edges: list[tuple[int, int]] = []
    base = 0
    for r in rooms:
        if r.kind == "stairs":
            horiz_x = plan.get("stairs_axis_x", True)
            lo_end = not plan.get("stairs_flip", False)
            cx, cy = (r.x0 + r.x1) / 2, (r.y0 + r.y1) / 2
            ts = [0.15, 0.5, 0.85] if lo_end else [0.85, 0.5, 0.15]
            zs = [
                floor_z[0] + CAMERA_HEIGHT,
                (floor_z[0] + floor_z[-1]) / 2 + CAMERA_HEIGHT,
                floor_z[-1] + CAMERA_HEIGHT,
            ]
            pos = np.array(
                [[r.x0 + t * r.w, cy, z] if horiz_x else [cx, r.y0 + t * r.h, z] for t, z in zip(ts, zs)]
            )
            local = [(0, 1), (1, 2)]
            fl = np.array([0, -1, n_floors - 1])
        else:
            pos, local = _room_viewpoints(r, floor_z[r.floor] + CAMERA_HEIGHT, spacing, rng)
            fl = np.full(len(pos), r.floor)
        positions.append(pos)
        vp_room_l.append(np.full(len(pos), r.id))
        vp_floor_l.append(fl)
        edges += [(base + a, base + b) for a, b in local]
        base += len(pos)
    pos_all = np.concatenate(positions)
    vp_room = np.concatenate(vp_room_l)
    vp_floor = np.concatenate(vp_floor_l)

    # Door edges: the nearest viewpoints on both sides (two pairs for wide openings).
    door_adj = np.zeros((len(rooms), len(rooms)), dtype=bool)
    for dr in doors:
        a, b = dr["rooms"]
        door_adj[a, b] = door_adj[b, a] = True
        p = np.array([dr["x"], dr["y"], floor_z[dr["floor"]] + CAMERA_HEIGHT])
        sides = []
        for rid in (a, b):
            idx = np.flatnonzero((vp_room == rid) & (vp_floor == dr["floor"]))
            sides.append(idx[np.argsort(np.linalg.norm(pos_all[idx] - p, axis=1), kind="stable")])
        edges.append((int(sides[0][0]), int(sides[1][0])))
        if dr["wide"] and len(sides[0]) > 1 and len(sides[1]) > 1:
            edges.append((int(sides[0][1]), int(sides[1][1])))
            edges.append((int(sides[0][0]), int(sides[1][1])))
        elif len(sides[1]) > 1 and rng.random() < 0.35:
            edges.append((int(sides[0][0]), int(sides[1][1])))

    # Shuffle viewpoint order so that ids say nothing about rooms.
    perm = rng.permutation(len(pos_all))  # new index k holds old viewpoint perm[k]
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    pos_all, vp_room = pos_all[perm], vp_room[perm]
    edges = [(int(inv[a]), int(inv[b])) for a, b in edges]
    name = f"proc-{seed}"
    ids = [f"p{seed}-{k:03d}" for k in range(len(pos_all))]
    graph = NavGraph(name, ids, pos_all, edges, source=f"procedural:{seed}")
    if not np.isfinite(graph.dist[0]).all():
        raise ScenarioError(f"{name}: procedural graph is not connected (a generator bug)")

    objs = _place_objects(rooms, floor_z, rng, min_candidates=min(max(n_games, 1), 6))
    obj_names: list[str] = []
    obj_rooms: list[int] = []
    obj_pos: list[np.ndarray] = []
    for r in rooms:
        for oname in sorted(objs[r.id]):
            obj_names.append(oname)
            obj_rooms.append(r.id)
            obj_pos.append(objs[r.id][oname])
    view_tags = _view_tags(
        pos_all,
        vp_room,
        np.array(obj_pos).reshape(-1, 3),
        np.array(obj_rooms, dtype=np.int64),
        obj_names,
        door_adj,
    )
    games = _make_games(seed, graph, vp_room, rooms, objs, n_games, rng)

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
    layout = {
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
    return Scene(
        name=name,
        graph=graph,
        region_of={ids[k]: str(int(vp_room[k])) for k in range(len(ids))},
        region_label={str(r.id): r.type for r in rooms},
        region_objects={str(r.id): tuple(sorted(objs[r.id])) for r in rooms},
        view_tags=view_tags,
        games=games,
        kind="procedural",
        layout=layout,
    )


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
