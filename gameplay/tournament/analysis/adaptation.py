"""The adaptation matrix of tournaments whose lineups are named ``NAVIGATOR@GUIDE``.

``python -m gameplay.tournament.analysis.adaptation DIR [DIR ...] --start start`` prints, over the (game, seed)
episodes that every lineup of every folder has, the mean GP [95% bootstrap CI] of each navigator (rows)
with each guide (columns); for each navigator fine-tuned with a guide (row ``ft-G`` and column ``G``) the
paired difference from the ``--start`` navigator with that guide in GP, SR, SPL, nDTW and questions;
and the self-play against cross-play gaps. Several folders are several training seeds of the same
lineups on the same episodes: each episode's metrics are averaged over the folders first, so the CIs
are over episodes, paired across lineups, and the seed means are listed beside the matrix.

Gaps, for a navigator ``ft-G`` tuned with guide ``G``: by row, GP(ft-G @ G) - mean GP(ft-G @ other
guides); by column, GP(ft-G @ G) - mean GP(ft-X @ G) over the other fine-tuned navigators ``ft-X``.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gameplay.tournament.seeds import print_report

__all__ = ["load_cells", "load_seeds", "matrix_rows", "main"]

METRICS = ("gp", "sr", "spl", "ndtw", "questions")


def load_cells(out: str | Path) -> tuple[list[tuple], dict[tuple[str, str], np.ndarray]]:
    """(common episode keys, (navigator, guide) -> (E, len(METRICS)) metrics on those episodes) of one
    tournament folder."""
    from gameplay.tournament.store import ResultStore

    with ResultStore.read(Path(out)) as store:
        rows = store.rows(["lineup", "scenario", "game_id", "seed", *METRICS])
    by: dict[tuple[str, str], dict[tuple, list[float]]] = {}
    for r in rows:
        nav, _, guide = r["lineup"].partition("@")
        by.setdefault((nav, guide), {})[(r["scenario"], r["game_id"], r["seed"])] = [r[m] for m in METRICS]
    keys = sorted(set.intersection(*(set(v) for v in by.values()))) if by else []
    return keys, {cell: np.array([v[k] for k in keys], dtype=float) for cell, v in by.items()}


def load_seeds(
    outs: Sequence[str | Path],
) -> tuple[list[tuple], dict[tuple[str, str], np.ndarray], dict[tuple[str, str], list[float]]]:
    """:func:`load_cells` of several folders (training seeds): the episodes and cells all of them have,
    each episode's metrics averaged over the folders, and each cell's mean GP per folder."""
    loaded = [load_cells(o) for o in outs]
    keys = sorted(set.intersection(*(set(k) for k, _ in loaded))) if loaded else []
    names = set.intersection(*(set(c) for _, c in loaded)) if loaded else set()
    per = []
    for k, cells in loaded:
        row_of = {key: i for i, key in enumerate(k)}
        pos = [row_of[x] for x in keys]
        per.append({n: cells[n][pos] for n in names})
    cells = {n: np.mean([p[n] for p in per], axis=0) for n in names}
    seed_gp = {n: [float(p[n][:, 0].mean()) for p in per] for n in names}
    return keys, cells, seed_gp


def _ci(x: np.ndarray, idxs: list[np.ndarray]) -> tuple[float, float, float]:
    boots = [x[i].mean() for i in idxs]
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return float(x.mean()), float(lo), float(hi)


def matrix_rows(
    outs: str | Path | Sequence[str | Path], start: str = "start", n_resamples: int = 5000, seed: int = 0
) -> list[str]:
    """The matrix, the before/after table and the gaps as markdown lines."""
    outs = [outs] if isinstance(outs, (str, Path)) else list(outs)
    keys, cells, seed_gp = load_seeds(outs)
    if not keys:
        raise ValueError(f"{', '.join(map(str, outs))}: no episode that every lineup has")
    rng = np.random.default_rng(seed)
    idxs = [rng.integers(len(keys), size=len(keys)) for _ in range(n_resamples)]
    navs = sorted({n for n, _ in cells}, key=lambda n: (n != start, n))
    guides = sorted({g for _, g in cells})
    lines = [
        f"{len(keys)} episodes every lineup has, {len(outs)} folder(s)",
        "",
        "| navigator \\ guide | " + " | ".join(guides) + " |",
    ]
    lines.append("|---" * (len(guides) + 1) + "|")
    for n in navs:
        cols = [("{:.2f} [{:.2f}, {:.2f}]".format(*_ci(cells[(n, g)][:, 0], idxs)) if (n, g) in cells else "")
                for g in guides]  # fmt: skip
        lines.append(f"| {n} | " + " | ".join(cols) + " |")
    if len(outs) > 1:
        lines += ["", "GP per folder: " + "; ".join(
            f"{n}@{g} " + " / ".join(f"{v:.2f}" for v in seed_gp[(n, g)]) for n in navs for g in guides
            if (n, g) in cells)]  # fmt: skip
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
    return lines + ["", *_gap_rows(cells, guides, idxs)]


def _gap_rows(
    cells: dict[tuple[str, str], np.ndarray], guides: list[str], idxs: list[np.ndarray]
) -> list[str]:
    """Self-play minus cross-play GP of each ``ft-G`` navigator, by row and by column (module docstring),
    paired over the episodes, and whether self-play is that row's best column."""
    lines = [
        "| self-play - cross-play (GP) | by row | by column | best column of the row |",
        "|---|---|---|---|",
    ]
    tuned = [g for g in guides if all((f"ft-{g}", h) in cells for h in guides)]
    for g in tuned:
        own = cells[(f"ft-{g}", g)][:, 0]
        row = np.mean([cells[(f"ft-{g}", h)][:, 0] for h in guides if h != g], axis=0)
        col = (
            np.mean([cells[(f"ft-{x}", g)][:, 0] for x in tuned if x != g], axis=0)
            if len(tuned) > 1
            else None
        )
        best = max(guides, key=lambda h: cells[(f"ft-{g}", h)][:, 0].mean())
        by_col = "{:+.2f} [{:+.2f}, {:+.2f}]".format(*_ci(own - col, idxs)) if col is not None else ""
        lines.append(
            f"| ft-{g} | "
            + "{:+.2f} [{:+.2f}, {:+.2f}]".format(*_ci(own - row, idxs))
            + f" | {by_col} | {best} |"
        )
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gameplay.tournament.analysis.adaptation", description=__doc__)
    p.add_argument("dirs", nargs="+", help="tournament folders with NAVIGATOR@GUIDE lineups (training seeds)")
    p.add_argument("--start", default="start", help="the navigator before fine-tuning")
    a = p.parse_args(argv)
    return print_report("gameplay.tournament.analysis.adaptation", lambda: matrix_rows(a.dirs, a.start))


if __name__ == "__main__":
    raise SystemExit(main())
