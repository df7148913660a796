"""``gameplay train pretrain --config FILE [--data DIR] --out DIR``: navigation pre-training of the
VISITRON encoder (Section 4.1 of the paper) with its three objectives, each switchable in the config:

* masked language modelling (``mlm``): word tokens masked with probability 0.15 (80 % [MASK], 10 %
  random, 10 % kept), predicted over the WordPiece vocabulary (decoder tied to the word embeddings);
* masked object-tag prediction (``tags``): whole object tags masked with probability 0.15, predicted by
  a feed-forward head over the 81 object classes (:data:`scenarios.features.OBJECT_VOCAB`), not the
  word vocabulary;
* directional grounding (``direction``): the [CLS] state predicts, among the 36 views, the direction of
  the next node on the path (relative to the agent's heading).

The encoder is the navigator's own (:class:`agents.visitron.model.VisitronNavigator`: BERT over Word-Tag-
Image plus the visual projection), built from the same config fields, so the result plugs into
fine-tuning: ``OUT/encoder`` is a BERT checkpoint directory (``config.json``, ``model.safetensors``,
the tokenizer) that ``init`` of the navigator config points at::

    gameplay train pretrain --config agents/configs/pretrain-tiny.yaml --out runs/pretrain
    gameplay train navigator --config agents/configs/navigator-tiny.yaml --set init=runs/pretrain/encoder ...

``OUT/encoder/visual_projection.safetensors`` holds the pretrained visual projection (``vis_proj``),
which the navigator's ``build_model`` loads together with the encoder. Training is resumable
(``OUT/last``: the model, optimizer, schedule, the loss averages and the random state, so that a
run killed and resumed ends with the weights of an uninterrupted one); ``OUT/log.jsonl`` holds the
train and held-out losses (the rows a killed run logged after its last checkpoint are dropped when it
resumes, and logged again).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from agents.checkpoints import append_line, trim_jsonl, write_file, writing_folder
from agents.config import changed_fields, config_to_dict, run_trainer
from agents.rng import rng_state, set_rng_state
from agents.visitron.features import N_VIEWS
from agents.visitron.model import VISUAL_PROJECTION, VisitronConfig, VisitronNavigator, build_model
from agents.visitron.pretrain_data import (
    TAG_CLASSES,
    PretrainBatch,
    PretrainTuple,
    pretrain_batch,
    source_counts,
)
from scenarios.errors import ScenarioError

__all__ = [
    "PretrainConfig",
    "PretrainModel",
    "build_tuples",
    "train",
    "main",
    "save_encoder",
    "OBJECTIVES",
]

OBJECTIVES = ("mlm", "tags", "direction")


@dataclass
class PretrainConfig(VisitronConfig):
    """Pre-training run of the encoder (the model fields are :class:`VisitronConfig`'s; only the encoder
    ones matter here, and they must equal the navigator config that starts from the result)."""

    mlm: bool = True
    "masked language modelling over the word vocabulary"
    tags: bool = True
    "masked object-tag prediction over the 81 object classes"
    direction: bool = True
    "directional grounding: [CLS] predicts the view of the next node"
    mask_prob: float = 0.15
    "probability that a word token (MLM) or an object tag is masked"
    mlm_vocab: str = "corpus"
    "MLM output classes: 'full' (the whole WordPiece vocabulary) or 'corpus' (the word ids of the training tuples: the same loss over the words that occur, at a fraction of the cost)"
    ndh: str = "ndh/val_seen.json"
    "NDH file (relative to the data directory); only its training houses are used (same split as the navigator); empty = none"
    test_fraction: float = 0.33
    "held-out test houses of the split (as in the navigator config)"
    val_fraction: float = 0.15
    "validation houses of the split (as in the navigator config); their tuples give the held-out losses"
    split_seed: int = 0
    "seed of the house split (as in the navigator config)"
    r2r: str = "r2r/R2R_train.json"
    "R2R file (paths in held-out houses are dropped); empty = none"
    r2r_max_paths: int = 1500
    "R2R paths used (drawn with the seed; 0 = all)"
    procedural_houses: int = 20
    "procedural houses whose scripted games give tuples (0 = none)"
    procedural_seed: int = 1
    "SEED of procedural:N:SEED"
    iters: int = 400
    "optimizer steps"
    batch_size: int = 32
    "tuples per step"
    lr: float = 5e-4
    "AdamW learning rate (peak, after a linear warm-up; linear decay to 0)"
    warmup: float = 0.05
    "fraction of the steps for the warm-up"
    weight_decay: float = 0.05
    "AdamW weight decay"
    grad_clip: float = 5.0
    "gradient norm clipping"
    eval_every: int = 100
    "steps between held-out evaluations and checkpoints"
    eval_batches: int = 4
    "held-out batches per evaluation (fixed masks)"
    threads: int = 0
    "torch threads (0 = torch's default)"
    seed: int = 0
    "seed of the model init, the R2R draw, the batches and the masks"
    time_limit_min: float = 0.0
    "stop (evaluate, save) after this many minutes (0 = no limit)"


class PretrainModel(nn.Module):
    """The navigator's encoder with the three pre-training heads."""

    def __init__(self, nav: VisitronNavigator, mlm_ids: torch.Tensor | None = None):
        super().__init__()
        hsz, vocab = nav.config.hidden_size, nav.config.vocab_size
        self.nav = nav
        ids = torch.arange(vocab) if mlm_ids is None else torch.as_tensor(mlm_ids, dtype=torch.long).unique()
        lookup = torch.full((vocab,), -100, dtype=torch.long)
        lookup[ids] = torch.arange(len(ids))
        self.register_buffer("mlm_ids", ids)  # (K,) word ids the MLM decoder scores
        self.register_buffer("mlm_lookup", lookup)  # (V,) word id -> class, -100 outside
        self.mlm_transform = nn.Sequential(nn.Linear(hsz, hsz), nn.GELU(), nn.LayerNorm(hsz, eps=1e-12))
        self.mlm_bias = nn.Parameter(torch.zeros(len(ids)))
        self.tag_head = nn.Sequential(
            nn.Linear(hsz, hsz), nn.GELU(), nn.LayerNorm(hsz, eps=1e-12), nn.Linear(hsz, len(TAG_CLASSES))
        )
        self.dir_head = nn.Sequential(nn.Linear(hsz, hsz), nn.Tanh(), nn.Linear(hsz, N_VIEWS))

    def encoder_parameters(self) -> list[nn.Parameter]:
        """The parameters that transfer to the navigator (BERT and the visual projection)."""
        return list(self.nav.bert.parameters()) + list(self.nav.vis_proj.parameters())

    def forward(
        self, batch: PretrainBatch, objectives: tuple[str, ...] = OBJECTIVES
    ) -> dict[str, torch.Tensor]:
        """Losses (mean cross-entropy) of the enabled objectives, and their ``*_acc`` accuracies."""
        enc = self.nav.encode(batch.encoder)
        n_text = batch.encoder.input_ids.shape[1]
        text = enc.hidden[:, :n_text]  # (B, L, H) text + tags (the 36 visual tokens follow)
        out: dict[str, torch.Tensor] = {}
        if "mlm" in objectives:
            y_all = self.mlm_lookup[batch.mlm_labels.clamp(min=0)].masked_fill(batch.mlm_labels < 0, -100)
            sel = y_all >= 0  # (B, L) masked words the decoder scores
            if sel.any():
                h = self.mlm_transform(text[sel])  # (M, H)
                weight = self.nav.bert.embeddings.word_embeddings.weight[self.mlm_ids]  # (K, H) tied decoder
                logits = F.linear(h, weight, self.mlm_bias)  # (M, K)
                y = y_all[sel]
                out["mlm"] = F.cross_entropy(logits.float(), y)
                out["mlm_acc"] = (logits.argmax(-1) == y).float().mean()
        if "tags" in objectives:
            sel = batch.tag_labels >= 0
            if sel.any():
                logits = self.tag_head(text[sel])  # (M, 81)
                y = batch.tag_labels[sel]
                out["tags"] = F.cross_entropy(logits.float(), y)
                out["tags_acc"] = (logits.argmax(-1) == y).float().mean()
        if "direction" in objectives:
            logits = self.dir_head(enc.cls)  # (B, 36)
            out["direction"] = F.cross_entropy(logits.float(), batch.direction)
            out["direction_acc"] = (logits.argmax(-1) == batch.direction).float().mean()
        return out


def enabled(cfg: PretrainConfig) -> tuple[str, ...]:
    """The objectives switched on in ``cfg``."""
    return tuple(o for o in OBJECTIVES if getattr(cfg, o))


# ----------------------------------------------------------------------------- data
def build_tuples(
    cfg: PretrainConfig, data_dir: Path
) -> tuple[list[PretrainTuple], list[PretrainTuple], Any, dict]:
    """(training tuples, held-out tuples of the validation houses, feature store, info).

    Training: NDH games of the training houses, R2R paths outside the validation and test houses,
    procedural games. Held-out: NDH games of the validation houses (test houses are never read).
    """
    from agents.visitron.data import Simulator
    from agents.visitron.eval import load_scenes
    from agents.visitron.pretrain_data import ndh_tuples, procedural_tuples, r2r_tuples
    from agents.visitron.train import split_ndh
    from scenarios.datasets import read_r2r, reconstruct_games

    train_g: list = []
    val_g: list = []
    held: set[str] = set()
    if cfg.ndh:
        train_i, val_i, test_i = split_ndh(
            data_dir / cfg.ndh, cfg.test_fraction, cfg.val_fraction, cfg.split_seed
        )
        held = {i.scan for i in val_i} | {i.scan for i in test_i}
        train_g, val_g = reconstruct_games(train_i), reconstruct_games(val_i)
    paths = []
    if cfg.r2r:
        paths = [p for p in read_r2r(data_dir / cfg.r2r) if p.scan not in held]
        if cfg.r2r_max_paths and len(paths) > cfg.r2r_max_paths:
            rng = np.random.default_rng(cfg.seed)
            paths = [paths[int(k)] for k in sorted(rng.choice(len(paths), cfg.r2r_max_paths, replace=False))]
    scans = [g.scan for g in train_g + val_g] + [p.scan for p in paths]
    scenes = load_scenes(data_dir, scans)
    proc: list[PretrainTuple] = []
    if cfg.procedural_houses > 0:
        proc, pscenes = procedural_tuples(cfg.procedural_houses, cfg.procedural_seed)
        scenes.update(pscenes)
    sim = Simulator(scenes)
    train = ndh_tuples(train_g, sim) + r2r_tuples(paths, sim, seed=cfg.seed) + proc
    val = ndh_tuples(val_g, sim)
    assert not held & {t.scan for t in train}, "a held-out house leaked into pre-training"
    info = {
        "train": dict(source_counts(train)),
        "heldout": len(val),
        "heldout_houses": sorted({g.scan for g in val_g}),
    }
    return train, val, sim.features, info


def corpus_word_ids(tuples: list[PretrainTuple], tokenizer: Any, cfg: VisitronConfig) -> torch.Tensor:
    """(K,) the word ids (target, question and answer tokens) of the tuples' texts, sorted."""
    from agents.visitron.features import SEG_ANSWER, SEG_QUESTION, SEG_TARGET, build_text

    seen: set[int] = set()
    for key in {(t.target, t.dialog) for t in tuples}:
        ids, _, segs = build_text(tokenizer, key[0], key[1], (), cfg.max_text_tokens, cfg.max_tag_tokens)
        seen.update(i for i, s in zip(ids, segs) if s in (SEG_TARGET, SEG_QUESTION, SEG_ANSWER))
    return torch.tensor(sorted(seen), dtype=torch.long)


# ----------------------------------------------------------------------------- checkpoints
def save_encoder(model: PretrainModel, tokenizer: Any, path: Path, info: dict) -> Path:
    """Write the encoder as a BERT checkpoint directory (``init`` of a navigator config) plus the
    visual projection and ``pretrain_info.json``, through a temporary folder."""
    from safetensors.torch import save_file

    with writing_folder(path) as tmp:
        model.nav.bert.save_pretrained(str(tmp))
        tokenizer.save_pretrained(str(tmp))
        vis = {k: v.detach().contiguous().cpu() for k, v in model.nav.vis_proj.state_dict().items()}
        save_file(vis, str(tmp / VISUAL_PROJECTION), metadata={"format": "pt"})
        (tmp / "pretrain_info.json").write_text(json.dumps(info, indent=2) + "\n")
    return path


def _log(out: Path, row: dict) -> None:
    append_line(out / "log.jsonl", json.dumps(row))


@torch.no_grad()
def _evaluate(
    model: PretrainModel, batches: list[PretrainBatch], objectives: tuple[str, ...]
) -> dict[str, float]:
    model.eval()
    sums: dict[str, list[float]] = {}
    for b in batches:
        for k, v in model(b, objectives).items():
            sums.setdefault(k, []).append(float(v))
    model.train()
    return {k: round(float(np.mean(v)), 4) for k, v in sums.items()}


# ----------------------------------------------------------------------------- training
@dataclass
class _Run:
    """A pre-training run in progress."""

    cfg: PretrainConfig
    out: Path
    objectives: tuple[str, ...]
    train_t: list[PretrainTuple]
    features: Any
    tokenizer: Any
    model: PretrainModel
    params: list[nn.Parameter]
    opt: torch.optim.Optimizer
    sched: Any
    trainer: dict[str, Any]
    val_batches: list[PretrainBatch]
    run_info: dict[str, Any]
    t0: float
    quiet: bool
    tag_cache: dict[str, int] = dataclasses.field(default_factory=dict)


def _open_run(cfg: PretrainConfig, out: Path) -> bool:
    """Write ``OUT/pretrain_config.json``; True when ``OUT/last`` resumes (with the same config)."""
    out.mkdir(parents=True, exist_ok=True)
    saved_cfg, last = out / "pretrain_config.json", out / "last"
    resume = (last / "trainer_state.pt").is_file()
    diff = changed_fields(json.loads(saved_cfg.read_text()), cfg) if resume and saved_cfg.is_file() else []
    if diff:
        raise ScenarioError(
            f"{out} holds a run with a different config ({saved_cfg}: {', '.join(diff)} differ); use another --out"
        )
    write_file(saved_cfg, json.dumps(config_to_dict(cfg), indent=2) + "\n")
    return resume


def _model_and_optimizer(
    cfg: PretrainConfig, train_t: list[PretrainTuple], features: Any, tokenizer: Any
) -> tuple[PretrainModel, list[nn.Parameter], torch.optim.Optimizer, Any]:
    """The encoder with its heads (seeded), AdamW over the encoder and heads, the warm-up/decay schedule."""
    model_fields = {f.name for f in dataclasses.fields(VisitronConfig)}
    mcfg = VisitronConfig(**{k: v for k, v in config_to_dict(cfg).items() if k in model_fields})
    if int(features.dim) != mcfg.feature_dim:
        mcfg = dataclasses.replace(mcfg, feature_dim=int(features.dim))
    if cfg.mlm_vocab not in ("full", "corpus"):
        raise ScenarioError(f"mlm_vocab must be 'full' or 'corpus', not {cfg.mlm_vocab!r}")
    mlm_ids = corpus_word_ids(train_t, tokenizer, mcfg) if cfg.mlm_vocab == "corpus" else None
    torch.manual_seed(cfg.seed)
    model = PretrainModel(build_model(mcfg, tokenizer), mlm_ids)
    params = model.encoder_parameters() + [p for n, p in model.named_parameters() if not n.startswith("nav.")]
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    warm = max(1, int(cfg.warmup * cfg.iters))
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: min((s + 1) / warm, max(0.0, (cfg.iters - s) / max(1, cfg.iters - warm)))
    )
    return model, params, opt, sched


def _resume(
    out: Path, model: PretrainModel, opt: torch.optim.Optimizer, sched: Any
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Load the model, optimizer and schedule of ``OUT/last``; returns its trainer state and the random
    state to restore before the next step (None from a checkpoint written before it was saved)."""
    state = torch.load(out / "last" / "trainer_state.pt", weights_only=False)
    model.load_state_dict(state["model"])
    opt.load_state_dict(state["optimizer"])
    sched.load_state_dict(state["scheduler"])
    return state["trainer"], state.get("rng")


def _checkpoint(run: _Run, it: int, ema: dict[str, float]) -> None:
    """Held-out losses, then ``OUT/encoder`` (what the navigator starts from) and ``OUT/last``
    (resumable), in that order: a run killed between the two resumes from the previous ``last`` and
    writes ``encoder`` again."""
    from tqdm import tqdm

    model, trainer, last = run.model, run.trainer, run.out / "last"
    ev = _evaluate(model, run.val_batches, run.objectives) if run.val_batches else {}
    row = {
        "iter": it,
        "elapsed_s": round(time.time() - run.t0, 1),
        **{f"train_{k}": round(v, 4) for k, v in ema.items()},
    }
    row.update({f"heldout_{k}": v for k, v in ev.items()})
    trainer["history"].append(row)
    trainer["iter"] = it
    trainer["ema"] = dict(ema)
    _log(run.out, row)
    save_encoder(
        model, run.tokenizer, run.out / "encoder", {**run.run_info, "iter": it, "history": trainer["history"]}
    )
    state = {
        "model": model.state_dict(),
        "optimizer": run.opt.state_dict(),
        "scheduler": run.sched.state_dict(),
        "trainer": trainer,
        "rng": rng_state(),
    }
    with writing_folder(last) as tmp:
        torch.save(state, tmp / "trainer_state.pt")
    if not run.quiet:
        tqdm.write(
            f"step {it}: " + ", ".join(f"{k} {v:.3f}" for k, v in row.items() if k.startswith("heldout_")),
            file=sys.stderr,
        )


def _step(run: _Run, it: int, ema: dict[str, float]) -> dict[str, torch.Tensor]:
    """One optimizer step on the batch of step ``it`` (its draws and masks seeded by it); updates ``ema``."""
    cfg, model, objectives = run.cfg, run.model, run.objectives
    rng = np.random.default_rng([cfg.seed, it])
    idx = rng.integers(len(run.train_t), size=cfg.batch_size)
    batch = pretrain_batch([run.train_t[int(i)] for i in idx], run.tokenizer, model.nav.config, run.features, rng, cfg.mlm, cfg.tags, cfg.mask_prob, run.tag_cache)  # fmt: skip
    losses = model(batch, objectives)
    loss = sum(losses[o] for o in objectives if o in losses)
    run.opt.zero_grad(set_to_none=True)
    loss.backward()  # type: ignore[union-attr]
    torch.nn.utils.clip_grad_norm_(run.params, cfg.grad_clip)
    run.opt.step()
    run.sched.step()
    for k, v in losses.items():
        v = float(v.detach())
        ema[k] = v if k not in ema else 0.95 * ema[k] + 0.05 * v
    run.trainer["losses"].append({o: round(float(losses[o].detach()), 4) for o in objectives if o in losses})
    return losses


def _loop(run: _Run) -> int:
    """Train to ``iters`` (or the time limit), checkpointing every ``eval_every``; returns the steps done."""
    from tqdm import tqdm

    cfg, trainer = run.cfg, run.trainer
    bar = tqdm(
        range(trainer["iter"], cfg.iters),
        initial=trainer["iter"],
        total=cfg.iters,
        disable=run.quiet,
        desc="pretrain",
        file=sys.stderr,
    )
    ema: dict[str, float] = dict(trainer.get("ema", {}))
    done = trainer["iter"]
    for it in bar:
        _step(run, it, ema)
        bar.set_postfix({o: f"{ema[o]:.2f}" for o in run.objectives if o in ema})
        done = it + 1
        if done % cfg.eval_every == 0 or done == cfg.iters:
            _checkpoint(run, done, ema)
        elif cfg.time_limit_min > 0 and time.time() - run.t0 > 60 * cfg.time_limit_min:
            _checkpoint(run, done, ema)
            break
    bar.close()
    if not (run.out / "encoder").is_dir() or trainer["iter"] != done:
        _checkpoint(run, done, ema)
    return done


def train(cfg: PretrainConfig, data_dir: Path, out: Path, quiet: bool = False) -> dict:
    """Run (or resume) pre-training; returns the summary written to ``OUT/summary.json``."""
    from agents.text import load_tokenizer

    objectives = enabled(cfg)
    if not objectives:
        raise ScenarioError("pre-training needs at least one objective: set mlm, tags or direction to true")
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    resume = _open_run(cfg, out)
    t0 = time.time()
    train_t, val_t, features, info = build_tuples(cfg, data_dir)
    if not train_t:
        raise ScenarioError("no pre-training tuples: every source is empty")
    tokenizer = load_tokenizer()
    model, params, opt, sched = _model_and_optimizer(cfg, train_t, features, tokenizer)
    trainer: dict[str, Any] = {"iter": 0, "history": [], "losses": []}
    saved_rng = None
    if resume:
        trainer, saved_rng = _resume(out, model, opt, sched)
        trim_jsonl(out / "log.jsonl", "iter", trainer["iter"])  # rows after the checkpoint come again
    model.train()
    tag_cache: dict[str, int] = {}
    erng = np.random.default_rng([cfg.seed, 999])
    val_batches = [
        pretrain_batch(val_t[k :: cfg.eval_batches][:64], tokenizer, model.nav.config, features, erng, cfg.mlm, cfg.tags, cfg.mask_prob, tag_cache)
        for k in range(cfg.eval_batches)
        if val_t[k :: cfg.eval_batches]
    ]  # fmt: skip
    run_info = {"objectives": list(objectives), "tuples": info, "config": config_to_dict(cfg)}
    run = _Run(
        cfg, out, objectives, train_t, features, tokenizer, model, params, opt, sched, trainer,
        val_batches, run_info, t0, quiet, tag_cache,
    )  # fmt: skip
    if not quiet:
        print(
            f"pre-training {'+'.join(objectives)}: {info['train']} tuples, {info['heldout']} held-out, "
            f"{sum(p.numel() for p in model.encoder_parameters()) / 1e6:.1f}M encoder parameters"
            + (f", resuming at step {trainer['iter']}" if resume else ""),
            file=sys.stderr,
        )
    if trainer["iter"] == 0 and not trainer["history"]:
        row = {
            "iter": 0,
            "elapsed_s": 0.0,
            **{f"heldout_{k}": v for k, v in _evaluate(model, val_batches, objectives).items()},
        }
        trainer["history"].append(row)
        _log(out, row)
    set_rng_state(saved_rng)  # the draws go on as the run that wrote OUT/last would have made them
    done = _loop(run)
    hist = trainer["history"]
    summary = {
        "iters": done,
        "objectives": list(objectives),
        "encoder": str(out / "encoder"),
        "tuples": info["train"],
        "heldout_first": {k: v for k, v in hist[0].items() if k.startswith("heldout_")},
        "heldout_last": {k: v for k, v in hist[-1].items() if k.startswith("heldout_")},
        "seconds": round(time.time() - t0, 1),
    }
    write_file(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def main(args: argparse.Namespace) -> int:
    """The ``gameplay train pretrain`` command."""
    return run_trainer(args, PretrainConfig, "pretrain", train)
