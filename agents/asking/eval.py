"""``gameplay eval asker`` and the side-by-side comparison of asking policies.

``gameplay eval asker --checkpoint DIR[:THRESHOLD] --ndh FILE`` prints accuracy, balanced accuracy,
asks and steps of the head on the human labels of the games of FILE (the paper: 67.87 % / 61.09 % on
val unseen). ``python -m agents.asking.eval compare ...`` plays the asking policies side by side (same
navigator, guide, questioner and seeds) and plots GP against questions asked.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from agents.asking.head import HeadInputs, load_asker, navigator_fingerprint
from agents.asking.train import head_metrics, load_navigator, navigator_info, replay_human
from scenarios.errors import ScenarioError

__all__ = ["evaluate", "evaluate_main", "compare_policies", "plot_comparison", "plot_panels"]


# ----------------------------------------------------------------------------- evaluation
def _split_spec(spec: str) -> tuple[str, float | None]:
    """``DIR[:THRESHOLD]`` -> (DIR, threshold or None)."""
    head, sep, tail = str(spec).rpartition(":")
    if sep and head:
        try:
            return head, float(tail)
        except ValueError:
            pass
    return str(spec), None


def evaluate(
    asker_dir: str | Path, ndh: str | Path, data_dir: Path, threshold: float | None = None
) -> dict[str, Any]:
    """Accuracy, balanced accuracy, asks, steps (and precision, recall, AUC) of the head on the human labels of
    the whole games of the NDH file ``ndh``, the navigator walked along the human trajectories."""
    from agents.visitron.data import Simulator
    from agents.visitron.eval import load_scenes
    from scenarios.datasets import read_ndh, reconstruct_games

    head, info = load_asker(asker_dir)
    model, tokenizer, feats, _ = load_navigator(Path(info["navigator"]))
    if navigator_fingerprint(model) != info["navigator_fingerprint"]:
        raise ScenarioError(
            f"{asker_dir}: the navigator at {info['navigator']} has changed since the head was trained on it"
        )
    path = Path(ndh)
    if not path.is_file() and (data_dir / ndh).is_file():
        path = data_dir / ndh
    games = reconstruct_games(read_ndh(path), path=path)
    sim = Simulator(load_scenes(data_dir, [g.scan for g in games]), feats)
    steps = replay_human(model, tokenizer, sim, games, HeadInputs.of(info))  # what this head reads
    thr = float(info.get("threshold", 0.5)) if threshold is None else float(threshold)
    m = head_metrics(head, steps, thr)
    return {
        "accuracy": m["accuracy"],
        "balanced_accuracy": m["balanced_accuracy"],
        "asks": int(m["asks"]),
        "steps": int(m["steps"]),
        "precision": m["precision"],
        "recall": m["recall"],
        "auc": m["auc"],
        "questions": int(m["positives"]),
        "games": len(games),
        "threshold": thr,
    }


def evaluate_main(args: argparse.Namespace) -> int:
    """The ``gameplay eval asker --checkpoint DIR[:THRESHOLD] --ndh FILE`` command: one JSON object."""
    from agents.visitron.eval import default_data_dir

    ckpt, thr = _split_spec(args.checkpoint)
    result = evaluate(ckpt, args.ndh, default_data_dir(getattr(args, "data", None)), thr)
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")
    return 0


# ----------------------------------------------------------------------------- policy comparison
def compare_policies(
    navigator: str,
    policies: Sequence[str],
    games: str,
    data_dir: str | None = None,
    seed: int = 0,
    batch_size: int = 16,
    max_steps: int = 40,
    max_turns: int = 20,
    guide: str = "template",
    questioner: str = "template",
) -> list[dict[str, Any]]:
    """Play every game of ``games`` once per asking policy in general game-play, with the same navigator,
    guide, questioner and episode seeds; one row of mean metrics per policy."""
    from agents.asking.labels import asking_runner
    from agents.visitron.policy import VisitronNavigatorPolicy
    from gameplay.commands.play import episode_list, summarise
    from gameplay.policy import resolve
    from scenarios.sets import load_game_set

    gs = load_game_set(games, data_dir)
    nav = VisitronNavigatorPolicy(navigator)
    feats = None
    info = navigator_info(Path(navigator))
    if info.get("features_tsv"):
        from scenarios.features import ImageFeatureTSV

        feats = ImageFeatureTSV(info["features_tsv"])
    episodes = episode_list(len(gs), None, seed)
    rows = []
    for spec in policies:
        t0 = time.time()
        runner = asking_runner(
            nav,
            resolve("asking", spec),
            gs,
            feats,
            max_steps,
            max_turns,
            min(batch_size, len(episodes)),
            guide=resolve("guide", guide),
            questioner=resolve("questioner", questioner),
        )
        records = runner.run(episodes)
        row = {"policy": spec, **{k: round(v, 4) for k, v in summarise(records).items()}}
        row["seconds"] = round(time.time() - t0, 1)
        rows.append(row)
        print(json.dumps(row), file=sys.stderr)
    return rows


def _label(spec: str) -> str:
    head, _, arg = spec.partition(":")
    if head == "learned":
        _, thr = _split_spec(arg)
        return f"learned {thr if thr is not None else 0.5:g}"
    return spec


def plot_comparison(rows: Sequence[Mapping[str, Any]], path: str | Path, title: str = "") -> Path:
    """GP against questions asked, one point per policy (and threshold); thresholds joined by a line."""
    return plot_panels([(title, rows)], path)


def plot_panels(panels: Sequence[tuple[str, Sequence[Mapping[str, Any]]]], path: str | Path) -> Path:
    """One :func:`plot_comparison` panel per (title, rows), side by side, in one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(6.0 * len(panels), 4.4), dpi=120, squeeze=False)
    markers = {
        "never": "s",
        "every": "D",
        "uncertainty": "^",
        "oracle": "*",
        "learned": "o",
        "always": "X",
        "random": "v",
    }
    for ax, (title, rows) in zip(axes[0], panels):
        groups: dict[str, list[Mapping[str, Any]]] = {}
        for r in rows:
            groups.setdefault(str(r["policy"]).split(":")[0], []).append(r)
        for name, rs in groups.items():
            rs = sorted(rs, key=lambda r: r["questions"])
            xs, ys = [r["questions"] for r in rs], [r["gp"] for r in rs]
            line = "-" if len(rs) > 1 else ""
            ax.plot(
                xs,
                ys,
                marker=markers.get(name, "o"),
                linestyle=line,
                label=name,
                markersize=12 if name == "oracle" else 7,
            )
            for r in rs:
                ax.annotate(
                    _label(str(r["policy"])),
                    (r["questions"], r["gp"]),
                    textcoords="offset points",
                    xytext=(4, 4),
                    fontsize=7,
                )
        ax.set_xlabel("questions asked per episode")
        ax.set_ylabel("goal progress (m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        if title:
            ax.set_title(title, fontsize=9)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def _plot_cli(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(
        prog="python -m agents.asking.eval plot", description="plot compare JSON files side by side"
    )
    p.add_argument("files", nargs="+", help="JSON files written by `compare --out`")
    p.add_argument("--out", required=True, help="PNG")
    a = p.parse_args(list(argv))
    panels = []
    for f in a.files:
        d = json.loads(Path(f).read_text())
        panels.append((f"{d['games']} ({d['rows'][0]['episodes']} episodes)", d["rows"]))
    plot_panels(panels, a.out)
    return 0


def _compare_cli(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(
        prog="python -m agents.asking.eval compare", description=compare_policies.__doc__
    )
    p.add_argument("--navigator", required=True, help="VISITRON navigator checkpoint DIR")
    p.add_argument("--asker", required=True, help="asking-head checkpoint DIR (trained on that navigator)")
    p.add_argument(
        "--games", required=True, help="game set, e.g. ndh:runs/nav/splits/ndh_test.json or procedural:40:9"
    )
    p.add_argument("--data", default=None)
    p.add_argument("--thresholds", default="0.3,0.5,0.7,0.85", help="learned-head thresholds")
    p.add_argument(
        "--uncertainty", default="0.5,1.0", help="entropy thresholds (nats) of the uncertainty policy"
    )
    p.add_argument(
        "--extra", default="", help="more asking policies, comma-separated (e.g. random:0.1,always)"
    )
    p.add_argument("--only-extra", action="store_true", help="play only the --extra policies")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch-size", type=int, default=16)
    p.add_argument("--max-steps", type=int, default=40)
    p.add_argument("--out", required=True, help="JSON file of the rows")
    p.add_argument("--plot", default=None, help="PNG of GP against questions")
    a = p.parse_args(list(argv))
    from agents.visitron.eval import default_data_dir

    data = str(default_data_dir(a.data))
    pols = ["never", "every:4"] + [f"uncertainty:{t}" for t in a.uncertainty.split(",") if t] + ["oracle"]
    pols += [f"learned:{a.asker}:{t}" for t in a.thresholds.split(",") if t]
    extra = [x for x in a.extra.split(",") if x]
    pols = extra if a.only_extra else pols + extra
    rows = compare_policies(a.navigator, pols, a.games, data, a.seed, a.batch_size, a.max_steps)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(
        json.dumps({"games": a.games, "navigator": a.navigator, "asker": a.asker, "rows": rows}, indent=2)
        + "\n"
    )
    if a.plot:
        plot_comparison(rows, a.plot, f"{a.games} ({rows[0]['episodes']} episodes)")
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] in ("compare", "plot"):
        raise SystemExit((_compare_cli if sys.argv[1] == "compare" else _plot_cli)(sys.argv[2:]))
    print(
        "usage: python -m agents.asking.eval compare --navigator DIR --asker DIR --games SPEC --out FILE [--plot PNG]",
        file=sys.stderr,
    )
    raise SystemExit(2)
