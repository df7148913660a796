"""Baseline agents: oracle, random and dialog-following navigators, template guide/questioner."""

from __future__ import annotations

import json
import string

import numpy as np
import pytest

from agents.asking.policies import AskingNavigator, EveryK, NeverAsk
from agents.scripted.common import ActionSpaceError, action_space_of
from agents.scripted.guide import DEFAULT_ANSWERS, RandomAnswerGuide, TemplateGuide
from agents.scripted.language import direction_word, parse_answers, parse_directions, parse_plan, parse_tags
from agents.scripted.navigators import FollowerNavigator, OracleNavigator, RandomNavigator
from agents.scripted.questioner import TemplateQuestioner
from gameplay.env import env as make_env
from gameplay.env import raw_env
from gameplay.play import BatchRunner, play_episode
from gameplay.policy import make_lineup, resolve
from scenarios.sets import load_game_set

PRINTABLE = set(string.printable)


@pytest.fixture(scope="module")
def games():
    return load_game_set("procedural:6")


def _rules(space: str) -> dict:
    # turn-based play needs many more low-level steps (turns count as steps)
    return {"max_steps": 200, "max_turns": 100} if space == "turn" else {}


def _lineup(nav, guide=None, questioner=None) -> dict:
    return {
        "navigator": nav,
        "questioner": questioner or TemplateQuestioner(),
        "guide": guide or TemplateGuide(),
    }


def _mean(recs, key: str) -> float:
    return float(np.mean([r.metrics[key] for r in recs]))


# ----------------------------------------------------------------------------- oracle
@pytest.mark.parametrize("mode", ["regular", "general"])
@pytest.mark.parametrize("space", ["viewpoint", "turn"])
def test_oracle_always_succeeds(games, mode, space):
    e = make_env(games=games, mode=mode, action_space=space, **_rules(space))
    lineup = _lineup(OracleNavigator())
    recs = [play_episode(e, lineup, seed=g, game=g) for g in range(12)]
    assert all(r.metrics["sr"] == 1.0 and r.terminated for r in recs)
    if mode == "general":
        assert all(r.metrics["questions"] == 0 for r in recs)  # the oracle never asks
    else:
        assert all(r.ask_steps[0] == 0 for r in recs)


def test_oracle_turn_based_all_games(games):
    """Every game, including those whose next hop is never FORWARD's pick from the start heading's lattice."""
    e = raw_env(games=games, action_space="turn")
    recs = BatchRunner(
        lambda: raw_env(games=games, action_space="turn"),
        _lineup(OracleNavigator()),
        16,
    ).run([(g, g) for g in range(len(e.games))])
    assert _mean(recs, "sr") == 1.0


def test_oracle_needs_infos():
    with pytest.raises(ValueError, match="oracle_action"):
        OracleNavigator().act([{"action_mask": np.ones(3)}], [{}])
    with pytest.raises(ValueError, match="infos"):
        OracleNavigator().act([{"action_mask": np.ones(3)}])


# ----------------------------------------------------------------------------- random navigator
@pytest.mark.parametrize("space", ["viewpoint", "turn"])
def test_random_navigator_is_legal_and_never_asks(games, space):
    e = make_env(games=games, action_space=space)  # illegal actions raise here
    nav = RandomNavigator(stop_prob=0.02)
    recs = [play_episode(e, _lineup(nav), seed=s, game=s) for s in range(10)]
    assert all(r.metrics["questions"] == 0 for r in recs)
    assert any(r.metrics["steps"] > 3 for r in recs)


def test_random_navigator_probs_and_peek(games):
    e = raw_env(games=games)
    e.reset(seed=1, options={"game": 1})
    obs = e.observe("navigator")
    nav = RandomNavigator(stop_prob=0.1)
    nav.reset([5])
    p = nav.action_probs([obs])[0]
    mask = obs["action_mask"]
    assert p.sum() == pytest.approx(1.0) and p[1] == 0 and np.all(p[mask == 0] == 0)
    peeked = [nav.peek([obs])[0] for _ in range(3)]
    assert len(set(peeked)) == 1 and nav.act([obs])[0] == peeked[0]


# ----------------------------------------------------------------------------- batching
LINEUPS = {
    "random": lambda: _lineup(RandomNavigator()),
    "oracle": lambda: _lineup(OracleNavigator()),
    "target-only": lambda: make_lineup("target-only"),
    "follower-every4": lambda: make_lineup("follower", asking="every:4"),
    "follower-random-answer": lambda: make_lineup("follower", guide="random-answer", asking="every:3"),
}


@pytest.mark.parametrize("name", sorted(LINEUPS))
@pytest.mark.parametrize("space", ["viewpoint", "turn"])
def test_batch_runner_matches_play_episode(games, name, space):
    episodes = [(g, 100 + 7 * g) for g in (0, 3, 5, 9, 13, 21, 30)]
    lineup = LINEUPS[name]()
    single = make_env(games=games, action_space=space)
    one = [play_episode(single, lineup, seed=s, game=g).to_json() for g, s in episodes]
    batched = BatchRunner(lambda: raw_env(games=games, action_space=space), LINEUPS[name](), batch_size=3)
    assert [r.to_json() for r in batched.run(episodes)] == one


# ----------------------------------------------------------------------------- the follower
def test_follower_with_dialog_beats_no_dialog(games):
    episodes = [(g, g) for g in range(24)]

    def run(asker):
        lineup = _lineup(AskingNavigator(FollowerNavigator(), asker))
        return BatchRunner(lambda: raw_env(games=games, mode="general"), lineup, 12).run(episodes)

    asking, silent = run(EveryK(4)), run(NeverAsk())
    assert _mean(asking, "gp") > _mean(silent, "gp") + 5.0
    assert _mean(asking, "sr") >= 0.7 > 0.3 > _mean(silent, "sr")
    assert _mean(silent, "questions") == 0 and _mean(asking, "questions") >= 1


def test_follower_in_regular_mode_and_turn_based(games):
    for space in ("viewpoint", "turn"):
        lineup = _lineup(FollowerNavigator())
        recs = BatchRunner(
            lambda s=space: raw_env(games=games, mode="regular", action_space=s), lineup, 12
        ).run([(g, g) for g in range(12)])
        assert _mean(recs, "sr") >= 0.7, space


def test_follower_target_only_ignores_dialog(games):
    nav = resolve("navigator", "target-only")
    assert isinstance(nav, FollowerNavigator) and not nav.use_dialog
    e = raw_env(games=games, mode="regular")
    rec = play_episode(e, _lineup(nav), seed=3, game=3)
    plain = play_episode(
        e, _lineup(FollowerNavigator(use_dialog=False), guide=RandomAnswerGuide()), seed=3, game=3
    )
    assert rec.trajectory == plain.trajectory  # whatever the guide says


def test_follower_reads_new_answers_and_stops(games):
    e = raw_env(games=games)
    e.reset(seed=0, options={"game": 0})
    obs = dict(e.observe("navigator"))
    nav = FollowerNavigator()
    nav.reset([0])
    obs["dialog"] = "Q: where?\nA: You're in the goal room, stop here.\n"
    assert nav.peek([obs])[0] == 0  # STOP
    obs["dialog"] += "Q: sure?\nA: Turn around and go back.\n"
    first = nav.act([obs])[0]
    st = nav.slot_state(0)
    assert first >= 2 and st.answers_seen == 2 and st.plan == []  # the one-step plan is used up
    cand = obs["candidates"]
    rels = np.abs(cand[cand[:, 3] > 0, 0])
    assert abs(cand[first - 2, 0]) >= rels.max() - 0.6  # (about) the candidate most behind


def test_follower_peek_and_probs_are_pure(games):
    def play(probe: bool) -> str:
        e = raw_env(games=games)
        nav = FollowerNavigator()
        lineup = _lineup(AskingNavigator(nav, EveryK(5)))
        e.reset(seed=4, options={"game": 4})
        for p in lineup.values():
            p.reset([4])
        while not e.game.done:
            agent = e.agent_selection
            obs, info = e.observe(agent), e.infos[agent]
            if agent == "navigator" and probe:
                p = nav.action_probs([obs], [info])[0]
                assert p.sum() == pytest.approx(1.0) and p[1] == 0
                assert np.all(p[obs["action_mask"] == 0] == 0)
                nav.peek([obs], [info])
            e.step(lineup[agent].act([obs], [info], [0])[0])
        return e.infos["navigator"]["record"].to_json()

    assert play(True) == play(False)


def test_follower_uncertainty_is_higher_when_exploring(games):
    e = raw_env(games=games)
    e.reset(seed=2, options={"game": 2})
    obs = dict(e.observe("navigator"))
    nav = FollowerNavigator()
    nav.reset([0])
    h = lambda p: float(-(p[p > 0] * np.log(p[p > 0])).sum())  # noqa: E731
    exploring = h(nav.action_probs([obs])[0])
    obs["dialog"] = "Q: ?\nA: Go straight, then turn left.\n"
    following = h(nav.action_probs([obs])[0])
    assert following < exploring


# ----------------------------------------------------------------------------- language
def _path(steps, in_goal=False):
    return json.dumps(
        {"here": {"room": "hallway", "in_goal": in_goal, "distance_to_goal": 9.0}, "steps": steps}
    )


def _step(rel, room="hallway", goal=False, stairs="", dist=2.0, objects=("fridge", "sink")):
    return {
        "viewpoint": "v",
        "turn": "x",
        "rel_heading": rel,
        "stairs": stairs,
        "distance": dist,
        "room": room,
        "objects": list(objects),
        "in_goal": goal,
    }


def test_template_guide_round_trips_directions(games):
    guide = TemplateGuide()
    guide.reset(list(range(40)), list(range(40)))
    rng = np.random.default_rng(0)
    for slot in range(40):
        n = int(rng.integers(1, 6))
        rels = rng.uniform(-np.pi, np.pi, n)
        dists = rng.uniform(0.8, 5.0, n)
        goal = bool(rng.random() < 0.5)
        steps = [
            _step(
                float(r),
                room=["hallway", "kitchen", "living room"][i % 3],
                goal=goal and i == n - 1,
                stairs=["", "up", "down"][i % 3],
                dist=float(d),
            )
            for i, (r, d) in enumerate(zip(rels, dists))
        ]
        text = guide.act(
            [{"path": _path(steps), "target": "fridge", "dialog": "", "question": "?"}], None, [slot]
        )[0]
        assert isinstance(text, str) and len(text) <= 512 and set(text) <= PRINTABLE and "\n" not in text
        plan, stop = parse_plan(text)
        assert [w for w, _ in plan] == [direction_word(r) for r in rels], text
        assert [far for _, far in plan] == [d >= 3.5 for d in dists], text
        assert stop == goal, text
        for s in steps:
            if s["stairs"]:
                assert f"{s['stairs']}" in text.lower()


def test_template_guide_in_goal_and_on_real_paths(games):
    guide = TemplateGuide()
    guide.reset([0])
    text = guide.act([{"path": _path([], in_goal=True), "target": "towel", "dialog": "", "question": ""}])[0]
    assert parse_directions(text) == ([], True)
    e = raw_env(games=games, mode="regular")
    for g in range(8):
        e.reset(seed=g, options={"game": g})
        e.step(TemplateQuestioner().act([e.observe("questioner")])[0])
        obs = e.observe("guide")
        text = guide.act([obs])[0]
        steps = json.loads(obs["path"])["steps"]
        assert [w for w, _ in parse_plan(text)[0]] == [direction_word(s["rel_heading"]) for s in steps][
            : len(parse_plan(text)[0])
        ]


def test_template_guide_length_limit():
    guide = TemplateGuide(max_len=60)
    guide.reset([0])
    steps = [_step(0.0, room=f"room {i}", dist=4.0) for i in range(8)]
    text = guide.act([{"path": _path(steps), "target": "x", "dialog": "", "question": ""}])[0]
    assert 0 < len(text) <= 60 and not parse_directions(text)[1]


def test_parse_plan_reads_human_like_answers():
    assert parse_directions("Go right past the bed, then take a left and stop at the sink.") == (
        ["right", "left"],
        True,
    )
    assert parse_directions("The sofa is on your left. Go straight.") == (["straight"], False)
    assert parse_directions("Stop right here.") == ([], True)
    assert parse_directions("Don't stop, make a hard left.") == (["sharp left"], False)
    assert parse_plan("Turn left and go a long way, then right.")[0] == [("left", True), ("right", False)]
    assert parse_answers("Q: a\nA: b\nQ: c\nA: d e\n") == ["b", "d e"]
    assert parse_tags("ahead: sofa, tv; left: fridge") == {"ahead": ["sofa", "tv"], "left": ["fridge"]}


def test_template_questioner(games):
    q = TemplateQuestioner()
    e = raw_env(games=games, mode="regular")
    texts = set()
    for g in range(10):
        e.reset(seed=g, options={"game": g})
        obs = e.observe("questioner")
        q.reset([g])
        text = q.act([obs])[0]
        assert 0 < len(text) <= 512 and set(text) <= PRINTABLE and "\n" not in text
        texts.add(text)
        q.reset([g])
        assert q.act([obs])[0] == text  # seeded
    assert len(texts) >= 4


def test_random_answer_guide(tmp_path):
    guide = RandomAnswerGuide()
    guide.reset([1, 2], [0, 1])
    obs = {"path": _path([]), "target": "x", "dialog": "", "question": "?"}
    assert all(a in DEFAULT_ANSWERS for a in guide.act([obs, obs], None, [0, 1]))
    pool = tmp_path / "answers.txt"
    pool.write_text("go left\n\nturn around\n")
    g2 = resolve("guide", f"random-answer:{pool}")
    g2.reset([0])
    assert g2.act([obs])[0] in ("go left", "turn around")
    with pytest.raises(ValueError):
        RandomAnswerGuide([])


def test_the_env_states_the_action_space(games):
    """Policies read the action space from the observation, never from the mask's length (with
    max_degree 5 both spaces have 7 actions: tests/agents/scripted/test_every_house.py)."""
    for space in ("viewpoint", "turn"):
        e = raw_env(games=games, action_space=space)
        e.reset(seed=0)
        obs = e.observe("navigator")
        assert obs["action_space"] == space
        assert e.observation_space("navigator").contains(obs)
        assert action_space_of(obs) == space
        assert action_space_of(obs, space) == space
        other = "turn" if space == "viewpoint" else "viewpoint"
        with pytest.raises(ActionSpaceError, match="built for"):
            action_space_of(obs, other)
        bare = {k: v for k, v in obs.items() if k != "action_space"}
        assert action_space_of(bare, space) == space  # a hand-built observation: the policy's word
        with pytest.raises(ActionSpaceError, match="does not say"):
            action_space_of(bare)
