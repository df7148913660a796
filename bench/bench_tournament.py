"""Tournament throughput: episodes per second of the demo's scripted lineups with 1 and 2 local
workers (same spec, fresh directories), and the results store's cost per episode (SQLite writes in the
parent) beside the episode play time, both measured in the 1-worker run. Beside the speedup, the
speedup that 2 processes get on pure-Python work on the same machine at the same time (its baseline:
a shared or busy machine gives less than 2)."""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import yaml

from gameplay.tournament import parse_spec, run_tournament

DEMO = Path(__file__).resolve().parents[1] / "scenarios" / "tournaments" / "demo.yaml"
SCENARIO = "procedural:12"  # the demo's lineups on fewer houses: 7 lineups x 96 games x 2 seeds


def _burn(n: int) -> float:
    t = time.perf_counter()
    s = 0
    for i in range(n):
        s += i * i
    return time.perf_counter() - t


def _parallel_capacity(n: int = 5_000_000) -> float:
    """How much faster 2 spawned processes do 2 pure-Python jobs than 1 process doing both: the
    speedup this machine offers right now (about 2 on 2 idle cores, less when they are shared)."""
    import multiprocessing as mp

    serial = _burn(n) + _burn(n)
    with mp.get_context("spawn").Pool(2) as pool:
        pool.map(_burn, [1000, 1000])  # started and warm
        t = time.perf_counter()
        pool.map(_burn, [n, n])
        parallel = time.perf_counter() - t
    return serial / parallel


def run() -> dict:
    raw = yaml.safe_load(DEMO.read_text())
    raw["scenarios"] = [SCENARIO]
    spec = parse_spec(raw, source="bench_tournament")
    out: dict = {
        "spec": f"demo lineups ({len(spec.lineups)}) on {SCENARIO}, {spec.seeds} seeds",
        "cpus": os.cpu_count(),
    }
    with tempfile.TemporaryDirectory(prefix="bench_tournament_") as tmp:
        one = run_tournament(spec, Path(tmp) / "w1", workers=1, progress=False)
        two = run_tournament(spec, Path(tmp) / "w2", workers=2, progress=False)
        db_bytes = (Path(tmp) / "w1" / "results.sqlite").stat().st_size
    n = one.played
    out.update(
        {
            "episodes": n,
            "workers_1_episodes_per_s": round(one.episodes_per_second, 1),
            "workers_2_episodes_per_s": round(two.episodes_per_second, 1),
            "speedup_2_vs_1": round(two.episodes_per_second / one.episodes_per_second, 2),
            "baseline: pure-CPU speedup of 2 processes vs 1 on this machine now": round(
                _parallel_capacity(), 2
            ),
            "workers_1_wall_s": round(one.wall_seconds, 2),
            "workers_2_wall_s (incl. spawning 2 processes)": round(two.wall_seconds, 2),
            "play_ms_per_episode (workers=1, inside BatchRunner)": round(1000 * one.play_seconds / n, 3),
            "store_ms_per_episode (workers=1, SQLite writes)": round(1000 * one.store_seconds / n, 3),
            "store_overhead_vs_play_percent": round(100 * one.store_seconds / one.play_seconds, 1),
            "db_kib_per_episode": round(db_bytes / n / 1024, 2),
            "target": "demo tournament well under 2 minutes on 2 cores; store writes a small fraction of play time",
        }
    )
    return out
