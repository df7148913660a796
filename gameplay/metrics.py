"""Navigation and asking metrics, as the CVDN/NDH evaluation (``tasks/NDH/eval.py``) and VLN-CE define them.

All distances are shortest-path metres on the navigation graph (:attr:`NavGraph.dist`); the success
margin is :data:`MARGIN` = 3.0 m. A trajectory ``Q = (q_1 .. q_n)`` and a reference path
``R = (r_1 .. r_m)`` are sequences of viewpoint ids or of viewpoint indices (``graph.index``); the
reference gives ``start = r_1`` and ``goal = r_m``. Every function converts its input to an index
array once and works on numpy arrays, so :func:`navigation_metrics` costs tens of microseconds for a
20-step trajectory.

This module imports only numpy and :mod:`scenarios` (no torch, nothing from ``agents``).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from scenarios.errors import ScenarioError, UnknownViewpointError
from scenarios.graph import NavGraph

__all__ = [
    "MARGIN",
    "TrajectoryError",
    "goal_progress",
    "nav_error",
    "success",
    "oracle_success",
    "path_length",
    "spl",
    "dtw",
    "ndtw",
    "sdtw",
    "cls",
    "navigation_metrics",
    "asking_metrics",
    "localization_metrics",
    "mean_metrics",
    "NAVIGATION_KEYS",
    "ASKING_KEYS",
    "LOCALIZATION_KEYS",
]

#: Success margin in metres (strict: success is ``nav_error < MARGIN``).
MARGIN = 3.0

#: Keys of :func:`navigation_metrics`, in report order.
NAVIGATION_KEYS = ("gp", "spl", "sr", "osr", "ndtw", "sdtw", "nav_error", "path_length", "cls")
#: Keys of :func:`asking_metrics`.
ASKING_KEYS = ("accuracy", "balanced_accuracy", "asks", "steps", "precision", "recall")
#: Keys of :func:`localization_metrics` (games with a blind guide), in report order.
LOCALIZATION_KEYS = ("le", "le_last", "loc_acc_0m", "loc_acc_3m", "dtc")

Viewpoints = Sequence[str] | Sequence[int] | np.ndarray


class TrajectoryError(ScenarioError):
    """A trajectory that cannot be scored: empty, or a step between viewpoints that share no edge.

    ``viewpoints`` holds the viewpoint ids at fault (for a non-adjacent step: the two ends).
    """

    def __init__(self, message: str, viewpoints: tuple[str, ...] = ()):
        self.viewpoints = viewpoints
        super().__init__(message)


# --------------------------------------------------------------------------------------- helpers
_STEP: weakref.WeakKeyDictionary[NavGraph, np.ndarray] = weakref.WeakKeyDictionary()


def _step_lengths(graph: NavGraph) -> np.ndarray:
    """Dense (N, N) length of a one-step move: the edge length between adjacent viewpoints, 0 on the
    diagonal (staying put), ``inf`` between viewpoints that share no edge. Built once per graph, cached."""
    w = _STEP.get(graph)
    if w is None:
        n = len(graph)
        w = np.full((n, n), math.inf)
        e = graph.edges
        if len(e):
            w[e[:, 0], e[:, 1]] = graph.dist[e[:, 0], e[:, 1]]
            w[e[:, 1], e[:, 0]] = graph.dist[e[:, 1], e[:, 0]]
        np.fill_diagonal(w, 0.0)
        _STEP[graph] = w
    return w


def _indices(graph: NavGraph, path: Viewpoints, what: str = "trajectory") -> np.ndarray:
    """Viewpoint ids or indices -> int64 index array; unknown ids raise :class:`UnknownViewpointError`."""
    if len(path) == 0:
        raise TrajectoryError(f"empty {what}")
    if isinstance(path, np.ndarray) and path.dtype.kind in "iu":
        items = path.tolist()
    elif isinstance(path[0], str):
        index = graph.index
        try:
            return np.array([index[v] for v in path], dtype=np.int64)
        except (KeyError, TypeError):
            for v in path:
                if v not in index:
                    raise UnknownViewpointError(graph.name, v) from None
            raise
    else:
        items = list(path)
    n = len(graph)
    lo, hi = min(items), max(items)
    if lo < 0 or hi >= n:
        bad = lo if lo < 0 else hi
        raise TrajectoryError(f"viewpoint index {bad} out of range for scan {graph.name!r} ({n} viewpoints)")
    return np.array(items, dtype=np.int64)


def _path_length_idx(graph: NavGraph, idx: np.ndarray) -> float:
    """Sum of step lengths; a step between distinct viewpoints with no edge raises TrajectoryError."""
    if len(idx) < 2:
        return 0.0
    a, b = idx[:-1], idx[1:]
    steps = _step_lengths(graph)[a, b]
    total = float(steps.sum())
    if not math.isfinite(total):
        k = int(np.argmax(~np.isfinite(steps)))
        va, vb = graph.ids[a[k]], graph.ids[b[k]]
        raise TrajectoryError(
            f"viewpoints {va} and {vb} are consecutive but not adjacent in scan {graph.name!r}", (va, vb)
        )
    return total


def _end_indices(graph: NavGraph, end_panos: Viewpoints) -> np.ndarray:
    return _indices(graph, end_panos, what="end_panos")


def _cost(graph: NavGraph, r: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The DTW cost matrix ``C[i, j] = d(r_i, q_j)`` (same as ``graph.dist[np.ix_(r, q)]``)."""
    return graph.dist[r[:, None], q]


def _dtw_cost(cost: np.ndarray) -> float:
    """DTW of a cost matrix C (m, n): D[i, j] = C[i, j] + min(D[i-1, j], D[i, j-1], D[i-1, j-1]),
    D[-1, -1] = 0, other borders infinite; returns D[m-1, n-1].

    Runs row by row over the shorter side (DTW is symmetric in its two sequences): in plain Python for
    short rows (faster than numpy call overheads), else vectorised: with S the cumulative sum of row i
    and S' = S - C[i] (the sum before j), unrolling D[i, j-1] gives
    D[i, j] = S[j] + min_{k<=j} (min(D[i-1, k], D[i-1, k-1]) - S'[k]), four array operations a row.
    """
    if cost.shape[0] > cost.shape[1]:
        cost = cost.T
    m, n = cost.shape
    if n <= _DTW_PY_MAX or not np.isfinite(cost).all():
        return _dtw_rows(cost.tolist())
    s = np.cumsum(cost, axis=1)
    s_before = s - cost
    p = np.empty(n + 1)  # p[0] = D[i, -1] = inf, p[1:] = D[i, :]
    p[0] = math.inf
    p[1:] = s[0]
    t = np.empty(n)
    for i in range(1, m):
        np.minimum(p[1:], p[:-1], out=t)
        t -= s_before[i]
        np.minimum.accumulate(t, out=t)
        np.add(t, s[i], out=p[1:])
    return max(float(p[-1]), 0.0)  # clamp rounding below 0 (exact alignments)


#: Longest row that :func:`_dtw_cost` runs in plain Python (measured crossover ~40).
_DTW_PY_MAX = 40


def _dtw_rows(rows: list[list[float]]) -> float:
    """The DTW recurrence in plain Python over a list of cost rows (handles infinite costs)."""
    prev = []
    acc = 0.0
    for x in rows[0]:
        acc += x
        prev.append(acc)
    for row in rows[1:]:
        cur = []
        left = diag = math.inf
        for x, up in zip(row, prev):
            best = up if up < diag else diag
            if left < best:
                best = left
            left = x + best
            cur.append(left)
            diag = up
        prev = cur
    return prev[-1]


def _coverage(cost: np.ndarray) -> float:
    """Path coverage ``PC = mean_i exp(-min_j C[i, j] / 3)`` of reference rows by query columns."""
    return float(np.exp(cost.min(axis=1) / -MARGIN).sum()) / cost.shape[0]


def _cls_value(coverage: float, pl_q: float, pl_r: float) -> float:
    expected = coverage * pl_r
    denom = expected + abs(expected - pl_q)
    return coverage * (1.0 if denom == 0 else expected / denom)  # denom 0: both lengths 0


# --------------------------------------------------------------------------------------- metrics
def goal_progress(graph: NavGraph, trajectory: Viewpoints, start: str | int, end_panos: Viewpoints) -> float:
    """Goal progress in metres: ``GP = min_e d(start, e) - min_e d(q_n, e)``, e over ``end_panos``.

    The distance is to the closest end pano (of the goal region), not to the reference path's end.
    """
    q = _indices(graph, trajectory)
    s = _indices(graph, [start], what="start")[0]
    e = _end_indices(graph, end_panos)
    return float(graph.dist[s, e].min() - graph.dist[q[-1], e].min())


def nav_error(graph: NavGraph, trajectory: Viewpoints, goal: str | int) -> float:
    """Navigation error in metres: ``NE = d(q_n, goal)``."""
    q = _indices(graph, trajectory)
    g = _indices(graph, [goal], what="goal")[0]
    return float(graph.dist[q[-1], g])


def success(graph: NavGraph, trajectory: Viewpoints, goal: str | int) -> bool:
    """Success: ``SR = 1[d(q_n, goal) < 3]`` (strict)."""
    return nav_error(graph, trajectory, goal) < MARGIN


def oracle_success(graph: NavGraph, trajectory: Viewpoints, goal: str | int) -> bool:
    """Oracle success: ``OSR = 1[min_i d(q_i, goal) < 3]``."""
    q = _indices(graph, trajectory)
    g = _indices(graph, [goal], what="goal")[0]
    return bool(graph.dist[q, g].min() < MARGIN)


def path_length(graph: NavGraph, trajectory: Viewpoints) -> float:
    """Path length in metres: ``PL = sum_i d(q_{i-1}, q_i)`` over consecutive distinct viewpoints.

    Repeated viewpoints (turning in place) add nothing; a step between two distinct viewpoints that
    share no edge raises :class:`TrajectoryError` naming both.
    """
    return _path_length_idx(graph, _indices(graph, trajectory))


def spl(graph: NavGraph, trajectory: Viewpoints, start: str | int, goal: str | int) -> float:
    """Success weighted by path length: ``SPL = SR * d(start, goal) / max(PL, d(start, goal))``.

    When ``d(start, goal) == 0`` it is 1 only when ``PL == 0`` (the agent never moved), else 0.
    """
    q = _indices(graph, trajectory)
    s, g = _indices(graph, [start, goal], what="start/goal")
    return _spl_value(float(graph.dist[q[-1], g]), float(graph.dist[s, g]), _path_length_idx(graph, q))


def _spl_value(ne: float, sp: float, pl: float) -> float:
    if not ne < MARGIN:
        return 0.0
    if sp == 0:
        return 1.0 if pl == 0 else 0.0
    return sp / max(pl, sp)


def dtw(graph: NavGraph, reference: Viewpoints, query: Viewpoints) -> float:
    """Dynamic time warping with shortest-path cost:
    ``DTW(R, Q) = min over monotone alignments W of sum_{(i, j) in W} d(r_i, q_j)``."""
    r = _indices(graph, reference, what="reference")
    q = _indices(graph, query)
    return _dtw_cost(_cost(graph, r, q))


def ndtw(graph: NavGraph, reference: Viewpoints, query: Viewpoints) -> float:
    """Normalised DTW (Ilharco et al. 2019): ``nDTW = exp(-DTW(R, Q) / (3 * |R|))``."""
    r = _indices(graph, reference, what="reference")
    q = _indices(graph, query)
    return math.exp(-_dtw_cost(_cost(graph, r, q)) / (MARGIN * len(r)))


def ndtw_from_cost(cost: np.ndarray) -> float:
    """nDTW from a precomputed cost matrix ``C[i, j] = d(r_i, q_j)`` of shape (|R|, |Q|):
    ``exp(-DTW / (3 * |R|))``. For hot loops that already hold graph indices."""
    return math.exp(-_dtw_cost(cost) / (MARGIN * cost.shape[0]))


def sdtw(graph: NavGraph, reference: Viewpoints, query: Viewpoints) -> float:
    """Success-weighted nDTW: ``SDTW = SR * nDTW`` with the goal ``r_m``."""
    r = _indices(graph, reference, what="reference")
    q = _indices(graph, query)
    if not graph.dist[q[-1], r[-1]] < MARGIN:
        return 0.0
    return math.exp(-_dtw_cost(_cost(graph, r, q)) / (MARGIN * len(r)))


def cls(graph: NavGraph, reference: Viewpoints, query: Viewpoints) -> float:
    """Coverage weighted by Length Score (Jain et al. 2019): ``CLS = PC * LS`` where
    ``PC = mean_{r in R} exp(-min_{q in Q} d(r, q) / 3)``, ``EPL = PC * PL(R)`` and
    ``LS = EPL / (EPL + |EPL - PL(Q)|)``; LS is 1 when ``EPL == PL(Q) == 0``."""
    r = _indices(graph, reference, what="reference")
    q = _indices(graph, query)
    return _cls_value(_coverage(_cost(graph, r, q)), _path_length_idx(graph, q), _path_length_idx(graph, r))


def navigation_metrics(
    graph: NavGraph, trajectory: Viewpoints, reference: Viewpoints, end_panos: Viewpoints
) -> dict[str, float]:
    """All navigation metrics of one episode, ``start = reference[0]``, ``goal = reference[-1]``.

    Keys (:data:`NAVIGATION_KEYS`): ``gp`` (goal progress, m), ``spl``, ``sr``, ``osr``, ``ndtw``,
    ``sdtw``, ``nav_error`` (m), ``path_length`` (m), ``cls``; success-type values are 0.0 or 1.0.
    """
    q = _indices(graph, trajectory)
    r = _indices(graph, reference, what="reference")
    e = _end_indices(graph, end_panos)
    dist = graph.dist
    pl = _path_length_idx(graph, q)
    pl_r = _path_length_idx(graph, r)
    cost = _cost(graph, r, q)  # cost[-1] = d(goal, q_j), cost[-1, -1] = nav error
    ne = float(cost[-1, -1])
    sr = 1.0 if ne < MARGIN else 0.0
    nd = math.exp(-_dtw_cost(cost) / (MARGIN * len(r)))
    to_end = dist[np.array([r[0], q[-1]])[:, None], e].min(axis=1)
    return {
        "gp": float(to_end[0] - to_end[1]),
        "spl": _spl_value(ne, float(dist[r[0], r[-1]]), pl),
        "sr": sr,
        "osr": 1.0 if cost[-1].min() < MARGIN else 0.0,
        "ndtw": nd,
        "sdtw": sr * nd,
        "nav_error": ne,
        "path_length": pl,
        "cls": _cls_value(_coverage(cost), pl, pl_r),
    }


# --------------------------------------------------------------------------------------- asking
def asking_metrics(predicted: Sequence[int | bool], labels: Sequence[int | bool]) -> dict[str, float]:
    """Scores of ask / don't-ask decisions against labels (1 = ask), one per decision step.

    With TP, FP, TN, FN the confusion counts: ``accuracy = (TP + TN) / steps``;
    ``balanced_accuracy`` = mean of per-class recall (TP / (TP + FN) and TN / (TN + FP)) over the classes
    present in ``labels``; ``asks = TP + FP``; ``precision = TP / (TP + FP)`` (0 when nothing is
    predicted positive); ``recall = TP / (TP + FN)`` (0 when no label is positive).
    Empty or different-length inputs raise ``ValueError``.
    """
    p = np.asarray(predicted, dtype=bool).reshape(-1)
    y = np.asarray(labels, dtype=bool).reshape(-1)
    if len(p) != len(y):
        raise ValueError(f"asking_metrics: {len(p)} predictions but {len(y)} labels")
    if len(p) == 0:
        raise ValueError("asking_metrics: no decisions to score")
    tp = int((p & y).sum())
    fp = int((p & ~y).sum())
    fn = int((~p & y).sum())
    tn = int((~p & ~y).sum())
    recalls = []
    if tp + fn:
        recalls.append(tp / (tp + fn))
    if tn + fp:
        recalls.append(tn / (tn + fp))
    return {
        "accuracy": (tp + tn) / len(p),
        "balanced_accuracy": float(np.mean(recalls)),
        "asks": tp + fp,
        "steps": len(p),
        "precision": tp / (tp + fp) if tp + fp else 0.0,
        "recall": tp / (tp + fn) if tp + fn else 0.0,
    }


# --------------------------------------------------------------------------------- localization
def localization_metrics(errors: Sequence[float], answers: int) -> dict[str, float]:
    """How well a blind guide knew where the navigator was, over one episode's answers.

    With ``e_1 .. e_K`` the localization errors of the K located answers (``e_k = d(b_k, p_k)``, the
    geodesic metres between the viewpoint ``b_k`` the guide believed the navigator was at and the
    viewpoint ``p_k`` it was at):

    - ``le = (1/K) sum_k e_k`` (LE, metres) and ``le_last = e_K``;
    - ``loc_acc_0m = (1/K) #{k : e_k = 0}`` (the believed viewpoint is the true one);
    - ``loc_acc_3m = (1/K) #{k : e_k < MARGIN}`` (within 3 m, strict as success is);
    - ``dtc = answers`` (DTC, the dialog turn count: question-answer exchanges played).

    With no located answer (K = 0) only ``dtc`` is given: LE is undefined, not 0.
    """
    out: dict[str, float] = {}
    e = [float(x) for x in errors]
    if e:
        out["le"] = float(np.mean(e))
        out["le_last"] = e[-1]
        out["loc_acc_0m"] = sum(x <= 0.0 for x in e) / len(e)
        out["loc_acc_3m"] = sum(x < MARGIN for x in e) / len(e)
    out["dtc"] = float(answers)
    return out


def mean_metrics(rows: Iterable[Mapping[str, object]], keys: Iterable[str] | None = None) -> dict[str, float]:
    """Mean of each numeric key over ``rows`` (bools count as 0/1; a key missing from a row is left
    out of that key's mean). ``keys`` restricts and orders the result; no rows gives ``{}``."""
    rows = list(rows)
    if keys is None:
        order: dict[str, None] = {}
        for row in rows:
            for k, v in row.items():
                if isinstance(v, (int, float, np.integer, np.floating)):
                    order.setdefault(k, None)
        keys = list(order)
    out: dict[str, float] = {}
    for k in keys:
        vals = [
            float(row[k])
            for row in rows
            if k in row and isinstance(row[k], (int, float, np.integer, np.floating))
        ]
        if vals:
            out[k] = float(np.mean(vals))
    return out
