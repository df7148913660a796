"""``gameplay train guide-listener --guide RUN --out DIR``: fine-tune a seq2seq guide from a listener's feedback.

FOAM (Dou & Peng 2022) and RMM update a speaker from what its listener does with its words. Here, one
straight loop of named steps:

1. **inputs** -- the guide run's own cached training examples (``RUN/examples``) in the ``style`` it
   will play in (by default ``human``: R2R instructions and NDH answers), and those of its validation
   houses for validation;
2. **sample** -- ``samples`` answers per input of a batch, drawn from the guide itself (temperature 1,
   no top-p; :meth:`Seq2SeqModel.generate` with its KV cache, every row from its own seed);
3. **reward** -- each answer's listener score (:data:`agents.seq2seq.listener.LISTENERS`: how far the
   scripted follower gets along the look-ahead with it), minus ``kl_coef`` times its log-probability
   ratio to the frozen supervised guide, so that the answers stay close to what it learned from people;
4. **update** -- REINFORCE, with the mean reward of the input's own samples as the baseline;
5. **validate** -- every ``eval_every`` steps: the mean listener score of the greedy answers on the
   validation inputs, and the teacher-forced loss on the human validation answers (how human it still
   sounds). ``DIR/best`` keeps the highest listener score; ``DIR/last`` (with the trainer state) lets a
   rerun resume.

``DIR`` loads as a checkpoint wherever a guide is accepted (``--guide seq2seq:DIR``); it keeps the run's
house split (``train_info``), so ``gameplay eval guide`` scores the same held-out houses.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.checkpoints import append_line, trim_jsonl, write_file
from agents.config import config_to_dict, run_trainer
from agents.seq2seq.data import Example, load_examples
from agents.seq2seq.listener import LISTENERS
from agents.seq2seq.model import Seq2SeqModel, read_checkpoint_meta
from scenarios.errors import ScenarioError

__all__ = ["ListenerConfig", "fit", "main"]


@dataclass
class ListenerConfig:
    """Fine-tuning a seq2seq guide from the listener's feedback."""

    guide: str = ""
    "the supervised guide: a `gameplay train guide` run folder (its examples/ are the inputs)"
    listener: str = "follower"
    "the listener that rewards an answer (agents.seq2seq.listener.LISTENERS)"
    style: str = "human"
    "the style word of the inputs trained on (the style the guide will play in)"
    samples: int = 4
    "answers sampled per input"
    batch_size: int = 16
    "inputs per optimiser step"
    steps: int = 200
    "optimiser steps"
    lr: float = 5e-5
    "AdamW learning rate (constant)"
    kl_coef: float = 0.05
    "weight of the log-probability ratio to the supervised guide in the reward"
    min_tokens: int = 1
    "generate at least this many tokens (as the policy's min_tokens)"
    eval_every: int = 25
    "validate (and write last/) every this many steps, and at the end"
    val_inputs: int = 256
    "validation inputs (the first of the validation houses' examples, in a fixed order)"
    seed: int = 0
    "seed of the batches and the samples"
    threads: int = 1
    "torch CPU threads"


_RUNTIME = ("threads", "eval_every")


def _inputs(run: Path, style: str) -> tuple[list[Example], list[Example], list[Example]]:
    """(training inputs, validation inputs, human validation pairs) from a guide run's cached examples."""
    cache = run / "examples"
    if not (cache / "split.json").is_file():
        raise ScenarioError(f"{run}: not a `gameplay train guide` run folder (no examples/split.json)")
    parts = {p.stem: load_examples(p) for p in sorted(cache.glob("*.jsonl"))}
    keep = lambda names: [e for n in names for e in parts.get(n, []) if e.source.startswith(style + " ")]  # noqa: E731
    train = keep(("human_train", "r2r_train", "scripted_train"))
    val = keep(("human_val", "r2r_val", "scripted_val"))
    if not train:
        raise ScenarioError(f"{run}/examples: no {style!r}-style guide inputs to train on")
    return train, val, parts.get("human_val", [])


def _greedy_score(model: Seq2SeqModel, examples: list[Example], listener: Any, min_tokens: int) -> float:
    """Mean listener score of the greedy answers to ``examples``."""
    scores = []
    for i in range(0, len(examples), 64):
        chunk = examples[i : i + 64]
        said = model.generate(
            [e.source for e in chunk], [e.features for e in chunk], min_new_tokens=min_tokens
        )
        scores += [listener(e.observation["path"], s) for e, s in zip(chunk, said)]
    return float(np.mean(scores)) if scores else float("nan")


def _step_loss(
    model: Seq2SeqModel, ref: Seq2SeqModel, batch: list[Example], cfg: ListenerConfig, rng: torch.Generator
) -> tuple[torch.Tensor, float]:
    """The REINFORCE loss of one batch (sample, reward, baseline) and its mean listener score."""
    from agents.finetune.partners import Said, utterance_logps

    listener = LISTENERS[cfg.listener]
    rows = [e for e in batch for _ in range(cfg.samples)]
    seeds = torch.randint(0, 2**62, (len(rows),), generator=rng).tolist()
    texts, ids = model.generate(  # temperature 1, no top-p: the distribution REINFORCE differentiates
        [e.source for e in rows],
        [e.features for e in rows],
        method="sample",
        top_p=1.0,
        seed=seeds,
        min_new_tokens=cfg.min_tokens,
        return_ids=True,
    )
    said = [Said(e.source, e.features, r, 0.0) for e, r in zip(rows, ids)]
    score = torch.tensor([listener(e.observation["path"], t) for e, t in zip(rows, texts)])  # (B K,)
    logp = utterance_logps(model, said, cfg.min_tokens)  # (B K,) with grad
    with torch.no_grad():
        ref_logp = utterance_logps(ref, said, cfg.min_tokens)
    reward = score - cfg.kl_coef * (logp.detach() - ref_logp)
    r = reward.view(len(batch), cfg.samples)
    adv = (r - r.mean(dim=1, keepdim=True)).flatten()  # baseline: the input's own samples
    return -(adv * logp).mean(), float(score.mean())


def _open(cfg: ListenerConfig, out: Path) -> None:
    from agents.config import changed_fields

    out.mkdir(parents=True, exist_ok=True)
    saved = out / "train_config.json"
    if saved.is_file():
        diff = changed_fields(json.loads(saved.read_text()), cfg, _RUNTIME)
        if diff:
            raise ScenarioError(
                f"{out} was trained with another config (fields {diff} differ): use a new --out"
            )
    write_file(saved, json.dumps(config_to_dict(cfg), indent=2) + "\n")


def fit(cfg: ListenerConfig, data_dir: Path | None, out: Path) -> dict[str, Any]:
    """Fine-tune (or resume) into ``out``; returns the summary (best validation listener score)."""
    from agents.checkpoints import resolve_checkpoint
    from agents.seq2seq.train import _batch_indices, _save, validation_loss

    if cfg.listener not in LISTENERS:
        raise ScenarioError(f"listener: {cfg.listener!r} is not one of {sorted(LISTENERS)}")
    if not cfg.guide:
        raise ScenarioError("gameplay train guide-listener: give the supervised guide run (--guide RUN)")
    torch.set_num_threads(max(1, cfg.threads))
    _open(cfg, out)
    run = Path(cfg.guide).expanduser()
    start_ckpt = resolve_checkpoint(run, "seq2seq")
    train, val, human_val = _inputs(run, cfg.style)
    val = val[: cfg.val_inputs]
    info = dict(read_checkpoint_meta(start_ckpt).get("train_info", {}), listener_tuned_from=str(start_ckpt))
    ref = Seq2SeqModel.from_pretrained(start_ckpt)
    last = out / "last"
    resumed = (last / "trainer_state.pt").is_file()
    model = Seq2SeqModel.from_pretrained(last if resumed else start_ckpt)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=0.0)
    state: dict[str, Any] = {"step": 0, "best": -float("inf")}
    if resumed:
        state = torch.load(last / "trainer_state.pt", weights_only=False)
        opt.load_state_dict(state["optimizer"])
        trim_jsonl(out / "log.jsonl", "step", state["step"])  # rows after the checkpoint come again
    pool = start_ckpt / "train_pairs.jsonl"

    def copy_pool(folder: Path) -> None:
        if pool.is_file():
            (folder / "train_pairs.jsonl").write_text(pool.read_text())

    def save(folder: Path, extra: dict, with_state: bool) -> None:
        _save(
            model,
            folder,
            dict(info, **extra),
            dict(state, optimizer=opt.state_dict()) if with_state else None,
            also=copy_pool,
        )

    listener = LISTENERS[cfg.listener]
    if not resumed:
        state["start_val_score"] = _greedy_score(model, val, listener, cfg.min_tokens)
        state["start_human_val_loss"] = validation_loss(model, human_val)
    scores: list[float] = []
    t0 = time.time()
    for step in range(state["step"], cfg.steps):
        rng = torch.Generator().manual_seed(cfg.seed * 1_000_003 + step)
        batch = [train[i] for i in _batch_indices(len(train), cfg.batch_size, cfg.seed, 0, step)]
        loss, score = _step_loss(model, ref, batch, cfg, rng)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        scores.append(score)
        done = step + 1
        if done % cfg.eval_every == 0 or done == cfg.steps:
            val_score = _greedy_score(model, val, listener, cfg.min_tokens)
            rec = {
                "step": done,
                "train_listener_score": round(float(np.mean(scores[-cfg.eval_every :])), 4),
                "val_listener_score": round(val_score, 4),
                "human_val_loss": round(validation_loss(model, human_val), 4),
                "seconds": round(time.time() - t0, 1),
            }
            append_line(out / "log.jsonl", json.dumps(rec))
            print(f"[guide-listener] {json.dumps(rec)}", file=sys.stderr, flush=True)
            state["step"] = done
            if val_score > state["best"]:
                state["best"] = val_score
                save(out / "best", {"step": done, "val_listener_score": val_score}, False)
            save(last, {"step": done}, True)
    return _write_summary(out, state)


def _write_summary(out: Path, state: dict[str, Any]) -> dict[str, Any]:
    """``OUT/summary.json``: the steps done, the listener score at the start and at its best."""
    summary = {
        "out": str(out),
        "steps": state["step"],
        "start_val_listener_score": state.get("start_val_score"),
        "best_val_listener_score": state["best"],
        "start_human_val_loss": state.get("start_human_val_loss"),
    }
    write_file(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def main(args: Any) -> int:
    """``gameplay train guide-listener``."""
    return run_trainer(args, ListenerConfig, "guide-listener", fit, guide=getattr(args, "guide", None))
