"""Listeners that score a guide's candidate answers: how well would a navigator who hears this answer
take the look-ahead steps? Pragmatic reranking (Fried et al. 2018, Speaker-Follower) keeps the
candidate a listener follows best (:class:`agents.seq2seq.policy.Seq2SeqPolicy`, option ``rerank=K``).

The listener here is the scripted follower's reading of an answer
(:func:`agents.scripted.language.parse_plan`): the turn words in order, then stop or not. It is cheap
(no model), and it is what :class:`agents.scripted.navigators.FollowerNavigator` does with the answer.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

from agents.scripted.language import TURN_ANGLES, direction_word, parse_plan
from scenarios.graph import wrap_angle

__all__ = ["LISTENERS", "follower_score", "path_moves"]

#: A turn word within this angle of the true turn still takes the follower to the right neighbour
#: most of the time (the follower picks the candidate nearest the word's angle): half credit.
_NEAR = math.radians(45.0)


def path_moves(path: str | Mapping[str, Any]) -> tuple[list[float], bool]:
    """(relative turns of the look-ahead steps up to the first one in the goal room, whether the
    look-ahead reaches the goal room; True also when the navigator is in it already)."""
    p = json.loads(path) if isinstance(path, str) else path
    if p.get("here", {}).get("in_goal"):
        return [], True
    turns = []
    for s in p.get("steps", []):
        turns.append(float(s.get("rel_heading", 0.0)))
        if s.get("in_goal"):
            return turns, True
    return turns, False


def follower_score(path: str | Mapping[str, Any], answer: str) -> float:
    """How far the follower gets along the look-ahead with ``answer``, in steps.

    Each parsed turn word, in order, scores 1 when it is the guide's word for the step's turn
    (:func:`~agents.scripted.language.direction_word`), 0.5 when its angle is within 45 degrees of the
    turn, and ends the count otherwise. When the look-ahead reaches the goal room, saying stop after
    all its steps scores 1 more, and every word past the goal costs 0.5 (it walks the listener out);
    when it does not, saying stop costs 1 (the listener would stop short).
    """
    turns, reaches = path_moves(path)
    words, stop = parse_plan(answer)
    score, matched = 0.0, 0
    for word, _ in words[: len(turns)]:
        true = turns[matched]
        if word == direction_word(true):
            score += 1.0
        elif abs(float(wrap_angle(TURN_ANGLES[word] - true))) <= _NEAR:
            score += 0.5
        else:
            break
        matched += 1
    if reaches:
        if stop and matched == len(turns):
            score += 1.0
        score -= 0.5 * max(0, len(words) - len(turns))
    elif stop:
        score -= 1.0
    return score


#: Listener name (the ``listener=`` option of ``seq2seq:DIR``) -> score(path, answer).
LISTENERS = {"follower": follower_score}
