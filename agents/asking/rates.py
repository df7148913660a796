"""Moved to :mod:`gameplay.tournament.analysis.rates` (next to the tournaments it reads); this name stays
for a release: ``python -m agents.asking.rates`` runs it."""

from gameplay.tournament.analysis.rates import *  # noqa: F403
from gameplay.tournament.analysis.rates import main

if __name__ == "__main__":
    raise SystemExit(main())
