"""The adaptation matrix of a tournament whose lineups are named ``NAVIGATOR@GUIDE``.

``python -m agents.finetune.adaptation DIR --start start`` prints, over the (game, seed) episodes that
every lineup has, the mean GP [95% bootstrap CI] of each navigator (rows) with each guide (columns), and
for each navigator fine-tuned with a guide (row ``ft-G`` and column ``G``) the paired difference from the
``--start`` navigator with that guide in GP, SR, SPL, nDTW and questions.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["load_cells", "matrix_rows", "main"]

METRICS = ("gp", "sr", "spl", "ndtw", "questions")


def load_cells(out: str | Path) -> tuple[list[tuple], dict[tuple[str, str], np.ndarray]]:
    """(common episode keys, (navigator, guide) -> (E, len(METRICS)) metrics on those episodes)."""
    from gameplay.tournament.store import ResultStore

    with ResultStore.read(Path(out)) as store:
        rows = store.rows(["lineup", "scenario", "game_id", "seed", *METRICS])
    by: dict[tuple[str, str], dict[tuple, list[float]]] = {}
    for r in rows:
        nav, _, guide = r["lineup"].partition("@")
        by.setdefault((nav, guide), {})[(r["scenario"], r["game_id"], r["seed"])] = [r[m] for m in METRICS]
    keys = sorted(set.intersection(*(set(v) for v in by.values()))) if by else []
    return keys, {cell: np.array([v[k] for k in keys], dtype=float) for cell, v in by.items()}


def _ci(x: np.ndarray, idxs: list[np.ndarray]) -> tuple[float, float, float]:
    boots = [x[i].mean() for i in idxs]
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return float(x.mean()), float(lo), float(hi)


def matrix_rows(out: str | Path, start: str = "start", n_resamples: int = 5000, seed: int = 0) -> list[str]:
    """The matrix and the before/after table as markdown lines."""
    keys, cells = load_cells(out)
    if not keys:
        raise ValueError(f"{out}: no episode that every lineup has")
    rng = np.random.default_rng(seed)
    idxs = [rng.integers(len(keys), size=len(keys)) for _ in range(n_resamples)]
    navs = sorted({n for n, _ in cells}, key=lambda n: (n != start, n))
    guides = sorted({g for _, g in cells})
    lines = [
        f"{len(keys)} episodes every lineup has",
        "",
        "| navigator \\ guide | " + " | ".join(guides) + " |",
    ]
    lines.append("|---" * (len(guides) + 1) + "|")
    for n in navs:
        cols = [("{:.2f} [{:.2f}, {:.2f}]".format(*_ci(cells[(n, g)][:, 0], idxs)) if (n, g) in cells else "")
                for g in guides]  # fmt: skip
        lines.append(f"| {n} | " + " | ".join(cols) + " |")
    lines += [
        "",
        "| fine-tuned and played with | " + " | ".join(METRICS) + " |",
        "|---" * (len(METRICS) + 1) + "|",
    ]
    for g in guides:
        tuned = f"ft-{g}"
        if (start, g) not in cells or (tuned, g) not in cells:
            continue
        a, b = cells[(tuned, g)], cells[(start, g)]
        diffs = [
            "{:+.3f} [{:+.3f}, {:+.3f}]".format(*_ci(a[:, j] - b[:, j], idxs)) for j in range(len(METRICS))
        ]
        lines.append(f"| {tuned} @ {g} | " + " | ".join(diffs) + " |")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.finetune.adaptation", description=__doc__)
    p.add_argument("dir", help="tournament folder with NAVIGATOR@GUIDE lineups")
    p.add_argument("--start", default="start", help="the navigator before fine-tuning")
    a = p.parse_args(argv)
    try:
        print("\n".join(matrix_rows(a.dir, a.start)))
    except (ValueError, OSError) as e:
        print(f"agents.finetune.adaptation: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
