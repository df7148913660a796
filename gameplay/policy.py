"""The interface every agent implements, and how names on the command line become agents.

A policy is batched: ``act`` takes the observations (and infos) of several episodes at once and
returns one action each, so neural policies run one forward pass per round. Episodes are told apart
by *slots*: ``reset(seeds, slots)`` starts the episodes in those slots (each seeded, so that results do
not depend on how episodes are batched), ``act(..., slots)`` acts in them.

Names (``gameplay play --navigator NAME``) resolve at run time, so importing :mod:`gameplay` never
imports :mod:`agents` or torch: a registered short name (``random``, ``template``...), a registered
prefix with an argument (``visitron:CHECKPOINT``, ``visitron:DIR1+DIR2`` (an ensemble), ``seq2seq:CHECKPOINT``, ``every:4``), or any
``module:Class`` (called with the options as keyword arguments). An asking policy may end in
``,budget=N`` (``every:4,budget=3``, ``always,budget=2``): at most N questions per episode
(:func:`split_budget`; ``agents.asking.policies.BudgetAsk`` counts them per slot).

A blind guide (the ``guide_blind`` rule) is a guide composed with a *localizer* (``filter``, ``random``,
``oracle``, ``learned:DIR``): ``make_lineup(..., localizer="filter")`` wraps the guide in
``agents.scripted.localizer.BlindGuide``, which asks the localizer where the navigator is and the guide
to answer from there; ``localizer="none"`` leaves a guide that plays both steps itself.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

from scenarios.errors import ScenarioError, one_line

__all__ = [
    "Policy",
    "AskingPolicy",
    "resolve",
    "make_lineup",
    "lineup_labels",
    "slot_ids",
    "reset_pairs",
    "split_budget",
    "REGISTRY",
    "NO_LOCALIZER",
    "PolicyNameError",
    "BudgetSpecError",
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
        "random": "agents.scripted.navigators:RandomNavigator",
        "oracle": "agents.scripted.navigators:OracleNavigator",
        "follower": "agents.scripted.navigators:FollowerNavigator",
        "target-only": "agents.scripted.navigators:FollowerNavigator",
        "human": "agents.scripted.human:HumanPolicy",
        "visitron": "agents.visitron.policy:visitron_navigator",
    },
    "questioner": {
        "template": "agents.scripted.questioner:TemplateQuestioner",
        "human": "agents.scripted.human:HumanPolicy",
        "seq2seq": "agents.seq2seq.policy:Seq2SeqPolicy",
    },
    "guide": {
        "template": "agents.scripted.guide:TemplateGuide",
        "random-answer": "agents.scripted.guide:RandomAnswerGuide",
        "human": "agents.scripted.human:HumanPolicy",
        "seq2seq": "agents.seq2seq.policy:Seq2SeqPolicy",
        "retrieval": "agents.seq2seq.policy:RetrievalGuide",
    },
    "asking": {
        "never": "agents.asking.policies:NeverAsk",
        "always": "agents.asking.policies:AlwaysAsk",
        "every": "agents.asking.policies:EveryK",
        "random": "agents.asking.policies:RandomAsk",
        "uncertainty": "agents.asking.policies:UncertaintyAsk",
        "oracle": "agents.asking.policies:OracleAsk",
        "learned": "agents.asking.policies:LearnedAsk",
        "rl": "agents.asking.policies:RLAsk",
    },
    "localizer": {
        "filter": "agents.scripted.localizer:FilterLocalizer",
        "random": "agents.scripted.localizer:RandomLocalizer",
        "oracle": "agents.scripted.localizer:OracleLocalizer",
        "learned": "agents.localizer.policy:LearnedLocalizer",
    },
}
#: The localizer name of a blind guide that locates the navigator itself (no :class:`BlindGuide` wrapper).
NO_LOCALIZER = "none"


class BudgetSpecError(PolicyNameError):
    """A malformed ``,budget=N`` suffix of an asking-policy name."""


def split_budget(name: str) -> tuple[str, int | None]:
    """``"every:4,budget=3"`` -> ``("every:4", 3)``; a name without the suffix -> ``(name, None)``.

    The budget is the most questions per episode (an integer >= 0); anything else after the last comma
    that looks like ``key=value`` is a :class:`BudgetSpecError` naming the spec.
    """
    base, sep, opt = name.rpartition(",")
    key, eq, value = opt.partition("=")
    if not sep or not eq or not key.strip().isidentifier():
        return name, None
    if key.strip() != "budget":
        raise BudgetSpecError(f"--asking {name!r}: unknown option {key.strip()!r}; the only one is budget=N")
    try:
        budget = int(value.strip())
    except ValueError:
        budget = -1
    if budget < 0 or not base:
        why = "no asking policy before it" if not base else f"N must be an integer >= 0, got {value!r}"
        raise BudgetSpecError(f"--asking {name!r}: budget=N: {why}")
    return base, budget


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

    ``role`` is navigator, questioner, guide, asking or localizer. A registered prefix takes its argument as the
    first positional parameter (``every:4`` -> ``EveryK("4")``); ``module:Class`` gets only options.
    """
    if not isinstance(name, str):
        return name
    if role not in REGISTRY:
        raise PolicyNameError(f"unknown role {role!r}; roles: {sorted(REGISTRY)}")
    if role == "asking":
        base, budget = split_budget(name)
        if budget is not None:
            inner = resolve(role, base, **options)
            return _load("agents.asking.policies:BudgetAsk", f"--asking {name!r}")(inner, budget)
    table = REGISTRY[role]
    head, sep, arg = name.partition(":")
    what = f"--{role} {name!r}"
    if head in table:
        factory = _load(table[head], what)
        if role == "navigator" and head == "target-only":
            options.setdefault("use_dialog", False)
        if not sep:
            return factory(**options)
        try:
            return factory(arg, **options)
        except ScenarioError as exc:
            if arg not in str(exc) and exc.args and isinstance(exc.args[0], str):
                exc.args = (f"{what}: {exc.args[0]}", *exc.args[1:])  # name the checkpoint; same type
            raise
        except Exception as exc:  # a checkpoint's files that its loader could not read
            if not (
                type(exc).__module__.startswith("safetensors") or isinstance(exc, (OSError, UnicodeError))
            ):
                raise
            raise PolicyNameError(
                f"{what}: cannot load {arg}: {type(exc).__name__}: {one_line(exc)[:300]}"
            ) from exc
    if sep and arg and ("." in head or arg[:1].isupper()):
        return _load(name, what)(**options)
    valid = ", ".join(sorted(table))
    raise PolicyNameError(f"{what}: unknown name; valid {role} names: {valid}, or module:Class")


def lineup_labels(
    navigator: str | Any,
    questioner: str | Any = "template",
    guide: str | Any = "template",
    asking: str | Any | None = None,
    localizer: str | Any | None = None,
) -> dict[str, str]:
    """Who played, as each episode record stores it (:attr:`gameplay.record.EpisodeRecord.lineup`):
    the agent specs as the user gave them (``asking`` and ``localizer`` only when there is one). A
    policy object, not a name, is labelled ``module:Class``. ``gameplay play`` and tournaments both
    label with this."""

    def label(spec: str | Any) -> str:
        return spec if isinstance(spec, str) else f"{type(spec).__module__}:{type(spec).__qualname__}"

    out = {"navigator": label(navigator), "questioner": label(questioner), "guide": label(guide)}
    if asking is not None:
        out["asking"] = label(asking)
    if localizer is not None:
        out["localizer"] = label(localizer)
    return out


def make_lineup(
    navigator: str | Any,
    questioner: str | Any = "template",
    guide: str | Any = "template",
    asking: str | Any | None = None,
    options: Mapping[str, Mapping[str, Any]] | None = None,
    localizer: str | Any | None = None,
) -> dict[str, Any]:
    """The three policies of a game, by name; ``asking`` wraps the navigator with an asking policy, and
    ``localizer`` (games with ``guide_blind``; not :data:`NO_LOCALIZER`) the guide with a localizer."""
    options = options or {}
    nav = resolve("navigator", navigator, **options.get("navigator", {}))
    if asking is not None:
        asker = resolve("asking", asking, **options.get("asking", {}))
        wrap = _load("agents.asking.policies:AskingNavigator", f"--asking {asking!r}")
        nav = wrap(nav, asker)
    guide_policy = resolve("guide", guide, **options.get("guide", {}))
    if localizer is not None and localizer != NO_LOCALIZER:
        loc = resolve("localizer", localizer, **options.get("localizer", {}))
        blind = _load("agents.scripted.localizer:BlindGuide", f"--localizer {localizer!r}")
        guide_policy = blind(loc, guide_policy)
    return {
        "navigator": nav,
        "questioner": resolve("questioner", questioner, **options.get("questioner", {})),
        "guide": guide_policy,
    }
