"""Lockstep game-play of the navigator being fine-tuned (:mod:`agents.finetune.train`).

Episodes are bare :class:`gameplay.state.GameState` games, one per slot; the frozen partners are asked
batched each round through the env's own observation builder (:class:`_ObsAdapter`); the navigator
decodes one batched step for the slots whose turn it is and, in training, keeps each decision's
log-probability, value and entropy for the A2C loss.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from agents.visitron.features import (
    VisitMemory,
    build_text,
    collate_text,
    featurize_steps,
    tags_of,
    visited_flags,
    visual_tokens,
)
from agents.visitron.model import DecoderState, VisitronNavigator

__all__ = ["GameplayHeads", "play_batch", "evaluate_gp"]


class GameplayHeads(nn.Module):
    """Value baseline and (optional) ask logit, both linear on the decoder's attended state h~ (D)."""

    def __init__(self, d: int):
        super().__init__()
        self.value = nn.Linear(d, 1)
        self.ask = nn.Linear(d, 1)
        nn.init.zeros_(self.ask.weight)
        nn.init.constant_(self.ask.bias, -1.0)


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
        if s.h is None or cfg.reset_on_dialog:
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


def _decoder_inputs(slots: list[_Slot]) -> tuple[torch.Tensor, torch.Tensor, DecoderState]:
    """The slots' encoder contexts padded into a batch (B, S, D) with their mask, and decoder states."""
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
    return ctx, cmask, state


def _ask_decisions(
    heads: GameplayHeads,
    slots: list[_Slot],
    obs: list[dict],
    attended: torch.Tensor,
    value: torch.Tensor | None,
    rng: torch.Generator | None,
    train: bool,
    ask_action: int,
) -> torch.Tensor:
    """(B,) whether each slot asks (where ASK is legal), sampled from the ask head; with ``train`` each
    such decision is recorded (log-prob, value, entropy) for the loss."""
    b = len(slots)
    ask = torch.zeros(b, dtype=torch.bool)
    can = torch.tensor([bool(o["action_mask"][ask_action]) for o in obs])
    if not can.any():
        return ask
    a_logit = heads.ask(attended).squeeze(-1)  # (B,)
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
    return ask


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
    ctx, cmask, state = _decoder_inputs(slots)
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
        ask = _ask_decisions(heads, slots, obs, out.attended, value, rng, train, ask_action)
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
        self.game = state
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
