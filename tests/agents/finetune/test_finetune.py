"""Joint fine-tuning in game-play (``gameplay train gameplay``): a few A2C or PPO updates of a tiny
navigator improve its mean episode reward on a fixed set of episodes; the checkpoint plays as
``visitron:DIR``; a rerun resumes; the ask head trains in general mode; bad config values are one-line
errors with exit status 2."""

from __future__ import annotations

import argparse
import json

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("transformers")

from agents.finetune.train import HEADS_FILE, GameplayTrainConfig, main, train  # noqa: E402
from scenarios.errors import ScenarioError  # noqa: E402

GAMES = "procedural:2:7"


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

    lineup = make_lineup(f"visitron:{out}", "template", "template")  # the run folder: its best
    assert lineup["navigator"].checkpoint_dir == out / "best"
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
    # a fine-tuning run's folder is a navigator checkpoint, so it fine-tunes further from there
    again = argparse.Namespace(
        **{**vars(args), "out": str(tmp_path / "again"), "navigator": str(tmp_path / "ask")}
    )
    assert main(again) == 0
    saved = json.loads((tmp_path / "again" / "best" / "config.json").read_text())
    assert saved["gameplay"]["source"] == str(tmp_path / "ask")
    logs = [json.loads(line) for line in (tmp_path / "ask" / "log.jsonl").read_text().splitlines()]
    train_logs = [r for r in logs if r["split"] == "train"]
    assert len(train_logs) == 2 and all("questions" in r for r in train_logs)
    assert main(argparse.Namespace(show_config=True)) == 0


def test_rl_ask_logit_plays_as_an_asking_policy(navigator, tiny_dims, tmp_path, capsys):
    """``--asking rl:RUN[:T]``: the ask logit of a tiny ``learn_asking`` run asks by its threshold, takes a
    budget, and refuses any navigator but the one it was trained with."""
    from safetensors.torch import save_file

    from agents.asking.head import AskerNavigatorMismatch
    from agents.asking.rl import RLAskerError
    from agents.finetune.rollout import GameplayHeads
    from gameplay.cli import main as cli
    from gameplay.env import raw_env
    from gameplay.play import BatchRunner
    from gameplay.policy import make_lineup, resolve

    run = tmp_path / "rl"
    sets = ["learn_asking=true", "iters=2", "batch_size=4", "eval_every=2", "max_steps=6", "threads=1"]
    sets += ["train_games=procedural:1:7", "eval_games=procedural:1:7"]
    assert cli(["train", "finetune", "--navigator", str(navigator), "--out", str(run), "--guide", "template"] + sum((["--set", s] for s in sets), [])) == 0  # fmt: skip
    questions = {}
    for spec in (f"rl:{run}:0.0", f"rl:{run}:1.0", f"rl:{run}:0.0,budget=1"):
        lineup = make_lineup(f"visitron:{run}", asking=spec)
        env = lambda: raw_env(games="procedural:2:7", max_steps=6)  # noqa: E731
        recs = BatchRunner(env, lineup, batch_size=2).run([(0, 0), (1, 1)])
        questions[spec] = [r.metrics["questions"] for r in recs]
    assert min(questions[f"rl:{run}:0.0"]) >= 1 and max(questions[f"rl:{run}:1.0"]) == 0
    assert max(questions[f"rl:{run}:0.0"]) > 1 and max(questions[f"rl:{run}:0.0,budget=1"]) == 1
    capsys.readouterr()
    play = ["play", "--navigator", f"visitron:{run}", "--asking", f"rl:{run}", "--games", "procedural:1:7"]
    assert cli(play + ["--max-steps", "4"]) == 0
    assert "questions" in json.loads(capsys.readouterr().out)
    # another navigator (the one it started from), or a scripted one: refused in one line
    for nav in (f"visitron:{navigator}", "follower"):
        with pytest.raises(AskerNavigatorMismatch, match=f"rl ask logit {run}") as err:
            make_lineup(nav, asking=f"rl:{run}")
        assert "\n" not in str(err.value) and str(run) in str(err.value)
    assert cli(["play", "--navigator", f"visitron:{navigator}", "--asking", f"rl:{run}"]) == 2
    # no heads file, or an untrained (initial) ask logit: refused
    with pytest.raises(RLAskerError, match="no gameplay_heads"):
        resolve("asking", f"rl:{navigator}")
    save_file(GameplayHeads(tiny_dims["decoder_hidden"]).state_dict(), str(tmp_path / "heads.safetensors"))
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    for f in navigator.iterdir():
        (fresh / f.name).symlink_to(f)
    (fresh / HEADS_FILE).symlink_to(tmp_path / "heads.safetensors")
    with pytest.raises(RLAskerError, match="untrained"):
        resolve("asking", f"rl:{fresh}")


def test_rl_ask_logit_with_clock_and_uncertainty_asks_in_play_as_in_training(navigator, tmp_path):
    """``ask_timing`` / ``ask_uncertainty``: the logit on h~ plus the dialog clock and the move entropy is
    saved with its inputs, and ``rl:RUN`` played in the env asks at the same steps as the trainer's own
    greedy evaluation (its clock and entropy are computed the same way in both); a resumed run or one
    started from a run with another ask logit keeps a logit of the right width."""
    from safetensors.torch import save_file

    from agents.finetune.rollout import play_batch
    from agents.finetune.train import _make_games, load_heads, make_partners, read_heads
    from agents.text import load_tokenizer
    from agents.visitron.model import VisitronNavigator
    from gameplay.env import raw_env
    from gameplay.play import BatchRunner
    from gameplay.policy import make_lineup

    with pytest.raises(ScenarioError, match="ask_timing .*learn_asking"):
        train(_cfg(ask_timing=True), navigator, "template", "template", tmp_path / "bad", progress=False)
    out = tmp_path / "clock"
    cfg = _cfg(iters=1, learn_asking=True, ask_timing=True, ask_uncertainty=True, max_steps=10)
    train(cfg, navigator, "template", "template", out, progress=False)
    f = out / "best" / HEADS_FILE
    state, inputs = read_heads(f)
    assert inputs == (True, True)
    d = VisitronNavigator.from_pretrained(out / "best").config.decoder_hidden
    assert state["ask.weight"].shape == (1, d + 5)
    # an ask logit that fires once an answer is 3 steps old, or when the moves are uncertain
    w = torch.zeros(1, d + 5)
    w[0, d], w[0, d + 3] = 10.0, 1.0  # steps since the last exchange / 10, entropy / 2
    state["ask.weight"], state["ask.bias"] = w, torch.tensor([-3.2])
    save_file(state, str(f), metadata={"ask_timing": "true", "ask_uncertainty": "true"})

    model = VisitronNavigator.from_pretrained(out / "best")
    tok = load_tokenizer(str(out / "best"))
    heads = load_heads(out / "best", d, True, True)
    torch.testing.assert_close(heads.ask.weight, w)
    games = _make_games("procedural:2:7", None, _cfg(learn_asking=True, max_steps=10))
    episodes = [(0, 0), (1, 1), (2, 2)]
    slots = play_batch(model, tok, heads, make_partners("template", "template"), *games, episodes, None, True)
    trained = [(s.env.turns, list(s.env.record().trajectory)) for s in slots]
    lineup = make_lineup(f"visitron:{out / 'best'}", asking=f"rl:{out / 'best'}")
    env = lambda: raw_env(games="procedural:2:7", max_steps=10, mode="general")  # noqa: E731
    recs = BatchRunner(env, lineup, batch_size=3).run(episodes)
    played = [(int(r.metrics["questions"]), list(r.trajectory)) for r in recs]
    assert played == trained and 0 < sum(q for q, _ in played) < sum(len(t) for _, t in played)
    # started from that run without the extra inputs: the value head is taken, the ask logit is fresh
    plain = load_heads(out / "best", d)
    assert plain.ask.weight.shape == (1, d) and not plain.ask.weight.any()
    torch.testing.assert_close(plain.value.weight, heads.value.weight)


def test_ppo_updates_improve_reward_and_resume(navigator, tmp_path):
    """PPO with the issue-17 reward (a no-stop penalty): a few updates raise the held-out reward; a
    rerun with more updates resumes from last/ and logs only the new ones."""
    out = tmp_path / "ppo"
    kw = dict(algorithm="ppo", ppo_epochs=2, ppo_minibatches=2, no_stop_penalty=0.5, success_reward=3.0)
    summary = train(_cfg(**kw), navigator, "template", "template", out, progress=False)
    before, after = summary["evals"][0], summary["evals"][-1]
    assert before["split"] == "before" and after["iter"] == 14
    assert after["reward"] > before["reward"] + 0.2, (before, after)
    logs = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    train_logs = [r for r in logs if r["split"] == "train"]
    assert len(train_logs) == 14 and all({"clip_frac", "approx_kl", "stopped"} <= set(r) for r in train_logs)
    saved = json.loads((out / "best" / "config.json").read_text())
    assert saved["gameplay"]["algorithm"] == "ppo"
    summary2 = train(_cfg(iters=15, **kw), navigator, "template", "template", out, progress=False)
    assert summary2["iters"] == 15
    logs = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert sum(r["split"] == "train" for r in logs) == 15


@pytest.mark.parametrize(
    "setting, words",
    [
        ("algorithm=foo", "algorithm must be one of a2c, ppo, not 'foo'"),
        ("ppo_clip=0", "ppo_clip must be in (0, 1)"),
        ("gae_lambda=1.5", "gae_lambda must be in [0, 1]"),
        ("ppo_epochs=0", "ppo_epochs must be >= 1"),
        ("no_stop_penalty=-1", "no_stop_penalty must be >= 0"),
        ("train_guide=true", "train_guide: the guide 'template' cannot learn"),
        ("train_questioner=true", "train_questioner: the questioner 'template' cannot learn"),
        ("ask_entropy_coef=0.2", "ask_entropy_coef needs algorithm: ppo, not 'a2c'"),
    ],
)
def test_bad_config_values_are_one_line_errors(tmp_path, capsys, setting, words):
    from gameplay.cli import main as cli

    out = tmp_path / "bad"
    argv = [
        "train",
        "finetune",
        "--navigator",
        str(tmp_path / "nav"),
        "--out",
        str(out),
        "--guide",
        "template",
    ]
    argv += ["--set", setting]
    assert cli(argv) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err, err
    assert not out.exists()  # refused before any work


def test_shipped_configs_load_and_pass_the_checks():
    from pathlib import Path

    from agents.config import load_config
    from agents.finetune.train import _check

    configs = Path(__file__).resolve().parents[3] / "agents" / "configs"
    names = {"guide": "template", "questioner": "template"}
    tiny = load_config(GameplayTrainConfig, configs / "finetune-tiny.yaml")
    ppo = load_config(GameplayTrainConfig, configs / "finetune-ppo-tiny.yaml")
    ask = load_config(GameplayTrainConfig, configs / "finetune-ask-tiny.yaml")
    for cfg in (tiny, ppo, ask):
        _check(cfg, names)
    # the asking recipe is the PPO recipe with the RL ask logit (clock and entropy inputs), template guide
    assert (ask.learn_asking, ask.ask_timing, ask.ask_uncertainty, ask.guide) == (
        True,
        True,
        True,
        "template",
    )
    same = {k: v for k, v in vars(ppo).items() if k not in ("mode", "learn_asking", "ask_timing", "ask_uncertainty",
            "question_cost", "heads_lr", "time_limit_min", "guide")}  # fmt: skip
    assert same == {k: v for k, v in vars(ask).items() if k in same}
    # finetune-tiny.yaml (the published A2C runs) keeps the env's own reward
    assert (tiny.algorithm, tiny.no_stop_penalty, tiny.success_reward) == ("a2c", 0.0, 3.0)
    assert (ppo.algorithm, ppo.no_stop_penalty) == ("ppo", 1.0)


def test_the_default_guide_is_the_seq2seq_guide_and_says_how_to_train_it(
    navigator, tmp_path, capsys, monkeypatch
):
    from agents.finetune.train import GameplayTrainConfig
    from gameplay.cli import main as cli

    assert GameplayTrainConfig().guide == "seq2seq:runs/guide-tiny"
    monkeypatch.chdir(tmp_path)  # no runs/guide-tiny here
    assert cli(["train", "finetune", "--navigator", str(navigator), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "seq2seq:runs/guide-tiny" in err and "guide-tiny.yaml" in err
    assert not (tmp_path / "o").exists()  # refused before any work


def test_fresh_heads_are_drawn_from_the_run_seed(navigator):
    from agents.finetune.train import GameplayTrainConfig, _trainable

    def value_weights(seed: int):
        torch.manual_seed(1234 + seed)  # torch's global state differs between the calls
        return _trainable(GameplayTrainConfig(seed=seed % 2), navigator)[2].value.weight.detach().clone()

    assert torch.equal(value_weights(0), value_weights(2)) and not torch.equal(
        value_weights(0), value_weights(1)
    )


def test_guide_blind_plays_every_game_with_the_blind_guide(navigator, tmp_path):
    """``guide_blind``: the training and evaluation games are blind (the guide locates the navigator
    first: beliefs in the records; the template questioner says where it is); with train_guide it is
    refused in one line."""
    from agents.finetune.rollout import play_batch
    from agents.finetune.train import _make_games, blind_partners, make_partners
    from agents.text import load_tokenizer
    from agents.visitron.model import VisitronNavigator

    cfg = _cfg(guide_blind=True, max_steps=10)
    games = _make_games("procedural:2:7", None, cfg)
    assert games[2].guide_blind
    model, tok = VisitronNavigator.from_pretrained(navigator), load_tokenizer(str(navigator))
    partners = blind_partners(cfg, make_partners("template", "template"))
    slots = play_batch(model, tok, None, partners, *games, [(0, 0), (1, 1)], None)
    recs = [s.env.record() for s in slots]
    assert all(r.metrics["dtc"] >= 1 and "le" in r.metrics for r in recs)
    assert any("I'm in " in u.text for r in recs for u in r.transcript if u.speaker == "questioner")
    out = tmp_path / "blind"
    train(
        _cfg(guide_blind=True, iters=1, max_steps=10), navigator, "template", "template", out, progress=False
    )
    assert (out / "best").is_dir()
    with pytest.raises(ScenarioError, match="guide_blind: a co-trained guide cannot play blind"):
        train(
            _cfg(guide_blind=True, train_guide=True),
            navigator,
            "seq2seq:x",
            "template",
            tmp_path / "b2",
            progress=False,
        )
