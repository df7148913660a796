"""``gameplay play``: play the games of a set with a lineup of agents; print mean metrics as JSON."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from gameplay.env import raw_env
from gameplay.metrics import LOCALIZATION_KEYS, mean_metrics
from gameplay.play import BatchRunner, play_episode
from gameplay.policy import NO_LOCALIZER, REGISTRY, lineup_labels, make_lineup
from gameplay.record import EpisodeRecord
from gameplay.state import GameConfig
from gameplay.threads import THREADS_HELP, limit_threads
from scenarios.sets import load_game_set

SUMMARY_KEYS = ("gp", "spl", "sr", "osr", "ndtw", "questions", "steps")
#: The localizer of ``--guide-blind`` games when ``--localizer`` is not given.
DEFAULT_LOCALIZER = "filter"


def add_game_options(p: argparse.ArgumentParser) -> None:
    """Options shared by commands that set up games (play, eval)."""
    p.add_argument(
        "--games",
        default="procedural:20",
        help="game set: procedural:N[:SEED], cvdn[:SCANS], ndh:FILE, r2r:FILE",
    )
    p.add_argument(
        "--data", default=None, help="data directory (laid out as ../shared/data); needed for real houses"
    )
    p.add_argument(
        "--mode",
        choices=["regular", "general"],
        default="general",
        help="regular: ask every --ask-every steps (RMM); general: the navigator decides",
    )
    p.add_argument("--action-space", choices=["viewpoint", "turn"], default="viewpoint")
    p.add_argument("--lookahead", type=int, default=5, help="shortest-path steps the guide sees")
    p.add_argument("--ask-every", type=int, default=4)
    p.add_argument("--max-turns", type=int, default=20)
    p.add_argument("--max-steps", type=int, default=None, help="default 40 (viewpoint) or 80 (turn-based)")
    p.add_argument("--question-cost", type=float, default=0.0)
    p.add_argument(
        "--question-budget",
        type=int,
        default=None,
        help="questions per episode: ASK is masked (regular mode stops asking) after N (default: unlimited)",
    )
    p.add_argument(
        "--guide-blind",
        action="store_true",
        help="the guide is not told where the navigator is: it locates it first (docs/localization.md)",
    )


def game_rules(args: argparse.Namespace) -> dict:
    return {
        "mode": args.mode,
        "action_space": args.action_space,
        "lookahead": args.lookahead,
        "ask_every": args.ask_every,
        "max_turns": args.max_turns,
        "max_steps": args.max_steps,
        "question_cost": args.question_cost,
        "question_budget": args.question_budget,
        **({"guide_blind": True} if getattr(args, "guide_blind", False) else {}),
    }


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("play", help="play games with a lineup of agents and print mean metrics")
    add_game_options(p)
    p.add_argument(
        "--navigator",
        default="follower",
        help="random, oracle, follower, target-only, human, visitron:CKPT[+CKPT...], module:Class",
    )
    p.add_argument("--questioner", default="template", help="template, human, seq2seq:CKPT, module:Class")
    p.add_argument(
        "--guide", default="template", help="template, random-answer, human, seq2seq:CKPT, module:Class"
    )
    p.add_argument(
        "--asking",
        default=None,
        help="general mode: never, always, every:K, random:P, uncertainty:T, oracle, learned:CKPT[:T], "
        "rl:DIR[:T]; add ,budget=N for at most N questions per episode (every:4,budget=3)",
    )
    p.add_argument(
        "--localizer",
        default=None,
        help=f"with --guide-blind: where the guide believes the navigator is: {', '.join(sorted(REGISTRY['localizer']))}, "
        f"module:Class, or {NO_LOCALIZER} (the guide locates itself; default {DEFAULT_LOCALIZER})",
    )
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="play N games drawn from the set with the seed (default: every game once)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument(
        "--render", choices=["ansi"], default=None, help="print each step (plays one episode at a time)"
    )
    p.add_argument(
        "--out",
        default=None,
        help="directory for records.jsonl (one JSON record per episode) and summary.json",
    )
    p.add_argument("--threads", type=int, default=None, help=THREADS_HELP)
    p.set_defaults(func=run)


def episode_list(n_games: int, episodes: int | None, seed: int) -> list[tuple[int, int]]:
    """(game index, seed) pairs: every game once, or ``episodes`` games drawn with ``seed``. The seed of an
    episode depends only on (seed, game), so subsets of one set are paired."""
    if episodes is None:
        idx = list(range(n_games))
    else:
        rng = np.random.default_rng(seed)
        idx = rng.choice(n_games, size=episodes, replace=episodes > n_games).tolist()
    return [(int(i), seed * 1_000_003 + int(i)) for i in idx]


def summarise(records: list[EpisodeRecord], blind: bool = False) -> dict:
    """Mean metrics over the episodes; ``blind`` (a blind guide) adds the localization metrics
    (``le`` is mean LE), each the mean over the episodes that have it (null when none does)."""
    out = {k: float(np.mean([r.metrics[k] for r in records])) if records else 0.0 for k in SUMMARY_KEYS}
    if blind:
        means = mean_metrics([r.metrics for r in records], LOCALIZATION_KEYS)
        out.update({k: means.get(k) for k in LOCALIZATION_KEYS})
    out["episodes"] = len(records)
    return out


def write_records(out_dir: str | Path, records: list[EpisodeRecord], summary: dict) -> None:
    """Write records.jsonl and summary.json atomically (temp file + rename)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name, text in (
        ("records.jsonl", "".join(r.to_json() + "\n" for r in records)),
        ("summary.json", json.dumps(summary, indent=2) + "\n"),
    ):
        tmp = out / f".{name}.tmp"
        tmp.write_text(text)
        os.replace(tmp, out / name)


def _option_of(message: str) -> str:
    """The command-line option a GameConfig message is about (``GameConfig.max_turns ...`` -> ``--max-turns``)."""
    field = message.split("GameConfig.", 1)[1].split(" ", 1)[0] if "GameConfig." in message else ""
    return f"--{field.replace('_', '-')}: " if field else ""


def run(args: argparse.Namespace) -> int:
    rules = game_rules(args)
    try:
        GameConfig(**rules)  # the rules' own checks, before any game is loaded
    except ValueError as exc:
        print(f"gameplay play: {_option_of(str(exc))}{exc}", file=sys.stderr)
        return 2
    for option, value, least in (
        ("--episodes", args.episodes, 0),
        ("--batch-size", args.batch_size, 1),
        ("--seed", args.seed, 0),
    ):
        if value is not None and value < least:
            print(f"gameplay play: {option}: must be an integer >= {least}, not {value}", file=sys.stderr)
            return 2
    limit_threads(args.threads)  # before any agent loads torch
    games = load_game_set(args.games, args.data)
    if args.asking is not None and args.mode != "general":
        print(
            "gameplay play: --asking needs --mode general (regular mode asks every --ask-every steps)",
            file=sys.stderr,
        )
        return 2
    if args.localizer is not None and not args.guide_blind:
        print("gameplay play: --localizer needs --guide-blind (a sighted guide knows where the navigator is)",
              file=sys.stderr)  # fmt: skip
        return 2
    localizer = (args.localizer or DEFAULT_LOCALIZER) if args.guide_blind else None
    lineup = make_lineup(args.navigator, args.questioner, args.guide, args.asking, localizer=localizer)
    episodes = episode_list(len(games), args.episodes, args.seed)
    interactive = args.render is not None or "human" in (args.navigator, args.questioner, args.guide)
    if interactive:
        from gameplay.env import env as make_env

        e = make_env(games=games, render_mode=args.render, **rules)
        records = []
        for game, seed in episodes:
            records.append(play_episode(e, lineup, seed, game))
            if args.render:
                print(e.unwrapped.render())
    else:
        from scenarios.features import SemanticFeatures

        features = SemanticFeatures(games.scenes)  # one store shared by all the runner's envs
        runner = BatchRunner(
            lambda: raw_env(games=games, features=features, **rules),
            lineup,
            batch_size=min(args.batch_size, len(episodes)),
        )
        records = runner.run(episodes)
    labels = lineup_labels(args.navigator, args.questioner, args.guide, args.asking, localizer)
    for rec in records:  # who played, as a tournament's records say it (the viewer shows it)
        rec.lineup = dict(labels)
    summary = summarise(records, blind=args.guide_blind)
    if args.out:
        write_records(args.out, records, summary)
    print(json.dumps(summary))
    return 0
