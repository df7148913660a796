"""A tournament killed with SIGKILL mid-run and run again loses no episode and plays none twice."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gameplay.tournament import parse_spec, run_tournament

REPO = Path(__file__).resolve().parents[2]

SPEC = """
name: resume
scenarios: [procedural:10]
seeds: 2
lineups:
  - {name: follower, navigator: follower, asking: "every:4"}
  - {name: random, navigator: random}
"""
COLUMNS = "lineup, scenario, game_id, seed, env_seed, gp, spl, sr, ndtw, questions, steps, record"


def _count(db: Path) -> int:
    try:
        with sqlite3.connect(db, timeout=1.0) as conn:
            return int(conn.execute("SELECT COUNT(*) FROM episodes").fetchone()[0])
    except sqlite3.OperationalError:  # not created yet
        return 0


def _rows(db: Path) -> list[tuple]:
    with sqlite3.connect(db) as conn:
        return conn.execute(
            f"SELECT {COLUMNS} FROM episodes ORDER BY lineup, scenario, game_id, seed"
        ).fetchall()


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_kill_9_and_resume(tmp_path: Path) -> None:
    spec_path = tmp_path / "resume.yaml"
    spec_path.write_text(SPEC)
    out = tmp_path / "run"
    db = out / "results.sqlite"
    cmd = [sys.executable, "-m", "gameplay.cli", "tournament", "run", str(spec_path), "--out", str(out)]
    cmd += ["--batch-size", "1", "--no-progress"]  # a commit every 2 episodes
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 40
    try:
        while _count(db) < 40:
            assert proc.poll() is None, (
                f"the run ended before it could be killed: {proc.stderr.read().decode()}"
            )
            assert time.monotonic() < deadline, "no rows committed in time"
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    spec = parse_spec(SPEC, source="resume.yaml")
    kept = _count(db)
    total = 2 * 80 * 2
    assert 40 <= kept < total, "killed too late to test resuming"

    summary = run_tournament(spec, out, progress=False)
    assert summary.already_done == kept and summary.played == total - kept  # none played twice
    resumed = _rows(db)
    assert len(resumed) == total == len(set((r[0], r[1], r[2], r[3]) for r in resumed))

    reference = tmp_path / "reference"
    run_tournament(spec, reference, progress=False)
    assert resumed == _rows(reference / "results.sqlite")
