"""What one episode leaves behind: an :class:`EpisodeRecord` (trajectory, transcript, questions,
metrics), serialisable to one JSON line, plus the game-play metrics computed from it."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from gameplay import metrics as M
from scenarios.graph import NavGraph

__all__ = ["Utterance", "Belief", "EpisodeRecord", "gameplay_metrics", "GoalMetrics", "format_transcript"]


@dataclass(frozen=True)
class Utterance:
    """One line of dialog: said at navigation step ``step`` by ``speaker`` ("questioner" or "guide")."""

    step: int
    speaker: str
    text: str


@dataclass(frozen=True)
class Belief:
    """Where a blind guide believed the navigator was when it answered at navigation step ``step``:
    the ``believed`` and ``actual`` viewpoint ids and the localization error ``error`` (metres, see
    :meth:`gameplay.state.GameState.localization_error`)."""

    step: int
    believed: str
    actual: str
    error: float


@dataclass
class EpisodeRecord:
    """The outcome of one episode. ``metrics`` holds gp, spl, sr, osr, ndtw, sdtw, nav_error,
    path_length, questions, steps and reward; with a blind guide (``guide_blind``) also dtc and, when
    it answered, le, le_last, loc_acc_0m and loc_acc_3m (:func:`gameplay.metrics.localization_metrics`),
    and ``beliefs`` holds its belief at each answer (left out of the JSON when empty, so records of
    sighted games are as before)."""

    game_id: str
    scan: str
    seed: int | None
    target: str
    trajectory: list[str]
    transcript: list[Utterance] = field(default_factory=list)
    ask_steps: list[int] = field(default_factory=list)
    metrics: dict[str, float] = field(default_factory=dict)
    terminated: bool = False
    truncated: bool = False
    lineup: dict[str, str] = field(default_factory=dict)
    beliefs: list[Belief] = field(default_factory=list)

    def to_dict(self) -> dict:
        d = asdict(self)
        if not d["beliefs"]:
            del d["beliefs"]
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict) -> EpisodeRecord:
        d = dict(d)
        d["transcript"] = [Utterance(**u) for u in d.get("transcript", [])]
        d["beliefs"] = [Belief(**b) for b in d.get("beliefs", [])]
        return cls(**d)

    def transcript_text(self) -> str:
        return format_transcript(self)


def format_transcript(rec: EpisodeRecord) -> str:
    """A readable, stable text form of an episode (used for saved seeded playthroughs)."""
    lines = [f"game {rec.game_id} seed {rec.seed} target {rec.target}"]
    for step, vp in enumerate(rec.trajectory):
        lines.append(f"  pos {step:2d} {vp}")
    beliefs = iter(rec.beliefs)
    for u in rec.transcript:
        b = next(beliefs, None) if u.speaker == "guide" and rec.beliefs else None
        if b is not None:  # a blind guide located the navigator before this answer
            lines.append(
                f"  [step {b.step:2d}] guide locates: {b.believed} (at {b.actual}, error {b.error:.2f} m)"
            )
        lines.append(f"  [step {u.step:2d}] {u.speaker}: {u.text}")
    end = "stopped" if rec.terminated else ("truncated" if rec.truncated else "running")
    m = " ".join(f"{k}={rec.metrics[k]:.3f}" for k in sorted(rec.metrics))
    lines.append(f"  {end}: {m}")
    return "\n".join(lines)


def gameplay_metrics(
    graph: NavGraph,
    trajectory: Sequence[str] | Sequence[int],
    end_panos: Sequence[str] | Sequence[int],
    radius: float = 3.0,
) -> dict[str, float]:
    """Game-play metrics against the goal region, as CVDN games define it.

    With start s = trajectory[0], final f = trajectory[-1], goal region E = end_panos, and g the goal
    viewpoint closest to s:

    - GP = min_{e in E} d(s, e) - min_{e in E} d(f, e)
    - NE = min_{e in E} d(f, e); SR = NE < radius; OSR = min over the trajectory of that distance < radius
    - PL = sum of edge lengths; SPL = SR * d(s, g) / max(PL, d(s, g))
    - nDTW = exp(-DTW(R, Q) / (3 m * |R|)), R = shortest path s -> g; SDTW = SR * nDTW

    (viewpoints may be given as ids or as graph indices)
    """
    ends = np.array([graph.idx(e) if isinstance(e, str) else int(e) for e in end_panos], dtype=np.int64)
    q = np.array([graph.idx(v) if isinstance(v, str) else int(v) for v in trajectory], dtype=np.int64)
    dist = graph.dist
    d_end = dist[q[:, None], ends]  # (T, E) distances of the visited viewpoints to the goal region
    near = d_end.min(axis=1)  # (T,)
    goal = int(ends[int(d_end[0].argmin())])
    ne = float(near[-1])
    sr = float(ne < radius)
    pl = float(dist[q[:-1], q[1:]].sum())
    sp = float(dist[q[0], goal])
    ref = np.array(graph.shortest_path_idx(int(q[0]), goal), dtype=np.int64)
    nd = M.ndtw_from_cost(dist[ref[:, None], q])
    return {
        "gp": float(near[0] - ne),
        "nav_error": ne,
        "sr": sr,
        "osr": float(near.min() < radius),
        "path_length": pl,
        "spl": sr * (sp / max(pl, sp) if sp > 0 else float(pl == 0)),
        "ndtw": nd,
        "sdtw": sr * nd,
    }


class GoalMetrics:
    """:func:`gameplay_metrics` for the trajectories of one game (one start, one goal region), with
    what depends only on the game computed once: the distance of every viewpoint to the region, the
    goal viewpoint closest to the start, the shortest path to it and its length. The results are the
    same numbers, bit for bit, in the same key order; episodes of a few steps cost a few microseconds
    (plain Python over short lists instead of numpy calls on tiny arrays).

    Args:
        graph: the house's graph.
        start: the start viewpoint's index (``trajectory[0]`` of every episode of the game).
        ends: the goal region's viewpoint indices (``end_panos``).
        goal_dist: (N,) the distance of each viewpoint to the closest of ``ends`` (computed if None).
    """

    def __init__(self, graph: NavGraph, start: int, ends: np.ndarray, goal_dist: np.ndarray | None = None):
        self.graph = graph
        self.start = int(start)
        self.ends = np.asarray(ends, dtype=np.int64)
        dist = graph.dist
        if goal_dist is None:
            goal_dist = dist[:, self.ends].min(axis=1)
        self._near: list[float] = np.asarray(goal_dist, dtype=np.float64).tolist()
        goal = int(self.ends[int(dist[self.start, self.ends].argmin())])
        self._sp = float(dist[self.start, goal])
        self._ref = np.array(graph.shortest_path_idx(self.start, goal), dtype=np.int64)
        self._cols: dict[int, list[float]] = {}  # viewpoint -> its distances to the reference path
        self._steps: dict[tuple[int, int], float] = {}  # (a, b) -> dist[a, b] of the steps seen

    def metrics(self, trajectory: Sequence[int], radius: float = 3.0) -> dict[str, float]:
        """The metrics of :func:`gameplay_metrics` for a trajectory of viewpoint indices."""
        q = trajectory
        if not len(q) or q[0] != self.start:
            return gameplay_metrics(self.graph, q, self.ends, radius)
        near = self._near
        ne = near[q[-1]]
        sr = float(ne < radius)
        closest = min([near[v] for v in q])
        pl = self._path_length(q)
        sp = self._sp
        nd = self._ndtw(q)
        return {
            "gp": float(near[q[0]] - ne),
            "nav_error": ne,
            "sr": sr,
            "osr": float(closest < radius),
            "path_length": pl,
            "spl": sr * (sp / max(pl, sp) if sp > 0 else float(pl == 0)),
            "ndtw": nd,
            "sdtw": sr * nd,
        }

    def _path_length(self, q: Sequence[int]) -> float:
        """``float(dist[q[:-1], q[1:]].sum())``: numpy sums fewer than 8 numbers left to right, as
        here; longer trajectories go through the same numpy sum (pairwise) as gameplay_metrics."""
        steps, dist = self._steps, self.graph.dist
        lengths = []
        for a, b in zip(q[:-1], q[1:]):
            d = steps.get((a, b))
            if d is None:
                d = steps[(a, b)] = float(dist[a, b])
            lengths.append(d)
        if len(lengths) >= 8:
            return float(np.array(lengths, dtype=np.float64).sum())
        total = 0.0
        for d in lengths:
            total += d
        return total

    def _ndtw(self, q: Sequence[int]) -> float:
        """``metrics.ndtw_from_cost(dist[ref[:, None], q])``: the cost rows in plain Python and the same
        recurrence (:func:`gameplay.metrics._dtw_rows`) where that function runs it in Python."""
        ref, cols, dist = self._ref, self._cols, self.graph.dist
        m, n = len(ref), len(q)
        if max(m, n) > M._DTW_PY_MAX:  # numpy's vectorised rows (when every cost is finite)
            return M.ndtw_from_cost(dist[ref[:, None], np.asarray(q, dtype=np.int64)])
        columns = []
        for v in q:
            c = cols.get(v)
            if c is None:
                c = cols[v] = dist[ref, v].tolist()
            columns.append(c)
        # _dtw_cost runs over the shorter side: rows of C (m <= n) or of its transpose (m > n)
        rows = columns if m > n else list(zip(*columns))
        return math.exp(-M._dtw_rows(rows) / (M.MARGIN * m))
