"""Tournaments: every lineup of agents on the same (game, seed) episodes, results in SQLite, and a
report with bootstrap confidence intervals.

- :mod:`~gameplay.tournament.spec`: the YAML spec (:func:`load_spec`, :class:`TournamentSpec`);
- :mod:`~gameplay.tournament.store`: the resumable results store (:class:`ResultStore`);
- :mod:`~gameplay.tournament.runner`: playing it locally or on Ray (:func:`run_tournament`);
- :mod:`~gameplay.tournament.stats`: bootstrap CIs and paired tests;
- :mod:`~gameplay.tournament.report`: ``report.md``, ``report.json``, ``leaderboard.csv``, plots.

Nothing here imports torch: agents are reached by name, resolved when a lineup is built.
"""

from gameplay.tournament.report import build_report, status, write_report
from gameplay.tournament.runner import RunSummary, run_tournament
from gameplay.tournament.spec import Lineup, SpecError, TournamentSpec, episode_seed, load_spec, parse_spec
from gameplay.tournament.stats import bootstrap_ci, paired_bootstrap
from gameplay.tournament.store import ResultStore

__all__ = [
    "Lineup",
    "ResultStore",
    "RunSummary",
    "SpecError",
    "TournamentSpec",
    "bootstrap_ci",
    "build_report",
    "episode_seed",
    "load_spec",
    "paired_bootstrap",
    "parse_spec",
    "run_tournament",
    "status",
    "write_report",
]
