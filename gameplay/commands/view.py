"""``gameplay view``: write the static HTML viewer of a records folder or a tournament directory."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="write a static HTML viewer (maps, dialog, leaderboard) of a records folder or tournament",
        description="Write a self-contained static site (opens from disk) that replays the episodes of "
        "RECORDS on top-down maps with their dialog, and shows a tournament's leaderboard and plots.",
    )
    p.add_argument(
        "records", metavar="RECORDS", help="a `play --out` folder (records.jsonl) or a tournament directory"
    )
    p.add_argument("--out", required=True, help="directory for the site (index.html and its files)")
    p.add_argument("--data", default=None, help="data directory, for episodes in real houses")
    p.add_argument(
        "--games",
        default=None,
        help="game set of the records when their houses cannot name it (ndh:FILE, ...)",
    )
    p.add_argument(
        "--lookahead",
        type=int,
        default=5,
        help="the guide's look-ahead of a records folder (tournaments know theirs)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gameplay.view import build_site

    s = build_site(args.records, args.out, data_dir=args.data, games=args.games, lookahead=args.lookahead)
    print(
        f"viewer of {s.episodes} episodes ({s.kind}, {s.groups} game/seed groups, {s.houses} houses, "
        f"{s.bytes / 1e6:.1f} MB): {s.index}"
    )
    return 0
