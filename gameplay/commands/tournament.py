"""``gameplay tournament run|report|status``: play a tournament spec into a results directory, resume
it after an interruption, and write its report."""

from __future__ import annotations

import argparse
import sys

from gameplay.threads import THREADS_HELP, limit_threads

HELP_SPEC = "tournament spec (YAML): lineups, scenarios, rules, seeds; see scenarios/tournaments/demo.yaml"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tournament", help="run tournaments of lineups on shared games, and report on them")
    tsub = p.add_subparsers(dest="tournament_command", metavar="ACTION", required=True)

    r = tsub.add_parser("run", help="play every episode of a spec not yet in DIR (resumable)")
    r.add_argument("spec", help=HELP_SPEC)
    r.add_argument(
        "--out", required=True, help="results directory (results.sqlite, spec.yaml); rerun to resume"
    )
    r.add_argument(
        "--data", default=None, help="data directory for real houses (overrides the spec's 'data')"
    )
    r.add_argument(
        "--workers",
        type=int,
        default=None,
        help="processes (local; 1 = this process, the default) or Ray actors (default: one per CPU)",
    )
    r.add_argument("--backend", choices=["local", "ray"], default="local")
    r.add_argument(
        "--address", default=None, help="Ray cluster address (default: start a local Ray instance)"
    )
    r.add_argument(
        "--batch-size",
        type=int,
        default=16,
        help="episodes in flight per worker (results do not depend on it)",
    )
    r.add_argument("--threads", type=int, default=None, help=THREADS_HELP)
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=run)

    rep = tsub.add_parser("report", help="write report.md, report.json, leaderboard.csv and plots into DIR")
    rep.add_argument("dir", help="results directory of `gameplay tournament run`")
    rep.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples")
    rep.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    rep.set_defaults(func=report)

    st = tsub.add_parser("status", help="episodes done / planned per lineup")
    st.add_argument("dir", help="results directory")
    st.set_defaults(func=show_status)


def run(args: argparse.Namespace) -> int:
    from gameplay.tournament.runner import run_tournament
    from gameplay.tournament.spec import load_spec

    if args.address and args.backend != "ray":
        print("gameplay tournament: --address needs --backend ray", file=sys.stderr)
        return 2
    limit_threads(args.threads)
    spec = load_spec(args.spec)
    workers = args.workers if args.workers is not None else (1 if args.backend == "local" else None)
    run_tournament(
        spec,
        args.out,
        data_dir=args.data,
        workers=workers,
        backend=args.backend,
        address=args.address,
        batch_size=args.batch_size,
        progress=not args.no_progress,
    )
    return 0


def report(args: argparse.Namespace) -> int:
    from gameplay.tournament.report import write_report

    path = write_report(args.dir, n_resamples=args.resamples, seed=args.seed)
    print(path)
    return 0


def show_status(args: argparse.Namespace) -> int:
    from gameplay.tournament.report import status

    rows = status(args.dir)
    width = max(len(r["lineup"]) for r in rows)
    done = total = 0
    for r in rows:
        t = "?" if r["total"] is None else str(r["total"])
        print(f"{r['lineup']:<{width}}  {r['done']:>6} / {t}")
        done += r["done"]
        total += r["total"] or 0
    print(f"{'all':<{width}}  {done:>6} / {total or '?'}")
    return 0
