"""``gameplay score`` on the real NDH val_seen split (skipped when ../shared/data is absent)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import gameplay.cli
from gameplay.score import PredictionError, score_predictions
from scenarios.datasets import read_ndh
from scenarios.errors import ScenarioError
from scenarios.graph import load_connectivity


@pytest.fixture(scope="module")
def data_dir() -> Path:
    d = Path(__file__).resolve().parents[2].parent / "shared" / "data"
    if not (d / "ndh" / "val_seen.json").is_file():
        pytest.skip(f"real data not found at {d}")
    return d


@pytest.fixture(scope="module")
def ndh(data_dir) -> Path:
    return data_dir / "ndh" / "val_seen.json"


@pytest.fixture(scope="module")
def instances(ndh):
    return read_ndh(ndh)


def _preds(instances, field="planner_path", triples=True):
    return [
        {"inst_idx": i.inst_idx, "trajectory": [[v, 0.0, 0.0] if triples else v for v in getattr(i, field)]}
        for i in instances
    ]


@pytest.fixture
def cli(monkeypatch):
    """Run the real ``gameplay`` entry point with only the score command registered."""
    monkeypatch.setattr(gameplay.cli, "COMMAND_MODULES", ["gameplay.score"])
    return lambda argv: gameplay.cli.main([str(a) for a in argv])


# ------------------------------------------------------------------------------ reference figures
def test_planner_path_scores_perfectly(ndh, data_dir, instances):
    summary, rows = score_predictions(ndh, _preds(instances), data_dir)
    assert summary["instances"] == len(rows) == 382
    for k in ("sr", "spl", "ndtw", "sdtw", "osr", "cls"):
        assert summary[k] == pytest.approx(1.0), k
    assert summary["nav_error"] == 0.0
    assert summary["gp"] == pytest.approx(8.29, abs=0.005)  # reference-facts: planner_path end GP 8.29
    assert summary["path_length"] == pytest.approx(8.4, abs=0.05)  # planner_path 8.4 m per game
    assert all(r["sr"] == 1.0 and r["spl"] == pytest.approx(1.0) for r in rows)


def test_player_path_goal_progress(ndh, data_dir, instances):
    summary, rows = score_predictions(ndh, _preds(instances, "player_path"), data_dir)
    assert summary["gp"] == pytest.approx(7.63, abs=0.005)  # reference-facts: player_path end GP 7.63
    # scored against its own path, the player path always succeeds and aligns perfectly
    summary, _ = score_predictions(ndh, _preds(instances, "player_path"), data_dir, "player_path")
    assert summary["sr"] == 1.0 and summary["ndtw"] == pytest.approx(1.0)
    assert summary["gp"] == pytest.approx(7.63, abs=0.005)  # GP does not depend on the path type


def test_plain_viewpoints_and_subset(ndh, data_dir, instances):
    few = instances[:10]
    a, rows_a = score_predictions(ndh, _preds(few, "player_path"), data_dir)
    b, rows_b = score_predictions(ndh, _preds(few, "player_path", triples=False), data_dir)
    assert a == b and rows_a == rows_b
    assert a["instances"] == 10  # only predicted instances are scored
    assert [r["inst_idx"] for r in rows_a] == [i.inst_idx for i in few]


def test_cli_prints_one_json_object_and_writes_rows(cli, ndh, data_dir, instances, tmp_path, capsys):
    preds = tmp_path / "preds.json"
    preds.write_text(json.dumps(_preds(instances)))
    out = tmp_path / "rows" / "per.jsonl"
    rc = cli(["score", "--ndh", ndh, "--predictions", preds, "--data", data_dir, "--per-instance", out])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    summary = json.loads(captured.out)
    assert set(summary) == {
        "gp",
        "spl",
        "sr",
        "osr",
        "ndtw",
        "sdtw",
        "nav_error",
        "path_length",
        "cls",
        "instances",
    }
    assert summary["instances"] == 382 and summary["sr"] == 1.0
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(rows) == 382 and rows[0]["inst_idx"] == instances[0].inst_idx
    assert not [p for p in out.parent.iterdir() if p.name != "per.jsonl"]  # no temporary file left


def test_cli_against_pairs_the_shared_instances(cli, ndh, data_dir, instances, tmp_path, capsys):
    planner, player = tmp_path / "planner.json", tmp_path / "player.json"
    planner.write_text(json.dumps(_preds(instances)))
    player.write_text(json.dumps(_preds(instances[:50], "player_path")))
    rc = cli(["score", "--ndh", ndh, "--predictions", planner, "--data", data_dir, "--against", player])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    vs = json.loads(captured.out)["against"]
    assert vs["instances"] == 50 and vs["file"] == str(player)
    a, _ = score_predictions(ndh, _preds(instances[:50]), data_dir)
    b, _ = score_predictions(ndh, _preds(instances[:50], "player_path"), data_dir)
    for key in ("gp", "spl", "sr", "ndtw"):
        assert vs[key]["diff"] == pytest.approx(a[key] - b[key])
        assert vs[key]["lo"] <= vs[key]["diff"] <= vs[key]["hi"]
    assert vs["sr"]["lo"] > 0 and vs["sr"]["p_value"] < 0.05  # the planner path always succeeds
    # a file shares no instance with the other: a clear error, exit 2
    none = tmp_path / "none.json"
    none.write_text(json.dumps(_preds(instances[50:60])))
    assert cli(["score", "--ndh", ndh, "--predictions", none, "--data", data_dir, "--against", player]) == 2
    assert "no instance is predicted in both" in capsys.readouterr().err


def test_cli_data_from_environment(cli, ndh, data_dir, instances, tmp_path, capsys, monkeypatch):
    preds = tmp_path / "preds.json"
    preds.write_text(json.dumps(_preds(instances[:3])))
    monkeypatch.delenv("CVDN_DATA", raising=False)
    assert cli(["score", "--ndh", ndh, "--predictions", preds]) == 2
    assert "--data is needed" in capsys.readouterr().err
    monkeypatch.setenv("CVDN_DATA", str(data_dir))
    assert cli(["score", "--ndh", ndh, "--predictions", preds]) == 0
    assert json.loads(capsys.readouterr().out)["instances"] == 3


# ------------------------------------------------------------------------------ bad predictions
def _non_neighbour(data_dir, inst):
    graph, _ = load_connectivity(data_dir / "matterport" / "connectivity" / f"{inst.scan}_connectivity.json")
    start = inst.planner_path[0]
    near = set(graph.neighbours(start)) | {start}
    return next(v for v in graph.ids if v not in near)


@pytest.mark.parametrize(
    "case",
    [
        "unknown_instance",
        "unknown_viewpoint",
        "not_adjacent",
        "empty",
        "wrong_start",
        "duplicate",
        "bad_step",
    ],
)
def test_bad_prediction_exits_2_and_writes_nothing(case, cli, ndh, data_dir, instances, tmp_path, capsys):
    good = _preds(instances[:5])
    inst = instances[5]
    start = inst.planner_path[0]
    bad = {"inst_idx": inst.inst_idx, "trajectory": [[v, 0, 0] for v in inst.planner_path]}
    expect = [f"instance {inst.inst_idx}"]
    if case == "unknown_instance":
        bad["inst_idx"] = 999999
        expect = ["instance 999999", "not in"]
    elif case == "unknown_viewpoint":
        bad["trajectory"].append(["0123456789abcdef", 0, 0])
        expect += ["viewpoint 0123456789abcdef is not in scan", inst.scan]
    elif case == "not_adjacent":
        far = _non_neighbour(data_dir, inst)
        bad["trajectory"] = [[start, 0, 0], [far, 0, 0]]
        expect += [start, far, "not adjacent"]
    elif case == "empty":
        bad["trajectory"] = []
        expect += ["empty trajectory"]
    elif case == "wrong_start":
        bad["trajectory"] = bad["trajectory"][1:]
        expect += [f"starts at viewpoint {inst.planner_path[1]}", start]
    elif case == "duplicate":
        bad = dict(good[0])
        expect = [f"instance {instances[0].inst_idx}", "twice"]
    elif case == "bad_step":
        bad["trajectory"][1] = [3.0, 0, 0]
        expect += ["step 1"]
    preds = tmp_path / "preds.json"
    preds.write_text(json.dumps(good + [bad]))
    out = tmp_path / "per.jsonl"
    out.write_text("previous contents\n")
    rc = cli(["score", "--ndh", ndh, "--predictions", preds, "--data", data_dir, "--per-instance", out])
    captured = capsys.readouterr()
    assert rc == 2
    assert captured.out == ""
    for text in expect:
        assert text in captured.err, (text, captured.err)
    assert out.read_text() == "previous contents\n"  # nothing written half-way
    assert {p.name for p in tmp_path.iterdir()} == {"preds.json", "per.jsonl"}  # no temporary file left


def test_malformed_json(cli, ndh, data_dir, tmp_path, capsys):
    preds = tmp_path / "preds.json"
    preds.write_text('[{"inst_idx": 1, "trajectory": [')
    out = tmp_path / "per.jsonl"
    rc = cli(["score", "--ndh", ndh, "--predictions", preds, "--data", data_dir, "--per-instance", out])
    err = capsys.readouterr().err
    assert rc == 2 and str(preds) in err and "not valid JSON" in err
    assert not out.exists()
    preds.write_text('{"inst_idx": 1}')
    assert cli(["score", "--ndh", ndh, "--predictions", preds, "--data", data_dir]) == 2
    assert "expected a JSON list" in capsys.readouterr().err


def test_library_raises_prediction_error(ndh, data_dir, instances):
    inst = instances[0]
    with pytest.raises(PredictionError, match=f"instance {inst.inst_idx}") as err:
        score_predictions(ndh, [{"inst_idx": inst.inst_idx, "trajectory": [["nowhere", 0, 0]]}], data_dir)
    assert isinstance(err.value, ScenarioError)
    assert err.value.inst_idx == inst.inst_idx and err.value.viewpoint == "nowhere"
    with pytest.raises(ScenarioError, match="unknown path type"):
        score_predictions(ndh, _preds(instances[:1]), data_dir, "shortest_path")
    with pytest.raises(ScenarioError, match="connectivity file not found"):
        score_predictions(ndh, _preds(instances[:1]), data_dir / "nowhere")
