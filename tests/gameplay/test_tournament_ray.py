"""The Ray backend (a local Ray instance) gives the same results as playing in-process.

Skipped cleanly where ray is not installed or a local instance cannot start.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

from gameplay.tournament import parse_spec, run_tournament

SPEC = """
scenarios: [procedural:2]
seeds: 2
lineups:
  - {name: follower, navigator: follower, asking: oracle}
  - {name: regular, navigator: follower, mode: regular, guide: random-answer}
"""
COLUMNS = "lineup, scenario, game_id, seed, env_seed, gp, spl, questions, steps, transcript, record"


def _rows(out: Path) -> list[tuple]:
    with sqlite3.connect(out / "results.sqlite") as conn:
        return conn.execute(
            f"SELECT {COLUMNS} FROM episodes ORDER BY lineup, scenario, game_id, seed"
        ).fetchall()


def test_ray_backend_matches_local(local_ray, tmp_path: Path) -> None:
    spec = parse_spec(SPEC, source="ray.yaml")
    local = run_tournament(spec, tmp_path / "local", workers=1, progress=False)
    remote = run_tournament(spec, tmp_path / "ray", workers=2, backend="ray", batch_size=3, progress=False)
    assert remote.played == local.played == local.total == 2 * 16 * 2
    assert _rows(tmp_path / "ray") == _rows(tmp_path / "local")
    assert local_ray.is_initialized()  # a running instance is used, not shut down
