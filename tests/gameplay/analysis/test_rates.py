"""GP at fixed rates of questions: interpolation of each family's curve and the paired gap."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gameplay.tournament.analysis import rates


def test_point_names_drop_the_checkpoint_path():
    assert rates.point_name("learned:runs/a-s0:0.55") == "learned:0.55"
    assert rates.point_name("learned:runs/a-s1") == "learned:0.5"
    assert rates.point_name("learned:runs/a,budget=2") == "learned:0.5,budget=2"
    assert rates.point_name("every:4") == "every:4" and rates.point_name("never") == "never"


def _table(monkeypatch, gp, q):
    games = [f"g{i}" for i in range(len(next(iter(gp.values()))))]
    arrays = ({k: np.array(v, float) for k, v in gp.items()}, {k: np.array(v, float) for k, v in q.items()})
    monkeypatch.setattr(rates, "game_table", lambda dirs: (games, *arrays))


def test_gaps_interpolate_both_curves_through_never(monkeypatch):
    # never: 0 q, 10 m; every:4: 4 q, 20 m; learned:0.5: 2 q, 18 m (every's line at 2 q: 15 m)
    gp = {"never": [10, 10], "every:4": [20, 20], "learned:0.5": [18, 18], "every:2,budget=1": [0, 0]}
    q = {"never": [0, 0], "every:4": [4, 4], "learned:0.5": [2, 2], "every:2,budget=1": [1, 1]}
    _table(monkeypatch, gp, q)
    rows = rates.rate_gaps(["a"], rates=(1, 2, 3, 5), n_resamples=50)
    assert [r["every"] for r in rows[:3]] == [12.5, 15.0, 17.5]
    assert [r["learned"] for r in rows[:2]] == [14.0, 18.0]
    assert rows[1]["diff"] == 3.0 and rows[1]["lo"] == rows[1]["hi"] == 3.0  # identical games: no spread
    assert np.isnan(rows[2]["learned"]) and np.isnan(rows[3]["every"])  # outside a curve's range


def test_a_family_without_points_is_an_error(monkeypatch):
    _table(monkeypatch, {"never": [1.0], "every:4": [2.0]}, {"never": [0.0], "every:4": [4.0]})
    with pytest.raises(ValueError, match="learned"):
        rates.rate_gaps(["a"])


def test_the_command_prints_the_table_and_writes_the_json(monkeypatch, tmp_path, capsys):
    gp = {"never": [10, 10], "every:4": [20, 20], "learned:0.5": [18, 18]}
    _table(monkeypatch, gp, {"never": [0, 0], "every:4": [4, 4], "learned:0.5": [2, 2]})
    assert rates.main(["a", "--rates", "2", "--json", str(tmp_path / "r.json")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[2] == "| 2 | 18.00 | 15.00 | +3.00 [+3.00, +3.00] |"
    assert json.loads((tmp_path / "r.json").read_text())[0]["diff"] == 3.0


def test_the_command_reports_bad_input_in_one_line(tmp_path, capsys):
    assert rates.main([str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("gameplay.tournament.analysis.rates: ")


def test_pooled_points_name_families_and_the_plot_is_written(monkeypatch, tmp_path):
    gp = {
        "never": [10, 12],
        "every:4": [20, 22],
        "learned:0.5": [18, 18],
        "uncertainty:1.5,budget=2": [15, 15],
    }
    q = {"never": [0, 0], "every:4": [4, 4], "learned:0.5": [2, 2], "uncertainty:1.5,budget=2": [1, 1]}
    _table(monkeypatch, gp, q)
    pts = {p["asking"]: p for p in rates.pooled_points(["a"], n_resamples=50)}
    assert {k: p["family"] for k, p in pts.items()} == {
        "never": "never", "every:4": "every", "learned:0.5": "learned",
        "uncertainty:1.5,budget=2": "uncertainty,budget",
    }  # fmt: skip
    assert pts["never"]["gp"]["mean"] == 11.0 and pts["every:4"]["questions"]["mean"] == 4.0
    assert rates.main(["a", "--rates", "2", "--plot", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 1000
