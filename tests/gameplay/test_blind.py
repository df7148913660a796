"""The blind-guide rule (issue #29): the guide locates the navigator, then answers from there.

Off by default (sighted games are as before); with the oracle localizer a blind game is the sighted
game byte for byte; beliefs that are not viewpoints are illegal; LE and its companions are scored."""

from __future__ import annotations

import json
import math

import pytest

from gameplay.aec import raw_env
from gameplay.cli import main
from gameplay.commands.play import summarise
from gameplay.env import env as make_env
from gameplay.metrics import LOCALIZATION_KEYS, localization_metrics
from gameplay.play import play_episode
from gameplay.policy import make_lineup
from gameplay.state import GameConfig, IllegalActionError
from gameplay.tournament import SpecError, parse_spec, run_tournament, write_report
from scenarios.sets import load_game_set

SIGHTED_GUIDE_KEYS = {"observation", "target", "dialog", "question", "path"}


@pytest.fixture(scope="module")
def games():
    return load_game_set("procedural:6")


def _sighted_part(rec) -> str:
    """A record's JSON without what only blind games add (beliefs, localization metrics)."""
    d = rec.to_dict()
    d.pop("beliefs", None)
    d["metrics"] = {k: v for k, v in d["metrics"].items() if k not in LOCALIZATION_KEYS}
    return json.dumps(d, sort_keys=True)


def _pair(games, rules, navigator="follower", asking=None, describe=False, n=None):
    """The records of the same episodes played sighted and blind with the oracle localizer."""
    opts = {"questioner": {"describe": describe}}
    out = []
    for blind in (False, True):
        e = make_env(games=games, guide_blind=blind, **rules)
        lineup = make_lineup(
            navigator, "template", "template", asking, opts, localizer="oracle" if blind else None
        )
        k = len(games) if n is None else n
        out.append([play_episode(e, lineup, seed=100 + g, game=g) for g in range(k)])
    return out


# ----------------------------------------------------------------------------- off by default
def test_the_rule_is_off_by_default_and_changes_nothing(games):
    assert GameConfig().guide_blind is False
    e = raw_env(games=games, mode="regular")
    e.reset(seed=0, options={"game": 0})
    assert set(e.observe("questioner")) == {"observation", "candidates", "state", "target", "dialog", "tags"}
    e.step("Where?")
    assert set(e.observe("guide")) == SIGHTED_GUIDE_KEYS and e.infos["guide"] == {}
    rec = play_episode(make_env(games=games), make_lineup("follower", asking="every:3"), seed=1, game=1)
    assert "beliefs" not in rec.to_dict() and not set(rec.metrics) & set(LOCALIZATION_KEYS)
    assert "guide locates" not in rec.transcript_text()


# ----------------------------------------------------------------------------- the oracle is today's game
@pytest.mark.parametrize(
    "rules, asking",
    [
        ({"mode": "regular"}, None),
        ({"mode": "general"}, "every:3"),
        ({"mode": "regular", "action_space": "turn", "max_steps": 120}, None),
    ],
)
def test_oracle_localizer_is_the_sighted_game_byte_for_byte(games, rules, asking):
    sighted, blind = _pair(games, rules, asking=asking)
    for a, b in zip(sighted, blind):
        assert _sighted_part(a) == _sighted_part(b)
        assert (
            b.metrics["le"] == 0.0
            and b.metrics["loc_acc_0m"] == 1.0
            and b.metrics["dtc"] == a.metrics["questions"]
        )
        assert [x.believed for x in b.beliefs] == [x.actual for x in b.beliefs]
        lines = [x for x in b.transcript_text().split("\n") if "guide locates" not in x]
        assert lines[:-1] == a.transcript_text().split("\n")[:-1]  # all but the metrics line


def test_oracle_with_describing_questions_changes_only_the_questions(games):
    sighted, blind = _pair(games, {"mode": "regular"}, describe=True)
    for a, b in zip(sighted, blind):
        assert a.trajectory == b.trajectory and a.ask_steps == b.ask_steps
        assert [u for u in a.transcript if u.speaker == "guide"] == [
            u for u in b.transcript if u.speaker == "guide"
        ]
        assert all(a.metrics[k] == b.metrics[k] for k in a.metrics)
        assert all(u.text.startswith("I'm in ") for u in b.transcript if u.speaker == "questioner")


def test_oracle_localizer_on_a_real_house(data_dir):
    houses = load_game_set("cvdn:17DRP5sb8fy", data_dir)  # a train-split house
    sighted, blind = _pair(houses, {"mode": "regular"}, n=8)
    for a, b in zip(sighted, blind):
        assert _sighted_part(a) == _sighted_part(b)


# ----------------------------------------------------------------------------- observations
def test_blind_observations_fit_their_spaces(games):
    e = raw_env(games=games, mode="regular", guide_blind=True)
    lineup = make_lineup("follower", localizer="filter")
    e.reset(seed=3, options={"game": 2})
    for p in lineup.values():
        p.reset([3])
    phases = []
    while not e.game.done:
        agent = e.agent_selection
        obs = e.observe(agent)
        assert e.observation_space(agent).contains(obs), agent
        assert e.state_space.contains(e.state())  # the global state keeps the true look-ahead
        if agent == "guide":
            phases.append(obs["phase"])
            assert "viewpoint" in e.infos["guide"] and {"house", "start", "scan", "belief"} <= set(obs)
        if agent == "questioner":
            assert obs["room"] == e.game.scene.room_name(e.game.viewpoint) and obs["moves"] >= 0
        e.step(lineup[agent].act([obs], [e.infos[agent]], [0])[0])
    assert phases[:2] == ["locate", "answer"] and len(phases) % 2 == 0
    house = json.loads(e.observe("guide")["house"])
    assert house["viewpoints"] == list(e.game.graph.ids) and len(house["views"][0]) == 12


# ----------------------------------------------------------------------------- bad input
def test_bad_rule_values_are_one_line_errors(capsys, tmp_path):
    with pytest.raises(ValueError, match="guide_blind must be true or false"):
        GameConfig(guide_blind="yes")
    with pytest.raises(ValueError, match="guide_blind"):
        raw_env(games="procedural:1", guide_blind=1)
    for text, key in (
        ("guide_blind: maybe", "guide_blind: must be true or false"),
        (
            "guide_blind: false\nlineups: [{navigator: follower, localizer: filter}]",
            "localizer: needs guide_blind",
        ),
        ("guide_blind: true\nlineups: [{navigator: follower, localizer: nowhere}]", "lineups[0].localizer"),
    ):
        spec = "scenarios: [procedural:1]\n" + (text if "lineups" in text else text + "\nlineups: [follower]")
        with pytest.raises(SpecError, match=key.replace("[", r"\[")):
            parse_spec(spec, source="t.yaml")
    capsys.readouterr()
    assert main(["play", "--games", "procedural:2", "--localizer", "filter"]) == 2
    assert main(["play", "--games", "procedural:2", "--guide-blind", "--localizer", "nowhere"]) == 2
    path = tmp_path / "bad.yaml"
    path.write_text("scenarios: [procedural:1]\nguide_blind: 2\nlineups: [follower]\n")
    assert main(["tournament", "run", str(path), "--out", str(tmp_path / "t"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().split("\n")
    assert len(err) == 3 and "--guide-blind" in err[0] and "nowhere" in err[1] and "guide_blind" in err[2]


def test_a_belief_that_is_not_a_viewpoint_is_an_illegal_action(games):
    e = make_env(games=games, mode="regular", guide_blind=True, illegal_reward=-1.0)
    e.reset(seed=0, options={"game": 0})
    e.step("Where am I?")
    for bad in ("nowhere", "Turn left, then stop.", 7):
        with pytest.raises(IllegalActionError) as err:  # (the wrapper's bounds check stops a non-text first)
            (e.step if isinstance(bad, str) else e.unwrapped.step)(bad)
        assert "\n" not in str(err.value) and str(err.value).startswith("guide:")
        assert e.unwrapped.game.guide_step == "locate" and not e.unwrapped.game.beliefs
    e.step(f"  {e.unwrapped.game.viewpoint}\n")  # surrounding whitespace is fine
    assert e.unwrapped.game.guide_step == "answer"


# ----------------------------------------------------------------------------- LE
def test_localization_metrics_formulas():
    m = localization_metrics([0.0, 2.5, 4.0], answers=3)
    assert m == pytest.approx(
        {"le": 6.5 / 3, "le_last": 4.0, "loc_acc_0m": 1 / 3, "loc_acc_3m": 2 / 3, "dtc": 3.0}
    )
    assert localization_metrics([], answers=0) == {"dtc": 0.0}  # no answer: no LE, not a zero


def test_le_is_scored_at_each_answer_by_hand(games):
    """Two exchanges: the guide is right at the start, then believes a far viewpoint."""
    e = raw_env(games=games, mode="regular", ask_every=2, guide_blind=True)
    e.reset(seed=0, options={"game": 1})
    st, g = e.game, e.game.graph
    e.step("Where?")
    e.step(st.viewpoint)  # right
    e.step("Go on.")
    for _ in range(2):
        e.step(2)  # the first candidate
    assert e.agent_selection == "questioner" and e.observe("questioner")["moves"] == 2
    e.step("Where now?")
    truth = st.pos
    far = int(max(range(len(g)), key=lambda i: g.dist[i, truth] if math.isfinite(g.dist[i, truth]) else -1))
    e.step(g.ids[far])
    e.step("Go on.")
    e.step(0)  # STOP
    rec = e.infos["navigator"]["record"]
    d = float(g.dist[far, truth])
    assert d > 3.0
    assert [b.error for b in rec.beliefs] == [0.0, d] and rec.beliefs[1].actual == g.ids[truth]
    assert rec.metrics["le"] == pytest.approx(d / 2) and rec.metrics["le_last"] == d
    assert rec.metrics["loc_acc_0m"] == 0.5 and rec.metrics["loc_acc_3m"] == 0.5 and rec.metrics["dtc"] == 2.0
    assert json.loads(rec.to_json())["beliefs"][1]["believed"] == g.ids[far]
    assert type(rec).from_dict(json.loads(rec.to_json())) == rec


def test_episodes_without_answers_have_no_le(games):
    e = make_env(games=games, mode="general", guide_blind=True)
    lineup = make_lineup("follower", asking="never", localizer="filter")
    recs = [play_episode(e, lineup, seed=g, game=g) for g in range(3)]
    assert all("le" not in r.metrics and r.metrics["dtc"] == 0.0 for r in recs)
    summary = summarise(recs, blind=True)
    assert summary["le"] is None and summary["dtc"] == 0.0
    assert "le" not in summarise(recs)


def test_play_prints_le(capsys, tmp_path):
    argv = ["play", "--games", "procedural:4", "--mode", "regular", "--guide-blind", "--out", str(tmp_path)]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert 0.0 <= summary["le"] and 0.0 <= summary["loc_acc_0m"] <= 1.0 and summary["dtc"] > 0
    rec = json.loads((tmp_path / "records.jsonl").read_text().splitlines()[0])
    assert rec["lineup"]["localizer"] == "filter" and len(rec["beliefs"]) == rec["metrics"]["dtc"]


# ----------------------------------------------------------------------------- tournaments
BLIND_SPEC = """
name: blind
scenarios: [procedural:3]
seeds: 1
mode: regular
lineups:
  - {name: sighted, navigator: follower}
  - {name: oracle, navigator: follower, guide_blind: true, localizer: oracle}
  - {name: filter, navigator: follower, guide_blind: true}
  - {name: random, navigator: follower, guide_blind: true, localizer: random}
  - {name: never, navigator: follower, guide_blind: true, mode: general, asking: never}
"""


def test_sighted_specs_keep_their_hash():
    plain = "scenarios: [procedural:1]\nlineups: [follower]\n"
    a, b = parse_spec(plain), parse_spec(plain + "guide_blind: false\n")
    assert (
        a.hash == b.hash
        and "guide_blind" not in json.dumps(a.to_dict())
        and "localizer" not in json.dumps(a.to_dict())
    )
    blind = parse_spec(plain + "guide_blind: true\n")
    assert blind.hash != a.hash and blind.lineups[0].localizer == "filter"
    assert blind.lineups[0].name == "follower/blind:filter"


def test_a_tournament_of_localizers_reports_le(tmp_path):
    spec = parse_spec(BLIND_SPEC, source="blind.yaml")
    run_tournament(spec, tmp_path, progress=False)
    md = write_report(tmp_path).read_text()
    rep = json.loads((tmp_path / "report.json").read_text())
    loc = {r["lineup"]: r for r in rep["localization"]}
    assert set(loc) == {"oracle", "filter", "random", "never"}
    assert loc["oracle"]["le"]["mean"] == 0.0 and loc["random"]["le"]["mean"] > loc["filter"]["le"]["mean"]
    assert loc["never"]["le"]["mean"] is None and loc["never"]["dtc"]["mean"] == 0.0
    by = {x["name"]: x for x in rep["lineups"]}
    assert by["oracle"]["metrics"]["gp"] == by["sighted"]["metrics"]["gp"]
    assert "## Localization (blind guide)" in md and "| never | `filter` |" in md
    assert "template (blind: oracle)" in rep["pairing"]["guides"]
