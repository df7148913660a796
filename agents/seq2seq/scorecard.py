"""The guide scorecard: does a guide's answer help a listener (informativeness), and does it sound like
a person (human-likeness)? Scored on the CVDN games, NDH answers and R2R instructions of the
game-play navigator's test houses (``train``-split houses that no trainer here uses:
:func:`agents.dagger.houses.house_split`).

::

    python -m agents.seq2seq.scorecard spec --guide template=template --guide s2s=seq2seq:runs/guide-s0 \\
        --guide s2s=seq2seq:runs/guide-s1 --navigator runs/dg-s0 --data DATA --out runs/eval/guides.yaml
    gameplay tournament run runs/eval/guides.yaml --out runs/eval/guides --data DATA
    python -m agents.seq2seq.scorecard bleu --guide ... --data DATA --out runs/eval/guides-bleu.json
    python -m agents.seq2seq.scorecard table runs/eval/guides --bleu runs/eval/guides-bleu.json --plot FILE

A guide named twice (``--guide s2s=...`` per training seed) is one row: its seeds' lineups are averaged
per game first, then the 95% bootstrap CI is over the games. **Informativeness**: GP and SR of fixed
listeners in regular game-play (the game asks every 4 steps, RMM's rule): the scripted follower, the
game-play VISITRON navigators (``--navigator``, seed k paired with the guide's seed k), and the
target-only explorer, which ignores the dialog (the no-information floor). Each listener also plays
with no questions at all (``never``); every row gives its paired difference to that. **Human-likeness**:
sacrebleu BLEU-4 (lower-cased) of the guide's answers, as it plays them (options such as ``rerank=K``
included), against the human answers of the NDH instances in those houses and against the three human
instructions of each R2R path there (its first ``lookahead`` steps, as in training).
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

from scenarios.errors import ScenarioError

__all__ = ["parse_guides", "write_spec", "write_all_learned_spec", "bleu_scores", "scorecard_table", "main"]

NDH_FILE = "ndh/val_seen.json"
R2R_FILES = ("r2r/R2R_train.json", "r2r/R2R_val_seen.json")
#: R2R paths scored for BLEU (the first of the held-out houses' paths, in file order).
R2R_MAX_PATHS = 300
LOOKAHEAD = 5
#: The navigator trainer's NDH house split (agents/configs/dagger-tiny.yaml).
SPLIT = {"ndh": NDH_FILE, "test_fraction": 0.33, "val_fraction": 0.15, "seed": 0}
METRICS = ("gp", "sr", "questions")


def parse_guides(items: Sequence[str]) -> dict[str, list[str]]:
    """``["s2s=seq2seq:A", "s2s=seq2seq:B", "template=template"]`` -> ``{"s2s": [A, B], "template": [...]}``
    (the specs of a name are its seeds, in order)."""
    out: dict[str, list[str]] = {}
    for item in items:
        name, sep, spec = item.partition("=")
        if not sep or not name.strip() or not spec.strip() or not name.replace("-", "").isalnum():
            raise ScenarioError(f"--guide {item!r}: expected NAME=SPEC (NAME letters, digits and -)")
        out.setdefault(name.strip(), []).append(spec.strip())
    return out


def test_houses(data_dir: Path, part: str = "test") -> tuple[str, ...]:
    """The game-play navigator's held-out test houses (``part="val"``: its validation houses, where
    variants are chosen before the test is run once)."""
    from agents.dagger.houses import house_split

    split = house_split(data_dir, SPLIT["ndh"], SPLIT["test_fraction"], SPLIT["val_fraction"], SPLIT["seed"])
    return getattr(split, part)


# ----------------------------------------------------------------------------- informativeness
def write_spec(
    guides: dict[str, list[str]],
    navigators: Sequence[str],
    data_dir: Path,
    out: Path,
    part: str = "test",
    limit: int = 0,
    first_seed: int = 0,
) -> dict:
    """The tournament spec of every (listener, guide, seed) lineup, plus each listener with no questions."""

    lineups: list[dict[str, Any]] = [
        {"name": "explorer.0@none.0", "navigator": "target-only", "mode": "general", "asking": "never"}
    ]
    listeners = {"follower": ["follower"], "visitron": [f"visitron:{n}" for n in navigators]}
    for lname, navs in listeners.items():
        for k, nav in enumerate(navs):
            lineups.append(
                {"name": f"{lname}.{k}@none.0", "navigator": nav, "mode": "general", "asking": "never"}
            )
    for gname, specs in guides.items():
        for j, spec in enumerate(specs, first_seed):
            lineups.append({"name": f"follower.0@{gname}.{j}", "navigator": "follower", "guide": spec})
            if navigators:
                k = j % len(navigators)
                lineups.append(
                    {
                        "name": f"visitron.{k}@{gname}.{j}",
                        "navigator": f"visitron:{navigators[k]}",
                        "guide": spec,
                    }
                )
    rules = {"mode": "regular", "ask_every": 4}
    return _write_spec(
        "guide-scorecard", "guides x listeners, regular every:4", rules, lineups, data_dir, out, part, limit
    )


def write_all_learned_spec(
    navigator: str,
    asking: str,
    questioner: str,
    guides: Sequence[str],
    data_dir: Path,
    out: Path,
    part: str = "test",
    limit: int = 0,
) -> dict:
    """The all-learned lineup (game-play VISITRON, its asking head, seq2seq questioner and guide, general
    mode; one lineup per guide seed) beside the all-scripted one (follower, template questioner and
    guide, regular every:4), the same navigator with template partners, and the navigator never asking."""

    nav = f"visitron:{navigator}"
    lineups: list[dict[str, Any]] = [
        {"name": "scripted.0@template.0", "navigator": "follower", "mode": "regular"},
        {"name": "learned.0@none.0", "navigator": nav, "asking": "never"},
        {"name": "learned-template.0@template.0", "navigator": nav, "asking": asking},
    ]
    for j, guide in enumerate(guides):
        lineups.append(
            {
                "name": f"learned.0@all-learned.{j}",
                "navigator": nav,
                "asking": asking,
                "questioner": questioner,
                "guide": guide,
            }
        )
    rules = {"mode": "general", "ask_every": 4, "max_turns": 20}
    return _write_spec(
        "all-learned", "all-learned vs all-scripted lineups", rules, lineups, data_dir, out, part, limit
    )


def _write_spec(
    name: str,
    what: str,
    rules: dict[str, Any],
    lineups: list[dict[str, Any]],
    data_dir: Path,
    out: Path,
    part: str,
    limit: int,
) -> dict:
    """Write (and return) the tournament spec of ``lineups`` on the CVDN games of the navigator's
    ``part`` houses (the first ``limit``), one episode each, under ``rules``."""
    from agents.dagger.houses import cvdn_spec

    houses = test_houses(data_dir, part)
    houses = houses[:limit] if limit > 0 else houses
    spec = {
        "name": name,
        "description": f"{what}, CVDN games of the {len(houses)} {part} houses",
        "scenarios": [cvdn_spec(houses)],
        "seeds": 1,
        **rules,
        "lookahead": LOOKAHEAD,
        "max_steps": 40,
        "action_space": "viewpoint",
        "lineups": lineups,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(yaml.safe_dump(spec, sort_keys=False))
    return spec


# ----------------------------------------------------------------------------- human-likeness
def _ndh_observations(data_dir: Path, houses: set[str]) -> tuple[list[dict], list[list[str]]]:
    from agents.seq2seq.data import GUIDE, ndh_examples
    from scenarios.datasets import read_ndh
    from scenarios.scene import load_matterport_scene

    insts = [i for i in read_ndh(data_dir / NDH_FILE) if i.scan in houses]
    scenes = {s: load_matterport_scene(data_dir, s) for s in sorted({i.scan for i in insts})}
    ex = ndh_examples(insts, scenes, GUIDE, LOOKAHEAD)
    return [dict(e.observation or {}) for e in ex], [[e.target] for e in ex]


def _r2r_observations(data_dir: Path, houses: set[str]) -> tuple[list[dict], list[list[str]]]:
    from agents.seq2seq.data import r2r_examples
    from scenarios.datasets import read_r2r
    from scenarios.scene import load_matterport_scene

    paths = [
        p for f in R2R_FILES if (data_dir / f).is_file() for p in read_r2r(data_dir / f) if p.scan in houses
    ]
    scenes = {
        s: load_matterport_scene(data_dir, s, with_games=False) for s in sorted({p.scan for p in paths})
    }
    obs, refs = [], []
    for p in paths[:R2R_MAX_PATHS]:
        ex = r2r_examples([p], scenes, LOOKAHEAD)
        if ex:
            obs.append(dict(ex[0].observation or {}))
            refs.append([e.target for e in ex])
    return obs, refs


def _answers(spec: str, observations: list[dict], batch: int = 32) -> list[str]:
    """What the guide ``spec`` says to each observation (slot i is observation i, seeded with i)."""
    from gameplay.policy import resolve

    guide = resolve("guide", spec)
    guide.reset(list(range(len(observations))))
    out: list[str] = []
    for i in range(0, len(observations), batch):
        chunk = observations[i : i + batch]
        obs = [dict(o, path=json.dumps(o["path"])) for o in chunk]
        out += guide.act(obs, [{} for _ in obs], list(range(i, i + len(chunk))))
    return out


def _bleu(hyps: Sequence[str], refs: Sequence[Sequence[str]]) -> float:
    """sacrebleu corpus BLEU-4, lower-cased, with as many reference streams as the most references."""
    import sacrebleu

    n = max(len(r) for r in refs)
    streams = [[(r[k] if k < len(r) else r[0]).lower() for r in refs] for k in range(n)]
    return round(float(sacrebleu.corpus_bleu([h.lower() for h in hyps], streams).score), 2)


def bleu_scores(guides: dict[str, list[str]], data_dir: Path, part: str = "test") -> dict[str, Any]:
    """Per guide name: BLEU on held-out NDH answers and R2R instructions, per seed and their mean."""
    houses = set(test_houses(data_dir, part))
    sets = {"ndh": _ndh_observations(data_dir, houses), "r2r": _r2r_observations(data_dir, houses)}
    out: dict[str, Any] = {"houses": sorted(houses), "pairs": {k: len(v[0]) for k, v in sets.items()}}
    for name, specs in guides.items():
        row: dict[str, Any] = {}
        for kind, (obs, refs) in sets.items():
            per = []
            for spec in specs:
                hyps = _answers(spec, obs)
                per.append(_bleu(hyps, refs))
                if spec == specs[0]:
                    row[f"{kind}_sample"] = hyps[:3]
                    row[f"{kind}_length"] = round(float(np.mean([len(h.split()) for h in hyps])), 2)
            row[f"bleu_{kind}"] = round(float(np.mean(per)), 2)
            row[f"bleu_{kind}_per_seed"] = per
        out[name] = row
    return out


# ----------------------------------------------------------------------------- the table
def scorecard_table(
    results_dirs: Path | Sequence[Path], bleu: dict[str, Any] | None = None
) -> list[dict[str, Any]]:
    """One row per (listener, guide): seed-mean GP, SR and questions with CIs, GP minus the same
    listener with no questions (paired over the games), and the guide's BLEU. Several tournament
    folders (say, one per batch of guide seeds, on the same games) are read as one."""
    from agents.dagger.evaluate import _group_means, _rows
    from gameplay.tournament.stats import bootstrap_ci, paired_bootstrap

    dirs = [results_dirs] if isinstance(results_dirs, (str, Path)) else list(results_dirs)
    rows: dict[str, dict] = {}
    for d in dirs:
        for lineup, by_game in _rows(Path(d)).items():
            rows.setdefault(lineup, by_game)  # a reference played in two folders: the first one
    groups: dict[tuple[str, str], list[str]] = {}
    for lu in sorted(rows):
        listener, _, guide = lu.partition("@")
        groups.setdefault((listener.split(".")[0], guide.split(".")[0]), []).append(lu)
    table = []
    for (listener, guide), lus in sorted(groups.items()):
        row: dict[str, Any] = {"listener": listener, "guide": guide, "seeds": len(lus)}
        for m in METRICS:
            row[m] = bootstrap_ci(list(_group_means(rows, lus, m).values())).to_dict()
        row["per_seed_gp"] = [round(float(np.mean([v["gp"] for v in rows[lu].values()])), 2) for lu in lus]
        ref = groups.get((listener, "none"))
        if ref and guide != "none":
            # the same navigator seeds as the rows' (visitron.k pairs with guide seed k)
            same = [r for r in ref if r.split("@")[0] in {lu.split("@")[0] for lu in lus}] or ref
            row["gp_minus_none"] = paired_bootstrap(
                _group_means(rows, lus, "gp"), _group_means(rows, same, "gp")
            ).to_dict()
        if bleu and guide in bleu:
            row["bleu_ndh"], row["bleu_r2r"] = bleu[guide]["bleu_ndh"], bleu[guide]["bleu_r2r"]
        table.append(row)
    return table


def markdown(table: list[dict[str, Any]]) -> str:
    """The scorecard as a markdown table."""
    from agents.dagger.evaluate import _fmt

    lines = [
        "| listener | guide | seeds | GP (m) | SR | questions | GP - no questions | BLEU NDH | BLEU R2R |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table:
        d = r.get("gp_minus_none")
        lines.append(
            f"| {r['listener']} | {r['guide']} | {r['seeds']} | {_fmt(r['gp'])} | {r['sr']['mean']:.3f} | "
            f"{r['questions']['mean']:.2f} | {_fmt(d, 'diff_') if d else ''} | {r.get('bleu_ndh', '')} | "
            f"{r.get('bleu_r2r', '')} |"
        )
    return "\n".join(lines)


def plot(table: list[dict[str, Any]], path: Path) -> None:
    """Informativeness (GP of each listener) against human-likeness (BLEU on NDH answers), per guide."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for k, listener in enumerate(sorted({r["listener"] for r in table if "bleu_ndh" in r})):
        pts = [r for r in table if r["listener"] == listener and "bleu_ndh" in r]
        ax.scatter(
            [r["bleu_ndh"] for r in pts], [r["gp"]["mean"] for r in pts], label=listener, color=f"C{k}"
        )
        for r in pts:
            ax.annotate(
                r["guide"],
                (r["bleu_ndh"], r["gp"]["mean"]),
                fontsize=7,
                xytext=(3, 3),
                textcoords="offset points",
            )
        none = [r for r in table if r["listener"] == listener and r["guide"] == "none"]
        if none:
            ax.axhline(none[0]["gp"]["mean"], color=f"C{k}", linestyle=":", linewidth=1)
    ax.set_xlabel("BLEU-4 on held-out human NDH answers")
    ax.set_ylabel("GP (m), regular every:4, held-out houses")
    ax.set_title("Guides: informativeness vs human-likeness (dotted: no questions)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ----------------------------------------------------------------------------- CLI
def _parser() -> argparse.ArgumentParser:
    """The command line: spec, bleu, all-learned and table."""
    p = argparse.ArgumentParser(
        prog="python -m agents.seq2seq.scorecard",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="cmd", required=True)
    for name in ("spec", "bleu"):
        s = sub.add_parser(name)
        s.add_argument("--guide", action="append", required=True, metavar="NAME=SPEC")
        s.add_argument("--data", required=True)
        s.add_argument("--out", required=True)
        s.add_argument(
            "--houses",
            choices=["test", "val"],
            default="test",
            help="the navigator's test houses, or its validation houses (to choose variants)",
        )
        if name == "spec":
            s.add_argument("--limit", type=int, default=0, help="only the first N of those houses (sorted)")
            s.add_argument(
                "--first-seed", type=int, default=0, help="the number of a guide's first seed here"
            )
            s.add_argument(
                "--navigator",
                action="append",
                default=[],
                metavar="DIR",
                help="a game-play navigator run (repeat per seed)",
            )
    a = sub.add_parser("all-learned", help="the all-learned lineup beside the all-scripted one")
    a.add_argument("--navigator", required=True, metavar="DIR", help="the game-play navigator run")
    a.add_argument("--asking", required=True, help="its asking policy, e.g. learned:runs/asker-search-s0")
    a.add_argument("--questioner", required=True, help="e.g. seq2seq:runs/questioner-tiny")
    a.add_argument("--guide", action="append", required=True, metavar="SPEC", help="repeat per guide seed")
    a.add_argument("--data", required=True)
    a.add_argument("--out", required=True)
    a.add_argument("--houses", choices=["test", "val"], default="test")
    a.add_argument("--limit", type=int, default=0, help="only the first N of those houses (sorted)")
    t = sub.add_parser("table")
    t.add_argument("dir", nargs="+", help="tournament folders of the scorecard (read as one)")
    t.add_argument("--bleu", default="")
    t.add_argument("--json", default="")
    t.add_argument("--plot", default="")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.cmd == "spec":
        spec = write_spec(
            parse_guides(args.guide),
            args.navigator,
            Path(args.data),
            Path(args.out),
            args.houses,
            args.limit,
            args.first_seed,
        )
        print(f"wrote {args.out}: {len(spec['lineups'])} lineups")
        return 0
    if args.cmd == "all-learned":
        spec = write_all_learned_spec(
            args.navigator,
            args.asking,
            args.questioner,
            args.guide,
            Path(args.data),
            Path(args.out),
            args.houses,
            args.limit,
        )
        print(f"wrote {args.out}: {len(spec['lineups'])} lineups")
        return 0
    if args.cmd == "bleu":
        scores = bleu_scores(parse_guides(args.guide), Path(args.data), args.houses)
        Path(args.out).write_text(json.dumps(scores, indent=2) + "\n")
        for name in parse_guides(args.guide):
            print(f"{name}: BLEU NDH {scores[name]['bleu_ndh']}, R2R {scores[name]['bleu_r2r']}")
        return 0
    bleu = json.loads(Path(args.bleu).read_text()) if args.bleu else None
    table = scorecard_table([Path(d) for d in args.dir], bleu)
    if args.json:
        Path(args.json).write_text(json.dumps(table, indent=2) + "\n")
    if args.plot:
        plot(table, Path(args.plot))
    print(markdown(table))
    return 0


def _cli() -> int:
    try:
        return main()
    except ScenarioError as exc:
        print(f"agents.seq2seq.scorecard: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(_cli())
