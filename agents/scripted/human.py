"""A person playing any role (navigator, questioner or guide) from the terminal.

:class:`HumanPolicy` shows each observation readably, reads one line and checks it against the rules,
asking again until the line is a legal move. ``input_fn``/``output_fn`` default to the terminal and
can be replaced (a script, a GUI, a test).
"""

from __future__ import annotations

import json
import math
import string
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from agents.scripted.common import action_space_of, ask_action, stop_action
from gameplay.state import FORWARD_CONE, TURN_ACTIONS, VIEWPOINT, turn_word

__all__ = ["HumanPolicy", "HumanInputEnded", "role_of"]

_PRINTABLE = frozenset(string.printable) - set("\n\r\x0b\x0c")
_TURN_KEYS = {"l": 0, "r": 1, "u": 2, "d": 3, "f": 4, "s": 5, "a": 6}
_TURN_HELP = {
    "left": "turn left 30 deg",
    "right": "turn right 30 deg",
    "up": "look up",
    "down": "look down",
    "forward": "go forward",
    "stop": "stop here",
    "ask": "ask a question",
}


class HumanInputEnded(EOFError):
    """The input ended (EOF) while the game waited for the person's move."""


def role_of(obs: Mapping[str, Any]) -> str:
    """Which role an observation is for: ``"guide"`` (has a path), ``"navigator"`` (has an action
    mask) or ``"questioner"``."""
    if "path" in obs:
        return "guide"
    return "navigator" if "action_mask" in obs else "questioner"


def _deg(rad: float) -> str:
    return f"{math.degrees(rad):+.0f} deg"


class HumanPolicy:
    """A person at the terminal plays whichever role the observation belongs to.

    Args:
        input_fn: reads one line given a prompt (default :func:`input`); EOF raises
            :class:`HumanInputEnded`.
        output_fn: shows one block of text (default :func:`print`).
        max_len: the longest utterance accepted (the game's ``max_utterance``).
        action_space: the navigator's action space when it cannot be told from the observation.
    """

    def __init__(
        self,
        input_fn: Callable[[str], str] = input,
        output_fn: Callable[[str], Any] = print,
        max_len: int = 512,
        action_space: str | None = None,
    ):
        self.input_fn = input_fn
        self.output_fn = output_fn
        self.max_len = int(max_len)
        self.action_space = action_space

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Nothing to reset: the person remembers the episode themselves."""

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[Any]:
        """Ask the person for one move per observation (one after the other)."""
        out: list[Any] = []
        for obs in observations:
            role = role_of(obs)
            if role == "navigator":
                out.append(self._navigate(obs))
            else:
                self.output_fn(self.describe(obs))
                prompt = "Your answer: " if role == "guide" else "Your question: "
                out.append(self._read_text(role, prompt))
        return out

    # ------------------------------------------------------------------ showing
    def describe(self, obs: Mapping[str, Any]) -> str:
        """The observation as text for the person playing its role."""
        role = role_of(obs)
        lines = [f"--- you are the {role}; the goal room contains a {obs.get('target', '?')} ---"]
        dialog = str(obs.get("dialog", "")).strip()
        lines.append("Dialog so far:" if dialog else "Dialog so far: (none)")
        lines += [f"  {line}" for line in dialog.split("\n") if line]
        if role == "guide":
            lines.append(f"The navigator asks: {obs.get('question', '')}")
            lines += self._describe_path(obs)
        else:
            lines.append(f"In view: {obs.get('tags') or '(nothing recognisable)'}")
            state = np.asarray(obs.get("state", np.zeros(4)))
            lines.append(f"Steps taken: {int(state[0])}, questions asked: {int(state[1])}")
            if role == "navigator":
                lines += self._describe_moves(obs)
        return "\n".join(lines)

    @staticmethod
    def _describe_path(obs: Mapping[str, Any]) -> list[str]:
        try:
            path = json.loads(obs["path"]) if isinstance(obs["path"], str) else obs["path"]
        except (TypeError, ValueError):
            return ["(the look-ahead path is unreadable)"]
        here = path.get("here", {})
        lines = [
            f"The navigator is in the {here.get('room', '?')}"
            + (
                " - the goal room."
                if here.get("in_goal")
                else f", {here.get('distance_to_goal', 0):.1f} m from the goal."
            )
        ]
        steps = path.get("steps", [])
        if steps:
            lines.append("The next steps of the shortest path:")
        room = here.get("room")
        for i, s in enumerate(steps, 1):
            parts = [
                f"{s.get('turn', '?')} ({_deg(float(s.get('rel_heading', 0.0)))})",
                f"{s.get('distance', 0):.1f} m",
            ]
            if s.get("stairs"):
                parts.append(f"{s['stairs']} the stairs")
            parts.append(("into the " if s.get("room") != room else "in the ") + str(s.get("room", "?")))
            room = s.get("room")
            if s.get("objects"):
                parts.append("sees " + ", ".join(s["objects"]))
            if s.get("in_goal"):
                parts.append("GOAL ROOM")
            lines.append(f"  {i}. " + "; ".join(parts))
        return lines

    def _describe_moves(self, obs: Mapping[str, Any]) -> list[str]:
        space = action_space_of(obs, self.action_space)
        mask = np.asarray(obs["action_mask"])
        cand = np.asarray(obs["candidates"], dtype=np.float64)
        n = int((cand[:, 3] > 0.5).sum())
        lines = ["Places you can go:" if n else "No places to go from here."]
        fwd = self._forward_candidate(cand)
        for k in range(n):
            rel, elev, dist = cand[k, :3]
            extra = ", up" if elev > 0.3 else (", down" if elev < -0.3 else "")
            mark = "  <- forward" if space != VIEWPOINT and k == fwd else ""
            lines.append(f"  {k + 1}: {turn_word(rel)} ({_deg(rel)}), {dist:.1f} m{extra}{mark}")
        if space == VIEWPOINT:
            keys = ["s = stop here"]
            if mask[ask_action(space)]:
                keys.append("a = ask a question")
            if n:
                keys.append(f"1-{n} = go to that place" if n > 1 else "1 = go to that place")
        else:
            keys = [
                f"{TURN_ACTIONS[a][0]} = {_TURN_HELP[TURN_ACTIONS[a]]}"
                for a in range(len(TURN_ACTIONS))
                if mask[a]
            ]
        lines.append("Actions: " + ", ".join(keys))
        return lines

    @staticmethod
    def _forward_candidate(cand: np.ndarray) -> int:
        valid = np.flatnonzero(cand[:, 3] > 0.5)
        if not len(valid):
            return -1
        rel = np.abs(cand[valid, 0])
        k = int(np.argmin(rel))
        return int(valid[k]) if rel[k] <= FORWARD_CONE else -1

    # ------------------------------------------------------------------ reading
    def _read(self, role: str, prompt: str) -> str:
        try:
            line = self.input_fn(prompt)
        except EOFError:
            raise HumanInputEnded(f"the input ended while waiting for the {role}'s move") from None
        if line is None:
            raise HumanInputEnded(f"the input ended while waiting for the {role}'s move")
        return str(line).rstrip("\r\n")

    def _read_text(self, role: str, prompt: str) -> str:
        while True:
            text = self._read(role, prompt).strip()
            if not text:
                self.output_fn("Please type something.")
            elif len(text) > self.max_len:
                self.output_fn(f"That is {len(text)} characters; at most {self.max_len}, please.")
            elif any(c not in _PRINTABLE for c in text):
                bad = sorted({c for c in text if c not in _PRINTABLE})
                self.output_fn(f"Please use plain ASCII characters only (not {''.join(bad)!r}).")
            else:
                return text

    def _navigate(self, obs: Mapping[str, Any]) -> int:
        self.output_fn(self.describe(obs))
        space = action_space_of(obs, self.action_space)
        mask = np.asarray(obs["action_mask"])
        while True:
            line = self._read("navigator", "Your move: ").strip().lower()
            action = self._parse_move(line, space, mask)
            if action is not None:
                return action
            self.output_fn(f"{line!r} is not a legal move here; " + self._describe_moves(obs)[-1])

    @staticmethod
    def _parse_move(line: str, space: str, mask: np.ndarray) -> int | None:
        if not line:
            return None
        if space == VIEWPOINT:
            if line in ("s", "stop"):
                a = stop_action(space)
            elif line in ("a", "ask"):
                a = ask_action(space)
            elif line.isdigit() and int(line) >= 1:
                a = 2 + int(line) - 1
            else:
                return None
        else:
            a = _TURN_KEYS.get(line)
            if a is None and line in TURN_ACTIONS:
                a = TURN_ACTIONS.index(line)
            if a is None:
                return None
        return a if 0 <= a < len(mask) and mask[a] else None
