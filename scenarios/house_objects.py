"""The objects of a procedural house (:mod:`scenarios.procedural`, step 4): what each room type may
hold (:data:`ROOM_OBJECTS`), where the objects are, and what each of the 36 views of a viewpoint sees.
"""

from __future__ import annotations

import math

import numpy as np

from scenarios.house_layout import Room
from scenarios.scene import N_VIEWS

__all__ = ["ROOM_TYPES", "ROOM_OBJECTS", "SEE_THROUGH_DOOR_M", "place_objects", "view_tags"]

#: Objects in a room joined by a door are seen from up to this distance (metres).
SEE_THROUGH_DOOR_M = 6.0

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


def place_objects(
    rooms: list[Room], floor_z: list[float], rng: np.random.Generator, min_candidates: int
) -> dict[int, dict[str, np.ndarray]]:
    """Objects per room with 3-D positions; repeat objects across rooms until at least
    ``min_candidates`` names are in 2-3 rooms (possible game targets)."""
    objs: dict[int, dict[str, np.ndarray]] = {r.id: {} for r in rooms}

    def put(r: Room, name: str) -> None:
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

    def can_hold(r: Room, name: str) -> bool:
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


def view_tags(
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
