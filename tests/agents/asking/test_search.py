"""The asking head by policy search: its features, the population asker, the saved head, the command."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

pytest.importorskip("transformers")

from agents.asking.head import SCORE_FEATURES, load_asker, score_rows, timing_row  # noqa: E402
from agents.asking.search import AskerSearchConfig, play_population, search  # noqa: E402
from agents.visitron.model import VisitronConfig, build_model  # noqa: E402
from agents.visitron.policy import VisitronNavigatorPolicy  # noqa: E402

TINY = dict(
    hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, decoder_hidden=32, action_embed=16,
    max_text_tokens=96, max_tag_tokens=24,
)  # fmt: skip
GAMES = "procedural:3:5"


@pytest.fixture(scope="module")
def nav_dir(tmp_path_factory):
    from agents.text import load_tokenizer

    tok = load_tokenizer()
    torch.manual_seed(0)
    d = tmp_path_factory.mktemp("nav")
    build_model(VisitronConfig(**TINY), tok).save_pretrained(d, tok)
    return d


@pytest.fixture(scope="module")
def games():
    from scenarios.sets import load_game_set

    return load_game_set(GAMES)


def _play(nav_dir, games, asker, episodes):
    """(GP, questions) per episode of ``asker`` driving a fresh navigator of ``nav_dir``."""
    from agents.asking.labels import asking_runner

    nav = VisitronNavigatorPolicy(str(nav_dir))
    recs = asking_runner(nav, asker, games, None, 10, 20, 4).run(episodes)
    return np.array([r.metrics["gp"] for r in recs]), np.array([r.metrics["questions"] for r in recs])


def _cfg(nav_dir, **kw) -> AskerSearchConfig:
    base = dict(
        navigator=str(nav_dir), games=GAMES, val_games="procedural:2:9", iterations=2, population=3, elite=1,
        games_per_iteration=3, max_steps=10, rollout_batch=4, target_questions=0.0,
    )  # fmt: skip
    return AskerSearchConfig(**(base | kw))


def test_score_rows_read_the_entropy_the_probabilities_and_the_clock():
    probs = np.array([[0.5, 0.0, 0.25, 0.25], [0.0, 0.0, 1.0, 0.0]])
    clock = torch.tensor([timing_row(0, 0, -1), timing_row(7, 2, 3)])
    rows = score_rows(probs, clock)
    h = -(0.5 * math.log(0.5) + 0.5 * math.log(0.25))
    want = [[h, 0.5, 0.2, 0.0, 0.0, 0.5, 1.0, 1.0], [0.0, 1.0, 0.8, 0.4, 0.35, 0.0, 0.0, 0.0]]
    assert rows.shape == (2, len(SCORE_FEATURES))
    assert torch.allclose(rows, torch.tensor(want), atol=1e-6)


def test_the_search_starts_at_uncertainty_T(nav_dir, games):
    from agents.asking.policies import UncertaintyAsk

    episodes = [(g, 100 + g) for g in range(len(games))]
    thresholds = np.array([0.5, 1.2, 1.6])
    nav = VisitronNavigatorPolicy(str(nav_dir))
    ids, seeds = [g for g, _ in episodes], [s for _, s in episodes]
    gp, q = play_population(nav, games, ids, seeds, np.zeros((3, 7)), thresholds, _cfg(nav_dir))
    for c, t in enumerate(thresholds):
        u_gp, u_q = _play(nav_dir, games, UncertaintyAsk(t), episodes)
        assert np.allclose(gp[c], u_gp) and np.array_equal(q[c], u_q)
    assert q[0].sum() > q[2].sum()  # the thresholds matter for this navigator


def test_the_saved_head_plays_as_the_searched_mean(tmp_path, nav_dir, games, data_dir):
    from agents.asking.policies import LearnedAsk

    out = tmp_path / "search"
    summary = search(_cfg(nav_dir), data_dir, out, quiet=True)
    head, info = load_asker(out)
    assert [m.__class__.__name__ for m in head.net] == ["Linear"] and head.in_dim == len(SCORE_FEATURES)
    assert info["score_features"] and not info["attended_features"] and len(info["history"]) == 2
    assert set(summary["validation"]) >= {"searched", "start", "objective_gain"}
    w = np.array([info["score_weights"][k] for k in SCORE_FEATURES])
    t = info["score_threshold"]
    x = torch.randn(5, len(SCORE_FEATURES))
    assert torch.allclose(head(x), 2.0 * (x.double() @ torch.from_numpy(w) - t).float(), atol=1e-4)
    # learned:DIR plays the searched mean; learned:DIR:P moves its threshold by logit(P) / scale
    episodes = [(g, 7 + g) for g in range(len(games))]
    ids, seeds = [g for g, _ in episodes], [s for _, s in episodes]
    nav = VisitronNavigatorPolicy(str(nav_dir))
    shifts = [0.0, math.log(0.9 / 0.1) / 2.0]
    gp, q = play_population(
        nav, games, ids, seeds, np.stack([w[1:]] * 2), t + np.array(shifts), _cfg(nav_dir)
    )
    for c, p in enumerate((0.5, 0.9)):
        l_gp, l_q = _play(nav_dir, games, LearnedAsk(f"{out}:{p}"), episodes)
        assert np.allclose(gp[c], l_gp, atol=1e-6) and np.array_equal(q[c], l_q)
    assert q[0].sum() > q[1].sum()  # a higher P asks less


def test_a_rerun_resumes_and_another_config_is_refused(tmp_path, nav_dir, data_dir, capsys):
    from gameplay.cli import main as cli

    out = tmp_path / "run"
    args = ["train", "asker-search", "--navigator", str(nav_dir), "--data", str(data_dir), "--out", str(out)]
    sets = [
        f"--set={k}={v}" for k, v in _cfg(nav_dir).__dict__.items() if k not in ("navigator", "iterations")
    ]
    assert cli([*args, *sets, "--set=iterations=1"]) == 0
    first = json.loads((out / "search.json").read_text())
    assert first["iteration"] == 1
    assert cli([*args, *sets, "--set=iterations=2"]) == 0
    second = json.loads((out / "search.json").read_text())
    assert second["iteration"] == 2 and second["history"][0] == first["history"][0]
    capsys.readouterr()
    assert cli([*args, *sets, "--set=iterations=3", "--set=question_cost=1.0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "search.json" in err and "another config" in err


def test_the_shipped_config_is_the_default_search():
    from pathlib import Path

    from agents.config import load_config

    shipped = Path(__file__).resolve().parents[3] / "agents" / "configs" / "asker-search-tiny.yaml"
    assert load_config(AskerSearchConfig, shipped) == AskerSearchConfig()


def test_threshold_for_rate_interpolates_the_falling_curve():
    from agents.asking.search import threshold_for_rate

    t, q = [0.0, 1.0, 2.0, 3.0], [8.0, 6.0, 2.0, 0.0]
    assert threshold_for_rate(t, q, 4.0) == pytest.approx(1.5)
    assert threshold_for_rate(t, q, 6.0) == pytest.approx(1.0)
    assert threshold_for_rate(t, q, 9.0) == 0.0 and threshold_for_rate(t, q, -1.0) == 3.0  # the grid's ends
    # a noisy rise is flattened: a higher threshold never asks more
    assert threshold_for_rate([0.0, 1.0, 2.0], [5.0, 5.5, 1.0], 3.0) == pytest.approx(1.5)


def test_the_saved_threshold_is_calibrated_to_the_target_rate(tmp_path, nav_dir, games, data_dir):
    from agents.asking.policies import LearnedAsk
    from agents.asking.search import threshold_for_rate

    out = tmp_path / "calibrated"
    summary = search(_cfg(nav_dir, target_questions=1.0, calibration_games=3), data_dir, out, quiet=True)
    _, info = load_asker(out)
    cal, grid = info["calibration"], info["calibration"]["grid"]
    assert cal["threshold"] == pytest.approx(info["score_threshold"], abs=1e-4)
    assert summary["searched_threshold"] == pytest.approx(info["searched_threshold"], abs=1e-4)
    qs = [p["questions"] for p in grid]
    assert qs[0] > 1.0 > qs[-1]  # the grid brackets the target here
    assert cal["threshold"] == pytest.approx(
        threshold_for_rate([p["threshold"] for p in grid], qs, 1.0), abs=1e-4
    )
    # learned:DIR (its default threshold) replays the calibration episodes between the grid points
    # around the calibrated threshold
    rng = np.random.default_rng([0, 5101])
    ids = rng.choice(len(games), size=3, replace=False)
    episodes = [(int(g), int(s)) for g, s in zip(ids, rng.integers(1 << 30, size=3))]
    _, q = _play(nav_dir, games, LearnedAsk(str(out)), episodes)
    lo = max(p["threshold"] for p in grid if p["threshold"] <= cal["threshold"])
    hi = min(p["threshold"] for p in grid if p["threshold"] >= cal["threshold"])
    q_lo = next(p["questions"] for p in grid if p["threshold"] == lo)
    q_hi = next(p["questions"] for p in grid if p["threshold"] == hi)
    assert q_hi - 1e-3 <= q.mean() <= q_lo + 1e-3  # the grid is rounded to 3 decimals


def test_guide_blind_searches_in_games_with_the_blind_guide(nav_dir, games):
    from agents.asking.labels import asking_runner
    from agents.asking.policies import EveryK

    nav = VisitronNavigatorPolicy(str(nav_dir))
    episodes = [(g, 40 + g) for g in range(len(games))]
    ids, seeds = [g for g, _ in episodes], [s for _, s in episodes]
    sighted = asking_runner(nav, EveryK(2), games, None, 10, 20, 4).run(episodes)
    blind = asking_runner(nav, EveryK(2), games, None, 10, 20, 4, guide_blind=True).run(episodes)
    assert all("le" not in r.metrics for r in sighted)
    assert all(r.metrics["le"] >= 0 for r in blind if r.metrics["questions"])  # the guide localized
    questions = [u.text for r in blind for u in r.transcript if u.speaker == "questioner"]
    assert questions and all(q.startswith("I'm in") for q in questions)  # it describes where it is
    cfg = _cfg(nav_dir, guide_blind=True)
    gp, q = play_population(nav, games, ids, seeds, np.zeros((1, 7)), np.array([-1.0]), cfg)
    assert q.sum() > 0
