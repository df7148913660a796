"""The sb3-contrib example (examples/sb3_maskable_ppo.py) as a real client of ``navigator_env``:
a short run learns (the mean episode reward rises) and prints its JSON summary."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sb3_contrib", reason="the 'rl' extra (stable-baselines3, sb3-contrib) is not installed")

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "sb3_maskable_ppo.py"


def _run(*args: str, timeout: float) -> dict:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", PYTHONPATH=str(ROOT))
    out = subprocess.run(
        [sys.executable, str(EXAMPLE), *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_short_run_shows_a_rising_mean_episode_reward():
    summary = _run("--timesteps", "12288", "--eval-games", "procedural:1:2", timeout=120)
    curve = summary["reward_curve"]
    assert len(curve) >= 10, curve
    first, last = sum(curve[:3]) / 3, sum(curve[-3:]) / 3
    assert last > first + 0.5, f"mean episode reward did not rise: {curve}"
    assert {"gp", "random_gp", "sr", "random_sr"} <= set(summary) and summary["episodes"] == 8


@pytest.mark.slow
def test_default_length_beats_the_random_navigator_on_held_out_houses():
    summary = _run(timeout=15 * 60)
    assert summary["gp"] > summary["random_gp"] + 1.0, summary
