"""The learned localizer of a blind guide (issue #29): its batch and forward shapes, that untrained it
is the Bayesian filter, that a tiny one learns to localize, checkpoints (round trip, ``learned:DIR``,
bad folders in one line), and the trainer's command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from agents.localizer.features import N_FEATS, collate, house_arrays
from agents.localizer.model import LocalizerCheckpointError, LocalizerConfig, LocalizerModel
from agents.localizer.policy import DaggerLocalizer, LearnedLocalizer
from agents.localizer.train import LocalizerTrainConfig, _load_games, beta_at, lr_at
from agents.scripted.localizer import BlindGuide, FilterLocalizer
from gameplay.aec import raw_env
from gameplay.cli import main as cli
from gameplay.play import BatchRunner
from gameplay.policy import make_lineup, resolve
from scenarios.errors import ScenarioError
from scenarios.sets import load_game_set

TINY = dict(dim=8, hidden=8, gcn_layers=1, tag_buckets=64)


def _collect(spec: str, model: LocalizerModel, seeds: int = 1, beta: float = 1.0) -> tuple[list, dict]:
    """The labelled locate steps of blind games on ``spec`` (every game, ``seeds`` each), the filter
    locating with probability ``beta``, and the texts of their houses."""
    games = load_game_set(spec)
    lineup = make_lineup("follower")
    dagger = DaggerLocalizer(LearnedLocalizer(model=model), FilterLocalizer(), beta=beta)
    lineup["guide"] = BlindGuide(dagger, lineup["guide"])
    runner = BatchRunner(lambda: raw_env(games=games, mode="regular", guide_blind=True), lineup, 8)
    runner.run([(g, s) for s in range(seeds) for g in range(len(games))])
    return dagger.take(), dagger.texts


@pytest.fixture(scope="module")
def steps():
    torch.manual_seed(0)
    return _collect("procedural:2:3", LocalizerModel(LocalizerConfig(**TINY)))


def _accuracy(model: LocalizerModel, steps: list, texts: dict) -> float:
    arrays = {k: house_arrays(t) for k, t in texts.items()}
    with torch.no_grad():
        batch, targets = collate(steps, arrays, model.config.tag_buckets)
        return float((model(batch)["logits"].argmax(-1) == targets).float().mean())


# ----------------------------------------------------------------------------- the model
def test_forward_shapes_and_padding(steps):
    found, texts = steps
    assert found and all(s.label >= 0 for s in found)
    arrays = {k: house_arrays(t) for k, t in texts.items()}
    some = found[:5]
    batch, targets = collate(some, arrays, 64)
    b, v = len(some), max(arrays[s.key].n for s in some)
    assert batch["feats"].shape == (b, v, N_FEATS) and batch["match"].shape == (b, v, 12, 3)
    assert batch["prior_logp"].shape == (b, v) and targets.shape == (b,)
    model = LocalizerModel(LocalizerConfig(**TINY))
    out = model(batch, targets)
    assert out["logits"].shape == (b, v) and out["loss"].ndim == 0 and torch.isfinite(out["loss"])
    for i, s in enumerate(some):  # padding viewpoints never win
        assert (out["logits"][i, arrays[s.key].n :] <= -1e8).all()
    out["loss"].backward()
    assert model.head.weight.grad is not None


def test_untrained_it_is_the_filter(steps):
    """Initialised at the filter's log-likelihood, with its GCN read-out at 0, the model believes what
    the filter does (a prior of 0 is floored, so it may differ where the filter has nowhere to go)."""
    games = load_game_set("procedural:2:3")
    picks = {}
    for name, loc in (("filter", FilterLocalizer()), ("learned", LearnedLocalizer(model=LocalizerModel(LocalizerConfig(**TINY))))):  # fmt: skip
        lineup = make_lineup("follower")
        lineup["guide"] = BlindGuide(loc, lineup["guide"])
        recs = BatchRunner(lambda: raw_env(games=games, mode="regular", guide_blind=True), lineup, 4).run(
            [(g, 0) for g in range(len(games))]
        )
        picks[name] = [b.believed for r in recs for b in r.beliefs]
    same = np.mean([a == b for a, b in zip(picks["filter"], picks["learned"])])
    assert len(picks["filter"]) == len(picks["learned"]) and same >= 0.95


def test_a_tiny_model_learns_to_localize():
    """From an uninformed start (no prior, no fit), a tiny model trained on the steps of two procedural
    houses localizes on a procedural house it never saw."""
    torch.manual_seed(0)
    model = LocalizerModel(LocalizerConfig(**TINY))
    train, train_texts = _collect("procedural:2:1", model, seeds=2)
    held, held_texts = _collect("procedural:1:91", model)
    with torch.no_grad():
        model.alpha.zero_()
        model.w_obj.zero_()
        model.w_room.zero_()
    before = _accuracy(model, held, held_texts)
    arrays = {k: house_arrays(t) for k, t in train_texts.items()}
    opt = torch.optim.AdamW(model.parameters(), lr=0.03)
    rng = np.random.default_rng(0)
    for _ in range(150):
        batch, targets = collate([train[int(i)] for i in rng.integers(len(train), size=16)], arrays, 64)
        loss = model(batch, targets)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    after = _accuracy(model, held, held_texts)
    assert before < 0.3 and after > 0.9, (before, after)


# ----------------------------------------------------------------------------- checkpoints
def test_save_and_load_round_trip(steps, tmp_path):
    found, texts = steps
    torch.manual_seed(1)
    model = LocalizerModel(LocalizerConfig(**TINY))
    with torch.no_grad():
        model.head.weight.normal_()
    model.save_pretrained(tmp_path / "run" / "best", {"round": 3})
    loaded = LocalizerModel.from_pretrained(tmp_path / "run" / "best")
    assert loaded.config == model.config
    batch, _ = collate(found[:4], {k: house_arrays(t) for k, t in texts.items()}, TINY["tag_buckets"])
    with torch.no_grad():
        torch.testing.assert_close(loaded(batch)["logits"], model(batch)["logits"], rtol=0, atol=0)
    policy = resolve("localizer", f"learned:{tmp_path / 'run'}")  # a run folder loads its best/
    assert isinstance(policy, LearnedLocalizer) and policy.model.config == model.config


def test_a_bad_checkpoint_is_a_one_line_error(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    damaged = tmp_path / "damaged"
    LocalizerModel(LocalizerConfig(**TINY)).save_pretrained(damaged)
    (damaged / "model.safetensors").write_bytes(b"not a safetensors file")
    other = tmp_path / "other"
    LocalizerModel(LocalizerConfig(**TINY)).save_pretrained(other)
    meta = json.loads((other / "localizer_config.json").read_text())
    meta["config"]["dim"] = 16  # the weights are of dim 8
    (other / "localizer_config.json").write_text(json.dumps(meta))
    for folder, says in (
        (empty, "not a learned localizer checkpoint"),
        (damaged, "damaged"),
        (other, "do not fit"),
    ):
        argv = ["play", "--games", "procedural:1:3", "--guide-blind", "--localizer", f"learned:{folder}"]
        assert cli(argv) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and says in err and str(folder) in err, err
    with pytest.raises(LocalizerCheckpointError, match="do not fit"):
        LocalizerModel.from_pretrained(other)
    with pytest.raises(ScenarioError, match="give a checkpoint"):
        resolve("localizer", "learned")


# ----------------------------------------------------------------------------- the trainer
def test_schedules_and_checks():
    cfg = LocalizerTrainConfig(rounds=11, beta_rounds=10, beta_start=1.0, beta_end=0.2, lr=1.0, lr_final=0.1)
    assert (
        beta_at(0, cfg) == 1.0
        and beta_at(5, cfg) == pytest.approx(0.6)
        and beta_at(20, cfg) == pytest.approx(0.2)
    )
    assert lr_at(0, cfg) == 1.0 and lr_at(10, cfg) == pytest.approx(0.1)
    with pytest.raises(ScenarioError, match="real_houses"):
        _load_games(LocalizerTrainConfig(procedural_games="", real_houses=True), Path("/nonexistent"))


def test_the_trainer_never_plays_held_out_houses(data_dir):
    from agents.dagger.houses import house_split

    cfg = LocalizerTrainConfig(procedural_games="")
    games = _load_games(cfg, data_dir)
    split = house_split(data_dir, cfg.ndh, cfg.test_fraction, cfg.val_fraction, cfg.split_seed)
    played = {g.scan for gs in games.train for g in gs.games}
    assert played == set(split.train) and not played & (set(split.val) | set(split.test))
    assert {g.scan for g in games.val.games} == set(split.val)


def test_train_command_and_learned_dir_in_play(tmp_path, capsys):
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(
        "procedural_games: procedural:2:1\nreal_houses: false\nval_games: procedural:1:91\nrounds: 2\n"
        "episodes_per_round: 4\nbatch_envs: 4\nupdates_per_round: 2\nbatch_size: 8\nval_every: 1\n"
        "val_ask_every: [4]\ndim: 8\nhidden: 8\ntag_buckets: 64\n"
    )
    out = tmp_path / "run"
    assert cli(["train", "localizer", "--config", str(cfg), "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["rounds"] == 2 and (out / "best" / "model.safetensors").is_file()
    assert [json.loads(line)["round"] for line in (out / "log.jsonl").read_text().splitlines()] == [1, 2]
    argv = [
        "play",
        "--games",
        "procedural:2:5",
        "--mode",
        "regular",
        "--guide-blind",
        "--localizer",
        f"learned:{out}",
    ]
    assert cli(argv) == 0
    played = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert played["dtc"] > 0 and played["le"] is not None
    assert cli(["train", "localizer", "--config", str(cfg), "--out", str(out), "--set", "lr=0.5"]) == 2
    assert "different config" in capsys.readouterr().err


def test_paired_differences_of_a_tournament(tmp_path, capsys):
    from agents.localizer.compare import main as compare

    ckpt = LocalizerModel(LocalizerConfig(**TINY)).save_pretrained(tmp_path / "loc")
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        "scenarios: [procedural:2:3]\nseeds: 2\nmode: regular\nlineups:\n"
        "  - {name: filter, navigator: follower, guide_blind: true, localizer: filter}\n"
        f"  - {{name: learned, navigator: follower, guide_blind: true, localizer: 'learned:{ckpt}'}}\n"
        "  - {name: random, navigator: follower, guide_blind: true, localizer: random}\n"
    )
    out = tmp_path / "t"
    assert cli(["tournament", "run", str(spec), "--out", str(out)]) == 0
    capsys.readouterr()
    assert compare([str(out), "--lineups", "learned,random", "--against", "filter"]) == 0
    got = json.loads(capsys.readouterr().out)
    le = got["metrics"]["le"]
    assert le["games"] == 16 and le["diff"] > 0 and le["ci"][0] <= le["diff"] <= le["ci"][1]
    assert le["group"] == pytest.approx(le["against"] + le["diff"])
    assert {"spl", "ndtw", "osr", "questions"} <= set(got["metrics"])  # path metrics paired too
    ndtw = got["metrics"]["ndtw"]
    assert ndtw["group"] == pytest.approx(ndtw["against"] + ndtw["diff"]) and ndtw["games"] == 16
    # a group against a group: each side averaged per game first
    assert compare([str(out), "--lineups", "random", "--against", "filter,learned"]) == 0
    both = json.loads(capsys.readouterr().out)
    assert both["against"] == ["filter", "learned"]
    gp = both["metrics"]["gp"]
    assert gp["against"] == pytest.approx((got["metrics"]["gp"]["against"] + _mean_gp(out, "learned")) / 2)
    assert compare([str(out), "--lineups", "nobody", "--against", "filter"]) == 2
    assert "nobody" in capsys.readouterr().err


def _mean_gp(out, lineup: str) -> float:
    from gameplay.tournament.store import ResultStore

    with ResultStore.read(out) as store:
        rows = [r for r in store.rows(["lineup", "gp"]) if r["lineup"] == lineup]
    return sum(r["gp"] for r in rows) / len(rows)
