"""``gameplay compare-asking``: sweep every asking policy's knob with one navigator, on the same games
and seeds, and compare goal progress against questions asked.

The grid (each point one lineup of a tournament, so results are paired and a rerun resumes):
``every:K`` (K = 1..10, the reference family), ``random:P``, ``uncertainty:T`` (navigators with an
action distribution), ``learned:DIR:T`` (``--learned DIR``), ``rl:DIR:T`` (``--rl DIR``), each of
always / every:2 / random:0.5 / uncertainty:1.0 / oracle / learned / rl under ``budget=B`` (B = 1..5),
``oracle`` and ``never``. Outputs in ``--out``: ``compare_asking.md``, ``.csv``, ``.json`` (GP, SR and
questions per episode with 95% bootstrap CIs over games, the Pareto front of GP against questions, and
per family the area between its GP-vs-questions curve and every:K's over their common range of
questions), ``compare_asking.png``, and the tournament's ``results.sqlite``.

Agents are reached by name (:mod:`gameplay.policy`), so this module imports neither agents nor torch.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gameplay.threads import THREADS_HELP, limit_threads
from scenarios.errors import ScenarioError

__all__ = [
    "CompareAskingError",
    "GridPoint",
    "build_grid",
    "grid_spec",
    "summarise",
    "pareto_front",
    "curve_area",
    "family_areas",
    "write_outputs",
    "plot_points",
    "compare_asking",
    "register",
]

DEFAULT_GAMES = "procedural:50"
DEFAULT_EVERY = tuple(range(1, 11))
DEFAULT_RANDOM = (0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9)
DEFAULT_UNCERTAINTY = (0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0)
DEFAULT_THRESHOLDS = (0.1, 0.3, 0.5, 0.7, 0.9)
DEFAULT_BUDGETS = (1, 2, 3, 4, 5)
#: The policies swept under a budget (learned / rl added when given).
BUDGET_BASES = ("always", "every:2", "random:0.5", "uncertainty:1.0", "oracle")
REFERENCE = "every"
METRICS = ("gp", "sr", "questions")
OUT_NAME = "compare_asking"


class CompareAskingError(ScenarioError):
    """A bad argument of ``gameplay compare-asking`` (a malformed grid list, a family that cannot run)."""


@dataclass(frozen=True)
class GridPoint:
    """One asking policy of the sweep: its family, its spec (also the lineup name) and its knob value."""

    family: str
    asking: str
    knob: float | None = None


# ----------------------------------------------------------------------------- the grid
def build_grid(
    every: Sequence[int] = DEFAULT_EVERY,
    random: Sequence[float] = DEFAULT_RANDOM,
    uncertainty: Sequence[float] = DEFAULT_UNCERTAINTY,
    thresholds: Sequence[float] = DEFAULT_THRESHOLDS,
    budgets: Sequence[int] = DEFAULT_BUDGETS,
    learned: str | None = None,
    rl: str | None = None,
    has_distribution: bool = True,
) -> list[GridPoint]:
    """Every grid point, family by family; ``uncertainty`` needs a navigator with ``action_probs``."""
    points = [GridPoint(REFERENCE, f"every:{k}", float(k)) for k in every]
    points += [GridPoint("random", f"random:{_g(p)}", float(p)) for p in random]
    if has_distribution:
        points += [GridPoint("uncertainty", f"uncertainty:{_g(t)}", float(t)) for t in uncertainty]
    for name, folder in (("learned", learned), ("rl", rl)):
        if folder:
            points += [GridPoint(name, f"{name}:{folder}:{_g(t)}", float(t)) for t in thresholds]
    bases = [b for b in BUDGET_BASES if has_distribution or not b.startswith("uncertainty")]
    bases += [f"{name}:{folder}" for name, folder in (("learned", learned), ("rl", rl)) if folder]
    for base in bases:
        points += [GridPoint(f"{base},budget", f"{base},budget={b}", float(b)) for b in budgets]
    points += [GridPoint("oracle", "oracle"), GridPoint("never", "never")]
    return points


def _g(x: float) -> str:
    return f"{x:g}"


def grid_spec(
    points: Sequence[GridPoint],
    navigator: str,
    guide: str,
    questioner: str,
    games: str,
    seeds: int,
    rules: Mapping[str, Any],
    localizer: str | None = None,
) -> Any:
    """The tournament of the grid (one lineup per point, named by its asking spec), validated: one
    point per family is built (so a policy that cannot drive the navigator fails before any game).
    ``localizer`` goes with the rule ``guide_blind`` (see docs/localization.md)."""
    from gameplay.tournament.spec import parse_spec

    def spec(pts: Sequence[GridPoint], check: bool) -> Any:
        lineups = [
            {"name": p.asking, "navigator": navigator, "guide": guide, "questioner": questioner}
            | {"asking": p.asking}
            | ({"localizer": localizer} if localizer is not None else {})
            for p in pts
        ]
        raw = {"name": OUT_NAME, "scenarios": [games], "seeds": seeds, "mode": "general", **rules}
        return parse_spec(
            {**raw, "lineups": lineups}, source=f"compare-asking ({navigator})", check_agents=check
        )

    firsts = list({p.family: p for p in reversed(points)}.values())
    spec(firsts, True)
    return spec(points, False)


# ----------------------------------------------------------------------------- analysis
def summarise(
    rows: Sequence[Mapping[str, Any]], points: Sequence[GridPoint], n_resamples: int = 2000, seed: int = 0
) -> list[dict[str, Any]]:
    """Per grid point: games, episodes and the mean of each metric with its 95% bootstrap CI over games."""
    from gameplay.tournament.stats import bootstrap_ci, game_means

    by_lineup: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        by_lineup.setdefault(r["lineup"], []).append(r)
    out = []
    for p in points:
        mine = by_lineup.get(p.asking, [])
        entry: dict[str, Any] = {
            "family": p.family,
            "asking": p.asking,
            "knob": p.knob,
            "episodes": len(mine),
        }
        for m in METRICS:
            means = game_means(mine, m)
            iv = bootstrap_ci(list(means.values()), n_resamples=n_resamples, seed=seed)
            entry["games"] = iv.n
            entry[m] = {k: (None if iv.n == 0 else v) for k, v in iv.to_dict().items() if k != "n"}
        out.append(entry)
    return out


def pareto_front(points: Sequence[Mapping[str, Any]]) -> list[str]:
    """The points no other point dominates (as many or fewer questions and as much or more GP, one of
    them strictly), in order of questions asked."""
    live = [p for p in points if p["gp"]["mean"] is not None]
    front = []
    for p in live:
        q, g = p["questions"]["mean"], p["gp"]["mean"]
        dominated = any(
            o["questions"]["mean"] <= q
            and o["gp"]["mean"] >= g
            and (o["questions"]["mean"] < q or o["gp"]["mean"] > g)
            for o in live
        )
        if not dominated:
            front.append(p)
    return [p["asking"] for p in sorted(front, key=lambda p: (p["questions"]["mean"], -p["gp"]["mean"]))]


def _curve(points: Sequence[Mapping[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """(questions, GP) of a family, sorted by questions, GP averaged over points that ask equally often."""
    pairs: dict[float, list[float]] = {}
    for p in points:
        if p["gp"]["mean"] is not None:
            pairs.setdefault(float(p["questions"]["mean"]), []).append(float(p["gp"]["mean"]))
    qs = np.array(sorted(pairs), dtype=np.float64)
    return qs, np.array([np.mean(pairs[q]) for q in qs], dtype=np.float64)


def curve_area(a: Sequence[Mapping[str, Any]], b: Sequence[Mapping[str, Any]]) -> dict[str, float] | None:
    """The area between curve ``a`` and curve ``b`` (GP against questions per episode, linearly
    interpolated) over their common range of questions: positive where ``a`` gets more GP for as many
    questions. None when either curve has fewer than two distinct question counts or they do not overlap."""
    qa, ga = _curve(a)
    qb, gb = _curve(b)
    if len(qa) < 2 or len(qb) < 2:
        return None
    lo, hi = max(qa[0], qb[0]), min(qa[-1], qb[-1])
    if hi <= lo:
        return None
    inner = np.concatenate([qa, qb])
    xs = np.unique(np.concatenate([[lo, hi], inner[(inner > lo) & (inner < hi)]]))
    d = np.interp(xs, qa, ga) - np.interp(xs, qb, gb)
    area = float(np.sum((d[1:] + d[:-1]) / 2 * np.diff(xs)))
    return {"area": area, "q_lo": float(lo), "q_hi": float(hi), "mean_gp_gain": area / float(hi - lo)}


def family_areas(points: Sequence[Mapping[str, Any]], reference: str = REFERENCE) -> dict[str, Any]:
    """family -> :func:`curve_area` of its curve against the reference family's (every:K)."""
    families: dict[str, list[Mapping[str, Any]]] = {}
    for p in points:
        families.setdefault(p["family"], []).append(p)
    ref = families.get(reference, [])
    return {f: curve_area(pts, ref) for f, pts in families.items()}


# ----------------------------------------------------------------------------- writing
def write_outputs(out: Path, result: Mapping[str, Any]) -> list[Path]:
    """``compare_asking.{json,csv,md,png}`` in ``out``; returns their paths."""
    from gameplay.tournament.report import _atomic

    paths = [out / f"{OUT_NAME}.json", out / f"{OUT_NAME}.csv", out / f"{OUT_NAME}.md"]
    _atomic(paths[0], json.dumps(result, indent=2) + "\n")
    _write_csv(paths[1], result)
    _atomic(paths[2], _markdown(result))
    return paths + [plot_points(out / f"{OUT_NAME}.png", result)]


def _write_csv(path: Path, result: Mapping[str, Any]) -> None:
    front = set(result["pareto"])
    head = ["family", "asking", "knob", "games", "episodes"]
    head += [f"{m}{s}" for m in METRICS for s in ("", "_lo", "_hi")] + ["pareto"]
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        for p in result["points"]:
            row = [
                p["family"],
                p["asking"],
                "" if p["knob"] is None else _g(p["knob"]),
                p["games"],
                p["episodes"],
            ]
            row += [_num(p[m][k]) for m in METRICS for k in ("mean", "lo", "hi")]
            w.writerow(row + [int(p["asking"] in front)])
    tmp.replace(path)


def _num(v: float | None) -> str:
    return "" if v is None else f"{v:.6g}"


def _markdown(result: Mapping[str, Any]) -> str:
    from gameplay.tournament.report import _fmt, _table

    front = set(result["pareto"])
    md = [
        f"# Asking policies: GP against questions ({result['navigator']})",
        "",
        f"Navigator `{result['navigator']}`, guide `{result['guide']}`, questioner `{result['questioner']}`; "
        f"games `{result['games']}`, {result['seeds']} seed(s) per game; 95% bootstrap CIs over games "
        "(seeds averaged). * = on the Pareto front (no other point gets as much GP with as few questions).",
        "",
    ]
    rows = [
        [p["family"], f"`{p['asking']}`" + (" *" if p["asking"] in front else ""), p["episodes"]]
        + [_fmt(p[m]) for m in METRICS]
        for p in result["points"]
    ]
    md += _table(["family", "asking", "episodes", "GP (m)", "SR", "questions / episode"], rows)
    md += [
        f"## Area against `{REFERENCE}:K`",
        "",
        "Area between each family's curve of GP against questions per episode and every:K's, over "
        "their common range of questions (linear interpolation); mean gain = area / width of the range. "
        "Positive: more GP for as many questions. — : a single point, or no common range.",
        "",
    ]
    arows = [
        [f, "—", "—", "—"]
        if a is None
        else [f, f"{a['area']:.3f}", f"{a['q_lo']:.2f}–{a['q_hi']:.2f}", f"{a['mean_gp_gain']:.3f}"]
        for f, a in result["areas"].items()
    ]
    md += _table(["family", "area (m x questions)", "questions range", "mean GP gain (m)"], arows)
    md += [
        f"Pareto front: {', '.join(f'`{n}`' for n in result['pareto'])}",
        "",
        f"![plot]({OUT_NAME}.png)",
        "",
    ]
    return "\n".join(md)


def plot_points(path: Path, result: Mapping[str, Any]) -> Path:
    """GP against questions per episode, one line per family (95% CIs), and the Pareto front, to ``path``
    (``result``: ``points`` as :func:`summarise` gives them, ``pareto``, ``navigator``, ``games``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gameplay.tournament.report import _save

    fig, ax = plt.subplots(figsize=(10, 5.5))
    families: dict[str, list[Mapping[str, Any]]] = {}
    for p in result["points"]:
        if p["gp"]["mean"] is not None:
            families.setdefault(p["family"], []).append(p)
    markers = "osD^vP*Xhp<>"
    for k, (fam, pts) in enumerate(families.items()):
        pts = sorted(pts, key=lambda p: p["questions"]["mean"])
        q = np.array([p["questions"]["mean"] for p in pts])
        g = np.array([p["gp"]["mean"] for p in pts])
        qerr = [q - [p["questions"]["lo"] for p in pts], [p["questions"]["hi"] for p in pts] - q]
        gerr = [g - [p["gp"]["lo"] for p in pts], [p["gp"]["hi"] for p in pts] - g]
        ax.errorbar(
            q, g, xerr=qerr, yerr=gerr, fmt=markers[k % len(markers)] + ("--" if "budget" in fam else "-"),
            capsize=2, markersize=5, linewidth=1.2, alpha=0.8, label=fam, color=plt.cm.tab20(k % 20),
        )  # fmt: skip
    by_name = {p["asking"]: p for p in result["points"]}
    front = [by_name[n] for n in result["pareto"]]
    ax.step(
        [p["questions"]["mean"] for p in front], [p["gp"]["mean"] for p in front], where="post",
        color="k", linewidth=2.5, alpha=0.35, label="Pareto front",
    )  # fmt: skip
    ax.scatter([p["questions"]["mean"] for p in front], [p["gp"]["mean"] for p in front], s=110,
               facecolors="none", edgecolors="k", linewidths=1.5, zorder=5)  # fmt: skip
    ax.set_xscale("symlog", linthresh=1.0)  # the interesting range, 0-3 questions, gets room
    ticks = [t for t in (0, 0.5, 1, 1.5, 2, 3, 5, 10, 20) if t <= max(1.0, ax.get_xlim()[1])]
    ax.set_xticks(ticks, [_g(t) for t in ticks])
    ax.set_xlabel("questions per episode (95% CI; linear to 1, log above)")
    ax.set_ylabel("mean GP (m) (95% CI)")
    ax.set_title(f"asking policies with {result['navigator']} on {result['games']}: GP against questions")
    ax.grid(alpha=0.3)
    ax.legend(title="family", loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


# ----------------------------------------------------------------------------- the command
def compare_asking(
    out: str | Path,
    points: Sequence[GridPoint],
    navigator: str = "follower",
    guide: str = "template",
    questioner: str = "template",
    games: str = DEFAULT_GAMES,
    seeds: int = 2,
    data_dir: str | None = None,
    rules: Mapping[str, Any] | None = None,
    workers: int = 1,
    batch_size: int = 16,
    n_resamples: int = 2000,
    progress: bool = True,
    localizer: str | None = None,
) -> dict[str, Any]:
    """Play the grid (resuming what ``out`` already holds) and write its table, plot and areas, holding
    ``out``'s lock: while another live process holds it, this raises :class:`gameplay.lock.FolderInUse`."""
    from gameplay.lock import folder_lock
    from gameplay.tournament.runner import run_tournament
    from gameplay.tournament.store import ResultStore

    spec = grid_spec(points, navigator, guide, questioner, games, seeds, dict(rules or {}), localizer)
    with folder_lock(out, "gameplay compare-asking"):  # run_tournament re-enters it
        summary = run_tournament(
            spec, out, data_dir=data_dir, workers=workers, batch_size=batch_size, progress=progress
        )
        with ResultStore.read(out) as store:
            rows = store.rows(["lineup", "scenario", "game_id", "seed", *METRICS])
        table = summarise(rows, points, n_resamples)
        result = {
            "navigator": navigator,
            "guide": guide,
            "questioner": questioner,
            "games": games,
            "seeds": seeds,
            "rules": dict(rules or {}),
            "reference": REFERENCE,
            "points": table,
            "pareto": pareto_front(table),
            "areas": family_areas(table),
            "run": summary.to_dict(),
        }
        result["files"] = [p.name for p in write_outputs(Path(out), result)]
        return result


def _list(text: str | None, flag: str, kind: type, default: Sequence[Any]) -> tuple[Any, ...]:
    """A comma-separated grid list (``--every 1,2,4``); ``none`` gives an empty list (family skipped)."""
    if text is None:
        return tuple(default)
    if text.strip().lower() == "none":
        return ()
    try:
        values = tuple(kind(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise CompareAskingError(f"{flag} {text!r}: expected comma-separated {kind.__name__}s") from None
    if not values:
        raise CompareAskingError(f"{flag} {text!r}: no values (give 'none' to skip the family)")
    return values


def _has_distribution(navigator: str) -> bool:
    """Whether the navigator gives an action distribution (what uncertainty:T reads)."""
    from gameplay.policy import resolve

    return hasattr(resolve("navigator", navigator), "action_probs")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare-asking",
        help="sweep each asking policy's knob with one navigator; GP against questions, Pareto front",
    )
    p.add_argument("--out", required=True, help="results directory (resumable; outputs compare_asking.*)")
    p.add_argument("--navigator", default="follower", help="navigator name (visitron:DIR for learned / rl)")
    p.add_argument("--guide", default="template")
    p.add_argument("--questioner", default="template")
    p.add_argument("--games", default=DEFAULT_GAMES, help="game set (cvdn:..., ndh:FILE with --data)")
    p.add_argument("--data", default=None, help="data directory for real houses")
    p.add_argument("--seeds", type=int, default=2, help="episodes per game")
    p.add_argument("--learned", default=None, metavar="DIR", help="add learned:DIR:T (and its budgets)")
    p.add_argument("--rl", default=None, metavar="DIR", help="add rl:DIR:T (and its budgets)")
    grid = {
        "--every": ("K values of every:K", DEFAULT_EVERY),
        "--random": ("P values of random:P", DEFAULT_RANDOM),
        "--uncertainty": ("entropy thresholds of uncertainty:T", DEFAULT_UNCERTAINTY),
        "--thresholds": ("probability thresholds of learned / rl", DEFAULT_THRESHOLDS),
        "--budgets": ("budgets B of each POLICY,budget=B", DEFAULT_BUDGETS),
    }
    for flag, (what, default) in grid.items():
        p.add_argument(flag, default=None, help=f"{what}, comma-separated, or none (default {_csv(default)})")
    p.add_argument("--max-steps", type=int, default=40)
    p.add_argument("--max-turns", type=int, default=20)
    p.add_argument(
        "--guide-blind",
        action="store_true",
        help="the guide locates the navigator first (docs/localization.md)",
    )
    p.add_argument(
        "--localizer",
        default=None,
        help="with --guide-blind: filter (default), random, oracle, learned:DIR, none",
    )
    p.add_argument("--workers", type=int, default=1, help="processes (results do not depend on it)")
    p.add_argument("--threads", type=int, default=None, help=THREADS_HELP)
    p.add_argument("--batch-size", type=int, default=16)
    p.add_argument("--resamples", type=int, default=2000, help="bootstrap resamples")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def _csv(values: Sequence[Any]) -> str:
    return ",".join(_g(v) for v in values)


def run(args: argparse.Namespace) -> int:
    """The ``gameplay compare-asking`` command: prints the path of compare_asking.md."""
    if args.seeds < 1:
        raise CompareAskingError(f"--seeds must be >= 1, got {args.seeds}")
    limit_threads(args.threads)
    points = build_grid(
        every=_list(args.every, "--every", int, DEFAULT_EVERY),
        random=_list(args.random, "--random", float, DEFAULT_RANDOM),
        uncertainty=_list(args.uncertainty, "--uncertainty", float, DEFAULT_UNCERTAINTY),
        thresholds=_list(args.thresholds, "--thresholds", float, DEFAULT_THRESHOLDS),
        budgets=_list(args.budgets, "--budgets", int, DEFAULT_BUDGETS),
        learned=args.learned,
        rl=args.rl,
        has_distribution=_has_distribution(args.navigator),
    )
    result = compare_asking(
        args.out,
        points,
        navigator=args.navigator,
        guide=args.guide,
        questioner=args.questioner,
        games=args.games,
        seeds=args.seeds,
        data_dir=args.data,
        rules={"max_steps": args.max_steps, "max_turns": args.max_turns}
        | ({"guide_blind": True} if args.guide_blind else {}),
        localizer=args.localizer,
        workers=args.workers,
        batch_size=args.batch_size,
        n_resamples=args.resamples,
        progress=not args.no_progress,
    )
    best = ", ".join(result["pareto"])
    print(f"{Path(args.out) / (OUT_NAME + '.md')}  (Pareto front: {best})", file=sys.stdout)
    return 0
