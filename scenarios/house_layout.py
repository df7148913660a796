"""The floor plan of a procedural house (:mod:`scenarios.procedural`, steps 1 and 2): rooms as
rectangles with a kind and a floor (:class:`Room`), their types, and the doors between them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scenarios.errors import ScenarioError

__all__ = ["FLOOR_HEIGHT", "Room", "floor_plan", "transform", "assign_types", "make_doors"]

#: Height of an upper floor above the ground floor (metres; each house jitters it).
FLOOR_HEIGHT = 3.0
MIN_SIDE = 2.5  # narrowest room, metres
GRID = 0.5  # floor-plan coordinates are multiples of this
MIN_WALL_FOR_DOOR = 1.0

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
_OPEN_PAIRS = {("dining room", "kitchen"), ("dining room", "living room"), ("kitchen", "living room")}


@dataclass
class Room:
    """A rectangle of the plan (metres): a room, a hallway or the stairwell, on a floor."""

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


def floor_plan(n_rooms: int, n_floors: int, rng: np.random.Generator) -> tuple[list[Room], dict]:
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
    rooms: list[Room] = []
    for f in range(n_floors):
        for c in corridors:
            rooms.append(Room(len(rooms), "hallway", *c, floor=f, type="hallway"))
        if f == 0 and stair_rect is not None:
            rooms.append(Room(len(rooms), "stairs", *stair_rect, floor=0, type="stairs"))
        for leaf in _split_blocks(bottom + top + end, per_floor[f], rng):
            rooms.append(Room(len(rooms), "room", *leaf, floor=f))
    return rooms, {"width": width, "depth": depth, "stairs": stair_rect, "variant": variant}


def transform(rooms: list[Room], plan: dict, rng: np.random.Generator) -> None:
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


def assign_types(rooms: list[Room], n_floors: int, rng: np.random.Generator) -> None:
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
def _shared_wall(a: Room, b: Room) -> tuple[str, float, float, float] | None:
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


class _Doors:
    """The doors of a house as they are made, and the room pairs they already join."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.doors: list[dict] = []
        self.pairs: set[tuple[int, int]] = set()

    def add(self, a: Room, b: Room, wall: tuple, wide: bool = False) -> None:
        x, y = _door_point(wall, self.rng)
        self.doors.append({"x": x, "y": y, "floor": a.floor, "rooms": (a.id, b.id), "wide": wide})
        self.pairs.add((min(a.id, b.id), max(a.id, b.id)))


def make_doors(rooms: list[Room], n_floors: int, plan: dict, rng: np.random.Generator) -> list[dict]:
    """Doors between rooms so that every room is reachable; some extra doors and wide openings."""
    made = _Doors(rng)
    for f in range(n_floors):
        on = [r for r in rooms if r.floor == f and r.kind != "stairs"]
        walls = _walls(on)
        connected = _hallway_doors(on, walls, made, rng)
        leaves = [r for r in on if r.kind == "room"]
        _connect_the_rest(on, leaves, walls, connected, made, rng)
        _extra_doors(leaves, walls, made, rng)
    return made.doors + _stair_doors(rooms, n_floors, plan)


def _walls(on: list[Room]) -> dict[tuple[int, int], tuple]:
    """The walls long enough for a door shared by two rooms ``on`` a floor, keyed both ways round."""
    walls: dict[tuple[int, int], tuple] = {}
    for i, a in enumerate(on):
        for b in on[i + 1 :]:
            w = _shared_wall(a, b)
            if w is not None:
                walls[(a.id, b.id)] = w
                walls[(b.id, a.id)] = w
    return walls


def _neighbours(r: Room, on: list[Room], walls: dict) -> list[Room]:
    return [o for o in on if (r.id, o.id) in walls]


def _hallway_doors(on: list[Room], walls: dict, made: _Doors, rng: np.random.Generator) -> set[int]:
    """The hallways of a T meet, and every room opens on the hallway it shares the longest wall with
    (a closet or bathroom next to a bedroom may be left to open into it); the ids of the rooms joined."""
    corridors = [r for r in on if r.kind == "hallway"]
    for i, a in enumerate(corridors):  # hallways of a T meet
        for b in corridors[i + 1 :]:
            if (a.id, b.id) in walls:
                made.add(a, b, walls[(a.id, b.id)], wide=True)
    connected = {r.id for r in corridors}
    for r in on:
        if r.kind != "room":
            continue
        halls = [o for o in _neighbours(r, on, walls) if o.kind == "hallway"]
        if not halls:
            continue
        beds = [o for o in _neighbours(r, on, walls) if o.type == "bedroom"]
        if r.type in ("closet", "bathroom") and beds and rng.random() < 0.4:
            continue  # en-suite: opens into the bedroom below
        h = max(halls, key=lambda o: walls[(r.id, o.id)][3] - walls[(r.id, o.id)][2])
        made.add(
            r,
            h,
            walls[(r.id, h.id)],
            wide=r.type in ("living room", "family room") and rng.random() < 0.5,
        )
        connected.add(r.id)
    return connected


def _connect_the_rest(
    on: list[Room],
    leaves: list[Room],
    walls: dict,
    connected: set[int],
    made: _Doors,
    rng: np.random.Generator,
) -> None:
    """Rooms not joined yet open on a joined neighbour (a closet or bathroom on a bedroom if it can)."""
    while len(connected) < len(on):
        progress = False
        for r in leaves:
            if r.id in connected:
                continue
            cand = [o for o in _neighbours(r, on, walls) if o.id in connected]
            if not cand:
                continue
            pref = [o for o in cand if o.type == "bedroom"] if r.type in ("closet", "bathroom") else []
            o = (pref or cand)[int(rng.integers(0, len(pref or cand)))]
            made.add(r, o, walls[(r.id, o.id)])
            connected.add(r.id)
            progress = True
        if not progress:  # cannot happen for a partition of a rectangle; guard anyway
            raise ScenarioError("procedural floor plan with an unreachable room")


def _extra_doors(leaves: list[Room], walls: dict, made: _Doors, rng: np.random.Generator) -> None:
    """Wide openings between kitchen, dining and living rooms, and a few more doors between big rooms."""
    for i, a in enumerate(leaves):
        for b in leaves[i + 1 :]:
            key = (min(a.id, b.id), max(a.id, b.id))
            if (a.id, b.id) not in walls or key in made.pairs:
                continue
            pair = tuple(sorted((a.type, b.type)))
            if pair in _OPEN_PAIRS and rng.random() < 0.7:
                made.add(a, b, walls[(a.id, b.id)], wide=True)
            elif a.type not in _SMALL_TYPES and b.type not in _SMALL_TYPES and rng.random() < 0.15:
                made.add(a, b, walls[(a.id, b.id)])


def _stair_doors(rooms: list[Room], n_floors: int, plan: dict) -> list[dict]:
    """The stairwell's door on the hallway of each floor."""
    doors: list[dict] = []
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
