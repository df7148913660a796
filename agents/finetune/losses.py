"""The losses of ``gameplay train finetune``: A2C, PPO (clipped surrogate on GAE(lambda) advantages) and
REINFORCE for co-trained seq2seq partners.

- :func:`a2c_loss`: one step over a batch of episodes played with ``keep="graph"``: discounted returns,
  advantage = return - value (normalised over the batch), policy gradient + value MSE - entropy bonus +
  imitation (cross-entropy to the shortest-path oracle's move).
- :func:`gae` / :func:`ppo_batch` / :func:`ppo_loss`: the decisions of ``keep="inputs"`` episodes get
  GAE(lambda) advantages (normalised over the batch) and lambda-returns as value targets; each
  minibatch recomputes its decoder steps (:func:`agents.finetune.rollout.recompute`) and takes
  :func:`ppo_clip_objective` + value MSE - entropy bonus + imitation. An episode's end (STOP or
  truncation) is terminal: the value after it is 0 (the observation carries no step count, and the
  shaped reward charges truncation itself).
- :func:`reinforce_loss`: each kept utterance of a learnable partner, weighted by the discounted team
  return from the navigator's next decision on, minus the batch mean (normalised).

They read finished episodes as :class:`~agents.finetune.rollout.Played` records (a slot of
:func:`~agents.finetune.rollout.play_batch` has the same fields).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
import torch.nn.functional as F

from agents.finetune.partners import LearnablePartner, Said, utterance_logps
from agents.finetune.rollout import GameplayHeads, Played, StoredStep, recompute
from agents.visitron.model import VisitronNavigator

if TYPE_CHECKING:
    from agents.finetune.config import GameplayTrainConfig

__all__ = [
    "a2c_loss",
    "discounted_returns",
    "gae",
    "ppo_clip_objective",
    "PPOBatch",
    "ppo_batch",
    "ppo_loss",
    "reinforce_loss",
]


def discounted_returns(rewards: Sequence[float], gamma: float) -> list[float]:
    """G_t = r_t + gamma * G_{t+1}, with G = 0 after the last reward."""
    g, out = 0.0, []
    for r in reversed(rewards):
        g = r + gamma * g
        out.append(g)
    return out[::-1]


def _normalise(x: torch.Tensor) -> torch.Tensor:
    """Zero mean, unit std over the batch (one element: as it is)."""
    return (x - x.mean()) / (x.std() + 1e-6) if len(x) > 1 else x


def a2c_loss(
    slots: Sequence[Played], cfg: GameplayTrainConfig, imitation: float
) -> tuple[torch.Tensor, dict[str, float]]:
    """Policy-gradient + value + entropy + imitation loss over the episodes' decisions."""
    logps, values, ents, rets, imit = [], [], [], [], []
    for s in slots:
        rets += discounted_returns(s.rewards, cfg.gamma)
        logps += s.logps
        values += s.values
        ents += s.ents
        imit += s.imit
    if not logps:
        z = torch.zeros((), requires_grad=True)
        return z, {}
    lp, v, ent = torch.stack(logps), torch.stack(values), torch.stack(ents)  # (N,)
    ret = torch.tensor(rets, dtype=torch.float32)  # (N,)
    adv = _normalise(ret - v.detach())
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


def gae(
    rewards: Sequence[float], values: Sequence[float], gamma: float, lam: float
) -> tuple[np.ndarray, np.ndarray]:
    """GAE(lambda) advantages and lambda-returns (value targets) of one finished episode.

    delta_t = r_t + gamma * V_{t+1} - V_t (V = 0 after the end), A_t = delta_t + gamma * lam * A_{t+1};
    the returns are A_t + V_t. lam = 1 gives discounted returns minus V, lam = 0 one-step TD errors.
    """
    n = len(rewards)
    adv = np.zeros(n)
    last = 0.0
    for t in reversed(range(n)):
        nxt = values[t + 1] if t + 1 < n else 0.0
        last = rewards[t] + gamma * nxt - values[t] + gamma * lam * last
        adv[t] = last
    return adv, adv + np.asarray(values, dtype=np.float64)


def ppo_clip_objective(
    logp_new: torch.Tensor, logp_old: torch.Tensor, adv: torch.Tensor, clip: float
) -> torch.Tensor:
    """The clipped surrogate as a loss: -mean(min(rho * A, clip(rho, 1 - eps, 1 + eps) * A)), rho =
    exp(logp_new - logp_old) (Schulman et al. 2017, eq. 7)."""
    ratio = torch.exp(logp_new - logp_old)
    return -torch.min(ratio * adv, ratio.clamp(1.0 - clip, 1.0 + clip) * adv).mean()


@dataclass
class PPOBatch:
    """The decisions of one batch of episodes with their collection-time log-probs, advantages and targets."""

    steps: list[StoredStep]
    old_logp: torch.Tensor  # (N,)
    advantages: torch.Tensor  # (N,) normalised over the batch
    returns: torch.Tensor  # (N,) lambda-returns, the value targets

    def __len__(self) -> int:
        return len(self.steps)


def ppo_batch(slots: Sequence[Played], gamma: float, lam: float) -> PPOBatch | None:
    """GAE over each episode's stored decisions, gathered into one batch (None when there are none)."""
    steps: list[StoredStep] = []
    adv: list[float] = []
    ret: list[float] = []
    for s in slots:
        if not s.steps:
            continue
        a, r = gae(s.rewards, [d.value for d in s.steps], gamma, lam)
        steps += s.steps
        adv += a.tolist()
        ret += r.tolist()
    if not steps:
        return None
    return PPOBatch(
        steps,
        torch.tensor([d.logp for d in steps], dtype=torch.float32),
        _normalise(torch.tensor(adv, dtype=torch.float32)),
        torch.tensor(ret, dtype=torch.float32),
    )


def ppo_loss(
    model: VisitronNavigator,
    heads: GameplayHeads,
    batch: PPOBatch,
    idx: torch.Tensor,
    cfg: GameplayTrainConfig,
    imitation: float,
) -> tuple[torch.Tensor, dict[str, float]]:
    """The PPO loss of the minibatch ``idx`` of ``batch``: clipped surrogate + value + entropy + imitation."""
    new = recompute(model, heads, [batch.steps[i] for i in idx.tolist()])
    old, adv = batch.old_logp[idx], batch.advantages[idx]
    pg = ppo_clip_objective(new["logp"], old, adv, cfg.ppo_clip)
    vloss = F.mse_loss(new["value"], batch.returns[idx])
    has = new["has_oracle"]
    il = new["imitation"][has].mean() if bool(has.any()) else torch.zeros(())
    ent = new["entropy"].mean()
    ask_coef = cfg.ask_entropy_coef if cfg.ask_entropy_coef >= 0 else cfg.entropy_coef
    coef = torch.where(new["is_ask"], ask_coef, cfg.entropy_coef)  # (N,) the bonus of each decision
    loss = pg + cfg.value_coef * vloss - (coef * new["entropy"]).mean() + imitation * il
    with torch.no_grad():
        diff = new["logp"] - old
        clipped = (diff.exp() - 1.0).abs() > cfg.ppo_clip
    return loss, {
        "loss": loss.item(),
        "pg": pg.item(),
        "value": vloss.item(),
        "entropy": ent.item(),
        "imitation": il.item(),
        "clip_frac": clipped.float().mean().item(),
        "approx_kl": (-diff).mean().item(),
    }


def reinforce_loss(
    learners: dict[str, LearnablePartner], slots: Sequence[Played], gamma: float
) -> tuple[torch.Tensor | None, dict[str, Any]]:
    """REINFORCE over the learnable partners' kept utterances: -mean(A * log p(utterance)), A the
    discounted team return from the navigator's next decision on, minus the batch mean (normalised)."""
    losses, parts = [], {}
    for role, partner in learners.items():
        said: list[Said] = []
        rets: list[float] = []
        for s in slots:
            g = discounted_returns(s.rewards, gamma)
            for r, j, u in s.said:
                if r == role and u is not None:
                    said.append(u)
                    rets.append(g[j] if j < len(g) else 0.0)
        parts[f"{role}_utterances"] = len(said)
        if len(said) < 2:  # the baseline is the batch mean: one utterance has no advantage
            continue
        ret = torch.tensor(rets, dtype=torch.float32)
        adv = (ret - ret.mean()) / (ret.std() + 1e-6)
        lp = utterance_logps(partner.model, said, partner.policy.min_tokens)
        losses.append(-(adv * lp).mean())
        parts[f"{role}_logp"] = lp.mean().item()
    if not losses:
        return None, parts
    return torch.stack(losses).sum(), parts
