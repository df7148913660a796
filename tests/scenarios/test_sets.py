"""Game-set specs: parsing, loading each kind, file lookup, game checks, house splits."""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path

import pytest

import scenarios.sets as sets_module
from scenarios.errors import DataFileError, ScenarioError
from scenarios.graph import NavGraph
from scenarios.scene import N_VIEWS, Game, Scene
from scenarios.sets import (
    PROCEDURAL_SEED_STRIDE,
    GameSet,
    load_game_set,
    parse_game_set_spec,
    procedural_seed,
    split_by_house,
)

LINE = ["a", "b", "c", "d", "e", "f"]  # the tiny house: a line of viewpoints 2 m apart


# ----------------------------------------------------------------------------- a tiny data directory
def connectivity(ids: list[str]) -> list[dict]:
    n = len(ids)
    recs = []
    for i, v in enumerate(ids):
        pose = [1.0, 0, 0, 2.0 * i, 0, 1.0, 0, 0.0, 0, 0, 1.0, 1.5, 0, 0, 0, 1.0]
        row = [abs(i - j) == 1 for j in range(n)]
        recs.append(
            {
                "image_id": v,
                "pose": pose,
                "included": True,
                "unobstructed": row,
                "visible": row,
                "height": 1.5,
            }
        )
    return recs


@pytest.fixture()
def tiny_data(tmp_path: Path) -> Path:
    """A data directory with one house, ``tiny``, and one CVDN game in it."""
    root = tmp_path / "data"
    conn = root / "matterport" / "connectivity"
    conn.mkdir(parents=True)
    (conn / "tiny_connectivity.json").write_text(json.dumps(connectivity(LINE)))
    cvdn = root / "cvdn"
    cvdn.mkdir()
    (cvdn / "house_region_to_panorama.json").write_text(json.dumps({"tiny": {"0": LINE[:3], "1": LINE[3:]}}))
    (cvdn / "house_obj_regions.json").write_text(json.dumps({"tiny": {"lamp": ["1"]}}))
    (cvdn / "house_target_tuple.json").write_text(
        json.dumps({"tiny": [["lamp", "a", "1", ["e", "f"], [4, 5]]]})
    )
    return root


def ndh_instance(scan: str = "tiny", path: list[str] | None = None, game_idx: int = 4) -> dict:
    path = path or ["a", "b", "c", "d", "e"]
    return {
        "inst_idx": 1,
        "game_idx": game_idx,
        "scan": scan,
        "target": "lamp",
        "start_pano": {"pano": path[0], "heading": 0.0, "elevation": 0.0},
        "nav_history": [],
        "dialog_history": [],
        "player_path": path,
        "planner_path": [path[0], "e"],
        "end_panos": ["e", "f"],
    }


def r2r_path(path: list[str], path_id: int = 9) -> dict:
    return {
        "path_id": path_id,
        "scan": "tiny",
        "path": path,
        "heading": 0.0,
        "distance": 4.0,
        "instructions": ["go"],
    }


def write(path: Path, data: object) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))
    return path


# ----------------------------------------------------------------------------- a fake generator
def fake_house(seed: int) -> Scene:
    """A star house with 1 + (seed % 4) spokes and one game, named like the real generator's."""
    spokes = 1 + seed % 4
    ids = ["hub"] + [f"s{k}" for k in range(spokes)]
    pos = [[0.0, 0.0, 0.0]] + [[float(k + 1), 1.0, 0.0] for k in range(spokes)]
    graph = NavGraph(f"proc-{seed}", ids, pos, [(0, k + 1) for k in range(spokes)])
    name = graph.name
    game = Game(f"proc:{seed}:0", name, "lamp", "hub", "r1", (ids[-1],), source="procedural")
    return Scene(name, graph, {}, {}, {}, [[()] * N_VIEWS for _ in ids], games=[game], kind="procedural")


@pytest.fixture()
def fake_generator(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Stands in for ``scenarios.procedural``; returns the list of seeds it was called with."""
    calls: list[int] = []

    def generate_house(seed: int, **kwargs: object) -> Scene:
        calls.append(seed)
        return fake_house(seed)

    module = types.ModuleType("scenarios.procedural")
    module.generate_house = generate_house  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "scenarios.procedural", module)
    return calls


# ----------------------------------------------------------------------------- parsing
@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("procedural:5", ("procedural", (5, 0))),
        ("procedural:5:3", ("procedural", (5, 3))),
        ("cvdn", ("cvdn", ())),
        ("cvdn:A,B,A", ("cvdn", ("A", "B"))),
        ("ndh:ndh/val_seen.json", ("ndh", ("ndh/val_seen.json",))),
        ("r2r:/abs/R2R:x.json", ("r2r", ("/abs/R2R:x.json",))),
    ],
)
def test_parse_valid_specs(spec: str, expected: tuple) -> None:
    assert parse_game_set_spec(spec) == expected


@pytest.mark.parametrize(
    ("spec", "why"),
    [
        ("", "empty spec"),
        ("houses:3", "unknown kind 'houses'"),
        ("procedural", "expected procedural:N"),
        ("procedural:abc", "N must be a positive integer, got 'abc'"),
        ("procedural:0", "N must be a positive integer, got '0'"),
        ("procedural:-2", "N must be a positive integer"),
        ("procedural:3:x", "SEED must be a non-negative integer"),
        ("procedural:3:1:2", "expected procedural:N or procedural:N:SEED"),
        ("cvdn:", "no empty scan name"),
        ("cvdn:A,,B", "no empty scan name"),
        ("ndh:", "ndh: needs a file"),
        ("r2r:  ", "r2r: needs a file"),
        ("procedural:2+cvdn", "one spec at a time"),
    ],
)
def test_parse_malformed_specs_quote_spec_and_forms(spec: str, why: str) -> None:
    with pytest.raises(ScenarioError, match="valid forms: procedural:N\\[:SEED\\], cvdn") as err:
        parse_game_set_spec(spec)
    assert f"malformed game set {spec!r}" in str(err.value) and why in str(err.value)


def test_joined_spec_errors_name_the_part() -> None:
    with pytest.raises(ScenarioError, match=r"'procedural:x' in 'procedural:2\+procedural:x'"):
        load_game_set("procedural:2+procedural:x")
    with pytest.raises(ScenarioError, match="empty part between"):
        load_game_set("procedural:2+")


# ----------------------------------------------------------------------------- procedural
def test_procedural_set_uses_documented_seeds(fake_generator: list[int]) -> None:
    gs = load_game_set("procedural:4:7")
    assert fake_generator == [7 * PROCEDURAL_SEED_STRIDE + k for k in range(4)]
    assert [procedural_seed(7, k) for k in range(4)] == fake_generator
    assert isinstance(gs, GameSet) and len(gs) == 4 and gs.spec == "procedural:4:7"
    assert list(gs) == gs.games and len(gs.scenes) == 4
    assert all(gs.scene(g).name == g.scan for g in gs)
    assert gs.max_degree == max(s.graph.max_degree for s in gs.scenes.values())
    again = load_game_set("procedural:4:7")
    assert [g.game_id for g in again] == [g.game_id for g in gs]
    assert [g.game_id for g in load_game_set("procedural:2:7")] == [g.game_id for g in gs][:2]


def test_procedural_houses_generated_once_per_load(fake_generator: list[int]) -> None:
    gs = load_game_set("procedural:2+procedural:3")
    assert fake_generator == [0, 1, 2] and len(gs) == 3


def test_game_set_scene_of_foreign_game(fake_generator: list[int]) -> None:
    gs = load_game_set("procedural:1")
    with pytest.raises(ScenarioError, match="scan 'elsewhere' is not in game set 'procedural:1'"):
        gs.scene(Game("x", "elsewhere", "t", "a", "", ("b",)))


def test_procedural_with_the_real_generator() -> None:
    pytest.importorskip("scenarios.procedural")
    gs = load_game_set("procedural:2:1")
    assert len(gs.scenes) == 2 and len(gs) >= 2 and gs.max_degree >= 1
    assert [g.game_id for g in load_game_set("procedural:2:1")] == [g.game_id for g in gs]


# ----------------------------------------------------------------------------- real houses (tiny)
def test_cvdn_set(tiny_data: Path) -> None:
    for spec in ("cvdn", "cvdn:tiny"):
        gs = load_game_set(spec, tiny_data)
        (g,) = gs.games
        assert g.game_id == "cvdn:tiny:0" and g.target == "lamp" and g.end_panos == ("e", "f")
        assert gs.scene(g).name == "tiny" and gs.max_degree == 2


def test_real_sets_need_a_data_directory() -> None:
    for spec, kind in (("cvdn", "cvdn"), ("ndh:x.json", "ndh"), ("r2r:x.json", "r2r")):
        with pytest.raises(ScenarioError, match=f"'{kind}' needs a data directory: pass --data DIR"):
            load_game_set(spec)


def test_cvdn_unknown_scan(tiny_data: Path) -> None:
    with pytest.raises(ScenarioError, match="scan 'nope' has no CVDN games"):
        load_game_set("cvdn:tiny,nope", tiny_data)


def test_ndh_file_resolved_in_cwd_then_data_dir(
    tiny_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    write(tiny_data / "ndh" / "split.json", [ndh_instance(game_idx=1)])
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert [g.game_id for g in load_game_set("ndh:ndh/split.json", tiny_data)] == ["ndh:tiny:1"]
    write(work / "ndh" / "split.json", [ndh_instance(game_idx=2)])  # the current directory wins
    assert [g.game_id for g in load_game_set("ndh:ndh/split.json", tiny_data)] == ["ndh:tiny:2"]
    with pytest.raises(DataFileError, match=r"ndh/missing.json: file not found \(looked in"):
        load_game_set("ndh:ndh/missing.json", tiny_data)
    with pytest.raises(DataFileError, match="/nowhere/x.json: file not found"):
        load_game_set("r2r:/nowhere/x.json", tiny_data)


def test_joined_spec_loads_each_house_once(tiny_data: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    r2r = write(tiny_data / "r2r.json", [r2r_path(["a", "b", "c"], 1), r2r_path(["f", "e"], 2)])
    ndh = write(tiny_data / "ndh.json", [ndh_instance()])
    loaded: list[str] = []
    real = sets_module.load_matterport_scene

    def counting(data_dir: Path, scan: str, with_games: bool = True) -> Scene:
        loaded.append(scan)
        return real(data_dir, scan, with_games)

    monkeypatch.setattr(sets_module, "load_matterport_scene", counting)
    gs = load_game_set(f"cvdn:tiny+r2r:{r2r}+ndh:{ndh}+cvdn", tiny_data)
    assert loaded == ["tiny"]
    assert [g.game_id for g in gs] == ["cvdn:tiny:0", "r2r:tiny:1", "r2r:tiny:2", "ndh:tiny:4"]
    assert gs.games[1].instructions == ("go",) and gs.games[3].human_path == ("a", "b", "c", "d", "e")
    assert list(gs.scenes) == ["tiny"]


def test_game_with_unknown_viewpoint(tiny_data: Path) -> None:
    ndh = write(tiny_data / "ndh.json", [ndh_instance(path=["a", "b", "zz"])])
    with pytest.raises(
        ScenarioError, match=r"game ndh:tiny:4: viewpoint zz \(human_path\[2\]\) is not in scan tiny"
    ):
        load_game_set(f"ndh:{ndh}", tiny_data)


def test_game_whose_scan_has_no_connectivity(tiny_data: Path) -> None:
    ndh = write(tiny_data / "ndh.json", [ndh_instance(scan="ghost")])
    with pytest.raises(DataFileError, match=r"ghost_connectivity.json: .*needed by game ndh:ghost:4"):
        load_game_set(f"ndh:{ndh}", tiny_data)


def test_human_path_must_follow_edges(tiny_data: Path) -> None:
    r2r = write(tiny_data / "r2r.json", [r2r_path(["a", "c"])])
    with pytest.raises(
        ScenarioError, match=r"game r2r:tiny:9: human_path\[0\] a -> human_path\[1\] c is not an edge"
    ):
        load_game_set(f"r2r:{r2r}", tiny_data)


# ----------------------------------------------------------------------------- real data
def test_real_ndh_val_seen_set(data_dir: Path) -> None:
    gs = load_game_set("ndh:ndh/val_seen.json", data_dir)
    assert len(gs) == 94 and len(gs.scenes) == 45
    assert all(g.human_path[-1] in g.end_panos for g in gs)
    assert 4 <= gs.max_degree <= 13


def test_real_cvdn_scans(data_dir: Path) -> None:
    table = json.loads((data_dir / "cvdn" / "house_target_tuple.json").read_text())
    scans = sorted(table)[:2]
    gs = load_game_set("cvdn:" + ",".join(scans), data_dir)
    assert len(gs) == sum(len(table[s]) for s in scans) and set(gs.scenes) == set(scans)


# ----------------------------------------------------------------------------- splits
def many_games() -> list[Game]:
    return [
        Game(f"g{s}-{k}", f"scan{s:02d}", "t", "a", "", ("b",)) for s in range(20) for k in range(s % 3 + 1)
    ]


def test_split_by_house_is_disjoint_and_deterministic() -> None:
    games = many_games()
    train, held = split_by_house(games, 0.25, seed=3)
    assert {g.scan for g in train}.isdisjoint({g.scan for g in held})
    assert len({g.scan for g in held}) == 5 and len(train) + len(held) == len(games)
    assert [g.game_id for g in train] == [g.game_id for g in games if g in train]  # order kept
    assert split_by_house(list(reversed(games)), 0.25, seed=3)[1] == list(reversed(held))
    assert split_by_house(games, 0.25, seed=4)[1] != held  # another seed, another split
    assert split_by_house(games, 0.0)[1] == [] and split_by_house(games, 1.0)[0] == []
    assert len({g.scan for g in split_by_house(games, 0.001)[1]}) == 1  # at least one house


def test_split_by_house_rejects_bad_fraction() -> None:
    with pytest.raises(ScenarioError, match=r"fraction must be in \[0, 1\], got 1.5"):
        split_by_house(many_games(), 1.5)
