"""Scripted guides: the template guide, which describes the look-ahead path in the language of
:mod:`agents.scripted.language`, and an uninformative random-answer guide."""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.scripted.common import SlotPolicy, _as_int
from agents.scripted.language import (
    DIRECTION_RE,
    LONG_STEP_M,
    MAX_UTTERANCE,
    STOP_RE,
    clean_text,
    direction_word,
)

__all__ = ["TemplateGuide", "RandomAnswerGuide", "DEFAULT_ANSWERS"]

_STEP_PHRASES: dict[str, tuple[str, ...]] = {
    "straight": (
        "go straight",
        "walk straight ahead",
        "continue straight",
        "keep going straight",
        "head straight on",
    ),
    "slightly left": ("bear slightly left", "veer slightly left", "go slightly left"),
    "slightly right": ("bear slightly right", "veer slightly right", "go slightly right"),
    "left": ("turn left", "go left", "take a left", "make a left"),
    "right": ("turn right", "go right", "take a right", "make a right"),
    "sharp left": ("take a sharp left", "turn sharp left", "make a hard left"),
    "sharp right": ("take a sharp right", "turn sharp right", "make a hard right"),
    "around": ("turn around", "turn around and go back"),
}
_FAR = (" and go a long way", " and keep going a long way", " all the way")
_STAIRS = {
    "up": (" up the stairs", " and climb up the stairs"),
    "down": (" down the stairs", " and take the stairs down"),
}
_INTO = (" into {room}", " to {room}", " through the door into {room}")
_JOIN = (", then ", ". Then ", ", ", " and then ")
_GOAL_END = (
    "The goal room is there, stop.",
    "That is the goal room, stop there.",
    "You will find the {target} there, stop.",
    "Stop when you get there, that's the room with the {target}.",
)
_GOAL_END_LANDMARK = (
    "Stop by the {obj}, that's the goal room.",
    "You will see the {obj}. The goal room is there, stop.",
)
_NOT_YET = ("Then ask me again.", "Keep going from there.", "", "After that, ask me again.")
_LANDMARK = ("You will see the {obj}.", "You should see the {obj}.", "Look for the {obj}.")
_IN_GOAL = (
    "You're in the goal room, stop here.",
    "You are already in the goal room, stop here.",
    "This is the room with the {target}, stop here.",
)
_NO_PATH = ("Sorry, I can't see a way from here.",)


def _safe_word(name: str) -> bool:
    """A room or object name that cannot be mistaken for a direction or a stop."""
    return (
        bool(name) and not DIRECTION_RE.search(name) and not STOP_RE.search(name) and "unlabelled" not in name
    )


def _room_phrase(room: str) -> str:
    return room if re.match(r"^(room|area) \d", room) else f"the {room}"


class TemplateGuide(SlotPolicy):
    """Answers from the look-ahead steps (``obs["path"]``) with direction and landmark templates.

    One clause per step (``"turn left"``, ``"go straight into the kitchen"``, ``"go straight up the
    stairs"``), joined with seeded variety; the answer ends with ``stop`` only when the path reaches
    the goal room, and is ``"You're in the goal room, stop here."`` (or a variant) inside it. Each
    step's direction is recoverable with :func:`parse_directions`.
    """

    salt = 3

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
        return [self.answer(o, self.slot_state(s)) for o, s in zip(observations, slots)]

    def answer(self, obs: Mapping[str, Any], rng: np.random.Generator) -> str:
        """The answer to one guide observation, drawing variety from ``rng``."""
        path = json.loads(obs["path"]) if isinstance(obs["path"], str) else obs["path"]
        target = clean_text(str(obs.get("target", "")), 64) or "target"
        here = path.get("here", {})
        pick = lambda options: options[int(rng.integers(len(options)))]  # noqa: E731
        if here.get("in_goal"):
            return clean_text(pick(_IN_GOAL).format(target=target), self.max_len)
        steps = list(path.get("steps", []))
        if not steps:
            return pick(_NO_PATH)
        for i, s in enumerate(steps):
            if s.get("in_goal"):
                steps, reached = steps[: i + 1], True
                break
        else:
            reached = False
        # draw every choice once, then write the longest version that fits
        dirs = [pick(_STEP_PHRASES[direction_word(float(s["rel_heading"]))]) for s in steps]
        stairs = [pick(_STAIRS[s["stairs"]]) if s.get("stairs") in _STAIRS else "" for s in steps]
        far = [pick(_FAR) if float(s.get("distance", 0.0)) >= LONG_STEP_M else "" for s in steps]
        into = [pick(_INTO) for _ in steps]
        joins = [pick(_JOIN) for _ in steps]
        last_objs = [o for o in steps[-1].get("objects", []) if _safe_word(o)]
        obj = clean_text(pick(last_objs), 64) if last_objs else ""
        if reached:
            end_tpl = pick(_GOAL_END_LANDMARK) if obj and rng.random() < 0.5 else pick(_GOAL_END)
        else:
            end_tpl = pick(_NOT_YET)
            if obj and rng.random() < 0.5:
                end_tpl = (pick(_LANDMARK) + " " + end_tpl).strip()
        ending = end_tpl.format(target=target, obj=obj)
        plain_ending = "Then stop." if reached else ""

        def write(n: int, rooms: bool, end: str) -> str:
            prev_room = here.get("room", "")
            parts = []
            for i in range(n):
                s = steps[i]
                clause = dirs[i] + stairs[i] + far[i]
                room = str(s.get("room", ""))
                if rooms and room != prev_room and _safe_word(room):
                    clause += into[i].format(room=_room_phrase(clean_text(room, 64)))
                prev_room = room
                parts.append(clause if i == 0 else joins[i] + clause)
            text = "".join(parts)
            text = text[:1].upper() + text[1:] + "."
            text = re.sub(r"\. (\w)", lambda m: ". " + m.group(1).upper(), text)
            return clean_text(f"{text} {end}".strip(), 10**6)

        for candidate in (write(len(steps), True, ending), write(len(steps), False, plain_ending)):
            if len(candidate) <= self.max_len:
                return candidate
        for n in range(len(steps) - 1, 0, -1):  # drop steps (and the stop) until it fits
            candidate = write(n, False, "")
            if len(candidate) <= self.max_len:
                return candidate
        return clean_text(dirs[0] + ".", self.max_len)


#: Plausible human-like guide answers, for the uninformative guide.
DEFAULT_ANSWERS: tuple[str, ...] = (
    "Go straight down the hallway.",
    "Turn left and go through the door.",
    "Turn right at the end of the hall.",
    "Turn around, you went the wrong way.",
    "Go upstairs and look in the bedrooms.",
    "Keep going, you are getting closer.",
    "It's in the room at the end of the hallway.",
    "Go back to the kitchen and take a left.",
    "Walk past the sofa and head toward the big window.",
    "Head into the bathroom next to the bedroom.",
    "You're close, it's in the next room.",
    "Go straight and then turn slightly right.",
    "Go down the stairs and walk toward the living room.",
    "Look for the door next to the painting.",
    "Sorry, I'm not sure. Try the other side of the house.",
    "Yes, keep going that way.",
)


class RandomAnswerGuide(SlotPolicy):
    """An uninformative guide: a random answer from a pool (default :data:`DEFAULT_ANSWERS`).

    ``answers`` is a list of strings, or a path to a text file (one answer a line) or a JSON list.
    """

    salt = 4

    def __init__(self, answers: Sequence[str] | str | None = None, seed_offset: int | str = 0):
        super().__init__(seed_offset)
        if answers is None:
            pool = list(DEFAULT_ANSWERS)
        elif isinstance(answers, str):
            pool = _read_answers(answers)
        else:
            pool = [str(a) for a in answers]
        pool = [clean_text(a) for a in pool]
        self.answers = [a for a in pool if a]
        if not self.answers:
            raise ValueError("RandomAnswerGuide: the answer pool is empty")

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        slots = self.slots_of(observations, slots)
        return [self.answers[int(self.slot_state(s).integers(len(self.answers)))] for s in slots]


def _read_answers(path: str) -> list[str]:
    from scenarios.errors import DataFileError

    p = Path(path).expanduser()
    if not p.is_file():
        raise DataFileError(p, "answer pool file not found")
    text = p.read_text(encoding="utf-8", errors="replace")
    if p.suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise DataFileError(p, f"not valid JSON ({exc})") from None
        if not isinstance(data, list) or not all(isinstance(a, str) for a in data):
            raise DataFileError(p, "expected a JSON list of answer strings")
        return data
    return [line for line in text.splitlines() if line.strip()]
