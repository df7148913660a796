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
:class:`~gameplay.record.EpisodeRecord`. With ``guide_blind=True`` the guide is not told where the
navigator is (it locates it, then answers; docs/localization.md), and only its ``infos["viewpoint"]``,
privileged like the navigator's, says it (for the oracle localizer).

The arrays in observations are shared and read-only (memoised per decision point, the same objects at
every visit and across resets): copy one before modifying it. ``state()`` is PettingZoo's global state
(see :meth:`raw_env.state`); the rules object of the episode is ``raw_env.game``. There is no parallel
API: turns are conditional (who moves next depends on the last action), so ``aec_to_parallel`` refuses.
``navigator_env(...)`` is the navigator's single-agent ``gymnasium.Env`` (:mod:`gameplay.navigator_env`).

``raw_env`` is defined in :mod:`gameplay.aec`, which :mod:`gameplay.navigator_env` imports too: this
module reaches the navigator env only when asked for it (``navigator_env(...)``, ``NavigatorEnv``,
``NavigatorVectorEnv``), and nothing imports this module back.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pettingzoo import AECEnv
from pettingzoo.utils import wrappers

from gameplay.aec import CHARSET, DEFAULT_GAMES, raw_env  # noqa: F401  (CHARSET: importable here as before)
from gameplay.state import IllegalActionError
from gameplay.wrappers import FastAssertOutOfBounds, FastOrderEnforcing

__all__ = [
    "env",
    "raw_env",
    "navigator_env",
    "IllegalActionError",
    "TerminateIllegal",
    "DEFAULT_GAMES",
]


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
            # int(): a bool is an int to the action space and to the rules (mask[True] would be numpy's
            # boolean indexing)
            legal = (
                isinstance(action, (int, np.integer)) and 0 <= action < len(mask) and bool(mask[int(action)])
            )
            if not legal:
                st = base.game
                st.end_illegal()
                rec = st.record(base._seed)
                for a in base.agents:
                    base.terminations[a] = True
                    base.rewards[a] = self._illegal
                    base.infos[a] = {"record": rec, "illegal_action": action}
                base._cumulative_rewards[agent] = 0.0
                base._accumulate_rewards()
                return
        self.env.step(action)
