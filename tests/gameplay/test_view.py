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
from gameplay.view.build import ASSETS, TABLE_METRICS, house_data
from gameplay.view.source import LOCALIZATION_COLUMNS, _lineup_label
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


@pytest.fixture(scope="module")
def blind_dirs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Records folders of blind-guide games: the filter localizer (mostly right) and random (wrong)."""
    out = {}
    for loc in ("filter", "random"):
        out[loc] = tmp_path_factory.mktemp(f"blind-{loc}")
        args = [
            "play",
            "--games",
            "procedural:3:1",
            "--guide-blind",
            "--localizer",
            loc,
            "--asking",
            "every:3",
        ]
        assert main([*args, "--episodes", "3", "--out", str(out[loc])]) == 0
    return out


def _records(folder: Path) -> list[EpisodeRecord]:
    lines = (folder / "records.jsonl").read_text().splitlines()
    return [EpisodeRecord.from_dict(json.loads(x)) for x in lines if x]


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


# ----------------------------------------------------------------------------- blind guide (issue #29)
#: What the site data of a sighted records folder holds (as before the blind guide).
SIGHTED_EPISODE_KEYS = {
    "lineup",
    "traj",
    "ut",
    "ask",
    "look",
    "lookahead",
    "exact",
    "end",
    "env_seed",
    "metrics",
}
SIGHTED_LINEUP_KEYS = {"name", "navigator", "questioner", "guide", "asking", "games", "episodes", "metrics"}


@pytest.mark.parametrize("localizer", ["filter", "random"])
def test_blind_records_carry_the_guides_beliefs_and_localization_metrics(
    blind_dirs: dict[str, Path], tmp_path: Path, localizer: str
) -> None:
    site = tmp_path / "site"
    build_site(blind_dirs[localizer], site)
    recs = _records(blind_dirs[localizer])
    assert all(r.beliefs for r in recs)  # every game had an answer
    ix = read_data(site, "index")
    # the localization metrics join the tables' columns (and the episode page's metrics)
    assert [tuple(m) for m in ix["metrics"]] == [*TABLE_METRICS, *LOCALIZATION_COLUMNS]
    assert [m for m, _, _ in LOCALIZATION_COLUMNS] == ["le", "le_last", "loc_acc_0m", "loc_acc_3m", "dtc"]
    (lineup,) = ix["lineups"]
    assert lineup["localizer"] == localizer
    for m in ("le", "loc_acc_0m", "dtc"):
        assert lineup["metrics"][m]["mean"] == pytest.approx(sum(r.metrics[m] for r in recs) / 3, abs=1e-3)
    C = {c: k for k, c in enumerate(ix["columns"])}
    eps = _episodes(site)
    errors = []
    for i, rec in enumerate(recs):
        row, (group, ep) = ix["rows"][i], eps[i]
        assert (
            row[C["le"]] == pytest.approx(rec.metrics["le"], abs=1e-3) and row[C["dtc"]] == rec.metrics["dtc"]
        )
        assert ep["metrics"]["le_last"] == pytest.approx(rec.metrics["le_last"], abs=1e-4)
        ids = read_data(site, f"house/{group['house']}")["ids"]
        answers = [k for k, u in enumerate(rec.transcript) if u.speaker == "guide"]
        assert len(ep["beliefs"]) == len(rec.beliefs) == len(answers)
        for b, (pos, believed, actual, err, k), a in zip(rec.beliefs, ep["beliefs"], answers):
            # at the answer's step, where the guide believed the navigator was, where it was, and LE
            assert (ids[believed], ids[actual], k) == (b.believed, b.actual, a)
            assert err == pytest.approx(b.error, abs=1e-3) and ep["ut"][k][0] == b.step == pos
            assert ids[ep["traj"][pos]] == b.actual
            # the guide's look-ahead starts where it believed the navigator was
            assert ep["look"][str(k)][0] == believed
            errors.append(err)
    if localizer == "filter":
        assert sum(e == 0 for e in errors) > len(errors) / 2
    else:  # wrong beliefs: the drawn look-ahead starts away from the navigator
        assert sum(e > 0 for e in errors) > len(errors) / 2


def test_sighted_site_data_is_as_before(records_dir: Path, tournament_dir: Path, tmp_path: Path) -> None:
    build_site(records_dir, tmp_path / "site")
    ix = read_data(tmp_path / "site", "index")
    assert [tuple(m) for m in ix["metrics"]] == list(TABLE_METRICS)
    assert ix["columns"] == [
        "lineup",
        "scenario",
        "game",
        "seed",
        "group",
        *[m for m, _, _ in TABLE_METRICS],
        "end",
    ]
    assert set(ix) == {"kind", "title", "source", "notes", "metrics", "lineups", "scenarios", "games", "houses",
                       "columns", "rows", "plots"}  # fmt: skip
    assert all(set(x) == SIGHTED_LINEUP_KEYS for x in ix["lineups"])
    assert all(set(ep) == SIGHTED_EPISODE_KEYS for _, ep in _episodes(tmp_path / "site").values())
    build_site(tournament_dir, tmp_path / "t")
    assert [tuple(m) for m in read_data(tmp_path / "t", "index")["metrics"]] == list(TABLE_METRICS)
    assert all(set(ep) == SIGHTED_EPISODE_KEYS for _, ep in _episodes(tmp_path / "t").values())


def test_a_blind_tournament_shows_its_localizers(tmp_path: Path) -> None:
    spec = SMALL.replace(
        "  - {name: random, navigator: random}",
        "  - {name: blind-random, navigator: follower, asking: 'every:4', guide_blind: true, localizer: random}",
    )
    run_tournament(parse_spec(spec, source="blind.yaml"), tmp_path / "t", progress=False)
    build_site(tmp_path / "t", tmp_path / "site")
    ix = read_data(tmp_path / "site", "index")
    by = {x["name"]: x for x in ix["lineups"]}
    assert by["blind-random"]["localizer"] == "random" and "localizer" not in by["follower-every4"]
    assert (
        by["blind-random"]["metrics"]["le"]["mean"] > 0
        and by["follower-every4"]["metrics"]["le"]["mean"] is None
    )
    eps = _episodes(tmp_path / "site")
    C = {c: k for k, c in enumerate(ix["columns"])}
    for i, row in enumerate(ix["rows"]):
        blind = ix["lineups"][row[C["lineup"]]]["name"] == "blind-random"
        assert ("beliefs" in eps[i][1]) == blind and (row[C["le"]] is not None) == blind


def test_bad_beliefs_are_one_line_errors(blind_dirs: dict[str, Path], tmp_path: Path, capsys) -> None:
    base = json.loads((blind_dirs["random"] / "records.jsonl").read_text().splitlines()[0])
    for n, (beliefs, match) in enumerate(
        [
            ([{"step": 0, "believed": "x"}], "line 1: field 'beliefs' must be a list of {step, believed"),
            ("nowhere", "field 'beliefs' must be"),
            ([{**base["beliefs"][0], "error": -1}], "field 'beliefs' must be"),
            (
                [{**base["beliefs"][0], "believed": "nowhere"}],
                "field 'beliefs' belief 0: viewpoint nowhere is not in house",
            ),
        ]
    ):
        folder = tmp_path / f"r{n}"
        folder.mkdir()
        (folder / "records.jsonl").write_text(json.dumps({**base, "beliefs": beliefs}) + "\n")
        assert main(["view", str(folder), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip()
        assert "\n" not in err and str(folder / "records.jsonl") in err and match in err, err
