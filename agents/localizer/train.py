"""``gameplay train localizer --config FILE [--data DIR] --out DIR``: the learned localizer of a blind
guide (:mod:`agents.localizer.model`) learns inside game-play, by DAgger over its own beliefs.

Each round:

1. **collect** -- ``episodes_per_round`` blind-guide games (``guide_blind``, regular game-play with a
   question every ``ask_every`` moves, the template questioner describing where the navigator is) are
   played through :class:`gameplay.play.BatchRunner`; the guide is ``BlindGuide(DaggerLocalizer,
   template)``: at each question the learner and the Bayesian filter both locate the navigator, the
   learner's step is recorded with the true viewpoint (``infos["viewpoint"]``) as label, and the answer
   comes from the filter's belief with probability ``beta``, else from the learner's;
2. **aggregate** -- the labelled steps join the replay (the newest ``replay_steps`` are kept);
3. **train** -- ``updates_per_round`` AdamW steps of cross-entropy over the house's viewpoints on
   steps drawn from the replay;
4. **validate** -- every ``val_every`` rounds: game-play LE of the learned localizer alone on the
   validation games (regular, every ``val_ask_every`` moves, follower, template partners); the lowest goes to
   ``OUT/best``, the state (model, optimizer, random state, replay) to ``OUT/last``.

``beta`` decays linearly from ``beta_start`` to ``beta_end`` over ``beta_rounds``. Games come from
procedural houses and from the CVDN games of the training part of :func:`agents.dagger.houses.house_split`
(``train`` houses of ``splits.json``); its validation part chooses the checkpoint and its test part is
never played here. A rerun with the same ``--out`` resumes from ``OUT/last``, and a run killed and
resumed ends with the weights of an uninterrupted one (unless ``time_limit_min`` stops it). ``OUT``
loads wherever a localizer is accepted: ``--localizer learned:OUT``.
"""

from __future__ import annotations

import argparse
import json
import math
import pickle
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.checkpoints import append_line, trim_jsonl, write_file, writing_folder
from agents.config import config_to_dict, open_run, run_trainer
from agents.dagger.houses import cvdn_spec, house_split
from agents.localizer.features import Step, collate, house_arrays
from agents.localizer.model import LocalizerConfig, LocalizerModel
from agents.localizer.policy import DaggerLocalizer, LearnedLocalizer
from agents.rng import rng_state, set_rng_state
from scenarios.errors import ScenarioError

__all__ = ["LocalizerTrainConfig", "Replay", "fit", "main", "beta_at", "lr_at", "localization_gp"]


@dataclass
class LocalizerTrainConfig(LocalizerConfig):
    """Game-play training of the learned localizer (the model fields are :class:`LocalizerConfig`'s)."""

    procedural_games: str = "procedural:200:1"
    "game-set spec of the procedural training games ('' = none)"
    real_houses: bool = True
    "also play the CVDN games of the training part of house_split (needs --data)"
    real_share: float = 0.6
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
    ask_every: list[int] = field(default_factory=lambda: [4])
    "questions every this many moves (regular game-play); several values: the games are split over them"
    navigator: str = "follower"
    "the navigator of the training games"
    rounds: int = 30
    "DAgger rounds (collect, aggregate, train)"
    episodes_per_round: int = 64
    "games played per round"
    batch_envs: int = 16
    "games in lockstep while collecting"
    updates_per_round: int = 20
    "optimizer steps per round"
    batch_size: int = 32
    "locate steps per optimizer step"
    beta_start: float = 1.0
    "probability that the filter, not the learner, locates an answer in the first round"
    beta_end: float = 0.0
    "that probability after beta_rounds"
    beta_rounds: int = 10
    "rounds over which beta goes linearly from beta_start to beta_end"
    replay_steps: int = 50000
    "locate steps kept in the replay, the newest"
    lr: float = 1e-3
    "AdamW learning rate"
    lr_final: float = 1.0
    "learning rate of the last round, as a fraction of lr (it decays linearly over the rounds); 1 = constant"
    weight_decay: float = 0.0
    "AdamW weight decay"
    grad_clip: float = 5.0
    "gradient-norm clip"
    val_every: int = 5
    "rounds between validations (and checkpoints)"
    val_seeds: int = 1
    "episodes per validation game and schedule"
    val_ask_every: list[int] = field(default_factory=lambda: [3, 4, 5])
    "the validation games are played with a question every this many moves, each (the CVDN games of \
one house often share their start and goal: other schedules give other trajectories)"
    seed: int = 0
    "seed of the model init, the games drawn, who locates, and the batches"
    threads: int = 1
    "torch CPU threads"
    time_limit_min: float = 0.0
    "stop (validate, save) after this many minutes (0 = no limit)"


#: Fields a resumed run may change (how long and how it runs).
_RESUMABLE = {"rounds", "time_limit_min", "val_every", "threads"}
#: The replay in ``OUT/last``: (its steps, the texts of their houses).
REPLAY_FILE = "replay.pkl"
_MODEL_FIELDS = tuple(LocalizerConfig.__dataclass_fields__)


def lr_at(rnd: int, cfg: LocalizerTrainConfig) -> float:
    """The learning rate of round ``rnd``: linear from ``lr`` to ``lr * lr_final`` over the rounds."""
    return cfg.lr * (1.0 - min(1.0, rnd / max(1, cfg.rounds - 1)) * (1.0 - cfg.lr_final))


def beta_at(rnd: int, cfg: LocalizerTrainConfig) -> float:
    """The filter's share of the answers in round ``rnd`` (linear from beta_start to beta_end)."""
    if cfg.beta_rounds <= 0:
        return float(cfg.beta_end)
    t = min(1.0, rnd / cfg.beta_rounds)
    return float(cfg.beta_start + t * (cfg.beta_end - cfg.beta_start))


class Replay:
    """The aggregate of labelled locate steps (DAgger's dataset), the newest ``capacity`` kept, and the
    texts of their houses (by key)."""

    def __init__(self, capacity: int):
        self.steps: deque[Step] = deque(maxlen=max(1, int(capacity)))
        self.texts: dict[str, str] = {}

    def __len__(self) -> int:
        return len(self.steps)

    def extend(self, steps: list[Step], texts: dict[str, str]) -> None:
        """Add the labelled ``steps`` and the texts of their houses (by key)."""
        self.texts.update(texts)
        self.steps.extend(s for s in steps if s.label >= 0)

    def sample(self, rng: np.random.Generator, n: int) -> list[Step]:
        """``n`` steps drawn uniformly with replacement."""
        idx = rng.integers(len(self.steps), size=n)
        return [self.steps[int(i)] for i in idx]

    def arrays(self, steps: list[Step]) -> dict[str, Any]:
        """The :class:`HouseArrays` of the houses of ``steps``, by key (what :func:`collate` reads)."""
        return {s.key: house_arrays(self.texts[s.key]) for s in steps}

    def state(self) -> tuple[list[Step], dict[str, str]]:
        """What ``OUT/last/replay.pkl`` keeps: the steps, oldest first, and the house texts."""
        return list(self.steps), dict(self.texts)

    def load(self, state: tuple[list[Step], dict[str, str]]) -> None:
        """Append what :meth:`state` returned."""
        steps, texts = state
        self.extend(list(steps), texts)


# ----------------------------------------------------------------------------- games
@dataclass
class Games:
    """The training game sets (procedural and real) with their shares, and the validation set."""

    train: list[Any]
    shares: list[float]
    val: Any


def _load_games(cfg: LocalizerTrainConfig, data_dir: Path | None) -> Games:
    """Procedural training games, the CVDN games of house_split's training part; validation games."""
    from scenarios.sets import load_game_set

    sets, shares, val = [], [], None
    if cfg.procedural_games:
        sets.append(load_game_set(cfg.procedural_games))
        shares.append(1.0 - cfg.real_share if cfg.real_houses else 1.0)
    if cfg.real_houses:
        if data_dir is None or not (Path(data_dir) / "matterport").is_dir():
            raise ScenarioError(
                f"real_houses: true needs the data directory (--data DIR; not found at {data_dir}), "
                "or set real_houses: false (procedural houses only)"
            )
        split = house_split(data_dir, cfg.ndh, cfg.test_fraction, cfg.val_fraction, cfg.split_seed)
        sets.append(load_game_set(cvdn_spec(split.train), data_dir))
        shares.append(cfg.real_share if cfg.procedural_games else 1.0)
        held = set(split.val) | set(split.test)
        assert not held & {g.scan for g in sets[-1].games}, "a held-out house leaked into training"
        val = load_game_set(cvdn_spec(split.val), data_dir) if split.val else None
    if not sets:
        raise ScenarioError("config: no training games (procedural_games is empty and real_houses is off)")
    return Games(sets, shares, val if val is not None else load_game_set(cfg.val_games))


def _runner(games: Any, lineup: dict[str, Any], batch: int, ask_every: int) -> Any:
    """A BatchRunner of ``batch`` blind-guide envs over ``games`` (regular, every ``ask_every``)."""
    from gameplay.env import raw_env
    from gameplay.play import BatchRunner
    from scenarios.features import SemanticFeatures

    features = SemanticFeatures(games.scenes)
    rules = {"mode": "regular", "ask_every": ask_every, "guide_blind": True}
    return BatchRunner(lambda: raw_env(games=games, features=features, **rules), lineup, batch)


def localization_gp(runners: list[Any], n_games: int, seeds: int) -> dict[str, float]:
    """Mean game-play and localization metrics of every game of the runners' set, ``seeds`` each, by
    every runner (LE and accuracy over the episodes with an answer)."""
    recs = [
        r for runner in runners for r in runner.run([(g, s) for s in range(seeds) for g in range(n_games)])
    ]
    out = {k: float(np.mean([r.metrics[k] for r in recs])) for k in ("gp", "sr", "dtc")}
    located = [r for r in recs if "le" in r.metrics]
    for k in ("le", "le_last", "loc_acc_0m", "loc_acc_3m"):
        out[k] = float(np.mean([r.metrics[k] for r in located])) if located else float("nan")
    return out


def _lineup(cfg: LocalizerTrainConfig, localizer: Any) -> dict[str, Any]:
    """The games' lineup: the config's navigator, the template questioner, ``BlindGuide(localizer,
    template)``."""
    from agents.scripted.localizer import BlindGuide
    from gameplay.policy import resolve

    return {
        "navigator": resolve("navigator", cfg.navigator),
        "questioner": resolve("questioner", "template"),
        "guide": BlindGuide(localizer, resolve("guide", "template")),
    }


def _validator(cfg: LocalizerTrainConfig, games: Games, localizer: Any):
    """A function of no arguments: the localization metrics of ``localizer`` on the validation games
    (regular game-play, a question every ``val_ask_every`` moves, the follower, template partners)."""
    n = len(games.val)
    lineup = _lineup(cfg, localizer)
    runners = [
        _runner(games.val, lineup, min(cfg.batch_envs, n * cfg.val_seeds), k) for k in cfg.val_ask_every
    ]
    return lambda: localization_gp(runners, n, cfg.val_seeds)


# ----------------------------------------------------------------------------- steps of a run
def _check(cfg: LocalizerTrainConfig) -> None:
    """Refuse settings this trainer cannot honour, naming the field."""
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
    for name in ("ask_every", "val_ask_every"):
        if not getattr(cfg, name) or min(getattr(cfg, name)) < 1:
            raise ScenarioError(f"config: {name} must list moves >= 1, not {getattr(cfg, name)}")
    for name in ("real_share", "beta_start", "beta_end"):
        if not 0.0 <= getattr(cfg, name) <= 1.0:
            raise ScenarioError(f"config: {name} must be in [0, 1], not {getattr(cfg, name)}")


@dataclass
class _Run:
    """What a run carries between its steps: model, optimizer, trainer state, replay, clock."""

    cfg: LocalizerTrainConfig
    out: Path
    model: LocalizerModel
    opt: Any
    trainer: dict
    replay: Replay
    t_start: float
    before_s: float = 0.0

    def spent(self) -> float:
        """Seconds of training so far, those before a resume included."""
        return self.before_s + time.time() - self.t_start

    def checkpoint(self, val: dict[str, float], loss: float, beta: float, learner_share: float) -> bool:
        """Log a validation row, keep the lowest validation LE in ``best/`` and the state in ``last/``;
        True when it is a new best."""
        tr = self.trainer
        row = {
            "round": tr["round"],
            "loss": round(loss, 4),
            "lr": self.opt.param_groups[0]["lr"],
            "beta": round(beta, 3),
            "learner_answers": round(learner_share, 3),
            "replay_steps": len(self.replay),
            "elapsed_s": round(self.spent(), 1),
            **{f"val_{k}": round(v, 4) for k, v in val.items()},
            "val_filter_le": round(tr["filter_val"]["le"], 4),
        }
        tr["history"].append(row)
        append_line(self.out / "log.jsonl", json.dumps(row))
        extra = {
            "train_config": config_to_dict(self.cfg),
            "trainer": "localizer",
            "round": tr["round"],
            "val": val,
        }
        le = val["le"] if math.isfinite(val["le"]) else math.inf
        improved = le < tr["best_le"]
        if improved:
            tr["best_le"] = le
            with writing_folder(self.out / "best") as tmp:
                self.model.save_pretrained(tmp, extra)
        tr["optimizer"] = self.opt.state_dict()
        tr["elapsed_s"] = self.spent()
        tr["rng"] = rng_state()
        with writing_folder(self.out / "last") as tmp:
            self.model.save_pretrained(tmp, extra)
            torch.save(tr, tmp / "trainer_state.pt")
            with open(tmp / REPLAY_FILE, "wb") as f:
                pickle.dump(self.replay.state(), f, protocol=pickle.HIGHEST_PROTOCOL)
        return improved

    def summary(self) -> dict:
        """The run's summary (best validation round and figures, the filter's), written to ``OUT``."""
        tr = self.trainer
        best = min(tr["history"], key=lambda r: r["val_le"] if math.isfinite(r["val_le"]) else math.inf)
        summary = {
            "rounds": tr["round"],
            "best_val_le": tr["best_le"],
            "best_round": best["round"],
            "best_val": {k[4:]: v for k, v in best.items() if k.startswith("val_")},
            "filter_val": tr["filter_val"],
            "best": str(self.out / "best"),
            "last": str(self.out / "last"),
            "replay_steps": len(self.replay),
            "seconds": round(self.spent(), 1),
            "first_losses": tr["losses"][:5],
            "last_losses": tr["losses"][-5:],
        }
        write_file(self.out / "summary.json", json.dumps(summary, indent=2) + "\n")
        return summary


def _start(cfg: LocalizerTrainConfig, out: Path) -> _Run:
    """Open (or resume) the run in ``out``: the model, its optimizer, the trainer state, the replay."""
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    t_start = time.time()
    _check(cfg)
    resume = open_run(out, cfg, _RESUMABLE)
    torch.manual_seed(cfg.seed)
    trainer: dict[str, Any] = {"round": 0, "best_le": math.inf, "history": [], "losses": []}
    if resume:
        trainer = torch.load(out / "last" / "trainer_state.pt", weights_only=False)
        model = LocalizerModel.from_pretrained(out / "last")
    else:
        model = LocalizerModel(LocalizerConfig(**{k: getattr(cfg, k) for k in _MODEL_FIELDS}))
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    replay = Replay(cfg.replay_steps)
    if resume:
        opt.load_state_dict(trainer["optimizer"])
        with open(out / "last" / REPLAY_FILE, "rb") as f:
            replay.load(pickle.load(f))
        trim_jsonl(out / "log.jsonl", "round", trainer["round"])  # rows after the checkpoint come again
    return _Run(cfg, out, model, opt, trainer, replay, t_start, trainer.get("elapsed_s", 0.0))


def _collect(runners: list[list[Any]], games: Games, dagger: DaggerLocalizer, cfg: LocalizerTrainConfig,
             rnd: int) -> list[Step]:  # fmt: skip
    """Play one round of games (split over the kinds of house by share, and over ``ask_every``); the
    learner's labelled steps."""
    rng = np.random.default_rng([cfg.seed, rnd, 17])
    p = np.asarray(games.shares, dtype=np.float64)
    kinds = rng.choice(len(games.train), size=cfg.episodes_per_round, p=p / p.sum())
    every = rng.integers(len(cfg.ask_every), size=cfg.episodes_per_round)
    dagger.beta = beta_at(rnd, cfg)
    for k, gs in enumerate(games.train):
        for j, runner in enumerate(runners[k]):
            n = int(((kinds == k) & (every == j)).sum())
            if n:
                picks, seeds = rng.integers(len(gs.games), size=n), rng.integers(2**31 - 1, size=n)
                runner.run([(int(g), int(s)) for g, s in zip(picks, seeds)])
    return dagger.take()


def _update(run: _Run, rnd: int) -> float:
    """``updates_per_round`` optimizer steps on steps drawn from the replay; the mean loss."""
    cfg, model = run.cfg, run.model
    rng = np.random.default_rng([cfg.seed, rnd, 29])
    for group in run.opt.param_groups:
        group["lr"] = lr_at(rnd, cfg)
    model.train()
    losses = []
    for _ in range(cfg.updates_per_round):
        steps = run.replay.sample(rng, cfg.batch_size)
        batch, targets = collate(steps, run.replay.arrays(steps), cfg.tag_buckets)
        loss = model(batch, targets)["loss"]
        run.opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        run.opt.step()
        losses.append(float(loss.detach()))
    model.eval()
    return float(np.mean(losses))


def fit(cfg: LocalizerTrainConfig, data_dir: Path | None, out: Path, quiet: bool = False) -> dict:
    """Run (or resume) a game-play training run; returns the summary written to ``OUT/summary.json``."""
    from agents.scripted.localizer import FilterLocalizer

    run = _start(cfg, out)
    games = _load_games(cfg, data_dir)
    learner = LearnedLocalizer(model=run.model)
    driver = FilterLocalizer(follow=cfg.follow, eps=cfg.eps, room_eps=cfg.room_eps, miss=cfg.miss)
    dagger = DaggerLocalizer(learner, driver, beta=cfg.beta_start, seed=cfg.seed)
    lineup = _lineup(cfg, dagger)
    runners = [[_runner(gs, lineup, cfg.batch_envs, k) for k in cfg.ask_every] for gs in games.train]
    validate = _validator(cfg, games, LearnedLocalizer(model=run.model))
    if "filter_val" not in run.trainer:  # the reference: the filter on the same validation games
        run.trainer["filter_val"] = _validator(cfg, games, driver)()
    if not quiet:
        sizes = ", ".join(f"{gs.spec.split(':')[0]} {len(gs)} games" for gs in games.train)
        print(f"localizer: training games {sizes}; validation {len(games.val)} games", file=sys.stderr)
    set_rng_state(run.trainer.get("rng"))
    for rnd in range(run.trainer["round"], cfg.rounds):
        dagger.learner_answers = 0
        steps = _collect(runners, games, dagger, cfg, rnd)  # 1. collect
        run.replay.extend(steps, dagger.texts)  # 2. aggregate
        loss = _update(run, rnd)  # 3. train
        run.trainer["losses"].append(round(loss, 4))
        run.trainer["round"] = rnd + 1
        over = cfg.time_limit_min > 0 and run.spent() > 60 * cfg.time_limit_min
        if (rnd + 1) % cfg.val_every == 0 or rnd + 1 == cfg.rounds or over:
            val = validate()  # 4. validate
            share = dagger.learner_answers / max(1, len(steps))
            best = run.checkpoint(val, loss, dagger.beta, share)
            if not quiet:
                print(
                    f"localizer round {rnd + 1}: loss {loss:.3f} val LE {val['le']:.3f} acc@0 "
                    f"{val['loc_acc_0m']:.3f} (filter {run.trainer['filter_val']['le']:.3f}, "
                    f"{run.trainer['filter_val']['loc_acc_0m']:.3f})" + (" (best)" if best else ""),
                    file=sys.stderr,
                )
        if over:
            break
    return run.summary()


def main(args: argparse.Namespace) -> int:
    """The ``gameplay train localizer`` command."""
    return run_trainer(args, LocalizerTrainConfig, "localizer", fit)
