"""The env's side-by-side benchmark runs and reports its figures (no timings are asserted: the speed
is for people to read in ``make bench``'s results)."""

from __future__ import annotations

from bench.bench_gameplay import env_vs_plain_walk, side_by_side


def test_env_and_plain_walk_are_reported_side_by_side():
    side = env_vs_plain_walk(rounds=3, env_seconds=0.05, walk_seconds=0.02)
    assert set(side) == {
        "env_agent_steps_per_s",
        "plain_walk_steps_per_s",
        "env_over_plain_walk_percent",
        "warm_env_agent_steps_per_s",
        "warm_env_over_plain_walk_percent",
        "rounds_percent",
    }
    assert side["env_agent_steps_per_s"] > 0 and side["plain_walk_steps_per_s"] > 0
    assert len(side["rounds_percent"]) == 3
    assert side["env_over_plain_walk_percent"] == sorted(side["rounds_percent"])[1]  # the median round
    line = side_by_side(side)
    assert line.startswith("env() ") and "plain walk" in line and "ratio" in line and "target >= 1%" in line
    assert "warm env()" in line
