"""The small language the template guide speaks and the dialog-following navigator reads.

Each look-ahead step of the guide's answer is one clause holding exactly one direction phrase
(``straight``, ``slightly left``, ``left``, ``around``...), and the answer says ``stop`` only when the
described path ends in the goal room. :func:`parse_directions` reads it back (and reads human-like
answers the same way).

When the guide cannot see the navigator (the ``guide_blind`` rule), the template questioner says where
the navigator is (:func:`describe_whereabouts`: the room, the objects in view by direction, the moves
since the last answer) and the filter localizer reads it back (:func:`parse_whereabouts`).
"""

from __future__ import annotations

import math
import re
import string
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from scenarios.graph import wrap_angle

__all__ = [
    "TURN_ANGLES",
    "LONG_STEP_M",
    "MAX_UTTERANCE",
    "parse_answers",
    "parse_plan",
    "parse_directions",
    "direction_word",
    "parse_tags",
    "clean_text",
    "WHEREABOUTS_DIRECTIONS",
    "Whereabouts",
    "describe_whereabouts",
    "parse_whereabouts",
]

_PRINTABLE = frozenset(string.printable)
#: The longest utterance the env accepts (characters).
MAX_UTTERANCE = 512

#: The angle (radians, + = right) each direction word of the guide stands for; the guide names a
#: relative heading by the nearest of these (:func:`direction_word`).
TURN_ANGLES: dict[str, float] = {
    "straight": 0.0,
    "slightly left": -math.pi / 4,
    "slightly right": math.pi / 4,
    "left": -math.pi / 2,
    "right": math.pi / 2,
    "sharp left": -3 * math.pi / 4,
    "sharp right": 3 * math.pi / 4,
    "around": math.pi,
}
_SYNONYMS = {"hard left": "sharp left", "hard right": "sharp right"}


def parse_answers(dialog: str) -> list[str]:
    """The guide's answers in a dialog text (``"Q: ...\\nA: ...\\n"`` lines), oldest first."""
    return [line[3:] for line in dialog.split("\n") if line.startswith("A: ")]


DIRECTION_RE = re.compile(
    r"(?<!on your )(?<!on the )(?<!to your )(?<!all )"
    r"\b(slightly left|slightly right|sharp left|sharp right|hard left|hard right|left"
    r"|right(?!\s+(?:here|there|now|away|next to|in front|beside)\b)|around|straight)\b",
    re.IGNORECASE,
)
STOP_RE = re.compile(r"(?<!don't )(?<!do not )(?<!not )\bstop\b", re.IGNORECASE)


_FAR_RE = re.compile(r"\b(long way|all the way)\b", re.IGNORECASE)
#: A step at least this long (metres) is "a long way" in the guide's answers.
LONG_STEP_M = 3.5


def parse_plan(answer: str) -> tuple[list[tuple[str, bool]], bool]:
    """Read a guide answer as ([(turn word, far), ...] in order, whether to stop at the end).

    ``far`` is set when the clause of that direction says "a long way" (a step of at least
    :data:`LONG_STEP_M` metres). Landmark phrases like "on your left" are not moves.
    """
    found = list(DIRECTION_RE.finditer(answer))
    steps = []
    for i, m in enumerate(found):
        end = found[i + 1].start() if i + 1 < len(found) else len(answer)
        word = m.group(1).lower()
        steps.append((_SYNONYMS.get(word, word), bool(_FAR_RE.search(answer, m.end(), end))))
    return steps, bool(STOP_RE.search(answer))


def parse_directions(answer: str) -> tuple[list[str], bool]:
    """Read a guide answer as (turn words in order, whether to stop at the end).

    ``"Turn left, then go straight into the kitchen. The goal room is there, stop."`` gives
    ``(["left", "straight"], True)``.
    """
    steps, stop = parse_plan(answer)
    return [w for w, _ in steps], stop


def direction_word(rel_heading: float) -> str:
    """The guide's word for a relative heading (radians, + = right): the nearest of :data:`TURN_ANGLES`
    (straight within 22.5 degrees, slightly left/right, left/right, sharp left/right, around)."""
    d = math.degrees(float(wrap_angle(rel_heading)))
    a, side = abs(d), ("right" if d > 0 else "left")
    if a < 22.5:
        return "straight"
    if a < 67.5:
        return f"slightly {side}"
    if a < 112.5:
        return side
    if a < 157.5:
        return f"sharp {side}"
    return "around"


def parse_tags(tags: str) -> dict[str, list[str]]:
    """``"ahead: sofa, tv; left: fridge"`` -> ``{"ahead": ["sofa", "tv"], "left": ["fridge"]}``."""
    out: dict[str, list[str]] = {}
    for part in tags.split(";"):
        word, sep, names = part.partition(":")
        if sep:
            out[word.strip()] = [n.strip() for n in names.split(",") if n.strip()]
    return out


def clean_text(text: str, max_len: int = MAX_UTTERANCE) -> str:
    """One line of printable text (whitespace runs become one space), cut at a word to ``max_len``."""
    text = str(text)
    if not text.isascii() or not text.isprintable():  # rare: replace what the env would refuse
        text = "".join(c if c in _PRINTABLE else " " for c in text)
    text = " ".join(text.split())
    if len(text) > max_len:
        cut = text[: max_len + 1].rsplit(" ", 1)[0] if " " in text[:max_len] else text[:max_len]
        text = cut[:max_len].rstrip()
    return text


# ----------------------------------------------------------------------------- whereabouts
#: How a navigator the guide cannot see names each direction of its tags (``obs["tags"]``), in order.
WHEREABOUTS_DIRECTIONS: dict[str, str] = {
    "ahead": "Ahead of me",
    "slightly left": "Slightly to my left",
    "slightly right": "Slightly to my right",
    "left": "To my left",
    "right": "To my right",
    "behind": "Behind me",
}
_PHRASE_WORD = {v.lower(): k for k, v in WHEREABOUTS_DIRECTIONS.items()}
_ROOM_RE = re.compile(r"\bI'm in (?:the )?([^.]+?)\.", re.IGNORECASE)
_SEEN_RE = re.compile(
    "(" + "|".join(sorted(_PHRASE_WORD, key=len, reverse=True)) + r"): ([^.]*)\.", re.IGNORECASE
)
_MOVES_RE = re.compile(r"\bI've moved (\d+) steps? since\b|\bI haven't moved\b", re.IGNORECASE)


@dataclass(frozen=True)
class Whereabouts:
    """What a description says of the navigator: its room, the objects it sees by direction word
    (``ahead``, ``left``...) and its moves since the last answer (None where it does not say)."""

    room: str | None = None
    seen: dict[str, list[str]] = field(default_factory=dict)
    moves: int | None = None


def _room_phrase(room: str) -> str:
    return room if re.match(r"^(room|area) \d", room) else f"the {room}"


def describe_whereabouts(
    room: str,
    seen: Mapping[str, Sequence[str]],
    moves: int | None,
    ask: str,
    first: bool = False,
    max_len: int = MAX_UTTERANCE,
) -> str:
    """``"I'm in the kitchen. Ahead of me: stove, fridge. To my left: table. I've moved 4 steps since
    your last answer. Where is the lamp?"``: the room, the objects ``seen`` by direction word (those of
    :data:`WHEREABOUTS_DIRECTIONS`), the moves (``first``: no answer yet, so "since the start"), then
    ``ask``. Objects are left out, the last of a round over the directions first, until it fits
    ``max_len``; :func:`parse_whereabouts` reads it back."""
    order = [w for w in WHEREABOUTS_DIRECTIONS if seen.get(w)]
    names = {w: [clean_text(n, 64).replace(".", "").replace(",", "") for n in seen[w]] for w in order}
    ranked = [(w, n) for k in range(max((len(v) for v in names.values()), default=0)) for w in order
              for n in names[w][k : k + 1]]  # fmt: skip
    since = "the start" if first else "your last answer"
    if moves is None:
        went = ""
    elif moves == 0:
        went = "I haven't moved yet." if first else "I haven't moved since your last answer."
    else:
        went = f"I've moved {moves} step{'s' if moves != 1 else ''} since {since}."
    head = f"I'm in {_room_phrase(clean_text(room, 64).replace('.', ''))}."

    def write(m: int) -> str:
        kept = {w: [n for w2, n in ranked[:m] if w2 == w] for w in order}
        parts = [f"{WHEREABOUTS_DIRECTIONS[w]}: {', '.join(kept[w])}." for w in order if kept[w]]
        return " ".join([head, *parts, went, ask]).replace("  ", " ").strip()

    for m in range(len(ranked), -1, -1):
        text = write(m)
        if len(text) <= max_len:
            return text
    return clean_text(write(0), max_len)


def parse_whereabouts(text: str) -> Whereabouts:
    """Read :func:`describe_whereabouts` back (any text: what it does not say is None or empty).

    Case and the spaces a tokenizer's decoding leaves around punctuation (``"i ' m in the kitchen ."``,
    as an uncased seq2seq questioner says it) are ignored; names come back lower-cased, as the house
    spells its rooms and tags."""
    text = re.sub(r"\s*'\s*", "'", text)
    text = re.sub(r"\s+([.,:?!])", r"\1", text)
    room = _ROOM_RE.search(text)
    seen: dict[str, list[str]] = {}
    for m in _SEEN_RE.finditer(text):
        seen.setdefault(_PHRASE_WORD[m.group(1).lower()], []).extend(
            n.strip().lower() for n in m.group(2).split(",") if n.strip()
        )
    moved = _MOVES_RE.search(text)
    moves = None if moved is None else int(moved.group(1) or 0)
    return Whereabouts(room.group(1).strip().lower() if room else None, seen, moves)
