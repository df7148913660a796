"""Game-play speed: the env with scripted agents (raw, wrapped, PettingZoo's performance_benchmark),
next to a plain Python loop doing the same graph moves; scripted episodes per second; and the batched
runner vs the plain loop with a policy whose cost is one (batched) call.

The headline is the public ``env()`` with random legal actions as a share of a plain Python random walk
over the same graph, both measured in this run (interleaved rounds, the median round): a ratio holds
on a loaded machine where rates do not, so a regression shows. The env is fresh in each round, its
caches cold (the first seconds of any run, where most of the cost of observations and records is
building what is then memoised), and timed again warm. The target is >= 1% cold."""

from __future__ import annotations

import contextlib
import io
import random
import re
import time

import numpy as np

from gameplay.env import env, raw_env
from gameplay.play import BatchRunner, play_episode
from scenarios.sets import load_game_set

GAMES = "procedural:20"


def _agent_steps(e, seconds: float = 3.0) -> float:
    """Agent-steps/s with uniformly random legal navigator moves and fixed utterances."""
    e.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for agent in e.agent_iter(64):
            obs, _, term, trunc, _ = e.last()
            if term or trunc:
                a = None
            elif agent == "navigator":
                a = random.choice(np.flatnonzero(obs["action_mask"]).tolist())
            else:
                a = "which way?" if agent == "questioner" else "go straight"
            e.step(a)
            steps += 1
        if not e.agents:
            e.reset()
    return steps / (time.perf_counter() - start)


def _plain_loop(seconds: float = 2.0) -> float:
    """The floor: a plain Python random walk over the same adjacency lists (one move per step)."""
    e = raw_env(games=GAMES)
    adj = [[int(k) for k in a] for a in e.games.scenes[next(iter(e.games.scenes))].graph.adj]
    rng = random.Random(0)
    pos, steps, start = 0, 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(10_000):
            pos = rng.choice(adj[pos])
        steps += 10_000
    return steps / (time.perf_counter() - start)


def env_vs_plain_walk(rounds: int = 3, env_seconds: float = 2.0, walk_seconds: float = 1.0) -> dict:
    """The public ``env()`` (wrappers included, random legal actions) against the plain random walk,
    side by side: ``rounds`` interleaved measurements. Each round times the walk, then a fresh
    ``env()`` for ``env_seconds`` (its caches cold, as a user's first seconds: the headline), then the
    same env for as long again (warm). The rates and ratios of the median round (by the cold ratio),
    and every round's cold ratio."""
    runs = []
    for _ in range(rounds):
        walk = _plain_loop(walk_seconds)
        e = env(games=GAMES)
        cold = _agent_steps(e, env_seconds)
        warm = _agent_steps(e, env_seconds)
        runs.append((cold / walk, cold, walk, warm))
    ratio, rate, walk, warm = sorted(runs)[len(runs) // 2]
    return {
        "env_agent_steps_per_s": round(rate),
        "plain_walk_steps_per_s": round(walk),
        "env_over_plain_walk_percent": round(100 * ratio, 3),
        "warm_env_agent_steps_per_s": round(warm),
        "warm_env_over_plain_walk_percent": round(100 * warm / walk, 3),
        "rounds_percent": [round(100 * r[0], 3) for r in runs],
    }


def side_by_side(side: dict) -> str:
    """One line of :func:`env_vs_plain_walk`'s figures, for results.md and the terminal."""
    rounds = ", ".join(f"{r:.2f}%" for r in side["rounds_percent"])
    return (
        f"env() {side['env_agent_steps_per_s'] / 1e3:.1f}k agent-steps/s | plain walk "
        f"{side['plain_walk_steps_per_s'] / 1e6:.2f}M steps/s | ratio "
        f"{side['env_over_plain_walk_percent']:.2f}% (target >= 1%; rounds {rounds}) | warm env() "
        f"{side['warm_env_agent_steps_per_s'] / 1e3:.1f}k, {side['warm_env_over_plain_walk_percent']:.2f}%"
    )


def _pettingzoo_benchmark(e) -> float:
    from pettingzoo.test import performance_benchmark

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        performance_benchmark(e)
    m = re.search(r"([\d.]+) turns per second", buf.getvalue())
    return float(m.group(1)) if m else float("nan")


class _Walker:
    """A scripted navigator that never stops: a uniformly random legal move, seeded per slot."""

    def reset(self, seeds, slots=None):
        if slots is None:
            self.rngs, slots = {}, range(len(seeds))
        for s, seed in zip(slots, seeds):
            self.rngs[s] = random.Random(seed)

    def act(self, observations, infos=None, slots=None):
        slots = range(len(observations)) if slots is None else slots
        out = []
        for o, s in zip(observations, slots):
            legal = np.flatnonzero(o["action_mask"][2:]) + 2
            out.append(int(self.rngs[s].choice(legal.tolist())))
        return out


class _FixedCost:
    """Wraps a policy so that each call costs a fixed latency, whatever the batch size (like a neural
    forward pass on an accelerator, or on a CPU where batching is free per sequence)."""

    def __init__(self, inner, seconds: float = 0.002):
        self.inner = inner
        self.seconds = seconds

    def reset(self, seeds, slots=None):
        self.inner.reset(seeds, slots)

    def act(self, observations, infos=None, slots=None):
        time.sleep(self.seconds)  # the fixed cost of one call
        return self.inner.act(observations, infos, slots)


def _episodes_per_s(policies, rules, n: int, batch: int | None) -> float:
    episodes = [(i % 20, i) for i in range(n)]
    games = load_game_set(GAMES)  # generated once, outside the timing
    if batch is None:
        e = raw_env(games=games, **rules)
        t = time.perf_counter()
        for g, s in episodes:
            play_episode(e, policies, s, g)
    else:
        runner = BatchRunner(lambda: raw_env(games=games, **rules), policies, batch_size=batch)
        t = time.perf_counter()
        runner.run(episodes)
    return n / (time.perf_counter() - t)


def run() -> dict:
    from agents.scripted.guide import TemplateGuide
    from agents.scripted.questioner import TemplateQuestioner

    out: dict = {}
    side = env_vs_plain_walk()
    out["env()_vs_plain_walk"] = side_by_side(side)
    print(f"   env() vs plain walk: {out['env()_vs_plain_walk']}", flush=True)
    out.update({f"env()_vs_plain_walk.{k}": v for k, v in side.items()})
    floor = _plain_loop()
    raw = _agent_steps(raw_env(games=GAMES))
    wrapped = _agent_steps(env(games=GAMES))
    out["plain_python_graph_moves_per_s"] = round(floor)
    out["raw_env_agent_steps_per_s"] = round(raw)
    out["env()_agent_steps_per_s"] = round(wrapped)
    out["pettingzoo_performance_benchmark_raw_turns_per_s"] = round(
        _pettingzoo_benchmark(raw_env(games=GAMES))
    )
    out["pettingzoo_performance_benchmark_env()_turns_per_s"] = round(_pettingzoo_benchmark(env(games=GAMES)))
    out["wrapped_over_raw"] = round(wrapped / raw, 2)
    out["targets"] = (
        "env() >= 1% of the plain walk in the same run, raw >= 150k agent-steps/s, env() >= 35k, "
        "scripted >= 1000 episodes/s, batched B=64 >= 10x plain"
    )

    rules = {"mode": "regular", "ask_every": 4, "max_steps": 20}  # 20 navigator steps, 5 exchanges
    scripted = {"navigator": _Walker(), "questioner": TemplateQuestioner(), "guide": TemplateGuide()}
    out["scripted_episodes_per_s (20 steps, 5 exchanges)"] = round(
        _episodes_per_s(scripted, rules, 1000, None)
    )
    costly = {k: _FixedCost(v) for k, v in scripted.items()}
    plain = _episodes_per_s(costly, rules, 64, None)
    batched = _episodes_per_s(costly, rules, 640, 64)
    out["fixed_cost_policy_plain_loop_episodes_per_s"] = round(plain, 1)
    out["fixed_cost_policy_batch64_episodes_per_s"] = round(batched, 1)
    out["batch64_over_plain"] = round(batched / plain, 1)
    return out
