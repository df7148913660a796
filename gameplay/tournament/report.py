"""The tournament report: leaderboards with bootstrap CIs, the navigator x guide table, paired tests,
the asking-policy comparison, self-play vs cross-play and, when lineups play with a blind guide, their
localization (LE, accuracy, DTC; :data:`LOCALIZATION_METRICS`), from a results directory.

:func:`write_report` writes ``report.md``, ``report.json``, ``leaderboard.csv`` and PNG plots into the
directory and returns the path of ``report.md``. :func:`status` counts done episodes per lineup.
"""

from __future__ import annotations

import csv
import datetime as _dt
import json
import math
from collections.abc import Mapping, Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path
from typing import Any

import numpy as np

from gameplay.tournament.spec import Lineup, TournamentSpec
from gameplay.tournament.stats import N_RESAMPLES, Interval, bootstrap_ci, game_means, holm, paired_bootstrap
from gameplay.tournament.store import ResultStore

__all__ = [
    "write_report",
    "build_report",
    "status",
    "LEADERBOARD_METRICS",
    "LOCALIZATION_METRICS",
    "MAX_ALL_PAIRS",
]

#: (column, title, higher is better) for the per-metric leaderboards.
LEADERBOARD_METRICS: tuple[tuple[str, str, bool], ...] = (
    ("gp", "GP (m)", True),
    ("spl", "SPL", True),
    ("sr", "SR", True),
    ("ndtw", "nDTW", True),
    ("questions", "Questions asked", False),
    ("steps", "Steps", False),
)
#: (column, title) of the localization table (blind-guide lineups; see gameplay.metrics.localization_metrics).
LOCALIZATION_METRICS: tuple[tuple[str, str], ...] = (
    ("gp", "GP (m)"),
    ("sr", "SR"),
    ("le", "LE (m)"),
    ("le_last", "LE last (m)"),
    ("loc_acc_0m", "acc@0m"),
    ("loc_acc_3m", "acc@3m"),
    ("dtc", "DTC"),
)
#: With more lineups than this, paired tests compare each lineup with the best one only.
MAX_ALL_PAIRS = 8


@dataclass
class _LineupResult:
    lineup: Lineup
    rows: list[dict[str, Any]]
    means: dict[str, dict[tuple, float]]  # metric -> game -> mean over seeds
    intervals: dict[str, Interval]


# ----------------------------------------------------------------------------- status
def status(out_dir: str | Path) -> list[dict[str, Any]]:
    """Per lineup: episodes done and planned (planned is known once a run has started)."""
    with ResultStore.read(out_dir) as store:
        spec = store.spec()
        plan = store.plan()
        with store.reading():
            done = dict(store.conn.execute("SELECT lineup, COUNT(*) FROM episodes GROUP BY lineup"))
    out = []
    for lu in spec.lineups:
        total = sum(plan.get(lu.name, {}).values()) if lu.name in plan else None
        out.append({"lineup": lu.name, "done": int(done.get(lu.name, 0)), "total": total})
    return out


# ----------------------------------------------------------------------------- analysis
def build_report(
    out_dir: str | Path, n_resamples: int = N_RESAMPLES, seed: int = 0, store: ResultStore | None = None
) -> dict[str, Any]:
    """Every figure of the report, as plain JSON-ready data. ``store``: read this open store (left open)
    instead of ``out_dir``'s (the viewer passes a snapshot of a store that a run may be writing)."""
    with nullcontext(store) if store is not None else ResultStore.read(out_dir) as store:
        spec = store.spec()
        meta = store.meta()
        metrics = [m for m in store.metric_columns()]
        rows = store.rows(["lineup", "scenario", "game_id", "seed", "code_version", *metrics])
        plan = store.plan()
    by_lineup: dict[str, list[dict]] = {lu.name: [] for lu in spec.lineups}
    for r in rows:
        by_lineup.setdefault(r["lineup"], []).append(r)
    results: list[_LineupResult] = []
    for lu in spec.lineups:
        lrows = by_lineup.get(lu.name, [])
        means = {m: game_means(lrows, m) for m in metrics}
        intervals = {
            m: bootstrap_ci(list(means[m].values()), n_resamples=n_resamples, seed=seed) for m in metrics
        }
        results.append(_LineupResult(lu, lrows, means, intervals))
    ranked = sorted(results, key=lambda r: _key(r.intervals["gp"].mean, True))
    planned = sum(sum(v.values()) for v in plan.values()) if plan else None
    report: dict[str, Any] = {
        "name": meta.get("spec_name", "tournament"),
        "spec_source": meta.get("spec_source"),
        "spec_hash": meta.get("spec_hash"),
        "generated": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "code_versions": sorted({r["code_version"] for r in rows if r.get("code_version")}),
        "episodes": {"stored": len(rows), "planned": planned},
        "scenarios": list(spec.scenarios),
        "seeds": spec.seeds,
        "bootstrap": {"resamples": n_resamples, "seed": seed, "level": 0.95, "unit": "game (seeds averaged)"},
        "metrics": metrics,
        "lineups": [
            {
                **_describe(r.lineup),
                "games": len(r.means["gp"]),
                "episodes": len(r.rows),
                "planned": sum(plan.get(r.lineup.name, {}).values()) if plan else None,
                "metrics": {m: _clean(r.intervals[m].to_dict()) for m in metrics},
            }
            for r in results
        ],
        "leaderboards": {
            m: [
                r.lineup.name
                for r in sorted(results, key=lambda r, m=m, hb=hb: _key(r.intervals[m].mean, hb))
            ]
            for m, _, hb in LEADERBOARD_METRICS
            if m in metrics
        },
        "order": [r.lineup.name for r in ranked],
        "pairing": _pairing(spec, results, n_resamples, seed),
        "paired_tests": _paired_tests(ranked, n_resamples, seed),
        "asking": [
            {
                "lineup": r.lineup.name,
                "asking": r.lineup.asking_label,
                "questions": _clean(r.intervals["questions"].to_dict()),
                "gp": _clean(r.intervals["gp"].to_dict()),
            }
            for r in results
        ],
        "self_play": _self_play(spec, results, n_resamples, seed),
        "localization": [
            {
                "lineup": r.lineup.name,
                "localizer": r.lineup.localizer,
                **{m: _clean(r.intervals[m].to_dict()) for m, _ in LOCALIZATION_METRICS if m in metrics},
            }
            for r in results
            if r.lineup.localizer is not None
        ],
    }
    return report


def _key(mean: float, higher_better: bool) -> float:
    if mean is None or math.isnan(mean):
        return math.inf
    return -mean if higher_better else mean


def _describe(lu: Lineup) -> dict[str, Any]:
    return {
        "name": lu.name,
        "navigator": lu.navigator,
        "questioner": lu.questioner,
        "guide": lu.guide,
        "asking": lu.asking,
        "mode": lu.mode,
        "trained_with": lu.trained_with,
        "team": lu.team,
        "localizer": lu.localizer,
    }


def _pool(results: Sequence[_LineupResult], metric: str) -> dict[tuple, float]:
    """Game means of several lineups pooled: one value per (lineup, game)."""
    out = {}
    for r in results:
        for k, v in r.means[metric].items():
            out[(r.lineup.name, *k)] = v
    return out


def _pairing(
    spec: TournamentSpec, results: Sequence[_LineupResult], n_resamples: int, seed: int
) -> dict[str, Any]:
    teams = list(dict.fromkeys(r.lineup.team for r in results))
    guides = list(dict.fromkeys(r.lineup.guide_label for r in results))
    cells = []
    for t in teams:
        for g in guides:
            members = [r for r in results if r.lineup.team == t and r.lineup.guide_label == g]
            if not members:
                continue
            vals = list(_pool(members, "gp").values())
            iv = bootstrap_ci(vals, n_resamples=n_resamples, seed=seed)
            cells.append(
                {"team": t, "guide": g, "lineups": [m.lineup.name for m in members], **_clean(iv.to_dict())}
            )
    return {"teams": teams, "guides": guides, "cells": cells}


def _paired_tests(ranked: Sequence[_LineupResult], n_resamples: int, seed: int) -> dict[str, Any]:
    live = [r for r in ranked if r.means["gp"]]
    if len(live) <= MAX_ALL_PAIRS:
        pairs, scope = list(combinations(live, 2)), "all pairs"
    else:
        pairs, scope = [(live[0], r) for r in live[1:]], f"each lineup vs the best ({live[0].lineup.name})"
    tests = [
        paired_bootstrap(
            a.means["gp"], b.means["gp"], (a.lineup.name, b.lineup.name), n_resamples=n_resamples, seed=seed
        )
        for a, b in pairs
    ]
    adjusted = holm([t.p_value for t in tests])
    return {
        "metric": "gp",
        "scope": scope,
        "tests": [_clean({**t.to_dict(), "p_holm": p}) for t, p in zip(tests, adjusted)],
    }


def _self_play(
    spec: TournamentSpec, results: Sequence[_LineupResult], n_resamples: int, seed: int
) -> dict[str, Any]:
    declared = [r for r in results if r.lineup.trained_with]
    if not declared:
        return {"declared": False, "rows": []}
    out = []
    for nav in dict.fromkeys(r.lineup.navigator for r in declared):
        mine = [r for r in declared if r.lineup.navigator == nav]
        trained = mine[0].lineup.trained_with
        self_r = [r for r in mine if r.lineup.guide == r.lineup.trained_with]
        cross_r = [r for r in mine if r.lineup.guide != r.lineup.trained_with]
        s = bootstrap_ci(list(_pool(self_r, "gp").values()), n_resamples=n_resamples, seed=seed)
        c = bootstrap_ci(list(_pool(cross_r, "gp").values()), n_resamples=n_resamples, seed=seed)
        out.append(
            {
                "navigator": nav,
                "trained_with": trained,
                "self_play": _clean(s.to_dict()),
                "self_lineups": [r.lineup.name for r in self_r],
                "cross_play": _clean(c.to_dict()),
                "cross_lineups": [r.lineup.name for r in cross_r],
                "gap": None if (s.n == 0 or c.n == 0) else s.mean - c.mean,
            }
        )
    return {"declared": True, "rows": out}


def _clean(d: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}


# ----------------------------------------------------------------------------- writing
def write_report(out_dir: str | Path, n_resamples: int = N_RESAMPLES, seed: int = 0) -> Path:
    """Write report.md, report.json, leaderboard.csv and the PNG plots into ``out_dir``; returns report.md."""
    out = Path(out_dir)
    rep = build_report(out, n_resamples, seed)
    plots = _plots(out, rep)
    rep["plots"] = [p.name for p in plots]
    _atomic(out / "report.json", json.dumps(rep, indent=2) + "\n")
    _write_csv(out / "leaderboard.csv", rep)
    _atomic(out / "report.md", _markdown(rep))
    return out / "report.md"


def _atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)


def _write_csv(path: Path, rep: dict[str, Any]) -> None:
    metrics = rep["metrics"]
    by_name = {x["name"]: x for x in rep["lineups"]}
    head = [
        "rank",
        "lineup",
        "navigator",
        "questioner",
        "guide",
        "asking",
        "mode",
        "trained_with",
        "games",
        "episodes",
    ]
    for m in metrics:
        head += [m, f"{m}_lo", f"{m}_hi"]
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        for rank, name in enumerate(rep["order"], 1):
            x = by_name[name]
            row = [
                rank,
                name,
                x["navigator"],
                x["questioner"],
                x["guide"],
                x["asking"] or "",
                x["mode"],
                x["trained_with"] or "",
                x["games"],
                x["episodes"],
            ]
            for m in metrics:
                iv = x["metrics"][m]
                row += [_num(iv["mean"]), _num(iv["lo"]), _num(iv["hi"])]
            w.writerow(row)
    tmp.replace(path)


def _num(v: float | None) -> str:
    return "" if v is None else f"{v:.6g}"


def _fmt(iv: Mapping[str, Any], digits: int = 2) -> str:
    if not iv or iv.get("mean") is None:
        return "—"
    return f"{iv['mean']:.{digits}f} [{iv['lo']:.{digits}f}, {iv['hi']:.{digits}f}]"


def _table(head: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out + [""]


def _markdown(rep: dict[str, Any]) -> str:
    """The text of report.md: a header, then one section per figure of the report, then the file list."""
    md = _md_header(rep)
    for section in (
        _md_lineups,
        _md_overview,
        _md_leaderboards,
        _md_pairing,
        _md_paired_tests,
        _md_asking,
        _md_self_play,
        _md_localization,
    ):
        md += section(rep)
    md += [
        "Files: `report.json`, `leaderboard.csv`, " + ", ".join(f"`{p}`" for p in rep.get("plots", [])),
        "",
    ]
    return "\n".join(md)


def _by_name(rep: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The report's lineup entries by name."""
    return {x["name"]: x for x in rep["lineups"]}


def _md_header(rep: Mapping[str, Any]) -> list[str]:
    """The title and the run's facts: spec, episodes stored, code versions, when, how intervals are made."""
    ep = rep["episodes"]
    done = f"{ep['stored']} of {ep['planned']}" if ep["planned"] is not None else f"{ep['stored']}"
    return [
        f"# Tournament report: {rep['name']}",
        "",
        f"- spec: `{rep['spec_source']}` (hash `{(rep['spec_hash'] or '')[:16]}`), scenarios: "
        + ", ".join(f"`{s}`" for s in rep["scenarios"])
        + f", {rep['seeds']} seed(s) per game",
        f"- episodes stored: {done}"
        + ("" if ep["planned"] in (None, ep["stored"]) else " (**incomplete**: run again to finish)"),
        f"- code version(s): {', '.join(rep['code_versions']) or 'unknown'}",
        f"- generated {rep['generated']}",
        f"- intervals: 95% percentile bootstrap over games ({rep['bootstrap']['resamples']} resamples, seed "
        f"{rep['bootstrap']['seed']}); the seeds of a game are averaged first",
        "",
    ]


def _md_lineups(rep: Mapping[str, Any]) -> list[str]:
    """The lineups: their agents, mode, games and episodes."""
    return ["## Lineups", ""] + _table(
        ["lineup", "navigator", "questioner", "guide", "asking", "mode", "games", "episodes"],
        [
            [
                x["name"],
                f"`{x['navigator']}`",
                f"`{x['questioner']}`",
                f"`{x['guide']}`",
                x["asking"] or "—",
                x["mode"],
                x["games"],
                x["episodes"],
            ]
            for x in rep["lineups"]
        ],
    )


def _md_overview(rep: Mapping[str, Any]) -> list[str]:
    """One row per lineup in GP order with the mean of every leaderboard metric, and the GP plot."""
    by_name = _by_name(rep)
    cols = [m for m, _, _ in LEADERBOARD_METRICS if m in rep["metrics"]]
    titles = {m: t for m, t, _ in LEADERBOARD_METRICS}
    md = ["## Overview (means, sorted by GP)", ""]
    md += _table(
        ["rank", "lineup", *[titles[m] for m in cols]],
        [
            [i, n, *[_short(by_name[n]["metrics"][m]["mean"]) for m in cols]]
            for i, n in enumerate(rep["order"], 1)
        ],
    )
    return md + ["![GP leaderboard](leaderboard_gp.png)", ""]


def _md_leaderboards(rep: Mapping[str, Any]) -> list[str]:
    """One leaderboard (mean [95% CI]) per metric, best first."""
    by_name = _by_name(rep)
    md = ["## Leaderboards", ""]
    for m, title, hb in LEADERBOARD_METRICS:
        if m not in rep["leaderboards"]:
            continue
        md += [f"### {title}" + ("" if hb else " (fewest first)"), ""]
        md += _table(
            ["rank", "lineup", "mean [95% CI]", "games"],
            [
                [i, n, _fmt(by_name[n]["metrics"][m]), by_name[n]["games"]]
                for i, n in enumerate(rep["leaderboards"][m], 1)
            ],
        )
    return md


def _md_pairing(rep: Mapping[str, Any]) -> list[str]:
    """The navigator team x guide table of mean GP, and its plot."""
    pairing = rep["pairing"]
    md = [
        "## Navigator x guide: mean GP",
        "",
        "Cooperative play has no Elo: each cell is the mean GP [95% CI] of the team (navigator, its asking "
        "policy or mode, and questioner) playing with that guide.",
        "",
    ]
    cell = {(c["team"], c["guide"]): c for c in pairing["cells"]}
    md += _table(
        ["navigator team \\ guide", *[f"`{g}`" for g in pairing["guides"]]],
        [
            [t, *[_fmt(cell[(t, g)]) if (t, g) in cell else "—" for g in pairing["guides"]]]
            for t in pairing["teams"]
        ],
    )
    return md + ["![navigator x guide](pairing_gp.png)", ""]


def _md_paired_tests(rep: Mapping[str, Any]) -> list[str]:
    """The paired differences in GP with their p-values (raw and Holm-adjusted)."""
    pt = rep["paired_tests"]
    md = [
        "## Paired differences in GP",
        "",
        f"Paired bootstrap over the games both lineups played ({pt['scope']}): mean of A - B, its 95% CI, the "
        "two-sided bootstrap p-value of no difference, and the Holm-adjusted p-value over the table.",
        "",
    ]
    if not pt["tests"]:
        return md + ["Fewer than two lineups with results.", ""]
    return md + _table(
        ["A", "B", "GP(A) - GP(B) [95% CI]", "p", "p (Holm)", "games"],
        [
            [
                t["a"],
                t["b"],
                _fmt({"mean": t["diff_mean"], "lo": t["diff_lo"], "hi": t["diff_hi"]}),
                _p(t["p_value"]),
                _p(t["p_holm"]),
                t["diff_n"],
            ]
            for t in pt["tests"]
        ],
    )


def _md_asking(rep: Mapping[str, Any]) -> list[str]:
    """The asking policies: questions asked and GP per lineup, and their plot."""
    md = [
        "## Asking policies: GP against questions asked",
        "",
        "![GP vs questions](asking_gp_vs_questions.png)",
        "",
    ]
    return md + _table(
        ["lineup", "asking", "questions [95% CI]", "GP [95% CI]"],
        [[a["lineup"], a["asking"], _fmt(a["questions"]), _fmt(a["gp"])] for a in rep["asking"]],
    )


def _md_self_play(rep: Mapping[str, Any]) -> list[str]:
    """Self-play vs cross-play GP per navigator, when lineups declare ``trained_with``."""
    md = ["## Self-play vs cross-play", ""]
    sp = rep["self_play"]
    if not sp["declared"]:
        return md + ["No lineup declares `trained_with`, so there is no self-play / cross-play split.", ""]
    md += [
        "Mean GP of a navigator with the guide it was trained with (self-play) and with the others (cross-play).",
        "",
    ]
    return md + _table(
        ["navigator", "trained with", "self-play GP", "cross-play GP", "gap"],
        [
            [
                f"`{r['navigator']}`",
                f"`{r['trained_with']}`",
                _fmt(r["self_play"]),
                _fmt(r["cross_play"]),
                _short(r["gap"]),
            ]
            for r in sp["rows"]
        ],
    )


def _md_localization(rep: Mapping[str, Any]) -> list[str]:
    """The blind-guide lineups: GP, SR and how well the guide knew where the navigator was."""
    rows = rep.get("localization") or []
    if not rows:
        return []
    md = [
        "## Localization (blind guide)",
        "",
        "Mean [95% CI] per lineup whose guide is not told where the navigator is: LE is the geodesic "
        "error of the guide's belief at each answer (mean over an episode's answers, and at its last), "
        "acc@0m / acc@3m the share of answers located exactly / within 3 m, DTC the dialog turns. "
        "Episodes without an answer have no LE (—, not 0).",
        "",
    ]
    return md + _table(
        ["lineup", "localizer", *[t for _, t in LOCALIZATION_METRICS]],
        [
            [r["lineup"], f"`{r['localizer']}`", *[_fmt(r.get(m) or {}) for m, _ in LOCALIZATION_METRICS]]
            for r in rows
        ],
    )


def _short(v: float | None) -> str:
    return "—" if v is None else f"{v:.2f}"


def _p(v: float | None) -> str:
    if v is None:
        return "—"
    return "<0.001" if v < 0.001 else f"{v:.3f}"


# ----------------------------------------------------------------------------- plots
def _plots(out: Path, rep: dict[str, Any]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    by_name = {x["name"]: x for x in rep["lineups"]}
    names = [n for n in rep["order"] if by_name[n]["metrics"]["gp"]["mean"] is not None]

    # leaderboard bars with CIs
    fig, ax = plt.subplots(figsize=(7, 0.45 * max(3, len(names)) + 1.2))
    means = np.array([by_name[n]["metrics"]["gp"]["mean"] for n in names], dtype=float)
    lo = np.array([by_name[n]["metrics"]["gp"]["lo"] for n in names], dtype=float)
    hi = np.array([by_name[n]["metrics"]["gp"]["hi"] for n in names], dtype=float)
    y = np.arange(len(names))[::-1]
    ax.barh(y, means, xerr=[means - lo, hi - means] if len(names) else None, color="#4c72b0", capsize=3)
    ax.set_yticks(y, names)
    ax.set_xlabel("mean GP (m), 95% bootstrap CI over games")
    ax.set_title(f"{rep['name']}: goal progress")
    fig.tight_layout()
    paths.append(_save(fig, out / "leaderboard_gp.png"))

    # navigator x guide heatmap
    p = rep["pairing"]
    grid = np.full((len(p["teams"]), len(p["guides"])), np.nan)
    for c in p["cells"]:
        if c["mean"] is not None:
            grid[p["teams"].index(c["team"]), p["guides"].index(c["guide"])] = c["mean"]
    fig, ax = plt.subplots(figsize=(2.0 + 1.6 * len(p["guides"]), 1.0 + 0.5 * len(p["teams"])))
    im = ax.imshow(np.ma.masked_invalid(grid), cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(p["guides"])), p["guides"])
    ax.set_yticks(range(len(p["teams"])), p["teams"])
    ax.set_xlabel("guide")
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            if not np.isnan(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.1f}", ha="center", va="center", color="w", fontsize=9)
    fig.colorbar(im, ax=ax, label="mean GP (m)")
    ax.set_title("navigator team x guide: mean GP")
    fig.tight_layout()
    paths.append(_save(fig, out / "pairing_gp.png"))

    # asking policies: GP against questions (a legend, as lineups often share a point)
    fig, ax = plt.subplots(figsize=(10, 5))
    markers = "osD^vP*Xhp<>"
    for k, a in enumerate(rep["asking"]):
        q, g = a["questions"], a["gp"]
        if q["mean"] is None or g["mean"] is None:
            continue
        ax.errorbar(
            q["mean"], g["mean"], xerr=[[q["mean"] - q["lo"]], [q["hi"] - q["mean"]]],
            yerr=[[g["mean"] - g["lo"]], [g["hi"] - g["mean"]]], fmt=markers[k % len(markers)], capsize=3,
            markersize=7, alpha=0.85, label=f"{a['asking']} ({a['lineup']})",
        )  # fmt: skip
    ax.set_xlabel("questions asked per episode (95% CI)")
    ax.set_ylabel("mean GP (m) (95% CI)")
    ax.set_title("asking policies: GP against questions asked")
    ax.grid(alpha=0.3)
    ax.legend(title="asking policy (lineup)", loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=8)
    fig.tight_layout()
    paths.append(_save(fig, out / "asking_gp_vs_questions.png"))
    return paths


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path
