"""The adaptation matrix of a NAVIGATOR@GUIDE tournament."""

from __future__ import annotations

import numpy as np

from gameplay.tournament import parse_spec, run_tournament
from gameplay.tournament.analysis.adaptation import load_cells, load_seeds, main

SPEC = """
name: adaptation-test
scenarios: [procedural:2]
seeds: 1
mode: regular
lineups:
  - {name: start@template, navigator: target-only}
  - {name: start@random, navigator: target-only, guide: random-answer}
  - {name: ft-template@template, navigator: follower}
  - {name: ft-template@random, navigator: follower, guide: random-answer}
"""


def test_matrix_and_paired_gains(tmp_path, capsys):
    out = tmp_path / "t"
    run_tournament(parse_spec(SPEC, source="adaptation.yaml"), out, progress=False)
    keys, cells = load_cells(out)
    assert len(keys) > 0 and set(cells) == {
        (n, g) for n in ("start", "ft-template") for g in ("template", "random")
    }
    assert main([str(out)]) == 0
    text = capsys.readouterr().out
    assert "| start |" in text.split("\n")[4] and "| ft-template @ template |" in text
    gain = float(text.split("| ft-template @ template | ")[1].split(" ")[0])
    assert gain == round(
        float((cells[("ft-template", "template")] - cells[("start", "template")])[:, 0].mean()), 3
    )


def test_seed_folders_average_each_episode_and_give_the_gaps(tmp_path, capsys):
    a, b = tmp_path / "s0", tmp_path / "s1"
    run_tournament(parse_spec(SPEC, source="adaptation.yaml"), a, progress=False)
    other = SPEC.replace(
        "name: ft-template@template, navigator: follower", "name: ft-template@template, navigator: oracle"
    )
    run_tournament(parse_spec(other, source="adaptation.yaml"), b, progress=False)
    keys, cells, seed_gp = load_seeds([a, b])
    (_, ca), (_, cb) = load_cells(a), load_cells(b)
    cell = ("ft-template", "template")
    assert np.allclose(cells[cell], (ca[cell] + cb[cell]) / 2)
    assert seed_gp[cell] == [float(ca[cell][:, 0].mean()), float(cb[cell][:, 0].mean())]
    assert main([str(a), str(b)]) == 0
    text = capsys.readouterr().out
    row = text.rsplit("| ft-template | ", 1)[1].split("\n")[0]  # the gaps table, after the matrix
    own = cells[cell][:, 0] - cells[("ft-template", "random")][:, 0]
    assert row.startswith(f"{own.mean():+.2f} [") and row.endswith("| template |") == (own.mean() > 0)


def test_a_folder_without_results_is_a_one_line_error(tmp_path, capsys):
    assert main([str(tmp_path / "missing")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
