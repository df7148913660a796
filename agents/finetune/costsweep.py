"""Moved to :mod:`gameplay.tournament.analysis.costsweep` (next to the tournaments it reads); this name stays
for a release: ``python -m agents.finetune.costsweep`` runs it."""

from gameplay.tournament.analysis.costsweep import *  # noqa: F403
from gameplay.tournament.analysis.costsweep import main

if __name__ == "__main__":
    raise SystemExit(main())
