"""Ask labels from the navigator's own game-play: teacher rules and counterfactual value."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytest.importorskip("transformers")

from agents.asking.labels import (  # noqa: E402
    RuleRecorder,
    TeacherRules,
    counterfactual_rollouts,
    play_forks,
    rule_rollouts,
)
from agents.asking.policies import NeverAsk  # noqa: E402
from agents.visitron.model import VisitronConfig, build_model  # noqa: E402
from agents.visitron.policy import VisitronNavigatorPolicy  # noqa: E402

TINY = dict(
    hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, decoder_hidden=32, action_embed=16,
    max_text_tokens=96, max_tag_tokens=24,
)  # fmt: skip


@pytest.fixture(scope="module")
def navigator():
    from agents.text import load_tokenizer

    tok = load_tokenizer()
    torch.manual_seed(0)
    return VisitronNavigatorPolicy(model=build_model(VisitronConfig(**TINY), tok).eval(), tokenizer=tok)


@pytest.fixture(scope="module")
def games():
    from scenarios.sets import load_game_set

    return load_game_set("procedural:3:5")


FLAT = np.full(4, 0.25)  # entropy ln 4 = 1.386 nats
SURE = np.array([0.97, 0.01, 0.01, 0.01])


@pytest.mark.parametrize(
    "rules, hist, probs, wrong, fired",
    [
        (TeacherRules(), {0: (5, 10.0)}, SURE, True, ["wrong"]),
        (TeacherRules(), {0: (5, 10.0)}, SURE, False, []),
        (TeacherRules(wrong=False, regress_k=2), {0: (1, 10.0), 1: (2, 8.0), 2: (3, 11.0)}, SURE, True, ["regress:2"]),
        (TeacherRules(wrong=False, regress_k=2), {0: (1, 10.0), 1: (2, 8.0), 2: (3, 9.0)}, SURE, True, []),
        (TeacherRules(wrong=False, regress_k=5), {0: (1, 10.0), 1: (2, 12.0)}, SURE, True, []),
        (TeacherRules(wrong=False, revisit=True), {0: (1, 9.0), 1: (2, 8.0), 2: (1, 9.0)}, SURE, False, ["revisit"]),
        (TeacherRules(wrong=False, revisit=True), {0: (1, 9.0), 1: (2, 8.0), 2: (3, 7.0)}, SURE, False, []),
        (TeacherRules(wrong=False, entropy=1.0), {0: (1, 9.0)}, FLAT, False, ["entropy:1"]),
        (TeacherRules(wrong=False, entropy=1.0), {0: (1, 9.0)}, SURE, False, []),
        (TeacherRules(regress_k=1, revisit=True), {0: (1, 8.0), 1: (1, 9.0)}, SURE, True, ["wrong", "regress:1", "revisit"]),
    ],
)  # fmt: skip
def test_each_teacher_rule_fires_on_its_condition(rules, hist, probs, wrong, fired):
    assert RuleRecorder(rules)._fires(hist, max(hist), probs, wrong) == fired


def test_no_rule_is_refused():
    with pytest.raises(ValueError, match="at least one"):
        RuleRecorder(TeacherRules(wrong=False))


def test_teacher_driver_asks_exactly_at_the_positive_labels(navigator, games):
    """Driven by the rules themselves, every positive label is a question (ASK is legal at every
    recorded step, and after a question the step is not decided again)."""
    from agents.asking.labels import asking_runner

    rules = TeacherRules(regress_k=1, revisit=True)
    rec = RuleRecorder(rules)
    episodes = [(g, 100 + g) for g in range(len(games))]
    records = asking_runner(navigator, rec, games, None, 12, 40, 3).run(episodes)
    assert sum(len(r.ask_steps) for r in records) == sum(rec.y) > 0
    assert len(rec.y) == len(rec.x) and rec.x[0].shape == (TINY["decoder_hidden"],)
    steps, fired = rule_rollouts(navigator, games, ["teacher", "never"], rules, max_steps=12, batch_size=3)
    assert steps.x.shape == (len(steps), TINY["decoder_hidden"]) and steps.value is None
    assert set(fired) == {"wrong", "regress:1", "revisit"} and sum(fired.values()) >= steps.positives


def test_a_fork_asks_once_at_its_step_and_shares_the_past(navigator, games):
    episodes = [(g, 500 + g) for g in range(3)]
    forks = {500: 0, 501: 3, 502: 5}
    with_q, s_yes = play_forks(navigator, games, episodes, forks, NeverAsk(), NeverAsk(), True, max_steps=12)
    without, s_no = play_forks(navigator, games, episodes, forks, NeverAsk(), NeverAsk(), False, max_steps=12)
    for (_, seed), a, b in zip(episodes, with_q, without):
        t = forks[seed]
        assert b.ask_steps == []
        if seed in s_no:  # the fork was reached
            assert a.ask_steps == [t]
            assert a.trajectory[: t + 1] == b.trajectory[: t + 1]
            assert torch.allclose(s_yes[seed], s_no[seed])
    assert s_no, "no fork was reached"


def test_counterfactual_labels_are_the_gp_difference(navigator, games):
    kw = dict(states_per_driver=8, margin=0.25, fork_max=6, max_steps=12, batch_size=4)
    steps = counterfactual_rollouts(navigator, games, ["never", "every:3"], **kw)
    again = counterfactual_rollouts(navigator, games, ["never", "every:3"], **kw)
    assert 0 < len(steps) <= 16 and steps.value is not None
    assert torch.equal(steps.y, (steps.value > 0.25).float())
    assert torch.equal(steps.value, again.value) and steps.game == again.game
    assert all(int(tag.rsplit("/t", 1)[1]) < 6 for tag in steps.game)


def test_labels_with_the_blind_guide_are_those_of_blind_games(navigator, games):
    kw = dict(states_per_driver=8, margin=0.25, fork_max=6, max_steps=12, batch_size=4)
    sighted = counterfactual_rollouts(navigator, games, ["never"], **kw)
    blind = counterfactual_rollouts(navigator, games, ["never"], **kw, guide_blind=True)
    again = counterfactual_rollouts(navigator, games, ["never"], **kw, guide_blind=True)
    assert torch.equal(blind.value, again.value) and len(blind) > 0
    assert blind.game == sighted.game  # the same forks, played with another guide
    episodes, forks = [(0, 11), (1, 12)], {11: 0, 12: 0}
    recs, _ = play_forks(navigator, games, episodes, forks, NeverAsk(), NeverAsk(), True, guide_blind=True)
    for r in recs:  # the question at the fork was put to a blind guide, which located the navigator
        assert r.metrics["dtc"] == 1 and r.metrics["le"] >= 0 and len(r.beliefs) == 1
        assert r.transcript[0].text.startswith("I'm in")


def _obs(step: int, questions: int) -> dict:
    return {"state": np.array([step, questions, 0.0, 0.0], dtype=np.float32)}


def test_ask_timer_counts_steps_since_the_last_exchange_per_slot():
    from agents.asking.head import AskTimer, timing_row

    timer = AskTimer()
    # slot 0 asks at step 0 and at step 2; slot 1 never asks
    seq = [(0, 0), (1, 1), (2, 1), (3, 2), (4, 2)]
    got = [timer.features([_obs(t, q), _obs(t, 0)], [0, 1]) for t, q in seq]
    assert [round(float(g[0, 0]) * 10) for g in got] == [1, 1, 2, 1, 2]  # since: start counts as step -1
    assert [round(float(g[1, 0]) * 10) for g in got] == [1, 2, 3, 4, 5]
    assert torch.allclose(got[3][0], torch.tensor(timing_row(3, 2, 2)))
    timer.reset([0])
    assert round(float(timer.features([_obs(0, 0)], [0])[0, 0]) * 10) == 1


def test_timing_labels_append_the_clock(navigator, games):
    rules = TeacherRules()
    steps, _ = rule_rollouts(navigator, games, ["every:3"], rules, max_steps=10, batch_size=4, timing=True)
    d = TINY["decoder_hidden"]
    assert steps.x.shape[1] == d + 3
    since = (steps.x[:, d] * 10).round()
    assert since.min() >= 1 and since.max() <= 3  # every:3 asks at steps 0, 3, 6, ...
    kw = dict(states_per_driver=4, fork_max=5, max_steps=10, batch_size=4, timing=True)
    assert counterfactual_rollouts(navigator, games, ["never"], **kw).x.shape[1] == d + 3


def test_uncertainty_rows_are_the_entropy_and_the_top_probability():
    from agents.asking.head import uncertainty_rows

    rows = uncertainty_rows(np.array([[0.25, 0.25, 0.25, 0.25], [0.0, 1.0, 0.0, 0.0]]))
    assert torch.allclose(rows, torch.tensor([[np.log(4) / 2, 0.25], [0.0, 1.0]], dtype=torch.float32))


def test_uncertainty_labels_append_what_the_entropy_rule_reads(navigator, games):
    # with the entropy rule alone, a step is labelled 1 exactly when its recorded entropy is above the level
    rules = TeacherRules(wrong=False, regress_k=0, revisit=False, entropy=1.0)
    kw = dict(max_steps=10, batch_size=4, timing=True, uncertainty=True)
    steps, fired = rule_rollouts(navigator, games, ["every:3"], rules, **kw)
    d = TINY["decoder_hidden"]
    assert steps.x.shape[1] == d + 3 + 2
    ent = steps.x[:, d + 3] * 2
    assert torch.equal(steps.y, (ent > 1.0).float()) and fired["entropy:1"] == int(steps.y.sum())
    assert ((steps.x[:, d + 4] > 0) & (steps.x[:, d + 4] <= 1)).all()
