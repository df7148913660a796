"""Intra-op threads of a game-play process, set before any agent (and so torch) is loaded.

Torch uses one thread per core by default. That is right for one job alone, but two processes sharing
2 cores then run 4 busy threads and each goes several times slower (a tournament beside a training
run: about 5 times, `docs/finetune.md`). ``--threads 1`` gives each process one core.
"""

from __future__ import annotations

import os
import sys

from scenarios.errors import ScenarioError

__all__ = ["limit_threads", "ThreadsError", "THREADS_HELP"]

THREADS_HELP = (
    "intra-op threads per process (default: the libraries' own, one per core); "
    "1 when other jobs share the cores"
)


class ThreadsError(ScenarioError):
    """A negative ``--threads`` (the command line reports it in one line, status 2)."""


def limit_threads(n: int | None) -> None:
    """Run this process and the workers it starts with ``n`` threads (None or 0: leave the defaults):
    ``OMP_NUM_THREADS`` / ``MKL_NUM_THREADS``, which child processes and Ray actors inherit, and torch's
    own setting when torch is already loaded. Raises :class:`ThreadsError` (a ValueError) for a negative ``n``."""
    if n is None or n == 0:
        return
    if n < 0:
        raise ThreadsError(f"--threads must be >= 0, not {n}")
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(n)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(n)
