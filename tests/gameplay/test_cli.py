"""The ``gameplay`` command line: info, play (batched and human), and clear errors for bad input."""

from __future__ import annotations

import json
import subprocess
import sys

from gameplay.cli import main


def test_info_summarises_a_procedural_house(capsys):
    assert main(["info", "--games", "procedural:1"]) == 0
    out = capsys.readouterr().out
    assert "proc-0 (procedural)" in out and "viewpoints" in out and "The goal room contains" in out


def test_info_on_a_real_house(capsys, data_dir):
    assert main(["info", "--games", "cvdn:VVfe2KiqLaN", "--data", str(data_dir), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert rows[0]["name"] == "VVfe2KiqLaN" and rows[0]["viewpoints"] == 61 and rows[0]["games"] == 20


def test_play_prints_mean_metrics_and_writes_records(capsys, tmp_path):
    args = ["play", "--games", "procedural:4", "--navigator", "oracle", "--seed", "3", "--out", str(tmp_path)]
    assert main(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["episodes"] == 32 and summary["sr"] == 1.0
    assert set(summary) == {"gp", "spl", "sr", "osr", "ndtw", "questions", "steps", "episodes"}
    lines = (tmp_path / "records.jsonl").read_text().splitlines()
    assert len(lines) == 32 and json.loads(lines[0])["trajectory"]
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    # every record says who played: the specs as given, as a tournament's records do
    who = {"navigator": "oracle", "questioner": "template", "guide": "template"}
    assert all(json.loads(x)["lineup"] == who for x in lines)


def test_play_records_carry_the_lineup_as_a_tournament_does(capsys, tmp_path):
    from gameplay.tournament import parse_spec

    specs = {"navigator": "follower", "guide": "random-answer", "asking": "every:4,budget=2"}
    args = ["play", "--games", "procedural:2", "--episodes", "3", "--out", str(tmp_path)]
    assert main(args + [x for k, v in specs.items() for x in (f"--{k}", v)]) == 0
    capsys.readouterr()
    records = [json.loads(x) for x in (tmp_path / "records.jsonl").read_text().splitlines()]
    spec = parse_spec("scenarios: [procedural:2]\nlineups:\n  - " + json.dumps(specs) + "\n", source="t.yaml")
    assert len(records) == 3
    assert all(
        r["lineup"] == {"questioner": "template", **specs} == spec.lineups[0].labels() for r in records
    )


def test_play_episodes_and_asking(capsys):
    base = ["play", "--games", "procedural:3", "--navigator", "follower", "--episodes", "10", "--seed", "1"]
    assert main(base + ["--asking", "every:4"]) == 0
    asking = json.loads(capsys.readouterr().out)
    assert main(base + ["--asking", "never"]) == 0
    silent = json.loads(capsys.readouterr().out)
    assert asking["episodes"] == silent["episodes"] == 10
    assert silent["questions"] == 0 and asking["questions"] > 0
    assert asking["gp"] > silent["gp"]


def test_bad_input_is_a_clear_error(capsys):
    assert main(["play", "--games", "procedural:abc"]) == 2
    assert "procedural:abc" in capsys.readouterr().err
    assert main(["play", "--games", "procedural:2", "--navigator", "nobody"]) == 2
    assert "valid navigator names" in capsys.readouterr().err
    assert main(["play", "--games", "cvdn"]) == 2
    assert "--data" in capsys.readouterr().err
    assert main(["play", "--games", "procedural:2", "--max-turns", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("gameplay play: --max-turns:")


def test_a_person_plays_the_guide_from_the_terminal(tmp_path):
    answers = "\n".join(["turn left and go straight"] * 60) + "\n"
    cmd = [
        sys.executable,
        "-m",
        "gameplay.cli",
        "play",
        "--games",
        "procedural:2",
        "--episodes",
        "1",
        "--navigator",
        "follower",
        "--asking",
        "every:4",
        "--guide",
        "human",
        "--seed",
        "0",
    ]
    proc = subprocess.run(cmd, input=answers, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout[proc.stdout.rindex("{") :])  # after the last prompt
    assert summary["episodes"] == 1 and summary["questions"] >= 1
    assert "you are the guide" in proc.stdout and "The next steps of the shortest path" in proc.stdout


def test_an_old_trainer_name_still_runs_and_says_its_new_name(capsys):
    from gameplay.cli import main

    assert main(["train", "gameplay", "--show-config"]) == 0
    out, err = capsys.readouterr()
    assert "renamed finetune" in err and "learn_asking" in out
    assert main(["train", "finetune", "--show-config"]) == 0
    assert "renamed" not in capsys.readouterr().err
