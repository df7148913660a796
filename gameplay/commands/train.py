"""``gameplay train KIND`` and ``gameplay eval KIND``: thin dispatchers to the trainers and evaluators in
:mod:`agents`, imported only when the command runs (so ``import gameplay`` never imports torch).

Each trainer is a function ``main(args) -> int`` taking the parsed arguments below; its config is a
YAML file whose keys are the fields of the trainer's config dataclass (``--show-config`` lists them
with their docs and defaults), and ``--set key=value`` overrides single fields.
"""

from __future__ import annotations

import argparse
import sys

from gameplay.policy import _load
from gameplay.threads import THREADS_HELP, limit_threads

TRAINERS = {
    "navigator": "agents.visitron.train:main",
    "pretrain": "agents.visitron.pretrain:main",
    "asker": "agents.asking.train:main",
    "asker-search": "agents.asking.search:main",
    "guide": "agents.seq2seq.train:main_guide",
    "guide-listener": "agents.seq2seq.listener_train:main",
    "questioner": "agents.seq2seq.train:main_questioner",
    "finetune": "agents.finetune.train:main",
    "dagger": "agents.dagger.train:main",
    "localizer": "agents.localizer.train:main",
}
#: Old names of trainers, still accepted for a release (each trainer has one name: its package, CLI
#: subcommand, config files and docs page).
ALIASES = {"gameplay": "finetune"}
EVALUATORS = {
    "navigator": "agents.visitron.eval:main",
    "asker": "agents.asking.eval:evaluate_main",
    "guide": "agents.seq2seq.eval:main_guide",
    "questioner": "agents.seq2seq.eval:main_questioner",
}


def register(sub: argparse._SubParsersAction) -> None:
    t = sub.add_parser("train", help="train a model: " + ", ".join(TRAINERS))
    t.add_argument("kind", choices=sorted([*TRAINERS, *ALIASES]))
    t.add_argument("--config", help="YAML config (see agents/configs/*-tiny.yaml)")
    t.add_argument("--data", default=None, help="data directory (laid out as ../shared/data)")
    t.add_argument("--out", help="output directory: checkpoints, logs; a rerun resumes from it")
    t.add_argument("--navigator", default=None, help="navigator checkpoint DIR (asker, gameplay)")
    t.add_argument(
        "--guide",
        default=None,
        help="guide name (gameplay): template, seq2seq:DIR, ...; guide-listener: the guide run to tune",
    )
    t.add_argument("--questioner", default=None, help="questioner name (gameplay)")
    t.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config field",
    )
    t.add_argument(
        "--show-config", action="store_true", help="list the config fields with docs and defaults, then exit"
    )
    t.set_defaults(func=_dispatch(TRAINERS))

    e = sub.add_parser("eval", help="evaluate a checkpoint: " + ", ".join(EVALUATORS))
    e.add_argument("kind", choices=sorted(EVALUATORS))
    e.add_argument(
        "--checkpoint", required=True, help="checkpoint directory (navigator: DIR1+DIR2 for an ensemble)"
    )
    e.add_argument("--ndh", required=True, help="NDH file of held-out instances")
    e.add_argument("--data", default=None, help="data directory (laid out as ../shared/data)")
    e.add_argument(
        "--path-type", default="planner_path", choices=["planner_path", "player_path", "trusted_path"]
    )
    e.add_argument(
        "--predictions", default=None, help="write the trajectories in leaderboard format (navigator)"
    )
    e.add_argument("--batch-size", type=int, default=32)
    e.add_argument(
        "--min-tokens",
        type=int,
        default=1,
        help="guide/questioner: generate at least this many tokens (choose it on validation houses)",
    )
    e.add_argument("--threads", type=int, default=None, help=THREADS_HELP)
    e.set_defaults(func=_dispatch(EVALUATORS, threads=True))


def _dispatch(table: dict[str, str], threads: bool = False):
    """The command that runs ``table[args.kind]``; with ``threads``, ``--threads`` is applied first,
    before the evaluator loads torch (trainers take a ``threads`` config field instead)."""

    def run(args: argparse.Namespace) -> int:
        if threads:
            limit_threads(args.threads)
        if args.kind in ALIASES and args.kind not in table:
            new = ALIASES[args.kind]
            print(
                f"gameplay {args.command} {args.kind}: renamed {new}; the old name goes in a later release",
                file=sys.stderr,
            )
            args.kind = new
        return int(_load(table[args.kind], f"{args.command} {args.kind}")(args) or 0)

    return run
