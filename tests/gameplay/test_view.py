"""The viewer's site builder (no browser): what ``gameplay view`` writes for records folders and
tournaments, the houses and look-ahead paths it draws, and clear errors for bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gameplay.cli import main
from gameplay.record import EpisodeRecord
from gameplay.tournament import parse_spec, run_tournament
from gameplay.view import build_site, read_data
from gameplay.view.build import ASSETS, _lineup_label, house_data
from scenarios.procedural import generate_house
from scenarios.sets import load_game_set

SMALL = """
name: view-small
scenarios: [procedural:2]
seeds: 1
lookahead: 3
lineups:
  - {name: follower-every4, navigator: follower, asking: "every:4"}
  - {name: random, navigator: random}
"""


@pytest.fixture(scope="module")
def records_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("records")
    args = ["play", "--games", "procedural:2", "--navigator", "follower", "--asking", "every:3"]
    assert main([*args, "--episodes", "5", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def tournament_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("tournament")
    run_tournament(parse_spec(SMALL, source="small.yaml"), out, progress=False)
    return out


def _episodes(site: Path) -> dict[int, tuple[dict, dict]]:
    """episode index -> (its group, its episode data)."""
    ix = read_data(site, "index")
    out = {}
    for k in {r[ix["columns"].index("group")] for r in ix["rows"]}:
        group = read_data(site, f"ep/{k}")
        out.update({int(i): (group, e) for i, e in group["episodes"].items()})
    return out


def test_a_records_folder_becomes_a_site(records_dir: Path, tmp_path: Path, capsys) -> None:
    assert main(["view", str(records_dir), "--out", str(tmp_path / "site")]) == 0
    site = tmp_path / "site"
    assert capsys.readouterr().out.strip().endswith(str(site / "index.html"))
    for name in ASSETS:
        assert (site / name).is_file()
    html = (site / "index.html").read_text() + (site / "episode.html").read_text()
    assert "http" not in html.replace('xmlns="http', "")  # no CDN, nothing fetched from the net
    ix = read_data(site, "index")
    recs = [
        EpisodeRecord.from_dict(json.loads(x))
        for x in (records_dir / "records.jsonl").read_text().split("\n")
        if x
    ]
    assert ix["kind"] == "records" and len(ix["rows"]) == len(recs) == 5
    # the records say who played (gameplay play --out writes the lineup's specs): the viewer names the
    # lineup by them and shows each agent, as for a tournament
    who = {"navigator": "follower", "questioner": "template", "guide": "template", "asking": "every:3"}
    assert all(r.lineup == who for r in recs)
    assert [x["name"] for x in ix["lineups"]] == [_lineup_label(who)]
    assert {k: ix["lineups"][0][k] for k in who} == who
    assert ix["lineups"][0]["metrics"]["gp"]["mean"] == pytest.approx(
        sum(r.metrics["gp"] for r in recs) / 5, abs=1e-3
    )
    eps = _episodes(site)
    for i, rec in enumerate(recs):
        group, ep = eps[i]
        house = read_data(site, f"house/{group['house']}")
        assert [house["ids"][k] for k in ep["traj"]] == rec.trajectory
        assert [u[2] for u in ep["ut"]] == [u.text for u in rec.transcript]
        assert ix["games"][group["game"]][0] == rec.game_id
        assert ep["metrics"]["gp"] == pytest.approx(rec.metrics["gp"], abs=1e-4)


def test_tournament_site_has_the_leaderboard_and_every_episode(tournament_dir: Path, tmp_path: Path) -> None:
    from gameplay.tournament import ResultStore, write_report

    write_report(tournament_dir, n_resamples=200)
    report = json.loads((tournament_dir / "report.json").read_text())
    s = build_site(tournament_dir, tmp_path / "site")
    assert s.kind == "tournament" and s.episodes == 2 * 16 and s.groups == 16 and s.houses == 2
    ix = read_data(tmp_path / "site", "index")
    assert [x["name"] for x in ix["lineups"]] == report["order"]
    top = ix["lineups"][0]["metrics"]["gp"]
    assert top["lo"] <= top["mean"] <= top["hi"]
    assert sorted(ix["plots"]) == sorted(report["plots"])
    assert all((tmp_path / "site" / "plots" / p).is_file() for p in ix["plots"])
    with ResultStore.read(tournament_dir) as store:
        rows = store.rows(["lineup", "game_id", "seed", "record"])
    eps = _episodes(tmp_path / "site")
    C = {c: k for k, c in enumerate(ix["columns"])}
    for i, (r, row) in enumerate(zip(rows, ix["rows"])):
        rec = EpisodeRecord.from_dict(json.loads(r["record"]))
        group, ep = eps[i]
        assert ix["lineups"][row[C["lineup"]]]["name"] == r["lineup"]
        assert ix["games"][row[C["game"]]][0] == r["game_id"] and row[C["seed"]] == r["seed"]
        assert len(ep["traj"]) == len(rec.trajectory) and ep["lookahead"] == 3
        # a group holds every lineup's episode on the same (game, seed)
        assert {ix["lineups"][e["lineup"]]["name"] for e in group["episodes"].values()} == {
            "follower-every4",
            "random",
        }


def test_the_guides_lookahead_is_the_shortest_path_from_where_it_was_asked(
    tournament_dir: Path, tmp_path: Path
) -> None:
    build_site(tournament_dir, tmp_path / "site")
    games = load_game_set("procedural:2")
    seen = 0
    for group, ep in _episodes(tmp_path / "site").values():
        house = read_data(tmp_path / "site", f"house/{group['house']}")
        graph = games.scenes[house["name"]].graph
        goal = [graph.ids[k] for k in group["goal"]]
        for k, path in ep["look"].items():
            step, speaker, _, pos = ep["ut"][int(k)]
            assert speaker == "guide" and pos == step and ep["exact"]
            ids = [house["ids"][v] for v in path]
            assert ids[0] == house["ids"][ep["traj"][pos]] and 1 <= len(ids) <= 4
            d = [graph.closest(v, goal)[1] for v in ids]
            assert all(a > b for a, b in zip(d, d[1:])) or d[0] == 0
            seen += 1
        assert ep["ask"] == [min(s, len(ep["traj"]) - 1) for s in ep["ask"]]
    assert seen > 0


def test_houses_have_floors_rooms_and_their_viewpoints() -> None:
    scene = generate_house(7, n_rooms=10, n_floors=2)
    h = house_data(scene)
    assert h["floors"] == ["floor 1", "floor 2"]
    assert {v[2] for v in h["vp"]} == {0, 1} and len(h["vp"]) == len(h["ids"]) == len(scene.graph)
    assert all(r["rect"][2] > 0 and r["rect"][3] > 0 for r in h["rooms"])
    stairs = [r for r in h["rooms"] if r["name"].startswith("stairs")]
    assert stairs and all(r["floors"] == [0, 1] for r in stairs)
    assert all(h["rooms"][r]["id"] == scene.region_of[v] for v, r in zip(h["ids"], h["room"]))
    # map coordinates: x as is, y flipped (north up)
    assert h["vp"][0][:2] == [round(scene.graph.positions[0, 0], 2), round(-scene.graph.positions[0, 1], 2)]


def test_a_real_house_gets_floors_and_room_outlines(data_dir: Path) -> None:
    from scenarios.scene import load_matterport_scene

    h = house_data(load_matterport_scene(data_dir, "VVfe2KiqLaN"))
    assert len(h["vp"]) == 61 and len(h["floors"]) >= 1
    assert h["rooms"] and all(r["poly"] for r in h["rooms"])


def test_bad_input_is_a_one_line_error_naming_the_file(tmp_path: Path, capsys) -> None:
    missing = tmp_path / "nothing"
    assert main(["view", str(missing), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(missing) in err and err.startswith("gameplay view: error:")
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["view", str(empty), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert str(empty) in err and "records.jsonl" in err and "results.sqlite" in err
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "records.jsonl").write_text('{"trajectory": ["a"]}\nnot json\n')
    assert main(["view", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert str(bad / "records.jsonl") in err and "line 1" in err
    (bad / "records.jsonl").write_text('{"x": 1}\n')
    assert main(["view", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "line 1: not an episode record" in capsys.readouterr().err


def test_a_real_house_needs_data(records_dir: Path, tmp_path: Path, capsys) -> None:
    line = json.loads((records_dir / "records.jsonl").read_text().splitlines()[0])
    line.update(scan="VVfe2KiqLaN", game_id="cvdn:VVfe2KiqLaN:0")
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "records.jsonl").write_text(json.dumps(line) + "\n")
    assert main(["view", str(tmp_path / "r"), "--out", str(tmp_path / "o")]) == 2
    assert "real house: pass --data DIR" in capsys.readouterr().err


def test_rebuilding_replaces_the_data_and_keeps_other_files(records_dir: Path, tmp_path: Path) -> None:
    site = tmp_path / "site"
    build_site(records_dir, site)
    (site / "data" / "ep" / "999.js").write_text("stale")
    (site / "notes.txt").write_text("mine")
    build_site(records_dir, site)
    assert not (site / "data" / "ep" / "999.js").exists() and (site / "notes.txt").read_text() == "mine"
