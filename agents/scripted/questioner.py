"""The template questioner: a few question templates conditioned on the target and what is in view.

When the guide cannot see the navigator (the ``guide_blind`` rule: the questioner's observation then
has ``room`` and ``moves``), each question first says where the navigator is: its room, the objects in
view by direction and its moves since the last answer (:func:`agents.scripted.language.describe_whereabouts`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from agents.scripted.common import SlotPolicy, _as_bool, _as_int
from agents.scripted.language import MAX_UTTERANCE, clean_text, describe_whereabouts, parse_tags

__all__ = ["TemplateQuestioner"]


def _article(name: str) -> str:
    return ("an " if name[:1].lower() in "aeiou" else "a ") + name


def _listing(items: Sequence[str]) -> str:
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


class TemplateQuestioner(SlotPolicy):
    """Asks from a few templates conditioned on the target and what is in view (``obs["tags"]``).

    With ``describe`` (the default) and a blind guide, the question starts with where the navigator is
    (see the module's docstring); ``describe=false`` asks as with a sighted guide.
    """

    salt = 5

    def __init__(
        self, seed_offset: int | str = 0, max_len: int | str = MAX_UTTERANCE, describe: bool | str = True
    ):
        super().__init__(seed_offset)
        self.max_len = _as_int(max_len, "max_len")
        self.describe = _as_bool(describe, "describe")

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        slots = self.slots_of(observations, slots)
        return [self.question(o, self.slot_state(s)) for o, s in zip(observations, slots)]

    def question(self, obs: Mapping[str, Any], rng: np.random.Generator) -> str:
        """One question for one observation, drawing variety from ``rng``."""
        if self.describe and "room" in obs:  # a blind guide: say where the navigator is first
            return self.description(obs, rng)
        target = clean_text(str(obs.get("target", "")), 64) or "goal"
        tags = parse_tags(str(obs.get("tags", "")))
        ahead = [t for t in tags.get("ahead", []) if t != target]
        seen = [(d, t) for d, names in tags.items() for t in names if t != target]
        options = [
            f"Which way should I go to find the {target}?",
            f"Where is the {target}?",
            "Where should I go next?",
        ]
        if ahead:
            k = min(len(ahead), 2)
            names = [ahead[i] for i in sorted(rng.choice(len(ahead), size=k, replace=False))]
            options.append(f"I see {_listing([_article(n) for n in names])} ahead. Where is the {target}?")
        if seen:
            d, t = seen[int(rng.integers(len(seen)))]
            where = "ahead of me" if d == "ahead" else ("behind me" if d == "behind" else f"on my {d}")
            options.append(f"Should I go toward the {t} {where}?")
        if any(target in names for names in tags.values()):
            options.append(f"I can see {_article(target)}. Is it in the goal room?")
        return clean_text(options[int(rng.integers(len(options)))], self.max_len)

    def description(self, obs: Mapping[str, Any], rng: np.random.Generator) -> str:
        """A blind guide's question: where the navigator is, what it sees and did, then what to do."""
        target = clean_text(str(obs.get("target", "")), 64) or "goal"
        asks = (f"Where is the {target}?", f"Which way to the {target}?", "Where should I go next?")
        return describe_whereabouts(
            str(obs.get("room", "")),
            parse_tags(str(obs.get("tags", ""))),
            int(obs["moves"]) if obs.get("moves") is not None else None,
            asks[int(rng.integers(len(asks)))],
            first=not obs.get("dialog"),
            max_len=self.max_len,
        )
