"""Validation GP by DAgger round of each Table 1 run (issue #30; docs/pretraining.md), and the rounds each
took to reach 90% of its own best validation GP: the learning curves of examples/table1_fixed.yaml.

    python examples/table1_curves.py runs/t1f-none-s0 runs/t1f-all-s0 ...
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def curve(run: Path) -> list[tuple[int, float]]:
    """(round, validation GP) of every validation row in ``run/log.jsonl``."""
    rows = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines() if line.strip()]
    return [(int(r["round"]), float(r["val_gp"])) for r in rows if "val_gp" in r]


def main(runs: list[str]) -> None:
    print("| run | validation GP at rounds 20 / 40 / 60 / 80 / 100 | best | rounds to 90% of best |")
    print("|---|---|---|---|")
    for name in runs:
        pts = curve(Path(name))
        best = max(gp for _, gp in pts)
        first = next(r for r, gp in pts if gp >= 0.9 * best)
        at = {r: gp for r, gp in pts}
        cells = " / ".join(f"{at[r]:.1f}" if r in at else "-" for r in (20, 40, 60, 80, 100))
        print(f"| {Path(name).name} | {cells} | {best:.2f} | {first} |")


if __name__ == "__main__":
    main(sys.argv[1:])
