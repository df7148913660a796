"""The rules of the CVDN game, as a plain state class (no PettingZoo here; :mod:`gameplay.env` adapts it).

One episode is one game: a Navigator moves over the house's navigation graph toward the goal region
that contains the target object; when it asks (general game-play) or every ``ask_every`` navigation
steps (regular game-play, as RMM), the Questioner phrases a question and the Guide answers from the
next ``lookahead`` steps of the shortest path. Turn order is conditional::

    navigator --ASK--> questioner --question--> guide --answer--> navigator
    navigator --move/turn--> navigator (or questioner, when regular mode's schedule says so)
    navigator --STOP--> episode over (termination)

A *turn* is one question exchange plus the navigation that follows it. The episode is truncated when
the navigator has taken ``max_steps`` navigation actions, or when a question would start turn
``max_turns + 1``. At most one exchange happens per navigation step (ASK is masked right after one).

Rewards are shared by the team: the reduction of shortest-path distance to the closest goal
viewpoint at each move, ``success_bonus`` on stopping within ``success_radius`` metres of it, and
``-question_cost`` for each question.

With ``guide_blind`` (off by default) the guide is not told where the navigator is: each answer takes
the guide two steps, ``locate`` (its action is the id of the viewpoint it believes the navigator is
at) and ``answer`` (as sighted, from the look-ahead of that belief), and each belief is scored
(:meth:`GameState.localization_error`). See docs/localization.md.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gameplay.lookahead import JSON, LookaheadPlan, make_plan, turn_word
from gameplay.metrics import localization_metrics
from gameplay.record import Belief, EpisodeRecord, GoalMetrics, Utterance
from scenarios.graph import wrap_angle
from scenarios.scene import Game, Scene

__all__ = [
    "AGENTS",
    "GameConfig",
    "GameState",
    "GameTables",
    "IllegalActionError",
    "VIEWPOINT",
    "TURN",
    "STOP",
    "ASK",
    "TURN_ACTIONS",
    "LOCATE",
    "ANSWER",
    "TAG_DIRECTIONS",
    "LookaheadPlan",
]

AGENTS = ("navigator", "questioner", "guide")
VIEWPOINT, TURN = "viewpoint", "turn"
REGULAR, GENERAL = "regular", "general"

#: Viewpoint selection: action 0 = STOP, 1 = ASK, 2 + k = move to the k-th candidate.
STOP, ASK = 0, 1
#: Turn-based: the low-level actions of the VLN simulators, then ASK.
TURN_ACTIONS = ("left", "right", "up", "down", "forward", "stop", "ask")
T_LEFT, T_RIGHT, T_UP, T_DOWN, T_FORWARD, T_STOP, T_ASK = range(7)
TURN_STEP = math.pi / 6  # 30 degrees per left/right/up/down
FORWARD_CONE = math.pi / 6 + 1e-6  # a neighbour is "in view" for forward within 30 degrees of the centre

PHASE_NAV, PHASE_QUESTION, PHASE_ANSWER, PHASE_DONE = "navigator", "questioner", "guide", "done"
#: The blind guide's two steps of an answer (``GameState.guide_step``; the guide observes it as ``phase``).
LOCATE, ANSWER = "locate", "answer"


class IllegalActionError(ValueError):
    """An action the rules do not allow; the message names the agent and the action."""


@dataclass(frozen=True)
class GameConfig:
    """Episode rules. ``mode`` is ``"regular"`` (RMM: the env asks every ``ask_every`` navigation steps,
    ASK masked for the navigator) or ``"general"`` (VISITRON: the navigator decides, through ASK)."""

    mode: str = GENERAL
    action_space: str = VIEWPOINT
    lookahead: int = 5
    ask_every: int = 4
    max_turns: int = 20
    max_steps: int | None = None
    "navigation actions before truncation (default 40 for viewpoint selection, 80 low-level actions turn-based)"
    question_budget: int | None = None
    "questions per episode: ASK is masked (and regular mode's schedule stops) once this many were asked; None = unlimited"
    question_cost: float = 0.0
    success_bonus: float = 3.0
    success_radius: float = 3.0
    max_degree: int = 13
    max_utterance: int = 512
    guide_blind: bool = False
    "the guide is not told where the navigator is: it locates it (a viewpoint id), then answers from there"

    def __post_init__(self) -> None:
        if self.mode not in (REGULAR, GENERAL):
            raise ValueError(f"GameConfig.mode must be 'regular' or 'general', not {self.mode!r}")
        if self.action_space not in (VIEWPOINT, TURN):
            raise ValueError(
                f"GameConfig.action_space must be 'viewpoint' or 'turn', not {self.action_space!r}"
            )
        if self.max_steps is None:  # RMM plays 80 low-level actions; 40 viewpoint moves cover CVDN paths
            object.__setattr__(self, "max_steps", 40 if self.action_space == VIEWPOINT else 80)
        for name in ("lookahead", "ask_every", "max_turns", "max_steps", "max_degree"):
            if getattr(self, name) < 1:
                raise ValueError(f"GameConfig.{name} must be >= 1, not {getattr(self, name)}")
        budget = self.question_budget
        if budget is not None and (isinstance(budget, bool) or not isinstance(budget, int) or budget < 0):
            raise ValueError(f"GameConfig.question_budget must be None or an integer >= 0, not {budget!r}")
        if not isinstance(self.guide_blind, (bool, np.bool_)):
            raise ValueError(f"GameConfig.guide_blind must be true or false, not {self.guide_blind!r}")

    @property
    def n_actions(self) -> int:
        return 2 + self.max_degree if self.action_space == VIEWPOINT else len(TURN_ACTIONS)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(cls.__dataclass_fields__)


@dataclass
class _HouseCache:
    """Per-scene arrays shared by all episodes in that house (candidates per viewpoint)."""

    adj: list[np.ndarray]
    feats: dict[int, np.ndarray] = field(default_factory=dict)


class GameTables:
    """Everything about one game that does not change during an episode: distances to the goal
    region and memoised masks and oracle actions. Shared by all episodes of that game."""

    def __init__(self, scene: Scene, game: Game, config: GameConfig):
        g = scene.graph
        self.goal_idx = np.array([g.idx(v) for v in game.end_panos], dtype=np.int64)
        if len(self.goal_idx) == 0:
            raise ValueError(f"game {game.game_id}: no goal viewpoints")
        d = g.dist[:, self.goal_idx]  # (N, G)
        self.goal_dist = d.min(axis=1)  # (N,) metres to the closest goal viewpoint
        self.goal_near = self.goal_idx[d.argmin(axis=1)]  # (N,) that viewpoint
        self.goal_dist_list: list[float] = self.goal_dist.tolist()
        self.in_goal = np.zeros(len(g), dtype=bool)
        self.in_goal[self.goal_idx] = True
        self.start = g.idx(game.start)
        if not np.isfinite(self.goal_dist[self.start]):
            raise ValueError(f"game {game.game_id}: the goal region is unreachable from start {game.start}")
        self.masks: dict[tuple, np.ndarray] = {}
        self.oracle: dict[tuple, int] = {}
        self.plans: dict[tuple[int, int], LookaheadPlan] = {}  # (viewpoint, lookahead) -> the guide's plan
        self._graph = g
        self._scorer: GoalMetrics | None = None

    @property
    def scorer(self) -> GoalMetrics:
        """The game's :class:`~gameplay.record.GoalMetrics` (built on the first record)."""
        if self._scorer is None:
            self._scorer = GoalMetrics(self._graph, self.start, self.goal_idx, self.goal_dist)
        return self._scorer


class GameState:
    """The state and rules of one episode. Create it (it starts reset), then ``apply(action)`` for
    whichever agent ``current`` names, until ``done``; ``reset()`` replays the same game."""

    def __init__(
        self,
        scene: Scene,
        game: Game,
        config: GameConfig,
        features: Any = None,
        tables: GameTables | None = None,
    ):
        self.scene = scene
        self.graph = scene.graph
        self.game = game
        self.config = config
        self.features = features
        t = tables if tables is not None else GameTables(scene, game, config)
        self.tables = t
        self.goal_idx, self.goal_dist, self.goal_near, self.in_goal = (
            t.goal_idx,
            t.goal_dist,
            t.goal_near,
            t.in_goal,
        )
        self.start = t.start
        self._masks, self._oracle, self._plans = t.masks, t.oracle, t.plans
        self.goal_dist_list: list[float] = t.goal_dist_list  # the same, as Python floats
        self.reset()

    # ------------------------------------------------------------------ lifecycle
    def reset(self) -> None:
        self.pos = self.start
        self.heading = float(self.game.start_heading)
        self.elevation = 0.0
        self.trajectory: list[int] = [self.start]
        self.steps = 0  # navigation actions taken (moves; in turn-based mode every low-level action)
        self.turns = 0  # question exchanges started
        self.transcript: list[Utterance] = []
        self.ask_steps: list[int] = []
        self.asked_at_step = -1
        self.question = ""
        self.dialog_text = ""
        self.terminated = False
        self.truncated = False
        self.last_reward = 0.0
        self.total_reward = 0.0
        self.phase = PHASE_NAV
        self.guide_step = LOCATE if self.config.guide_blind else ANSWER
        self.belief: int | None = None  # a blind guide's belief (node index) while it answers
        self.beliefs: list[Belief] = []
        self._answered_at = 1  # len(trajectory) at the last answer
        # the cost of regular mode's opening question is charged with the first action's reward
        self._carry = self._maybe_auto_ask()

    @property
    def current(self) -> str:
        """The agent whose move it is ("navigator", "questioner" or "guide"); ``"done"`` at the end."""
        return self.phase

    @property
    def done(self) -> bool:
        return self.phase == PHASE_DONE

    @property
    def viewpoint(self) -> str:
        return self.graph.ids[self.pos]

    @property
    def moves_since_answer(self) -> int:
        """Moves (changes of viewpoint) since the guide's last answer, or since the start."""
        return len(self.trajectory) - self._answered_at

    # ------------------------------------------------------------------ legality
    def candidates(self) -> np.ndarray:
        """Neighbour indices of the current viewpoint (the order of the viewpoint-selection actions)."""
        return self.graph.adj[self.pos]

    def can_ask(self) -> bool:
        return self.config.mode == GENERAL and self.asked_at_step != self.steps and self.within_budget()

    def within_budget(self) -> bool:
        """Whether the episode may still ask: fewer questions so far than ``question_budget``."""
        budget = self.config.question_budget
        return budget is None or self.turns < budget

    def action_mask(self) -> np.ndarray:
        """int8 mask over the navigator's actions (read-only; memoised per decision point)."""
        if self.config.action_space == VIEWPOINT:  # heading plays no part in viewpoint selection
            key = (self.pos, self.can_ask())
        else:
            key = (self.pos, self.heading, self.elevation, self.can_ask())
        mask = self._masks.get(key)
        if mask is None:
            mask = self._masks[key] = self._compute_mask()
            mask.flags.writeable = False
        return mask

    def _compute_mask(self) -> np.ndarray:
        cfg = self.config
        mask = np.zeros(cfg.n_actions, dtype=np.int8)
        if cfg.action_space == VIEWPOINT:
            mask[STOP] = 1
            mask[ASK] = self.can_ask()
            mask[2 : 2 + len(self.candidates())] = 1
        else:
            mask[[T_LEFT, T_RIGHT, T_STOP]] = 1
            mask[T_UP] = self.elevation < TURN_STEP - 1e-6
            mask[T_DOWN] = self.elevation > -TURN_STEP + 1e-6
            mask[T_FORWARD] = self.forward_target() >= 0
            mask[T_ASK] = self.can_ask()
        return mask

    def forward_target(self) -> int:
        """Turn-based FORWARD: the neighbour nearest the view centre within the forward cone, or -1."""
        return self._forward_from(self.heading)

    def oracle_action(self) -> int:
        """The navigator action that follows the shortest path to the closest goal viewpoint."""
        key = self.pos if self.config.action_space == VIEWPOINT else (self.pos, self.heading)
        a = self._oracle.get(key)
        if a is None:
            a = self._oracle[key] = self._compute_oracle_action()
        return a

    def action_toward(self, nxt: int) -> int:
        """The navigator action that brings it toward node ``nxt``, a neighbour or its own node (STOP):
        what teacher forcing of a fixed path (NDH, R2R) plays. In viewpoint selection it is the move to
        ``nxt`` (:meth:`oracle_action` when ``nxt`` is the next hop to the goal); turn-based, FORWARD
        once ``nxt`` is the forward target, else a look up or down to level the view, else the turn
        toward it."""
        g = self.graph
        viewpoint = self.config.action_space == VIEWPOINT
        if nxt == self.pos:
            return STOP if viewpoint else T_STOP
        if viewpoint:
            k = np.flatnonzero(self.candidates() == nxt)
            if len(k) == 0:
                raise ValueError(f"{self.game.game_id}: {g.ids[nxt]} is not a neighbour of {self.viewpoint}")
            return 2 + int(k[0])
        rel = float(wrap_angle(float(g.heading[self.pos, nxt]) - self.heading))
        if self.forward_target() == nxt:
            return T_FORWARD
        if abs(self.elevation) > 1e-6 and abs(rel) <= FORWARD_CONE:
            return T_DOWN if self.elevation > 0 else T_UP
        return T_RIGHT if rel > 0 else T_LEFT

    def _compute_oracle_action(self) -> int:
        g, cfg = self.graph, self.config
        if self.in_goal[self.pos] or self.goal_dist[self.pos] < 1e-9:
            return STOP if cfg.action_space == VIEWPOINT else T_STOP
        nxt = int(g.next_hop[self.pos, self.goal_near[self.pos]])
        if cfg.action_space == VIEWPOINT:
            return 2 + int(np.flatnonzero(self.candidates() == nxt)[0])
        # Turn-based: forward goes to the neighbour nearest the view centre, so the next hop may be
        # reachable from no heading. Plan over the 12 reachable headings: turn toward the one whose
        # forward target is the next hop; otherwise toward the reachable neighbour that gets closest
        # (strictly closer to the goal, so the walk cannot cycle).
        turns_to: dict[int, int] = {}
        for k in range(12):
            t = k if k <= 6 else k - 12  # signed number of 30-degree turns, + = right
            tgt = self._forward_from(self.heading + t * TURN_STEP)
            if tgt >= 0 and (tgt not in turns_to or abs(t) < abs(turns_to[tgt])):
                turns_to[tgt] = t
        if nxt in turns_to:
            t = turns_to[nxt]
        elif turns_to:
            here = self.goal_dist[self.pos]
            closer = [n for n in turns_to if self.goal_dist[n] < here - 1e-9] or list(turns_to)
            t = turns_to[
                min(closer, key=lambda n: (g.dist[self.pos, n] + self.goal_dist[n], abs(turns_to[n])))
            ]
        else:
            return T_STOP
        return T_FORWARD if t == 0 else (T_RIGHT if t > 0 else T_LEFT)

    def _forward_from(self, heading: float) -> int:
        """The FORWARD target if the navigator faced ``heading`` (radians), or -1."""
        cand = self.candidates()
        if len(cand) == 0:
            return -1
        rel = np.abs(wrap_angle(self.graph.heading[self.pos, cand] - heading))
        k = int(np.argmin(rel))
        return int(cand[k]) if rel[k] <= FORWARD_CONE else -1

    # ------------------------------------------------------------------ transitions
    def apply(self, action: Any) -> float:
        """Apply the current agent's action; returns the team reward of this step."""
        if self.done:
            raise IllegalActionError("the episode is over: reset() before acting")
        agent = self.phase
        if agent == PHASE_NAV:
            reward = self._navigate(action)
        elif agent == PHASE_QUESTION:
            self.question = self._utterance(agent, action)
            self.transcript.append(Utterance(self.steps, "questioner", self.question))
            self.phase = PHASE_ANSWER
            reward = 0.0
        elif self.guide_step == LOCATE:
            self._locate(action)
            reward = 0.0
        else:
            answer = self._utterance(agent, action)
            self.transcript.append(Utterance(self.steps, "guide", answer))
            self.dialog_text += f"Q: {self.question}\nA: {answer}\n"
            self.question = ""
            self.phase = PHASE_NAV
            self._answered_at = len(self.trajectory)
            if self.config.guide_blind:
                self.guide_step, self.belief = LOCATE, None
            reward = 0.0
        if self._carry:
            reward, self._carry = reward + self._carry, 0.0
        self.last_reward = reward
        self.total_reward += reward
        return reward

    def _locate(self, action: Any) -> None:
        """The blind guide's first step of an answer: the id of the viewpoint it believes the navigator
        is at (surrounding whitespace ignored). Anything else is an :class:`IllegalActionError`."""
        vid = self._utterance("guide", action).strip()
        idx = self.graph.index.get(vid)
        if idx is None:
            raise IllegalActionError(
                f"guide: belief {vid[:80]!r} is not a viewpoint of house {self.game.scan}: a blind guide "
                "first plays the id of the viewpoint it believes the navigator is at (obs['phase'] == 'locate')"
            )
        self.belief = idx
        self.beliefs.append(Belief(self.steps, vid, self.viewpoint, self.localization_error(idx)))
        self.guide_step = ANSWER

    def localization_error(self, believed: int) -> float:
        """LE of a belief (node index): the geodesic metres to the navigator's viewpoint; between
        viewpoints the graph does not connect, the straight-line metres."""
        d = float(self.graph.dist[believed, self.pos])
        if not math.isfinite(d):
            d = float(np.linalg.norm(self.graph.positions[believed] - self.graph.positions[self.pos]))
        return d

    def _utterance(self, agent: str, action: Any) -> str:
        if not isinstance(action, str):
            raise IllegalActionError(
                f"{agent}: expected a text action (str), got {type(action).__name__} {action!r}"
            )
        if len(action) > self.config.max_utterance:
            raise IllegalActionError(
                f"{agent}: utterance of {len(action)} characters exceeds max_utterance={self.config.max_utterance}"
            )
        bad = {c for c in action if c not in _PRINTABLE}
        if bad:
            raise IllegalActionError(
                f"{agent}: utterance contains non-printable characters {sorted(bad)!r}: {action!r}"
            )
        return action

    def _navigate(self, action: Any) -> float:
        cfg = self.config
        try:
            a = int(action)
        except (TypeError, ValueError):
            raise IllegalActionError(f"navigator: expected an integer action, got {action!r}") from None
        if not (0 <= a < cfg.n_actions) or not self.action_mask()[a]:
            raise IllegalActionError(
                f"navigator: action {action!r} ({self.action_name(a)}) is not legal here"
            )
        stop, ask = (STOP, ASK) if cfg.action_space == VIEWPOINT else (T_STOP, T_ASK)
        if a == stop:
            bonus = cfg.success_bonus if self.goal_dist_list[self.pos] < cfg.success_radius else 0.0
            self._end(terminated=True)
            return bonus
        if a == ask:
            return self._start_exchange()
        before = self.goal_dist_list[self.pos]
        if cfg.action_space == VIEWPOINT:
            nxt = int(self.candidates()[a - 2])
            self.heading = float(self.graph.heading[self.pos, nxt])
            self.elevation = 0.0
            self._move(nxt)
        elif a == T_FORWARD:
            self._move(self.forward_target())
        elif a in (T_LEFT, T_RIGHT):
            self.heading = float(wrap_angle(self.heading + (TURN_STEP if a == T_RIGHT else -TURN_STEP)))
        else:
            self.elevation += TURN_STEP if a == T_UP else -TURN_STEP
        self.steps += 1
        reward = before - self.goal_dist_list[self.pos]
        if self.steps >= cfg.max_steps:
            self._end(truncated=True)
        else:
            reward += self._maybe_auto_ask()
        return reward

    def _move(self, nxt: int) -> None:
        self.pos = nxt
        self.trajectory.append(nxt)

    def _maybe_auto_ask(self) -> float:
        """Regular game-play: the env starts an exchange every ``ask_every`` steps, including step 0;
        returns its (negative) cost."""
        if (
            self.config.mode == REGULAR
            and self.steps % self.config.ask_every == 0
            and self.asked_at_step != self.steps
            and self.within_budget()
        ):
            return self._start_exchange()
        return 0.0

    def _start_exchange(self) -> float:
        if self.turns >= self.config.max_turns:
            self._end(truncated=True)
            return 0.0
        self.turns += 1
        self.asked_at_step = self.steps
        self.ask_steps.append(self.steps)
        self.phase = PHASE_QUESTION
        return -self.config.question_cost

    def _end(self, terminated: bool = False, truncated: bool = False) -> None:
        self.terminated, self.truncated = terminated, truncated
        self.phase = PHASE_DONE

    def end_illegal(self) -> None:
        """End the episode on an illegal navigator action (terminated; where a wrapper, such as
        :class:`gameplay.env.TerminateIllegal` or ``navigator_env``'s ``illegal_reward``, plays an
        illegal action as the end of the game instead of raising :class:`IllegalActionError`)."""
        self._end(terminated=True)

    # ------------------------------------------------------------------ what agents see
    def relative_candidates(self) -> np.ndarray:
        """(max_degree, 4) float32: relative heading, relative elevation, distance (m), valid flag."""
        cache = _CAND_CACHE.setdefault(self.graph, {})
        base = cache.get((self.pos, self.config.max_degree))
        if base is None:  # absolute heading, elevation, distance, valid; per viewpoint, once
            g, cand = self.graph, self.candidates()
            base = np.zeros((self.config.max_degree, 4), dtype=np.float32)
            base[: len(cand), 0] = g.heading[self.pos, cand]
            base[: len(cand), 1] = g.elevation[self.pos, cand]
            base[: len(cand), 2] = g.dist[self.pos, cand]
            base[: len(cand), 3] = 1.0
            cache[(self.pos, self.config.max_degree)] = base
        out = base.copy()
        n = len(self.graph.adj[self.pos])
        rel = out[:n, 0]  # in place, float32 as (rel - heading + pi) % (2 pi) - pi would compute it
        rel -= self.heading
        rel += math.pi
        rel %= 2 * math.pi
        rel -= math.pi
        if self.elevation:
            out[:n, 1] -= self.elevation
        return out

    def tags_by_direction(self) -> str:
        """What the navigator sees, as text: object tags grouped by direction ("ahead", "left", ...)
        relative to the nearest of the 12 view headings to its heading. Cached per (viewpoint, heading)."""
        hq = int(round(self.heading / TURN_STEP)) % 12
        cache = _TAGS_CACHE.setdefault(self.graph, {})
        text = cache.get((self.pos, hq))
        if text is None:
            columns = cache.get(self.pos)  # the tags of each of the 12 headings, any elevation
            if columns is None:
                views = self.scene.view_tags[self.pos]
                columns = cache[self.pos] = [frozenset().union(*views[h::12]) for h in range(12)]
            parts = []
            for word, offsets in _WORD_OFFSETS:
                tags = set().union(*[columns[(hq + k) % 12] for k in offsets])
                if tags:
                    parts.append(f"{word}: {', '.join(sorted(tags))}")
            text = cache[(self.pos, hq)] = "; ".join(parts)
        return text

    def lookahead_steps(self) -> list[dict]:
        """The next ``lookahead`` steps of the shortest path to the closest goal viewpoint, as the guide
        sees them: viewpoint, turn from the previous heading, elevation change, distance, room, objects
        visible there, and whether it lies in the goal region."""
        plan = self.lookahead_plan()
        return plan.step_dicts(plan.first_rel(self.heading)) if plan.steps else []

    def lookahead_plan(self, pos: int | None = None) -> LookaheadPlan:
        """The heading-independent part of :meth:`lookahead_steps` and :meth:`guide_path_text` here, or
        from node ``pos`` (a blind guide's belief); memoised per viewpoint for the game."""
        pos = self.pos if pos is None else pos
        key = (pos, self.config.lookahead)
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plans[key] = self._make_plan(pos)
        return plan

    def _make_plan(self, pos: int) -> LookaheadPlan:
        goal = int(self.goal_near[pos])
        path = self.graph.shortest_path_idx(pos, goal)[: self.config.lookahead + 1]
        return make_plan(self.scene, list(path), self.in_goal, self._here(pos))

    def _here(self, pos: int | None = None) -> dict:
        pos = self.pos if pos is None else pos
        return {
            "room": self.scene.room_name(self.graph.ids[pos]),
            "in_goal": bool(self.in_goal[pos]),
            "distance_to_goal": round(float(self.goal_dist[pos]), 3),
        }

    def guide_path_text(self, steps: list[dict] | None = None) -> str:
        """The guide's look-ahead as JSON (a Text observation; see :meth:`lookahead_steps`)."""
        if steps is None:
            plan = self.lookahead_plan()
            return plan.text(plan.first_rel(self.heading) if plan.steps else None)
        return JSON.encode({"here": self._here(), "steps": steps})

    def action_name(self, a: int) -> str:
        if self.config.action_space == TURN:
            return TURN_ACTIONS[a] if 0 <= a < len(TURN_ACTIONS) else f"unknown action {a}"
        if a == STOP:
            return "STOP"
        if a == ASK:
            return "ASK"
        cand = self.candidates()
        return (
            f"move to {self.graph.ids[cand[a - 2]]}"
            if 2 <= a < 2 + len(cand)
            else f"candidate {a - 2} (none)"
        )

    # ------------------------------------------------------------------ results
    def record(self, seed: int | None = None) -> EpisodeRecord:
        """The episode's record: trajectory, transcript, question steps and game-play metrics."""
        ids = self.graph.ids
        traj = [ids[i] for i in self.trajectory]
        metrics = self.tables.scorer.metrics(self.trajectory, self.config.success_radius)
        metrics["questions"] = float(self.turns)
        metrics["steps"] = float(self.steps)
        metrics["reward"] = float(self.total_reward)
        if self.config.guide_blind:
            answers = sum(u.speaker == "guide" for u in self.transcript)
            metrics.update(localization_metrics([b.error for b in self.beliefs], answers))
        return EpisodeRecord(
            game_id=self.game.game_id,
            scan=self.game.scan,
            seed=seed,
            target=self.game.target,
            trajectory=traj,
            transcript=list(self.transcript),
            ask_steps=list(self.ask_steps),
            metrics=metrics,
            terminated=self.terminated,
            truncated=self.truncated,
            beliefs=list(self.beliefs),
        )


_PRINTABLE = frozenset(__import__("string").printable)
#: graph -> {(viewpoint, max_degree): (max_degree, 4) absolute candidate geometry}
_CAND_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
#: graph -> {(viewpoint, heading bucket): tags-by-direction text; viewpoint: its 12 headings' tags}
_TAGS_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _offset_word(k: int) -> str:
    word = turn_word(k * TURN_STEP)
    return "ahead" if word == "straight" else ("behind" if word == "around" else word)


#: view-heading offset (in 30-degree steps, clockwise) -> direction word
_OFFSET_WORD = [_offset_word(k) for k in range(12)]
_DIRECTION_ORDER = ("ahead", "slightly left", "slightly right", "left", "right", "behind")
#: each direction word, in the order of the tags text, with the heading offsets it covers
_WORD_OFFSETS = tuple((w, tuple(k for k in range(12) if _OFFSET_WORD[k] == w)) for w in _DIRECTION_ORDER)
#: direction word of the tags text -> the 30-degree heading offsets (clockwise) it covers
TAG_DIRECTIONS: dict[str, tuple[int, ...]] = dict(_WORD_OFFSETS)
