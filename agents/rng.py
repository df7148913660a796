"""The random state of a training process, saved with a resumable checkpoint and restored on resume.

A trainer that draws from torch's global generator (dropout, ``torch.randperm`` without a generator)
continues its draws from where a resumed run left off only if the generator's state comes back with
the checkpoint; reseeding it at start would give the resumed run other dropout masks than the
uninterrupted run had. :func:`rng_state` captures torch's CPU (and CUDA) generators, numpy's and
Python's global ones; :func:`set_rng_state` puts them back (a missing state, from a checkpoint
written before it was saved, leaves the generators as they are).
"""

from __future__ import annotations

import random
from typing import Any

import numpy as np
import torch

__all__ = ["rng_state", "set_rng_state"]


def rng_state() -> dict[str, Any]:
    """The state of the global generators: torch (CPU, and CUDA where it is in use), numpy, Python."""
    state: dict[str, Any] = {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),
        "python": random.getstate(),
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any] | None) -> None:
    """Restore what :func:`rng_state` returned; None (an older checkpoint) changes nothing."""
    if not state:
        return
    if "torch" in state:
        torch.set_rng_state(state["torch"])
    if "numpy" in state:
        np.random.set_state(state["numpy"])
    if "python" in state:
        random.setstate(state["python"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
