"""Every scripted lineup plays on every real house alone, in both action spaces.

A game set of one house sizes the navigator's actions by that house's largest degree; with degree 5
both action spaces have 7 actions, which once made the policies guess wrong (``8194nk5LbLH``). The
houses without CVDN games get one made up (the start and the farthest viewpoint from it).
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from gameplay.env import raw_env
from gameplay.play import BatchRunner
from gameplay.policy import make_lineup
from scenarios.scene import Game, load_matterport_scene
from scenarios.sets import GameSet

#: (navigator, asking, guide): asking None plays regular mode (the env asks every 4 moves).
LINEUPS = [
    ("random", "never", "template"),
    ("oracle", "every:4", "template"),
    ("follower", "every:4", "template"),
    ("follower", "uncertainty:1.0", "random-answer"),
    ("target-only", "oracle", "template"),
    ("follower", None, "template"),
    ("random", "random:0.3", "random-answer"),
]
SPACES = ("viewpoint", "turn")


def _scans(data_dir) -> list[str]:
    return sorted(
        p.name.split("_")[0] for p in (data_dir / "matterport" / "connectivity").glob("*_connectivity.json")
    )


def _one_game(data_dir, scan: str) -> GameSet:
    """The house's first CVDN game, or a made-up one where it has none."""
    scene = load_matterport_scene(data_dir, scan)
    if scene.games:
        game = scene.games[0]
    else:
        g = scene.graph
        start = g.ids[0]
        far = g.ids[int(np.argmax(np.where(np.isfinite(g.dist[0]), g.dist[0], -1)))]
        game = Game(f"made-up:{scan}", scan, "", start, "", (far,))
    return GameSet(f"house:{scan}", {scan: scene}, [game])


def test_every_scripted_lineup_plays_on_every_single_house(data_dir):
    scans = _scans(data_dir)
    assert len(scans) == 90
    t0 = time.time()
    played = 0
    for scan in scans:
        games = _one_game(data_dir, scan)
        for space in SPACES:
            for nav, asking, guide in LINEUPS:
                mode = "regular" if asking is None else "general"
                lineup = make_lineup(nav, "template", guide, asking)
                runner = BatchRunner(
                    lambda g=games, m=mode, s=space: raw_env(games=g, mode=m, action_space=s, max_steps=12),
                    lineup,
                    batch_size=2,
                )
                records = runner.run([(0, 0), (0, 1)])
                assert len(records) == 2, (scan, space, nav, asking)
                played += 2
    assert played == 90 * len(SPACES) * len(LINEUPS) * 2
    assert time.time() - t0 < 300, "keep this test fast"


def test_the_degree_five_house_plays_both_spaces(data_dir):
    """The house of the original crash: 7 navigator actions in both spaces, told apart by the env."""
    games = _one_game(data_dir, "8194nk5LbLH")
    assert games.max_degree == 5
    for space in SPACES:
        e = raw_env(games=games, mode="general", action_space=space)
        e.reset(seed=3)
        obs = e.observe("navigator")
        assert len(obs["action_mask"]) == 7 and obs["action_space"] == space
    with pytest.raises(ValueError, match="built for the 'turn' action space"):
        lineup = make_lineup("follower", asking="every:4", options={"navigator": {"action_space": "turn"}})
        BatchRunner(lambda: raw_env(games=games, mode="general"), lineup, batch_size=1).run([(0, 0)])
