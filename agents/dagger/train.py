"""``gameplay train dagger --config FILE [--data DIR] --out DIR``: the VISITRON navigator learns inside
game-play by imitation with dataset aggregation (DAgger, Ross et al. 2011).

Each round:

1. **collect** -- ``episodes_per_round`` games are played through :class:`gameplay.play.BatchRunner`
   (``batch_envs`` in lockstep) with partners and an asking schedule drawn per episode from the mixes
   of the config (guides, questioners, schedules); the navigator is :class:`DaggerNavigator`: the
   oracle's move with probability ``beta``, else the learner's, and every visited state is labelled
   with the oracle's action;
2. **aggregate** -- the labelled games join the replay (the newest ``replay_episodes`` are kept);
3. **train** -- ``updates_per_round`` optimizer steps on games drawn from the replay, each replayed
   through the decoder as play runs it (:func:`agents.dagger.batch.imitation_loss`);
4. **validate** -- every ``val_every`` rounds, game-play GP of the argmax navigator on the validation
   houses (regular mode, a question every 4 moves, template partners); the best goes to ``OUT/best``.

``beta`` decays linearly from ``beta_start`` to 0 over ``beta_rounds``. Games come from procedural
houses and from the CVDN games of the ``train`` houses of ``splits.json`` (:mod:`agents.dagger.houses`);
validation and test houses are never played in training. ``OUT/last`` holds the model, the trainer
state (optimizer, random state) and the replay (``replay.pkl``): a rerun with the same ``--out``
resumes there, and a run killed and resumed ends with the weights of an uninterrupted one (unless
``time_limit_min`` is set: the learning rate then follows the minutes spent as well). The log
(``OUT/log.jsonl``) has the share of wall time spent collecting; the rows a killed run wrote after its
last checkpoint are dropped when it resumes (and logged again).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pickle
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.checkpoints import append_line, trim_jsonl, write_file, writing_folder
from agents.config import claim_out, config_to_dict, describe_config, load_config, open_run
from agents.dagger.batch import piece_batch
from agents.dagger.collect import DaggerNavigator, Replay
from agents.dagger.houses import HouseSplit, cvdn_spec, house_split
from agents.dagger.mix import mixed
from agents.precision import RateWatch, autocast, log_precision, parse_bf16
from agents.rng import rng_state, set_rng_state
from agents.scripted.common import stop_action
from agents.visitron.model import VisitronConfig, VisitronNavigator, build_model
from agents.visitron.train import _save
from scenarios.errors import ScenarioError

__all__ = ["DaggerConfig", "train", "main", "beta_at", "play_gp", "Games"]


@dataclass
class DaggerConfig(VisitronConfig):
    """Game-play imitation of the navigator (the model fields are :class:`VisitronConfig`'s)."""

    procedural_games: str = "procedural:200:1"
    "game-set spec of the procedural training games ('' = none)"
    real_houses: bool = True
    "also play the CVDN games of the train-split houses (needs --data)"
    real_share: float = 0.5
    "share of each round's games drawn from the real houses (when both kinds are there)"
    val_games: str = "procedural:12:91"
    "validation games when there is no data directory (with data: the CVDN games of the validation houses)"
    ndh: str = "ndh/val_seen.json"
    "NDH file whose house split (as gameplay train navigator's) fixes the validation and test houses"
    test_fraction: float = 0.33
    "as gameplay train navigator: fraction of NDH houses held out for the test"
    val_fraction: float = 0.15
    "as gameplay train navigator: fraction of the remaining houses for validation"
    split_seed: int = 0
    "as gameplay train navigator: seed of the house split"
    guides: str = "template=0.9; random-answer=0.1"
    "guide mix, ';'-separated NAME=WEIGHT (template, random-answer, seq2seq:DIR)"
    questioners: str = "template"
    "questioner mix, as guides"
    val_guide: str = "template"
    "the guide of the validation games that choose the best checkpoint (seq2seq:DIR when the run \
adapts the navigator to that guide)"
    schedules: str = "every:1; every:2; every:3; every:4=2; every:5; every:6; every:7; every:8; random:0.15; random:0.3; never=1.5"
    "asking-schedule mix (general game-play; every:K asks as regular mode does)"
    stop_weight: float = 1.0
    "weight of the STOP labels in the imitation loss, against 1 for every other label (STOP is one label a game among many moves, and the navigator stops short or too late; issue #30)"
    ndh_share: float = 0.0
    "share of each round's games that are NDH instances of the training houses, played to the planner \
path's end and stopped there (fixed dialog, no questions; agents/dagger/routes.py; issue #30)"
    r2r_share: float = 0.0
    "share of each round's games that are R2R train instructions of the training houses, followed to \
the path's end and stopped there (as ndh_share)"
    blind_share: float = 0.0
    "share of each round's training games played with the blind guide (guide_blind: the `filter` localizer finds the navigator from the questioner's description first; docs/localization.md)"
    lookahead: int = 5
    "steps of the shortest path the guide describes"
    game_max_steps: int = 40
    "navigation actions per game before truncation"
    init_navigator: str = ""
    "start from this navigator checkpoint (a training run's folder, or its best/ or last/); empty = from scratch"
    rounds: int = 60
    "DAgger rounds (collect, aggregate, train)"
    episodes_per_round: int = 64
    "games played per round"
    batch_envs: int = 32
    "games in lockstep while collecting (B)"
    updates_per_round: int = 12
    "optimizer steps per round"
    batch_size: int = 24
    "dialog states (with their moves) per optimizer step"
    beta_start: float = 1.0
    "probability of the oracle's move in the first round"
    beta_rounds: int = 20
    "rounds over which beta decays linearly to 0"
    learner_sample: bool = True
    "the learner's moves are sampled from its distribution (else argmax) while collecting"
    replay_pieces: int = 40000
    "dialog states (with their moves) kept in the replay, the newest"
    train_max_steps: int = 40
    "moves of a dialog state replayed per training example"
    lr: float = 5e-4
    "AdamW learning rate"
    lr_final: float = 1.0
    "learning rate at the end of the run, as a fraction of lr: it decays linearly with the run's progress \
(the larger of rounds done / rounds and minutes spent / time_limit_min); 1 = constant"
    encoder_lr: float = 1.0
    "learning rate of the encoder (the BERT and the visual projection: what `gameplay train pretrain` \
learns) as a fraction of lr, so that fine-tuning does not erase pre-training (issue #30)"
    encoder_freeze_rounds: int = 0
    "first rounds in which the encoder does not learn at all (its learning rate 0; the heads and the \
decoder learn to read it first)"
    weight_decay: float = 0.01
    "AdamW weight decay"
    grad_clip: float = 5.0
    "gradient-norm clip"
    val_every: int = 10
    "rounds between validations (and checkpoints)"
    val_seeds: int = 1
    "episodes per validation game"
    seed: int = 0
    "seed of the model init, the games drawn and the moves"
    threads: int = 1
    "torch CPU threads"
    bf16: str = "auto"
    "bf16 autocast of the training steps: auto (only where the CPU computes bf16 natively), true or false"
    tuned_round_s: float = 0.0
    "seconds a round took where this config was tuned: a time-limited run warns when its rounds take \
over twice that (0 = no check)"
    time_limit_min: float = 0.0
    "stop (validate, save) after this many minutes (0 = no limit)"


#: Fields a resumed run may change (how long and how it runs).
_RESUMABLE = {"rounds", "time_limit_min", "val_every", "threads", "bf16", "tuned_round_s"}
#: The replay in ``OUT/last`` (its pickled pieces; the arrays they share are stored once).
REPLAY_FILE = "replay.pkl"


def lr_at(progress: float, cfg: DaggerConfig) -> float:
    """The learning rate at ``progress`` in [0, 1] of the run: linear from ``lr`` to ``lr * lr_final``."""
    return cfg.lr * (1.0 - min(1.0, max(0.0, progress)) * (1.0 - cfg.lr_final))


def encoder_lr_scale(rnd: int, cfg: DaggerConfig) -> float:
    """The encoder's learning rate in round ``rnd`` as a fraction of the others': 0 while frozen, then
    ``encoder_lr``."""
    return 0.0 if rnd < cfg.encoder_freeze_rounds else cfg.encoder_lr


def param_groups(model: VisitronNavigator, cfg: DaggerConfig) -> list[dict[str, Any]]:
    """AdamW's parameter groups: everything else first, then (when ``encoder_lr`` or
    ``encoder_freeze_rounds`` set it apart) the encoder, ``bert`` and ``vis_proj``."""
    if cfg.encoder_lr == 1.0 and cfg.encoder_freeze_rounds == 0:
        return [{"params": list(model.parameters())}]
    enc = {id(p) for m in (model.bert, model.vis_proj) for p in m.parameters()}
    return [
        {"params": [p for p in model.parameters() if id(p) not in enc]},
        {"params": [p for p in model.parameters() if id(p) in enc]},
    ]


def beta_at(rnd: int, cfg: DaggerConfig) -> float:
    """The oracle's share of moves in round ``rnd``: linear from ``beta_start`` to 0 over ``beta_rounds``."""
    if cfg.beta_rounds <= 0:
        return 0.0
    return float(cfg.beta_start * max(0.0, 1.0 - rnd / cfg.beta_rounds))


# ----------------------------------------------------------------------------- games
@dataclass
class Games:
    """The training game sets (procedural and real, each with its env rules) and the validation set."""

    train: list[Any]  # GameSets, one per kind
    shares: list[float]
    val: Any
    split: HouseSplit | None
    routes: dict[int, Any] = dataclasses.field(default_factory=dict)  # kind -> RouteGames (routes.py)


def _load_games(cfg: DaggerConfig, data_dir: Path | None) -> Games:
    from scenarios.sets import load_game_set

    sets, shares, split = [], [], None
    if cfg.procedural_games:
        sets.append(load_game_set(cfg.procedural_games))
        shares.append(1.0 - cfg.real_share if cfg.real_houses and data_dir else 1.0)
    if cfg.real_houses and data_dir is not None:
        split = house_split(data_dir, cfg.ndh, cfg.test_fraction, cfg.val_fraction, cfg.split_seed)
        sets.append(load_game_set(cvdn_spec(split.train), data_dir))
        shares.append(cfg.real_share if cfg.procedural_games else 1.0)
        val = load_game_set(cvdn_spec(split.val), data_dir) if split.val else None
    else:
        val = None
    if not sets:
        raise ScenarioError("config: no training games (procedural_games is empty and real_houses is off)")
    if val is None:
        val = load_game_set(cfg.val_games)
    from agents.dagger.routes import add_routes

    routes, shares = add_routes(cfg, data_dir, split, sets, shares)
    if split is not None:
        held = set(split.val) | set(split.test)
        assert not held & {g.scan for s in sets for g in s.games}, "a held-out house leaked into training"
    return Games(sets, shares, val, split, routes)


def _runner(games: Any, policies: dict[str, Any], batch: int, **rules: Any) -> Any:
    """A BatchRunner of ``batch`` bare envs over ``games``, sharing one feature store."""
    from gameplay.env import raw_env
    from gameplay.play import BatchRunner
    from scenarios.features import SemanticFeatures

    features = SemanticFeatures(games.scenes)
    return BatchRunner(lambda: raw_env(games=games, features=features, **rules), policies, batch)


def play_gp(runner: Any, n_games: int, seeds: int) -> dict[str, float]:
    """Mean game-play metrics of every game of the runner's set, ``seeds`` episodes each."""
    recs = runner.run([(g, s) for s in range(seeds) for g in range(n_games)])
    keys = ("gp", "sr", "spl", "ndtw", "questions", "steps")
    return {k: float(np.mean([r.metrics[k] for r in recs])) for k in keys}


def minutes_to_share(history: list[dict], share: float) -> float | None:
    """Minutes of training until the validation GP first reached ``share`` of the follower's
    (``val_gp >= share * val_follower_gp``, the validation rows of ``log.jsonl``); None if never."""
    for row in history:
        if "val_follower_gp" in row and row["val_gp"] >= share * row["val_follower_gp"]:
            return round(row["elapsed_s"] / 60, 1)
    return None


# ----------------------------------------------------------------------------- steps of a run
def _check(cfg: DaggerConfig) -> None:
    """Refuse settings this trainer cannot honour, naming the field."""
    parse_bf16(cfg.bf16)
    if cfg.visited_channel:
        raise ScenarioError(
            "config: visited_channel is not supported by game-play imitation (its flags span answers)"
        )
    for name in (
        "rounds",
        "episodes_per_round",
        "batch_envs",
        "updates_per_round",
        "batch_size",
        "val_every",
    ):
        if getattr(cfg, name) < 1:
            raise ScenarioError(f"config: {name} must be >= 1, not {getattr(cfg, name)}")
    if not 0.0 <= cfg.real_share <= 1.0 or not 0.0 <= cfg.beta_start <= 1.0:
        raise ScenarioError("config: real_share and beta_start must be in [0, 1]")
    if not (0.0 <= cfg.ndh_share and 0.0 <= cfg.r2r_share and cfg.ndh_share + cfg.r2r_share < 1.0):
        raise ScenarioError(
            f"config: ndh_share and r2r_share must be >= 0 with a sum below 1, not {cfg.ndh_share} and {cfg.r2r_share}"
        )
    if not 0.0 <= cfg.blind_share <= 1.0:
        raise ScenarioError(f"config: blind_share must be in [0, 1], not {cfg.blind_share}")
    if not (0.0 <= cfg.encoder_lr and math.isfinite(cfg.encoder_lr)) or cfg.encoder_freeze_rounds < 0:
        raise ScenarioError(
            f"config: encoder_lr must be >= 0 and encoder_freeze_rounds >= 0, not {cfg.encoder_lr} and "
            f"{cfg.encoder_freeze_rounds}"
        )
    if not (cfg.stop_weight > 0 and math.isfinite(cfg.stop_weight)):
        raise ScenarioError(f"config: stop_weight must be a positive number, not {cfg.stop_weight}")


def _build_model(cfg: DaggerConfig, out: Path, resume: bool) -> tuple[VisitronNavigator, Any, dict]:
    """(model, tokenizer, trainer state): resumed from ``OUT/last``, started from ``init_navigator``,
    or built from the config."""
    from agents.checkpoints import resolve_checkpoint
    from agents.text import load_tokenizer

    torch.manual_seed(cfg.seed)
    trainer: dict[str, Any] = {"round": 0, "best_gp": -math.inf, "history": [], "losses": []}
    if resume:
        trainer = torch.load(out / "last" / "trainer_state.pt", weights_only=False)
        src = out / "last"
    elif cfg.init_navigator:
        src = resolve_checkpoint(cfg.init_navigator, "navigator")
    else:
        fields = {f.name for f in dataclasses.fields(VisitronConfig)}
        mcfg = VisitronConfig(**{k: v for k, v in config_to_dict(cfg).items() if k in fields})
        mcfg = dataclasses.replace(mcfg, reset_on_dialog=True)
        tok = load_tokenizer()
        return build_model(mcfg, tok), tok, trainer
    model = VisitronNavigator.from_pretrained(src)
    model.config = dataclasses.replace(model.config, dropout=cfg.dropout, reset_on_dialog=True)
    return model, load_tokenizer(str(src)), trainer


def _policies(
    cfg: DaggerConfig, model: VisitronNavigator, tok: Any
) -> tuple[DaggerNavigator, dict[str, Any]]:
    """The collecting lineup: the DAgger navigator behind a mixed asking schedule, mixed partners."""
    from agents.asking.policies import AskingNavigator
    from agents.visitron.policy import VisitronNavigatorPolicy

    learner = VisitronNavigatorPolicy(model=model, tokenizer=tok)
    dagger = DaggerNavigator(learner, beta=cfg.beta_start, sample=cfg.learner_sample, seed=cfg.seed)
    asker = mixed("asking", cfg.schedules, salt=f"schedules{cfg.seed}")
    return dagger, {
        "navigator": AskingNavigator(dagger, asker, action_space=model.config.action_space),
        "questioner": mixed("questioner", cfg.questioners, salt=f"questioners{cfg.seed}"),
        "guide": mixed("guide", cfg.guides, salt=f"guides{cfg.seed}"),
    }


def _val_runner(cfg: DaggerConfig, games: Games, navigator: Any) -> Any:
    """A runner of the validation games with ``navigator`` (regular mode, a question every 4 moves,
    template questioner, the ``val_guide`` guide)."""
    from gameplay.policy import resolve

    lineup = {
        "navigator": navigator,
        "questioner": resolve("questioner", "template"),
        "guide": resolve("guide", cfg.val_guide),
    }
    rules = {"mode": "regular", "ask_every": 4, "lookahead": cfg.lookahead, "max_steps": cfg.game_max_steps}
    return _runner(games.val, lineup, min(cfg.batch_envs, len(games.val) * cfg.val_seeds), **rules)


def follower_val_gp(cfg: DaggerConfig, games: Games) -> float:
    """The scripted follower's GP on the validation games, as :func:`_validator` plays them: the
    reference the run's ``minutes_to_90pct_follower`` is measured against."""
    from gameplay.policy import resolve

    runner = _val_runner(cfg, games, resolve("navigator", "follower"))
    return play_gp(runner, len(games.val), cfg.val_seeds)["gp"]


def _validator(cfg: DaggerConfig, games: Games, model: VisitronNavigator, tok: Any):
    """A function of no arguments: the argmax navigator's metrics on the validation games."""
    from agents.visitron.policy import VisitronNavigatorPolicy

    runner = _val_runner(cfg, games, VisitronNavigatorPolicy(model=model, tokenizer=tok))

    def validate() -> dict[str, float]:
        model.eval()
        metrics = play_gp(runner, len(games.val), cfg.val_seeds)
        model.train()
        return metrics

    return validate


def _collect(
    runners: list[tuple[Any, Any]], games: Games, dagger: DaggerNavigator, cfg: DaggerConfig, rnd: int
) -> list:
    """Play one round of games (split over the kinds of house by share, and ``blind_share`` of each
    kind's games with the blind guide: ``runners`` holds a (sighted, blind) pair per kind, the blind
    one None when ``blind_share`` is 0); the labelled trajectories."""
    rng = np.random.default_rng([cfg.seed, rnd, 17])
    p = np.asarray(games.shares, dtype=np.float64)
    kinds = rng.choice(len(games.train), size=cfg.episodes_per_round, p=p / p.sum())
    dagger.beta = beta_at(rnd, cfg)
    trajs = []
    blind = np.random.default_rng([cfg.seed, rnd, 23])  # its own stream: blind_share 0 draws as before
    for k, gs in enumerate(games.train):
        n = int((kinds == k).sum())
        if n == 0:
            continue
        picks = rng.integers(len(gs.games), size=n)
        seeds = rng.integers(2**31 - 1, size=n)
        episodes = [(int(g), int(s)) for g, s in zip(picks, seeds)]
        is_blind = blind.random(n) < cfg.blind_share if cfg.blind_share > 0 else np.zeros(n, dtype=bool)
        is_blind &= runners[k][1] is not None  # (described routes have no blind runner)
        for runner, part in zip(runners[k], (~is_blind, is_blind)):
            if part.any():
                runner.run([e for e, b in zip(episodes, part) if b])
                trajs += dagger.take()
    return trajs


def stop_weighted_loss(logits: torch.Tensor, targets: torch.Tensor, stop: int, weight: float) -> torch.Tensor:
    """Cross-entropy of ``logits`` (B, T, A) against ``targets`` (B, T; -100 ignored), each label
    ``stop`` (the STOP action) counting ``weight`` and every other label 1: the weighted mean."""
    flat, y = logits.reshape(-1, logits.shape[-1]).float(), targets.reshape(-1)
    keep = y != -100
    if not bool(keep.any()):
        return flat.sum() * 0.0
    nll = torch.nn.functional.cross_entropy(flat[keep], y[keep], reduction="none")
    w = torch.where(y[keep] == stop, float(weight), 1.0)
    return (w * nll).sum() / w.sum()


def _update(
    model: VisitronNavigator, opt: Any, replay: Replay, tok: Any, cfg: DaggerConfig, rnd: int, bf16: bool
) -> float:
    """``updates_per_round`` optimizer steps on games drawn from the replay; the mean loss."""
    rng = np.random.default_rng([cfg.seed, rnd, 29])
    model.train()
    losses = []
    for _ in range(cfg.updates_per_round):
        batch, targets = piece_batch(
            replay.sample(rng, cfg.batch_size), tok, model.config, cfg.train_max_steps
        )
        with autocast(bf16):
            if cfg.stop_weight == 1.0:
                loss = model(batch, targets)["loss"]
            else:
                stop = stop_action(model.config.action_space)
                loss = stop_weighted_loss(model(batch)["logits"], targets, stop, cfg.stop_weight)
        opt.zero_grad(set_to_none=True)
        loss.float().backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        opt.step()
        losses.append(float(loss.detach()))
    return float(np.mean(losses))


@dataclass
class _Run:
    """What a run carries between its steps: the model and its optimizer, the trainer state (round,
    best validation GP, history, losses), the replay, and the wall time spent collecting and training."""

    cfg: DaggerConfig
    out: Path
    model: VisitronNavigator
    tok: Any
    opt: Any
    trainer: dict
    replay: Replay
    t_start: float
    before_s: float = 0.0  # seconds spent before a resume
    precision: str = "fp32"  # of the training steps (the resolved ``cfg.bf16``)
    timing: dict = dataclasses.field(default_factory=lambda: {"collect": 0.0, "train": 0.0})

    def progress(self, rnd: int) -> float:
        """How far the run is, in [0, 1]: the larger of its share of rounds and of its time limit
        (minutes spent before a resume count)."""
        by_rounds = rnd / max(1, self.cfg.rounds)
        if self.cfg.time_limit_min <= 0:
            return by_rounds
        return max(by_rounds, self.spent() / (60 * self.cfg.time_limit_min))

    def spent(self) -> float:
        """Seconds of training so far, those before a resume included."""
        return self.before_s + time.time() - self.t_start

    @property
    def rollout_share(self) -> float:
        """The share of wall time spent collecting games (the rest: optimizer steps)."""
        t = self.timing
        return t["collect"] / max(1e-9, t["collect"] + t["train"])

    def checkpoint(self, val: dict[str, float], loss: float, beta: float) -> bool:
        """Log a validation row, keep the best by validation GP in ``best/``, the state in ``last/``;
        True when it is a new best."""
        tr = self.trainer
        row = {
            "round": tr["round"],
            "loss": round(loss, 4),
            "beta": round(beta, 3),
            "lr": self.opt.param_groups[0]["lr"],
            "replay_pieces": len(self.replay),
            "replay_moves": self.replay.moves(),
            "rollout_share": round(self.rollout_share, 3),
            "elapsed_s": round(self.spent(), 1),
            **{f"val_{k}": round(v, 4) for k, v in val.items()},
            "val_follower_gp": round(tr["follower_gp"], 4),
        }
        tr["history"].append(row)
        append_line(self.out / "log.jsonl", json.dumps(row))
        extra = {
            "train_config": config_to_dict(self.cfg),
            "trainer": "dagger",
            "round": tr["round"],
            "val": val,
        }
        improved = val["gp"] > tr["best_gp"]
        if improved:
            tr["best_gp"] = val["gp"]
            _save(self.model, self.tok, self.out / "best", extra)
        tr["optimizer"] = self.opt.state_dict()
        tr["elapsed_s"] = self.spent()
        tr["rng"] = rng_state()
        with writing_folder(self.out / "last") as tmp:  # as agents.visitron.train._save, with the replay
            self.model.save_pretrained(tmp, self.tok, extra=extra)
            torch.save(tr, tmp / "trainer_state.pt")
            with open(tmp / REPLAY_FILE, "wb") as f:
                pickle.dump(self.replay.pieces(), f, protocol=pickle.HIGHEST_PROTOCOL)
        return improved

    def summary(self) -> dict:
        tr = self.trainer
        summary = {
            "rounds": tr["round"],
            "best_val_gp": tr["best_gp"],
            "best": str(self.out / "best"),
            "last": str(self.out / "last"),
            "rollout_share": round(self.rollout_share, 3),
            "seconds": round(self.spent(), 1),
            "precision": self.precision,
            "follower_val_gp": round(tr["follower_gp"], 4),
            "minutes_to_90pct_follower": minutes_to_share(tr["history"], 0.9),
            "first_losses": tr["losses"][:5],
            "last_losses": tr["losses"][-5:],
        }
        write_file(self.out / "summary.json", json.dumps(summary, indent=2) + "\n")
        return summary


def _start(cfg: DaggerConfig, out: Path) -> _Run:
    """Open (or resume) the run in ``out``: model, optimizer, trainer state, the replay (empty, or
    that of ``OUT/last``)."""
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    t_start = time.time()
    _check(cfg)
    resume = open_run(out, cfg, _RESUMABLE)
    model, tok, trainer = _build_model(cfg, out, resume)
    opt = torch.optim.AdamW(param_groups(model, cfg), lr=cfg.lr, weight_decay=cfg.weight_decay)
    if resume:
        opt.load_state_dict(trainer["optimizer"])
    replay = Replay(cfg.replay_pieces)
    if resume:
        if (out / "last" / REPLAY_FILE).is_file():  # (runs of earlier releases refill an empty replay)
            with open(out / "last" / REPLAY_FILE, "rb") as f:
                replay.load(pickle.load(f))
        trim_jsonl(out / "log.jsonl", "round", trainer["round"])  # rows after the checkpoint come again
    return _Run(cfg, out, model, tok, opt, trainer, replay, t_start, trainer.get("elapsed_s", 0.0))


def train(cfg: DaggerConfig, data_dir: Path | None, out: Path, quiet: bool = False) -> dict:
    """Run (or resume) a game-play imitation run; returns the summary written to ``OUT/summary.json``."""
    from tqdm import tqdm

    run = _start(cfg, out)
    games = _load_games(cfg, data_dir)
    dagger, lineup = _policies(cfg, run.model, run.tok)
    rules = {"mode": "general", "lookahead": cfg.lookahead, "max_steps": cfg.game_max_steps}
    from agents.visitron.eval import FixedDialogRunner

    blind = None
    if cfg.blind_share > 0:  # the same partners, the guide behind the scripted localizer
        from agents.scripted.localizer import BlindGuide

        blind = dict(lineup, guide=BlindGuide.behind_filter(lineup["guide"]))
    space = run.model.config.action_space
    runners = [  # (sighted, blind) per kind; a described-route kind plays its fixed dialogs, no partners
        (FixedDialogRunner(gs, games.routes[k].dialogs, dagger, cfg.batch_envs, space, cfg.max_steps), None)
        if k in games.routes
        else (
            _runner(gs, lineup, cfg.batch_envs, **rules),
            _runner(gs, blind, cfg.batch_envs, guide_blind=True, **rules) if blind else None,
        )
        for k, gs in enumerate(games.train)
    ]
    validate = _validator(cfg, games, run.model, run.tok)
    if "follower_gp" not in run.trainer:
        run.trainer["follower_gp"] = follower_val_gp(cfg, games)
    if not quiet:
        sizes = ", ".join(f"{gs.spec.split(':')[0]} {len(gs)} games" for gs in games.train)
        print(f"dagger: training games {sizes}; validation {len(games.val)} games", file=sys.stderr)
    bf16 = log_precision(cfg.bf16, "dagger", quiet)
    run.precision = "bf16" if bf16 else "fp32"
    watch = RateWatch("dagger", cfg.tuned_round_s, cfg.time_limit_min, cfg.rounds)
    first = run.trainer["round"]
    set_rng_state(run.trainer.get("rng"))  # the dropout masks go on as in the run that wrote OUT/last
    bar = tqdm(
        range(first, cfg.rounds),
        initial=first,
        total=cfg.rounds,
        disable=quiet,
        desc="dagger",
        file=sys.stderr,
    )
    for rnd in bar:
        t0 = time.time()
        run.replay.extend(_collect(runners, games, dagger, cfg, rnd))  # 1. collect, 2. aggregate
        t1 = time.time()
        lr = lr_at(run.progress(rnd), cfg)
        for group, scale in zip(run.opt.param_groups, (1.0, encoder_lr_scale(rnd, cfg))):
            group["lr"] = lr * scale
        loss = _update(run.model, run.opt, run.replay, run.tok, cfg, rnd, bf16)  # 3. train
        run.timing["collect"] += t1 - t0
        run.timing["train"] += time.time() - t1
        if not quiet:
            watch.tick(time.time() - t0)
        run.trainer["losses"].append(round(loss, 4))
        run.trainer["round"] = rnd + 1
        bar.set_postfix(loss=f"{loss:.3f}", beta=f"{dagger.beta:.2f}", rollout=f"{run.rollout_share:.0%}")
        over = cfg.time_limit_min > 0 and run.spent() > 60 * cfg.time_limit_min
        if (rnd + 1) % cfg.val_every == 0 or rnd + 1 == cfg.rounds or over:
            val = validate()  # 4. validate
            best = run.checkpoint(val, loss, dagger.beta)
            if not quiet:
                tqdm.write(
                    f"round {rnd + 1}: loss {loss:.3f} val gp {val['gp']:.2f} sr {val['sr']:.2f}"
                    + (" (best)" if best else ""),
                    file=sys.stderr,
                )
        if over:
            break
    bar.close()
    return run.summary()


def main(args: argparse.Namespace) -> int:
    """The ``gameplay train dagger`` command."""
    if getattr(args, "show_config", False):
        print(describe_config(DaggerConfig))
        return 0
    if not getattr(args, "out", None):
        raise ScenarioError("--out DIR is required")
    cfg = load_config(DaggerConfig, args.config, getattr(args, "overrides", None))
    data = getattr(args, "data", None)
    if data is None and cfg.real_houses:
        from agents.visitron.eval import default_data_dir

        found = default_data_dir(None)
        if not (found / "matterport").is_dir():
            raise ScenarioError(
                f"real_houses: true needs the data directory (--data DIR; not found at {found}), "
                "or set real_houses: false (procedural houses only)"
            )
        data = str(found)
    with claim_out(args.out, "dagger"):
        summary = train(cfg, Path(data) if data else None, Path(args.out))
    print(json.dumps(summary))
    return 0
