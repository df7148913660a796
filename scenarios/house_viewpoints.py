"""The viewpoints of a procedural house (:mod:`scenarios.procedural`, step 3): a jittered grid in each
room with its intra-room edges, a chain of three up the stairs, and edges through the doors.
"""

from __future__ import annotations

import math

import numpy as np

from scenarios.house_layout import Room

__all__ = ["CAMERA_HEIGHT", "room_viewpoints", "viewpoints", "door_edges"]

#: Camera height above the floor, as in Matterport3D viewpoints.
CAMERA_HEIGHT = 1.5

# Intra-room edges beyond the 4-neighbour grid. Each room draws an openness o in [0, 1) (furniture
# blocks fewer lines of sight in open rooms); with it, diagonals (1, 1), skips (2, 0) and knight
# moves (2, 1) are kept with probability base + slope * o. Tuned so that the degree and edge-length
# statistics match the real scans (see :mod:`scenarios.procedural`).
_EDGE_P = {"diagonal": (0.05, 0.55), "skip": (0.0, 0.35), "knight": (0.0, 0.2)}
_OPEN_TYPES = ("living room", "family room", "dining room", "kitchen", "hallway")


def room_viewpoints(
    r: Room, z: float, spacing: float, rng: np.random.Generator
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


def _stair_viewpoints(r: Room, plan: dict, floor_z: list[float]) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """The flight of stairs in the stairwell ``r``: bottom, landing and top viewpoints, in a chain."""
    horiz_x = plan.get("stairs_axis_x", True)
    lo_end = not plan.get("stairs_flip", False)
    cx, cy = (r.x0 + r.x1) / 2, (r.y0 + r.y1) / 2
    ts = [0.15, 0.5, 0.85] if lo_end else [0.85, 0.5, 0.15]
    zs = [
        floor_z[0] + CAMERA_HEIGHT,
        (floor_z[0] + floor_z[-1]) / 2 + CAMERA_HEIGHT,
        floor_z[-1] + CAMERA_HEIGHT,
    ]
    pos = np.array([[r.x0 + t * r.w, cy, z] if horiz_x else [cx, r.y0 + t * r.h, z] for t, z in zip(ts, zs)])
    return pos, [(0, 1), (1, 2)]


def viewpoints(
    rooms: list[Room], plan: dict, floor_z: list[float], spacing: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple[int, int]]]:
    """The viewpoints of all rooms, room after room: positions (N, 3), room ids (N,), floors (N,; the
    stairs' landing is on floor -1) and the intra-room edges."""
    n_floors = len(floor_z)
    positions: list[np.ndarray] = []
    vp_room_l: list[np.ndarray] = []
    vp_floor_l: list[np.ndarray] = []
    edges: list[tuple[int, int]] = []
    base = 0
    for r in rooms:
        if r.kind == "stairs":
            pos, local = _stair_viewpoints(r, plan, floor_z)
            fl = np.array([0, -1, n_floors - 1])
        else:
            pos, local = room_viewpoints(r, floor_z[r.floor] + CAMERA_HEIGHT, spacing, rng)
            fl = np.full(len(pos), r.floor)
        positions.append(pos)
        vp_room_l.append(np.full(len(pos), r.id))
        vp_floor_l.append(fl)
        edges += [(base + a, base + b) for a, b in local]
        base += len(pos)
    return np.concatenate(positions), np.concatenate(vp_room_l), np.concatenate(vp_floor_l), edges


def door_edges(
    doors: list[dict],
    n_rooms: int,
    floor_z: list[float],
    pos: np.ndarray,
    vp_room: np.ndarray,
    vp_floor: np.ndarray,
    rng: np.random.Generator,
) -> tuple[list[tuple[int, int]], np.ndarray]:
    """Edges through the doors, between the nearest viewpoints on both sides (two pairs for wide
    openings), and which rooms a door joins: (n_rooms, n_rooms) bool."""
    door_adj = np.zeros((n_rooms, n_rooms), dtype=bool)
    edges: list[tuple[int, int]] = []
    for dr in doors:
        a, b = dr["rooms"]
        door_adj[a, b] = door_adj[b, a] = True
        p = np.array([dr["x"], dr["y"], floor_z[dr["floor"]] + CAMERA_HEIGHT])
        sides = []
        for rid in (a, b):
            idx = np.flatnonzero((vp_room == rid) & (vp_floor == dr["floor"]))
            sides.append(idx[np.argsort(np.linalg.norm(pos[idx] - p, axis=1), kind="stable")])
        edges.append((int(sides[0][0]), int(sides[1][0])))
        if dr["wide"] and len(sides[0]) > 1 and len(sides[1]) > 1:
            edges.append((int(sides[0][1]), int(sides[1][1])))
            edges.append((int(sides[0][0]), int(sides[1][1])))
        elif len(sides[1]) > 1 and rng.random() < 0.35:
            edges.append((int(sides[0][0]), int(sides[1][1])))
    return edges, door_adj
