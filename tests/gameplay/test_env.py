"""The PettingZoo adapter: PettingZoo's own checkers on procedural and real houses, spaces, wrappers."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, render_test, seed_test

from gameplay.env import env, raw_env
from gameplay.state import IllegalActionError

warnings.filterwarnings("ignore", module="pettingzoo")

CONFIGS = [
    {"mode": "general"},
    {"mode": "regular"},
    {"mode": "general", "action_space": "turn"},
    {"mode": "regular", "action_space": "turn", "max_steps": 80},
]


@pytest.mark.parametrize("rules", CONFIGS, ids=lambda r: "-".join(map(str, r.values())))
def test_pettingzoo_checkers_on_procedural_houses(rules):
    api_test(env(games="procedural:3", **rules), num_cycles=300)
    seed_test(lambda: env(games="procedural:3", **rules), num_cycles=200)


def test_render_modes():
    render_test(lambda render_mode=None: env(games="procedural:2", render_mode=render_mode))
    e = raw_env(games="procedural:2", render_mode="rgb_array")
    e.reset(seed=1)
    img = e.render()
    assert img.shape == (400, 400, 3) and img.dtype == np.uint8
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 4, "the map shows rooms, graph, goal and agent"


def test_pettingzoo_checkers_on_real_houses(data_dir):
    for rules in CONFIGS[:3]:
        api_test(env(games="cvdn:VVfe2KiqLaN,2azQ1b91cZZ", data_dir=str(data_dir), **rules), num_cycles=200)
    seed_test(lambda: env(games="cvdn:VVfe2KiqLaN", data_dir=str(data_dir)), num_cycles=100)


def test_default_constructor_is_a_ready_game():
    e = env()
    e.reset(seed=0)
    assert e.agent_selection == "navigator"
    assert e.num_agents == 3
    assert len(e.unwrapped.games) > 0


def test_spaces_are_cached_and_only_the_navigator_has_a_mask():
    e = raw_env(games="procedural:2", mode="regular")
    for a in e.possible_agents:
        assert e.observation_space(a) is e.observation_space(a)
        assert e.action_space(a) is e.action_space(a)
    e.reset(seed=3)
    assert e.agent_selection == "questioner", "regular mode opens with a question exchange"
    nav, q, g = (e.observe(a) for a in e.possible_agents)
    assert "action_mask" in nav and "action_mask" not in q and "action_mask" not in g
    for a, obs in zip(e.possible_agents, (nav, q, g)):
        assert e.observation_space(a).contains(obs), a
    assert nav["action_mask"][1] == 0, "ASK is masked in regular mode"
    assert g["question"] == "" and '"steps"' in g["path"]


def test_record_in_infos_at_the_end_and_shared_rewards():
    e = env(games="procedural:2")
    e.reset(seed=5)
    totals = dict.fromkeys(e.possible_agents, 0.0)
    record = None
    for agent in e.agent_iter():
        obs, reward, term, trunc, info = e.last()
        totals[agent] += reward
        if term or trunc:
            record = info["record"]
            e.step(None)
        else:
            e.step(info["oracle_action"] if agent == "navigator" else "go on")
    assert record is not None and record.terminated and record.metrics["sr"] == 1.0
    assert len(set(round(v, 6) for v in totals.values())) == 1, "the team shares one reward"


def test_illegal_action_raises_or_is_penalised():
    e = env(games="procedural:2")
    e.reset(seed=0)
    mask = e.last()[0]["action_mask"]
    bad = int(np.flatnonzero(mask == 0)[-1])
    with pytest.raises(IllegalActionError, match="navigator: action"):
        e.unwrapped.step(bad)
    e = env(games="procedural:2", illegal_reward=-1.0)
    e.reset(seed=0)
    e.step(bad)
    assert all(e.terminations.values())
    assert e.rewards["navigator"] == -1.0 and e.infos["guide"]["illegal_action"] == bad


def test_bad_options_name_what_is_wrong():
    with pytest.raises(TypeError, match="unknown game option"):
        raw_env(games="procedural:1", lookahed=3)
    e = raw_env(games="procedural:1")
    with pytest.raises(KeyError, match="no such game id"):
        e.reset(options={"game": "nope"})
    with pytest.raises(IndexError, match="out of range"):
        e.reset(options={"game": 999})
