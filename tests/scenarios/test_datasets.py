"""NDH, CVDN and R2R readers: validation messages, game reconstruction, asking labels."""

from __future__ import annotations

import json
import math
import os
import statistics
from pathlib import Path

import pytest

from scenarios.datasets import (
    asking_labels,
    cvdn_dialogs_to_games,
    r2r_to_games,
    read_cvdn,
    read_ndh,
    read_r2r,
    reconstruct_games,
)
from scenarios.errors import DataFileError, ScenarioError
from scenarios.scene import DialogTurn, Game

# A toy game on viewpoints a..f: the navigator walks a b c d e f, asks at b (index 1) and d (index 3).
TRAJ = ["a", "b", "c", "d", "e", "f"]
Q1 = [
    {"nav_idx": 1, "role": "navigator", "message": "where?"},
    {"nav_idx": 1, "role": "oracle", "message": "left"},
]
Q2 = [
    {"nav_idx": 3, "role": "navigator", "message": "now?"},
    {"nav_idx": 3, "role": "oracle", "message": "go on"},
]


def ndh_record(inst_idx: int, history: list[str], dialog: list[dict], player: list[str], **over) -> dict:
    pano = player[0]
    rec = {
        "inst_idx": inst_idx,
        "game_idx": 7,
        "scan": "tiny",
        "target": "towel",
        "start_pano": {"pano": pano, "heading": 1.5, "elevation": 30.0},
        "nav_history": history,
        "dialog_history": dialog,
        "player_path": player,
        "planner_path": [pano, "f"],
        "end_panos": ["f", "g"],
        "nav_camera": [],
        "R2R_spl": 0.0,
    }
    rec.update(over)
    return rec


def toy_game_records() -> list[dict]:
    return [
        ndh_record(100, [], [], ["a", "b"]),
        ndh_record(101, ["a", "b"], Q1, ["b", "c", "d"]),
        ndh_record(102, ["a", "b", "c", "d"], Q1 + Q2, ["d", "e", "f"]),
    ]


def write_json(tmp_path: Path, data: object, name: str = "data.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(data))
    return p


# ----------------------------------------------------------------------------- NDH records
def test_read_ndh_fields(tmp_path: Path) -> None:
    inst = read_ndh(write_json(tmp_path, toy_game_records()))
    assert [i.inst_idx for i in inst] == [100, 101, 102]
    i = inst[1]
    assert (i.scan, i.game_idx, i.target, i.start_pano) == ("tiny", 7, "towel", "b")
    assert i.start_heading == 1.5  # radians in the file, kept
    assert i.start_elevation == pytest.approx(math.radians(30.0))  # degrees in the file
    assert i.nav_history == ("a", "b") and i.player_path == ("b", "c", "d") and i.end_panos == ("f", "g")
    assert i.dialog == (DialogTurn(1, "navigator", "where?"), DialogTurn(1, "guide", "left"))


def test_trusted_path_uses_player_path_after_its_first_node(tmp_path: Path) -> None:
    recs = [
        ndh_record(1, [], [], ["a", "b", "c"], planner_path=["a", "c"]),  # planner goal reached: player
        ndh_record(2, [], [], ["a", "b", "c"], planner_path=["a", "x"]),  # never reached: planner
        ndh_record(3, [], [], ["a", "b"], planner_path=["a"]),  # goal only at player_path[0]: planner
    ]
    inst = read_ndh(write_json(tmp_path, recs))
    assert [i.trusted_path for i in inst] == [("a", "b", "c"), ("a", "x"), ("a",)]
    assert inst[0].reference_path("planner_path") == ("a", "c")
    assert inst[0].reference_path("player_path") == ("a", "b", "c")
    with pytest.raises(ScenarioError, match="planner_path, player_path, trusted_path"):
        inst[0].reference_path("shortest")


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (
            {"player_path": []},
            r"instance 109 \(index 0\): field 'player_path' must be a non-empty list of viewpoint ids",
        ),
        ({"player_path": "ab"}, r"instance 109 \(index 0\): field 'player_path'"),
        ({"end_panos": [3]}, r"field 'end_panos' must be a non-empty list of viewpoint ids"),
        ({"game_idx": "7"}, r"instance 109 \(index 0\): field 'game_idx' must be an integer"),
        ({"scan": ""}, r"field 'scan' must be a non-empty string"),
        ({"start_pano": {"pano": "a", "heading": 0.0}}, r"field 'start_pano' is missing 'elevation'"),
        (
            {"start_pano": {"pano": "a", "heading": "x", "elevation": 0}},
            r"'start_pano.heading' must be a finite",
        ),
        (
            {"start_pano": {"pano": "z", "heading": 0, "elevation": 0}},
            r"'player_path' starts at a, not at start_pano z",
        ),
        ({"nav_history": ["x", "y"]}, r"'nav_history' ends at y, not at start_pano a"),
        ({"dialog_history": [{"nav_idx": 0, "role": "guide", "message": "hi"}]}, r"turn 0: 'role' must be"),
        (
            {"dialog_history": [{"nav_idx": 5, "role": "oracle", "message": "hi"}]},
            r"turn 0: 'nav_idx' 5 is past",
        ),
        ({"dialog_history": [{"nav_idx": 0, "role": "oracle"}]}, r"turn 0 is missing 'message'"),
    ],
)
def test_read_ndh_names_instance_and_field(tmp_path: Path, change: dict, match: str) -> None:
    rec = ndh_record(109, [], [], ["a", "b"])
    rec.update(change)
    with pytest.raises(DataFileError, match=match) as err:
        read_ndh(write_json(tmp_path, [rec]))
    assert err.value.path.endswith("data.json")


def test_read_ndh_missing_field_and_bad_files(tmp_path: Path) -> None:
    rec = ndh_record(109, [], [], ["a", "b"])
    del rec["planner_path"]
    good = ndh_record(108, [], [], ["a", "b"])
    with pytest.raises(DataFileError, match=r"instance 109 \(index 1\): missing field 'planner_path'"):
        read_ndh(write_json(tmp_path, [good, rec]))
    with pytest.raises(DataFileError, match="nope.json: file not found"):
        read_ndh(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("[{")
    with pytest.raises(DataFileError, match="bad.json: not valid JSON"):
        read_ndh(bad)
    with pytest.raises(DataFileError, match="expected a JSON list of NDH instances, got dict"):
        read_ndh(write_json(tmp_path, {"a": 1}, "obj.json"))
    with pytest.raises(DataFileError, match="record 0: expected an object"):
        read_ndh(write_json(tmp_path, [3], "ints.json"))


def test_read_ndh_cache_follows_file_changes(tmp_path: Path) -> None:
    p = write_json(tmp_path, toy_game_records())
    first = read_ndh(p)
    assert read_ndh(p) == first and read_ndh(p) is not first
    p.write_text(json.dumps(toy_game_records()[:1]))
    os.utime(p, ns=(1, 1))  # a different mtime even on coarse clocks
    assert len(read_ndh(p)) == 1


# ----------------------------------------------------------------------------- reconstruction
def test_reconstruct_toy_game(tmp_path: Path) -> None:
    recs = toy_game_records()
    recs.append(ndh_record(200, ["q", "r"], Q1, ["r", "s"], game_idx=3, scan="other"))
    (g3, g7) = reconstruct_games(read_ndh(write_json(tmp_path, recs)))
    assert g7.game_id == "ndh:tiny:7" and g3.game_id == "ndh:other:3"
    assert g7.human_path == tuple(TRAJ) and g7.start == "a" and g7.end_panos == ("f", "g")
    assert g7.target == "towel" and g7.end_region == "" and g7.source == "ndh"
    assert g7.start_heading == 1.5
    assert [t.nav_idx for t in g7.dialog] == [1, 1, 3, 3] and g7.ask_nodes == (1, 3)
    assert g3.human_path == ("q", "r", "s")


def test_reconstruct_single_instance_without_history_keeps_start(tmp_path: Path) -> None:
    (g,) = reconstruct_games(read_ndh(write_json(tmp_path, [ndh_record(1, [], [], ["a", "b", "c"])])))
    assert g.human_path == ("a", "b", "c")


@pytest.mark.parametrize(
    ("index", "change", "match"),
    [
        (
            1,
            {"nav_history": ["x", "b"]},
            r"instance 101 .*'nav_history' is not a prefix",
        ),
        (1, {"player_path": ["b", "z"]}, r"instance 101 .*'player_path' does not follow"),
        (0, {"player_path": ["a", "z"]}, r"instance 100 .*'player_path' does not follow"),
        (
            1,
            {"dialog_history": [{"nav_idx": 1, "role": "navigator", "message": "other"}]},
            r"instance 101 .*'dialog_history' is not a prefix",
        ),
        (1, {"target": "sink"}, r"instance 101 .*target or end_panos differ"),
    ],
)
def test_reconstruct_rejects_inconsistent_instances(
    tmp_path: Path, index: int, change: dict, match: str
) -> None:
    recs = toy_game_records()
    recs[index].update(change)
    p = write_json(tmp_path, recs)
    with pytest.raises(DataFileError, match=match) as err:
        reconstruct_games(read_ndh(p), path=p)
    assert err.value.path == str(p)


def test_asking_labels() -> None:
    dialog = (
        DialogTurn(0, "navigator", "q"),
        DialogTurn(0, "guide", "a"),
        DialogTurn(2, "navigator", "q"),
        DialogTurn(2, "navigator", "q again"),
        DialogTurn(4, "navigator", "at the end"),  # the last node is not a decision: no label
    )
    g = Game("g", "s", "t", "a", "", ("e",), human_path=("a", "b", "c", "d", "e"), dialog=dialog)
    assert asking_labels(g) == [1, 0, 1, 0]
    assert asking_labels(Game("g", "s", "t", "a", "", ("a",))) == []


# ----------------------------------------------------------------------------- real NDH val_seen
@pytest.fixture(scope="module")
def val_seen(data_dir: Path) -> Path:
    return data_dir / "ndh" / "val_seen.json"


def test_val_seen_reconstructs_94_games(val_seen: Path) -> None:
    instances = read_ndh(val_seen)
    assert len(instances) == 382
    games = reconstruct_games(instances, path=val_seen)
    assert len(games) == 94 and len({g.scan for g in games}) == 45
    assert len({g.game_id for g in games}) == 94
    for g in games:
        assert g.human_path[-1] in g.end_panos, g.game_id
        assert g.start == g.human_path[0]
        assert all(0 <= t.nav_idx < len(g.human_path) for t in g.dialog), g.game_id
        assert all(0 <= h < 2 * math.pi for h in [g.start_heading])
    # The last question of every instance is asked where that instance starts.
    for inst in instances:
        if inst.dialog:
            assert max(t.nav_idx for t in inst.dialog) == len(inst.nav_history) - 1
    assert statistics.mean(len(g.human_path) for g in games) == pytest.approx(27.9, abs=0.1)
    turns = statistics.mean(sum(t.speaker == "navigator" for t in g.dialog) for g in games)
    assert turns == pytest.approx(3.22, abs=0.01)


def test_val_seen_asking_label_rate(val_seen: Path) -> None:
    games = reconstruct_games(read_ndh(val_seen))
    labels = [x for g in games for x in asking_labels(g)]
    assert len(labels) == sum(len(g.human_path) - 1 for g in games)
    rate = sum(labels) / len(labels)
    assert 0.10 < rate < 0.15  # 299 / 2524 = 11.8 % (11.4 % per node counting the last nodes too)


# ----------------------------------------------------------------------------- CVDN dialogs
def cvdn_record(**over) -> dict:
    rec = {
        "idx": 12,
        "scan": "tiny",
        "target": "plant",
        "start_pano": {"pano": "a", "heading": 0.5, "elevation": 0.0},
        "end_panos": ["d"],
        "nav_steps": ["a", "b", "c", "b", "d"],
        "dialog_history": Q1 + Q2,
        "planner_nav_steps": ["a", "b", "d"],
        "stop_history": ["c", "d"],
        "navigator_game_quality": 5,
        "problem": 0,
    }
    rec.update(over)
    return rec


def test_read_cvdn_and_games(tmp_path: Path) -> None:
    recs = [cvdn_record(), cvdn_record(idx=13, stop_history=[2, 4])]
    d, d2 = read_cvdn(write_json(tmp_path, recs))
    assert (d.idx, d.game_idx, d.scan, d.target, d.start_pano) == (12, 12, "tiny", "plant", "a")
    assert d.nav_steps == ("a", "b", "c", "b", "d") and d.planner_nav_steps == ("a", "b", "d")
    assert d.stop_history == ("c", "d") and d2.stop_history == ("c", "d")  # indices into nav_steps
    assert d.dialog[1] == DialogTurn(1, "guide", "left")
    g, _ = cvdn_dialogs_to_games([d, d2])
    assert g.game_id == "cvdn-dialog:tiny:12" and g.human_path == d.nav_steps and g.start == "a"
    assert g.end_panos == ("d",) and g.start_heading == 0.5 and g.ask_nodes == (1, 3)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"nav_steps": []}, r"dialog 12 \(index 0\): field 'nav_steps' must be a non-empty list"),
        ({"nav_steps": ["b", "a"]}, r"dialog 12 .*'nav_steps' starts at b, not at start_pano a"),
        ({"stop_history": [9]}, r"dialog 12 .*'stop_history': index 9 is outside nav_steps"),
        ({"stop_history": "d"}, r"field 'stop_history' must be a list"),
        (
            {"dialog_history": [{"nav_idx": 5, "role": "oracle", "message": "x"}]},
            r"'nav_idx' 5 is past the last of 5",
        ),
        ({"idx": None}, r"record 0: field 'idx' must be an integer"),
    ],
)
def test_read_cvdn_errors(tmp_path: Path, change: dict, match: str) -> None:
    with pytest.raises(DataFileError, match=match):
        read_cvdn(write_json(tmp_path, [cvdn_record(**change)]))


# ----------------------------------------------------------------------------- R2R
def r2r_record(**over) -> dict:
    rec = {"path_id": 55, "scan": "tiny", "path": ["a", "b", "c"], "heading": 2.0, "distance": 4.5}
    rec["instructions"] = ["Walk to the end.", "Go straight.", "Stop at c."]
    rec.update(over)
    return rec


def test_read_r2r_and_games(tmp_path: Path) -> None:
    (p,) = read_r2r(write_json(tmp_path, [r2r_record()]))
    assert (p.path_id, p.scan, p.path, p.heading, p.distance) == (55, "tiny", ("a", "b", "c"), 2.0, 4.5)
    assert len(p.instructions) == 3
    (g,) = r2r_to_games([p])
    assert g.game_id == "r2r:tiny:55" and g.target == "" and g.start == "a" and g.end_panos == ("c",)
    assert g.human_path == ("a", "b", "c") and g.instructions == p.instructions and g.start_heading == 2.0


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"path": []}, r"path 55 \(index 0\): field 'path' must be a non-empty list of viewpoint ids"),
        ({"heading": "north"}, r"path 55 .*field 'heading' must be a finite number"),
        ({"instructions": "go"}, r"field 'instructions' must be a non-empty list of strings"),
        ({"distance": None}, r"field 'distance' must be a finite number"),
    ],
)
def test_read_r2r_errors(tmp_path: Path, change: dict, match: str) -> None:
    with pytest.raises(DataFileError, match=match):
        read_r2r(write_json(tmp_path, [r2r_record(**change)]))


def test_real_r2r_val_seen(data_dir: Path) -> None:
    paths = read_r2r(data_dir / "r2r" / "R2R_val_seen.json")
    assert len(paths) == 340 and all(len(p.instructions) >= 3 for p in paths)
    assert len({g.game_id for g in r2r_to_games(paths)}) == 340
