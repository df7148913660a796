"""The batched navigator vector env: the same episodes as SyncVectorEnv over single envs, with one
partner call per step for the whole batch."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from gameplay.env import navigator_env
from gameplay.navigator_env import NavigatorEnvError, NavigatorVectorEnv
from gameplay.policy import resolve

GAMES = "procedural:3"
RULES = {"mode": "regular", "ask_every": 2, "question_cost": 0.1}


class Counting:
    """A partner that counts its calls (and the observations per call)."""

    def __init__(self, name: str, role: str):
        self.inner = resolve(role, name)
        self.calls: list[int] = []

    def reset(self, seeds, slots=None):
        self.inner.reset(seeds, slots)

    def act(self, observations, infos=None, slots=None):
        self.calls.append(len(observations))
        return self.inner.act(observations, infos, slots)


def _actions(rng, masks):
    """A legal action per slot, preferring moves; sometimes STOP."""
    out = []
    for m in masks:
        legal = np.flatnonzero(m)
        moves = legal[legal >= 2]
        out.append(0 if rng.random() < 0.1 or not len(moves) else int(rng.choice(moves)))
    return np.array(out)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_same_episodes_as_sync_vector_env(mode):
    n = 4
    vec = NavigatorVectorEnv(n, games=GAMES, autoreset_mode=mode, **RULES)
    sync = SyncVectorEnv([lambda: navigator_env(games=GAMES, **RULES) for _ in range(n)], autoreset_mode=mode)
    assert vec.observation_space == sync.observation_space and vec.action_space == sync.action_space
    o1, _ = vec.reset(seed=5)
    o2, _ = sync.reset(seed=5)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(150):
        masks = vec.action_masks()
        np.testing.assert_array_equal(masks, np.stack(sync.call("action_masks")))
        a = _actions(rng, masks)
        r1 = vec.step(a)
        r2 = sync.step(a)
        for x, y in zip(r1[:4], r2[:4]):
            np.testing.assert_allclose(x, y, atol=1e-9)
        if mode == AutoresetMode.SAME_STEP and r1[2].any():
            k = int(np.flatnonzero(r1[2])[0])
            assert r1[4]["final_info"]["record"][k] == r2[4]["final_info"]["record"][k]
        ends += int((r1[2] | r1[3]).sum())
    assert ends >= 5, "episodes ended and were reset"


def test_partners_are_called_once_per_step_for_the_batch():
    n = 6
    q, g = Counting("template", "questioner"), Counting("template", "guide")
    vec = NavigatorVectorEnv(n, games=GAMES, questioner=q, guide=g, **RULES)
    vec.reset(seed=0)
    assert q.calls == [n] and g.calls == [n], "the opening questions of all slots in one call"
    rng = np.random.default_rng(1)
    steps = 40
    for _ in range(steps):
        vec.step(_actions(rng, vec.action_masks()))
    assert len(g.calls) <= steps + 1 and sum(g.calls) > steps
    assert max(g.calls) > 1


def test_observations_are_fresh_and_batched():
    vec = NavigatorVectorEnv(3, games=GAMES, dict_obs=True, obs_key="obs", **RULES)
    o1, info = vec.reset(seed=0)
    assert o1["obs"].shape == (3, vec.single_observation_space["obs"].shape[0])
    np.testing.assert_array_equal(info["action_mask"].astype(bool), vec.action_masks())
    o2, *_ = vec.step(_actions(np.random.default_rng(0), vec.action_masks()))
    assert not np.shares_memory(o1["obs"], o2["obs"])
    o1["obs"][:] = 0  # a caller may write into what it kept


def test_text_form_and_reset_mask():
    vec = NavigatorVectorEnv(2, games=GAMES, observation="text", **RULES)
    obs, _ = vec.reset(seed=0)
    assert isinstance(obs["observations"], tuple) and all(
        t.startswith("Find the") for t in obs["observations"]
    )
    vec.step(np.array([2, 2]))
    obs, info = vec.reset(options={"reset_mask": np.array([True, False])})
    assert list(info["_action_mask"]) == [True, False]


def test_bad_arguments():
    with pytest.raises(NavigatorEnvError, match="num_envs"):
        NavigatorVectorEnv(0, games=GAMES)
    with pytest.raises(NavigatorEnvError, match="autoreset_mode"):
        NavigatorVectorEnv(2, games=GAMES, autoreset_mode="sometimes")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(NavigatorEnvError, match="reset: 1 seeds"):
            NavigatorVectorEnv(2, games=GAMES).reset(seed=[1])
