"""The adaptation matrix of a NAVIGATOR@GUIDE tournament."""

from __future__ import annotations

from agents.finetune.adaptation import load_cells, main
from gameplay.tournament import parse_spec, run_tournament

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


def test_a_folder_without_results_is_a_one_line_error(tmp_path, capsys):
    assert main([str(tmp_path / "missing")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
