"""Rendering a game state: ``ansi`` (transcript and position) and ``rgb_array`` (a top-down map of the
house drawn with numpy only: rooms, graph, goal region, path so far, current viewpoint)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from gameplay.state import GameState

__all__ = ["render_ansi", "render_rgb"]


def render_ansi(st: GameState) -> str:
    """The dialog so far and where the navigator is, as text."""
    g = st.game
    lines = [
        f"{g.game_id}  target: {g.target}  step {st.steps}/{st.config.max_steps}  "
        f"questions {st.turns}/{st.config.max_turns}",
        f"at {st.viewpoint} ({st.scene.room_name(st.viewpoint)}), heading {math.degrees(st.heading):.0f} deg, "
        f"{st.goal_dist[st.pos]:.1f} m from the goal region",
        f"sees: {st.tags_by_direction() or 'nothing'}",
    ]
    for u in st.transcript:
        lines.append(f"  [{u.step:2d}] {u.speaker}: {u.text}")
    lines.append("episode over" if st.done else f"to act: {st.current}")
    return "\n".join(lines) + "\n"


_ROOM_COLOURS = np.array(
    [[230, 230, 250], [255, 239, 213], [224, 255, 255], [240, 255, 240], [255, 228, 225], [245, 245, 220]],
    dtype=np.uint8,
)


def render_rgb(st: GameState, size: int = 400, margin: int = 16) -> np.ndarray:
    """A (size, size, 3) uint8 top-down map of the current floor plan and episode."""
    g = st.graph
    img = np.full((size, size, 3), 255, dtype=np.uint8)
    xy = g.positions[:, :2]
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    layout = st.scene.layout or {}
    rooms = layout.get("rooms", [])
    for r in rooms:
        lo = np.minimum(lo, (r["x0"], r["y0"]))
        hi = np.maximum(hi, (r["x1"], r["y1"]))
    scale = (size - 2 * margin) / max(float((hi - lo).max()), 1e-6)

    def px(p: np.ndarray) -> np.ndarray:  # world (x, y) -> pixel (row, col); +y is up on the map
        c = margin + (p[..., 0] - lo[0]) * scale
        r = size - margin - (p[..., 1] - lo[1]) * scale
        return np.stack([r, c], axis=-1).round().astype(int).clip(0, size - 1)

    for k, r in enumerate(rooms):
        (r0, c0), (r1, c1) = px(np.array([r["x0"], r["y1"]])), px(np.array([r["x1"], r["y0"]]))
        img[r0:r1, c0:c1] = _ROOM_COLOURS[k % len(_ROOM_COLOURS)]
    pts = px(xy)
    for a, b in g.edges:
        _line(img, pts[a], pts[b], (170, 170, 170))
    for i in st.goal_idx:
        _dot(img, pts[i], 4, (40, 170, 60))
    for a, b in zip(st.trajectory[:-1], st.trajectory[1:]):
        _line(img, pts[a], pts[b], (220, 40, 40))
    for p in pts:
        _dot(img, p, 1, (90, 90, 90))
    _dot(img, pts[st.start], 4, (240, 160, 0))
    _dot(img, pts[st.pos], 5, (30, 60, 220))
    return img


def _line(img: np.ndarray, a: np.ndarray, b: np.ndarray, colour: tuple[int, int, int]) -> None:
    n = int(max(abs(b - a).max(), 1)) + 1
    rr = np.linspace(a[0], b[0], n).round().astype(int)
    cc = np.linspace(a[1], b[1], n).round().astype(int)
    img[rr, cc] = colour


def _dot(img: np.ndarray, p: np.ndarray, radius: int, colour: tuple[int, int, int]) -> None:
    r, c = int(p[0]), int(p[1])
    img[max(r - radius, 0) : r + radius + 1, max(c - radius, 0) : c + radius + 1] = colour
