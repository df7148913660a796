"""The house a viewer page draws: floors, room outlines (convex hulls) with their colours and labels, and
the viewpoints, as the JSON the viewer's scripts read (:func:`house_data`)."""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np

from scenarios.scene import Scene

__all__ = ["house_data", "PALETTE"]

#: Pastel fills for rooms; procedural room types keep one colour each across houses.
PALETTE = (
    "#c6dbef", "#fdd0a2", "#c7e9c0", "#dadaeb", "#fcbba1", "#fee391", "#d9f0a3", "#bcbddc",
    "#fbb4c4", "#a6e3e9", "#e5d8bd", "#d4d4d4",
)  # fmt: skip
_ROOM_TYPE_ORDER = (
    "living room", "family room", "dining room", "kitchen", "bedroom", "office", "laundry room",
    "bathroom", "closet", "hallway", "stairs",
)  # fmt: skip


def _num_key(r: str) -> tuple[int, str]:
    return (int(r), r) if r.isascii() and r.isdigit() and len(r) < 19 else (10**18, r)


# ----------------------------------------------------------------------------- episodes


def _floors(scene: Scene) -> tuple[np.ndarray, int]:
    """The floor (0 = lowest) of each viewpoint, and the number of floors."""
    g = scene.graph
    z = g.positions[:, 2]
    rooms = {r["id"]: r for r in (scene.layout or {}).get("rooms", [])}
    stairs = {s["region"] for s in (scene.layout or {}).get("stairs", [])}
    if rooms:
        fl = np.array(
            [
                int(rooms[r]["floor"]) if (r := scene.region_of.get(v)) in rooms and r not in stairs else -1
                for v in g.ids
            ]
        )
        n = max(int(fl.max()) + 1, 1)
        means = np.array([z[fl == f].mean() if (fl == f).any() else np.inf for f in range(n)])
        for k in np.flatnonzero(fl < 0):
            fl[k] = int(np.abs(means - z[k]).argmin())
        return fl, n
    order = np.argsort(z, kind="stable")
    cuts = np.flatnonzero(np.diff(z[order]) > 1.0) + 1
    groups = [grp for grp in np.split(order, cuts) if len(grp)]
    big = [grp for grp in groups if len(grp) >= 3] or groups
    centres = np.array([z[grp].mean() for grp in big])
    fl = np.abs(z[:, None] - centres[None, :]).argmin(axis=1)
    return fl.astype(int), len(big)


def _colour(key: str) -> str:
    base = key.rstrip("0123456789 ").strip()
    if base in _ROOM_TYPE_ORDER:
        return PALETTE[_ROOM_TYPE_ORDER.index(base) % len(PALETTE)]
    return PALETTE[zlib.crc32(key.encode()) % len(PALETTE)]


def _hull(points: np.ndarray) -> list[list[float]]:
    """Convex hull (monotone chain) of 2-D points, counter-clockwise."""
    pts = sorted({(round(float(x), 2), round(float(y), 2)) for x, y in points})
    if len(pts) < 3:
        return [list(p) for p in pts]

    def cross(o: tuple, a: tuple, b: tuple) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple] = []
    upper: list[tuple] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return [list(p) for p in lower[:-1] + upper[:-1]]


def house_data(scene: Scene) -> dict[str, Any]:
    """One house for the map: viewpoints ``[x, -y, floor]`` (map coordinates: +y world is up on the
    page), edges, floor names and rooms (rectangles of a procedural plan, else hulls of a region's
    viewpoints), with each viewpoint's room index."""
    g = scene.graph
    fl, n_floors = _floors(scene)
    xy = np.round(g.positions[:, :2] * np.array([1.0, -1.0]), 2)
    rooms: list[dict[str, Any]] = []
    index: dict[str, int] = {}
    layout_rooms = (scene.layout or {}).get("rooms", [])
    stairs = {s["region"]: s for s in (scene.layout or {}).get("stairs", [])}
    for r in layout_rooms:
        span = stairs[r["id"]]["floors"] if r["id"] in stairs else (r["floor"], r["floor"])
        index[r["id"]] = len(rooms)
        rooms.append(
            {
                "id": r["id"],
                "name": r.get("name", r.get("type", r["id"])),
                "colour": _colour(r.get("type", r["id"])),
                "floors": list(range(int(span[0]), int(span[1]) + 1)),
                "rect": [
                    round(r["x0"], 2),
                    round(-r["y1"], 2),
                    round(r["x1"] - r["x0"], 2),
                    round(r["y1"] - r["y0"], 2),
                ],
            }
        )
    if not layout_rooms:
        for rid, vps in sorted(scene.region_viewpoints.items(), key=lambda kv: _num_key(kv[0])):
            ks = np.array([g.idx(v) for v in vps])
            polys = {}
            for f in sorted(set(fl[ks].tolist())):
                pts = xy[ks[fl[ks] == f]]
                pad = np.array([[-0.6, -0.6], [-0.6, 0.6], [0.6, -0.6], [0.6, 0.6]])
                polys[str(f)] = _hull((pts[:, None, :] + pad[None]).reshape(-1, 2))
            index[rid] = len(rooms)
            label = scene.region_label.get(rid, f"room {rid}")
            rooms.append(
                {
                    "id": rid,
                    "name": label,
                    "colour": _colour(label),
                    "floors": sorted(map(int, polys)),
                    "poly": polys,
                }
            )
    return {
        "name": scene.name,
        "kind": scene.kind,
        "floors": [f"floor {f + 1}" for f in range(n_floors)] if n_floors > 1 else ["floor 1"],
        "ids": list(g.ids),
        "vp": [[float(x), float(y), int(f)] for (x, y), f in zip(xy.tolist(), fl.tolist())],
        "room": [index.get(scene.region_of.get(v, ""), -1) for v in g.ids],
        "edges": g.edges.tolist(),
        "rooms": rooms,
    }
