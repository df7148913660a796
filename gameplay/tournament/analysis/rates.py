"""GP at a fixed rate of questions: one asking family's curve against another's, over navigator seeds.

``python -m gameplay.tournament.analysis.rates DIR [DIR ...] --family learned --reference every --rates 1,2,3,4,5``
reads the ``gameplay compare-asking`` folders of several navigator seeds (the same games and episode
seeds in each), averages each game's GP and questions over the seeds, draws each family's curve of GP
against questions per episode (linear interpolation, ``never`` as both curves' point at 0 questions, the
limit of every:K as K grows and of a threshold of 1), and gives at each rate the difference
family - reference with a 95% bootstrap CI over games (the games resampled together for both curves:
paired). A rate outside a curve's range of questions gives no figure.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gameplay.tournament.seeds import print_report

__all__ = ["point_name", "game_table", "rate_gaps", "pooled_points", "main"]


def point_name(lineup: str) -> str:
    """The policy of a compare-asking lineup without its checkpoint path (``learned:DIR:T`` ->
    ``learned:T``), so that the lineups of several navigator seeds line up."""
    head, _, rest = lineup.partition(":")
    if head in ("learned", "rl") and rest:
        knob = rest.rsplit(":", 1)[1] if ":" in rest and "," not in rest else "0.5"
        budget = "," + lineup.split(",", 1)[1] if "," in lineup else ""
        return f"{head}:{knob}{budget}"
    return lineup


def game_table(dirs: Sequence[str | Path]) -> tuple[list[str], dict[str, np.ndarray], dict[str, np.ndarray]]:
    """(games, point -> GP per game, point -> questions per game), each game averaged over the folders
    (navigator seeds) and its episodes; only points and games every folder has."""
    from gameplay.tournament.store import ResultStore

    per_dir = []
    for d in dirs:
        with ResultStore.read(Path(d)) as store:
            rows = store.rows(["lineup", "game_id", "gp", "questions"])
        acc: dict[tuple[str, str], list[tuple[float, float]]] = {}
        for r in rows:
            acc.setdefault((point_name(r["lineup"]), r["game_id"]), []).append((r["gp"], r["questions"]))
        per_dir.append({k: np.mean(v, axis=0) for k, v in acc.items()})
    keys = set.intersection(*(set(t) for t in per_dir))
    points = sorted({p for p, _ in keys})
    games = sorted({g for _, g in keys})
    gp = {p: np.array([np.mean([t[(p, g)][0] for t in per_dir]) for g in games]) for p in points}
    q = {p: np.array([np.mean([t[(p, g)][1] for t in per_dir]) for g in games]) for p in points}
    return games, gp, q


def _family(points: Sequence[str], family: str) -> list[str]:
    return [p for p in points if p == "never" or (p.startswith(family + ":") and "," not in p)]


def _at(
    rates: np.ndarray, gp: Mapping[str, np.ndarray], q: Mapping[str, np.ndarray], pts: list[str], idx
) -> np.ndarray:  # noqa: ANN001
    """The family's GP interpolated at ``rates`` on the games ``idx`` (NaN outside its range)."""
    qs = np.array([q[p][idx].mean() for p in pts])
    gs = np.array([gp[p][idx].mean() for p in pts])
    order = np.argsort(qs, kind="mergesort")
    qs, gs = qs[order], gs[order]
    out = np.interp(rates, qs, gs)
    out[(rates < qs[0]) | (rates > qs[-1])] = np.nan
    return out


def rate_gaps(
    dirs: Sequence[str | Path],
    family: str = "learned",
    reference: str = "every",
    rates: Sequence[float] = (1, 2, 3, 4, 5),
    n_resamples: int = 2000,
    seed: int = 0,
    table: tuple | None = None,
) -> list[dict[str, Any]]:
    """One row per rate: both curves' GP there, and family - reference with its paired 95% CI
    (``table``: :func:`game_table` of ``dirs``, when already read)."""
    games, gp, q = table or game_table(dirs)
    fam, ref = _family(list(gp), family), _family(list(gp), reference)
    if len(fam) < 2 or len(ref) < 2:
        raise ValueError(f"need at least one {family}:... and one {reference}:... point beside never")
    r = np.asarray(rates, dtype=float)
    every = np.arange(len(games))
    a, b = _at(r, gp, q, fam, every), _at(r, gp, q, ref, every)
    rng = np.random.default_rng(seed)
    boots = []
    for _ in range(n_resamples):
        idx = rng.integers(len(games), size=len(games))
        boots.append(_at(r, gp, q, fam, idx) - _at(r, gp, q, ref, idx))
    boots = np.array(boots)
    rows = []
    for k, rate in enumerate(r):
        col = boots[:, k][np.isfinite(boots[:, k])]
        lo, hi = np.percentile(col, [2.5, 97.5]) if len(col) else (np.nan, np.nan)
        rows.append(
            {
                "rate": float(rate),
                family: round(float(a[k]), 3),
                reference: round(float(b[k]), 3),
                "diff": round(float(a[k] - b[k]), 3),
                "lo": round(float(lo), 3),
                "hi": round(float(hi), 3),
                "games": len(games),
                "seeds": len(dirs),
            }
        )
    return rows


def _family_of(point: str) -> str:
    """The family of a point, its knob dropped: ``every:4`` -> ``every``; ``learned:0.5,budget=2`` ->
    ``learned,budget`` (compare-asking keeps a budget family's base knob, ``every:2,budget``; its grid has
    one base per family, so the two group the same points)."""
    base, _, budget = point.partition(",")
    return base.split(":", 1)[0] + (",budget" if budget else "")


def pooled_points(
    dirs: Sequence[str | Path], n_resamples: int = 2000, seed: int = 0, table: tuple | None = None
) -> list[dict[str, Any]]:
    """compare-asking's points (family, asking, GP and questions with 95% bootstrap CIs over games) of
    the seed means: each game's GP and questions averaged over the folders first (``table``:
    :func:`game_table` of ``dirs``, when already read)."""
    from gameplay.tournament.stats import bootstrap_ci

    _, gp, q = table or game_table(dirs)
    out = []
    for p in gp:
        entry: dict[str, Any] = {"family": _family_of(p), "asking": p}
        for name, per_game in (("gp", gp[p]), ("questions", q[p])):
            iv = bootstrap_ci(list(per_game), n_resamples=n_resamples, seed=seed)
            entry[name] = {k: v for k, v in iv.to_dict().items() if k != "n"}
        out.append(entry)
    return out


def write_plot(
    dirs: Sequence[str | Path], path: str | Path, title: str = "", table: tuple | None = None
) -> Path:
    """The plot of ``gameplay compare-asking`` (GP against questions per family, the Pareto front) for
    the seed means of ``dirs`` (``table``: :func:`game_table` of ``dirs``, when already read)."""
    from gameplay.commands.compare_asking import pareto_front, plot_points

    table = table or game_table(dirs)
    pts = pooled_points(dirs, table=table)
    result = {
        "points": pts,
        "pareto": pareto_front(pts),
        "navigator": title or f"{len(dirs)} navigator seeds",
        "games": f"{len(table[0])} games (seed means)",
    }
    return plot_points(Path(path), result)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m gameplay.tournament.analysis.rates", description=rate_gaps.__doc__
    )
    p.add_argument("dirs", nargs="+", help="compare-asking folders, one per navigator seed")
    p.add_argument("--family", default="learned")
    p.add_argument("--reference", default="every")
    p.add_argument("--rates", default="1,2,3,4,5", help="questions per episode, comma-separated")
    p.add_argument("--json", default="", help="also write the rows here")
    p.add_argument("--plot", default="", help="also write the plot of the seed means (PNG) here")
    p.add_argument("--title", default="", help="the plot's navigator, in its title")
    a = p.parse_args(argv)

    def lines() -> Iterator[str]:
        table = game_table(a.dirs)
        rates = [float(x) for x in a.rates.split(",") if x]
        rows = rate_gaps(a.dirs, a.family, a.reference, rates, table=table)
        if a.json:
            Path(a.json).write_text(json.dumps(rows, indent=2) + "\n")
        if a.plot:
            write_plot(a.dirs, a.plot, a.title, table=table)
        yield f"| questions / episode | {a.family} GP | {a.reference} GP | difference [95% CI] |"
        yield "|---|---|---|---|"
        for r in rows:
            yield (
                f"| {r['rate']:g} | {r[a.family]:.2f} | {r[a.reference]:.2f} | "
                f"{r['diff']:+.2f} [{r['lo']:+.2f}, {r['hi']:+.2f}] |"
            )

    return print_report("gameplay.tournament.analysis.rates", lines)


if __name__ == "__main__":
    raise SystemExit(main())
