"""Train a navigator with stable-baselines3 + sb3-contrib ``MaskablePPO`` on ``navigator_env``.

Procedural houses, regular game-play (the env asks every ``ask_every`` moves), the template guide and
questioner inside the env, the flat numeric observation and ``action_masks()``. After training, the
navigator (argmax of the masked policy) plays one episode per held-out game: houses generated from
other seeds than the training houses. The project's random navigator plays the same games with the
same partners. Prints one JSON object: ``gp`` (trained) and ``random_gp`` (random), mean metres of goal
progress, with success rates and the training time::

    .venv/bin/pip install -e '.[rl]'
    .venv/bin/python examples/sb3_maskable_ppo.py            # the default length (500k steps), ~7 min on 1 core
    .venv/bin/python examples/sb3_maskable_ppo.py --timesteps 20000 --eval-games procedural:2:2
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

DEFAULTS = {
    "timesteps": 500_000,
    "train_games": "procedural:40:1",
    "eval_games": "procedural:20:2",
}


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--timesteps", type=int, default=DEFAULTS["timesteps"], help="navigator steps of training")
    p.add_argument("--train-games", default=DEFAULTS["train_games"], help="game-set spec to train on")
    p.add_argument(
        "--eval-games", default=DEFAULTS["eval_games"], help="held-out game-set spec (other houses)"
    )
    p.add_argument("--n-envs", type=int, default=4, help="environments in sb3's DummyVecEnv")
    p.add_argument("--n-steps", type=int, default=256, help="PPO rollout length per environment")
    p.add_argument("--ask-every", type=int, default=4, help="regular game-play: moves between questions")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--save", default=None, help="save the trained model to this path (.zip)")
    return p.parse_args(argv)


def _env_kwargs(games: Any, args: argparse.Namespace, max_degree: int) -> dict:
    return {
        "games": games,
        "questioner": "template",
        "guide": "template",
        "mode": "regular",
        "ask_every": args.ask_every,
        "max_degree": max_degree,
    }


def evaluate(model: Any, env: Any, seed: int) -> list[dict]:
    """One episode per game of ``env``'s set with the model's masked argmax; the episodes' metrics."""
    out = []
    for g in range(len(env.games.games)):
        obs, _ = env.reset(seed=seed + g, options={"game": g})
        while True:
            action, _ = model.predict(obs, action_masks=env.action_masks(), deterministic=True)
            obs, _, term, trunc, info = env.step(int(action))
            if term or trunc:
                out.append(info["record"].metrics)
                break
    return out


def evaluate_random(games: Any, args: argparse.Namespace, max_degree: int, seed: int) -> list[dict]:
    """The project's random navigator on the same games, seeds and partners."""
    from gameplay.env import raw_env
    from gameplay.play import play_episode
    from gameplay.policy import make_lineup

    kw = _env_kwargs(games, args, max_degree)
    policies = make_lineup("random", kw.pop("questioner"), kw.pop("guide"))
    e = raw_env(**kw)
    return [play_episode(e, policies, seed + g, g).metrics for g in range(len(e.games.games))]


def main(argv: Sequence[str] | None = None) -> dict:
    """Train, evaluate, print and return the JSON summary (``reward_curve``: mean episode reward of
    the episodes finished in each rollout, every k-th rollout for at most 50 or so points)."""
    args = parse_args(argv)
    import torch
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    from gameplay.env import navigator_env
    from scenarios.sets import load_game_set

    torch.set_num_threads(args.threads)
    train, held_out = load_game_set(args.train_games), load_game_set(args.eval_games)
    if set(train.scenes) & set(held_out.scenes):
        raise SystemExit(
            f"--eval-games {args.eval_games!r} shares houses with --train-games {args.train_games!r}"
        )
    max_degree = max(train.max_degree, held_out.max_degree)

    vec = make_vec_env(
        navigator_env, n_envs=args.n_envs, seed=args.seed, env_kwargs=_env_kwargs(train, args, max_degree)
    )

    class Curve(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.curve: list[float] = []
            self._rollout: list[float] = []

        def _on_step(self) -> bool:
            self._rollout += [i["episode"]["r"] for i in self.locals["infos"] if "episode" in i]
            return True

        def _on_rollout_end(self) -> None:
            if self._rollout:
                self.curve.append(round(float(np.mean(self._rollout)), 3))
            self._rollout = []

    model = MaskablePPO(
        "MlpPolicy",
        vec,
        n_steps=args.n_steps,
        batch_size=256,
        n_epochs=4,
        learning_rate=3e-4,
        gamma=0.95,
        ent_coef=0.01,
        policy_kwargs={"net_arch": [128, 128]},
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    curve = Curve()
    t = time.perf_counter()
    model.learn(args.timesteps, callback=curve)
    seconds = time.perf_counter() - t
    if args.save:
        model.save(args.save)

    eval_seed = 10_000
    trained = evaluate(model, navigator_env(**_env_kwargs(held_out, args, max_degree)), eval_seed)
    rand = evaluate_random(held_out, args, max_degree, eval_seed)
    mean = lambda ms, k: round(float(np.mean([m[k] for m in ms])), 3)  # noqa: E731
    summary = {
        "gp": mean(trained, "gp"),
        "random_gp": mean(rand, "gp"),
        "sr": mean(trained, "sr"),
        "random_sr": mean(rand, "sr"),
        "episodes": len(trained),
        "timesteps": args.timesteps,
        "train_games": args.train_games,
        "eval_games": args.eval_games,
        "train_seconds": round(seconds, 1),
        "torch_threads": args.threads,
        "reward_curve": curve.curve[:: max(1, len(curve.curve) // 50)],
    }
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
