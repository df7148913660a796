"""Tournaments: spec validation, a small run end to end, the store, the report and its statistics."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from gameplay.record import EpisodeRecord
from gameplay.tournament import (
    ResultStore,
    SpecError,
    bootstrap_ci,
    episode_seed,
    load_spec,
    paired_bootstrap,
    parse_spec,
    run_tournament,
    write_report,
)
from gameplay.tournament.report import status
from gameplay.tournament.stats import game_means, holm

REPO = Path(__file__).resolve().parents[2]

SMALL = """
name: small
scenarios: [procedural:3]
seeds: 2
lineups:
  - {name: follower-every4, navigator: follower, asking: "every:4"}
  - {name: random, navigator: random, guide: random-answer}
"""
#: columns that do not depend on when or how the episode was played
RESULT_COLUMNS = "lineup, scenario, game_id, seed, env_seed, game_index, gp, spl, sr, ndtw, questions, steps, reward, transcript, record"


def results(out: Path) -> list[tuple]:
    with sqlite3.connect(out / "results.sqlite") as conn:
        return conn.execute(
            f"SELECT {RESULT_COLUMNS} FROM episodes ORDER BY lineup, scenario, game_id, seed"
        ).fetchall()


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("small")
    spec = parse_spec(SMALL, source="small.yaml")
    summary = run_tournament(spec, out, workers=1, progress=False)
    return out, summary


# ----------------------------------------------------------------------------- spec
def _error(text: str) -> str:
    with pytest.raises(SpecError) as err:
        parse_spec(text, source="t.yaml")
    return str(err.value)


def test_unknown_agent_name_names_the_key_and_lists_valid_names() -> None:
    msg = _error(
        "scenarios: [procedural:2]\nlineups:\n  - {navigator: oracle}\n  - {navigator: follower}\n  - {navigator: foo}\n"
    )
    assert msg.startswith("t.yaml: lineups[2].navigator: unknown name 'foo'; valid navigator names:")
    assert "follower" in msg and "module:Class" in msg
    assert "lineups[0].guide: unknown name 'nope'" in _error(
        "scenarios: [procedural:2]\nlineups: [{navigator: oracle, guide: nope}]\n"
    )


def test_bad_scenario_mode_and_keys() -> None:
    assert "scenarios[1]: malformed game set 'procedural:x'" in _error(
        "scenarios: [procedural:2, procedural:x]\nlineups: [{navigator: oracle}]\n"
    )
    assert "t.yaml: mode: must be one of regular, general, got 'fancy'" in _error(
        "scenarios: [procedural:2]\nmode: fancy\nlineups: [{navigator: oracle}]\n"
    )
    assert "lineups[0].mode: must be one of regular, general" in _error(
        "scenarios: [procedural:2]\nlineups: [{navigator: oracle, mode: x}]\n"
    )
    msg = _error("scenarios: [procedural:2]\nseed: 2\nlineups: [{navigator: oracle}]\n")
    assert msg.startswith("t.yaml: seed: unknown key; did you mean 'seeds'?")
    assert "lineups[0].gide: unknown key" in _error(
        "scenarios: [procedural:2]\nlineups: [{navigator: oracle, gide: x}]\n"
    )
    assert "seeds: must be a positive integer" in _error(
        "scenarios: [procedural:2]\nseeds: 0\nlineups: [{navigator: oracle}]\n"
    )
    assert "scenarios: missing" in _error("lineups: [{navigator: oracle}]\n")
    assert "lineups[0].navigator: missing" in _error(
        "scenarios: [procedural:2]\nlineups: [{guide: template}]\n"
    )


def test_asking_needs_general_mode_and_valid_arguments() -> None:
    assert "lineups[0].asking: needs mode general" in _error(
        "scenarios: [procedural:2]\nlineups: [{navigator: follower, asking: never, mode: regular}]\n"
    )
    assert "lineups[0].asking: cannot build 'every:0'" in _error(
        "scenarios: [procedural:2]\nlineups: [{navigator: follower, asking: 'every:0'}]\n"
    )
    assert "lineups[0].navigator: cannot build 'follower'" in _error(
        "scenarios: [procedural:2]\nlineups: [{navigator: follower, options: {navigator: {bogus: 1}}}]\n"
    )
    assert "is already the name of lineups[0]" in _error(
        "scenarios: [procedural:2]\nlineups: [{navigator: oracle}, {navigator: oracle}]\n"
    )


def test_hash_is_semantic_and_lineup_rules_override() -> None:
    a = parse_spec(
        "scenarios: [procedural:2]\nlineups: [{navigator: oracle}, {navigator: follower, mode: regular}]\n"
    )
    b = parse_spec(
        "# a comment\nname: other\nmode: general\nseeds: 1\nlineups:\n  - {navigator: oracle, guide: template}\n"
        "  - {mode: regular, navigator: follower}\nscenarios: [procedural:2]\n"
    )
    assert a.hash == b.hash and len(a.hash) == 64
    assert [lu.mode for lu in a.lineups] == ["general", "regular"]
    c = parse_spec(
        "scenarios: [procedural:2]\nseeds: 2\nlineups: [{navigator: oracle}, {navigator: follower, mode: regular}]\n"
    )
    assert c.hash != a.hash


def test_episode_seed_depends_only_on_scenario_game_and_index() -> None:
    s = episode_seed("procedural:3", "proc:0:1", 0)
    assert s == episode_seed("procedural:3", "proc:0:1", 0)
    assert (
        len({s, episode_seed("procedural:3", "proc:0:1", 1), episode_seed("procedural:4", "proc:0:1", 0)})
        == 3
    )
    assert 0 <= s < 2**31


def test_demo_spec_is_valid() -> None:
    spec = load_spec(REPO / "scenarios" / "tournaments" / "demo.yaml")
    assert len(spec.lineups) >= 7 and spec.seeds == 2
    assert {lu.mode for lu in spec.lineups} == {"general", "regular"}


# ----------------------------------------------------------------------------- running
def test_small_tournament_end_to_end(small_run: tuple[Path, object]) -> None:
    out, summary = small_run
    rows = results(out)
    n_games = len({r[2] for r in rows})
    assert n_games == 24 and summary.total == len(rows) == 2 * n_games * 2 and summary.played == len(rows)
    # paired: every lineup played the same (game, seed, env_seed) episodes
    by_lineup = {}
    for r in rows:
        by_lineup.setdefault(r[0], set()).add((r[1], r[2], r[3], r[4]))
    assert by_lineup["follower-every4"] == by_lineup["random"]
    rec = EpisodeRecord.from_dict(json.loads(rows[0][-1]))
    assert rec.lineup["navigator"] in ("follower", "random") and rec.game_id == rows[0][2]
    assert rec.metrics["gp"] == pytest.approx(rows[0][6]) and rows[0][-2].startswith(f"game {rec.game_id}")
    assert (out / "spec.yaml").read_text() == SMALL
    with ResultStore.read(out) as store:
        meta = store.meta()
        assert meta["spec_hash"] == parse_spec(SMALL).hash and meta["code_version"].startswith("0.")
    assert [s["done"] == s["total"] for s in status(out)] == [True, True]
    # a second run plays nothing
    again = run_tournament(parse_spec(SMALL, source="small.yaml"), out, progress=False)
    assert again.played == 0 and again.already_done == again.total
    assert results(out) == rows


def test_changed_spec_is_refused(small_run: tuple[Path, object]) -> None:
    out, _ = small_run
    before = results(out)
    changed = parse_spec(SMALL.replace("seeds: 2", "seeds: 3"), source="changed.yaml")
    with pytest.raises(SpecError, match="holds the results of another spec"):
        run_tournament(changed, out, progress=False)
    assert results(out) == before


def test_two_workers_give_the_same_results(small_run: tuple[Path, object], tmp_path: Path) -> None:
    out, _ = small_run
    spec = parse_spec(SMALL, source="small.yaml")
    summary = run_tournament(spec, tmp_path, workers=2, batch_size=5, progress=False)
    assert summary.played == summary.total
    assert results(tmp_path) == results(out)


def test_cli_run_and_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from gameplay.cli import main

    spec = tmp_path / "t.yaml"
    spec.write_text(
        "scenarios: [procedural:1]\nlineups: [{navigator: oracle}, {navigator: follower, asking: never}]\n"
    )
    assert main(["tournament", "run", str(spec), "--out", str(tmp_path / "o"), "--no-progress"]) == 0
    assert main(["tournament", "report", str(tmp_path / "o"), "--resamples", "200"]) == 0
    assert capsys.readouterr().out.strip().endswith("report.md")
    assert main(["tournament", "status", str(tmp_path / "o")]) == 0
    assert main(["tournament", "run", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o")]) == 2


# ----------------------------------------------------------------------------- report
def test_report_files_and_intervals(small_run: tuple[Path, object]) -> None:
    out, _ = small_run
    path = write_report(out)
    assert path == out / "report.md"
    for name in (
        "report.md",
        "report.json",
        "leaderboard.csv",
        "leaderboard_gp.png",
        "pairing_gp.png",
        "asking_gp_vs_questions.png",
    ):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    rep = json.loads((out / "report.json").read_text())
    with ResultStore.read(out) as store:
        rows = store.rows()
    for lu in rep["lineups"]:
        for m, iv in lu["metrics"].items():
            assert iv["lo"] <= iv["mean"] <= iv["hi"], (lu["name"], m, iv)
        mine = [r for r in rows if r["lineup"] == lu["name"]]
        assert lu["metrics"]["gp"]["mean"] == pytest.approx(np.mean(list(game_means(mine, "gp").values())))
        assert lu["games"] == 24
    assert rep["order"][0] == "follower-every4"
    assert len(rep["paired_tests"]["tests"]) == 1
    t = rep["paired_tests"]["tests"][0]
    assert t["diff_lo"] <= t["diff_mean"] <= t["diff_hi"] and 0 <= t["p_value"] <= 1
    assert {c["guide"] for c in rep["pairing"]["cells"]} == {"template", "random-answer"}
    md = path.read_text()
    assert (
        "## Navigator x guide" in md and "no self-play / cross-play" in md and "| 1 | follower-every4 |" in md
    )
    assert (out / "leaderboard.csv").read_text().splitlines()[1].startswith("1,follower-every4,")


def test_self_play_table(tmp_path: Path) -> None:
    spec = parse_spec(
        "scenarios: [procedural:1]\nlineups:\n"
        "  - {name: self, navigator: follower, asking: 'every:4', trained_with: template}\n"
        "  - {name: cross, navigator: follower, asking: 'every:4', guide: random-answer, trained_with: template}\n"
    )
    run_tournament(spec, tmp_path, progress=False)
    write_report(tmp_path, n_resamples=200)
    sp = json.loads((tmp_path / "report.json").read_text())["self_play"]
    assert (
        sp["declared"]
        and sp["rows"][0]["self_lineups"] == ["self"]
        and sp["rows"][0]["cross_lineups"] == ["cross"]
    )
    assert sp["rows"][0]["gap"] > 0


# ----------------------------------------------------------------------------- statistics
def test_bootstrap_ci_on_known_data() -> None:
    c = bootstrap_ci([2.0] * 10)
    assert (c.mean, c.lo, c.hi, c.n) == (2.0, 2.0, 2.0, 10)
    x = np.random.default_rng(1).normal(5.0, 1.0, size=400)
    ci = bootstrap_ci(x)
    assert ci.lo < ci.mean < ci.hi and ci.mean == pytest.approx(x.mean())
    half = 1.96 * x.std(ddof=1) / np.sqrt(len(x))  # the normal-theory half-width, ~0.098
    assert ci.hi - ci.lo == pytest.approx(2 * half, rel=0.15)
    assert bootstrap_ci(x) == ci  # seeded
    assert bootstrap_ci([]).n == 0 and bootstrap_ci([3.0]).lo == 3.0


def test_paired_bootstrap_on_known_data() -> None:
    games = [("s", str(i)) for i in range(200)]
    rng = np.random.default_rng(2)
    base = dict(zip(games, rng.normal(10, 3, size=200)))
    same = paired_bootstrap(base, dict(base))
    assert same.diff.mean == 0 and same.p_value == 1.0
    shifted = {k: v - 1.0 for k, v in base.items()}
    t = paired_bootstrap(base, shifted)
    assert t.diff.mean == pytest.approx(1.0) and t.diff.lo == pytest.approx(1.0) and t.p_value < 0.01
    noisy = {k: v - 0.5 + rng.normal(0, 1) for k, v in base.items()}
    t = paired_bootstrap(base, noisy)
    assert 0 < t.diff.lo < t.diff.mean < t.diff.hi and t.p_value < 0.05
    null = {k: v + rng.normal(0, 1) for k, v in base.items()}
    t = paired_bootstrap(base, null)
    assert t.diff.lo < 0 < t.diff.hi or t.p_value < 0.05  # consistent: p < .05 iff the CI excludes 0
    assert (t.p_value < 0.05) == (not t.diff.lo < 0 < t.diff.hi)
    # only the common games count
    assert paired_bootstrap({("s", "a"): 1.0, ("s", "b"): 2.0}, {("s", "b"): 0.0}).diff.n == 1


def test_holm_and_game_means() -> None:
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    rows = [
        {"scenario": "s", "game_id": "a", "gp": 1.0},
        {"scenario": "s", "game_id": "a", "gp": 3.0},
        {"scenario": "s", "game_id": "b", "gp": 5.0},
    ]
    assert game_means(rows, "gp") == {("s", "a"): 2.0, ("s", "b"): 5.0}


def test_no_torch_or_ray_imported_by_a_scripted_tournament(tmp_path: Path) -> None:
    import subprocess
    import sys

    code = (
        "import sys; from gameplay.tournament import parse_spec, run_tournament, write_report; "
        "s = parse_spec('scenarios: [procedural:1]\\nlineups: [{navigator: follower, asking: oracle}]'); "
        f"run_tournament(s, {str(tmp_path)!r}, progress=False); write_report({str(tmp_path)!r}, n_resamples=50); "
        "print(sorted(m for m in ('torch', 'ray') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"
