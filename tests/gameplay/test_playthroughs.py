"""Saved seeded playthroughs, compared as text (as OpenSpiel's playthrough tests do).

Any change to the rules, the houses or the scripted agents shows up here as a readable diff.
After an intended change, regenerate with ``UPDATE_PLAYTHROUGHS=1 pytest tests/gameplay/test_playthroughs.py``
and review the diff.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from gameplay.env import env
from gameplay.play import play_episode
from gameplay.policy import make_lineup

HERE = Path(__file__).parent / "playthroughs"

CASES = {
    "follower-every4-general": ({"mode": "general"}, "follower", "every:4", 0, 11),
    "follower-regular-turn": ({"mode": "regular", "action_space": "turn"}, "follower", None, 1, 12),
    "oracle-regular": ({"mode": "regular"}, "oracle", None, 2, 13),
    "random-general": ({"mode": "general"}, "random", None, 3, 14),
}


def playthrough(name: str) -> str:
    rules, navigator, asking, game, seed = CASES[name]
    e = env(games="procedural:3", **rules)
    rec = play_episode(e, make_lineup(navigator, "template", "template", asking), seed=seed, game=game)
    return rec.transcript_text() + "\n"


@pytest.mark.parametrize("name", sorted(CASES))
def test_playthrough_matches_saved_text(name):
    path = HERE / f"{name}.txt"
    text = playthrough(name)
    if os.environ.get("UPDATE_PLAYTHROUGHS") == "1":
        path.write_text(text)
    assert path.is_file(), f"missing {path}: run with UPDATE_PLAYTHROUGHS=1 once and commit it"
    assert text == path.read_text(), f"playthrough {name} changed; diff it against {path}"


def test_playthroughs_are_deterministic():
    assert playthrough("random-general") == playthrough("random-general")
