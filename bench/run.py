"""``python -m bench.run``: every benchmark, each figure next to its baseline measured in the same run.

Writes ``bench/results.json`` and a readable ``bench/results.md``. Nothing here asserts a time: the
targets are printed beside the figures, for people to read.
"""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import time
from pathlib import Path

SUITES = [
    "bench.bench_scenarios",
    "bench.bench_gameplay",
    "bench.bench_tournament",
    "bench.bench_rl",
    "bench.bench_models",
]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="bench/results.json")
    p.add_argument("--only", nargs="*", default=None, help="suite names (e.g. bench_scenarios)")
    args = p.parse_args()
    results: dict = {
        "machine": {"python": platform.python_version(), "cpu": platform.processor() or platform.machine()}
    }
    for name in SUITES:
        if args.only and name.split(".")[-1] not in args.only:
            continue
        try:
            mod = importlib.import_module(name)
        except ImportError as exc:
            results[name] = {"skipped": str(exc)}
            continue
        t = time.perf_counter()
        print(f"== {name}", flush=True)
        results[name] = mod.run()
        results[name]["_seconds"] = round(time.perf_counter() - t, 1)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    md = ["# Benchmark results", ""]
    for name, figures in results.items():
        md.append(f"## {name}")
        for k, v in figures.items():
            md.append(f"- {k}: {v}")
        md.append("")
    out.with_suffix(".md").write_text("\n".join(md))
    print(f"wrote {out} and {out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
