"""The table of examples/blind_navigator_seeds.yaml (docs/localization.md): per condition, the mean over
the three navigator seeds (each game averaged over its episode seeds first) of GP, SR and the
localization metrics, GP per seed, and GP paired against the same seeds' sighted lineup (95% CIs over
the 306 games, :func:`agents.localizer.compare.paired_differences`).

python examples/blind_navigator_seeds_table.py runs/eval/blind-nav-seeds
"""

from __future__ import annotations

import sys

import numpy as np

from agents.localizer.compare import paired_differences
from gameplay.tournament.store import ResultStore

#: (condition, its sighted reference) in table order.
CONDITIONS = [
    ("tq-sighted", None),
    ("tq-filter", "tq-sighted"),
    ("s2sq-sighted", None),
    ("s2sq-oracle", "s2sq-sighted"),
    ("s2sq-learned", "s2sq-sighted"),
    ("s2sq-filter", "s2sq-sighted"),
    ("s2sq-random", "s2sq-sighted"),
    ("never", None),
]
SEEDS = (0, 1, 2)


def _fmt(x: float | None, nd: int = 2) -> str:
    return "" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def _seed_mean(per: dict[str, list[dict]]):
    """metric -> its mean over the lineups of ``per`` (each lineup's mean over its episodes)."""

    def mean(m: str) -> float:
        vals = [[r[m] for r in rows if r.get(m) is not None] for rows in per.values()]
        return float(np.mean([np.mean(v) if v else np.nan for v in vals]))

    return mean


def main(folder: str) -> None:
    with ResultStore.read(folder) as store:
        cols = [
            c for c in ("le", "le_last", "loc_acc_0m", "loc_acc_3m", "dtc") if c in store.metric_columns()
        ]
        rows = store.rows(["lineup", "game_id", "gp", "sr", "questions", *cols])
    print(
        "| condition | GP (m) | GP per seed | SR | LE (m) | LE last | acc@0m | acc@3m | questions | GP - sighted | kept |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for cond, ref in CONDITIONS:
        names = [f"{cond}-s{k}" for k in SEEDS]
        per = {n: [r for r in rows if r["lineup"] == n] for n in names}
        mean = _seed_mean(per)
        seeds = ", ".join(f"{np.mean([r['gp'] for r in per[n]]):.2f}" for n in names)
        paired, kept = "", ""
        if ref is not None:
            gp = paired_differences(folder, names, [f"{ref}-s{k}" for k in SEEDS])["metrics"]["gp"]
            paired = f"{gp['diff']:+.2f} [{gp['ci'][0]:+.2f}, {gp['ci'][1]:+.2f}]"
            kept = f"{gp['group'] / gp['against']:.1%}"
        loc = [_fmt(mean(c)) if c in cols else "" for c in ("le", "le_last", "loc_acc_0m", "loc_acc_3m")]
        print(f"| {cond} | {mean('gp'):.2f} | {seeds} | {mean('sr'):.3f} | " + " | ".join(loc)
              + f" | {mean('questions'):.2f} | {paired} | {kept} |")  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1])
