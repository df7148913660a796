"""Question budgets: ``NAME,budget=N`` asking policies (policy side) and the ``question_budget`` rule
(env side) stop asking at the same point."""

from __future__ import annotations

import pytest

from agents.asking.policies import AlwaysAsk, BudgetAsk, EveryK, OracleAsk, RandomAsk
from gameplay.env import raw_env
from gameplay.play import BatchRunner
from gameplay.policy import make_lineup, resolve, split_budget
from gameplay.state import ASK, GameConfig
from gameplay.tournament.spec import SpecError, parse_spec
from scenarios.errors import ScenarioError
from scenarios.sets import load_game_set

EPISODES = [(g, 100 + g) for g in range(6)]


@pytest.fixture(scope="module")
def games():
    return load_game_set("procedural:6")


def _records(games, asking, **rules):
    runner = BatchRunner(lambda: raw_env(games=games, **rules), make_lineup("follower", asking=asking), 3)
    return runner.run(EPISODES)


@pytest.mark.parametrize(
    "spec, inner, budget",
    [
        ("every:4,budget=3", EveryK, 3),
        ("random:0.3,budget=1", RandomAsk, 1),
        ("always,budget=2", AlwaysAsk, 2),
        ("oracle,budget=3", OracleAsk, 3),
        ("always, budget = 0", AlwaysAsk, 0),
    ],
)
def test_budget_suffix_wraps_the_policy(spec, inner, budget):
    asker = resolve("asking", spec)
    assert isinstance(asker, BudgetAsk) and isinstance(asker.asker, inner) and asker.budget == budget
    assert split_budget("every:4") == ("every:4", None)
    assert split_budget("learned:runs/a,b:0.3") == ("learned:runs/a,b:0.3", None)  # a comma in a path


@pytest.mark.parametrize(
    "spec", ["every:4,budget=x", "every:4,budget=-1", "always,budget=1.5", ",budget=2", "every:4,bugdet=2"]
)
def test_bad_budgets_are_one_line_errors_naming_the_spec(spec):
    with pytest.raises(ScenarioError) as err:
        resolve("asking", spec)
    msg = str(err.value)
    assert spec in msg and "\n" not in msg
    with pytest.raises(SpecError, match="lineups.0..asking"):
        parse_spec({"scenarios": ["procedural:2"], "lineups": [{"navigator": "follower", "asking": spec}]})


@pytest.mark.parametrize("asking", ["always", "every:2", "random:0.5", "oracle"])
@pytest.mark.parametrize("budget", [0, 1, 3])
def test_policy_budget_and_env_rule_agree(games, asking, budget):
    policy_side = _records(games, f"{asking},budget={budget}")
    env_side = _records(games, asking, question_budget=budget)
    unlimited = _records(games, asking)
    for p, e, u in zip(policy_side, env_side, unlimited):
        assert p.ask_steps == e.ask_steps == u.ask_steps[:budget]
        assert p.trajectory == e.trajectory and p.metrics == e.metrics
        assert p.metrics["questions"] == min(budget, u.metrics["questions"])
    assert any(len(u.ask_steps) > budget for u in unlimited)  # the budget did bind somewhere


def test_env_rule_masks_ask_and_stops_regular_schedule(games):
    e = raw_env(games=games, question_budget=1)
    e.reset(seed=0, options={"game": 0})
    assert e.observe("navigator")["action_mask"][ASK] == 1
    e.step(ASK)
    e.step("where?")
    e.step("ahead.")
    e.step(2)  # a move: a new step, but the budget is spent
    assert e.observe("navigator")["action_mask"][ASK] == 0
    regular = _records(games, None, mode="regular", ask_every=2, question_budget=2)
    assert all(r.ask_steps == [0, 2] for r in regular if r.metrics["steps"] >= 2)
    # the observation spaces do not depend on the rule
    assert raw_env(games=games, question_budget=1).observation_space("navigator") == raw_env(
        games=games
    ).observation_space("navigator")
    with pytest.raises(ValueError, match="question_budget"):
        GameConfig(question_budget=-1)


def test_tournament_lineups_take_budgets():
    spec = parse_spec(
        {"scenarios": ["procedural:2"], "lineups": [{"navigator": "follower", "asking": "every:4,budget=3"}]}
    )
    assert spec.lineups[0].asking == "every:4,budget=3"
    assert isinstance(spec.lineups[0].build()["navigator"].asker, BudgetAsk)
