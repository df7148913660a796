"""Which houses the game-play navigator trains, validates and is tested on.

Real houses come from the ``train`` list of ``splits.json`` only (``val_unseen`` and ``test`` houses
are never loaded). The NDH file's houses are split exactly as ``gameplay train navigator`` splits
them (same fractions and seed), so the validation and test houses are the navigator trainer's too:
its NDH test split and the CVDN games of its test houses are held out together. Every other ``train``
house with CVDN games is a training house.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from scenarios.errors import ScenarioError
from scenarios.sets import house_splits

__all__ = ["HouseSplit", "house_split", "train_houses", "cvdn_spec"]


@dataclass(frozen=True)
class HouseSplit:
    """Scans for training, validation (checkpoint choice) and the held-out test."""

    train: tuple[str, ...]
    val: tuple[str, ...]
    test: tuple[str, ...]


def train_houses(data_dir: Path) -> list[str]:
    """The ``train`` scans of ``DATA/splits.json`` (the only real houses we may train or tune on)."""
    return house_splits(data_dir)["train"]


def house_split(data_dir: Path, ndh: str, test_fraction: float, val_fraction: float, seed: int) -> HouseSplit:
    """The split of the ``train`` houses with CVDN games (NDH houses split as the navigator trainer)."""
    from agents.visitron.train import split_ndh
    from scenarios.scene import load_cvdn_tables

    allowed = set(train_houses(data_dir))
    _, val, test = split_ndh(Path(data_dir) / ndh, test_fraction, val_fraction, seed)
    test_s, val_s = {i.scan for i in test} & allowed, {i.scan for i in val} & allowed
    with_games = set(load_cvdn_tables(data_dir)[2])
    train_s = sorted((allowed & with_games) - test_s - val_s)
    if not train_s:
        raise ScenarioError(f"{data_dir}: no train-split house with CVDN games is left for training")
    return HouseSplit(tuple(train_s), tuple(sorted(val_s & with_games)), tuple(sorted(test_s & with_games)))


def cvdn_spec(scans: tuple[str, ...] | list[str]) -> str:
    """The game-set spec of the CVDN games of ``scans`` (empty string for none)."""
    return f"cvdn:{','.join(scans)}" if scans else ""
