"""``gameplay train navigator --config FILE [--data DIR] --out DIR``: imitation learning of the VISITRON
navigator (Eq. 1 of the paper: maximise the log-likelihood of the supervision actions).

Data: NDH instances of the training houses (the NDH file is split by house into train / validation /
held-out test houses; the splits are written to ``OUT/splits/`` in the NDH format), optionally R2R
instructions of the training houses (multi-task fine-tuning), CVDN's game definitions of those houses
(target only, or played by the scripted agents as dialogs), and dialogs played by the scripted agents
on procedural houses. Each batch draws its examples from the sources by weight.

Feedback: ``teacher`` (follow the supervision path), ``sample`` or ``argmax`` (student forcing: the
agent's own action is taken, the target at every step is the shortest path from where the agent is to
the supervision path's end). Every ``val_every`` iterations the navigator is rolled out in the env on
the validation houses; the checkpoint with the best GP is kept in ``OUT/best``, the latest in
``OUT/last`` (with the optimizer), and a rerun with the same ``--out`` resumes from ``OUT/last``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import random
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from agents.checkpoints import trim_jsonl, writing_folder
from agents.config import (
    check_lr_schedule,
    claim_out,
    config_to_dict,
    describe_config,
    load_config,
    lr_at,
    open_run,
)
from agents.precision import RateWatch, autocast, log_precision, parse_bf16
from agents.rng import rng_state, set_rng_state
from agents.visitron.data import (
    SUPERVISION,
    EnvDrop,
    NavExample,
    Simulator,
    cvdn_dialog_examples,
    cvdn_game_examples,
    encoder_batch,
    encoder_inputs,
    extend_to_goal,
    ndh_examples,
    procedural_examples,
    r2r_examples,
    teacher_batch,
)
from agents.visitron.eval import default_data_dir, evaluate, load_scenes
from agents.visitron.features import featurize_steps, new_memories, visited_flags
from agents.visitron.model import DecoderState, VisitronConfig, VisitronNavigator, build_model
from scenarios.datasets import read_ndh, read_r2r
from scenarios.errors import ScenarioError
from scenarios.sets import split_by_house

__all__ = ["NavigatorTrainConfig", "main", "train", "student_loss", "split_ndh"]


@dataclass
class NavigatorTrainConfig(VisitronConfig):
    """Training run of the navigator (the model fields are :class:`VisitronConfig`'s)."""

    ndh: str = "ndh/val_seen.json"
    "NDH file (relative to the data directory), split by house into train / val / test"
    test_fraction: float = 0.33
    "fraction of the NDH houses held out for the final evaluation (never trained or validated on)"
    val_fraction: float = 0.15
    "fraction of the remaining houses used for validation (best checkpoint by GP)"
    split_seed: int = 0
    "seed of the house split"
    supervision: str = "mixed"
    "supervision path: human (navigator's path), oracle (planner path) or mixed"
    ndh_goal: str = "segment"
    "segment: STOP at the end of each dialog segment's path (as CVDN's code); goal: continue it along the shortest path to the game's goal and STOP only there (what GP rewards)"
    r2r: str = "r2r/R2R_train.json"
    "R2R file for multi-task fine-tuning (its paths in held-out houses are dropped); empty = no multi-task"
    r2r_weight: float = 0.3
    "share of each batch drawn from R2R"
    procedural_houses: int = 20
    "procedural houses whose games the scripted agents play (0 = none)"
    procedural_seed: int = 1
    "SEED of procedural:N:SEED"
    procedural_weight: float = 0.2
    "share of each batch drawn from the procedural dialogs"
    cvdn_weight: float = 0.0
    "share of each batch drawn from the CVDN game definitions of the non-held-out houses (target only, no dialog, shortest path to the goal)"
    cvdn_dialog_weight: float = 0.0
    "share of each batch drawn from scripted dialogs (template questioner and guide, dialog-following navigator) played on the CVDN games of the non-held-out houses: NDH-like examples in real houses"
    feedback: str = "teacher"
    "teacher, sample or argmax (student forcing)"
    student_after: int = 0
    "teacher forcing for this many iterations before switching to the feedback above"
    iters: int = 500
    "optimizer steps"
    batch_size: int = 32
    "examples per step"
    lr: float = 5e-4
    "AdamW learning rate of the decoder and projections"
    encoder_lr: float = 0.0
    "AdamW learning rate of the BERT encoder (0 = lr)"
    lr_schedule: str = "constant"
    "constant, or cosine: decay both learning rates to 10% over iters (late checkpoints move less)"
    weight_decay: float = 0.01
    "AdamW weight decay"
    grad_clip: float = 5.0
    "gradient norm clipping"
    train_max_steps: int = 40
    "decoder steps per training trajectory (teacher paths are cut there)"
    val_every: int = 100
    "iterations between validations (and checkpoints)"
    path_type: str = "planner_path"
    "reference path of the validation metrics"
    bf16: str = "auto"
    "bf16 autocast for training: auto (only where the CPU computes bf16 natively), true or false"
    tuned_step_s: float = 0.0
    "seconds an iteration took where this config was tuned: a time-limited run warns when its \
iterations take over twice that (0 = no check)"
    threads: int = 0
    "torch threads (0 = torch's default)"
    seed: int = 0
    "seed of the model init and the batch draws"
    time_limit_min: float = 0.0
    "stop (validate, save) after this many minutes (0 = no limit)"
    features_tsv: str = ""
    "image-feature TSV (VLN format) instead of the semantic features; empty = semantic"
    env_drop: float = 0.0
    "environmental dropout (Tan et al. 2019), training only: per example, drop each object channel (semantic features: that object's tags as well) with this probability, the same at every step, as if the house had other furniture; 0 = off"
    init_navigator: str = ""
    "start from this navigator's weights and architecture (a checkpoint or a training run's folder, e.g. a game-play navigator of gameplay train dagger); empty = a new model from the fields above"


#: Fields a resumed run may change: how long and how it runs, and the feedback from then on (a teacher
#: run resumed with ``feedback=sample`` and ``student_after`` at its last iteration is the curriculum
#: that config would have run from the start).
_RESUMABLE = {
    "iters",
    "time_limit_min",
    "val_every",
    "threads",
    "feedback",
    "student_after",
    "bf16",
    "tuned_step_s",
}


def split_ndh(path: Path, test_fraction: float, val_fraction: float, seed: int, out: Path | None = None):
    """(train, val, test) NDH instances split by house; writes ``ndh_{train,val,test}.json`` to ``out``."""
    insts = read_ndh(path)
    rest, test = split_by_house(insts, test_fraction, seed)
    train, val = split_by_house(rest, val_fraction, seed + 1) if val_fraction > 0 else (rest, [])
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        raw = json.loads(Path(path).read_text())
        for name, part in (("train", train), ("val", val), ("test", test)):
            scans = {i.scan for i in part}
            (out / f"ndh_{name}.json").write_text(json.dumps([r for r in raw if r["scan"] in scans]) + "\n")
    return train, val, test


def student_loss(
    model: VisitronNavigator,
    examples: list[NavExample],
    sim: Simulator,
    tokenizer: Any,
    feedback: str,
    max_steps: int,
    rng: np.random.Generator,
    env_drop: float = 0.0,
) -> torch.Tensor:
    """Student forcing: the agent takes its own (sampled or argmax) actions; the target at each step is
    the env's oracle action (the shortest-path action toward the supervision path's end from where the
    agent is). The examples are played by :meth:`Simulator.walk`. ``env_drop``: as
    :func:`agents.visitron.data.teacher_batch`."""
    drops = [EnvDrop.draw(rng, model.config.feature_dim, env_drop, keep=e.target) for e in examples]
    student = _Student(model, examples, tokenizer, feedback, rng, drops)
    sim.walk(examples, model.config.action_space, student.decide, max_steps=max_steps)
    return student.total / max(student.count, 1)


class _Student:
    """The navigator of :func:`student_loss`, one batched decoder step per round. Finished games keep
    their rows (their last observation; ignored by the loss), so the batch, and the draws of
    ``feedback="sample"``, are those of a fixed-shape loop over all the examples."""

    def __init__(
        self,
        model: VisitronNavigator,
        examples: list[NavExample],
        tokenizer: Any,
        feedback: str,
        rng: np.random.Generator,
        drops: list[EnvDrop],
    ):
        self.model, self.examples, self.tokenizer = model, examples, tokenizer
        self.feedback, self.rng, self.drops = feedback, rng, drops
        self.obs: list[dict] = []
        self.mems = new_memories(model.config, len(examples))
        self.enc: Any = None
        self.dstate: DecoderState | None = None
        self.total, self.count = torch.zeros(()), 0

    def _start(self, obs: list[dict]) -> None:
        cfg = self.model.config
        items = [
            encoder_inputs(self.tokenizer, cfg, e.target, e.dialog, d.tags(o["tags"]), o)
            for e, d, o in zip(self.examples, self.drops, obs)
        ]
        self.enc = self.model.encode(encoder_batch(self.tokenizer, cfg, items))
        self.dstate = self.model.init_state(self.enc)

    def decide(self, slots: list[int], states: list[Any], obs: list[dict], infos: list[dict]) -> list[int]:
        """One decoder step over every example; the loss at the moving games ``slots``."""
        model, cfg = self.model, self.model.config
        seen = [d.observe(o) for d, o in zip((self.drops[k] for k in slots), obs)]
        if self.enc is None:  # the first round: every game is at its start
            self.obs = seen
            self._start(seen)
        for k, o in zip(slots, seen):
            self.obs[k] = o
        step = featurize_steps(
            self.obs,
            cfg.action_space,
            use_target=cfg.target_channel,
            visited=visited_flags(self.mems, self.obs),
        ).to_torch()
        out = model.decode_step(self.enc.context, self.enc.mask, step, self.dstate)
        tgt = torch.full((len(self.obs),), -100, dtype=torch.long)
        tgt[slots] = torch.tensor([int(i["oracle_action"]) for i in infos], dtype=torch.long)
        self.total = self.total + F.cross_entropy(out.logits, tgt, ignore_index=-100, reduction="sum")
        self.count += len(slots)
        with torch.no_grad():
            if self.feedback == "sample":
                p = torch.softmax(out.logits.float(), dim=-1).numpy().astype(np.float64)
                acts = [int(self.rng.choice(len(pi), p=pi / pi.sum())) for pi in p]
            else:
                acts = out.logits.argmax(dim=-1).tolist()
        a = torch.tensor(acts, dtype=torch.long)
        self.dstate = DecoderState(out.state.h, out.state.c, model.next_prev(step, a))
        if self.mems is not None:
            for k in slots:
                self.mems[k].moved(self.obs[k], acts[k])
        return [acts[k] for k in slots]


class _Sources:
    """Draws batches from the example pools by weight (deterministic in (seed, iteration))."""

    def __init__(self, pools: dict[str, list[NavExample]], weights: dict[str, float], seed: int):
        self.pools = {k: v for k, v in pools.items() if v and weights.get(k, 0) > 0}
        if not self.pools:
            raise ScenarioError("no training examples: every source is empty or has weight 0")
        w = np.array([weights[k] for k in self.pools], dtype=np.float64)
        self.names, self.p, self.seed = list(self.pools), w / w.sum(), seed

    def batch(self, it: int, size: int) -> tuple[list[NavExample], np.random.Generator]:
        rng = np.random.default_rng([self.seed, it])
        which = rng.choice(len(self.names), size=size, p=self.p)
        out = []
        for k in which:
            pool = self.pools[self.names[k]]
            out.append(pool[int(rng.integers(len(pool)))])
        return out, rng


def _save(
    model: VisitronNavigator, tokenizer: Any, path: Path, extra: dict, trainer: dict | None = None
) -> None:
    """Write a checkpoint to ``path`` through a temporary folder (a crash never leaves half a checkpoint)."""
    with writing_folder(path) as tmp:
        model.save_pretrained(tmp, tokenizer, extra=extra)
        if trainer is not None:
            torch.save(trainer, tmp / "trainer_state.pt")


def _log(out: Path, row: dict) -> None:
    with (out / "log.jsonl").open("a") as f:
        f.write(json.dumps(row) + "\n")


@dataclass
class _Data:
    """What a navigator run trains and validates on."""

    ndh_path: Path
    val: list
    test: list
    held: set[str]
    pools: dict[str, list[NavExample]]
    scenes: dict
    sim: Simulator
    sources: _Sources


@dataclass
class _Run:
    """A navigator run in progress: the model, its optimizer and the trainer state that resumes it."""

    cfg: NavigatorTrainConfig
    data_dir: Path
    out: Path
    data: _Data
    model: VisitronNavigator
    tokenizer: Any
    opt: torch.optim.Optimizer
    trainer: dict
    extra: dict
    t_start: float
    quiet: bool
    bf16: bool = False  # the resolved ``cfg.bf16``


def _check(cfg: NavigatorTrainConfig) -> None:
    """Refuse a config with an unknown supervision, schedule, goal or feedback before any work."""
    if cfg.supervision not in SUPERVISION:
        raise ScenarioError(f"supervision must be one of {SUPERVISION}, not {cfg.supervision!r}")
    check_lr_schedule(cfg.lr_schedule)
    parse_bf16(cfg.bf16)
    if cfg.ndh_goal not in ("segment", "goal"):
        raise ScenarioError(f"ndh_goal must be segment or goal, not {cfg.ndh_goal!r}")
    if cfg.feedback not in ("teacher", "sample", "argmax"):
        raise ScenarioError(f"feedback must be teacher, sample or argmax, not {cfg.feedback!r}")


def _load_data(cfg: NavigatorTrainConfig, data_dir: Path, out: Path) -> _Data:
    """The house split (written to ``OUT/splits``), the example pools of the sources, their scenes."""
    ndh_path = data_dir / cfg.ndh
    train_i, val_i, test_i = split_ndh(
        ndh_path, cfg.test_fraction, cfg.val_fraction, cfg.split_seed, out / "splits"
    )
    held = {i.scan for i in val_i} | {i.scan for i in test_i}
    pools: dict[str, list[NavExample]] = {"ndh": ndh_examples(train_i, cfg.supervision)}
    scans = [i.scan for i in train_i + val_i]
    if cfg.r2r and cfg.r2r_weight > 0:
        train_scans = {i.scan for i in train_i}
        r2r_all = read_r2r(data_dir / cfg.r2r)
        # R2R paths of every house that is not held out (the NDH training houses and R2R-only houses).
        pools["r2r"] = [e for e in r2r_examples(r2r_all) if e.scan not in held]
        scans += sorted({e.scan for e in pools["r2r"]} | train_scans)
    scenes = load_scenes(data_dir, scans)
    if cfg.procedural_houses > 0 and cfg.procedural_weight > 0:
        pools["procedural"], pscenes = procedural_examples(
            cfg.procedural_houses, cfg.procedural_seed, cfg.supervision
        )
        scenes.update(pscenes)
    if cfg.cvdn_dialog_weight > 0:
        pools["cvdn-dialog"] = cvdn_dialog_examples(
            data_dir, scenes, held, cfg.procedural_seed, cfg.supervision
        )
    if cfg.ndh_goal == "goal":
        for name in ("ndh", "procedural", "cvdn-dialog"):
            if name in pools:
                pools[name] = [extend_to_goal(e, scenes[e.scan]) for e in pools[name]]
    if cfg.cvdn_weight > 0:
        pools["cvdn"] = cvdn_game_examples(data_dir, scenes, held)
    assert not (held & {e.scan for p in pools.values() for e in p}), "a held-out house leaked into training"
    features = None
    if cfg.features_tsv:
        from scenarios.features import ImageFeatureTSV

        features = ImageFeatureTSV(cfg.features_tsv)
    sim = Simulator(scenes, features)
    weights = {
        "r2r": cfg.r2r_weight,
        "procedural": cfg.procedural_weight,
        "cvdn": cfg.cvdn_weight,
        "cvdn-dialog": cfg.cvdn_dialog_weight,
    }
    weights["ndh"] = max(0.0, 1.0 - sum(w for k, w in weights.items() if k in pools))
    return _Data(ndh_path, val_i, test_i, held, pools, scenes, sim, _Sources(pools, weights, cfg.seed))


def _model_and_optimizer(
    cfg: NavigatorTrainConfig, data: _Data, tokenizer: Any, last: Path, resume: bool
) -> tuple[VisitronNavigator, torch.optim.Optimizer, dict]:
    """A new model (seeded) or the one in ``last``; AdamW with the encoder in its own group; the
    trainer state (iteration, best GP, history)."""
    model_fields = {f.name for f in dataclasses.fields(VisitronConfig)}
    mcfg = VisitronConfig(**{k: v for k, v in config_to_dict(cfg).items() if k in model_fields})
    if int(data.sim.features.dim) != mcfg.feature_dim:
        mcfg = dataclasses.replace(mcfg, feature_dim=int(data.sim.features.dim))
    torch.manual_seed(cfg.seed)
    random.seed(cfg.seed)
    if resume:
        model = VisitronNavigator.from_pretrained(last)
        model.config = dataclasses.replace(model.config, dropout=cfg.dropout, max_steps=cfg.max_steps)
        trainer = torch.load(last / "trainer_state.pt", weights_only=False)
    elif cfg.init_navigator:
        from agents.checkpoints import resolve_checkpoint

        model = VisitronNavigator.from_pretrained(resolve_checkpoint(cfg.init_navigator, "navigator"))
        model.config = dataclasses.replace(model.config, dropout=cfg.dropout, max_steps=cfg.max_steps)
        trainer = {"iter": 0, "best_gp": -math.inf, "history": []}
    else:
        model = build_model(mcfg, tokenizer)
        trainer = {"iter": 0, "best_gp": -math.inf, "history": []}
    model.train()
    enc_params = list(model.bert.parameters())
    enc_ids = {id(p) for p in enc_params}
    rest = [p for p in model.parameters() if id(p) not in enc_ids]
    opt = torch.optim.AdamW(
        [{"params": enc_params, "lr": cfg.encoder_lr or cfg.lr}, {"params": rest, "lr": cfg.lr}],
        weight_decay=cfg.weight_decay,
    )
    if resume:
        opt.load_state_dict(trainer["optimizer"])
    return model, opt, trainer


def _validate(run: _Run, it: int, loss: float) -> None:
    """Roll out on the validation houses (or score ``-loss`` without them); save ``best`` and ``last``."""
    from tqdm import tqdm

    from agents.visitron.policy import VisitronNavigatorPolicy

    cfg, model, data, trainer = run.cfg, run.model, run.data, run.trainer
    if data.val:
        pol = VisitronNavigatorPolicy(model=model, tokenizer=run.tokenizer)
        summary, _ = evaluate(
            pol, data.ndh_path, run.data_dir, cfg.path_type, model.config.action_space, model.config.max_steps,
            instances=data.val, scene_cache=data.scenes, features=data.sim.features,
        )  # fmt: skip
        model.train()
    else:
        summary = {"gp": -loss}
    row = {"iter": it, "loss": round(loss, 4), "elapsed_s": round(time.time() - run.t_start, 1)}
    row.update({f"val_{k}": round(float(v), 4) for k, v in summary.items()})
    trainer["history"].append(row)
    _log(run.out, row)
    improved = summary["gp"] > trainer["best_gp"]
    if improved:
        trainer["best_gp"] = float(summary["gp"])
        _save(model, run.tokenizer, run.out / "best", {**run.extra, "iter": it, "val": summary})
    trainer["iter"] = it
    trainer["optimizer"] = run.opt.state_dict()
    trainer["rng"] = rng_state()  # dropout draws go on from here after a resume
    _save(model, run.tokenizer, run.out / "last", {**run.extra, "iter": it, "val": summary}, trainer)
    if not run.quiet:
        tqdm.write(
            f"iter {it}: loss {loss:.3f} val gp {summary['gp']:.3f}" + (" (best)" if improved else ""),
            file=sys.stderr,
        )


def _step(run: _Run, it: int, base_lrs: list[float]) -> float:
    """One optimizer step on a batch drawn for iteration ``it``; returns its loss."""
    cfg, model = run.cfg, run.model
    for g, base in zip(run.opt.param_groups, base_lrs):
        g["lr"] = lr_at(it, cfg.iters, 0, base, cfg.lr_schedule)
    exs, rng = run.data.sources.batch(it, cfg.batch_size)
    feedback = cfg.feedback if it >= cfg.student_after else "teacher"
    with autocast(run.bf16):
        if feedback == "teacher":
            batch, targets = teacher_batch(
                exs,
                run.data.sim,
                run.tokenizer,
                model.config,
                cfg.train_max_steps,
                env_drop=cfg.env_drop,
                rng=rng,
            )
            loss = model(batch, targets)["loss"]
        else:
            loss = student_loss(
                model,
                exs,
                run.data.sim,
                run.tokenizer,
                feedback,
                cfg.train_max_steps,
                rng,
                env_drop=cfg.env_drop,
            )
    run.opt.zero_grad(set_to_none=True)
    loss.float().backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
    run.opt.step()
    return float(loss.detach())


def _loop(run: _Run) -> int:
    """Train from the trainer's iteration to ``iters`` (or the time limit), validating every
    ``val_every``; returns the iterations done."""
    from tqdm import tqdm

    cfg, trainer = run.cfg, run.trainer
    bar = tqdm(
        range(trainer["iter"], cfg.iters),
        initial=trainer["iter"],
        total=cfg.iters,
        disable=run.quiet,
        desc="train",
        file=sys.stderr,
    )
    ema, done_it = trainer.get("loss_ema"), trainer["iter"]  # the logged loss average goes on after a resume
    base_lrs = [cfg.encoder_lr or cfg.lr, cfg.lr]  # (encoder, rest), as the param groups
    watch = RateWatch("train", cfg.tuned_step_s, cfg.time_limit_min, cfg.iters, after=20)
    for it in bar:
        t0 = time.time()
        lv = _step(run, it, base_lrs)
        if not run.quiet:
            watch.tick(time.time() - t0)
        ema = lv if ema is None else 0.95 * ema + 0.05 * lv
        trainer["loss_ema"] = ema
        bar.set_postfix(loss=f"{ema:.3f}")
        done_it = it + 1
        trainer.setdefault("losses", []).append(round(lv, 4))
        if done_it % cfg.val_every == 0 or done_it == cfg.iters:
            _validate(run, done_it, ema)
        if cfg.time_limit_min > 0 and time.time() - run.t_start > 60 * cfg.time_limit_min:
            if done_it % cfg.val_every:
                _validate(run, done_it, ema)
            break
    bar.close()
    if not trainer["history"] or trainer["history"][-1]["iter"] != done_it:
        _validate(run, done_it, ema if ema is not None else float("nan"))
    return done_it


def train(cfg: NavigatorTrainConfig, data_dir: Path, out: Path, quiet: bool = False) -> dict:
    """Run (or resume) a training run; returns the summary written to ``OUT/summary.json``."""
    from agents.text import load_tokenizer

    _check(cfg)
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    resume = open_run(out, cfg, _RESUMABLE)
    t_start = time.time()
    data = _load_data(cfg, data_dir, out)
    tokenizer = load_tokenizer()
    model, opt, trainer = _model_and_optimizer(cfg, data, tokenizer, out / "last", resume)
    extra = {"features_tsv": cfg.features_tsv, "train_config": config_to_dict(cfg)}
    bf16 = log_precision(cfg.bf16, "navigator training", quiet)
    run = _Run(cfg, data_dir, out, data, model, tokenizer, opt, trainer, extra, t_start, quiet, bf16)
    counts = {k: len(v) for k, v in data.pools.items()}
    if not quiet:
        print(
            f"navigator training: {counts} examples, val {len(data.val)} / test {len(data.test)} NDH instances "
            f"({len(data.held)} held-out houses), {sum(p.numel() for p in model.parameters()) / 1e6:.1f}M parameters"
            + (f", resuming at iteration {trainer['iter']}" if resume else ""),
            file=sys.stderr,
        )
    if resume:  # as the killed run left off: its random state, its log up to its last checkpoint
        set_rng_state(trainer.get("rng"))
        trim_jsonl(out / "log.jsonl", "iter", trainer["iter"])
    done_it = _loop(run)
    summary = {
        "iters": done_it,
        "best_val_gp": trainer["best_gp"],
        "best": str(out / "best"),
        "last": str(out / "last"),
        "test_ndh": str(out / "splits" / "ndh_test.json"),
        "examples": counts,
        "seconds": round(time.time() - t_start, 1),
        "first_losses": trainer.get("losses", [])[:10],
        "last_losses": trainer.get("losses", [])[-10:],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def main(args: argparse.Namespace) -> int:
    """The ``gameplay train navigator`` command."""
    if getattr(args, "show_config", False):
        print(describe_config(VisitronConfig))
        print(describe_config(NavigatorTrainConfig))
        return 0
    if not getattr(args, "out", None):
        print("gameplay train navigator: --out DIR is required", file=sys.stderr)
        return 2
    cfg = load_config(NavigatorTrainConfig, args.config, getattr(args, "overrides", None))
    with claim_out(args.out, "navigator"):
        summary = train(cfg, default_data_dir(getattr(args, "data", None)), Path(args.out))
    print(json.dumps(summary))
    return 0
