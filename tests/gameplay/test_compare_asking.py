"""``gameplay compare-asking``: a small grid on two procedural houses writes its table, plot, Pareto
front and areas against every:K, and a rerun resumes."""

from __future__ import annotations

import csv
import json

import pytest

from gameplay.cli import main
from gameplay.commands.compare_asking import build_grid, curve_area, pareto_front

SMALL = ["--games", "procedural:2", "--seeds", "1", "--every", "1,4,8", "--random", "0.2,0.6"]
SMALL += ["--uncertainty", "0.5,1.5", "--budgets", "1,3", "--no-progress", "--resamples", "200"]


def _point(q: float, gp: float, family: str = "f", name: str | None = None) -> dict:
    return {
        "family": family,
        "asking": name or f"{family}:{q}",
        "questions": {"mean": q},
        "gp": {"mean": gp},
    }


def test_small_grid_writes_table_plot_front_and_areas(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare-asking", "--out", str(out)] + SMALL) == 0
    assert "Pareto front" in capsys.readouterr().out
    for ext in ("md", "csv", "json", "png"):
        assert (out / f"compare_asking.{ext}").stat().st_size > 0
    res = json.loads((out / "compare_asking.json").read_text())
    names = [p["asking"] for p in res["points"]]
    assert names[:3] == ["every:1", "every:4", "every:8"] and {"oracle", "never", "always,budget=3"} <= set(
        names
    )
    assert all(p["episodes"] == 16 and p["games"] == 16 for p in res["points"])
    # every point of the front is dominated by no point
    pts = {p["asking"]: p for p in res["points"]}
    for name in res["pareto"]:
        q, g = pts[name]["questions"]["mean"], pts[name]["gp"]["mean"]
        for o in res["points"]:
            oq, og = o["questions"]["mean"], o["gp"]["mean"]
            assert not (oq <= q and og >= g and (oq < q or og > g)), (name, o["asking"])
    assert pts["never"]["questions"]["mean"] == 0 and "never" in res["pareto"]
    assert res["areas"]["every"]["area"] == 0.0 and res["areas"]["oracle"] is None
    with (out / "compare_asking.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["asking"] for r in rows] == names and {r["pareto"] for r in rows} == {"0", "1"}
    assert "| every | `every:1`" in (out / "compare_asking.md").read_text()
    # a rerun plays nothing new
    assert main(["compare-asking", "--out", str(out)] + SMALL) == 0
    assert "already done" in capsys.readouterr().err


def test_bad_arguments_exit_2(tmp_path, capsys):
    assert main(["compare-asking", "--out", str(tmp_path / "x"), "--every", "1,x"]) == 2
    assert "--every '1,x'" in capsys.readouterr().err
    bad = ["compare-asking", "--out", str(tmp_path / "y"), "--learned", str(tmp_path), "--every", "2"]
    assert main(bad + ["--games", "procedural:1"]) == 2  # learned:DIR cannot drive the follower
    assert "learned" in capsys.readouterr().err


def test_curve_area_and_front():
    ref = [_point(1, 1.0, "every"), _point(3, 3.0, "every")]
    assert curve_area(ref, ref)["area"] == 0.0
    up = [_point(0, 2.0), _point(2, 4.0), _point(4, 4.0)]
    a = curve_area(up, ref)  # over questions 1..3: up - ref is 2, 2, 1 at 1, 2, 3
    assert a["q_lo"] == 1 and a["q_hi"] == 3 and a["area"] == pytest.approx(2.0 + 1.5)
    assert curve_area([_point(5, 1.0), _point(6, 1.0)], ref) is None  # no common range
    assert curve_area([_point(2, 1.0)], ref) is None
    pts = [_point(0, 1, name="a"), _point(1, 1, name="b"), _point(1, 2, name="c"), _point(2, 2, name="d")]
    assert pareto_front(pts) == ["a", "c"]
    grid = build_grid(every=(2,), random=(), uncertainty=(0.5,), budgets=(1,), has_distribution=False)
    assert [p.asking for p in grid] == [
        "every:2",
        "always,budget=1",
        "every:2,budget=1",
        "random:0.5,budget=1",
        "oracle,budget=1",
        "oracle",
        "never",
    ]
