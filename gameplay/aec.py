"""The CVDN game as a PettingZoo AEC environment: :class:`raw_env`, the bare adapter of the rules in
:mod:`gameplay.state` (observations built by :class:`gameplay.observe.Observer`).

Import it from :mod:`gameplay.env`, which also gives ``env(...)`` (the public constructor, PettingZoo's
wrappers applied) and ``navigator_env(...)``. It lives in a module of its own so that
:mod:`gameplay.navigator_env`, which plays bare games, and :mod:`gameplay.env`, which offers the
navigator env, both import it and not each other.
"""

from __future__ import annotations

import string
from dataclasses import fields
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import AECEnv

from gameplay.observe import Observer
from gameplay.render import render_ansi, render_rgb
from gameplay.state import AGENTS, GameConfig, GameState, GameTables
from scenarios.sets import GameSet, load_game_set

__all__ = ["raw_env", "DEFAULT_GAMES", "CHARSET"]

DEFAULT_GAMES = "procedural:20"
CHARSET = frozenset(string.printable)
_BIG = np.float32(1e6)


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
        questioner = dict(seen)
        if cfg.guide_blind:  # see gameplay.observe: what a guide that cannot see the navigator gets
            guide.update(
                phase=text(16), belief=text(256), scan=text(256), start=text(256), house=text(1 << 24)
            )
            questioner.update(room=text(256), moves=spaces.Discrete(cfg.max_steps + 1))
        return {
            "navigator": spaces.Dict(nav),
            "questioner": spaces.Dict(questioner),
            "guide": spaces.Dict(guide),
        }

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
        return np.concatenate([head, self._observer.lookahead(st)[0].ravel()])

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
        reward = st.apply(action)  # an IllegalActionError leaves everything as it was
        self._cumulative_rewards[agent] = 0.0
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
                "distance_to_goal": st.goal_dist_list[st.pos],
                "position": int(st.pos),
            }
        elif st.current == "guide" and self.config.guide_blind:  # privileged, for the oracle localizer
            self.infos["guide"] = {"viewpoint": st.viewpoint}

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
