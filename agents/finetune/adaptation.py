"""Moved to :mod:`gameplay.tournament.analysis.adaptation` (next to the tournaments it reads); this name stays
for a release: ``python -m agents.finetune.adaptation`` runs it."""

from gameplay.tournament.analysis.adaptation import *  # noqa: F403
from gameplay.tournament.analysis.adaptation import main

if __name__ == "__main__":
    raise SystemExit(main())
