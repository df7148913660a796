"""The question-cost curve: ``costC`` lineups of several tournament folders pooled per cost (a cost
only in some folders pools those), in a table and a plot; bad input is one line with status 2."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from gameplay.cli import main as cli
from gameplay.tournament.analysis.costsweep import cost_points, main
from gameplay.tournament.seeds import pooled_means


def _tournament(tmp_path, name: str, lineups: list[dict]) -> str:
    spec = {"name": name, "scenarios": ["procedural:2:3"], "seeds": 2, "mode": "general", "lineups": lineups}
    (tmp_path / f"{name}.yaml").write_text(yaml.safe_dump(spec))
    out = tmp_path / name
    assert cli(["tournament", "run", str(tmp_path / f"{name}.yaml"), "--out", str(out), "--no-progress"]) == 0
    return str(out)


def test_cost_lineups_pool_per_cost_and_plot(tmp_path, capsys):
    ask = lambda c, k: {"name": f"cost{c}", "navigator": "follower", "asking": f"every:{k}"}  # noqa: E731
    a = _tournament(tmp_path, "a", [ask(0, 1), ask(2.5, 6), {"name": "other", "navigator": "random"}])
    b = _tournament(tmp_path, "b", [ask(0, 1)])
    points = cost_points([a, b])
    assert [(p["cost"], p["folders"]) for p in points] == [(0.0, 2), (2.5, 1)]
    pooled, _ = pooled_means([a, b], "gp")
    assert points[0]["gp"][0] == pytest.approx(np.mean(list(pooled["cost0"].values())))
    assert points[0]["questions"][0] > points[1]["questions"][0]  # every:1 asks more than every:6
    png = tmp_path / "c.png"
    assert main(["--family", f"x={a},{b}", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "| x | 2.5 | 1 |" in out and png.stat().st_size > 1000
    for bad in (["--family", "nodirs"], ["--family", f"y={tmp_path}/missing"], ["--family", f"z={b}x"]):
        assert main(bad) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
