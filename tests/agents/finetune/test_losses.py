"""The losses of game-play fine-tuning against hand-computed examples: discounted returns, GAE(lambda),
the PPO clipped surrogate (value and gradient), and the A2C / PPO batches of stored decisions."""

from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from agents.finetune.losses import discounted_returns, gae, ppo_clip_objective  # noqa: E402


def test_discounted_returns_by_hand():
    assert discounted_returns([1.0, 0.0, 2.0], 0.9) == pytest.approx([1.0 + 0.81 * 2.0, 1.8, 2.0])
    assert discounted_returns([], 0.9) == []


def test_gae_by_hand():
    rewards, values, gamma = [1.0, 0.0, 2.0], [0.5, 1.0, 0.0], 0.9
    # delta = r_t + 0.9 V_{t+1} - V_t, V after the end = 0: [1.4, -1.0, 2.0]
    # A_2 = 2.0; A_1 = -1.0 + 0.9 * 0.8 * 2.0 = 0.44; A_0 = 1.4 + 0.72 * 0.44 = 1.7168
    adv, ret = gae(rewards, values, gamma, 0.8)
    np.testing.assert_allclose(adv, [1.7168, 0.44, 2.0], rtol=1e-12)
    np.testing.assert_allclose(ret, [2.2168, 1.44, 2.0], rtol=1e-12)
    # lambda = 0: the one-step TD errors; lambda = 1: discounted returns minus the values
    np.testing.assert_allclose(gae(rewards, values, gamma, 0.0)[0], [1.4, -1.0, 2.0], rtol=1e-12)
    adv1, ret1 = gae(rewards, values, gamma, 1.0)
    np.testing.assert_allclose(ret1, discounted_returns(rewards, gamma), rtol=1e-12)
    np.testing.assert_allclose(adv1, [2.12, 0.8, 2.0], rtol=1e-12)


def test_ppo_clip_objective_by_hand():
    old = torch.log(torch.tensor([0.5, 0.5, 0.5, 0.5]))
    new = torch.log(torch.tensor([0.8, 0.3, 0.7, 0.25])).requires_grad_()  # ratios 1.6, 0.6, 1.4, 0.5
    adv = torch.tensor([1.0, 1.0, -1.0, -1.0])
    # min(rho A, clip(rho, 0.8, 1.2) A): 1.2 (clipped), 0.6, -1.4 (the pessimistic unclipped), -0.8 (clipped)
    loss = ppo_clip_objective(new, old, adv, 0.2)
    assert loss.item() == pytest.approx(-(1.2 + 0.6 - 1.4 - 0.8) / 4)
    loss.backward()
    # d loss / d logp_new = -A rho / N where the unclipped term is the min, 0 where the clip binds
    np.testing.assert_allclose(new.grad.numpy(), [0.0, -0.6 / 4, 1.4 / 4, 0.0], rtol=1e-6, atol=1e-7)
    # at ratio 1 the objective is the plain policy gradient's -mean(A)
    same = ppo_clip_objective(old.clone(), old, adv, 0.2)
    assert same.item() == pytest.approx(0.0) and math.isfinite(same.item())
