"""``gameplay info``: a short summary of the houses and games of a game set (the demo's first lines)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from scenarios.sets import load_game_set


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="summarise the houses and games of a game set")
    p.add_argument(
        "--games",
        default="procedural:1",
        help="game set (procedural:N[:SEED], cvdn[:SCANS], ndh:FILE, r2r:FILE)",
    )
    p.add_argument("--data", default=None, help="data directory (laid out as ../shared/data)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=run)


def summarise(spec: str, data_dir: str | None) -> list[dict]:
    """One summary dict per house of the set: graph statistics, rooms, objects, games."""
    gs = load_game_set(spec, data_dir)
    out = []
    for scene in gs.scenes.values():
        s = scene.summary()
        s["games_in_set"] = sum(1 for g in gs.games if g.scan == scene.name)
        example = next((g for g in gs.games if g.scan == scene.name), None)
        if example is not None:
            d = scene.graph.closest(example.start, example.end_panos)[1]
            s["example_game"] = (
                f"{example.hint} Start in {scene.room_name(example.start)}, {d:.1f} m from the goal region."
            )
        out.append(s)
    return out


def run(args: argparse.Namespace) -> int:
    rows = summarise(args.games, args.data)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    for s in rows:
        print(
            f"{s['name']} ({s['kind']}): {s['viewpoints']} viewpoints, {s['edges']} edges, "
            f"mean degree {s['mean_degree']:.1f} (max {s['max_degree']}), mean edge {s['mean_edge_length']:.2f} m, "
            f"{s['regions']} rooms, {s['objects']} object kinds, {s['games']} games"
        )
        if "example_game" in s:
            print(f"  e.g. {s['example_game']}")
    return 0


def default_data_dir() -> str | None:
    """``../shared/data`` beside the checkout when present (for the demo), else None."""
    here = Path(__file__).resolve().parents[2].parent / "shared" / "data"
    return str(here) if (here / "matterport").is_dir() else None
