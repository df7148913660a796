"""PettingZoo's standard wrappers, with the hot attributes forwarded by properties.

``BaseWrapper.__getattr__`` forwards every attribute access (``agent_selection``, ``terminations``...)
through a chain of Python calls, which costs about 7x in agent-steps/s. These subclasses keep the
wrappers' checks (bounds, order) and read the per-step attributes straight from the unwrapped env.
"""

from __future__ import annotations

from pettingzoo.utils.wrappers import AssertOutOfBoundsWrapper, OrderEnforcingWrapper

__all__ = ["FastAssertOutOfBounds", "FastOrderEnforcing"]

_HOT = ("agent_selection", "terminations", "truncations", "rewards", "infos", "agents", "num_agents")


def _forward(name: str, guarded: bool) -> property:
    def get(self):
        if guarded and not self._has_reset:
            raise AttributeError(f"{name} cannot be accessed before reset")
        return getattr(self._base, name)

    return property(get, doc=f"``{name}`` of the unwrapped env")


class _Forwarding:
    _guarded = False

    def _bind(self) -> None:
        self._base = self.env.unwrapped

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


class FastOrderEnforcing(_Forwarding, OrderEnforcingWrapper):
    """``OrderEnforcingWrapper`` with direct attribute forwarding (still refuses them before reset)."""

    _guarded = True

    def __init__(self, env):
        OrderEnforcingWrapper.__init__(self, env)
        self._bind()
