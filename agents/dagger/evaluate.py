"""The game-play navigator's report: a tournament on the CVDN games of the held-out test houses, and
tables over training seeds with paired confidence intervals.

``python -m agents.dagger.evaluate spec --runs DIR1,DIR2,DIR3 --data DATA --out SPEC.yaml`` writes a
tournament spec: every run's navigator and the scripted references (follower, target-only explorer,
oracle, random) under each asking schedule and guide of the report, on the test houses of the runs'
house split. ``gameplay tournament run SPEC.yaml --out DIR --data DATA`` plays it (resumable).
``python -m agents.dagger.evaluate table DIR`` prints, per condition, the mean over the seeds of GP,
SR, SPL and nDTW (each episode's value averaged over the seeds first) with a 95% bootstrap CI over
the games, and the paired difference to the follower under the same condition.
``python -m agents.dagger.evaluate ndh A=F1,F2,F3 B=G1,G2,G3 --reference B`` does the same for NDH
per-instance scores (``gameplay score --per-instance``) of two groups of seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.dagger.houses import cvdn_spec, house_split
from gameplay.tournament.stats import bootstrap_ci, paired_bootstrap
from scenarios.errors import ScenarioError

__all__ = ["CONDITIONS", "write_spec", "seed_table", "ndh_table", "main"]

#: name -> (asking schedule, guide) of the report's conditions (regular game-play = every:K).
CONDITIONS: dict[str, tuple[str, str]] = {
    "every4": ("every:4", "template"),
    "never": ("never", "template"),
    "every8": ("every:8", "template"),
    "every2": ("every:2", "template"),
    "every1": ("every:1", "template"),
    "every4-random-guide": ("every:4", "random-answer"),
}
METRICS = ("gp", "sr", "spl", "ndtw", "questions")


def write_spec(
    runs: Sequence[str], data_dir: Path, out: Path, conditions: Sequence[str], seq2seq_guide: str = ""
) -> dict[str, Any]:
    """A tournament spec of the runs' navigators and the scripted references on the test houses."""
    cfg = json.loads((Path(runs[0]) / "train_config.json").read_text())
    split = house_split(data_dir, cfg["ndh"], cfg["test_fraction"], cfg["val_fraction"], cfg["split_seed"])
    unknown = sorted(set(conditions) - set(CONDITIONS))
    if unknown:
        raise ScenarioError(f"--conditions: unknown {unknown}; valid: {', '.join(CONDITIONS)}")
    conds = {c: CONDITIONS[c] for c in conditions}
    if seq2seq_guide:
        conds["every4-seq2seq-guide"] = ("every:4", f"seq2seq:{seq2seq_guide}")
    navigators = {f"dagger{k}": f"visitron:{r}" for k, r in enumerate(runs)}
    navigators.update(follower="follower", explorer="target-only", oracle="oracle", random="random")
    lineups = []
    for cname, (asking, guide) in conds.items():
        for nname, nav in navigators.items():
            if nname in ("oracle", "random", "explorer") and cname != "every4":
                continue  # they ignore the dialog: one condition is enough
            lineups.append({"name": f"{nname}@{cname}", "navigator": nav, "asking": asking, "guide": guide})
    spec = {
        "name": "dagger-report",
        "description": f"game-play navigators on the CVDN games of {len(split.test)} held-out train-split houses",
        "scenarios": [cvdn_spec(split.test)],
        "seeds": 1,
        "mode": "general",
        "lookahead": 5,
        "max_steps": 40,
        "action_space": "viewpoint",
        "lineups": lineups,
    }
    out.write_text(yaml.safe_dump(spec, sort_keys=False))
    return spec


def _rows(results_dir: Path) -> dict[str, dict[tuple, dict[str, float]]]:
    """lineup -> (scenario, game, seed) -> metrics, from the tournament's SQLite store."""
    from gameplay.tournament.store import KEY_COLUMNS, ResultStore

    with ResultStore.read(results_dir) as store:
        rows = store.rows(KEY_COLUMNS + METRICS)
    out: dict[str, dict[tuple, dict[str, float]]] = {}
    for r in rows:
        key = (r["scenario"], r["game_id"], r["seed"])
        out.setdefault(r["lineup"], {})[key] = {m: float(r[m]) for m in METRICS}
    return out


def _group_means(rows: dict, lineups: Sequence[str], metric: str) -> dict[tuple, float]:
    """Per episode, the mean of ``metric`` over ``lineups`` (the training seeds)."""
    keys = sorted(set.intersection(*(set(rows[lu]) for lu in lineups)))  # fixed order: reproducible CIs
    return {k: float(np.mean([rows[lu][k][metric] for lu in lineups])) for k in keys}


def seed_table(results_dir: Path) -> list[dict[str, Any]]:
    """One row per (navigator group, condition): seed-mean metrics with CIs, and GP minus the follower's."""
    rows = _rows(results_dir)
    groups: dict[tuple[str, str], list[str]] = {}
    for lu in sorted(rows):
        nav, _, cond = lu.partition("@")
        group = "dagger" if nav.startswith("dagger") else nav
        groups.setdefault((group, cond), []).append(lu)
    table = []
    for (group, cond), lus in sorted(groups.items()):
        row: dict[str, Any] = {"navigator": group, "condition": cond, "seeds": len(lus)}
        for m in METRICS:
            row[m] = bootstrap_ci(list(_group_means(rows, lus, m).values())).to_dict()
        row["per_seed_gp"] = [round(float(np.mean([v["gp"] for v in rows[lu].values()])), 2) for lu in lus]
        ref = groups.get(("follower", cond))
        if ref and group != "follower":
            test = paired_bootstrap(_group_means(rows, lus, "gp"), _group_means(rows, ref, "gp"))
            row["gp_minus_follower"] = test.to_dict()
        table.append(row)
    return table


def _per_instance(path: Path) -> dict[int, dict[str, float]]:
    """inst_idx -> metrics, from ``gameplay score --per-instance`` output (JSON lines)."""
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    return {int(r["inst_idx"]): r for r in rows}


def ndh_table(groups: dict[str, Sequence[str]], reference: str) -> list[dict[str, Any]]:
    """Per group of per-instance score files (one per seed): the seed-mean GP/SR/OSR/SPL/nDTW with CIs
    over the instances, SR / OSR (does it stop where it passes?), and the paired differences of GP and
    SR to the ``reference`` group, instance by instance (files without OSR give 0 there)."""
    per = {g: [_per_instance(Path(f)) for f in files] for g, files in groups.items()}

    def means(g: str, m: str) -> dict[tuple, float]:
        keys = sorted(set.intersection(*(set(d) for d in per[g])))
        return {(k,): float(np.mean([d[k].get(m, 0.0) for d in per[g]])) for k in keys}

    table = []
    for g in groups:
        row: dict[str, Any] = {"navigator": g, "seeds": len(per[g])}
        for m in ("gp", "sr", "osr", "spl", "ndtw"):
            row[m] = bootstrap_ci(list(means(g, m).values())).to_dict()
        row["sr_over_osr"] = round(row["sr"]["mean"] / max(row["osr"]["mean"], 1e-9), 3)
        row["per_seed_gp"] = [round(float(np.mean([r["gp"] for r in d.values()])), 2) for d in per[g]]
        if g != reference:
            for m in ("gp", "sr"):
                row[f"{m}_minus_reference"] = paired_bootstrap(
                    means(g, m), means(reference, m), (g, reference)
                ).to_dict()
        table.append(row)
    return table


def _fmt(iv: dict[str, Any], prefix: str = "") -> str:
    return f"{iv[prefix + 'mean']:.2f} [{iv[prefix + 'lo']:.2f}, {iv[prefix + 'hi']:.2f}]"


def _markdown(table: list[dict[str, Any]]) -> str:
    lines = [
        "| navigator | condition | seeds | GP (m) | SR | SPL | nDTW | questions | GP - follower |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table:
        diff = r.get("gp_minus_follower")
        d = f"{_fmt(diff, 'diff_')} (p={diff['p_value']:.3f})" if diff else ""
        lines.append(
            f"| {r['navigator']} | {r['condition']} | {r['seeds']} | {_fmt(r['gp'])} | {r['sr']['mean']:.3f} | "
            f"{r['spl']['mean']:.3f} | {r['ndtw']['mean']:.3f} | {r['questions']['mean']:.2f} | {d} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.dagger.evaluate", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("spec", help="write the report's tournament spec")
    s.add_argument("--runs", required=True, help="comma-separated training run folders (the seeds)")
    s.add_argument("--data", required=True)
    s.add_argument("--out", required=True)
    s.add_argument("--conditions", default=",".join(CONDITIONS))
    s.add_argument("--seq2seq-guide", default="", help="a guide checkpoint to add the seq2seq condition")
    n = sub.add_parser(
        "ndh", help="seed-mean NDH scores of groups of per-instance files, paired to a reference"
    )
    n.add_argument("groups", nargs="+", help="NAME=FILE1,FILE2,... (gameplay score --per-instance outputs)")
    n.add_argument("--reference", required=True, help="the group the others are paired against")
    t = sub.add_parser("table", help="seed-mean tables of a played tournament")
    t.add_argument("dir")
    t.add_argument("--json", default="", help="also write the table as JSON here")
    args = p.parse_args(argv)
    if args.cmd == "spec":
        spec = write_spec(
            args.runs.split(","),
            Path(args.data),
            Path(args.out),
            [c for c in args.conditions.split(",") if c],
            args.seq2seq_guide,
        )
        print(f"wrote {args.out}: {len(spec['lineups'])} lineups on {spec['scenarios'][0][:60]}...")
        return 0
    if args.cmd == "ndh":
        groups = dict(g.split("=", 1) for g in args.groups)
        rows = ndh_table({k: v.split(",") for k, v in groups.items()}, args.reference)
        for r in rows:
            d, e = r.get("gp_minus_reference"), r.get("sr_minus_reference")
            diff = f"; GP - {args.reference}: {_fmt(d, 'diff_')} (p={d['p_value']:.3f})" if d else ""
            diff += f", SR - {args.reference}: {_fmt(e, 'diff_')}" if e else ""
            print(
                f"{r['navigator']} ({r['seeds']} seeds {r['per_seed_gp']}): GP {_fmt(r['gp'])}, SR {r['sr']['mean']:.3f},"
                f" OSR {r['osr']['mean']:.3f} (SR/OSR {r['sr_over_osr']:.2f}), SPL {r['spl']['mean']:.3f},"
                f" nDTW {r['ndtw']['mean']:.3f}{diff}"
            )
        return 0
    table = seed_table(Path(args.dir))
    if args.json:
        Path(args.json).write_text(json.dumps(table, indent=2) + "\n")
    print(_markdown(table))
    return 0


def _cli() -> int:
    try:
        return main()
    except ScenarioError as exc:
        print(f"agents.dagger.evaluate: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(_cli())
