"""The env's fast paths give what the plain code gives, bit for bit: the per-game metrics
(:class:`~gameplay.record.GoalMetrics` against :func:`~gameplay.record.gameplay_metrics`), the guide's
look-ahead assembled from its per-viewpoint plan (against the step-by-step construction it replaced)
and the wrappers' shortcuts (against PettingZoo's own checks). No timings here: ``make bench`` reports
the speed (``bench.bench_gameplay``)."""

from __future__ import annotations

import json
import math
import random

import numpy as np
import pytest
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseWrapper

from gameplay.env import env, raw_env
from gameplay.lookahead import edge_info
from gameplay.record import GoalMetrics, gameplay_metrics
from gameplay.state import GameConfig, GameState, turn_word
from gameplay.wrappers import FastAssertOutOfBounds, FastOrderEnforcing, in_space
from scenarios.graph import wrap_angle
from scenarios.sets import load_game_set

GAMES = load_game_set("procedural:4:3")


def _walk(graph, start: int, steps: int, rng: random.Random, stay: float = 0.0) -> list[int]:
    q = [start]
    for _ in range(steps):
        q.append(q[-1] if rng.random() < stay else int(rng.choice(graph.adj[q[-1]])))
    return q


@pytest.mark.parametrize("radius", [3.0, 0.5])
def test_goal_metrics_are_gameplay_metrics_bit_for_bit(radius):
    rng = random.Random(0)
    for game in GAMES.games:
        graph = GAMES.scene(game).graph
        start = graph.idx(game.start)
        ends = np.array([graph.idx(v) for v in game.end_panos], dtype=np.int64)
        scorer = GoalMetrics(graph, start, ends)
        # short and long walks: numpy's sums (pairwise from 8 numbers) and DTW rows (vectorised past 40)
        for n in [0, 1, 2, 5, 6, 7, 8, 9, 15, 39, 40, 41, 45, 90]:
            for stay in (0.0, 0.3):
                q = _walk(graph, start, n, rng, stay)
                got, want = scorer.metrics(q, radius), gameplay_metrics(graph, q, ends, radius)
                assert list(got) == list(want)
                assert all(got[k] == want[k] or (math.isnan(got[k]) and math.isnan(want[k])) for k in want), (
                    n,
                    got,
                    want,
                )
        elsewhere = _walk(graph, int(graph.adj[start][0]), 4, rng)  # not from the start: computed anew
        assert scorer.metrics(elsewhere, radius) == gameplay_metrics(graph, elsewhere, ends, radius)


def _reference_steps(st: GameState) -> list[dict]:
    """The look-ahead as GameState.lookahead_steps built it step by step before the plans."""
    g = st.graph
    path = g.shortest_path_idx(st.pos, int(st.goal_near[st.pos]))[: st.config.lookahead + 1]
    steps, heading = [], st.heading
    for a, b in zip(path[:-1], path[1:]):
        h, static = edge_info(st.scene, a, b)
        rel = float(wrap_angle(h - heading))
        step = {"viewpoint": static[0], "turn": turn_word(rel), "rel_heading": round(rel, 4)}
        step.update(static[1])
        step["in_goal"] = bool(st.in_goal[b])
        steps.append(step)
        heading = h
    return steps


def _reference_text(st: GameState, steps: list[dict]) -> str:
    here = {
        "room": st.scene.room_name(st.viewpoint),
        "in_goal": bool(st.in_goal[st.pos]),
        "distance_to_goal": round(float(st.goal_dist[st.pos]), 3),
    }
    return json.dumps({"here": here, "steps": steps}, separators=(",", ":"))


@pytest.mark.parametrize("lookahead", [1, 3, 5])
def test_guide_lookahead_from_plans_is_the_step_by_step_one(lookahead):
    from gameplay.observe import Observer
    from scenarios.features import SemanticFeatures

    config = GameConfig(mode="general", lookahead=lookahead, max_degree=GAMES.max_degree)
    observer = Observer(SemanticFeatures(GAMES.scenes), config)
    rng = random.Random(lookahead)
    checked = 0
    for game in GAMES.games:
        st = GameState(GAMES.scene(game), game, config)
        for pos in range(len(st.graph)):
            if not np.isfinite(st.goal_dist[pos]):
                continue
            st.pos = pos
            for heading in (0.0, rng.uniform(-math.pi, math.pi), float(st.graph.heading[pos, pos - 1])):
                st.heading = heading
                steps = _reference_steps(st)
                assert st.lookahead_steps() == steps
                assert st.guide_path_text() == _reference_text(st, steps) == st.guide_path_text(steps)
                num, text = observer._guide_numbers(st)
                want = np.zeros((lookahead, 5), dtype=np.float32)
                for k, s in enumerate(steps):
                    dz = {"up": 1.0, "down": -1.0}.get(s["stairs"], 0.0)
                    want[k] = (s["rel_heading"], dz, s["distance"], float(s["in_goal"]), 1.0)
                assert num.tobytes() == want.tobytes() and not num.flags.writeable
                assert text == _reference_text(st, steps)
                checked += 1
    assert checked > 100
    st.lookahead_steps()[0]["turn"] = "changed"  # callers get their own dicts
    assert st.lookahead_steps()[0]["turn"] != "changed"


def test_in_space_agrees_with_contains():
    discrete, shifted = spaces.Discrete(7), spaces.Discrete(3, start=-1)
    text = spaces.Text(5, min_length=1, charset="abc ")
    values = [
        0,
        1,
        6,
        7,
        -1,
        2**70,
        -(2**70),
        True,
        False,
        np.int64(3),
        np.int8(9),
        np.array(2),
        2.0,
        None,
        "a",
    ]
    for space in (discrete, shifted):
        for v in values:
            assert in_space(space, v) == space.contains(v), (space, v)
    for v in ["", "a", "abc", "abcab", "abcabc", "abd", "a\n", 3, None, b"ab"]:
        assert in_space(text, v) == text.contains(v), v
    box = spaces.Box(0, 1, (2,))
    assert in_space(box, np.array([0.5, 0.5], dtype=np.float32)) and not in_space(box, np.array([2.0, 0.0]))


def test_wrappers_refuse_and_check_as_pettingzoo_does():
    e = env(games=GAMES)
    with pytest.raises(AttributeError, match="agent_selection cannot be accessed before reset"):
        e.last()
    with pytest.raises(Exception, match="reset"):
        e.observe("navigator")
    with pytest.raises(Exception, match="reset"):
        e.agent_iter()
    e.reset(seed=0)
    with pytest.raises(AssertionError, match="action is not in action space"):
        e.step(99)
    with pytest.raises(AssertionError, match="action is not in action space"):
        e.step("left")
    it = iter(e.agent_iter())
    assert next(it) == "navigator"
    with pytest.raises(AssertionError, match="need to call step"):
        next(it)


class _Marked(BaseWrapper):
    """A wrapper that changes observations: the fast wrappers must not step over it."""

    def observe(self, agent):
        return {**self.env.observe(agent), "marked": True}


def test_a_wrapper_that_changes_observations_is_not_skipped():
    e = FastOrderEnforcing(FastAssertOutOfBounds(_Marked(raw_env(games=GAMES))))
    e.reset(seed=0)
    assert e.last()[0]["marked"] and e.observe("navigator")["marked"]
    plain = env(games=GAMES)
    plain.reset(seed=0)
    assert "marked" not in plain.last()[0]
