"""Game-play imitation (DAgger): the per-episode mixes, the recording navigator, the replay that must
match play, and the training command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from agents.dagger import train as dagger
from agents.dagger.batch import piece_batch
from agents.dagger.collect import DaggerNavigator, Replay
from agents.dagger.houses import house_split, train_houses
from agents.dagger.mix import MixedPolicy, mixed, parse_mix
from agents.text import load_tokenizer
from agents.visitron.model import VisitronConfig, build_model
from agents.visitron.policy import VisitronNavigatorPolicy
from gameplay.env import raw_env
from gameplay.play import BatchRunner
from gameplay.policy import make_lineup, resolve
from scenarios.errors import ScenarioError
from scenarios.sets import load_game_set

TINY = dict(hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, decoder_hidden=32)


@pytest.fixture(scope="module")
def tok():
    return load_tokenizer()


@pytest.fixture(scope="module")
def games():
    return load_game_set("procedural:3:5")


def _model(tok, seed: int = 0):
    torch.manual_seed(seed)
    return build_model(VisitronConfig(**TINY, reset_on_dialog=True), tok).eval()


def _lineup(nav, schedule: str = "every:3"):
    return make_lineup(nav, "template", "template", asking=schedule, options={})


def test_parse_mix_reads_weights_and_names_the_bad_item():
    assert parse_mix("template=2; random-answer", "guides") == [("template", 2.0), ("random-answer", 1.0)]
    assert parse_mix("every:4; never=0.5", "schedules") == [("every:4", 1.0), ("never", 0.5)]
    with pytest.raises(ScenarioError, match="'x'"):
        parse_mix("template=x", "guides")
    with pytest.raises(ScenarioError, match="no policy"):
        parse_mix("template=0", "guides")


def test_mixed_policy_draws_per_seed_by_weight_and_routes_slots():
    class Const:
        def __init__(self, v):
            self.v, self.resets = v, []

        def reset(self, seeds, slots=None):
            self.resets.append((list(seeds), slots))

        def act(self, observations, infos=None, slots=None):
            return [self.v] * len(observations)

    a, b = Const("a"), Const("b")
    mix = MixedPolicy([a, b], [3, 1], ["a", "b"], salt="t")
    seeds = list(range(400))
    draws = [mix.draw(s) for s in seeds]
    assert draws == [mix.draw(s) for s in seeds]  # deterministic in the seed
    assert 0.65 < draws.count(0) / len(draws) < 0.85
    mix.reset(seeds[:6], list(range(6)))
    got = mix.act([{}] * 6, None, list(range(6)))
    assert got == ["ab"[draws[s]] for s in range(6)]
    assert all(slots for _, slots in a.resets + b.resets)  # each member reset for its own slots only


def test_mixed_asker_plays_each_episode_with_its_schedule(tok, games):
    asker = mixed("asking", "every:1; never", salt="s")
    nav = resolve("navigator", "follower")
    lineup = _lineup(nav, schedule=asker)
    runner = BatchRunner(lambda: raw_env(games=games, mode="general"), lineup, batch_size=4)
    eps = [(k % len(games), 100 + k) for k in range(8)]
    recs = runner.run(eps)
    for (_, seed), rec in zip(eps, recs):
        asked = rec.metrics["questions"] > 0
        assert asked == (asker.names[asker.draw(seed)] == "every:1")


def test_beta_one_plays_the_oracle_and_labels_its_moves(tok, games):
    nav = DaggerNavigator(VisitronNavigatorPolicy(model=_model(tok), tokenizer=tok), beta=1.0)
    make = lambda: raw_env(games=games, mode="general")  # noqa: E731
    runner = BatchRunner(make, _lineup(nav), batch_size=3)
    oracle = BatchRunner(make, _lineup(resolve("navigator", "oracle")), batch_size=3)
    eps = [(g, 7) for g in range(len(games))]
    recs, ref = runner.run(eps), oracle.run(eps)
    assert [r.trajectory for r in recs] == [r.trajectory for r in ref]
    trajs = nav.take()
    assert len(trajs) == len(eps)
    for tr in trajs:
        assert all(m.action == m.label for m in tr.moves)
        assert tr.moves[-1].label == 0  # STOP in the goal region
        assert len(tr.segments) >= 2  # the answers changed the dialog


def test_beta_zero_argmax_plays_as_the_learner_alone(tok, games):
    model = _model(tok, seed=3)
    learner = VisitronNavigatorPolicy(model=model, tokenizer=tok)
    nav = DaggerNavigator(VisitronNavigatorPolicy(model=model, tokenizer=tok), beta=0.0, sample=False)
    eps = [(g, 11) for g in range(len(games))]
    make = lambda: raw_env(games=games, mode="general", max_steps=8)  # noqa: E731
    a = BatchRunner(make, _lineup(nav), batch_size=3).run(eps)
    b = BatchRunner(make, _lineup(learner), batch_size=3).run(eps)
    assert [r.trajectory for r in a] == [r.trajectory for r in b]


def test_replayed_pieces_give_the_probabilities_play_computed(tok, games):
    """The training batch reproduces play: the same logits at every recorded move."""
    model = _model(tok, seed=5)
    learner = VisitronNavigatorPolicy(model=model, tokenizer=tok)
    seen: list[np.ndarray] = []
    step = learner.decide

    def spy(observations, sl):
        probs, st, out = step(observations, sl)
        seen.extend(probs)
        return probs, st, out

    learner.decide = spy
    nav = DaggerNavigator(learner, beta=0.5, sample=True, seed=1)
    runner = BatchRunner(
        lambda: raw_env(games=games, mode="general", max_steps=10), _lineup(nav), batch_size=1
    )
    runner.run([(0, 3)])
    (tr,) = nav.take()
    assert len(seen) == len(tr.moves) and len(tr.pieces()) >= 2
    pieces = tr.pieces()
    batch, targets = piece_batch(pieces, tok, model.config, 40)
    with torch.no_grad():
        logits = model(batch, targets)["logits"]  # (B, T, A)
    k = 0
    for bi, p in enumerate(pieces):
        for t in range(len(p.moves)):
            lg = logits[bi, t].clone()
            lg[~batch["steps"].mask[bi, t]] = -torch.inf
            probs = torch.softmax(lg, -1).numpy()
            np.testing.assert_allclose(probs, seen[k][: len(probs)], atol=1e-4)
            assert targets[bi, t] == p.moves[t].label
            k += 1


def test_replay_keeps_the_newest_pieces():
    from agents.dagger.collect import Move, Segment, Trajectory

    seg = Segment("t", "", "", np.zeros((36, 4)), 0.0, 0.0)
    mv = lambda s: Move(s, np.zeros((36, 4)), np.zeros((1, 4)), np.zeros(4), np.ones(3), 0, 0)  # noqa: E731
    tr = Trajectory("t", [seg, seg], [mv(0), mv(0), mv(1)])
    assert [len(p.moves) for p in tr.pieces()] == [2, 1]
    r = Replay(3)
    r.extend([tr, tr])
    assert len(r) == 3 and r.moves() == 4


def _small_config(path: Path, rounds: int) -> Path:
    cfg = {
        **TINY,
        "procedural_games": "procedural:4:1",
        "real_houses": False,
        "val_games": "procedural:2:91",
        "rounds": rounds,
        "episodes_per_round": 8,
        "batch_envs": 8,
        "updates_per_round": 6,
        "batch_size": 16,
        "beta_rounds": 1000,  # the oracle drives: a fixed state distribution, so the loss must fall
        "val_every": 3,
        "lr": 0.003,
        "lr_final": 0.5,
    }
    path.write_text("\n".join(f"{k}: {v}" for k, v in cfg.items()) + "\n")
    return path


def test_train_command_lowers_loss_saves_and_resumes(tmp_path, capsys):
    from agents.precision import resolve_bf16
    from gameplay.cli import main

    cfg = _small_config(tmp_path / "c.yaml", rounds=6)
    out = tmp_path / "run"
    assert main(["train", "dagger", "--config", str(cfg), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    use, why = resolve_bf16("auto")  # the default: bf16 only where the CPU computes it natively
    assert f"dagger: {why}" in capsys.readouterr().err
    assert summary["precision"] == ("bf16" if use else "fp32")
    assert summary["follower_val_gp"] > 0 and "minutes_to_90pct_follower" in summary
    first, last = summary["first_losses"], summary["last_losses"]
    assert np.mean(last[-2:]) < np.mean(first[:2])
    rows = [json.loads(x) for x in (out / "log.jsonl").read_text().splitlines()]
    assert [r["round"] for r in rows] == [3, 6] and all(0 < r["rollout_share"] < 1 for r in rows)
    assert 0.003 > rows[0]["lr"] > rows[1]["lr"] >= 0.0015  # decays with the rounds done
    assert (out / "best" / "model.safetensors").is_file() and (out / "last" / "trainer_state.pt").is_file()
    # the checkpoint plays, and decodes as it was trained (reset_on_dialog)
    nav = resolve("navigator", f"visitron:{out}")  # the run folder is the checkpoint
    assert nav.cfg.reset_on_dialog
    # resume: more rounds continue from round 6
    assert main(["train", "dagger", "--config", str(cfg), "--out", str(out), "--set", "rounds=7"]) == 0
    resumed = json.loads((out / "summary.json").read_text())
    assert resumed["rounds"] == 7 and resumed["seconds"] > summary["seconds"]  # time before counts
    # another config on the same --out is refused, with exit status 2
    assert main(["train", "dagger", "--config", str(cfg), "--out", str(out), "--set", "lr=0.1"]) == 2


def test_val_guide_is_the_guide_of_the_validation_games(tmp_path):
    """The same training (same seed) validated with another guide logs other validation figures."""
    from gameplay.cli import main

    cfg = _small_config(tmp_path / "c.yaml", rounds=3)
    logged = {}
    for guide in ("template", "random-answer"):
        out = tmp_path / guide
        assert (
            main(["train", "dagger", "--config", str(cfg), "--out", str(out), "--set", f"val_guide={guide}"])
            == 0
        )
        rows = [json.loads(x) for x in (out / "log.jsonl").read_text().splitlines()]
        logged[guide] = rows[-1]
    assert logged["template"]["loss"] == logged["random-answer"]["loss"]  # the same training
    val = [{k: v for k, v in r.items() if k.startswith("val")} for r in logged.values()]
    assert val[0] and val[0] != val[1]


def test_minutes_to_share_reads_the_first_validation_row_at_the_share():
    from agents.dagger.train import minutes_to_share

    rows = [
        {"val_gp": 5.0, "val_follower_gp": 20.0, "elapsed_s": 60.0},
        {"val_gp": 18.0, "val_follower_gp": 20.0, "elapsed_s": 300.0},
        {"val_gp": 19.0, "val_follower_gp": 20.0, "elapsed_s": 600.0},
    ]
    assert minutes_to_share(rows, 0.9) == 5.0
    assert minutes_to_share(rows, 0.99) is None
    assert minutes_to_share([{"val_gp": 9.0, "elapsed_s": 1.0}], 0.1) is None  # rows of older runs


def test_lr_decays_linearly_with_the_run_progress():
    cfg = dagger.DaggerConfig(lr=1.0, lr_final=0.1)
    assert [round(dagger.lr_at(p, cfg), 6) for p in (0, 0.5, 1, 2)] == [1.0, 0.55, 0.1, 0.1]
    assert dagger.lr_at(0.7, dagger.DaggerConfig(lr=0.3)) == 0.3  # lr_final 1: constant


def test_encoder_learns_at_its_own_rate_after_its_frozen_rounds(tok):
    cfg = dagger.DaggerConfig(encoder_lr=0.1, encoder_freeze_rounds=2)
    assert [dagger.encoder_lr_scale(r, cfg) for r in range(4)] == [0.0, 0.0, 0.1, 0.1]
    model = _model(tok)
    assert len(dagger.param_groups(model, dagger.DaggerConfig())) == 1  # the default: one group
    rest, enc = dagger.param_groups(model, cfg)
    names = {id(p): n for n, p in model.named_parameters()}
    assert {names[id(p)].split(".")[0] for p in enc["params"]} == {"bert", "vis_proj"}
    assert len(rest["params"]) + len(enc["params"]) == len(list(model.parameters()))
    # a step with the encoder's learning rate at 0 moves the heads and leaves the encoder as it was
    opt = torch.optim.AdamW(dagger.param_groups(model, cfg), lr=0.01, weight_decay=0.01)
    for group, scale in zip(opt.param_groups, (1.0, dagger.encoder_lr_scale(0, cfg))):
        group["lr"] = 0.01 * scale
    before = {n: p.detach().clone() for n, p in model.named_parameters()}
    sum(p.sum() for p in model.parameters()).backward()
    opt.step()
    moved = {n.split(".")[0] for n, p in model.named_parameters() if not torch.equal(p, before[n])}
    assert moved and not moved & {"bert", "vis_proj"}


def test_beta_decays_linearly_to_zero():
    cfg = dagger.DaggerConfig(beta_start=1.0, beta_rounds=4)
    assert [dagger.beta_at(r, cfg) for r in range(6)] == [1.0, 0.75, 0.5, 0.25, 0.0, 0.0]


def test_house_split_trains_only_on_train_houses(data_dir):
    split = house_split(data_dir, "ndh/val_seen.json", 0.33, 0.15, 0)
    allowed = set(train_houses(data_dir))
    assert set(split.train) <= allowed and set(split.val) <= allowed and set(split.test) <= allowed
    assert not (set(split.train) & (set(split.val) | set(split.test)))
    assert len(split.test) >= 10 and len(split.train) >= 20
    held = json.loads((data_dir / "splits.json").read_text())
    assert not set(split.train) & (set(held["val_unseen"]) | set(held["test"]))


def test_seed_table_averages_seeds_per_episode_and_pairs_with_the_follower(tmp_path):
    import yaml

    from agents.dagger.evaluate import seed_table
    from gameplay.cli import main

    lineups = [
        {"name": "dagger0@every4", "navigator": "random", "asking": "every:4"},
        {"name": "dagger1@every4", "navigator": "target-only", "asking": "every:4"},
        {"name": "follower@every4", "navigator": "follower", "asking": "every:4"},
    ]
    spec = {"name": "t", "scenarios": ["procedural:2:3"], "seeds": 1, "mode": "general", "lineups": lineups}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(spec))
    out = tmp_path / "t"
    assert main(["tournament", "run", str(tmp_path / "s.yaml"), "--out", str(out), "--no-progress"]) == 0
    rows = {(r["navigator"], r["condition"]): r for r in seed_table(out)}
    d, f = rows[("dagger", "every4")], rows[("follower", "every4")]
    assert d["seeds"] == 2 and f["seeds"] == 1
    assert d["gp"]["mean"] == pytest.approx(
        np.mean(d["per_seed_gp"]), abs=0.01
    )  # per-seed figures are rounded
    diff = d["gp_minus_follower"]
    assert diff["diff_mean"] == pytest.approx(d["gp"]["mean"] - f["gp"]["mean"])


@pytest.mark.parametrize(
    "override, culprit",
    [
        ("bogus_key=1", "bogus_key"),
        ("rounds=x", "rounds"),
        ("guides=template=x", "'x'"),
        ("guides=nosuchguide", "nosuchguide"),
        ("val_guide=nosuchguide", "nosuchguide"),
        ("visited_channel=true", "visited_channel"),
        ("batch_size=0", "batch_size"),
        ("bf16=fast", "bf16"),
        ("stop_weight=0", "stop_weight"),
        ("stop_weight=nan", "stop_weight"),
        ("encoder_lr=-1", "encoder_lr"),
        ("encoder_freeze_rounds=-1", "encoder_freeze_rounds"),
        ("ndh_share=1.5", "ndh_share"),
        ("r2r_share=-0.1", "r2r_share"),
        ("ndh_share=0.2", "ndh_share"),  # (no real houses in this config)
    ],
)
def test_train_command_bad_input_is_one_line_with_status_2(tmp_path, capsys, override, culprit):
    from gameplay.cli import main

    cfg = _small_config(tmp_path / "c.yaml", rounds=1)
    rc = main(["train", "dagger", "--config", str(cfg), "--out", str(tmp_path / "r"), "--set", override])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and culprit in err[0]


def test_init_navigator_of_the_wrong_kind_is_refused(tmp_path, capsys):
    from gameplay.cli import main

    cfg = _small_config(tmp_path / "c.yaml", rounds=1)
    (tmp_path / "empty").mkdir()
    rc = main(
        [
            "train",
            "dagger",
            "--config",
            str(cfg),
            "--out",
            str(tmp_path / "r"),
            "--set",
            f"init_navigator={tmp_path / 'empty'}",
        ]
    )
    assert rc == 2 and "empty" in capsys.readouterr().err


def test_blind_share_plays_that_share_of_the_games_with_the_blind_guide(tmp_path):
    """``blind_share``: the guide must first locate the navigator (the template questioner then says
    where it is: "I'm in room ..."), in about that share of the training games; 0 plays none."""
    import pickle

    from gameplay.cli import main

    cfg = _small_config(tmp_path / "c.yaml", rounds=2)
    seen = {}
    for share in (0.0, 0.5, 1.0):
        out = tmp_path / f"b{share}"
        assert (
            main(
                ["train", "dagger", "--config", str(cfg), "--out", str(out), "--set", f"blind_share={share}"]
            )
            == 0
        )
        pieces = pickle.loads((out / "last" / dagger.REPLAY_FILE).read_bytes())
        asked = [p.segment.dialog for p in pieces if p.segment.dialog]
        seen[share] = np.mean(["Q: I'm in " in d for d in asked])
    assert seen[0.0] == 0.0 and seen[1.0] == 1.0 and 0.0 < seen[0.5] < 1.0
    assert (
        main(
            [
                "train",
                "dagger",
                "--config",
                str(cfg),
                "--out",
                str(tmp_path / "bad"),
                "--set",
                "blind_share=2",
            ]
        )
        == 2
    )


def test_stop_weighted_loss_counts_each_stop_label_that_many_times():
    from gameplay.state import STOP, T_STOP

    torch.manual_seed(0)
    logits = torch.randn(3, 4, 6)
    targets = torch.tensor([[2, 0, -100, 3], [0, 0, 4, -100], [5, 1, 0, 2]])
    one = dagger.stop_weighted_loss(logits, targets, STOP, 1.0)
    plain = torch.nn.functional.cross_entropy(logits.reshape(-1, 6), targets.reshape(-1), ignore_index=-100)
    assert torch.allclose(one, plain)
    # weight 3: the same as repeating every STOP label three times
    keep = targets.reshape(-1) != -100
    y, lg = targets.reshape(-1)[keep], logits.reshape(-1, 6)[keep]
    rep = torch.cat([lg] + [lg[y == STOP]] * 2), torch.cat([y] + [y[y == STOP]] * 2)
    three = dagger.stop_weighted_loss(logits, targets, STOP, 3.0)
    assert torch.allclose(three, torch.nn.functional.cross_entropy(*rep))
    # turn-based actions: STOP is T_STOP, and label 0 (turn left) counts once
    rep = torch.cat([lg] + [lg[y == T_STOP]] * 2), torch.cat([y] + [y[y == T_STOP]] * 2)
    got = dagger.stop_weighted_loss(logits, targets, T_STOP, 3.0)
    assert torch.allclose(got, torch.nn.functional.cross_entropy(*rep)) and not torch.allclose(got, three)
