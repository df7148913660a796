"""The question-cost curve of the RL ask logit: questions and GP against ``question_cost``.

``python -m gameplay.tournament.analysis.costsweep --family NAME=DIR[,DIR...] [--family ...] [--plot FILE]`` reads
tournament folders (one per training seed, as :mod:`gameplay.tournament.seeds` pools them) whose
lineups named ``costC`` play the navigator fine-tuned with ``question_cost: C`` and its own ask logit
(``--asking rl:DIR``). Per family and cost it prints the questions per episode and the GP, SR and nDTW,
each game averaged over its episodes and then over the folders, with 95% bootstrap CIs over the games
(folders that lack a cost are left out of that cost); ``--plot`` draws GP and questions against the
cost, one line per family. Several families compare recipes (for example the logit on h~ alone
against the logit that also reads the dialog clock).
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Sequence
from pathlib import Path

from gameplay.tournament.seeds import pooled_tables, print_report
from gameplay.tournament.stats import bootstrap_ci

__all__ = ["COST_LINEUP", "cost_points", "cost_table", "plot_costs", "main"]

COST_LINEUP = re.compile(r"^cost(\d+(?:\.\d+)?)$")
METRICS = ("questions", "gp", "sr", "ndtw")


def _costs(dirs: Sequence[str | Path]) -> list[tuple[float, str, list[str]]]:
    """(cost, lineup name, the folders that have it) of every ``costC`` lineup, by cost."""
    from gameplay.tournament.store import ResultStore

    have: dict[str, list[str]] = {}
    for d in dirs:
        with ResultStore.read(Path(d)) as store:
            names = {r["lineup"] for r in store.rows(["lineup"])}
        for name in sorted(n for n in names if COST_LINEUP.match(n)):
            have.setdefault(name, []).append(str(d))
    return sorted((float(COST_LINEUP.match(n).group(1)), n, ds) for n, ds in have.items())


def cost_points(dirs: Sequence[str | Path]) -> list[dict]:
    """Per cost: ``{"cost", "folders", metric: (mean, lo, hi) ...}`` pooled over the folders that have it."""
    points, tables = [], {}
    for cost, name, have in _costs(dirs):
        if tuple(have) not in tables:  # most costs are in the same folders: read those once
            tables[tuple(have)] = pooled_tables(have, METRICS)
        row: dict = {"cost": cost, "folders": len(have)}
        for metric in METRICS:
            ci = bootstrap_ci(list(tables[tuple(have)][metric][0][name].values()))
            row[metric] = (ci.mean, ci.lo, ci.hi)
        points.append(row)
    return points


def cost_table(families: dict[str, list[dict]]) -> list[str]:
    """Markdown lines: one row per family and cost."""
    lines = ["| family | cost | folders | " + " | ".join(METRICS) + " |", "|---" * (len(METRICS) + 3) + "|"]
    for fam, points in families.items():
        for p in points:
            cells = [f"{p[m][0]:.2f} [{p[m][1]:.2f}, {p[m][2]:.2f}]" for m in METRICS]
            lines.append(f"| {fam} | {p['cost']:g} | {p['folders']} | " + " | ".join(cells) + " |")
    return lines


def plot_costs(families: dict[str, list[dict]], path: str | Path) -> Path:
    """GP (left) and questions per episode (right) against the question cost, with 95% CIs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for fam, points in families.items():
        x = [p["cost"] for p in points]
        for ax, metric in zip(axes, ("gp", "questions")):
            mean = [p[metric][0] for p in points]
            err = [
                [m - p[metric][1] for m, p in zip(mean, points)],
                [p[metric][2] - m for m, p in zip(mean, points)],
            ]
            ax.errorbar(x, mean, yerr=err, marker="o", capsize=3, label=fam)
    for ax, label in zip(axes, ("GP (m)", "questions / episode")):
        ax.set_xlabel("question cost")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _family(text: str) -> tuple[str, list[str]]:
    name, sep, dirs = text.partition("=")
    if not sep or not name or not dirs:
        raise ValueError(f"--family {text!r}: expected NAME=DIR[,DIR...]")
    return name, [d for d in dirs.split(",") if d]


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gameplay.tournament.analysis.costsweep", description=__doc__)
    p.add_argument("--family", action="append", required=True, help="NAME=DIR[,DIR...]: tournament folders")
    p.add_argument("--plot", default=None, help="write the plot here (PNG)")
    a = p.parse_args(argv)
    return print_report("gameplay.tournament.analysis.costsweep", lambda: _report(a.family, a.plot))


def _report(family: Sequence[str], plot: str | None) -> list[str]:
    """The table of every ``--family`` (and the plot's path, when ``plot`` names one)."""
    families = {}
    for text in family:
        name, dirs = _family(text)
        families[name] = cost_points(dirs)
        if not families[name]:
            raise ValueError(f"--family {name}: no lineup named costC in {', '.join(dirs)}")
    lines = cost_table(families)
    return lines + [f"plot: {plot_costs(families, plot)}"] if plot else lines


if __name__ == "__main__":
    raise SystemExit(main())
