"""The interface every agent implements, and how names on the command line become agents.

A policy is batched: ``act`` takes the observations (and infos) of several episodes at once and
returns one action each, so neural policies run one forward pass per round. Episodes are told apart
by *slots*: ``reset(seeds, slots)`` starts the episodes in those slots (each seeded, so that results do
not depend on how episodes are batched), ``act(..., slots)`` acts in them.

Names (``gameplay play --navigator NAME``) resolve at run time, so importing :mod:`gameplay` never
imports :mod:`agents` or torch: a registered short name (``random``, ``template``...), a registered
prefix with an argument (``visitron:CHECKPOINT``, ``visitron:DIR1+DIR2`` (an ensemble), ``seq2seq:CHECKPOINT``, ``every:4``), or any
``module:Class`` (called with the options as keyword arguments).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

from scenarios.errors import ScenarioError

__all__ = [
    "Policy",
    "AskingPolicy",
    "resolve",
    "make_lineup",
    "slot_ids",
    "reset_pairs",
    "REGISTRY",
    "PolicyNameError",
]


@runtime_checkable
class Policy(Protocol):
    """A batched agent for one role (navigator, questioner or guide)."""

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Start new episodes in ``slots`` (default: slots 0..len(seeds)-1, forgetting all others)."""

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[Any]:
        """One action per observation (an int for the navigator, a str for questioner and guide)."""


@runtime_checkable
class AskingPolicy(Protocol):
    """Decides, in general game-play, whether the navigator asks before its next move."""

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None: ...

    def should_ask(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
        navigator: Policy,
    ) -> list[bool]: ...


def slot_ids(observations: Sequence[Any], slots: Sequence[int] | None) -> list[int]:
    """The slots of a batch of observations: ``slots`` as ints (one per observation), or 0..B-1."""
    if slots is None:
        return list(range(len(observations)))
    ids = [int(s) for s in slots]
    if len(ids) != len(observations):
        raise ValueError(f"{len(observations)} observations for {len(ids)} slots")
    return ids


def reset_pairs(seeds: Sequence[int], slots: Sequence[int] | None) -> tuple[bool, list[tuple[int, int]]]:
    """The arguments of ``Policy.reset`` as (forget all other slots?, [(slot, seed), ...])."""
    seeds = [int(s) for s in seeds]
    fresh = slots is None
    ids = list(range(len(seeds))) if fresh else [int(s) for s in slots]
    if len(ids) != len(seeds):
        raise ValueError(f"reset: {len(seeds)} seeds for {len(ids)} slots")
    return fresh, list(zip(ids, seeds))


class PolicyNameError(ScenarioError):
    """A policy name that resolves to nothing; the message lists the valid names."""


#: role -> short name -> "module:attr" (a class or factory taking (arg, **options)).
REGISTRY: dict[str, dict[str, str]] = {
    "navigator": {
        "random": "agents.baselines:RandomNavigator",
        "oracle": "agents.baselines:OracleNavigator",
        "follower": "agents.baselines:FollowerNavigator",
        "target-only": "agents.baselines:FollowerNavigator",
        "human": "agents.human:HumanPolicy",
        "visitron": "agents.visitron_policy:visitron_navigator",
    },
    "questioner": {
        "template": "agents.baselines:TemplateQuestioner",
        "human": "agents.human:HumanPolicy",
        "seq2seq": "agents.seq2seq_policy:Seq2SeqPolicy",
    },
    "guide": {
        "template": "agents.baselines:TemplateGuide",
        "random-answer": "agents.baselines:RandomAnswerGuide",
        "human": "agents.human:HumanPolicy",
        "seq2seq": "agents.seq2seq_policy:Seq2SeqPolicy",
    },
    "asking": {
        "never": "agents.asking:NeverAsk",
        "always": "agents.asking:AlwaysAsk",
        "every": "agents.asking:EveryK",
        "random": "agents.asking:RandomAsk",
        "uncertainty": "agents.asking:UncertaintyAsk",
        "oracle": "agents.asking:OracleAsk",
        "learned": "agents.asking:LearnedAsk",
    },
}


def _load(target: str, what: str) -> Any:
    mod, _, attr = target.partition(":")
    try:
        module = importlib.import_module(mod)
    except ImportError as exc:
        raise PolicyNameError(f"{what}: cannot import module {mod!r} ({exc})") from None
    try:
        return getattr(module, attr)
    except AttributeError:
        raise PolicyNameError(f"{what}: module {mod!r} has no attribute {attr!r}") from None


def resolve(role: str, name: str | Any, **options: Any) -> Any:
    """Turn a name into a policy for ``role``; a non-string is returned as it is (already a policy).

    ``role`` is navigator, questioner, guide or asking. A registered prefix takes its argument as the
    first positional parameter (``every:4`` -> ``EveryK("4")``); ``module:Class`` gets only options.
    """
    if not isinstance(name, str):
        return name
    if role not in REGISTRY:
        raise PolicyNameError(f"unknown role {role!r}; roles: {sorted(REGISTRY)}")
    table = REGISTRY[role]
    head, sep, arg = name.partition(":")
    what = f"--{role} {name!r}"
    if head in table:
        factory = _load(table[head], what)
        if role == "navigator" and head == "target-only":
            options.setdefault("use_dialog", False)
        return factory(arg, **options) if sep else factory(**options)
    if sep and arg and ("." in head or arg[:1].isupper()):
        return _load(name, what)(**options)
    valid = ", ".join(sorted(table))
    raise PolicyNameError(f"{what}: unknown name; valid {role} names: {valid}, or module:Class")


def make_lineup(
    navigator: str | Any,
    questioner: str | Any = "template",
    guide: str | Any = "template",
    asking: str | Any | None = None,
    options: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, Any]:
    """The three policies of a game, by name; ``asking`` wraps the navigator with an asking policy."""
    options = options or {}
    nav = resolve("navigator", navigator, **options.get("navigator", {}))
    if asking is not None:
        asker = resolve("asking", asking, **options.get("asking", {}))
        wrap = _load("agents.asking:AskingNavigator", f"--asking {asking!r}")
        nav = wrap(nav, asker)
    return {
        "navigator": nav,
        "questioner": resolve("questioner", questioner, **options.get("questioner", {})),
        "guide": resolve("guide", guide, **options.get("guide", {})),
    }
