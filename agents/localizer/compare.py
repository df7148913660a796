"""Paired differences between localizers in a tournament: a group of lineups (the learned localizer's
training seeds), averaged per game, against one reference lineup (the filter), over the same games and
seeds, with 95% paired bootstrap CIs (:func:`gameplay.tournament.stats.paired_bootstrap`) for each
metric: LE, LE at the last answer, accuracy at 0 and 3 m, DTC, GP, SR, SPL, nDTW, OSR and questions.
The tournament report pairs GP only; this pairs the localization and path metrics too (any comparison of
seed groups: pre-training rows, fine-tuned against start navigators)::

    python -m agents.localizer.compare runs/loc-learned-cvdn \\
        --lineups blind-learned-s0,blind-learned-s1,blind-learned-s2 --against blind-filter
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from scenarios.errors import ScenarioError

__all__ = ["METRICS", "paired_differences", "main"]

#: The metrics compared (lower LE is better; higher accuracy, GP, SR, SPL, nDTW and OSR are).
METRICS = ("le", "le_last", "loc_acc_0m", "loc_acc_3m", "dtc", "gp", "sr", "spl", "ndtw", "osr", "questions")


def _group_means(rows: list[dict], lineups: Sequence[str], metric: str) -> dict[tuple, float]:
    """(scenario, game) -> the mean over ``lineups`` of each lineup's mean over the game's seeds."""
    from gameplay.tournament.stats import game_means

    per = [game_means([r for r in rows if r["lineup"] == name], metric) for name in lineups]
    keys = set.intersection(*(set(p) for p in per)) if per else set()
    return {k: float(np.mean([p[k] for p in per])) for k in keys}


def paired_differences(
    out_dir: str | Path, lineups: Sequence[str], against: str | Sequence[str]
) -> dict[str, Any]:
    """For each of :data:`METRICS`: the group's mean, the reference's, and the paired difference
    (group - reference) with its 95% CI and p-value, over the games both have. ``against`` is one
    lineup or a group of them (the same navigator seeds as ``lineups``, in another condition), averaged
    per game like ``lineups``."""
    refs = [against] if isinstance(against, str) else list(against)
    from gameplay.tournament.stats import paired_bootstrap
    from gameplay.tournament.store import ResultStore

    with ResultStore.read(out_dir) as store:
        have = set(store.metric_columns())
        rows = store.rows(["lineup", "scenario", "game_id", "seed", *[m for m in METRICS if m in have]])
    names = {r["lineup"] for r in rows}
    missing = [n for n in [*lineups, *refs] if n not in names]
    if missing:
        raise ScenarioError(f"{out_dir}: no episodes of lineup(s) {missing}; lineups: {sorted(names)}")
    out: dict[str, Any] = {
        "lineups": list(lineups),
        "against": against if isinstance(against, str) else refs,
        "metrics": {},
    }
    for m in METRICS:
        if m not in have:
            continue
        a, b = _group_means(rows, lineups, m), _group_means(rows, refs, m)
        test = paired_bootstrap(a, b, ("group", ",".join(refs)))
        keys = sorted(set(a) & set(b))
        out["metrics"][m] = {
            "group": float(np.mean([a[k] for k in keys])) if keys else None,
            "against": float(np.mean([b[k] for k in keys])) if keys else None,
            "diff": test.diff.mean,
            "ci": [test.diff.lo, test.diff.hi],
            "p": test.p_value,
            "games": test.diff.n,
        }
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m agents.localizer.compare OUT --lineups A,B,C --against REF[,REF2,...]``: prints JSON."""
    p = argparse.ArgumentParser(prog="python -m agents.localizer.compare", description=__doc__.split("::")[0])
    p.add_argument("out", help="a tournament's --out folder")
    p.add_argument("--lineups", required=True, help="comma-separated lineup names, averaged per game")
    p.add_argument(
        "--against", required=True, help="the reference lineup, or comma-separated lineups averaged per game"
    )
    args = p.parse_args(argv)
    refs = [n for n in args.against.split(",") if n]
    try:
        result = paired_differences(
            args.out, [n for n in args.lineups.split(",") if n], refs[0] if len(refs) == 1 else refs
        )
    except ScenarioError as exc:
        print(f"agents.localizer.compare: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
