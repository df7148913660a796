"""GP against questions of a searched asking head on its navigator's validation games: the searched
weights at the calibration's grid of thresholds (``agents.asking.search.calibrate_threshold``), to choose
``target_questions`` on validation.

    python examples/asker_val_curve.py runs/asker-s0 runs/dg-s0 [--data ../shared/data]

Writes ``ASKER/val_curve.json`` and prints one grid point a line.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from agents.asking.search import AskerSearchConfig, _game_sets, calibrate_threshold
from agents.asking.train import load_navigator
from agents.checkpoints import resolve_checkpoint
from agents.config import load_config
from agents.visitron.policy import VisitronNavigatorPolicy


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("asker", help="an asker-search run folder")
    p.add_argument("navigator", help="the navigator run it was searched on")
    p.add_argument("--data", default="../shared/data")
    p.add_argument("--games", type=int, default=200, help="validation games played (at most)")
    a = p.parse_args()
    torch.set_num_threads(1)
    cfg = load_config(
        AskerSearchConfig,
        "agents/configs/asker-search-tiny.yaml",
        [f"navigator={a.navigator}", f"calibration_games={a.games}"],
    )
    state = json.loads((Path(a.asker) / "search.json").read_text())
    model, tok, _, info = load_navigator(resolve_checkpoint(cfg.navigator, "navigator").resolve())
    _, val = _game_sets(cfg, info, Path(a.data))
    cal = calibrate_threshold(state, cfg, VisitronNavigatorPolicy(model=model, tokenizer=tok), val)
    (Path(a.asker) / "val_curve.json").write_text(json.dumps(cal, indent=2) + "\n")
    for point in cal["grid"]:
        print(json.dumps(point))


if __name__ == "__main__":
    main()
