"""The navigator's Gymnasium envs: ``NavigatorVectorEnv`` (partners called once per step for the
batch) next to ``gymnasium.vector.SyncVectorEnv`` over the same single envs, with scripted partners
and with partners whose every call costs a fixed latency (a batched neural guide); and what the fresh
observations cost (the PettingZoo env's shared read-only arrays vs copies of them)."""

from __future__ import annotations

import time
import warnings

import numpy as np

from bench.bench_gameplay import _FixedCost
from gameplay.env import navigator_env, raw_env
from gameplay.navigator_env import NavigatorVectorEnv
from gameplay.policy import resolve
from scenarios.sets import load_game_set

GAMES = "procedural:20"
RULES = {"mode": "regular", "ask_every": 4}


def _partners(cost: float | None) -> dict:
    p = {"questioner": resolve("questioner", "template"), "guide": resolve("guide", "template")}
    return p if cost is None else {k: _FixedCost(v, cost) for k, v in p.items()}


def _vector_steps_per_s(vec, seconds: float) -> float:
    """Navigator steps/s (all slots) with random legal moves (STOP 5% of the time)."""
    rng = np.random.default_rng(0)
    vec.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        masks = vec.action_masks() if hasattr(vec, "action_masks") else np.stack(vec.call("action_masks"))
        acts = np.zeros(len(masks), dtype=np.int64)
        for i, m in enumerate(masks):
            moves = np.flatnonzero(m[2:]) + 2
            if len(moves) and rng.random() > 0.05:
                acts[i] = moves[int(rng.integers(len(moves)))]
        vec.step(acts)
        steps += len(masks)
    return steps / (time.perf_counter() - start)


def _compare(games, n: int, cost: float | None, seconds: float) -> tuple[float, float]:
    from gymnasium.vector import SyncVectorEnv

    p = _partners(cost)
    ours = NavigatorVectorEnv(n, games=games, questioner=p["questioner"], guide=p["guide"], **RULES)

    def single():
        q = _partners(cost)
        return navigator_env(games=games, questioner=q["questioner"], guide=q["guide"], **RULES)

    sync = SyncVectorEnv([single for _ in range(n)])
    # interleaved, best of 3: the two figures see the same machine load
    runs = [
        (_vector_steps_per_s(ours, seconds / 3), _vector_steps_per_s(sync, seconds / 3)) for _ in range(3)
    ]
    return max(r[0] for r in runs), max(r[1] for r in runs)


def _observe_us(copy: bool, seconds: float = 1.5) -> float:
    """Microseconds per navigator observation of the PettingZoo env, shared or copied arrays."""
    e = raw_env(games=GAMES, **RULES)
    e.reset(seed=0)
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(1000):
            o = e.observe("navigator")
            if copy:
                o = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in o.items()}
        n += 1000
    return 1e6 * (time.perf_counter() - start) / n


def _single_us(seconds: float = 2.0) -> tuple[float, float]:
    """(us per navigator_env step, of which us building the fresh numeric observation)."""
    e = navigator_env(games=GAMES, **RULES)
    rng = np.random.default_rng(0)
    e.reset(seed=0)
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        moves = np.flatnonzero(e.action_masks()[2:]) + 2
        a = int(moves[int(rng.integers(len(moves)))]) if len(moves) and rng.random() > 0.05 else 0
        _, _, term, trunc, _ = e.step(a)
        if term or trunc:
            e.reset()
        n += 1
    step = 1e6 * (time.perf_counter() - start) / n
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds / 2:
        for _ in range(1000):
            e._g.observe(0)
        n += 1000
    return step, 1e6 * (time.perf_counter() - start) / n


def run() -> dict:
    warnings.filterwarnings("ignore", module="gymnasium")
    games = load_game_set(GAMES)
    out: dict = {}
    for n in (16, 64):
        ours, sync = _compare(games, n, None, 3.0)
        out[f"scripted_partners_B{n}_vector_env_steps_per_s"] = round(ours)
        out[f"scripted_partners_B{n}_sync_vector_env_steps_per_s"] = round(sync)
        out[f"scripted_partners_B{n}_vector_over_sync"] = round(ours / sync, 2)
        ours, sync = _compare(games, n, 0.002, 4.5)
        out[f"fixed_cost_partners_B{n}_vector_env_steps_per_s"] = round(ours)
        out[f"fixed_cost_partners_B{n}_sync_vector_env_steps_per_s"] = round(sync)
        out[f"fixed_cost_partners_B{n}_vector_over_sync"] = round(ours / sync, 1)
    shared, copied = _observe_us(False), _observe_us(True)
    out["pettingzoo_observe_shared_readonly_us"] = round(shared, 2)
    out["pettingzoo_observe_copied_us"] = round(copied, 2)
    out["copy_over_shared"] = round(copied / shared, 2)
    step, obs = _single_us()
    out["navigator_env_step_us"] = round(step, 1)
    out["navigator_env_fresh_numeric_obs_us"] = round(obs, 1)
    out["fresh_obs_share_of_step"] = round(obs / step, 2)
    out["notes"] = (
        "steps = navigator decisions (all slots); regular mode, a question every 4 moves; fixed cost = "
        "2 ms per partner call whatever the batch; each pair interleaved, best of 3"
    )
    return out
