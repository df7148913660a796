"""The template questioner: a few question templates conditioned on the target and what is in view."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from agents.scripted.common import SlotPolicy, _as_int
from agents.scripted.language import MAX_UTTERANCE, clean_text, parse_tags

__all__ = ["TemplateQuestioner"]


def _article(name: str) -> str:
    return ("an " if name[:1].lower() in "aeiou" else "a ") + name


def _listing(items: Sequence[str]) -> str:
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


class TemplateQuestioner(SlotPolicy):
    """Asks from a few templates conditioned on the target and what is in view (``obs["tags"]``)."""

    salt = 5

    def __init__(self, seed_offset: int | str = 0, max_len: int | str = MAX_UTTERANCE):
        super().__init__(seed_offset)
        self.max_len = _as_int(max_len, "max_len")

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
