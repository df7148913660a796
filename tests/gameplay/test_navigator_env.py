"""The navigator's single-agent Gymnasium env (gameplay.navigator_env), and the PettingZoo details
that came with it (``raw_env.game``, ``state()``)."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from gameplay.env import env, navigator_env, raw_env
from gameplay.navigator_env import ENV_ID, NavigatorEnvError, read_answer
from gameplay.play import play_episode
from gameplay.policy import make_lineup
from gameplay.state import IllegalActionError
from scenarios.errors import ScenarioError

GAMES = "procedural:3"


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        yield


@pytest.mark.parametrize(
    "kw",
    [
        {"mode": "regular"},
        {"mode": "general", "dict_obs": True, "render_mode": "ansi"},
        {"mode": "regular", "observation": "text"},
        {"mode": "general", "observation": "text", "action_space": "turn"},
        {"mode": "general", "asking": "every:3", "views": True, "dict_obs": True, "obs_key": "obs"},
    ],
    ids=["numeric", "dict", "text", "text-turn", "asking-views"],
)
def test_check_env_passes(kw):
    check_env(navigator_env(games=GAMES, **kw))


def test_check_env_through_gymnasium_make_with_every_render_mode():
    e = gym.make(ENV_ID, games="procedural:2", mode="regular")
    check_env(e.unwrapped)
    assert e.get_wrapper_attr("action_masks")().dtype == bool


def _play(e, choose, seed=0, options=None):
    obs, info = e.reset(seed=seed, options=options)
    rewards = []
    while True:
        obs, r, term, trunc, info = e.step(choose(obs, info))
        rewards.append(r)
        if term or trunc:
            return rewards, info


def test_oracle_episode_is_the_pettingzoo_episode_and_rewards_sum_over_partner_turns():
    rules = {"mode": "regular", "ask_every": 2, "question_cost": 0.25}
    e = navigator_env(games=GAMES, oracle=True, **rules)
    rewards, info = _play(e, lambda o, i: i["oracle_action"], seed=7, options={"game": 5})
    rec = info["record"]
    assert rec.metrics["sr"] == 1.0 and rec.seed == 7
    assert math.isclose(sum(rewards), rec.metrics["reward"], abs_tol=1e-9)
    # the same game, seed and partners through the PettingZoo env and play_episode
    ref = play_episode(raw_env(games=GAMES, **rules), make_lineup("oracle"), seed=7, game=5)
    assert ref == rec


def test_privileged_information_is_opt_in():
    _, info = navigator_env(games=GAMES).reset(seed=0)
    assert "oracle_action" not in info and set(info) == {"action_mask"}
    _, info = navigator_env(games=GAMES, oracle=True).reset(seed=0)
    assert isinstance(info["oracle_action"], int)


def test_observations_are_fresh_and_writable():
    e = navigator_env(games=GAMES, dict_obs=True)
    o1, _ = e.reset(seed=0)
    keep = {k: v.copy() for k, v in o1.items()}
    o1["observations"][:] = 99.0
    o1["action_mask"][:] = 0
    o2, _ = e.reset(seed=0)
    for k in keep:
        np.testing.assert_array_equal(o2[k], keep[k])
        assert not np.shares_memory(o1[k], o2[k])
    np.testing.assert_array_equal(o2["action_mask"].astype(bool), e.action_masks())


def test_layout_and_features():
    e = navigator_env(games=GAMES, mode="regular")
    obs, info = e.reset(seed=3)
    assert obs in e.observation_space
    ends = sorted((s.start, s.stop) for s in e.layout.values())
    assert ends[0][0] == 0 and ends[-1][1] == obs.shape[0]
    assert all(a[1] == b[0] for a, b in zip(ends, ends[1:]))
    np.testing.assert_array_equal(obs[e.layout["action_mask"]], info["action_mask"])
    g = e.game
    cand = obs[e.layout["candidates"]].reshape(g.config.max_degree, -1)
    assert cand[:, 4].sum() == len(g.candidates())
    guide = obs[e.layout["guide"]]
    assert guide[4] == 1.0, "regular mode opens with an answer"
    if guide[0]:  # a direction for this step: exactly one best-matching candidate
        assert cand[:, 8].sum() == 1.0


def test_illegal_actions():
    e = navigator_env(games=GAMES)
    e.reset(seed=0)
    bad = int(np.flatnonzero(~e.action_masks())[-1])
    _, r, term, trunc, info = e.step(bad)
    assert (r, term, trunc) == (-1.0, True, False) and info["illegal_action"] == bad
    with pytest.raises(IllegalActionError, match="reset"):
        e.step(0)
    strict = navigator_env(games=GAMES, illegal_reward=None)
    strict.reset(seed=0)
    with pytest.raises(IllegalActionError, match="not legal"):
        strict.step(bad)


def test_asking_policy_decides_and_ask_is_masked_for_the_learner():
    e = navigator_env(games=GAMES, mode="general", asking="every:2", question_cost=0.5)
    obs, info = e.reset(seed=1)
    assert info["action_mask"][1] == 0
    rewards, info = _play(e, lambda o, i: int(np.flatnonzero(i["action_mask"])[-1]))
    rec = info["record"]
    assert rec.ask_steps[:2] == [0, 2]
    assert math.isclose(sum(rewards), rec.metrics["reward"], abs_tol=1e-9)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"observation": "pixels"}, "observation="),
        ({"obs_key": ""}, "obs_key="),
        ({"obs_key": "action_mask", "dict_obs": True}, "obs_key="),
        ({"mode": "regular", "asking": "every:2"}, "mode='general'"),
        ({"mode": "general", "asking": "uncertainty"}, "distribution"),
        ({"guide": "nobody"}, "guide"),
    ],
)
def test_bad_arguments_name_the_culprit(kw, match):
    with pytest.raises(ScenarioError, match=match):
        navigator_env(games=GAMES, **kw)
    assert issubclass(NavigatorEnvError, ScenarioError)


def test_text_observation():
    e = navigator_env(games=GAMES, mode="regular", observation="text")
    obs, _ = e.reset(seed=2)
    text = obs["observations"]
    assert text.startswith(f"Find the {e.game.game.target}.") and "\nA: " in text and "0: stop" in text


def test_read_answer():
    assert read_answer("Turn left, then go straight. The goal room is there, stop.") == (
        (-math.pi / 2, 0.0),
        True,
    )
    assert read_answer("Take a sharp right with the sofa on your left. Don't stop.") == (
        (3 * math.pi / 4,),
        False,
    )


def test_pettingzoo_state_and_game_attribute():
    from pettingzoo.test.state_test import test_state, test_state_space

    e = env(games=GAMES, illegal_reward=-1)
    e.reset(seed=0)
    s = e.state()
    assert s.dtype == np.float32 and s in e.state_space and s[0] == 1.0  # the navigator's turn
    assert e.unwrapped.game.current == "navigator"
    test_state_space(e)
    test_state(e, num_cycles=50)
    with pytest.raises(RuntimeError, match="before reset"):
        raw_env(games=GAMES).state()
