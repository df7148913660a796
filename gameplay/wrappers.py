"""PettingZoo's standard wrappers, with the hot attributes forwarded by properties.

``BaseWrapper.__getattr__`` forwards every attribute access (``agent_selection``, ``terminations``...)
through a chain of Python calls, which costs about 7x in agent-steps/s. These subclasses keep the
wrappers' checks (bounds, order) and read the per-step attributes straight from the unwrapped env.

The per-step calls go straight to the unwrapped env too where the wrappers between would only pass
them on: ``last()`` and ``observe()`` (when no wrapper in the chain changes observations), the
``agent_iter()`` iterator, and the bounds check (a plain comparison for an ``int`` in a ``Discrete``
space or a ``str`` in a ``Text`` space, the space's own ``contains`` for anything else). They raise
and warn as PettingZoo's wrappers do.
"""

from __future__ import annotations

from typing import Any

from gymnasium import spaces
from pettingzoo.utils.env_logger import EnvLogger
from pettingzoo.utils.wrappers import AssertOutOfBoundsWrapper, BaseWrapper, OrderEnforcingWrapper
from pettingzoo.utils.wrappers.order_enforcing import AECOrderEnforcingIterable, AECOrderEnforcingIterator

__all__ = ["FastAssertOutOfBounds", "FastOrderEnforcing", "in_space"]

_HOT = ("agent_selection", "terminations", "truncations", "rewards", "infos", "agents", "num_agents")
#: ``observe`` methods that pass the observation on unchanged (a chain of only these may be skipped)
_PASSING_OBSERVE = {BaseWrapper.observe, OrderEnforcingWrapper.observe}


def _forward(name: str, guarded: bool) -> property:
    def get(self):
        if guarded and not self._has_reset:
            raise AttributeError(f"{name} cannot be accessed before reset")
        return getattr(self._base, name)

    return property(get, doc=f"``{name}`` of the unwrapped env")


def in_space(space: spaces.Space, action: Any) -> bool:
    """``space.contains(action)``, without its conversions in the common cases: an ``int`` in a
    ``Discrete`` space, a ``str`` in a ``Text`` space. Anything else (numpy integers, bools, other
    spaces, values outside) is left to ``space.contains``, so the answer is always the same."""
    kind = type(space)
    if kind is spaces.Discrete and type(action) is int:
        start = int(space.start)
        if start <= action < start + int(space.n):
            return True
    elif kind is spaces.Text and type(action) is str:
        if space.min_length <= len(action) <= space.max_length and space.character_set.issuperset(action):
            return True
    return bool(space.contains(action))


class _Forwarding:
    _guarded = False

    def _bind(self) -> None:
        self._base = self.env.unwrapped
        chain, env = [], self
        while env is not self._base:
            chain.append(type(env).observe)
            env = env.env
        # observe() of every wrapper down the chain passes the observation on: call the base's own
        self._direct_observe = all(f in _PASSING_OBSERVE for f in chain)

    def __init_subclass__(cls) -> None:
        super().__init_subclass__()
        for name in _HOT:
            setattr(cls, name, _forward(name, cls._guarded))
        cls._cumulative_rewards = _forward("_cumulative_rewards", False)


class FastAssertOutOfBounds(_Forwarding, AssertOutOfBoundsWrapper):
    """``AssertOutOfBoundsWrapper`` with direct attribute forwarding."""

    def __init__(self, env):
        AssertOutOfBoundsWrapper.__init__(self, env)
        self._bind()

    def step(self, action: Any) -> None:
        base = self._base
        agent = base.agent_selection
        assert (action is None and (base.terminations[agent] or base.truncations[agent])) or in_space(
            self._space_of(agent), action
        ), "action is not in action space"
        self.env.step(action)

    def _space_of(self, agent: Any) -> Any:
        # BaseWrapper.action_space asks the wrapped env; skip that call unless a subclass changed it
        if type(self).action_space is BaseWrapper.action_space:
            return self.env.action_space(agent)
        return self.action_space(agent)


class FastOrderEnforcing(_Forwarding, OrderEnforcingWrapper):
    """``OrderEnforcingWrapper`` with direct attribute forwarding (still refuses them before reset)."""

    _guarded = True

    def __init__(self, env):
        OrderEnforcingWrapper.__init__(self, env)
        self._bind()

    def step(self, action: Any) -> None:
        if not self._has_reset:
            EnvLogger.error_step_before_reset()
        elif not self._base.agents:
            self._has_updated = True
            EnvLogger.warn_step_after_terminated_truncated()
        else:
            self._has_updated = True
            self.env.step(action)

    def observe(self, agent: Any) -> Any:
        if not self._has_reset:
            EnvLogger.error_observe_before_reset()
        return self._base.observe(agent) if self._direct_observe else self.env.observe(agent)

    def last(self, observe: bool = True) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if not self._has_reset:
            raise AttributeError("agent_selection cannot be accessed before reset")
        base = self._base
        agent = base.agent_selection
        assert agent is not None
        if not observe:
            observation = None
        elif self._direct_observe:
            observation = base.observe(agent)
        else:
            observation = self.env.observe(agent)
        return (
            observation,
            base._cumulative_rewards[agent],
            base.terminations[agent],
            base.truncations[agent],
            base.infos[agent],
        )

    def agent_iter(self, max_iter: int = 2**63) -> AECOrderEnforcingIterable:
        if not self._has_reset:
            EnvLogger.error_agent_iter_before_reset()
        return _FastIterable(self, max_iter)


_PASSING_OBSERVE.add(FastOrderEnforcing.observe)


class _FastIterable(AECOrderEnforcingIterable):
    def __iter__(self) -> AECOrderEnforcingIterator:
        return _FastIterator(self.env, self.max_iter)


class _FastIterator(AECOrderEnforcingIterator):
    """PettingZoo's order-enforcing agent iterator, reading the unwrapped env's attributes directly."""

    def __next__(self) -> Any:
        env = self.env
        base = env._base
        if not base.agents or self.iters_til_term <= 0:
            raise StopIteration
        self.iters_til_term -= 1
        assert env._has_updated, "need to call step() or reset() in a loop over `agent_iter`"
        env._has_updated = False
        return base.agent_selection
