"""Paired GP differences of examples/blind_navigator.yaml's lineups (docs/localization.md).

python examples/blind_navigator_paired.py runs/eval/blind-nav
"""

from __future__ import annotations

import collections
import sqlite3
import sys

from gameplay.tournament.stats import paired_bootstrap

PAIRS = [
    ("dg-blind", "dg-sighted"),
    ("dg-mix-blind", "dg-mix-sighted"),
    ("dg-mix-blind", "dg-blind"),
    ("dg-mix-sighted", "dg-sighted"),
    ("follower-blind", "follower-sighted"),
    ("dg-mix-blind-s2sq", "dg-mix-sighted-s2sq"),
]


def main(folder: str) -> None:
    db = sqlite3.connect(f"file:{folder}/results.sqlite?mode=ro", uri=True)
    per: dict[str, dict[tuple, list[float]]] = collections.defaultdict(lambda: collections.defaultdict(list))
    for lineup, game, gp in db.execute("select lineup, game_id, gp from episodes"):
        per[lineup][(game,)].append(gp)
    means = {lu: {k: sum(v) / len(v) for k, v in games.items()} for lu, games in per.items()}  # seeds first
    for a, b in PAIRS:
        t = paired_bootstrap(means[a], means[b], (a, b))
        share = sum(means[a].values()) / sum(means[b].values())
        d = t.diff
        print(f"{a} - {b}: {d.mean:+.2f} [{d.lo:+.2f}, {d.hi:+.2f}] (p {t.p_value:.3f}); GP kept {share:.1%}")


if __name__ == "__main__":
    main(sys.argv[1])
