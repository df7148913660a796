"""The navigator alone, as Gymnasium environments: :class:`NavigatorEnv` (one game) and
:class:`NavigatorVectorEnv` (a batch, partners called once per step for the whole batch).

The questioner, the guide and (in general game-play) the asking policy are part of the environment:
names (resolved with :func:`gameplay.policy.resolve` at construction) or policy objects, scripted or
neural. One ``step(action)`` is one navigator decision; the partners' turns that follow it are played
inside the step and their rewards are summed into its reward. ``gameplay.env.navigator_env(...)``
builds the single env::

    from gameplay.env import navigator_env
    e = navigator_env(games="procedural:40:1", mode="regular", guide="template")
    obs, info = e.reset(seed=0)
    obs, reward, terminated, truncated, info = e.step(int(e.action_masks().nonzero()[0][-1]))

Observations (``observation=``):

- ``"numeric"``: a flat float32 ``Box`` (``dict_obs=False``; the layout is :attr:`NavigatorEnv.layout`),
  or a ``Dict`` of ``{obs_key: Box, "action_mask": Box(int8)}`` (``dict_obs=True``; RLlib's
  action-masking module reads ``"observations"`` and ``"action_mask"``, the defaults). Per candidate:
  relative heading (sin, cos), elevation, distance, valid, whether the target's tag is in view in its
  direction, whether it was visited, and how well it matches the direction the guide's latest answer
  gives for this step; then the target's visibility in 12 directions, the guide's plan (direction
  now, stop now, age of the answer), steps, turns and the action mask. ``views=True`` appends the
  36 per-view features.
- ``"text"``: ``{obs_key: Text, "action_mask": Box}``: target, what is in view, the dialog so far and
  the legal actions, as text for language models.

Every observation and info is built fresh at each call (a caller may keep and modify it): this passes
``gymnasium.utils.env_checker.check_env``. The action mask is ``action_masks()`` (sb3-contrib's
``MaskablePPO``), ``info["action_mask"]`` and, in the Dict forms, ``obs["action_mask"]``. An action
outside the mask ends the episode with ``illegal_reward`` (``-1`` by default: checkers and unmasked
learners sample any action); ``illegal_reward=None`` raises :class:`~gameplay.state.IllegalActionError`.
``oracle=True`` adds ``info["oracle_action"]`` (the shortest-path action: privileged, off by default).
At the end ``info["record"]`` holds the :class:`~gameplay.record.EpisodeRecord` (GP in its metrics).
"""

from __future__ import annotations

import math
import re
import string
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array

from gameplay.aec import DEFAULT_GAMES, raw_env
from gameplay.play import reset_policies
from gameplay.policy import resolve
from gameplay.state import (
    ASK,
    GENERAL,
    T_ASK,
    TURN_ACTIONS,
    TURN_STEP,
    VIEWPOINT,
    IllegalActionError,
    turn_word,
)
from scenarios.errors import ScenarioError

__all__ = [
    "NavigatorEnv",
    "NavigatorVectorEnv",
    "NavigatorEnvError",
    "OBSERVATION_FORMS",
    "CANDIDATE_FEATURES",
    "read_answer",
    "DIRECTION_ANGLES",
    "ENV_ID",
]

OBSERVATION_FORMS = ("numeric", "text")
#: The per-candidate columns of the numeric observation.
CANDIDATE_FEATURES = (
    "sin_heading",
    "cos_heading",
    "elevation",
    "distance/5",
    "valid",
    "target_in_view",
    "visited",
    "guide_match",
    "guide_best",
)
_CHARSET = frozenset(string.printable)
_BOUND = 8.0  # every numeric feature is clipped to [-_BOUND, _BOUND]
_EPISODE_SEEDS = 2**31

#: The turn (radians, + = right) each direction word of a guide's answer stands for (the template
#: guide's words; agents may import this rather than keep their own table).
DIRECTION_ANGLES = {
    "straight": 0.0,
    "slightly left": -math.pi / 4,
    "slightly right": math.pi / 4,
    "left": -math.pi / 2,
    "right": math.pi / 2,
    "sharp left": -3 * math.pi / 4,
    "hard left": -3 * math.pi / 4,
    "sharp right": 3 * math.pi / 4,
    "hard right": 3 * math.pi / 4,
    "around": math.pi,
}
_WORDS = re.compile(r"\b(" + "|".join(sorted(DIRECTION_ANGLES, key=len, reverse=True)) + r")\b", re.I)
_STOP_WORD = re.compile(r"(?<!not )(?<!n't )\bstop\b", re.I)


class NavigatorEnvError(ScenarioError):
    """A bad argument of the navigator env (observation form, key name, asking policy)."""


def read_answer(answer: str) -> tuple[tuple[float, ...], bool]:
    """A guide answer as (the turn of each step in order, radians; whether it says stop).

    One direction word per step, as the template guide writes them (``"Turn left, then go straight.
    The goal room is there, stop."`` -> ``((-pi/2, 0.0), True)``); landmark phrases (``"on your
    left"``) are not steps."""
    turns = []
    for m in _WORDS.finditer(answer):
        if answer[max(0, m.start() - 5) : m.start()].lower().endswith(("your ", "the ")):
            continue
        turns.append(DIRECTION_ANGLES[m.group(1).lower()])
    return tuple(turns), bool(_STOP_WORD.search(answer))


class _Learner:
    """Stands for the navigator being trained when an asking policy asks about it (it has no
    distribution the env could read)."""


class _Games:
    """A batch of bare games (``raw_env``) whose navigator is outside: partner turns are played here,
    batched over the slots whose turn it is, and observations are built fresh."""

    def __init__(
        self,
        n: int,
        games: Any = DEFAULT_GAMES,
        questioner: Any = "template",
        guide: Any = "template",
        asking: Any = None,
        observation: str = "numeric",
        dict_obs: bool = False,
        obs_key: str = "observations",
        views: bool = False,
        oracle: bool = False,
        illegal_reward: float | None = -1.0,
        data_dir: str | None = None,
        features: Any = None,
        render_mode: str | None = None,
        **rules: Any,
    ):
        first = raw_env(games=games, data_dir=data_dir, features=features, render_mode=render_mode, **rules)
        rules.setdefault("max_degree", first.config.max_degree)
        self.envs = [first] + [
            raw_env(games=first.games, features=first.features, render_mode=render_mode, **rules)
            for _ in range(n - 1)
        ]
        self.config = first.config
        self.games = first.games
        self.partners = {"questioner": resolve("questioner", questioner), "guide": resolve("guide", guide)}
        self.asking = None if asking is None else resolve("asking", asking)
        if self.asking is not None:
            if self.config.mode != GENERAL:
                raise NavigatorEnvError(
                    f"asking={asking!r}: an asking policy needs mode='general', not {self.config.mode!r}"
                )
            check = getattr(self.asking, "check_navigator", None)
            if check is not None:
                try:
                    check(_Learner())
                except TypeError as exc:
                    raise NavigatorEnvError(
                        f"asking={asking!r} reads the navigator's own action distribution, which a "
                        f"learner outside the env does not give ({exc})"
                    ) from None
        self.form = observation
        if self.form not in OBSERVATION_FORMS:
            raise NavigatorEnvError(f"observation={self.form!r}: expected one of {OBSERVATION_FORMS}")
        self.key = obs_key
        if not isinstance(self.key, str) or not self.key or self.key == "action_mask":
            raise NavigatorEnvError(
                f"obs_key={self.key!r}: expected a non-empty name other than 'action_mask'"
            )
        self.dict_obs = bool(dict_obs) or self.form == "text"
        self.views = bool(views)
        self.oracle = bool(oracle)
        self.illegal_reward = None if illegal_reward is None else float(illegal_reward)
        self.n_actions = self.config.n_actions
        self.ask = (ASK if self.config.action_space == VIEWPOINT else T_ASK) if self.asking else -1
        # per-slot episode state
        self.seeds = [0] * n
        self.rewards = np.zeros(n, dtype=np.float64)
        self.plans: list[tuple[tuple[float, ...], bool, int]] = [((), False, -1)] * n
        self.consulted = [-1] * n
        self.illegal: list[Any] = [None] * n
        self._target_views: dict[tuple, np.ndarray] = {}
        self.layout, self.space = self._make_space()

    # ------------------------------------------------------------------ spaces
    def _make_space(self) -> tuple[dict[str, slice], spaces.Space]:
        d, cfg = self.config.max_degree, self.config
        sizes = {
            "candidates": d * len(CANDIDATE_FEATURES),
            "target_by_direction": 12,
            "target_in_view": 1,
            "guide": 7,
            "state": 4,
            "action_mask": self.n_actions,
        }
        if self.views:
            sizes["views"] = 36 * int(self.envs[0].features.dim)
        layout, at = {}, 0
        for name, size in sizes.items():
            layout[name] = slice(at, at + size)
            at += size
        mask = spaces.Box(0, 1, (self.n_actions,), np.int8)
        if self.form == "text":
            length = cfg.max_turns * (2 * cfg.max_utterance + 8) + 8192 + 256 + 64 * self.n_actions + 256
            main: spaces.Space = spaces.Text(length, min_length=0, charset="".join(sorted(_CHARSET)))
        else:
            main = spaces.Box(-_BOUND, _BOUND, (at,), np.float32)
        return layout, spaces.Dict({self.key: main, "action_mask": mask}) if self.dict_obs else main

    # ------------------------------------------------------------------ episodes
    def begin(self, slots: Sequence[int], seeds: Sequence[int], games: Sequence[Any]) -> None:
        """Start episodes in ``slots`` (game index or id, seed); partners' turns are left to :meth:`settle`."""
        for s, seed, game in zip(slots, seeds, games):
            self.envs[s].reset(seed=int(seed), options={"game": game})
            self.seeds[s] = int(seed)
            self.rewards[s] = 0.0
            self.plans[s] = ((), False, -1)
            self.consulted[s] = -1
            self.illegal[s] = None
        roles = dict(self.partners, asking=self.asking) if self.asking is not None else self.partners
        reset_policies(roles, [int(x) for x in seeds], list(slots))

    def navigate(self, slots: Sequence[int], actions: Sequence[Any]) -> None:
        """Apply one navigator action in each slot (rewards add up in :attr:`rewards` until taken)."""
        for s, a in zip(slots, actions):
            e = self.envs[s]
            mask = self.mask(s)
            try:
                k = int(a)
            except (TypeError, ValueError):
                k = -1
            if not 0 <= k < self.n_actions or not mask[k]:
                if self.illegal_reward is None:
                    name = e.game.action_name(k) if k >= 0 else repr(a)
                    raise IllegalActionError(f"navigator: action {a!r} ({name}) is not legal here")
                e.game.end_illegal()
                self.illegal[s] = a
                self.rewards[s] += self.illegal_reward
                continue
            e.step(k)
            self.rewards[s] += e.game.last_reward

    def settle(self, slots: Sequence[int]) -> None:
        """Play every turn that is not the navigator's decision, in all ``slots`` at once: each round
        one ``should_ask`` call, one questioner call and one guide call over the slots concerned."""
        envs = self.envs
        while True:
            progressed = False
            if self.asking is not None:
                idx = [
                    s
                    for s in slots
                    if envs[s].agent_selection == "navigator"
                    and not envs[s].game.done
                    and envs[s].game.can_ask()
                    and self.consulted[s] != envs[s].game.steps
                ]
                if idx:
                    obs = [envs[s].observe("navigator") for s in idx]
                    infos = [envs[s].infos["navigator"] for s in idx]
                    for s, yes in zip(idx, self.asking.should_ask(obs, infos, idx, _Learner())):
                        self.consulted[s] = envs[s].game.steps
                        if yes:
                            envs[s].step(self.ask)
                            self.rewards[s] += envs[s].game.last_reward
            for role in ("questioner", "guide"):
                idx = [s for s in slots if not envs[s].game.done and envs[s].agent_selection == role]
                if not idx:
                    continue
                progressed = True
                obs = [envs[s].observe(role) for s in idx]
                acts = self.partners[role].act(obs, [envs[s].infos[role] for s in idx], idx)
                for s, a in zip(idx, acts):
                    e = envs[s]
                    e.step(a)
                    self.rewards[s] += e.game.last_reward
                    if role == "guide" and e.agent_selection != "guide":  # an answer (not a blind locate)
                        self.plans[s] = (*read_answer(str(a)), e.game.steps)
            if not progressed:
                return

    def take_rewards(self, slots: Sequence[int]) -> np.ndarray:
        """The rewards gathered in ``slots`` since they were last taken (a regular game's opening
        question, played at reset, is charged with the first step, as the rules do)."""
        out = self.rewards[slots].copy()
        self.rewards[slots] = 0.0
        return out

    def done(self, s: int) -> tuple[bool, bool]:
        g = self.envs[s].game
        return bool(g.done and g.terminated), bool(g.done and g.truncated)

    # ------------------------------------------------------------------ what the learner sees
    def mask(self, s: int) -> np.ndarray:
        """The navigator's int8 action mask (a fresh array; all 0 once the episode is over)."""
        g = self.envs[s].game
        if g.done:
            return np.zeros(self.n_actions, dtype=np.int8)
        m = g.action_mask().copy()
        if self.ask >= 0:  # the asking policy decides; the learner does not ASK
            m[self.ask] = 0
        return m

    def info(self, s: int) -> dict[str, Any]:
        g = self.envs[s].game
        out: dict[str, Any] = {"action_mask": self.mask(s)}
        if self.oracle and not g.done:
            out["oracle_action"] = int(g.oracle_action())
        if g.done:
            out["record"] = g.record(self.seeds[s])
            if self.illegal[s] is not None:
                out["illegal_action"] = self.illegal[s]
        return out

    def observe(self, s: int) -> Any:
        mask = self.mask(s)
        main = self._text(s, mask) if self.form == "text" else self._numeric(s, mask)
        return {self.key: main, "action_mask": mask} if self.dict_obs else main

    def _target_by_view(self, g: Any) -> np.ndarray:
        """(12,) bool: the target's tag is in view at absolute heading bucket h (any elevation)."""
        key = (g.game.scan, g.pos, g.game.target)
        vis = self._target_views.get(key)
        if vis is None:
            views = g.scene.view_tags[g.pos]
            vis = np.array([any(g.game.target in views[12 * e + h] for e in range(3)) for h in range(12)])
            if len(self._target_views) > 100_000:
                self._target_views.clear()
            self._target_views[key] = vis
        return vis

    def _plan_now(self, s: int) -> tuple[float | None, bool, int, int]:
        """(the guide's turn for this step or None, stop now?, answer age in steps, steps left in plan)."""
        turns, stop, at = self.plans[s]
        if at < 0:
            return None, False, -1, 0
        k = self.envs[s].game.steps - at
        if 0 <= k < len(turns):
            return turns[k], False, k, len(turns) - k
        return None, stop and k >= len(turns), k, 0

    def _numeric(self, s: int, mask: np.ndarray) -> np.ndarray:
        g, lay = self.envs[s].game, self.layout
        out = np.zeros(self.space[self.key].shape if self.dict_obs else self.space.shape, dtype=np.float32)
        cand = g.relative_candidates()
        ids = g.candidates()
        n = len(ids)
        per = out[lay["candidates"]].reshape(self.config.max_degree, len(CANDIDATE_FEATURES))
        rel = cand[:n, 0]
        per[:n, 0], per[:n, 1] = np.sin(rel), np.cos(rel)
        per[:n, 2] = cand[:n, 1]
        per[:n, 3] = cand[:n, 2] / 5.0
        per[:n, 4] = 1.0
        vis = self._target_by_view(g)
        if n:
            buckets = np.rint(g.graph.heading[g.pos, ids] / TURN_STEP).astype(np.int64) % 12
            per[:n, 5] = vis[buckets]
            seen = set(g.trajectory)
            per[:n, 6] = [int(i) in seen for i in ids]
        turn, stop, age, left = self._plan_now(s)
        if turn is not None and n:
            match = np.cos(rel - turn)
            per[:n, 7] = match
            per[int(np.argmax(match)), 8] = 1.0
        hq = int(round(g.heading / TURN_STEP)) % 12
        out[lay["target_by_direction"]] = np.roll(vis, -hq)
        out[lay["target_in_view"]] = float(vis.any())
        out[lay["guide"]] = (
            turn is not None,
            0.0 if turn is None else math.sin(turn),
            0.0 if turn is None else math.cos(turn),
            stop,
            age >= 0,
            min(max(age, 0), 20) / 10.0,
            left / 5.0,
        )
        cfg = self.config
        out[lay["state"]] = (g.steps / cfg.max_steps, g.turns / cfg.max_turns, g.elevation, g.can_ask())
        out[lay["action_mask"]] = mask
        if self.views:
            out[lay["views"]] = self.envs[s].features.views(g.game.scan, g.viewpoint).ravel()
        np.clip(out, -_BOUND, _BOUND, out=out)
        return out

    def _text(self, s: int, mask: np.ndarray) -> str:
        g = self.envs[s].game
        cfg = self.config
        lines = [f"Find the {g.game.target}.", f"You see: {g.tags_by_direction() or 'nothing you know'}."]
        if g.dialog_text:
            lines += ["Dialog:", g.dialog_text.rstrip("\n")]
        lines.append(f"Step {g.steps} of {cfg.max_steps}; {g.turns} of {cfg.max_turns} questions asked.")
        cand = g.relative_candidates()
        acts = []
        for a in np.flatnonzero(mask):
            if cfg.action_space != VIEWPOINT:
                acts.append(f"{a}: {TURN_ACTIONS[a]}")
            elif a < 2:
                acts.append(f"{a}: {'stop' if a == 0 else 'ask'}")
            else:
                acts.append(f"{a}: go {turn_word(float(cand[a - 2, 0]))}, {cand[a - 2, 2]:.1f} m")
        lines.append("Actions: " + "; ".join(acts) + ".")
        text = "\n".join(lines)
        if not _CHARSET.issuperset(text):
            text = "".join(c if c in _CHARSET else "?" for c in text)
        limit = self.space[self.key].max_length
        return text if len(text) <= limit else text[-limit:]


class NavigatorEnv(gym.Env):
    """The navigator's single-agent view of the game (see the module docstring).

    Args:
        games: a game set or its spec (as :class:`~gameplay.env.raw_env`).
        questioner, guide: partner policies: names (``"template"``, ``"seq2seq:CKPT"``...) or objects.
        asking: general game-play only: an asking policy (name or object) that decides when to ASK
            before each move (ASK is then masked for the learner); ``None``: the learner may ASK.
        observation: ``"numeric"`` or ``"text"``.
        dict_obs: numeric form as ``{obs_key: Box, "action_mask": Box}`` instead of a flat ``Box``.
        obs_key: the key of the observation proper in the Dict forms.
        views: append the 36 per-view features to the numeric form.
        oracle: add the privileged ``info["oracle_action"]``.
        illegal_reward: reward of an action outside the mask (ends the episode); ``None`` raises.
        data_dir, features, render_mode: as :class:`~gameplay.env.raw_env`.
        **rules: fields of :class:`~gameplay.state.GameConfig` (mode, max_degree, ask_every...).
    """

    metadata = {"render_modes": ["human", "ansi", "rgb_array"], "render_fps": 4, "name": "cvdn_navigator_v0"}

    def __init__(self, **kwargs: Any):
        self._g = _Games(1, **kwargs)
        self.observation_space = self._g.space
        self.action_space = spaces.Discrete(self._g.n_actions)
        self.render_mode = self._g.envs[0].render_mode
        self.layout = self._g.layout

    @property
    def game(self) -> Any:
        """The rules object (:class:`~gameplay.state.GameState`) of the current episode."""
        return self._g.envs[0].game

    @property
    def games(self) -> Any:
        return self._g.games

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        """Start an episode: game ``options["game"]`` (index or id) or one drawn from ``np_random``;
        the partners are seeded with ``seed`` when given (else a number drawn from ``np_random``)."""
        super().reset(seed=seed)
        game, ep_seed = _draw(self.np_random, len(self._g.games), seed, options)
        g = self._g
        g.begin([0], [ep_seed], [game])
        g.settle([0])
        return g.observe(0), g.info(0)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        g = self._g
        if g.envs[0].game is None or g.envs[0].game.done:
            raise IllegalActionError("step() on a finished episode: reset() first")
        g.navigate([0], [action])
        g.settle([0])
        term, trunc = g.done(0)
        return g.observe(0), float(g.take_rewards([0])[0]), term, trunc, g.info(0)

    def action_masks(self) -> np.ndarray:
        """bool mask of the legal actions now (sb3-contrib's ``MaskablePPO`` calls this)."""
        return self._g.mask(0).astype(bool)

    def render(self) -> Any:
        return self._g.envs[0].render()

    def close(self) -> None:
        self._g.envs[0].close()


def _draw(rng: np.random.Generator, n_games: int, seed: int | None, options: dict | None) -> tuple[Any, int]:
    """(game, episode seed) of a reset: the game from options or ``rng``, the seed given or drawn."""
    opts = options or {}
    game = opts["game"] if opts.get("game") is not None else int(rng.integers(n_games))
    ep_seed = int(seed) if seed is not None else int(rng.integers(_EPISODE_SEEDS))
    return game, ep_seed


class NavigatorVectorEnv(VectorEnv):
    """``num_envs`` navigator games stepped together; the partners (and asking policy) are called once
    per round for all the slots whose turn it is, like :class:`~gameplay.play.BatchRunner`, so a
    neural guide does one batched forward pass per step instead of one per game.

    Slot i behaves as a :class:`NavigatorEnv` reset with seed ``seed + i`` (as
    ``gymnasium.vector.SyncVectorEnv``): the same actions give the same episodes. Autoreset is
    ``next-step`` (default, as SyncVectorEnv) or ``same-step`` (``infos["final_obs"]``,
    ``infos["final_info"]``). Arguments as :class:`NavigatorEnv`; the partners are shared by the
    slots (policies keep one state per slot). ``action_masks()`` gives the (num_envs, A) bool masks.
    """

    metadata = {"render_modes": ["human", "ansi", "rgb_array"], "render_fps": 4, "name": "cvdn_navigator_v0"}

    def __init__(
        self,
        num_envs: int = 8,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise NavigatorEnvError(f"num_envs={num_envs!r}: expected a positive integer")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise NavigatorEnvError(
                f"autoreset_mode={autoreset_mode!r}: expected 'NextStep' or 'SameStep'"
            ) from None
        if mode == AutoresetMode.DISABLED:
            raise NavigatorEnvError("autoreset_mode='Disabled' is not supported: use NextStep or SameStep")
        self._g = _Games(num_envs, **kwargs)
        self.num_envs = num_envs
        self.autoreset_mode = mode
        self.metadata = dict(self.metadata, autoreset_mode=mode)
        self.render_mode = self._g.envs[0].render_mode
        self.single_observation_space = self._g.space
        self.single_action_space = spaces.Discrete(self._g.n_actions)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.layout = self._g.layout
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self._autoreset = np.zeros(num_envs, dtype=bool)

    def _start(self, slots: list[int], seeds: list[int | None], options: dict | None) -> None:
        games, ep_seeds = [], []
        for s, seed in zip(slots, seeds):
            if seed is not None or self._rngs[s] is None:
                self._rngs[s], _ = seeding.np_random(seed)
            game, ep = _draw(self._rngs[s], len(self._g.games), seed, options)
            games.append(game)
            ep_seeds.append(ep)
        self._g.begin(slots, ep_seeds, games)
        self._autoreset[slots] = False

    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None
    ) -> tuple[Any, dict]:
        """Reset every slot (or those of ``options["reset_mask"]``); ``seed`` an int (slot i gets
        ``seed + i``) or one seed per slot."""
        n = self.num_envs
        seeds = (
            [None] * n
            if seed is None
            else [seed + i for i in range(n)]
            if isinstance(seed, int)
            else list(seed)
        )
        if len(seeds) != n:
            raise NavigatorEnvError(f"reset: {len(seeds)} seeds for {n} environments")
        opts = dict(options or {})
        which = opts.pop("reset_mask", None)
        slots = list(range(n)) if which is None else [int(i) for i in np.flatnonzero(which)]
        self._start(slots, [seeds[s] for s in slots], opts)
        self._g.settle(slots)
        infos: dict = {}
        for s in slots:
            infos = self._add_info(infos, self._g.info(s), s)
        return self._observations(), infos

    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict]:
        g, n = self._g, self.num_envs
        actions = np.asarray(actions).reshape(n)
        restart = [s for s in range(n) if self._autoreset[s]]
        live = [s for s in range(n) if not self._autoreset[s]]
        g.navigate(live, actions[live])
        if restart:
            self._start(restart, [None] * len(restart), None)
        g.settle(range(n))
        rewards = np.zeros(n, dtype=np.float64)
        rewards[live] = g.take_rewards(live)
        term = np.zeros(n, dtype=bool)
        trunc = np.zeros(n, dtype=bool)
        infos: dict = {}
        finals = []
        for s in range(n):
            term[s], trunc[s] = g.done(s)
            info = g.info(s)
            if (term[s] or trunc[s]) and self.autoreset_mode == AutoresetMode.SAME_STEP:
                finals.append(s)
                infos = self._add_info(infos, {"final_obs": g.observe(s), "final_info": info}, s)
            else:
                infos = self._add_info(infos, info, s)
        if finals:
            self._start(finals, [None] * len(finals), None)
            g.settle(finals)
            for s in finals:
                infos = self._add_info(infos, g.info(s), s)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset = term | trunc
        return self._observations(), rewards, term, trunc, infos

    def _observations(self) -> Any:
        obs = [self._g.observe(s) for s in range(self.num_envs)]
        if isinstance(self.single_observation_space, spaces.Box):
            return np.stack(obs)
        out = create_empty_array(self.single_observation_space, self.num_envs)
        return concatenate(self.single_observation_space, obs, out)

    def action_masks(self) -> np.ndarray:
        """(num_envs, A) bool masks of the legal actions in each slot."""
        return np.stack([self._g.mask(s) for s in range(self.num_envs)]).astype(bool)

    def render(self) -> tuple[Any, ...]:
        return tuple(e.render() for e in self._g.envs)

    def close_extras(self, **kwargs: Any) -> None:
        for e in self._g.envs:
            e.close()


#: ``gymnasium.make(ENV_ID, **arguments)`` builds a :class:`NavigatorEnv` (with Gymnasium's wrappers).
ENV_ID = "cvdn/Navigator-v0"
if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point="gameplay.navigator_env:NavigatorEnv")
