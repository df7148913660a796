"""Pooling one tournament over several training-seed folders (gameplay.tournament.seeds)."""

from __future__ import annotations

import numpy as np

from gameplay.tournament import parse_spec, run_tournament
from gameplay.tournament.seeds import main, pooled_means

SPEC = """
name: seeds-test
scenarios: [procedural:3]
seeds: 2
mode: regular
lineups:
  - {name: base, navigator: target-only}
  - {name: tuned, navigator: NAV}
"""


def _run(tmp_path, name: str, nav: str):
    out = tmp_path / name
    run_tournament(parse_spec(SPEC.replace("NAV", nav), source="seeds.yaml"), out, progress=False)
    return out


def test_lineups_are_averaged_per_game_over_the_folders_and_paired(tmp_path, capsys):
    a, b = _run(tmp_path, "s0", "follower"), _run(tmp_path, "s1", "oracle")
    (games, per_seed) = pooled_means([a, b], "gp")
    (ga, _), (gb, _) = pooled_means([a], "gp"), pooled_means([b], "gp")
    assert set(games) == {"base", "tuned"} and len(games["tuned"]) == len(ga["tuned"]) > 1
    for g, v in games["tuned"].items():
        assert np.isclose(v, (ga["tuned"][g] + gb["tuned"][g]) / 2)
    assert np.allclose(
        per_seed["tuned"], [np.mean(list(ga["tuned"].values())), np.mean(list(gb["tuned"].values()))]
    )
    capsys.readouterr()
    assert main([str(a), str(b), "--reference", "base", "--metrics", "gp"]) == 0
    row = [r for r in capsys.readouterr().out.splitlines() if r.startswith("| tuned |")][0]
    diff = np.mean([games["tuned"][g] - games["base"][g] for g in games["base"]])
    assert row.rstrip(" |").split("| ")[-1].startswith(f"{diff:+.2f} [")


def test_an_unknown_reference_is_a_one_line_error(tmp_path, capsys):
    a = _run(tmp_path, "s0", "follower")
    capsys.readouterr()
    assert main([str(a), "--reference", "nobody"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nobody" in err
