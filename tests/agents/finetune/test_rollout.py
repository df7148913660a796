"""Lockstep play of the fine-tuning trainer: the shaped reward on scripted episodes (a STOP inside 3 m
pays the success reward once, as the SR of the metrics counts it; truncation pays the no-stop penalty,
even inside 3 m; each question costs question_cost), and PPO's recomputed decoder steps give back the
log-probabilities and values recorded at collection time."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from agents.finetune.rollout import KEEP_INPUTS, RewardTerms, _credit, _Slot  # noqa: E402
from gameplay.aec import raw_env  # noqa: E402
from gameplay.state import ASK, STOP  # noqa: E402
from scenarios.features import SemanticFeatures  # noqa: E402
from scenarios.sets import load_game_set  # noqa: E402

TERMS = RewardTerms(progress=2.0, success=5.0, no_stop=1.5, question_cost=0.25)


@pytest.fixture(scope="module")
def house():
    games = load_game_set("procedural:1:7")
    return games, SemanticFeatures(games.scenes)


def _slot(house, mode: str = "general", max_steps: int = 30, game: int = 2) -> _Slot:
    """A slot on a bare env's game, as ``play_batch``'s ``on_start`` makes one (the env kept beside it)."""
    games, features = house
    env = raw_env(games=games, features=features, mode=mode, max_steps=max_steps, **TERMS.rules())
    env.reset(seed=0, options={"game": game})
    s = _Slot(env.game)
    s.aec = env
    return s


def _apply(s: _Slot, action, terms: RewardTerms) -> None:
    """One env step, credited as ``play_batch``'s ``on_step`` credits it."""
    agent = s.aec.agent_selection
    s.aec.step(action)
    _credit(s, float(s.aec.rewards[agent]), terms)


def _decide(s: _Slot, action: int) -> float:
    """A navigator decision (as the trainer keeps one), returning its reward."""
    s.rewards.append(0.0)
    _apply(s, action, TERMS)
    return s.rewards[-1]


def _dist(s: _Slot) -> float:
    return float(s.env.goal_dist[s.env.pos])


def test_stop_inside_3m_pays_the_success_reward_once(house):
    s = _slot(house)
    d0 = _dist(s)
    assert d0 > 3.0
    while _dist(s) >= 3.0:  # follow the shortest path until just inside the success radius
        before = _dist(s)
        r = _decide(s, s.env.oracle_action())
        assert r == pytest.approx(2.0 * (before - _dist(s)))  # progress, weighted
    assert 0.0 < _dist(s) < 3.0
    assert _decide(s, STOP) == pytest.approx(5.0)
    rec = s.env.record()
    assert rec.terminated and rec.metrics["sr"] == 1.0  # the metrics' SR agrees
    assert s.total == pytest.approx(2.0 * (d0 - _dist(s)) + 5.0)
    assert sum(r == pytest.approx(5.0) for r in s.rewards) == 1


def test_stop_outside_3m_pays_nothing(house):
    s = _slot(house)
    assert _decide(s, STOP) == 0.0
    assert s.env.record().metrics["sr"] == 0.0 and s.total == 0.0


def test_truncation_pays_the_no_stop_penalty_even_inside_3m(house):
    s = _slot(house, max_steps=30)
    d0 = _dist(s)
    n = 0
    while s.env.oracle_action() != STOP:
        _decide(s, s.env.oracle_action())
        n += 1
    s = _slot(house, max_steps=n + 2)  # the same walk to the goal, then one step away and back: truncated
    while s.env.oracle_action() != STOP:
        _decide(s, s.env.oracle_action())
    goal = s.env.pos
    assert _decide(s, 2) == pytest.approx(-2.0 * _dist(s))
    d_away = _dist(s)
    back = 2 + int(np.flatnonzero(s.env.candidates() == goal)[0])
    assert _decide(s, back) == pytest.approx(2.0 * d_away - 1.5)  # progress, then the penalty, once
    rec = s.env.record()
    assert rec.truncated and not rec.terminated and rec.metrics["sr"] == 1.0  # SR counts it; no reward does
    assert _dist(s) == 0.0 and s.env.done
    assert s.total == pytest.approx(2.0 * d0 - 1.5)


def test_each_question_costs_question_cost(house):
    s = _slot(house, mode="general")
    for _ in range(3):
        assert _decide(s, ASK) == pytest.approx(-0.25)
        _apply(s, "Which way?", TERMS)  # the questioner, then the guide: their turns cost nothing more
        _apply(s, "Go ahead.", TERMS)
        _decide(s, s.env.oracle_action())
    d = _dist(s)
    _decide(s, STOP)
    assert s.env.turns == 3
    assert s.total == pytest.approx(2.0 * (s.env.record().metrics["gp"]) - 3 * 0.25 + (5.0 if d < 3 else 0.0))
    # regular mode: the env asks every ask_every moves (from step 0); each question costs the same
    r = _slot(house, mode="regular")
    while not r.env.done:
        if r.env.current == "navigator":
            _decide(r, r.env.oracle_action() if r.env.steps < 6 else STOP)
        else:
            _apply(r, "Where now?" if r.env.current == "questioner" else "Straight on.", TERMS)
    assert r.env.turns == 2  # at steps 0 and 4
    gp = r.env.record().metrics["gp"]
    assert r.total == pytest.approx(2.0 * gp - 2 * 0.25 + (5.0 if _dist(r) < 3 else 0.0))


@pytest.mark.parametrize("learn_asking,extra", [(False, False), (True, False), (True, True)])
def test_recompute_gives_back_the_collected_log_probs(navigator, learn_asking, extra):
    pytest.importorskip("transformers")
    from agents.finetune.rollout import GameplayHeads, play_batch, recompute
    from agents.finetune.train import GameplayTrainConfig, _make_games, make_partners
    from agents.text import load_tokenizer
    from agents.visitron.model import VisitronNavigator

    model = VisitronNavigator.from_pretrained(navigator)
    tok = load_tokenizer(str(navigator))
    heads = GameplayHeads(model.config.decoder_hidden, timing=extra, uncertainty=extra)
    torch.nn.init.normal_(heads.ask.weight, std=0.5)  # asks now and then
    cfg = GameplayTrainConfig(max_steps=6, learn_asking=learn_asking)
    games = _make_games("procedural:2:7", None, cfg)
    rng = torch.Generator().manual_seed(3)
    slots = play_batch(
        model, tok, heads, make_partners("template", "template"), *games, [(0, 1), (1, 2), (2, 3)], rng,
        learn_asking, keep=KEEP_INPUTS,
    )  # fmt: skip
    steps = [d for s in slots for d in s.steps]
    assert all(len(s.steps) == len(s.rewards) for s in slots) and steps
    assert any(d.ask for d in steps) == learn_asking
    # the ask decisions keep the logit's extra inputs (clock 3 + uncertainty 2), the moves none
    assert all((d.ask_in is not None and d.ask_in.shape == (5,)) == (d.ask and extra) for d in steps)
    new = recompute(model, heads, steps)
    assert new["logp"].requires_grad
    torch.testing.assert_close(new["logp"], torch.tensor([d.logp for d in steps]), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(new["value"], torch.tensor([d.value for d in steps]), atol=1e-5, rtol=1e-5)
    assert bool(new["has_oracle"].any())
    assert torch.equal(new["is_ask"], torch.tensor([d.ask for d in steps]))
    if learn_asking:  # ask_entropy_coef adds its own bonus on the ask/navigate decisions only
        from agents.finetune.losses import ppo_batch, ppo_loss

        batch = ppo_batch(slots, 0.95, 0.95)
        idx = torch.arange(len(batch))
        cfgs = [GameplayTrainConfig(algorithm="ppo", learn_asking=True, entropy_coef=0.0, ask_entropy_coef=c)
                for c in (0.0, 0.5)]  # fmt: skip
        (l0, _), (l1, _) = (ppo_loss(model, heads, batch, idx, c, 0.0) for c in cfgs)
        again = recompute(model, heads, batch.steps)
        bonus = 0.5 * (again["entropy"] * again["is_ask"]).mean()
        torch.testing.assert_close((l0 - l1).detach(), bonus.detach(), atol=1e-5, rtol=1e-4)
