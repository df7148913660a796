"""Loading all 90 Matterport scans (ours: scipy.csgraph, dense arrays) vs the published VLN code's way
(networkx all-pairs Dijkstra paths + lengths), and generating 100 procedural houses."""

from __future__ import annotations

import time
import tracemalloc
from pathlib import Path

from scenarios.graph import load_connectivity
from scenarios.procedural import generate_house

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def _networkx_load(paths: list[Path]) -> None:
    import json

    import networkx as nx
    import numpy as np

    for p in paths:  # as in the R2R/CVDN code's load_nav_graphs + dijkstra
        data = json.loads(p.read_text())
        g = nx.Graph()
        for item in data:
            if item["included"]:
                for j, conn in enumerate(item["unobstructed"]):
                    if conn and data[j]["included"]:
                        a = np.array(item["pose"])[[3, 7, 11]]
                        b = np.array(data[j]["pose"])[[3, 7, 11]]
                        g.add_edge(item["image_id"], data[j]["image_id"], weight=float(np.linalg.norm(a - b)))
        dict(nx.all_pairs_dijkstra_path(g))
        dict(nx.all_pairs_dijkstra_path_length(g))


def _measure(fn) -> tuple[float, float]:
    tracemalloc.start()
    t = time.perf_counter()
    fn()
    dt = time.perf_counter() - t
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return dt, peak


def run() -> dict:
    out: dict = {}
    conn = DATA / "matterport" / "connectivity"
    paths = sorted(conn.glob("*_connectivity.json"))
    if paths:
        ours, ours_mem = _measure(lambda: [load_connectivity(p) for p in paths])
        t = time.perf_counter()
        [load_connectivity(p) for p in paths]
        ours_nomem = time.perf_counter() - t
        _, nx_mem = _measure(lambda: _networkx_load(paths))  # tracemalloc slows it: time it apart
        t = time.perf_counter()
        _networkx_load(paths)
        nx_t = time.perf_counter() - t
        out.update(
            {
                "scans": len(paths),
                "load_90_scans_s": round(ours_nomem, 3),
                "load_90_scans_peak_MiB": round(ours_mem, 1),
                "networkx_90_scans_s": round(nx_t, 3),
                "networkx_90_scans_peak_MiB": round(nx_mem, 1),
                "speedup_vs_networkx": round(nx_t / ours_nomem, 1),
                "target": "all 90 scans loaded and precomputed < 1 s",
            }
        )
    else:
        out["scans"] = "skipped: ../shared/data absent"
    t = time.perf_counter()
    houses = [generate_house(seed) for seed in range(100)]
    out["procedural_100_houses_s"] = round(time.perf_counter() - t, 3)
    out["procedural_viewpoints_mean"] = round(sum(len(h.graph) for h in houses) / len(houses), 1)
    return out
