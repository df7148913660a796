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
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from agents.config import config_to_dict, describe_config, load_config
from agents.visitron import (
    DecoderState,
    VisitMemory,
    VisitronNavigator,
    build_text,
    collate_text,
    featurize_steps,
    tags_of,
    visited_flags,
    visual_tokens,
)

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


class GameplayHeads(nn.Module):
    """Value baseline and (optional) ask logit, both linear on the decoder's attended state h~ (D)."""

    def __init__(self, d: int):
        super().__init__()
        self.value = nn.Linear(d, 1)
        self.ask = nn.Linear(d, 1)
        nn.init.zeros_(self.ask.weight)
        nn.init.constant_(self.ask.bias, -1.0)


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


class _Slot:
    """One episode in flight: its GameState (``env``), the navigator's decoder state and its trajectory."""

    def __init__(self, env: Any):
        self.env = env
        self.key: tuple[str, str] | None = None
        self.context: torch.Tensor | None = None  # (S, D) encoder output projected, no grad
        self.h: torch.Tensor | None = None  # (D,)
        self.c: torch.Tensor | None = None  # (D,)
        self.prev: torch.Tensor | None = None
        self.memory = VisitMemory()  # places visited (read when the model has visited_channel)
        self.logps: list[torch.Tensor] = []  # per decision: log-prob of the sampled action
        self.values: list[torch.Tensor] = []
        self.ents: list[torch.Tensor] = []
        self.imit: list[torch.Tensor] = []  # per move: cross-entropy to the oracle
        self.rewards: list[float] = []
        self.total = 0.0


def _encode(model: VisitronNavigator, tok: Any, slots: list[_Slot], obs: list[dict]) -> None:
    """Encode (no grad) the slots whose (target, dialog) changed; a new episode starts from [CLS]."""
    cfg = model.config
    todo = []
    for i, (s, o) in enumerate(zip(slots, obs)):
        key = (str(o.get("target", "")), str(o.get("dialog", "")))
        if s.key != key:
            todo.append((i, key))
    if not todo:
        return
    items, vis = [], []
    for i, key in todo:
        o = obs[i]
        items.append(
            build_text(
                tok, key[0], key[1], tags_of(str(o.get("tags", ""))), cfg.max_text_tokens, cfg.max_tag_tokens
            )
        )
        st = np.asarray(o["state"], dtype=np.float64)
        vis.append(visual_tokens(o["observation"], float(st[2]), float(st[3]), key[0], cfg.target_channel))
    with torch.no_grad():
        enc = model.encode(collate_text(items, vis))
        init = model.init_state(enc)
    for j, (i, key) in enumerate(todo):
        s = slots[i]
        m = enc.mask[j]
        s.key, s.context = key, enc.context[j][m]
        if s.h is None:
            s.h, s.c, s.prev = init.h[j], init.c[j], init.prev[j]


def play_batch(
    model: VisitronNavigator,
    tok: Any,
    heads: GameplayHeads | None,
    partners: dict[str, Any],
    games: Any,
    features: Any,
    rules: Any,
    episodes: Sequence[tuple[int, int]],
    rng: torch.Generator | None,
    learn_asking: bool = False,
    train: bool = False,
) -> list[_Slot]:
    """Play ``episodes`` ((game index, seed)) in lockstep; the navigator samples with ``rng`` (argmax
    when None) and asks with ``heads.ask`` when ``learn_asking``. With ``train`` the decisions keep
    their autograd graph (log-probs, values, entropies, imitation terms) for the A2C loss; returns
    the finished slots in input order."""
    from gameplay.state import ASK, GameState

    slots = []
    for g, _ in episodes:
        game = games.games[g]
        slots.append(_Slot(GameState(games.scene(game), game, rules, features)))
    for p in {id(p): p for p in partners.values()}.values():
        p.reset([seed for _, seed in episodes], list(range(len(episodes))))
    from gameplay.env import raw_env

    obs_of = raw_env.observe  # reuse the env's observation builder on a light adapter
    adapters = [_ObsAdapter(s.env, features, rules) for s in slots]
    grad = torch.enable_grad() if train else torch.no_grad()
    with grad:
        while True:
            live = [i for i, s in enumerate(slots) if not s.env.done]
            if not live:
                break
            by: dict[str, list[int]] = {}
            for i in live:
                by.setdefault(slots[i].env.current, []).append(i)
            for role in ("questioner", "guide"):
                idx = by.get(role, [])
                if idx:
                    obs = [obs_of(adapters[i], role) for i in idx]
                    acts = partners[role].act(obs, [{} for _ in idx], idx)
                    for i, a in zip(idx, acts):
                        _reward(slots[i], slots[i].env.apply(a))
            idx = by.get("navigator", [])
            if idx:
                nav_obs = [obs_of(adapters[i], "navigator") for i in idx]
                _navigate(model, tok, heads, [slots[i] for i in idx], nav_obs, rng, learn_asking, train, ASK)
    return slots


def _reward(s: _Slot, r: float) -> None:
    """Credit a reward to the slot's last decision (before any decision: to the total only)."""
    s.total += r
    if s.rewards:
        s.rewards[-1] += r


def _navigate(
    model: VisitronNavigator,
    tok: Any,
    heads: GameplayHeads | None,
    slots: list[_Slot],
    obs: list[dict],
    rng: torch.Generator | None,
    learn_asking: bool,
    train: bool,
    ask_action: int,
) -> None:
    """One batched decoder step for the slots whose navigator acts: ask, or sample and apply a move."""
    model.train(False)
    _encode(model, tok, slots, obs)
    b = len(slots)
    n_s = max(s.context.shape[0] for s in slots)
    d = slots[0].context.shape[1]
    ctx = torch.zeros((b, n_s, d))
    cmask = torch.zeros((b, n_s), dtype=torch.bool)
    for i, s in enumerate(slots):
        ctx[i, : s.context.shape[0]], cmask[i, : s.context.shape[0]] = s.context, True
    state = DecoderState(
        h=torch.stack([s.h for s in slots]),
        c=torch.stack([s.c for s in slots]),
        prev=torch.stack([s.prev for s in slots]),
    )
    cfg = model.config
    mems = [s.memory for s in slots] if cfg.visited_channel else None
    step = featurize_steps(
        obs, cfg.action_space, use_target=cfg.target_channel, visited=visited_flags(mems, obs)
    ).to_torch()
    out = model.decode_step(ctx, cmask, step, state)
    logp = torch.log_softmax(out.logits, dim=-1)  # (B, A)
    probs = logp.exp()
    value = heads.value(out.attended).squeeze(-1) if train else None  # (B,)
    ask = torch.zeros(b, dtype=torch.bool)
    if learn_asking and heads is not None:
        can = torch.tensor([bool(o["action_mask"][ask_action]) for o in obs])
        if can.any():
            a_logit = heads.ask(out.attended).squeeze(-1)  # (B,)
            p_ask = torch.sigmoid(a_logit)
            u = torch.rand(b, generator=rng) if rng is not None else torch.full((b,), 0.5)
            ask = can & (u < p_ask.detach())
            for i, s in enumerate(slots if train else []):
                if can[i]:
                    lp = F.logsigmoid(a_logit[i]) if ask[i] else F.logsigmoid(-a_logit[i])
                    ent = -(p_ask[i] * F.logsigmoid(a_logit[i]) + (1 - p_ask[i]) * F.logsigmoid(-a_logit[i]))
                    s.logps.append(lp)
                    s.values.append(value[i])
                    s.ents.append(ent)
                    s.rewards.append(0.0)
    if rng is not None:
        acts = torch.multinomial(probs.detach(), 1, generator=rng).squeeze(1)  # (B,)
    else:
        acts = probs.argmax(dim=1)
    prev = model.next_prev(step, acts)
    for i, s in enumerate(slots):
        if ask[i]:  # the move is re-decided after the answer, from the same decoder state
            _reward(s, s.env.apply(ask_action))
            continue
        if train:
            oracle = int(s.env.oracle_action())
            s.logps.append(logp[i, acts[i]])
            s.values.append(value[i])
            s.ents.append(-(probs[i] * logp[i].clamp(min=-30)).sum())
            if 0 <= oracle < logp.shape[1] and oracle != ask_action and bool(step.mask[i, oracle]):
                s.imit.append(-logp[i, oracle])
            s.rewards.append(0.0)
            s.h, s.c, s.prev = out.state.h[i], out.state.c[i], prev[i]
        else:
            s.h, s.c, s.prev = out.state.h[i].detach(), out.state.c[i].detach(), prev[i].detach()
        if mems is not None:
            s.memory.moved(obs[i], int(acts[i]))
        _reward(s, s.env.apply(int(acts[i])))


class _ObsAdapter:
    """Just enough of :class:`gameplay.env.raw_env` for its ``observe`` to run on a bare GameState
    (relies on raw_env's private caches and helpers: keep in step with gameplay/env.py)."""

    def __init__(self, state: Any, features: Any, rules: Any):
        self.state = state
        self.features = features
        self.config = rules
        self._cache: dict = {}
        self._guide_cache: dict = {}

    def _guide_numbers(self, st: Any):
        from gameplay.env import raw_env

        return raw_env._guide_numbers(self, st)

    def _guide_obs(self, st: Any):
        from gameplay.env import raw_env

        return raw_env._guide_obs(self, st)


def _metrics(slots: list[_Slot]) -> dict[str, float]:
    recs = [s.env.record() for s in slots]
    gp = [float(r.metrics["gp"]) for r in recs]
    return {
        "gp": float(np.mean(gp)),
        "sr": float(np.mean([float(r.metrics["sr"]) for r in recs])),
        "reward": float(np.mean([s.total for s in slots])),
        "questions": float(np.mean([s.env.turns for s in slots])),
    }


def evaluate_gp(
    model: VisitronNavigator,
    tok: Any,
    partners: dict[str, Any],
    eval_set: tuple[Any, Any, Any],
    seeds: int,
    heads: GameplayHeads | None = None,
    learn_asking: bool = False,
    batch_size: int = 32,
) -> dict[str, float]:
    """Greedy play on every (game, seed) of the held-out set: mean GP, SR, reward and questions."""
    games, features, rules = eval_set
    eps = [(g, 1000 + k) for g in range(len(games.games)) for k in range(seeds)]
    done: list[_Slot] = []
    for i in range(0, len(eps), batch_size):
        batch = eps[i : i + batch_size]
        done += play_batch(model, tok, heads, partners, games, features, rules, batch, None, learn_asking)
    return _metrics(done)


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

    from agents.text import load_tokenizer

    torch.set_num_threads(max(1, cfg.threads))
    out.mkdir(parents=True, exist_ok=True)
    last = out / "last"
    resume = (last / "trainer_state.pt").is_file()
    src = last if resume else Path(navigator)
    model = VisitronNavigator.from_pretrained(src)
    tok = load_tokenizer(str(src))
    heads = load_heads(src, model.config.decoder_hidden)
    for p in model.bert.parameters():
        p.requires_grad_(False)
    for mod in (model.vis_proj, model.ctx_proj, model.h0):
        for p in mod.parameters():
            p.requires_grad_(False)
    dec = [p for p in model.parameters() if p.requires_grad]
    params = dec + list(heads.parameters())
    groups = [{"params": dec, "lr": cfg.lr}, {"params": list(heads.parameters()), "lr": cfg.heads_lr}]
    opt = torch.optim.AdamW(groups, weight_decay=0.0)
    it, best_gp, log_hist = 0, -float("inf"), []
    rng = torch.Generator().manual_seed(cfg.seed)
    if resume:
        st = torch.load(last / "trainer_state.pt", weights_only=False)
        opt.load_state_dict(st["optimizer"])
        it, best_gp = int(st["iter"]), float(st["best_gp"])
        rng.set_state(st["rng"])
    (out / "train_config.json").write_text(
        json.dumps(
            {**config_to_dict(cfg), "navigator": str(navigator), "guide": guide, "questioner": questioner},
            indent=2,
        )
        + "\n"
    )
    partners = make_partners(guide, questioner)
    train_set = _make_games(cfg.train_games, data_dir, cfg)
    eval_set = _make_games(cfg.eval_games, data_dir, cfg)
    n_train = len(train_set[0].games)
    draw = np.random.default_rng([cfg.seed, 17])
    for _ in range(it):  # the same episode draws after a resume
        draw.integers(n_train, size=cfg.batch_size)
        draw.integers(1 << 30, size=cfg.batch_size)
    extra = {"gameplay": {"guide": guide, "questioner": questioner, "source": str(navigator)}}
    log = (out / "log.jsonl").open("a")

    def evaluate(tag: str) -> dict[str, float]:
        m = evaluate_gp(model, tok, partners, eval_set, cfg.eval_seeds, heads, cfg.learn_asking)
        m.update(iter=it, split=tag)
        log.write(json.dumps(m) + "\n")
        log.flush()
        log_hist.append(m)
        return m

    if it == 0:
        before = evaluate("before")
        best_gp = before["gp"]
        _save(model, tok, heads, out / "best", {**extra, "iter": 0, "eval": before})
    t0 = time.time()

    def checkpoint(it: int) -> None:
        """Evaluate on held-out houses, keep the best by GP, and write the resumable ``last``."""
        nonlocal best_gp
        ev = evaluate("eval")
        if ev["gp"] > best_gp:
            best_gp = ev["gp"]
            _save(model, tok, heads, out / "best", {**extra, "iter": it, "eval": ev})
        _save(model, tok, heads, last, {**extra, "iter": it})
        torch.save(
            {"optimizer": opt.state_dict(), "iter": it, "best_gp": best_gp, "rng": rng.get_state()},
            last / "trainer_state.pt",
        )

    bar = tqdm(total=cfg.iters, initial=it, desc="gameplay", disable=not progress, dynamic_ncols=True)
    while it < cfg.iters:
        if cfg.time_limit_min > 0 and time.time() - t0 > 60 * cfg.time_limit_min:
            break
        games_i = draw.integers(n_train, size=cfg.batch_size)
        seeds = draw.integers(1 << 30, size=cfg.batch_size)
        eps = [(int(g), int(s)) for g, s in zip(games_i, seeds)]
        frac = it / max(1, cfg.iters - 1)
        imitation = cfg.imitation_weight + (cfg.imitation_final - cfg.imitation_weight) * frac
        slots = play_batch(model, tok, heads, partners, *train_set, eps, rng, cfg.learn_asking, train=True)
        loss, parts = a2c_loss(slots, cfg, imitation)
        opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(params, cfg.grad_clip)
        opt.step()
        it += 1
        m = _metrics(slots)
        rec = {"iter": it, "split": "train", "loss": loss.item(), **parts, **m}
        log.write(json.dumps(rec) + "\n")
        bar.update(1)
        bar.set_postfix(reward=f"{m['reward']:.2f}", gp=f"{m['gp']:.2f}", q=f"{m['questions']:.1f}")
        if it % cfg.eval_every == 0 or it == cfg.iters:
            checkpoint(it)
    bar.close()
    if not log_hist or log_hist[-1]["iter"] != it:
        checkpoint(it)
    log.close()
    summary = {
        "iters": it,
        "best_gp": best_gp,
        "evals": [e for e in log_hist if e["split"] != "train"],
        "out": str(out),
    }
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
