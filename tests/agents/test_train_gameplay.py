"""Joint fine-tuning in game-play (``gameplay train gameplay``): a few A2C updates of a tiny navigator
improve its mean episode reward on a fixed set of episodes; the checkpoint plays as ``visitron:DIR``;
a rerun resumes; the ask head trains in general mode."""

from __future__ import annotations

import argparse
import json
import os

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
torch = pytest.importorskip("torch")
pytest.importorskip("transformers")

from agents.text import load_tokenizer, minilm_path  # noqa: E402
from agents.train_gameplay import HEADS_FILE, GameplayTrainConfig, main, train  # noqa: E402
from agents.visitron import VisitronConfig, build_model  # noqa: E402

pytestmark = pytest.mark.skipif(minilm_path() is None, reason="the MiniLM tokenizer package is not installed")

TINY = dict(
    hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, decoder_hidden=64, action_embed=16
)
GAMES = "procedural:2:7"


@pytest.fixture(scope="module")
def navigator(tmp_path_factory):
    """A randomly initialised tiny navigator checkpoint."""
    tok = load_tokenizer()
    torch.manual_seed(0)
    model = build_model(VisitronConfig(action_space="viewpoint", **TINY), tok)
    return model.save_pretrained(tmp_path_factory.mktemp("nav") / "ckpt", tok)


def _cfg(**kw) -> GameplayTrainConfig:
    base = dict(
        train_games=GAMES,
        eval_games=GAMES,  # the fixed evaluation episodes: did the reward improve on them?
        max_steps=8,
        iters=14,
        batch_size=8,
        lr=3e-3,
        imitation_weight=1.0,
        imitation_final=0.5,
        eval_every=14,
        threads=1,
        question_cost=0.05,
    )
    base.update(kw)
    return GameplayTrainConfig(**base)


def test_a2c_updates_improve_reward_and_checkpoint_plays(navigator, tmp_path):
    out = tmp_path / "run"
    summary = train(_cfg(), navigator, "template", "template", out, progress=False)
    before, after = summary["evals"][0], summary["evals"][-1]
    assert before["split"] == "before" and after["iter"] == 14
    assert after["reward"] > before["reward"] + 0.2, (before, after)
    assert summary["best_gp"] >= after["gp"]
    for d in ("best", "last"):
        assert (out / d / "model.safetensors").is_file() and (out / d / HEADS_FILE).is_file()
    assert (out / "last" / "trainer_state.pt").is_file()
    logs = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert sum(r["split"] == "train" for r in logs) == 14

    # the fine-tuned navigator plays as --navigator visitron:DIR
    from gameplay.env import raw_env
    from gameplay.play import BatchRunner
    from gameplay.policy import make_lineup

    lineup = make_lineup(f"visitron:{out / 'best'}", "template", "template")
    runner = BatchRunner(lambda: raw_env(games=GAMES, mode="regular", max_steps=8), lineup, batch_size=2)
    recs = runner.run([(0, 0), (1, 1)])
    assert len(recs) == 2 and all(r is not None for r in recs)

    # a rerun with more updates resumes from last/ (14 -> 16), logging only the new updates
    summary2 = train(_cfg(iters=16), navigator, "template", "template", out, progress=False)
    assert summary2["iters"] == 16
    logs = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert sum(r["split"] == "train" for r in logs) == 16


def test_ask_head_trains_in_general_mode_via_cli(navigator, tmp_path, capsys):
    args = argparse.Namespace(
        config=None,
        data=None,
        out=str(tmp_path / "ask"),
        navigator=f"visitron:{navigator}",
        guide="random-answer",
        questioner="template",
        overrides=[
            "learn_asking=true",
            "iters=2",
            "batch_size=4",
            "eval_every=2",
            "train_games=procedural:1:7",
        ]
        + ["eval_games=procedural:1:7", "max_steps=6", "threads=1"],
        show_config=False,
    )
    assert main(args) == 0
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert printed["iters"] == 2
    logs = [json.loads(line) for line in (tmp_path / "ask" / "log.jsonl").read_text().splitlines()]
    train_logs = [r for r in logs if r["split"] == "train"]
    assert len(train_logs) == 2 and all("questions" in r for r in train_logs)
    assert main(argparse.Namespace(show_config=True)) == 0
