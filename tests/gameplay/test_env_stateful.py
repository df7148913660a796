"""A stateful test of the game (Hypothesis's ``RuleBasedStateMachine``): the AEC env driven by any
sequence of legal and illegal actions, resets (mid-episode too) and seeds, on procedural houses, under
random rules (general or regular game-play, viewpoint or turn-based actions, question budgets and
costs, raising or :class:`~gameplay.env.TerminateIllegal` illegal moves).

The machine keeps its own model of the rules (gameplay/state.py's docstring) and checks after every
step:

- the turn order: ``agent_selection`` is the agent the model says (navigator; ASK, or regular mode's
  schedule, -> questioner -> guide -> navigator; STOP ends the episode, as do ``max_steps`` moves and
  a question past ``max_turns``);
- the mask admits exactly the legal moves (the model's own legality), every legal move is accepted,
  and every other action is refused: :class:`~gameplay.state.IllegalActionError` with nothing changed
  (raw env), or the end of the episode with ``illegal_reward`` (``TerminateIllegal``);

and at the end of every episode:

- the rewards sum to the metrics' progress: the team reward summed over the steps is GP (goal
  progress) plus ``success_bonus`` when it stopped within ``success_radius``, minus ``question_cost``
  per question (plus ``illegal_reward`` for an illegal end), and each agent's rewards as ``last()``
  shows them at its turns add up to the same total;
- the record replays to the same metrics: :func:`gameplay.record.gameplay_metrics` of its
  trajectory gives its metrics, its trajectory, steps, questions and transcript are the model's, and
  it survives JSON;
- the same seed gives the same game: a fresh env reset with the episode's seed and given the same
  actions plays the very same episode (record and rewards).

The normal suite plays at least :data:`MIN_GAMES` episodes to their end with every invariant checked.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
    run_state_machine_as_test,
)

from gameplay.env import env as make_env
from gameplay.env import raw_env
from gameplay.record import EpisodeRecord, gameplay_metrics
from gameplay.state import (
    ASK,
    FORWARD_CONE,
    STOP,
    T_ASK,
    T_DOWN,
    T_FORWARD,
    T_LEFT,
    T_RIGHT,
    T_STOP,
    T_UP,
    TURN_STEP,
    IllegalActionError,
)
from scenarios.features import SemanticFeatures
from scenarios.graph import wrap_angle
from scenarios.sets import load_game_set

#: Episodes played to their end, every invariant checked, in the normal suite (at least).
MIN_GAMES = 500
GAMES = load_game_set("procedural:5:3")
FEATURES = SemanticFeatures(GAMES.scenes)
PRINTABLE = "abcdefghijklmnopqrstuvwxyz ABC0123456789.,?!'-"

#: Episodes finished (all invariants checked) in this session.
FINISHED: list[int] = [0]


@st.composite
def rules(draw) -> tuple[dict, float | None]:
    """Game rules (GameConfig fields) and the illegal-move penalty (None: illegal moves raise)."""
    r = {
        "mode": draw(st.sampled_from(["general", "regular"])),
        "action_space": draw(st.sampled_from(["viewpoint", "viewpoint", "turn"])),
        "max_steps": draw(st.integers(1, 6)),
        "max_turns": draw(st.integers(1, 3)),
        "ask_every": draw(st.integers(1, 3)),
        "lookahead": draw(st.integers(1, 3)),
        "question_budget": draw(st.sampled_from([None, None, 0, 1, 2])),
        "question_cost": draw(st.sampled_from([0.0, 0.25, 1.0])),
        "success_bonus": draw(st.sampled_from([3.0, 0.5])),
        "success_radius": draw(st.sampled_from([3.0, 1.0])),
    }
    return r, draw(st.sampled_from([None, -2.0]))


class Model:
    """The rules, kept apart from the env: position, heading, steps, questions and whose turn it is."""

    def __init__(self, r: dict, game, scene):
        self.r, self.graph = r, scene.graph
        self.turn_based = r["action_space"] == "turn"
        self.pos = self.graph.idx(game.start)
        self.heading, self.elevation = float(game.start_heading), 0.0
        self.trajectory = [self.pos]
        self.steps = self.turns = 0
        self.asked_at = -1
        self.phase = "navigator"
        self.end = None  # "stop", "truncated" or "illegal"
        self.exchanges = 0  # answered questions
        if r["mode"] == "regular":
            self._auto_ask()

    # -------------------------------------------------------------- legality
    def within_budget(self) -> bool:
        b = self.r["question_budget"]
        return b is None or self.turns < b

    def can_ask(self) -> bool:
        return self.r["mode"] == "general" and self.asked_at != self.steps and self.within_budget()

    def forward_target(self) -> int:
        cand = self.graph.adj[self.pos]
        if not len(cand):
            return -1
        rel = np.abs(wrap_angle(self.graph.heading[self.pos, cand] - self.heading))
        k = int(np.argmin(rel))
        return int(cand[k]) if rel[k] <= FORWARD_CONE else -1

    def legal(self, n_actions: int) -> np.ndarray:
        mask = np.zeros(n_actions, dtype=bool)
        if not self.turn_based:
            mask[STOP], mask[ASK] = True, self.can_ask()
            mask[2 : 2 + len(self.graph.adj[self.pos])] = True
        else:
            mask[[T_LEFT, T_RIGHT, T_STOP]] = True
            mask[T_UP] = self.elevation < TURN_STEP - 1e-6
            mask[T_DOWN] = self.elevation > -TURN_STEP + 1e-6
            mask[T_FORWARD] = self.forward_target() >= 0
            mask[T_ASK] = self.can_ask()
        return mask

    # -------------------------------------------------------------- transitions
    def _exchange(self) -> None:
        if self.turns >= self.r["max_turns"]:
            self.phase, self.end = "done", "truncated"
            return
        self.turns += 1
        self.asked_at = self.steps
        self.phase = "questioner"

    def _auto_ask(self) -> None:
        if self.steps % self.r["ask_every"] == 0 and self.asked_at != self.steps and self.within_budget():
            self._exchange()

    def navigate(self, a: int) -> None:
        stop, ask = (T_STOP, T_ASK) if self.turn_based else (STOP, ASK)
        if a == stop:
            self.phase, self.end = "done", "stop"
            return
        if a == ask:
            self._exchange()
            return
        if not self.turn_based:
            self.pos = int(self.graph.adj[self.pos][a - 2])
            self.trajectory.append(self.pos)
        elif a == T_FORWARD:
            self.pos = self.forward_target()
            self.trajectory.append(self.pos)
        elif a in (T_LEFT, T_RIGHT):
            self.heading = float(wrap_angle(self.heading + (TURN_STEP if a == T_RIGHT else -TURN_STEP)))
        else:
            self.elevation += TURN_STEP if a == T_UP else -TURN_STEP
        self.steps += 1
        if self.steps >= self.r["max_steps"]:
            self.phase, self.end = "done", "truncated"
        elif self.r["mode"] == "regular":
            self._auto_ask()

    def speak(self) -> None:
        if self.phase == "questioner":
            self.phase = "guide"
        else:
            self.phase, self.exchanges = "navigator", self.exchanges + 1


class GameMachine(RuleBasedStateMachine):
    """One env under one set of rules; episodes started by seeded resets."""

    @initialize(cfg=rules(), seed=st.integers(0, 2**31 - 1))
    def start(self, cfg, seed):
        self.r, self.illegal = cfg
        kw = dict(games=GAMES, features=FEATURES, **self.r)
        self.env = raw_env(**kw) if self.illegal is None else make_env(illegal_reward=self.illegal, **kw)
        self.base = self.env.unwrapped
        self.n_actions = self.base.config.n_actions
        self.replayer = None
        self._reset(seed)

    # -------------------------------------------------------------- episodes
    def _reset(self, seed: int) -> None:
        self.env.reset(seed=seed)
        game = GAMES.games[int(np.random.default_rng(seed).integers(len(GAMES.games)))]
        assert self.base.game.game.game_id == game.game_id, "the seed draws the game"
        self.seed, self.game = seed, game
        self.model = Model(self.r, game, GAMES.scene(game))
        self.actions: list = []  # what was played, for the replay
        self.team = 0.0  # the team reward summed over the steps
        self.seen = dict.fromkeys(self.base.possible_agents, 0.0)  # rewards each agent saw in last()
        self.live = True

    @precondition(lambda self: not self.live)
    @rule(seed=st.integers(0, 2**31 - 1))
    def new_episode(self, seed):
        self._reset(seed)

    @precondition(lambda self: self.live and len(self.actions) >= 2)
    @rule(seed=st.integers(0, 2**31 - 1), now=st.integers(0, 3))
    def reset_mid_episode(self, seed, now):
        if now == 0:  # one time in four: most episodes are played to their end
            self._reset(seed)

    def _step(self, action) -> None:
        """Step the acting agent (the model advanced by the caller), noting its rewards as last() shows."""
        agent = self.base.agent_selection
        before = self.base._cumulative_rewards[agent]
        self.env.step(action)
        self.seen[agent] += before
        self.actions.append(action)
        self.team += self.base.rewards[agent]

    # -------------------------------------------------------------- navigator
    @precondition(lambda self: self.live and self.model.phase == "navigator")
    @rule(data=st.data())
    def legal_move(self, data):
        mask = self.env.observe("navigator")["action_mask"]
        a = data.draw(st.sampled_from(np.flatnonzero(mask).tolist()))
        self.model.navigate(a)
        self._step(a)
        self._after_step()

    @precondition(lambda self: self.live and self.model.phase == "navigator")
    @rule(a=st.one_of(st.integers(-2, 20), st.sampled_from(["x", "", None, 1.5, True, [1]])))
    def illegal_move(self, a):
        legal = self.model.legal(self.n_actions)
        wrapped = self.illegal is not None
        in_space = isinstance(a, int) and 0 <= a < self.n_actions  # a bool is an int to Discrete
        if wrapped:
            if in_space and legal[int(a)]:
                return  # a legal move: legal_move's business
            if not in_space:  # refused by the bounds check; nothing changes
                with pytest.raises(AssertionError, match="not in action space"):
                    self.env.step(a)
                return
            self._step(a)  # masked: the episode ends with the penalty
            self.model.phase, self.model.end = "done", "illegal"
            self._after_step()
            return
        try:
            as_int = int(a)  # the raw env takes what int() takes (True, 1.5, "2")
        except (TypeError, ValueError):
            as_int = None
        if as_int is not None and 0 <= as_int < self.n_actions and legal[as_int]:
            return
        snapshot = self._snapshot()
        with pytest.raises(IllegalActionError):
            self.env.step(a)
        assert self._snapshot() == snapshot, "an illegal action changed the game"

    # -------------------------------------------------------------- questioner, guide
    @precondition(lambda self: self.live and self.model.phase in ("questioner", "guide"))
    @rule(text=st.text(PRINTABLE, max_size=30))
    def speak(self, text):
        self.model.speak()
        self._step(text)
        self._after_step()

    @precondition(lambda self: self.live and self.model.phase in ("questioner", "guide"))
    @rule(bad=st.sampled_from([3, None, b"bytes", "\x00", "\x1b[0m", "x" * 600, "caf\u00e9"]))
    def bad_utterance(self, bad):
        snapshot = self._snapshot()
        error = IllegalActionError if self.illegal is None else AssertionError  # the bounds check first
        with pytest.raises(error):
            self.env.step(bad)
        assert self._snapshot() == snapshot, "a refused utterance changed the game"

    # -------------------------------------------------------------- invariants
    def _snapshot(self):
        st_ = self.base.game
        return (
            self.base.agent_selection,
            st_.pos,
            st_.steps,
            st_.turns,
            st_.phase,
            len(st_.transcript),
            st_.total_reward,
            tuple(self.base._cumulative_rewards.values()),
        )

    @invariant()
    def turn_order_and_mask(self):
        if not self.live:
            return
        assert self.base.agent_selection == self.model.phase, (self.base.agent_selection, self.model.phase)
        st_ = self.base.game
        assert (st_.pos, st_.steps, st_.turns) == (self.model.pos, self.model.steps, self.model.turns)
        if self.model.phase == "navigator":
            mask = self.env.observe("navigator")["action_mask"]
            assert mask.dtype == np.int8 and mask.shape == (self.n_actions,)
            assert (mask.astype(bool) == self.model.legal(self.n_actions)).all(), "the mask is not the rules'"

    def _after_step(self) -> None:
        if self.model.phase != "done":
            return
        b = self.base
        assert b.game.done and all(b.terminations[a] or b.truncations[a] for a in b.agents)
        end = self.model.end
        assert all(b.terminations[a] == (end in ("stop", "illegal")) for a in b.agents)
        assert all(b.truncations[a] == (end == "truncated") for a in b.agents)
        record = b.infos[b.agent_selection]["record"]
        while b.agents:  # every agent sees the end, then steps None
            agent = b.agent_selection
            _, reward, term, trunc, info = self.env.last()
            assert (term or trunc) and info["record"] is record
            self.seen[agent] += reward
            self.env.step(None)
        self._check_episode(record)
        self.live = False
        FINISHED[0] += 1

    def _check_episode(self, rec: EpisodeRecord) -> None:
        m, r, model = rec.metrics, self.r, self.model
        scene = GAMES.scene(self.game)
        # the record is the model's episode
        assert rec.trajectory == [scene.graph.ids[i] for i in model.trajectory]
        assert m["steps"] == model.steps and m["questions"] == model.turns == len(rec.ask_steps)
        assert [u.speaker for u in rec.transcript] == ["questioner", "guide"] * model.exchanges + (
            ["questioner"] if len(rec.transcript) % 2 else []
        )
        assert rec.terminated == (model.end in ("stop", "illegal")) and rec.truncated == (
            model.end == "truncated"
        )
        # the rewards sum to the metrics' progress
        bonus = r["success_bonus"] if model.end == "stop" and m["nav_error"] < r["success_radius"] else 0.0
        expect = m["gp"] + bonus - r["question_cost"] * m["questions"]
        assert math.isclose(m["reward"], expect, abs_tol=1e-9), (m["reward"], expect)
        penalty = self.illegal if model.end == "illegal" else 0.0
        assert math.isclose(self.team, m["reward"] + penalty, abs_tol=1e-9), (self.team, m["reward"], penalty)
        for agent, total in self.seen.items():
            assert math.isclose(total, self.team, abs_tol=1e-9), (agent, total, self.team)
        # the record replays to the same metrics
        again = gameplay_metrics(scene.graph, rec.trajectory, self.game.end_panos, r["success_radius"])
        for k, v in again.items():
            assert math.isclose(m[k], v, rel_tol=1e-12, abs_tol=1e-12), (k, m[k], v)
        assert EpisodeRecord.from_dict(json.loads(rec.to_json())).to_dict() == rec.to_dict()
        # the same seed gives the same game
        self._replay(rec)

    def _replay(self, rec: EpisodeRecord) -> None:
        if self.replayer is None:
            self.replayer = raw_env(games=GAMES, features=FEATURES, **self.r)
        e = self.replayer
        e.reset(seed=self.seed)
        total = 0.0
        for a in self.actions:
            if e.game.done:
                break
            if self.illegal is not None and e.agent_selection == "navigator":
                mask = e.game.action_mask()
                if not (isinstance(a, int) and 0 <= a < len(mask) and mask[int(a)]):
                    e.game.end_illegal()  # as TerminateIllegal plays it
                    total += self.illegal
                    break
            e.step(a)
            total += e.rewards["navigator"]  # the team's reward of the step (every agent's)
        again = e.game.record(self.seed)
        assert again.to_dict() == rec.to_dict(), "the same seed and actions gave another game"
        assert math.isclose(total, self.team, abs_tol=1e-9)


@pytest.mark.parametrize(
    "examples, steps",
    [pytest.param(100, 50, id="normal"), pytest.param(1200, 80, id="slow", marks=pytest.mark.slow)],
)
def test_env_state_machine(examples, steps):
    """Runs of the machine until at least MIN_GAMES (slow: ten times as many) episodes have ended (how
    long Hypothesis makes each run varies, so the number of runs does too)."""
    want = MIN_GAMES if examples < 1000 else 10 * MIN_GAMES
    before, rounds = FINISHED[0], 0
    while FINISHED[0] - before < want and rounds < 10:
        run_state_machine_as_test(
            GameMachine,
            settings=settings(
                max_examples=examples,
                stateful_step_count=steps,
                deadline=None,
                database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
            ),
        )
        rounds += 1
    played = FINISHED[0] - before
    print(f"stateful env test: {played} episodes played to their end, every invariant checked")
    assert played >= want, played


# ----------------------------------------------------------------------------- found by the machine
def test_an_illegal_action_keeps_the_rewards_not_yet_seen():
    """The raw env zeroed the acting agent's accumulated reward before the rules refused its action:
    a caller that caught IllegalActionError and acted again lost the reward of the steps before."""
    e = raw_env(games=GAMES, features=FEATURES, mode="regular", question_cost=0.25, ask_every=4)
    e.reset(seed=0)
    e.step("where?")
    e.step("go ahead")
    assert e.agent_selection == "navigator" and e._cumulative_rewards["navigator"] == -0.25
    with pytest.raises(IllegalActionError):
        e.step(1)  # ASK is masked in regular mode
    assert e._cumulative_rewards["navigator"] == -0.25, "the refused action wiped the reward"
    assert e.last()[1] == -0.25


def test_terminate_illegal_takes_a_bool_as_the_int_it_is():
    """TerminateIllegal indexed the mask with the action itself: ``True`` (which the action space
    accepts) became numpy boolean indexing and a ValueError; it is action 1 (ASK), as the rules play it."""
    e = make_env(games=GAMES, features=FEATURES, illegal_reward=-2.0, mode="regular")
    e.reset(seed=0)
    e.step("where?")
    e.step("go ahead")
    e.step(True)  # ASK, masked in regular mode: the episode ends with the penalty
    assert all(e.unwrapped.terminations.values()) and e.unwrapped.rewards["navigator"] == -2.0
    e = make_env(games=GAMES, features=FEATURES, illegal_reward=-2.0, mode="general")
    e.reset(seed=0)
    e.step(True)  # ASK, legal in general mode
    assert e.agent_selection == "questioner"
