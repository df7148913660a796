"""One :class:`gameplay.observe.Observer` serving many bare games at once (as the fine-tuning trainer's
lockstep rollouts use it) shows each game what an observer of its own shows, even where two games stand
on the same node index with the same heading (the same house and another target, or another house)."""

from __future__ import annotations

import dataclasses

import numpy as np

from gameplay.observe import Observer
from gameplay.state import GameConfig, GameState
from scenarios.features import SemanticFeatures
from scenarios.sets import load_game_set


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        np.array_equal(a[k], b[k]) if isinstance(a[k], np.ndarray) else a[k] == b[k] for k in a
    )


def test_a_shared_observer_keeps_games_apart():
    games = load_game_set("procedural:3:5")
    features = SemanticFeatures(games.scenes)
    config = GameConfig(mode="regular", max_steps=8, max_degree=games.max_degree)
    a = games.games[0]
    other_house = next(g for g in games.games if g.scan != a.scan)
    twin = a.start.replace(a.scan.removeprefix("proc-"), other_house.scan.removeprefix("proc-"))
    placed = [
        a,
        dataclasses.replace(next(g for g in games.games[1:] if g.scan == a.scan and g.target != a.target),
                            start=a.start, start_heading=a.start_heading),  # same node, another goal
        dataclasses.replace(other_house, start=twin, start_heading=a.start_heading),  # another house
    ]  # fmt: skip
    states = [GameState(games.scene(g), g, config, features) for g in placed]
    assert len({(s.pos, s.heading) for s in states}) == 1  # the cases a wrong cache key would mix up
    shared, own = Observer(features, config), [Observer(features, config) for _ in states]
    checked = 0
    while not all(s.done for s in states):
        for st, mine in zip(states, own):
            if st.done:
                continue
            agent = st.current
            assert _same(shared.observe(st, agent), mine.observe(st, agent)), (st.game.game_id, agent)
            checked += 1
            st.apply(int(st.oracle_action()) if agent == "navigator" else "Where now?")
    assert checked > 20
