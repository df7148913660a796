"""``gameplay train gameplay``: fine-tune a VISITRON navigator by playing the game with frozen partners.

Episodes are played in lockstep on bare :class:`gameplay.state.GameState` games (one per slot) with a
frozen, pretrained guide and questioner (called batched each round); the navigator samples its moves
and is trained with A2C: a learned value baseline (a linear head on the decoder's attended state
``h~``), advantages from discounted returns of the env's shared reward (distance reduction, success
bonus, minus ``question_cost`` per question), an entropy bonus, and an optional DAgger-style imitation
term (cross-entropy to the shortest-path oracle's action at the visited states) whose weight decays.

Asking: the game is played in ``regular`` mode by default (a question every ``ask_every`` moves, as
RMM), so the guide's answers shape the navigator's input. With ``learn_asking: true`` the game is in
``general`` mode and a binary ask head (a linear logit on ``h~``) is trained jointly: at each move
where ASK is legal the navigator first samples ask / navigate, asking costs ``question_cost``, and
the policy gradient trades goal progress against questions (sweep ``question_cost``). The ask head is
stored beside the navigator as ``gameplay_heads.safetensors``; ``--navigator visitron:DIR`` loads the
navigator alone (it never asks by itself).

The encoder is frozen (its output is cached per dialog state); the decoder is trained. Outputs under
``--out``: ``last/`` (resumable: checkpoint + ``trainer_state.pt``), ``best/`` (best held-out GP),
``log.jsonl``, ``train_config.json``, ``summary.json``.
"""

from __future__ import annotations

import argparse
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

from agents.checkpoints import resolve_checkpoint
from agents.config import config_to_dict, describe_config, load_config
from agents.finetune.rollout import GameplayHeads, _metrics, _Slot, evaluate_gp, play_batch
from agents.visitron.model import VisitronNavigator

__all__ = [
    "GameplayTrainConfig",
    "GameplayHeads",
    "train",
    "evaluate_gp",
    "play_batch",
    "a2c_loss",
    "make_partners",
    "load_heads",
    "main",
]

HEADS_FILE = "gameplay_heads.safetensors"


@dataclass
class GameplayTrainConfig:
    """Joint fine-tuning of the navigator in game-play (``gameplay train gameplay``)."""

    train_games: str = "procedural:40:11"
    "game-set spec of the training games"
    eval_games: str = "procedural:16:12"
    "game-set spec of the held-out games (other houses) for the periodic evaluation"
    eval_seeds: int = 1
    "episodes per held-out game in the periodic evaluation (seed indices 0..eval_seeds-1)"
    mode: str = "regular"
    "game mode while training: 'regular' (asks every ask_every moves) or 'general' (needs learn_asking)"
    ask_every: int = 4
    "regular mode: moves between questions"
    max_steps: int = 20
    "navigation actions per episode"
    question_cost: float = 0.1
    "reward cost per question (the env's GameConfig.question_cost)"
    learn_asking: bool = False
    "train a binary ask head jointly (general mode; asking is an action that costs question_cost)"
    iters: int = 60
    "updates; each plays batch_size episodes"
    batch_size: int = 16
    "episodes per update (played in lockstep)"
    lr: float = 1e-4
    "AdamW learning rate of the decoder"
    heads_lr: float = 1e-3
    "AdamW learning rate of the value and ask heads (fresh, so faster than the decoder)"
    gamma: float = 0.95
    "discount of the returns"
    value_coef: float = 0.5
    "weight of the value-baseline loss"
    entropy_coef: float = 0.01
    "weight of the entropy bonus"
    imitation_weight: float = 0.5
    "initial weight of the cross-entropy to the oracle's action (DAgger-style); 0 = pure A2C"
    imitation_final: float = 0.1
    "imitation weight at the last update (linear decay)"
    grad_clip: float = 1.0
    "gradient-norm clip"
    eval_every: int = 20
    "updates between held-out evaluations (and best/ checkpoints)"
    seed: int = 0
    "seed of the episode draws and the action sampling"
    threads: int = 2
    "torch CPU threads"
    time_limit_min: float = 0.0
    "stop after this many minutes (0 = no limit); the final evaluation still runs"


# ----------------------------------------------------------------------------- play
def _make_games(spec: str, data_dir: Path | None, cfg: GameplayTrainConfig) -> tuple[Any, Any, Any]:
    """(GameSet, features, GameConfig) for a spec."""
    from gameplay.state import GameConfig
    from scenarios.features import SemanticFeatures
    from scenarios.sets import load_game_set

    games = load_game_set(spec, data_dir)
    rules = GameConfig(
        mode="general" if cfg.learn_asking else cfg.mode,
        ask_every=cfg.ask_every,
        max_steps=cfg.max_steps,
        question_cost=cfg.question_cost,
        max_degree=max(1, games.max_degree),
    )
    return games, SemanticFeatures(games.scenes), rules


# ----------------------------------------------------------------------------- loss
def a2c_loss(
    slots: list[_Slot], cfg: GameplayTrainConfig, imitation: float
) -> tuple[torch.Tensor, dict[str, float]]:
    """Policy-gradient + value + entropy + imitation loss over the episodes' decisions."""
    logps, values, ents, rets, imit = [], [], [], [], []
    for s in slots:
        g = 0.0
        r_out = []
        for r in reversed(s.rewards):
            g = r + cfg.gamma * g
            r_out.append(g)
        rets += reversed(r_out)
        logps += s.logps
        values += s.values
        ents += s.ents
        imit += s.imit
    if not logps:
        z = torch.zeros((), requires_grad=True)
        return z, {}
    lp, v, ent = torch.stack(logps), torch.stack(values), torch.stack(ents)  # (N,)
    ret = torch.tensor(rets, dtype=torch.float32)  # (N,)
    adv = ret - v.detach()
    adv = (adv - adv.mean()) / (adv.std() + 1e-6) if len(adv) > 1 else adv
    pg = -(lp * adv).mean()
    vloss = F.mse_loss(v, ret)
    il = torch.stack(imit).mean() if imit else torch.zeros(())
    loss = pg + cfg.value_coef * vloss - cfg.entropy_coef * ent.mean() + imitation * il
    return loss, {
        "pg": pg.item(),
        "value": vloss.item(),
        "entropy": ent.mean().item(),
        "imitation": il.item(),
    }


# ----------------------------------------------------------------------------- checkpoints
def _save(
    model: VisitronNavigator, tok: Any, heads: GameplayHeads, path: Path, extra: dict[str, Any]
) -> None:
    from safetensors.torch import save_file

    model.save_pretrained(path, tok, extra=extra)
    save_file({k: v.detach().contiguous() for k, v in heads.state_dict().items()}, str(path / HEADS_FILE))


def load_heads(path: str | Path, d: int) -> GameplayHeads:
    """The value/ask heads saved beside a fine-tuned navigator (fresh ones when absent)."""
    from safetensors.torch import load_file

    heads = GameplayHeads(d)
    f = Path(path) / HEADS_FILE
    if f.is_file():
        heads.load_state_dict(load_file(str(f)))
    return heads


def make_partners(guide: str, questioner: str) -> dict[str, Any]:
    """The frozen guide and questioner, by name (``template``, ``seq2seq:DIR``, ``random-answer``...)."""
    from gameplay.policy import resolve

    return {"guide": resolve("guide", guide), "questioner": resolve("questioner", questioner)}


@dataclass
class _Run:
    """A fine-tuning run in progress: the model and heads, their optimizer, the partners and games."""

    cfg: GameplayTrainConfig
    out: Path
    model: VisitronNavigator
    tok: Any
    heads: GameplayHeads
    opt: torch.optim.Optimizer
    rng: torch.Generator
    partners: dict[str, Any]
    train_set: tuple[Any, Any, Any]
    eval_set: tuple[Any, Any, Any]
    extra: dict[str, Any]
    log: Any
    history: list[dict[str, Any]]
    it: int = 0
    best_gp: float = -float("inf")


def _trainable(
    cfg: GameplayTrainConfig, src: Path
) -> tuple[VisitronNavigator, Any, GameplayHeads, torch.optim.Optimizer]:
    """The navigator of ``src`` with its encoder side frozen, its heads, AdamW over decoder and heads."""
    from agents.text import load_tokenizer

    model = VisitronNavigator.from_pretrained(src)
    tok = load_tokenizer(str(src))
    heads = load_heads(src, model.config.decoder_hidden)
    for p in model.bert.parameters():
        p.requires_grad_(False)
    for mod in (model.vis_proj, model.ctx_proj, model.h0):
        for p in mod.parameters():
            p.requires_grad_(False)
    dec = [p for p in model.parameters() if p.requires_grad]
    groups = [{"params": dec, "lr": cfg.lr}, {"params": list(heads.parameters()), "lr": cfg.heads_lr}]
    return model, tok, heads, torch.optim.AdamW(groups, weight_decay=0.0)


def _evaluate(run: _Run, tag: str) -> dict[str, float]:
    """Greedy play on the held-out games, logged."""
    m = evaluate_gp(
        run.model, run.tok, run.partners, run.eval_set, run.cfg.eval_seeds, run.heads, run.cfg.learn_asking
    )
    m.update(iter=run.it, split=tag)
    run.log.write(json.dumps(m) + "\n")
    run.log.flush()
    run.history.append(m)
    return m


def _checkpoint(run: _Run) -> None:
    """Evaluate on held-out houses, keep the best by GP, and write the resumable ``last``."""
    ev = _evaluate(run, "eval")
    if ev["gp"] > run.best_gp:
        run.best_gp = ev["gp"]
        _save(run.model, run.tok, run.heads, run.out / "best", {**run.extra, "iter": run.it, "eval": ev})
    last = run.out / "last"
    _save(run.model, run.tok, run.heads, last, {**run.extra, "iter": run.it})
    torch.save(
        {
            "optimizer": run.opt.state_dict(),
            "iter": run.it,
            "best_gp": run.best_gp,
            "rng": run.rng.get_state(),
        },
        last / "trainer_state.pt",
    )


def _update(run: _Run, draw: np.random.Generator, params: list[nn.Parameter]) -> dict[str, float]:
    """Play one batch of training episodes and take one A2C step; returns the logged record."""
    cfg = run.cfg
    n_train = len(run.train_set[0].games)
    games_i = draw.integers(n_train, size=cfg.batch_size)
    seeds = draw.integers(1 << 30, size=cfg.batch_size)
    eps = [(int(g), int(s)) for g, s in zip(games_i, seeds)]
    frac = run.it / max(1, cfg.iters - 1)
    imitation = cfg.imitation_weight + (cfg.imitation_final - cfg.imitation_weight) * frac
    slots = play_batch(
        run.model,
        run.tok,
        run.heads,
        run.partners,
        *run.train_set,
        eps,
        run.rng,
        cfg.learn_asking,
        train=True,
    )
    loss, parts = a2c_loss(slots, cfg, imitation)
    run.opt.zero_grad()
    loss.backward()
    nn.utils.clip_grad_norm_(params, cfg.grad_clip)
    run.opt.step()
    run.it += 1
    return {"iter": run.it, "split": "train", "loss": loss.item(), **parts, **_metrics(slots)}


def train(
    cfg: GameplayTrainConfig,
    navigator: str | Path,
    guide: str,
    questioner: str,
    out: Path,
    data_dir: Path | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Fine-tune ``navigator`` (a checkpoint dir) with the frozen partners; resumes from ``out/last``."""
    from tqdm import tqdm

    torch.set_num_threads(max(1, cfg.threads))
    out.mkdir(parents=True, exist_ok=True)
    last = out / "last"
    resume = (last / "trainer_state.pt").is_file()
    model, tok, heads, opt = _trainable(cfg, last if resume else resolve_checkpoint(navigator, "navigator"))
    params = [p for p in model.parameters() if p.requires_grad] + list(heads.parameters())
    rng = torch.Generator().manual_seed(cfg.seed)
    run_cfg = {**config_to_dict(cfg), "navigator": str(navigator), "guide": guide, "questioner": questioner}
    extra = {"gameplay": {"guide": guide, "questioner": questioner, "source": str(navigator)}}
    partners = make_partners(guide, questioner)
    train_set = _make_games(cfg.train_games, data_dir, cfg)
    eval_set = _make_games(cfg.eval_games, data_dir, cfg)
    run = _Run(cfg, out, model, tok, heads, opt, rng, partners, train_set, eval_set, extra, None, [])
    if resume:
        st = torch.load(last / "trainer_state.pt", weights_only=False)
        opt.load_state_dict(st["optimizer"])
        run.it, run.best_gp = int(st["iter"]), float(st["best_gp"])
        rng.set_state(st["rng"])
    (out / "train_config.json").write_text(json.dumps(run_cfg, indent=2) + "\n")
    draw = np.random.default_rng([cfg.seed, 17])
    for _ in range(run.it):  # the same episode draws after a resume
        draw.integers(len(train_set[0].games), size=cfg.batch_size)
        draw.integers(1 << 30, size=cfg.batch_size)
    run.log = (out / "log.jsonl").open("a")
    if run.it == 0:
        before = _evaluate(run, "before")
        run.best_gp = before["gp"]
        _save(model, tok, heads, out / "best", {**extra, "iter": 0, "eval": before})
    t0 = time.time()
    bar = tqdm(total=cfg.iters, initial=run.it, desc="gameplay", disable=not progress, dynamic_ncols=True)
    while run.it < cfg.iters:
        if cfg.time_limit_min > 0 and time.time() - t0 > 60 * cfg.time_limit_min:
            break
        rec = _update(run, draw, params)
        run.log.write(json.dumps(rec) + "\n")
        bar.update(1)
        bar.set_postfix(reward=f"{rec['reward']:.2f}", gp=f"{rec['gp']:.2f}", q=f"{rec['questions']:.1f}")
        if run.it % cfg.eval_every == 0 or run.it == cfg.iters:
            _checkpoint(run)
    bar.close()
    if not run.history or run.history[-1]["iter"] != run.it:
        _checkpoint(run)
    run.log.close()
    evals = [e for e in run.history if e["split"] != "train"]
    summary = {"iters": run.it, "best_gp": run.best_gp, "evals": evals, "out": str(out)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def main(args: argparse.Namespace) -> int:
    """The ``gameplay train gameplay`` command."""
    if getattr(args, "show_config", False):
        print(describe_config(GameplayTrainConfig))
        return 0
    if not getattr(args, "out", None) or not getattr(args, "navigator", None):
        print("gameplay train gameplay: --navigator DIR and --out DIR are required", file=sys.stderr)
        return 2
    cfg = load_config(GameplayTrainConfig, args.config, getattr(args, "overrides", None))
    nav = str(args.navigator)
    nav = nav.split(":", 1)[1] if nav.startswith("visitron:") else nav
    data = getattr(args, "data", None)
    summary = train(
        cfg,
        nav,
        args.guide or "template",
        getattr(args, "questioner", None) or "template",
        Path(args.out),
        Path(data) if data else None,
    )
    print(
        json.dumps({k: v for k, v in summary.items() if k != "evals"} | {"last_eval": summary["evals"][-1]})
    )
    return 0
