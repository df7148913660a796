"""Asking policies and the AskingNavigator wrapper."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from agents.asking.policies import (
    AlwaysAsk,
    AskingNavigator,
    AskingSpecError,
    EveryK,
    LearnedAsk,
    LearnedAskUnavailable,
    NeverAsk,
    OracleAsk,
    RandomAsk,
    UncertaintyAsk,
    entropy,
)
from agents.scripted.guide import TemplateGuide
from agents.scripted.navigators import FollowerNavigator, OracleNavigator, RandomNavigator
from agents.scripted.questioner import TemplateQuestioner
from gameplay.env import raw_env
from gameplay.play import BatchRunner, play_episode
from gameplay.policy import make_lineup, resolve
from scenarios.sets import load_game_set


@pytest.fixture(scope="module")
def games():
    return load_game_set("procedural:6")


def _play(games, nav, asker, episodes, mode="general", space="viewpoint", batch=4, **rules):
    lineup = {
        "navigator": AskingNavigator(nav, asker),
        "questioner": TemplateQuestioner(),
        "guide": TemplateGuide(),
    }
    return BatchRunner(
        lambda: raw_env(games=games, mode=mode, action_space=space, **rules), lineup, batch
    ).run(episodes)


EPISODES = [(g, 10 + g) for g in range(0, 48, 5)]


class _NoDistribution:
    """A navigator without action_probs or peek."""

    def reset(self, seeds, slots=None):
        pass

    def act(self, observations, infos=None, slots=None):
        return [0] * len(observations)


class _Recorder:
    """A navigator that records what it is asked to act on and always goes to the first candidate."""

    def __init__(self):
        self.calls = []

    def reset(self, seeds, slots=None):
        pass

    def act(self, observations, infos=None, slots=None):
        self.calls.append(list(slots))
        return [2] * len(observations)

    def peek(self, observations, infos=None, slots=None):
        return [2] * len(observations)


def test_never_ask(games):
    recs = _play(games, FollowerNavigator(), NeverAsk(), EPISODES)
    assert all(r.metrics["questions"] == 0 and r.ask_steps == [] for r in recs)


@pytest.mark.parametrize("k", [1, 3, 4])
@pytest.mark.parametrize("space", ["viewpoint", "turn"])
def test_every_k_schedule(games, k, space):
    recs = _play(games, RandomNavigator(stop_prob=0.03), EveryK(str(k)), EPISODES, space=space, max_turns=40)
    for r in recs:
        steps = int(r.metrics["steps"])
        last = steps if r.terminated else steps - 1  # a stop at step s is preceded by the question of step s
        assert r.ask_steps == list(range(0, last + 1, k)), (r.ask_steps, steps, r.terminated)


def test_every_4_matches_regular_mode(games):
    """Asking every 4 steps in general mode plays exactly like regular game-play (which asks every 4)."""
    general = _play(games, FollowerNavigator(), EveryK(4), EPISODES)
    regular = _play(games, FollowerNavigator(), NeverAsk(), EPISODES, mode="regular")
    for a, b in zip(general, regular):
        assert (a.trajectory, a.transcript, a.ask_steps) == (b.trajectory, b.transcript, b.ask_steps)


def test_always_ask_until_max_turns(games):
    recs = _play(games, RandomNavigator(stop_prob=0.0), AlwaysAsk(), EPISODES[:4], max_turns=5)
    for r in recs:
        assert r.ask_steps == list(range(len(r.ask_steps)))
        assert r.truncated and r.metrics["questions"] == 5 and r.metrics["steps"] == 5


def test_random_ask(games):
    assert all(
        r.metrics["questions"] == 0 for r in _play(games, FollowerNavigator(), RandomAsk("0"), EPISODES[:4])
    )
    one = _play(games, RandomNavigator(), RandomAsk(0.4), EPISODES, batch=1)
    many = _play(games, RandomNavigator(), RandomAsk(0.4), EPISODES, batch=5)
    assert [r.to_json() for r in one] == [r.to_json() for r in many]  # seeded per slot
    n = sum(r.metrics["questions"] for r in one)
    assert 0 < n < sum(r.metrics["steps"] + 1 for r in one)
    with pytest.raises(AskingSpecError):
        RandomAsk("1.5")


def test_uncertainty_ask(games):
    always = _play(games, FollowerNavigator(), UncertaintyAsk("-1"), EPISODES[:3], max_turns=40)
    assert all(r.ask_steps == list(range(len(r.ask_steps))) for r in always)  # entropy >= 0 > -1: every step
    never = _play(games, FollowerNavigator(), UncertaintyAsk(100), EPISODES[:3])
    assert all(r.metrics["questions"] == 0 for r in never)
    some = _play(games, FollowerNavigator(), UncertaintyAsk(), EPISODES)
    assert 0 < np.mean([r.metrics["questions"] for r in some]) < np.mean([r.metrics["steps"] for r in some])
    with pytest.raises(TypeError, match="no action distribution"):
        AskingNavigator(_NoDistribution(), UncertaintyAsk())
    with pytest.raises(TypeError, match="no action distribution"):
        UncertaintyAsk().should_ask([{}], [{}], [0], _NoDistribution())


def test_entropy():
    p = np.array([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0]])
    assert entropy(p) == pytest.approx([0.0, np.log(2)])


def test_oracle_ask(games):
    # the oracle never deviates from the shortest path, so it never asks
    recs = _play(games, OracleNavigator(), OracleAsk(), EPISODES)
    assert all(r.metrics["questions"] == 0 and r.metrics["sr"] == 1 for r in recs)
    # asks exactly where the navigator's intended move is not the oracle's
    obs = [{"action_mask": np.ones(11, np.int8), "candidates": np.zeros((9, 4), np.float32)}] * 3
    infos = [{"oracle_action": 2}, {"oracle_action": 3}, {"oracle_action": 0}]
    assert OracleAsk().should_ask(obs, infos, [0, 1, 2], _Recorder()) == [False, True, True]
    with pytest.raises(TypeError):
        AskingNavigator(_NoDistribution(), OracleAsk())
    with pytest.raises(ValueError, match="oracle_action"):
        OracleAsk().should_ask(obs[:1], [{}], [0], _Recorder())
    # with the follower: fewer questions than asking every step, and better than never asking
    asked = _play(games, FollowerNavigator(), OracleAsk(), EPISODES)
    silent = _play(games, FollowerNavigator(), NeverAsk(), EPISODES)
    assert np.mean([r.metrics["gp"] for r in asked]) > np.mean([r.metrics["gp"] for r in silent]) + 3
    assert np.mean([r.metrics["questions"] for r in asked]) < np.mean([r.metrics["steps"] for r in asked])


def test_oracle_ask_uses_peek_without_advancing_the_navigator(games):
    e = raw_env(games=games)
    e.reset(seed=0, options={"game": 0})
    obs, info = e.observe("navigator"), e.infos["navigator"]
    nav = RandomNavigator()
    nav.reset([3])
    first = OracleAsk().should_ask([obs], [info], [0], nav)
    assert OracleAsk().should_ask([obs], [info], [0], nav) == first
    assert (nav.act([obs])[0] != info["oracle_action"]) == first[0]


def test_learned_ask():
    with pytest.raises(AskingSpecError):
        LearnedAsk("")
    if importlib.util.find_spec("agents.asking.head") is None:
        with pytest.raises(LearnedAskUnavailable, match="gameplay train asker"):
            LearnedAsk("runs/asker.pt:0.3")
        with pytest.raises(LearnedAskUnavailable):
            resolve("asking", "learned:ckpt.pt")


def test_asking_navigator_passes_only_the_moves_on(games):
    e = raw_env(games=games)
    obs = []
    for g in range(3):
        e.reset(seed=g, options={"game": g})
        obs.append(e.observe("navigator"))
    rec = _Recorder()

    class AskSecond:
        def reset(self, seeds, slots=None):
            pass

        def should_ask(self, observations, infos, slots, navigator):
            assert navigator is rec
            return [s == 11 for s in slots]

    wrapped = AskingNavigator(rec, AskSecond())
    assert wrapped.act(obs, [{}] * 3, [10, 11, 12]) == [2, 1, 2]
    assert rec.calls == [[10, 12]]
    # ASK masked (regular mode): the asker is not consulted
    e = raw_env(games=games, mode="regular")
    e.reset(seed=0, options={"game": 0})
    e.step("q?")
    e.step("a.")
    assert wrapped.act([e.observe("navigator")], [{}], [11]) == [2]
    # turn-based: ASK is action 6
    e = raw_env(games=games, action_space="turn")
    e.reset(seed=0, options={"game": 0})
    assert AskingNavigator(rec, AlwaysAsk()).act([e.observe("navigator")], [{}], [0]) == [6]


def test_make_lineup_with_asking(games):
    lineup = make_lineup("follower", asking="every:3")
    nav = lineup["navigator"]
    assert isinstance(nav, AskingNavigator) and isinstance(nav.asker, EveryK) and nav.asker.k == 3
    rec = play_episode(raw_env(games=games), lineup, seed=0, game=0)
    assert rec.ask_steps[:2] == [0, 3]
    with pytest.raises(AskingSpecError):
        resolve("asking", "every:0")
    with pytest.raises(AskingSpecError):
        resolve("asking", "every:x")
    for name in ("never", "always", "random:0.5", "uncertainty:0.8", "oracle"):
        assert hasattr(resolve("asking", name), "should_ask")
