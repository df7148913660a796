"""Metrics on hand-built graphs with values worked out by hand, plus a cross-check against a plain
per-formula implementation on networkx distances."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gameplay import metrics as M
from gameplay.metrics import (
    TrajectoryError,
    asking_metrics,
    cls,
    dtw,
    goal_progress,
    mean_metrics,
    nav_error,
    navigation_metrics,
    ndtw,
    oracle_success,
    path_length,
    sdtw,
    spl,
    success,
)
from scenarios.errors import ScenarioError, UnknownViewpointError
from scenarios.graph import NavGraph

# a(0,0) - b(2,0) - c(4,0) - d(6,0), branch c - e(4,2), spur d - f(6,3) (exactly 3 m), g isolated.
#
#                 e       f
#                 |       |
#   a --- b ----- c ----- d            g (far away, no edge)
#
# Shortest-path distances: a-b 2, a-c 4, a-d 6, a-e 6, a-f 9, c-e 2, d-e 4, d-f 3, c-f 5, b-e 4.
IDS = ["a", "b", "c", "d", "e", "f", "g"]
POS = [(0, 0, 0), (2, 0, 0), (4, 0, 0), (6, 0, 0), (4, 2, 0), (6, 3, 0), (50, 50, 0)]
EDGES = [("a", "b"), ("b", "c"), ("c", "d"), ("c", "e"), ("d", "f")]


@pytest.fixture(scope="module")
def g() -> NavGraph:
    ix = {v: i for i, v in enumerate(IDS)}
    return NavGraph("line", IDS, np.array(POS, float), [(ix[u], ix[v]) for u, v in EDGES])


def test_graph_distances_as_drawn(g):
    assert g.distance("a", "e") == 6 and g.distance("d", "f") == 3 and g.distance("a", "f") == 9
    assert math.isinf(g.distance("a", "g"))


# ------------------------------------------------------------------------------ path length
def test_path_length_sums_distinct_steps(g):
    assert path_length(g, ["a", "b", "b", "c"]) == 4.0  # the repeated b adds nothing
    assert path_length(g, ["a"]) == 0.0
    assert path_length(g, ["a", "a", "a"]) == 0.0
    assert path_length(g, ["a", "b", "c", "e", "c", "d", "f"]) == 13.0


def test_path_length_non_adjacent_names_both_viewpoints(g):
    with pytest.raises(TrajectoryError, match=r"viewpoints b and d are consecutive but not adjacent") as err:
        path_length(g, ["a", "b", "d"])
    assert isinstance(err.value, ScenarioError)
    assert err.value.viewpoints == ("b", "d")
    with pytest.raises(TrajectoryError, match="viewpoints a and g"):
        path_length(g, ["a", "g"])


def test_empty_and_unknown(g):
    with pytest.raises(TrajectoryError, match="empty trajectory"):
        path_length(g, [])
    with pytest.raises(UnknownViewpointError, match="'zz' is not in scan 'line'"):
        nav_error(g, ["a", "zz"], "b")
    with pytest.raises(TrajectoryError, match="out of range"):
        path_length(g, [0, 99])
    with pytest.raises(TrajectoryError, match="out of range"):
        path_length(g, np.array([-1, 0]))


# ------------------------------------------------------------------------------ errors, success
def test_nav_error_success_strict(g):
    assert nav_error(g, ["a", "b", "c"], "d") == 2.0
    assert success(g, ["a", "b", "c"], "d")
    assert nav_error(g, ["d", "f"], "d") == 3.0
    assert not success(g, ["d", "f"], "d")  # exactly 3 m is a failure (strict <)
    assert not success(g, ["a"], "d")


def test_oracle_success(g):
    traj = ["a", "b", "c", "d", "c", "b"]
    assert not success(g, traj, "d") and oracle_success(g, traj, "d")  # passed d, stopped 4 m away
    assert not oracle_success(g, traj, "f")  # nearest approach to f is d, exactly 3 m
    assert oracle_success(g, traj + ["c", "d", "f"], "f")


# ------------------------------------------------------------------------------ goal progress
def test_goal_progress_closest_end_pano(g):
    assert goal_progress(g, ["a", "b", "c"], "a", ["d", "e"]) == 6 - 2
    # end panos f (9 m from a) and e (6 m): progress is measured to the closest one at each end
    assert goal_progress(g, ["a", "b", "c"], "a", ["f", "e"]) == 6 - 2
    assert goal_progress(g, ["a", "b", "c", "d"], "a", ["f", "e"]) == 6 - 3
    assert goal_progress(g, ["a"], "a", ["d"]) == 0.0
    assert goal_progress(g, ["b", "a"], "b", ["d"]) == 4 - 6  # moving away is negative


# ------------------------------------------------------------------------------ SPL
def test_spl(g):
    assert spl(g, ["a", "b", "c", "d"], "a", "d") == 1.0
    assert spl(g, ["a", "b", "c", "e", "c", "d"], "a", "d") == pytest.approx(6 / 10)
    assert spl(g, ["a", "b", "c"], "a", "d") == 1.0  # 2 m short is a success; PL 4 < d(a, d) = 6
    assert spl(g, ["a", "b"], "a", "d") == 0.0  # 4 m short: failure


def test_spl_failure_and_zero_shortest_path(g):
    assert spl(g, ["a", "b", "c", "d"], "a", "e") == 0.0  # d is 4 m from e
    assert spl(g, ["a"], "a", "a") == 1.0  # start == goal and never moved
    assert spl(g, ["a", "a"], "a", "a") == 1.0
    assert spl(g, ["a", "b", "a"], "a", "a") == 0.0  # start == goal but moved: 0, not 0/4
    assert spl(g, ["a", "b"], "a", "a") == 0.0


# ------------------------------------------------------------------------------ DTW, nDTW, SDTW
def test_dtw_by_hand(g):
    # cost rows R = (a, b, c), columns Q = (a, b, c, e):
    #   a: 0 2 4 6      D: 0 2 6 12
    #   b: 2 0 2 4         2 0 2  6
    #   c: 4 2 0 2         6 2 0  2   -> DTW = 2
    assert dtw(g, ["a", "b", "c"], ["a", "b", "c", "e"]) == pytest.approx(2.0)
    assert dtw(g, ["a", "b", "c", "e"], ["a", "b", "c"]) == pytest.approx(2.0)  # symmetric
    assert ndtw(g, ["a", "b", "c"], ["a", "b", "c", "e"]) == pytest.approx(math.exp(-2 / 9))
    # goal c, final e 2 m away: success, so SDTW = nDTW
    assert sdtw(g, ["a", "b", "c"], ["a", "b", "c", "e"]) == pytest.approx(math.exp(-2 / 9))
    # R = (a, b, c, d), Q = (a, b): rows c, d can only match b: 0 + 0 + 2 + 4 = 6
    assert dtw(g, ["a", "b", "c", "d"], ["a", "b"]) == pytest.approx(6.0)
    assert ndtw(g, ["a", "b", "c", "d"], ["a", "b"]) == pytest.approx(math.exp(-6 / 12))
    assert sdtw(g, ["a", "b", "c", "d"], ["a", "b"]) == 0.0  # ends 4 m from d


def test_dtw_identical_and_repeats(g):
    assert dtw(g, ["a", "b", "c", "d"], ["a", "b", "c", "d"]) == 0.0
    assert ndtw(g, ["a", "b", "c", "d"], ["a", "a", "b", "b", "c", "d", "d"]) == 1.0
    assert ndtw(g, ["a"], ["a"]) == 1.0
    assert dtw(g, ["a"], ["a", "b", "c"]) == pytest.approx(0 + 2 + 4)


def test_dtw_unreachable_is_infinite(g):
    assert math.isinf(dtw(g, ["a", "b"], ["g"]))
    assert ndtw(g, ["a", "b"], ["g"]) == 0.0


def _dtw_naive(cost: np.ndarray) -> float:
    m, n = cost.shape
    d = np.full((m + 1, n + 1), math.inf)
    d[0, 0] = 0.0
    for i in range(1, m + 1):
        for j in range(1, n + 1):
            d[i, j] = cost[i - 1, j - 1] + min(d[i - 1, j], d[i, j - 1], d[i - 1, j - 1])
    return float(d[m, n])


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (7, 1), (5, 20), (20, 5), (6, 45), (45, 60), (3, 120)])
def test_dtw_dp_matches_naive_recurrence(shape):
    rng = np.random.default_rng(sum(shape))
    for trial in range(5):
        cost = rng.random(shape) * 10
        if trial == 4:
            cost[rng.integers(shape[0]), rng.integers(shape[1])] = math.inf
        assert M._dtw_cost(cost) == pytest.approx(_dtw_naive(cost), rel=1e-12, abs=1e-12)


# ------------------------------------------------------------------------------ CLS
def test_cls_by_hand(g):
    # full coverage, PL(R) = 4, PL(Q) = 6: LS = 4 / (4 + 2)
    assert cls(g, ["a", "b", "c"], ["a", "b", "c", "e"]) == pytest.approx(2 / 3)
    assert cls(g, ["a", "b", "c", "d"], ["a", "b", "c", "d"]) == pytest.approx(1.0)
    # R = (a, b, c, d), Q = (a, b): coverage (1 + 1 + e^-2/3 + e^-4/3) / 4, EPL = 6 * cov, PL(Q) = 2
    cov = (2 + math.exp(-2 / 3) + math.exp(-4 / 3)) / 4
    epl = 6 * cov
    assert cls(g, ["a", "b", "c", "d"], ["a", "b"]) == pytest.approx(cov * epl / (epl + abs(epl - 2)))


def test_cls_zero_lengths(g):
    assert cls(g, ["a"], ["a"]) == 1.0  # EPL = PL(Q) = 0: length score 1
    assert cls(g, ["a"], ["a", "a"]) == 1.0
    assert cls(g, ["a"], ["a", "b"]) == 0.0  # EPL = 0 but the agent moved
    cov = (1 + math.exp(-2 / 3)) / 2
    assert cls(g, ["a", "b"], ["a"]) == pytest.approx(cov * 0.5)  # PL(Q) = 0: LS = EPL / 2 EPL


# ------------------------------------------------------------------------------ all at once
def test_navigation_metrics_agree_with_single_functions(g):
    traj, ref, ends = ["a", "b", "c", "e", "c", "d"], ["a", "b", "c", "d"], ["f", "d"]
    m = navigation_metrics(g, traj, ref, ends)
    assert list(m) == list(M.NAVIGATION_KEYS)
    assert m["gp"] == goal_progress(g, traj, "a", ends) == 6.0
    assert m["spl"] == pytest.approx(spl(g, traj, "a", "d")) == pytest.approx(0.6)
    assert m["sr"] == 1.0 and m["osr"] == 1.0
    assert m["nav_error"] == 0.0 and m["path_length"] == 10.0
    assert m["ndtw"] == pytest.approx(ndtw(g, ref, traj))
    assert m["sdtw"] == pytest.approx(m["ndtw"])
    assert m["cls"] == pytest.approx(cls(g, ref, traj))
    # Q = a b c e c d against R = a b c d: e and the second c both align with c at cost 2 + 0
    assert dtw(g, ref, traj) == pytest.approx(2.0)
    assert m["ndtw"] == pytest.approx(math.exp(-2 / 12))


def test_navigation_metrics_failure(g):
    m = navigation_metrics(g, ["a", "b"], ["a", "b", "c", "d"], ["d"])
    assert m["sr"] == 0.0 and m["spl"] == 0.0 and m["sdtw"] == 0.0 and m["osr"] == 0.0
    assert m["nav_error"] == 4.0 and m["gp"] == 2.0 and m["path_length"] == 2.0


def test_navigation_metrics_accepts_indices(g):
    ids = navigation_metrics(g, ["a", "b", "c", "e"], ["a", "b", "c"], ["d", "e"])
    idx = navigation_metrics(g, [0, 1, 2, 4], np.array([0, 1, 2]), np.array([3, 4]))
    assert ids == idx


def test_navigation_metrics_rejects_non_adjacent(g):
    with pytest.raises(TrajectoryError, match="viewpoints c and f"):
        navigation_metrics(g, ["a", "b", "c", "f"], ["a", "b"], ["d"])


def test_cross_check_against_networkx_formulas():
    """Random graphs and random walks: every metric against a per-formula implementation on networkx."""
    nx = pytest.importorskip("networkx")
    rng = np.random.default_rng(7)
    for _ in range(5):
        n = 30
        pos = rng.random((n, 3)) * [20, 20, 1]
        gx = nx.random_geometric_graph(n, 0.35, pos={i: tuple(p[:2] / 20) for i, p in enumerate(pos)}, seed=1)
        edges = list(gx.edges())
        graph = NavGraph("rand", [f"v{i}" for i in range(n)], pos, edges)
        wx = nx.Graph()
        wx.add_nodes_from(range(n))
        wx.add_weighted_edges_from((i, j, float(np.linalg.norm(pos[i] - pos[j]))) for i, j in edges)
        comp = max(nx.connected_components(wx), key=len)
        sp = dict(nx.all_pairs_dijkstra_path_length(wx))

        def d(u, v, sp=sp):
            return sp[u][v]

        nodes = sorted(comp)
        for _ in range(20):
            s, t = (int(x) for x in rng.choice(nodes, 2))
            ref = nx.dijkstra_path(wx, s, t)
            walk = [s]
            for _ in range(int(rng.integers(0, 25))):
                walk.append(int(rng.choice(list(wx[walk[-1]]) + [walk[-1]])))
            ends = [int(x) for x in rng.choice(nodes, 3)]
            pl = sum(d(u, v) for u, v in zip(walk, walk[1:]) if u != v)
            pl_r = sum(d(u, v) for u, v in zip(ref, ref[1:]))
            ne = d(walk[-1], t)
            sr = float(ne < 3)
            sp_len = d(s, t)
            cost = np.array([[d(r, q) for q in walk] for r in ref])
            nd = math.exp(-_dtw_naive(cost) / (3 * len(ref)))
            cov = float(np.mean([math.exp(-min(d(r, q) for q in walk) / 3) for r in ref]))
            epl = cov * pl_r
            ls = 1.0 if epl + abs(epl - pl) == 0 else epl / (epl + abs(epl - pl))
            expect = {
                "gp": min(d(s, e) for e in ends) - min(d(walk[-1], e) for e in ends),
                "spl": sr * (sp_len / max(pl, sp_len) if sp_len > 0 else float(pl == 0)),
                "sr": sr,
                "osr": float(min(d(v, t) for v in walk) < 3),
                "ndtw": nd,
                "sdtw": sr * nd,
                "nav_error": ne,
                "path_length": pl,
                "cls": cov * ls,
            }
            got = navigation_metrics(
                graph, [f"v{i}" for i in walk], [f"v{i}" for i in ref], [f"v{e}" for e in ends]
            )
            assert got == pytest.approx(expect, rel=1e-9, abs=1e-9)


# ------------------------------------------------------------------------------ asking
def test_asking_metrics_confusion_matrix():
    pred = [1, 0, 1, 0, 0, 1, 0, 0]
    lab = [1, 1, 0, 0, 0, 0, 0, 1]  # TP 1, FN 2, FP 2, TN 3
    m = asking_metrics(pred, lab)
    assert m == pytest.approx(
        {
            "accuracy": 4 / 8,
            "balanced_accuracy": (1 / 3 + 3 / 5) / 2,
            "asks": 3,
            "steps": 8,
            "precision": 1 / 3,
            "recall": 1 / 3,
        }
    )
    assert list(m) == list(M.ASKING_KEYS)


def test_asking_metrics_edge_cases():
    m = asking_metrics([True, False, False, False], [False] * 4)  # only the negative class present
    assert m["balanced_accuracy"] == pytest.approx(3 / 4) and m["accuracy"] == pytest.approx(3 / 4)
    assert m["recall"] == 0.0 and m["precision"] == 0.0 and m["asks"] == 1
    m = asking_metrics([0, 0, 0], [1, 0, 0])  # never asks
    assert m["asks"] == 0 and m["precision"] == 0.0 and m["recall"] == 0.0
    assert m["balanced_accuracy"] == pytest.approx(0.5)
    m = asking_metrics([1, 1], [1, 1])
    assert m["accuracy"] == m["balanced_accuracy"] == m["precision"] == m["recall"] == 1.0
    with pytest.raises(ValueError, match="2 predictions but 3 labels"):
        asking_metrics([0, 1], [0, 1, 1])
    with pytest.raises(ValueError, match="no decisions"):
        asking_metrics([], [])


# ------------------------------------------------------------------------------ means
def test_mean_metrics():
    rows = [{"a": 1, "b": True, "name": "x"}, {"a": 3, "b": False, "c": 2.5}]
    assert mean_metrics(rows) == {"a": 2.0, "b": 0.5, "c": 2.5}
    assert mean_metrics(rows, keys=["c", "a"]) == {"c": 2.5, "a": 2.0}
    assert list(mean_metrics(rows, keys=["c", "a"])) == ["c", "a"]
    assert mean_metrics([]) == {}
