"""Lockstep game-play of the navigator being fine-tuned (:mod:`agents.finetune.train`).

Episodes are played by :class:`gameplay.play.BatchRunner` on bare envs, one per slot, as ``gameplay
play`` plays them: the partners are asked batched each round, and the navigator being trained
(:class:`_Learner`) decodes one batched step for the slots whose turn it is. What a training episode keeps of each decision depends on
``keep``:

- ``"graph"`` (A2C): the log-probability, value, entropy and imitation term with their autograd graph,
  the decoder state carried with grad through the episode (backprop through the whole episode);
- ``"inputs"`` (PPO): a detached :class:`StoredStep` (the cached encoder context, the step's features,
  the decoder state it started from, the action, its log-probability and value at collection time),
  so that :func:`recompute` can run the same decoder step again under new weights, batched over any
  minibatch of decisions (the encoder is frozen, so its cached context stays valid);
- ``"none"`` (evaluation): nothing.

Each step is credited (:func:`_credit`, from the runner's ``on_step``) with the shaped reward of :class:`RewardTerms` to
the slot's last decision. A :class:`~agents.finetune.partners.LearnablePartner` that samples leaves
its utterances in ``slot.said`` with the index of the navigator decision that follows them.

**Sampling**: each episode draws from its own ``torch.Generator`` (the navigator's moves and ask
decisions, and a sampling learnable partner's tokens, in the episode's order of turns), so an episode
does not depend on which process plays it, nor on the other episodes' draws. Its floats still depend
on the batch: the encoder's visual tokens come after the text padded to the batch's longest, so their
position embeddings move with it; the same chunk gives the same episode bit for bit. The trainer
seeds the generators per episode; a caller may give one generator for the batch instead, which seeds
the episodes' own. ``rng=None`` plays greedily.

A finished training episode leaves the trainer as a :class:`Played`: what the losses and the logged
metrics read, light and picklable (no GameState), so that a rollout worker in another process
(:mod:`agents.finetune.collect`) can send it back.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from agents.asking.head import HeadInputs
from agents.finetune.partners import LearnablePartner, Said
from agents.visitron.features import (
    StepBatch,
    VisitMemory,
    build_text,
    collate_text,
    featurize_steps,
    tags_of,
    visited_flags,
    visual_tokens,
)
from agents.visitron.model import DecoderState, VisitronNavigator

__all__ = [
    "GameplayHeads",
    "RewardTerms",
    "StoredStep",
    "Played",
    "KEEP_NONE",
    "KEEP_GRAPH",
    "KEEP_INPUTS",
    "play_batch",
    "recompute",
    "evaluate_gp",
]

KEEP_NONE, KEEP_GRAPH, KEEP_INPUTS = "none", "graph", "inputs"


class GameplayHeads(nn.Module):
    """Value baseline and (optional) ask logit, both linear on the decoder's attended state h~ (D).

    With ``timing`` and/or ``uncertainty`` the ask logit also reads what the learned asking head can
    read (:class:`agents.asking.head.HeadInputs`): the dialog clock (steps since the last exchange,
    questions so far, steps taken) and the entropy and top probability of the navigator's move
    distribution; its input is then (D + ``extra``)."""

    def __init__(self, d: int, timing: bool = False, uncertainty: bool = False):
        super().__init__()
        self.timing, self.uncertainty = bool(timing), bool(uncertainty)
        self.value = nn.Linear(d, 1)
        self.ask = nn.Linear(d + self.inputs().extra, 1)
        nn.init.zeros_(self.ask.weight)
        nn.init.constant_(self.ask.bias, -1.0)

    def inputs(self) -> HeadInputs:
        """A fresh :class:`HeadInputs` (its own dialog clocks) for the ask logit's extra inputs."""
        return HeadInputs(self.timing, self.uncertainty)

    @property
    def extra(self) -> int:
        """Ask-logit inputs beside h~."""
        return self.ask.in_features - self.value.in_features

    def ask_logit(self, attended: torch.Tensor, extra: torch.Tensor | None = None) -> torch.Tensor:
        """(B,) the ask logit from h~ (B, D) and the extra input rows (B, extra), when it has any."""
        x = attended if extra is None or extra.shape[1] == 0 else torch.cat([attended, extra], dim=1)
        return self.ask(x).squeeze(-1)


@dataclass(frozen=True)
class RewardTerms:
    """The shaped team reward of a training episode (see :mod:`agents.finetune.train` for the choice).

    The env pays three of the terms itself (:meth:`rules` configures it): the reduction of the distance
    to the goal region at each move (1 per metre), ``success`` on a STOP whose navigation error is under
    :data:`gameplay.metrics.MARGIN` (the SR test of the metrics), and ``-question_cost`` per question.
    :func:`_credit` re-weights the progress to ``progress`` per metre and charges ``no_stop`` when the
    episode ends without a STOP (truncated)."""

    progress: float = 1.0
    success: float = 3.0
    no_stop: float = 0.0
    question_cost: float = 0.0

    def rules(self) -> dict[str, float]:
        """The :class:`gameplay.state.GameConfig` fields that make the env pay the success and question terms."""
        from gameplay.metrics import MARGIN

        return {"success_bonus": self.success, "success_radius": MARGIN, "question_cost": self.question_cost}


@dataclass
class StoredStep:
    """One decision as collected (no grad): what :func:`recompute` needs to run its decoder step again."""

    context: torch.Tensor  # (S, D) the cached, projected encoder output of the dialog state
    pano: torch.Tensor  # (36, P) step features, as featurize_steps made them
    cand: torch.Tensor  # (K, C)
    mask: torch.Tensor  # (A,) bool, legal actions (A = 2 + K in viewpoint selection)
    bits: torch.Tensor  # (6,)
    h: torch.Tensor  # (D,) decoder state the step started from
    c: torch.Tensor  # (D,)
    prev: torch.Tensor  # previous-action input
    ask: bool  # an ask/navigate decision of the ask head (else a move)
    action: int  # the move taken; for an ask decision 1 = asked, 0 = navigated
    oracle: int  # the oracle's move where it can be imitated, else -1
    logp: float  # log-probability of ``action`` at collection time
    value: float  # value estimate at collection time
    ask_in: torch.Tensor | None = None  # (E,) an ask decision's extra ask-logit inputs (GameplayHeads)


class _Slot:
    """One episode in flight: its GameState (``env``, the game of the runner's env), the navigator's
    decoder state and its trajectory."""

    def __init__(self, env: Any, rng: torch.Generator | None = None, index: int = 0):
        self.env = env
        self.dist = 0.0 if env is None else float(env.goal_dist[env.pos])  # distance to the goal now
        self.index = index  # its place in the batch (the key of its dialog clock)
        self.rng = rng  # the episode's own sampling generator (None: greedy)
        self.key: tuple[str, str] | None = None
        self.context: torch.Tensor | None = None  # (S, D) encoder output projected, no grad
        self.h: torch.Tensor | None = None  # (D,)
        self.c: torch.Tensor | None = None  # (D,)
        self.prev: torch.Tensor | None = None
        self.memory = VisitMemory()  # places visited (read when the model has visited_channel)
        self.logps: list[torch.Tensor] = []  # keep="graph", per decision: log-prob of the sampled action
        self.values: list[torch.Tensor] = []
        self.ents: list[torch.Tensor] = []
        self.imit: list[torch.Tensor] = []  # per move: cross-entropy to the oracle
        self.steps: list[StoredStep] = []  # keep="inputs", per decision
        self.rewards: list[float] = []  # per decision (either keep)
        self.said: list[tuple[str, int, Said | None]] = []  # (role, index of the next decision, utterance)
        self.total = 0.0


@dataclass
class Played:
    """A finished episode as the losses and :func:`_metrics` read it: picklable, no GameState.

    ``logps`` ... ``imit`` carry autograd graphs (``keep="graph"``) and stay in the process that played."""

    steps: list[StoredStep]
    rewards: list[float]
    said: list[tuple[str, int, Said | None]]
    total: float  # the episode's shaped reward
    metrics: dict[str, float]  # gp, sr, questions, stopped (1.0 when it ended by STOP)
    logps: list[torch.Tensor]
    values: list[torch.Tensor]
    ents: list[torch.Tensor]
    imit: list[torch.Tensor]

    @classmethod
    def of(cls, s: _Slot) -> Played:
        """The record of a finished slot."""
        env = s.env
        m = env.record().metrics
        metrics = {"gp": float(m["gp"]), "sr": float(m["sr"]), "questions": float(env.turns)}
        metrics["stopped"] = float(bool(env.terminated))
        return cls(s.steps, s.rewards, s.said, s.total, metrics, s.logps, s.values, s.ents, s.imit)


@dataclass
class _Play:
    """What one lockstep batch is played with (the arguments of :func:`play_batch`)."""

    model: VisitronNavigator
    tok: Any
    heads: GameplayHeads | None
    sample: bool  # sample from each slot's generator (else argmax)
    learn_asking: bool
    keep: str
    terms: RewardTerms
    ask_action: int  # gameplay.state.ASK
    inputs: HeadInputs | None = None  # the ask logit's extra inputs, with the batch's dialog clocks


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
    rng: torch.Generator | Sequence[torch.Generator] | None,
    learn_asking: bool = False,
    keep: str = KEEP_NONE,
    terms: RewardTerms | None = None,
) -> list[_Slot]:
    """Play ``episodes`` ((game index, seed)) in lockstep; each samples with its own generator (``rng``:
    one per episode, or one that seeds them; argmax when None) and asks with ``heads.ask`` when
    ``learn_asking``. ``keep`` says what each decision leaves for the loss (module docstring);
    ``terms`` shapes the reward (default: the env's own). Returns the finished slots in input order.

    The episodes are played by :class:`gameplay.play.BatchRunner` on bare envs (one per episode), the
    path of ``gameplay play`` and the tournaments; the navigator being trained is a policy of that
    runner (:class:`_Learner`), and the shaped reward is credited from the runner's ``on_step`` hook."""
    from gameplay.aec import raw_env
    from gameplay.play import BatchRunner
    from gameplay.state import ASK

    inputs = heads.inputs() if heads is not None and learn_asking else None
    terms = terms or RewardTerms()
    play = _Play(model, tok, heads, rng is not None, learn_asking, keep, terms, ASK, inputs)
    rngs = _episode_rngs(rng, len(episodes))
    slots = [_Slot(None, r, k) for k, r in enumerate(rngs)]
    for p in {id(p): p for p in partners.values()}.values():
        if isinstance(p, LearnablePartner):
            p.use_rngs(rngs if rngs and rngs[0] is not None else None)
    policies = {"navigator": _Learner(play, slots), **_noted(partners, slots)}
    rule_kw = {f.name: getattr(rules, f.name) for f in fields(rules)}
    runner = BatchRunner(
        lambda: raw_env(games=games, features=features, **rule_kw), policies, max(1, len(episodes))
    )

    def on_start(env: Any, episode: tuple[int, int]) -> None:
        s = slots[env_slot[id(env)]]
        s.env, s.dist = env.game, float(env.game.goal_dist[env.game.pos])

    def on_step(k: int, env: Any, agent: str, action: Any) -> None:
        _credit(slots[k], float(env.rewards[agent]), terms)

    env_slot = {id(e): k for k, e in enumerate(runner.envs)}
    with torch.enable_grad() if keep == KEEP_GRAPH else torch.no_grad():
        runner.run([(int(g), int(seed)) for g, seed in episodes], on_start=on_start, on_step=on_step)
    return slots


class _Learner:
    """The navigator being trained, as a :class:`~gameplay.play.BatchRunner` policy: each call is one
    batched decoder step for the slots (batch index = episode index) whose navigator acts."""

    def __init__(self, play: _Play, slots: list[_Slot]):
        self.play, self.slots = play, slots

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Nothing to do: the slots were made for this batch."""

    def act(
        self, observations: Sequence[dict], infos: Sequence[dict] | None = None, slots: Sequence[int] = ()
    ) -> list[int]:
        oracles = [int(i["oracle_action"]) for i in infos] if infos else [-1] * len(observations)
        return _navigate(self.play, [self.slots[k] for k in slots], list(observations), oracles)


class _Noted:
    """A partner as a BatchRunner policy that leaves a sampling learnable partner's utterances in its
    slots (:func:`_note_said`). It hides ``gathers_batch``, so the rounds (and with them the
    navigator's batches, on which its floats depend) are those of one lockstep round per turn."""

    def __init__(self, partner: Any, slots: list[_Slot]):
        self.partner, self.slots = partner, slots

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        self.partner.reset(seeds, slots)

    def act(
        self, observations: Sequence[dict], infos: Sequence[dict] | None = None, slots: Sequence[int] = ()
    ) -> list[Any]:
        acts = self.partner.act(observations, infos, slots)
        _note_said(self.partner, [self.slots[k] for k in slots])
        return acts


def _noted(partners: dict[str, Any], slots: list[_Slot]) -> dict[str, _Noted]:
    """The questioner and guide wrapped, one wrapper per distinct partner object (reset once each)."""
    wrapped: dict[int, _Noted] = {}
    return {r: wrapped.setdefault(id(p), _Noted(p, slots)) for r, p in partners.items() if r != "navigator"}


def _episode_rngs(
    rng: torch.Generator | Sequence[torch.Generator] | None, n: int
) -> list[torch.Generator | None]:
    """One sampling generator per episode: as given, seeded from one shared generator, or None (greedy)."""
    if rng is None:
        return [None] * n
    if isinstance(rng, torch.Generator):
        seeds = torch.randint(0, 1 << 62, (n,), generator=rng).tolist()
        return [torch.Generator().manual_seed(int(s)) for s in seeds]
    if len(rng) != n:
        raise ValueError(f"{n} episodes for {len(rng)} generators")
    return list(rng)


def _note_said(partner: Any, slots: list[_Slot]) -> None:
    """Keep a sampling learnable partner's utterances, each with the index of the next navigator decision."""
    if isinstance(partner, LearnablePartner) and partner.sampling:
        for s, said in zip(slots, partner.last):
            s.said.append((partner.role, len(s.rewards), said))


def _credit(s: _Slot, reward: float, terms: RewardTerms) -> None:
    """Credit one step's shaped reward (:class:`RewardTerms`) to the slot's last decision: the env's
    ``reward``, its progress re-weighted, minus ``no_stop`` when this step ended the episode unstopped."""
    env = s.env
    after = float(env.goal_dist[env.pos])
    reward += (terms.progress - 1.0) * (s.dist - after)
    s.dist = after
    if env.truncated:
        reward -= terms.no_stop
    _reward(s, reward)


def _reward(s: _Slot, r: float) -> None:
    """Credit a reward to the slot's last decision (before any decision: to the total only)."""
    s.total += r
    if s.rewards:
        s.rewards[-1] += r


def _pad_contexts(contexts: Sequence[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """Encoder contexts (S_i, D) padded into a batch (B, S, D) with their mask (B, S)."""
    n_s = max(c.shape[0] for c in contexts)
    ctx = torch.zeros((len(contexts), n_s, contexts[0].shape[1]))
    cmask = torch.zeros((len(contexts), n_s), dtype=torch.bool)
    for i, c in enumerate(contexts):
        ctx[i, : c.shape[0]], cmask[i, : c.shape[0]] = c, True
    return ctx, cmask


def _pad_rows(rows: Sequence[torch.Tensor]) -> torch.Tensor:
    """Tensors of different first length, zero-padded (False for bool) and stacked."""
    n = max(r.shape[0] for r in rows)
    out = torch.zeros((len(rows), n, *rows[0].shape[1:]), dtype=rows[0].dtype)
    for i, r in enumerate(rows):
        out[i, : r.shape[0]] = r
    return out


def _entropy(logp: torch.Tensor) -> torch.Tensor:
    """Entropy of categorical log-probabilities over the last axis (masked actions count for nothing)."""
    return -(logp.exp() * logp.clamp(min=-30)).sum(-1)


def _bernoulli_entropy(logit: torch.Tensor) -> torch.Tensor:
    """Entropy of the ask/navigate decision with ask probability sigmoid(logit)."""
    p = torch.sigmoid(logit)
    return -(p * F.logsigmoid(logit) + (1 - p) * F.logsigmoid(-logit))


def _stored(
    s: _Slot,
    step: StepBatch,
    state: DecoderState,
    i: int,
    ask: bool,
    action: int,
    oracle: int,
    lp: float,
    v: float,
    ask_in: torch.Tensor | None = None,
) -> StoredStep:
    """Row ``i`` of a batched decoder step as a :class:`StoredStep`."""
    rows = (step.pano, step.cand, step.mask, step.bits, state.h, state.c, state.prev)
    pano, cand, mask, bits, h, c, prev = (r[i].clone() for r in rows)  # not views: a step pickles alone
    return StoredStep(s.context, pano, cand, mask, bits, h, c, prev, ask, action, oracle, lp, v, ask_in)


def _ask_decisions(
    play: _Play,
    slots: list[_Slot],
    obs: list[dict],
    attended: torch.Tensor,
    probs: torch.Tensor,
    value: torch.Tensor | None,
    step: StepBatch,
    state: DecoderState,
) -> torch.Tensor:
    """(B,) whether each slot asks (where ASK is legal), sampled from the ask head when ``learn_asking``;
    each such decision is kept as ``play.keep`` says. The ask logit's dialog clocks see every decision."""
    b = len(slots)
    ask = torch.zeros(b, dtype=torch.bool)
    if play.inputs is None:  # no ask logit in this play (learn_asking off, or no heads)
        return ask
    clock = play.inputs.clock(obs, [s.index for s in slots])  # (B, 3) or None; advances the clocks
    extra = play.inputs.assemble(attended.new_zeros((b, 0)), probs.detach().numpy(), clock)  # (B, E)
    can = torch.tensor([bool(o["action_mask"][play.ask_action]) for o in obs])
    if not can.any():
        return ask
    a_logit = play.heads.ask_logit(attended, extra)  # (B,)
    u = torch.full((b,), 0.5)
    for i in can.nonzero().flatten().tolist() if play.sample else []:  # only where ASK is legal
        u[i] = torch.rand((), generator=slots[i].rng)
    ask = can & (u < torch.sigmoid(a_logit).detach())
    for i, s in enumerate(slots if play.keep != KEEP_NONE else []):
        if not can[i]:
            continue
        lp = F.logsigmoid(a_logit[i]) if ask[i] else F.logsigmoid(-a_logit[i])
        if play.keep == KEEP_GRAPH:
            s.logps.append(lp)
            s.values.append(value[i])
            s.ents.append(_bernoulli_entropy(a_logit[i]))
        else:
            row = extra[i].clone() if extra.shape[1] else None
            s.steps.append(_stored(s, step, state, i, True, int(ask[i]), -1, float(lp), float(value[i]), row))
        s.rewards.append(0.0)
    return ask


def _oracle_target(oracle: int, mask: torch.Tensor, ask_action: int) -> int:
    """The oracle's action (the env's ``oracle_action`` info) when the navigator could take it (a legal
    move), else -1."""
    ok = 0 <= oracle < mask.shape[0] and oracle != ask_action and bool(mask[oracle])
    return oracle if ok else -1


def _keep_move(
    play: _Play,
    s: _Slot,
    i: int,
    logp: torch.Tensor,
    act: int,
    value: Any,
    step: StepBatch,
    state: DecoderState,
    oracle: int,
) -> None:
    """Keep a sampled move for the loss, as ``play.keep`` says (nothing in evaluation)."""
    if play.keep == KEEP_NONE:
        return
    oracle = _oracle_target(oracle, step.mask[i], play.ask_action)
    if play.keep == KEEP_GRAPH:
        s.logps.append(logp[i, act])
        s.values.append(value[i])
        s.ents.append(_entropy(logp[i]))
        if oracle >= 0:
            s.imit.append(-logp[i, oracle])
    else:
        s.steps.append(_stored(s, step, state, i, False, act, oracle, float(logp[i, act]), float(value[i])))
    s.rewards.append(0.0)


def _navigate(play: _Play, slots: list[_Slot], obs: list[dict], oracles: Sequence[int]) -> list[int]:
    """One batched decoder step for the slots whose navigator acts: each asks or samples a move; returns
    the actions (``oracles``: the env's oracle action of each, the imitation target)."""
    model = play.model
    model.train(False)
    _encode(model, play.tok, slots, obs)
    ctx, cmask = _pad_contexts([s.context for s in slots])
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
    value = play.heads.value(out.attended).squeeze(-1) if play.keep != KEEP_NONE else None  # (B,)
    ask = _ask_decisions(play, slots, obs, out.attended, probs, value, step, state)
    acts = _moves(play, slots, probs.detach())
    prev = model.next_prev(step, acts)
    actions = []
    for i, s in enumerate(slots):
        if ask[i]:  # the move is re-decided after the answer, from the same decoder state
            actions.append(play.ask_action)
            continue
        _keep_move(play, s, i, logp, int(acts[i]), value, step, state, oracles[i])
        if play.keep == KEEP_GRAPH:
            s.h, s.c, s.prev = out.state.h[i], out.state.c[i], prev[i]
        else:
            s.h, s.c, s.prev = out.state.h[i].detach(), out.state.c[i].detach(), prev[i].detach()
        if mems is not None:
            s.memory.moved(obs[i], int(acts[i]))
        actions.append(int(acts[i]))
    return actions


def _moves(play: _Play, slots: list[_Slot], probs: torch.Tensor) -> torch.Tensor:
    """(B,) each slot's move: drawn from ``probs`` (B, A) with the slot's own generator, or the argmax."""
    if not play.sample:
        return probs.argmax(dim=1)
    return torch.stack([torch.multinomial(p, 1, generator=s.rng)[0] for p, s in zip(probs, slots)])


def recompute(
    model: VisitronNavigator, heads: GameplayHeads, steps: Sequence[StoredStep]
) -> dict[str, torch.Tensor]:
    """Run the decoder step of stored decisions again, batched and with grad, under the current weights.

    Returns (N,) tensors: ``logp`` of the action taken (the move, or ask/navigate), ``entropy``,
    ``value``, ``imitation`` (cross-entropy to the oracle's move), ``has_oracle`` (where that applies)
    and ``is_ask`` (an ask/navigate decision).
    """
    model.train(False)  # as in collection: no dropout, so unchanged weights give the stored log-probs
    ctx, cmask = _pad_contexts([s.context for s in steps])
    step = StepBatch(
        torch.stack([s.pano for s in steps]),
        _pad_rows([s.cand for s in steps]),
        _pad_rows([s.mask for s in steps]),
        torch.stack([s.bits for s in steps]),
    )
    state = DecoderState(
        h=torch.stack([s.h for s in steps]),
        c=torch.stack([s.c for s in steps]),
        prev=torch.stack([s.prev for s in steps]),
    )
    out = model.decode_step(ctx, cmask, step, state)
    logp = torch.log_softmax(out.logits, dim=-1)  # (N, A)
    is_ask = torch.tensor([s.ask for s in steps])
    act = torch.tensor([s.action for s in steps])
    oracle = torch.tensor([s.oracle for s in steps])
    extra = None
    if heads.extra:  # the stored inputs of ask decisions (zeros on moves, whose ask logit is unused)
        zero = torch.zeros(heads.extra)
        extra = torch.stack([s.ask_in if s.ask_in is not None else zero for s in steps])  # (N, E)
    a_logit = heads.ask_logit(out.attended, extra)  # (N,)
    ask_lp = torch.where(act == 1, F.logsigmoid(a_logit), F.logsigmoid(-a_logit))
    move_lp = logp.gather(1, act[:, None]).squeeze(1)
    return {
        "logp": torch.where(is_ask, ask_lp, move_lp),
        "entropy": torch.where(is_ask, _bernoulli_entropy(a_logit), _entropy(logp)),
        "value": heads.value(out.attended).squeeze(-1),
        "imitation": -logp.gather(1, oracle.clamp(min=0)[:, None]).squeeze(1),
        "has_oracle": oracle >= 0,
        "is_ask": is_ask,
    }


def _metrics(played: Sequence[Played]) -> dict[str, float]:
    """Mean GP, SR, shaped reward, questions and share of episodes ended by STOP."""
    out = {k: float(np.mean([p.metrics[k] for p in played])) for k in ("gp", "sr")}
    out["reward"] = float(np.mean([p.total for p in played]))
    out.update({k: float(np.mean([p.metrics[k] for p in played])) for k in ("questions", "stopped")})
    return out


def evaluate_gp(
    model: VisitronNavigator,
    tok: Any,
    partners: dict[str, Any],
    eval_set: tuple[Any, Any, Any],
    seeds: int,
    heads: GameplayHeads | None = None,
    learn_asking: bool = False,
    batch_size: int = 32,
    terms: RewardTerms | None = None,
) -> dict[str, float]:
    """Greedy play on every (game, seed) of the held-out set: mean GP, SR, reward and questions."""
    games, features, rules = eval_set
    eps = [(g, 1000 + k) for g in range(len(games.games)) for k in range(seeds)]
    done: list[_Slot] = []
    for i in range(0, len(eps), batch_size):
        batch = eps[i : i + batch_size]
        done += play_batch(
            model, tok, heads, partners, games, features, rules, batch, None, learn_asking, terms=terms
        )
    return _metrics([Played.of(s) for s in done])
