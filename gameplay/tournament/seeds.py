"""The same tournament run for several training seeds: lineup means and paired differences, pooled.

``python -m gameplay.tournament.seeds DIR [DIR ...] --reference LINEUP`` reads tournament folders whose
lineups share names (one folder per training seed of the agents, the same games and episode seeds in
each), averages each game's metrics over its episodes and then over the folders, and prints per lineup
the mean [95% bootstrap CI over games] of each metric, its mean per folder, and the difference from
``--reference`` paired over the games (:func:`gameplay.tournament.stats.paired_bootstrap`). Only games
that every folder has for that lineup count. This is the project's "mean of at least 3 seeds with a
paired CI over the same games" for any tournament.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from gameplay.tournament.stats import bootstrap_ci, game_means, paired_bootstrap

__all__ = ["pooled_means", "pooled_tables", "seed_table", "print_report", "main"]

METRICS = ("gp", "sr", "spl", "ndtw", "questions")


def pooled_means(
    dirs: Sequence[str | Path], metric: str
) -> tuple[dict[str, dict[tuple, float]], dict[str, list[float]]]:
    """(lineup -> game -> ``metric`` averaged over its episodes and the folders, lineup -> its mean in
    each folder), over the lineups and games every folder has."""
    return pooled_tables(dirs, [metric])[metric]


def pooled_tables(
    dirs: Sequence[str | Path], metrics: Sequence[str]
) -> dict[str, tuple[dict[str, dict[tuple, float]], dict[str, list[float]]]]:
    """:func:`pooled_means` of each metric, reading each folder once."""
    from gameplay.tournament.store import ResultStore

    per_dir: list[dict[str, list[dict]]] = []
    for d in dirs:
        with ResultStore.read(Path(d)) as store:
            rows = store.rows(["lineup", "scenario", "game_id", "seed", *metrics])
        by: dict[str, list[dict]] = {}
        for r in rows:
            by.setdefault(r["lineup"], []).append(r)
        per_dir.append(by)
    return {m: _pool([{n: game_means(rs, m) for n, rs in by.items()} for by in per_dir]) for m in metrics}


def _pool(
    per_dir: list[dict[str, dict[tuple, float]]],
) -> tuple[dict[str, dict[tuple, float]], dict[str, list[float]]]:
    """Per-folder game means pooled over the folders (the lineups and games every folder has)."""
    lineups = sorted(set.intersection(*(set(t) for t in per_dir))) if per_dir else []
    pooled, per_seed = {}, {}
    for name in lineups:
        games = sorted(set.intersection(*(set(t[name]) for t in per_dir)))
        pooled[name] = {g: float(np.mean([t[name][g] for t in per_dir])) for g in games}
        per_seed[name] = [float(np.mean([t[name][g] for g in games])) for t in per_dir]
    return pooled, per_seed


def seed_table(
    dirs: Sequence[str | Path], reference: str | None, metrics: Sequence[str] = METRICS
) -> list[str]:
    """The markdown lines: one row per lineup, per metric its pooled mean [CI] (per-folder means), then
    its paired difference from ``reference``."""
    tables = pooled_tables(dirs, metrics)
    lineups = list(tables[metrics[0]][0])
    if not lineups:
        raise ValueError(f"{', '.join(map(str, dirs))}: no lineup that every folder has")
    if reference is not None and reference not in lineups:
        raise ValueError(f"--reference {reference!r} is not a lineup of every folder ({', '.join(lineups)})")
    head = [f"{m} (per folder)" for m in metrics]
    if reference is not None:
        head += [f"{m} - {reference}" for m in metrics]
    lines = ["| lineup | games | " + " | ".join(head) + " |", "|---" * (len(head) + 2) + "|"]
    for name in lineups:
        cells = []
        for m in metrics:
            games, seeds = tables[m][0][name], tables[m][1][name]
            ci = bootstrap_ci(list(games.values()))
            cells.append(
                f"{ci.mean:.2f} [{ci.lo:.2f}, {ci.hi:.2f}] ({' / '.join(f'{v:.2f}' for v in seeds)})"
            )
        if reference is not None:
            cells += [_paired(tables[m][0], name, reference) for m in metrics]
        lines.append(f"| {name} | {len(tables[metrics[0]][0][name])} | " + " | ".join(cells) + " |")
    return lines


def _paired(games: Mapping[str, Mapping[tuple, float]], name: str, reference: str) -> str:
    if name == reference:
        return ""
    t = paired_bootstrap(games[name], games[reference])
    return f"{t.diff.mean:+.2f} [{t.diff.lo:+.2f}, {t.diff.hi:+.2f}]"


def print_report(prog: str, lines: Callable[[], Iterable[str]]) -> int:
    """Print the lines of a report over result folders; bad input (a missing folder, an unknown lineup:
    ValueError or OSError) is one line on stderr that names the tool, and status 2."""
    try:
        print("\n".join(lines()))
    except (ValueError, OSError) as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return 2
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gameplay.tournament.seeds", description=__doc__)
    p.add_argument("dirs", nargs="+", help="tournament folders, one per training seed")
    p.add_argument("--reference", default=None, help="lineup the others are paired against")
    p.add_argument("--metrics", default=",".join(METRICS), help="comma-separated metric columns")
    a = p.parse_args(argv)
    metrics = [m for m in a.metrics.split(",") if m]
    return print_report("gameplay.tournament.seeds", lambda: seed_table(a.dirs, a.reference, metrics))


if __name__ == "__main__":
    raise SystemExit(main())
