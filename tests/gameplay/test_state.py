"""The rules of the game (gameplay.state), on a hand-built house with known distances."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gameplay.state import (
    ASK,
    STOP,
    T_ASK,
    T_DOWN,
    T_FORWARD,
    T_LEFT,
    T_RIGHT,
    T_STOP,
    T_UP,
    GameConfig,
    GameState,
    IllegalActionError,
    turn_word,
)
from scenarios.graph import NavGraph
from scenarios.scene import Game, Scene


def line_house() -> Scene:
    """a - b - c - d - e along +y, 2 m apart, plus a side room f east of b; goal region = {d, e}."""
    ids = ["a", "b", "c", "d", "e", "f"]
    pos = np.array([[0, 0, 0], [0, 2, 0], [0, 4, 0], [0, 6, 0], [0, 8, 0], [2, 2, 0]], dtype=float)
    graph = NavGraph("line", ids, pos, [(0, 1), (1, 2), (2, 3), (3, 4), (1, 5)])
    region_of = {"a": "0", "b": "0", "c": "1", "d": "2", "e": "2", "f": "3"}
    labels = {"0": "hallway", "1": "kitchen", "2": "bathroom", "3": "closet"}
    objects = {"1": ("fridge",), "2": ("towel", "sink"), "3": ()}
    tags = [[() for _ in range(36)] for _ in ids]
    game = Game("t:0", "line", "towel", "a", "2", ("d", "e"))
    return Scene("line", graph, region_of, labels, objects, tags, [game], kind="procedural")


def new(mode: str = "general", **kw) -> GameState:
    scene = line_house()
    cfg = GameConfig(mode=mode, max_degree=3, **kw)
    return GameState(scene, scene.games[0], cfg)


def move_to(st: GameState, vp: str) -> int:
    """The viewpoint-selection action that moves to ``vp``."""
    cand = [st.graph.ids[k] for k in st.candidates()]
    return 2 + cand.index(vp)


def answer(st: GameState, q: str = "where?", a: str = "go straight") -> None:
    assert st.current == "questioner"
    st.apply(q)
    assert st.current == "guide"
    st.apply(a)


def test_general_mode_ask_goes_questioner_guide_navigator():
    st = new()
    assert st.current == "navigator" and st.action_mask()[ASK] == 1
    st.apply(ASK)
    answer(st)
    assert st.current == "navigator"
    assert st.action_mask()[ASK] == 0, "at most one exchange per navigation step"
    st.apply(move_to(st, "b"))
    assert st.action_mask()[ASK] == 1
    assert [u.speaker for u in st.transcript] == ["questioner", "guide"]
    assert st.dialog_text == "Q: where?\nA: go straight\n"
    assert st.ask_steps == [0]


def test_regular_mode_asks_every_k_steps_and_masks_ask():
    st = new("regular", ask_every=2, max_steps=10)
    path = ["b", "c", "b", "c", "b"]
    for vp in path:
        if st.current == "questioner":
            answer(st)
        assert st.action_mask()[ASK] == 0
        st.apply(move_to(st, vp))
    assert st.ask_steps == [0, 2, 4]


def test_rewards_are_distance_reduction_bonus_and_question_cost():
    st = new(question_cost=0.5, success_bonus=3.0)
    assert st.apply(ASK) == -0.5
    answer(st)
    assert st.apply(move_to(st, "b")) == pytest.approx(2.0)
    assert st.apply(move_to(st, "f")) == pytest.approx(-2.0)
    assert st.apply(move_to(st, "b")) == pytest.approx(2.0)
    st.apply(move_to(st, "c"))
    assert st.apply(STOP) == pytest.approx(3.0)  # 2 m from d: within the 3 m success radius
    assert st.terminated and st.done
    rec = st.record(seed=7)
    assert rec.metrics["sr"] == 1.0 and rec.metrics["gp"] == pytest.approx(4.0)
    assert rec.metrics["questions"] == 1 and rec.metrics["steps"] == 4
    assert rec.trajectory == ["a", "b", "f", "b", "c"]


def test_regular_mode_charges_each_question():
    st = new("regular", ask_every=2, question_cost=0.5)
    assert st.apply("where?") == -0.5, "the opening question's cost comes with the first action"
    st.apply("go straight")
    assert st.apply(move_to(st, "b")) == pytest.approx(2.0)
    assert st.apply(move_to(st, "c")) == pytest.approx(2.0 - 0.5), (
        "the move that triggers a question pays for it"
    )
    answer(st)
    assert st.total_reward == pytest.approx(4.0 - 1.0)


def test_stop_far_from_goal_gets_no_bonus():
    st = new()
    assert st.apply(STOP) == 0.0
    assert st.record().metrics["sr"] == 0.0


def test_max_steps_truncates():
    st = new(max_steps=3)
    for vp in ["b", "a", "b"]:
        st.apply(move_to(st, vp))
    assert st.truncated and not st.terminated and st.done


def test_max_turns_truncates_when_a_question_would_start_a_new_turn():
    st = new(max_turns=2)
    for vp in ["b", "c"]:
        st.apply(ASK)
        answer(st)
        st.apply(move_to(st, vp))
    assert not st.done
    st.apply(ASK)
    assert st.truncated and st.turns == 2


def test_illegal_actions_raise_clear_errors():
    st = new()
    with pytest.raises(IllegalActionError, match="navigator: action 4"):
        st.apply(4)  # 'a' has one neighbour: action 3 and up are masked
    with pytest.raises(IllegalActionError, match="integer action"):
        st.apply("left")
    st.apply(ASK)
    with pytest.raises(IllegalActionError, match="questioner: expected a text action"):
        st.apply(3)
    with pytest.raises(IllegalActionError, match="non-printable"):
        st.apply("où?")
    with pytest.raises(IllegalActionError, match="exceeds max_utterance"):
        st.apply("x" * 513)
    st = new("regular")
    st.apply("q")
    st.apply("a")
    with pytest.raises(IllegalActionError, match="ASK"):
        st.apply(ASK)


def test_oracle_action_reaches_goal_in_both_action_spaces():
    for space in ("viewpoint", "turn"):
        st = new(action_space=space, max_steps=80)
        while not st.done:
            st.apply(st.oracle_action())
        rec = st.record()
        assert st.terminated and rec.metrics["sr"] == 1.0 and rec.trajectory[-1] == "d"
        assert rec.metrics["spl"] == pytest.approx(1.0)


def test_turn_based_actions_change_heading_elevation_and_move_forward():
    st = new(action_space="turn")
    assert st.heading == 0.0  # facing +y: b is straight ahead
    mask = st.action_mask()
    assert mask[T_FORWARD] == 1 and mask[T_UP] == 1 and mask[T_DOWN] == 1 and mask[T_ASK] == 1
    st.apply(T_UP)
    assert st.elevation == pytest.approx(math.pi / 6) and st.action_mask()[T_UP] == 0
    st.apply(T_DOWN)
    st.apply(T_FORWARD)
    assert st.viewpoint == "b"
    assert st.graph.ids[st.forward_target()] == "c"
    st.apply(T_RIGHT)
    st.apply(T_RIGHT)  # heading 60 deg: c is 60 deg off (outside the 30 deg cone), f 30 deg (inside)
    assert st.graph.ids[st.forward_target()] == "f"
    st.apply(T_RIGHT)
    st.apply(T_FORWARD)
    assert st.viewpoint == "f"
    st.apply(T_LEFT)
    assert st.heading == pytest.approx(math.pi / 3)
    st.apply(T_STOP)
    assert st.terminated


def test_guide_lookahead_follows_shortest_path():
    st = new(lookahead=2)
    steps = st.lookahead_steps()
    assert [s["viewpoint"] for s in steps] == ["b", "c"]
    assert steps[0]["turn"] == "straight" and steps[1]["room"] == "kitchen"
    assert steps[1]["objects"] == ["fridge"] and not steps[1]["in_goal"]
    st.apply(move_to(st, "b"))
    st.apply(move_to(st, "f"))  # now facing east: the way back to b is behind
    steps = st.lookahead_steps()
    assert steps[0]["turn"] == "around" and steps[1]["turn"] == "right"  # facing west, north is right
    st = new(lookahead=5)
    steps = st.lookahead_steps()
    assert [s["viewpoint"] for s in steps] == ["b", "c", "d"] and steps[-1]["in_goal"]


def test_turn_words():
    assert turn_word(0.1) == "straight"
    assert turn_word(math.radians(45)) == "slightly right"
    assert turn_word(math.radians(-90)) == "left"
    assert turn_word(math.radians(170)) == "around"


def test_config_validation():
    with pytest.raises(ValueError, match="mode"):
        GameConfig(mode="free")
    with pytest.raises(ValueError, match="action_space"):
        GameConfig(action_space="teleport")
    with pytest.raises(ValueError, match="lookahead"):
        GameConfig(lookahead=0)


def test_action_toward_the_next_hop_is_the_oracle_in_viewpoint_selection():
    st = new(max_steps=80)
    while not st.done:
        hop = int(st.graph.next_hop[st.pos, st.goal_near[st.pos]]) if not st.in_goal[st.pos] else st.pos
        assert st.action_toward(hop) == st.oracle_action()
        st.apply(st.oracle_action())
    with pytest.raises(ValueError, match="not a neighbour"):
        new().action_toward(4)  # e is not next to a


@pytest.mark.parametrize("turns", [0, 2, 5, 9])
def test_action_toward_reaches_every_neighbour_turn_based(turns):
    g = line_house().graph
    for a in range(len(g)):
        for b in map(int, g.adj[a]):
            st = new(action_space="turn", max_steps=80)
            st.pos, st.heading = a, (turns * math.pi / 6) % (2 * math.pi)
            for _ in range(14):  # at most 6 turns, 1 level, 1 forward
                act = st.action_toward(b)
                st.apply(act)
                if act == T_FORWARD:
                    break
            assert st.pos == b, (g.ids[a], g.ids[b], turns)
    assert new(action_space="turn").action_toward(0) == T_STOP
