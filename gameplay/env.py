"""The PettingZoo AEC adapter of the CVDN game (rules in :mod:`gameplay.state`).

``env(**config)`` is the public constructor (standard wrappers applied), ``raw_env`` the bare one.
With no arguments it gives a ready game in general game-play mode on procedural houses::

    from gameplay.env import env
    e = env(games="procedural:20", mode="regular")
    e.reset(seed=0)
    for agent in e.agent_iter():
        obs, reward, term, trunc, info = e.last()
        ...

Observations are ``Dict`` spaces: a numeric ``"observation"`` (the navigator's and questioner's 36
per-view features; the guide's look-ahead steps as numbers) beside ``Text`` keys. Only the navigator,
the one discrete actor, gets ``obs["action_mask"]``, and ``obs["action_space"]`` says which action
space it is in (``"viewpoint"`` or ``"turn"``). The navigator's ``infos`` carry privileged facts for
oracles and teachers: ``oracle_action`` (the next step of the shortest path), ``distance_to_goal`` (metres
along the graph to the closest goal viewpoint) and ``position`` (the node index). At the end ``infos[agent]["record"]`` holds the
:class:`~gameplay.record.EpisodeRecord`.

The arrays in observations are shared and read-only (memoised per decision point, the same objects at
every visit and across resets): copy one before modifying it. ``state()`` is PettingZoo's global state
(see :meth:`raw_env.state`); the rules object of the episode is ``raw_env.game``. There is no parallel
API: turns are conditional (who moves next depends on the last action), so ``aec_to_parallel`` refuses.
``navigator_env(...)`` is the navigator's single-agent ``gymnasium.Env`` (:mod:`gameplay.navigator_env`).
"""

from __future__ import annotations

import string
from dataclasses import fields
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import AECEnv
from pettingzoo.utils import wrappers

from gameplay.observe import Observer
from gameplay.render import render_ansi, render_rgb
from gameplay.state import AGENTS, GameConfig, GameState, GameTables, IllegalActionError
from gameplay.wrappers import FastAssertOutOfBounds, FastOrderEnforcing
from scenarios.sets import GameSet, load_game_set

__all__ = [
    "env",
    "raw_env",
    "navigator_env",
    "IllegalActionError",
    "TerminateIllegal",
    "DEFAULT_GAMES",
]

DEFAULT_GAMES = "procedural:20"
CHARSET = frozenset(string.printable)
_BIG = np.float32(1e6)


def env(illegal_reward: float | None = None, **config: Any) -> AECEnv:
    """The game with PettingZoo's standard wrappers (bounds and order checks; see :mod:`gameplay.wrappers`).

    With ``illegal_reward`` set, an illegal navigator action ends the episode with that reward for the
    team (PettingZoo's usual penalty) instead of raising :class:`IllegalActionError`.
    """
    e: AECEnv = raw_env(**config)
    if illegal_reward is not None:
        e = TerminateIllegal(e, illegal_reward)
    e = FastAssertOutOfBounds(e)
    return FastOrderEnforcing(e)


def navigator_env(**kwargs: Any) -> Any:
    """The navigator alone as a ``gymnasium.Env`` (partners inside): a
    :class:`gameplay.navigator_env.NavigatorEnv`; see that module for the arguments."""
    from gameplay.navigator_env import NavigatorEnv

    return NavigatorEnv(**kwargs)


def __getattr__(name: str) -> Any:  # NavigatorEnv, NavigatorVectorEnv: imported on first use
    if name in ("NavigatorEnv", "NavigatorVectorEnv"):
        from gameplay import navigator_env as module

        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class raw_env(AECEnv):
    """The CVDN game as a PettingZoo AEC environment.

    Args:
        games: a :class:`~scenarios.sets.GameSet` or a game-set spec (``procedural:N[:SEED]``,
            ``cvdn[:SCANS]``, ``ndh:FILE``, ``r2r:FILE``).
        data_dir: the data directory for real houses.
        features: a FeatureStore for the per-view features (default: semantic features from object tags).
        render_mode: ``"human"`` (prints), ``"ansi"`` (returns text) or ``"rgb_array"`` (a top-down map).
        **rules: fields of :class:`~gameplay.state.GameConfig` (mode, action_space, lookahead, ...).
    """

    metadata = {
        "render_modes": ["human", "ansi", "rgb_array"],
        "name": "cvdn_gameplay_v0",
        "is_parallelizable": False,
    }

    def __init__(
        self,
        games: GameSet | str = DEFAULT_GAMES,
        data_dir: str | None = None,
        features: Any = None,
        render_mode: str | None = None,
        **rules: Any,
    ):
        super().__init__()
        unknown = set(rules) - {f.name for f in fields(GameConfig)}
        if unknown:
            raise TypeError(
                f"unknown game option(s) {sorted(unknown)}; valid: {sorted(GameConfig.field_names())}"
            )
        self.games = load_game_set(games, data_dir) if isinstance(games, str) else games
        if not len(self.games):
            raise ValueError(f"game set {self.games.spec!r} has no games")
        rules.setdefault("max_degree", max(1, self.games.max_degree))
        self.config = GameConfig(**rules)
        if features is None:
            from scenarios.features import SemanticFeatures

            features = SemanticFeatures(self.games.scenes)
        self.features = features
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']}, not {render_mode!r}"
            )
        self.render_mode = render_mode
        self.possible_agents = list(AGENTS)
        self._obs_spaces = self._make_observation_spaces()
        self._act_spaces = {
            "navigator": spaces.Discrete(self.config.n_actions),
            "questioner": spaces.Text(self.config.max_utterance, min_length=0, charset=CHARSET),
            "guide": spaces.Text(self.config.max_utterance, min_length=0, charset=CHARSET),
        }
        self._rng = np.random.default_rng()
        self._seed: int | None = None
        self.game: GameState | None = None  # the rules object of the episode (not PettingZoo's state())
        self._observer = Observer(self.features, self.config)  # memoised observation arrays
        self._tables: dict[str, GameTables] = {}
        self._state_space: spaces.Box | None = None

    # ------------------------------------------------------------------ spaces
    def _make_observation_spaces(self) -> dict[str, spaces.Dict]:
        cfg, dim = self.config, int(self.features.dim)
        text = lambda n: spaces.Text(n, min_length=0, charset=CHARSET)  # noqa: E731
        dialog_len = cfg.max_turns * (2 * cfg.max_utterance + 8)
        seen = {
            "observation": spaces.Box(-_BIG, _BIG, (36, dim), np.float32),
            "candidates": spaces.Box(-_BIG, _BIG, (cfg.max_degree, 4), np.float32),
            "state": spaces.Box(-_BIG, _BIG, (4,), np.float32),
            "target": text(256),
            "dialog": text(dialog_len),
            "tags": text(8192),
        }
        # the navigator is told its action space: with max_degree 5 both have 7 actions
        nav = dict(seen, action_mask=spaces.Box(0, 1, (cfg.n_actions,), np.int8), action_space=text(16))
        guide = {
            "observation": spaces.Box(-_BIG, _BIG, (cfg.lookahead, 5), np.float32),
            "target": text(256),
            "dialog": text(dialog_len),
            "question": text(cfg.max_utterance),
            "path": text(32768),
        }
        return {"navigator": spaces.Dict(nav), "questioner": spaces.Dict(seen), "guide": spaces.Dict(guide)}

    def observation_space(self, agent: str) -> spaces.Dict:
        return self._obs_spaces[agent]

    @property
    def state_space(self) -> spaces.Box:
        """The space of :meth:`state`: ``9 + 5 * lookahead`` float32 numbers."""
        if self._state_space is None:
            self._state_space = spaces.Box(-_BIG, _BIG, (9 + 5 * self.config.lookahead,), np.float32)
        return self._state_space

    def state(self) -> np.ndarray:
        """PettingZoo's global state, for centralised critics: a fresh float32 vector holding the phase
        (one-hot: navigator, questioner, guide; all 0 once over), steps / max_steps, turns / max_turns,
        heading, elevation, the distance (m) to the goal region, whether the navigator is in it, and the
        guide's look-ahead numbers (privileged: the shortest path). See :attr:`state_space`."""
        st = self.game
        if st is None:
            raise RuntimeError("state() before reset()")
        cfg = self.config
        head = np.zeros(9, dtype=np.float32)
        if st.current in AGENTS:
            head[AGENTS.index(st.current)] = 1.0
        head[3:] = (
            st.steps / cfg.max_steps,
            st.turns / cfg.max_turns,
            st.heading,
            st.elevation,
            float(st.goal_dist[st.pos]),
            float(st.in_goal[st.pos]),
        )
        return np.concatenate([head, self._observer.observe(st, "guide")["observation"].ravel()])

    def action_space(self, agent: str) -> spaces.Space:
        return self._act_spaces[agent]

    # ------------------------------------------------------------------ lifecycle
    def reset(self, seed: int | None = None, options: dict | None = None) -> None:
        """Start an episode. The game is ``options["game"]`` (an index or a game id) or drawn with ``seed``."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._seed = seed
        game = self._pick_game((options or {}).get("game"))
        scene = self.games.scene(game)
        tables = self._tables.get(game.game_id)
        if tables is None:
            tables = self._tables[game.game_id] = GameTables(scene, game, self.config)
        self.game = GameState(scene, game, self.config, self.features, tables)
        self.agents = list(self.possible_agents)
        self.rewards = dict.fromkeys(self.agents, 0.0)
        self._cumulative_rewards = dict.fromkeys(self.agents, 0.0)
        self.terminations = dict.fromkeys(self.agents, False)
        self.truncations = dict.fromkeys(self.agents, False)
        self.infos = {a: {} for a in self.agents}
        self.agent_selection = self.game.current
        self._update_info()

    def _pick_game(self, which: Any):
        games = self.games.games
        if which is None:
            return games[int(self._rng.integers(len(games)))]
        if isinstance(which, (int, np.integer)):
            if not 0 <= which < len(games):
                raise IndexError(f"options['game'] = {which} is out of range: the set has {len(games)} games")
            return games[int(which)]
        for g in games:
            if g.game_id == which:
                return g
        raise KeyError(f"options['game'] = {which!r}: no such game id in {self.games.spec!r}")

    def step(self, action: Any) -> None:
        agent = self.agent_selection
        if self.terminations[agent] or self.truncations[agent]:
            self._was_dead_step(action)
            return
        st = self.game
        self._cumulative_rewards[agent] = 0.0
        reward = st.apply(action)
        for a in self.agents:
            self.rewards[a] = reward
        if st.done:
            rec = st.record(self._seed)
            for a in self.agents:
                self.terminations[a] = st.terminated
                self.truncations[a] = st.truncated
                self.infos[a] = {"record": rec}
        else:
            self.agent_selection = st.current
            self._update_info()
        self._accumulate_rewards()

    def _update_info(self) -> None:
        st = self.game
        if st.current == "navigator":
            self.infos["navigator"] = {
                "oracle_action": st.oracle_action(),
                "distance_to_goal": float(st.goal_dist[st.pos]),
                "position": int(st.pos),
            }

    # ------------------------------------------------------------------ observations
    def observe(self, agent: str) -> dict:
        return self._observer.observe(self.game, agent)

    # ------------------------------------------------------------------ rendering
    def render(self) -> str | np.ndarray | None:
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn(
                "render() called without a render_mode; pass render_mode='ansi' or 'rgb_array'"
            )
            return None
        if self.game is None:
            raise RuntimeError("render() before reset()")
        if self.render_mode == "human":  # a person at a terminal: print the ansi view
            print(render_ansi(self.game), end="")
            return None
        return render_ansi(self.game) if self.render_mode == "ansi" else render_rgb(self.game)

    def close(self) -> None:
        self._observer.clear()


class TerminateIllegal(wrappers.BaseWrapper):
    """PettingZoo's illegal-move penalty for the navigator: an action outside ``obs["action_mask"]``
    ends the episode (all agents terminated) with ``illegal_reward`` for the team. Text actors have no
    mask (they cannot act illegally except by malformed text, which still raises)."""

    def __init__(self, env: AECEnv, illegal_reward: float):
        super().__init__(env)
        self._illegal = float(illegal_reward)

    def step(self, action: Any) -> None:
        base = self.env.unwrapped
        agent = base.agent_selection
        live = not (base.terminations[agent] or base.truncations[agent])
        if live and agent == "navigator":
            mask = base.game.action_mask()
            legal = isinstance(action, (int, np.integer)) and 0 <= action < len(mask) and mask[action]
            if not legal:
                st = base.game
                st._end(terminated=True)
                rec = st.record(base._seed)
                for a in base.agents:
                    base.terminations[a] = True
                    base.rewards[a] = self._illegal
                    base.infos[a] = {"record": rec, "illegal_action": action}
                base._cumulative_rewards[agent] = 0.0
                base._accumulate_rewards()
                return
        self.env.step(action)
