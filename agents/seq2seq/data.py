"""Inputs and training examples of the seq2seq Guide and Questioner (:mod:`agents.seq2seq.model`).

One serialisation serves training and play: :func:`guide_input` and :func:`questioner_input` turn what
a role observes in the game (the env's ``target``, ``dialog``, ``question``, ``path`` / ``tags``) into the
model's source text, and :func:`step_features` the guide's look-ahead into numbers. Examples come from

* human dialogs: NDH instances (:func:`ndh_examples`; the guide of an instance's last question saw its
  ``planner_path``, rebuilt here into the look-ahead steps the env would show) and whole CVDN dialogs
  (:func:`cvdn_examples`; the guide saw the shortest path from where the question was asked);
* R2R paths (:func:`r2r_examples`): the look-ahead the env would show from a path's start, and the
  human instruction (the part of it that covers the look-ahead), in the ``human`` style: the speaker
  data of Speaker-Follower;
* scripted play: :func:`scripted_examples` plays FollowerNavigator + TemplateQuestioner + TemplateGuide
  in the env and records each (observation, utterance) through :class:`RecordingPolicy`.

The source text starts with a style word (``human`` or ``scripted``; ``r2r`` for the R2R examples of a
guide trained with ``r2r_style: r2r``), so one model pretrained on scripted dialogs and fine-tuned on
human ones can speak either way when asked.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from agents.scripted.language import parse_tags
from gameplay.policy import slot_ids
from gameplay.state import turn_word
from scenarios.datasets import CVDNDialog, NDHInstance, R2RPath
from scenarios.graph import wrap_angle
from scenarios.scene import DialogTurn, Scene

__all__ = [
    "GUIDE",
    "QUESTIONER",
    "ROLES",
    "STYLES",
    "N_STEP_FEATURES",
    "Example",
    "dialog_text_of",
    "render_dialog",
    "path_text",
    "guide_input",
    "questioner_input",
    "step_features",
    "lookahead_from_path",
    "tags_by_direction",
    "arrival_heading",
    "StepsSinceAnswer",
    "RecordingPolicy",
    "example_from_observation",
    "ndh_examples",
    "cvdn_examples",
    "describes",
    "r2r_examples",
    "instruction_prefix",
    "scripted_examples",
    "save_examples",
    "load_examples",
]

GUIDE, QUESTIONER = "guide", "questioner"
ROLES = (GUIDE, QUESTIONER)
STYLES = ("human", "scripted", "r2r")
#: Numbers per look-ahead step: sin, cos of the turn, stairs up, stairs down, distance / 5 m, in goal, valid.
N_STEP_FEATURES = 7
#: Objects named per room in the guide's input (the room's objects are listed once, on entering it).
MAX_OBJECTS = 8


@dataclass
class Example:
    """One training pair: the serialised input of a role and the utterance it should produce."""

    role: str
    source: str
    target: str
    scan: str
    origin: str  # "ndh", "cvdn" or "scripted"
    features: list[list[float]] | None = None  # (lookahead, N_STEP_FEATURES) for the guide
    observation: dict | None = None  # the text fields the role saw (for the template baselines)

    def to_json(self) -> str:
        return json.dumps(asdict(self), separators=(",", ":"))


# ----------------------------------------------------------------------------- serialisation
def dialog_text_of(turns: Sequence[DialogTurn]) -> str:
    """Human dialog turns as the env's dialog text (``"Q: ...\\nA: ...\\n"``, one line per utterance)."""
    return "".join(f"{'Q' if t.speaker == 'navigator' else 'A'}: {' '.join(t.text.split())}\n" for t in turns)


def render_dialog(dialog_text: str) -> str:
    """The dialog so far for the model: newest utterance first, so that truncating the source from the
    right drops the oldest turns. ``Q:`` becomes ``[NAV]``, ``A:`` ``[GUI]``."""
    out = []
    for line in reversed(dialog_text.splitlines()):
        if line.startswith("Q: "):
            out.append("[NAV] " + line[3:])
        elif line.startswith("A: "):
            out.append("[GUI] " + line[3:])
    return " ".join(out)


def _as_path(path: str | Mapping[str, Any]) -> Mapping[str, Any]:
    return json.loads(path) if isinstance(path, str) else path


def path_text(path: str | Mapping[str, Any], max_objects: int = MAX_OBJECTS) -> str:
    """The guide's look-ahead (the env's ``path`` JSON or its dict) as text, one clause per step::

        here: room 7, 8.4 m to goal. 1: left -90 2.1 m room 3 (bed, lamp). 2: straight 1.9 m up stairs goal.

    A room's objects (at most ``max_objects``) are named when the path enters it.
    """
    p = _as_path(path)
    here = p.get("here", {})
    room = str(here.get("room", ""))
    where = "in goal" if here.get("in_goal") else f"{float(here.get('distance_to_goal', 0.0)):.1f} m to goal"
    parts = [f"here: {room}, {where}."]
    for k, s in enumerate(p.get("steps", []), 1):
        deg = int(round(math.degrees(float(s.get("rel_heading", 0.0))) / 15.0) * 15)
        clause = f"{k}: {s.get('turn', '')} {deg} {float(s.get('distance', 0.0)):.1f} m"
        if s.get("stairs"):
            clause += f" {s['stairs']} stairs"
        if s.get("room") != room:
            room = str(s.get("room", ""))
            objs = list(s.get("objects", []))[:max_objects]
            clause += f" {room}" + (f" ({', '.join(objs)})" if objs else "")
        if s.get("in_goal"):
            clause += " goal"
        parts.append(clause + ".")
    return " ".join(parts)


def guide_input(
    target: str,
    dialog_text: str,
    question: str,
    path: str | Mapping[str, Any],
    style: str = "human",
    max_objects: int = MAX_OBJECTS,
) -> str:
    """The guide's source text: style, target, the question, the look-ahead, then the dialog so far
    (newest first). The same function builds training inputs and, in play, the policy's inputs."""
    q = " ".join(str(question).split())
    return f"{style} [TAR] {target} [NAV] {q} [SEP] {path_text(path, max_objects)} [SEP] {render_dialog(dialog_text)}".strip()


def questioner_input(
    target: str,
    dialog_text: str,
    tags: str,
    steps_since: int,
    style: str = "human",
    room: str | None = None,
    moves: int | None = None,
) -> str:
    """The questioner's source text: style, target, the moves since the last answer, what is in view by
    direction (the env's ``tags``), then the dialog so far (newest first).

    With a blind guide the env also tells the questioner its ``room`` and ``moves`` (viewpoint changes
    since the last answer); they come after the moves as ``here: room, N moves.``, so the model learns to
    describe where it is only when the guide cannot see it (sighted inputs are unchanged)."""
    moved = (
        f"moved {int(steps_since)} steps since the last answer"
        if dialog_text
        else f"moved {int(steps_since)} steps"
    )
    here = ""
    if room is not None:
        n = "" if moves is None else f", {int(moves)} moves"
        here = f" here: {' '.join(str(room).split())}{n}."
    return (
        f"{style} [TAR] {target} [SEP] {moved}.{here} [SEP] {tags} [SEP] {render_dialog(dialog_text)}".strip()
    )


def step_features(path: str | Mapping[str, Any], lookahead: int) -> np.ndarray:
    """(lookahead, N_STEP_FEATURES) float32 numbers of the look-ahead steps (zero rows past the path)."""
    out = np.zeros((lookahead, N_STEP_FEATURES), dtype=np.float32)
    for k, s in enumerate(_as_path(path).get("steps", [])[:lookahead]):
        a = float(s.get("rel_heading", 0.0))
        up, down = float(s.get("stairs") == "up"), float(s.get("stairs") == "down")
        out[k] = (
            math.sin(a),
            math.cos(a),
            up,
            down,
            float(s.get("distance", 0.0)) / 5.0,
            float(bool(s.get("in_goal"))),
            1.0,
        )
    return out


# ----------------------------------------------------------------------------- what the env would show
def lookahead_from_path(
    scene: Scene, path: Sequence[str], heading: float, end_panos: Iterable[str], lookahead: int = 5
) -> dict:
    """The env's guide ``path`` JSON (as a dict) for an arbitrary path from ``path[0]`` with the navigator
    facing ``heading``: the same fields and rounding as :meth:`gameplay.state.GameState.guide_path_text`."""
    g = scene.graph
    ends = [v for v in end_panos if v in g]
    goal_idx = np.array([g.idx(v) for v in ends], dtype=np.int64)
    in_goal = set(ends)
    here = path[0]
    dist = float(g.dist[g.idx(here), goal_idx].min()) if len(goal_idx) else float("inf")
    steps, h_prev = [], float(heading)
    ids = list(path[: lookahead + 1])
    for a_id, b_id in zip(ids[:-1], ids[1:]):
        a, b = g.idx(a_id), g.idx(b_id)
        if a == b:
            continue
        h = float(g.heading[a, b])
        dz = float(g.positions[b, 2] - g.positions[a, 2])
        steps.append(
            {
                "viewpoint": b_id,
                "turn": turn_word(h - h_prev),
                "rel_heading": round(float(wrap_angle(h - h_prev)), 4),
                "stairs": "up" if dz > 1.0 else ("down" if dz < -1.0 else ""),
                "distance": round(float(g.dist[a, b]), 3),
                "room": scene.room_name(b_id),
                "objects": list(scene.room_objects(b_id)),
                "in_goal": b_id in in_goal,
            }
        )
        h_prev = h
    return {
        "here": {
            "room": scene.room_name(here),
            "in_goal": here in in_goal,
            "distance_to_goal": round(dist, 3),
        },
        "steps": steps,
    }


def tags_by_direction(scene: Scene, viewpoint: str, heading: float) -> str:
    """The env's questioner ``tags`` text at ``viewpoint`` facing ``heading``: computed by
    :meth:`gameplay.state.GameState.tags_by_direction` itself (on a stand-in holding only the fields it
    reads), so that training inputs stay identical to what the env shows."""
    from types import SimpleNamespace

    from gameplay.state import GameState

    here = SimpleNamespace(
        scene=scene, graph=scene.graph, pos=scene.graph.idx(viewpoint), heading=float(heading)
    )
    return GameState.tags_by_direction(here)  # type: ignore[arg-type]


def arrival_heading(scene: Scene, history: Sequence[str], default: float) -> float:
    """The heading of the last move of ``history`` (what the env's navigator faces after it), else ``default``."""
    g = scene.graph
    for a, b in zip(reversed(history[:-1]), reversed(history[1:])):
        if a != b:
            return float(g.heading[g.idx(a), g.idx(b)])
    return float(default)


# ----------------------------------------------------------------------------- human dialogs
def _qa_pairs(turns: Sequence[DialogTurn]) -> list[tuple[int, int]]:
    """Indices (question, answer) of consecutive navigator -> guide turns."""
    return [
        (i, i + 1)
        for i in range(len(turns) - 1)
        if turns[i].speaker == "navigator" and turns[i + 1].speaker == "guide"
    ]


def _steps_since(turns: Sequence[DialogTurn], q: int) -> int:
    prev = [t.nav_idx for t in turns[:q] if t.speaker == "guide"]
    return max(0, turns[q].nav_idx - (prev[-1] if prev else 0))


def _pair_examples(
    role: str,
    scene: Scene,
    turns: Sequence[DialogTurn],
    q: int,
    target: str,
    history: Sequence[str],
    guide_path: Sequence[str],
    end_panos: Sequence[str],
    start_heading: float,
    origin: str,
    lookahead: int,
    blind: bool = False,
) -> Example | None:
    question, answer = turns[q].text, turns[q + 1].text
    utterance = " ".join((answer if role == GUIDE else question).split())
    if not utterance:
        return None
    heading = arrival_heading(scene, history, start_heading)
    dialog = dialog_text_of(turns[:q])
    steps = _steps_since(turns, q)
    if role == GUIDE:
        path = lookahead_from_path(scene, guide_path, heading, end_panos, lookahead)
        obs = {"target": target, "dialog": dialog, "question": " ".join(question.split()), "path": path}
    else:
        obs = {"target": target, "dialog": dialog, "tags": tags_by_direction(scene, history[-1], heading)}
        room = scene.room_name(history[-1])
        if blind and describes(utterance, room, obs["tags"]):
            obs.update(room=room, moves=steps)
    return example_from_observation(role, obs, utterance, scene.name, steps, lookahead, "human", origin)


#: Phrases by which a question says where the navigator is (see :func:`describes`).
_WHEREABOUTS_PHRASES = re.compile(
    r"\b(i'?m in|i am in|i'?m at|i am at|i'?m standing|i am standing|i see|i can see)\b"
)


def describes(question: str, room: str, tags: str) -> bool:
    """Whether a human question says where the navigator is: it names the room (unless the room is only
    an id, "room 7"), or an object in view (the env's ``tags``), or says "I'm in", "I see"..."""
    q = " " + " ".join(re.findall(r"[a-z']+", question.lower())) + " "
    if _WHEREABOUTS_PHRASES.search(q):
        return True
    if room and not re.match(r"^(room|area) \d|^unlabelled", room) and f" {room.lower()} " in q:
        return True
    names = {n.lower() for seen in parse_tags(tags).values() for n in seen}
    return any(f" {n} " in q for n in names)


def ndh_examples(
    instances: Iterable[NDHInstance],
    scenes: Mapping[str, Scene],
    role: str,
    lookahead: int = 5,
    blind: bool = False,
) -> list[Example]:
    """One example per NDH instance with a dialog: its last question-answer pair, asked at
    ``start_pano``. The guide saw the instance's ``planner_path``; the navigator faced the direction of
    its last move (``nav_history``), or the instance's start heading when it had not moved.

    ``blind`` (questioner): questions that describe where the navigator is (:func:`describes`) also get
    the blind guide's ``room`` and ``moves`` in their input, as the env gives them with ``guide_blind``."""
    out = []
    for inst in instances:
        pairs = _qa_pairs(inst.dialog)
        if not pairs or pairs[-1][1] != len(inst.dialog) - 1 or inst.scan not in scenes:
            continue
        history = inst.nav_history or (inst.start_pano,)
        ex = _pair_examples(
            role,
            scenes[inst.scan],
            inst.dialog,
            pairs[-1][0],
            inst.target,
            history,
            inst.planner_path,
            inst.end_panos,
            inst.start_heading,
            "ndh",
            lookahead,
            blind,
        )
        if ex is not None:
            out.append(ex)
    return out


def cvdn_examples(
    dialogs: Iterable[CVDNDialog],
    scenes: Mapping[str, Scene],
    role: str,
    lookahead: int = 5,
    blind: bool = False,
) -> list[Example]:
    """Every question-answer pair of whole CVDN dialogs; the guide saw the shortest path from where the
    question was asked to the closest goal viewpoint (``blind``: as in :func:`ndh_examples`)."""
    out = []
    for d in dialogs:
        scene = scenes.get(d.scan)
        if scene is None:
            continue
        g = scene.graph
        for q, _ in _qa_pairs(d.dialog):
            k = min(d.dialog[q].nav_idx, len(d.nav_steps) - 1)
            here = d.nav_steps[k]
            goal, _ = g.closest(here, [v for v in d.end_panos if v in g])
            ex = _pair_examples(
                role,
                scene,
                d.dialog,
                q,
                d.target,
                d.nav_steps[: k + 1],
                g.shortest_path(here, goal),
                d.end_panos,
                d.start_heading,
                "cvdn",
                lookahead,
                blind,
            )
            if ex is not None:
                out.append(ex)
    return out


# ----------------------------------------------------------------------------- R2R speaker data
def instruction_prefix(text: str, share: float) -> str:
    """The shortest prefix of whole sentences of ``text`` holding at least ``share`` of its words (all of
    it when ``share >= 1``): the part of an R2R instruction that covers the first steps of its path,
    assuming the words spread evenly over the steps."""
    text = " ".join(str(text).split())
    if share >= 1.0:
        return text
    sentences = [x for x in re.split(r"(?<=[.!?])\s+", text) if x]
    total = sum(len(x.split()) for x in sentences)
    kept, n = [], 0
    for x in sentences:
        kept.append(x)
        n += len(x.split())
        if n >= share * total:
            break
    return " ".join(kept)


def r2r_examples(
    paths: Iterable[R2RPath], scenes: Mapping[str, Scene], lookahead: int = 5, style: str = "human"
) -> list[Example]:
    """One guide example per R2R instruction of a path in ``scenes``: the look-ahead from the path's
    start (heading as published), with the goal region the room of its last viewpoint, and the
    instruction cut to the sentences that cover the first ``lookahead`` steps
    (:func:`instruction_prefix`). The target named in the input is an object of the last room (chosen
    by the path id), else that room's name: R2R has no target object."""
    out = []
    for p in paths:
        scene = scenes.get(p.scan)
        if scene is None or any(v not in scene.graph for v in p.path):
            continue
        last = p.path[-1]
        region = scene.region(last)
        ends = scene.region_viewpoints.get(region, (last,)) if region is not None else (last,)
        path = lookahead_from_path(scene, p.path, p.heading, ends, lookahead)
        objs = scene.room_objects(last)
        target = objs[p.path_id % len(objs)] if objs else scene.room_name(last)
        share = lookahead / max(1, len(p.path) - 1)
        obs = {"target": target, "dialog": "", "question": "Where should I go?", "path": path}
        for ins in p.instructions:
            utterance = instruction_prefix(ins, share)
            if utterance:
                out.append(
                    example_from_observation(GUIDE, obs, utterance, p.scan, 0, lookahead, style, "r2r")
                )
    return out


# ----------------------------------------------------------------------------- scripted play
class StepsSinceAnswer:
    """Per-slot count of navigation steps since the last exchange, from the questioner's
    ``obs["state"][0]`` (steps so far); used by the recorder and the seq2seq questioner alike."""

    def __init__(self) -> None:
        self._last: dict[int, int] = {}

    def reset(self, n: int, slots: Sequence[int] | None = None) -> None:
        if slots is None:
            self._last = {}
            slots = range(n)
        for s in slots:
            self._last[int(s)] = 0

    def update(self, slot: int, obs: Mapping[str, Any]) -> int:
        steps = int(round(float(obs["state"][0])))
        n = max(0, steps - self._last.get(slot, 0))
        self._last[slot] = steps
        return n


def example_from_observation(
    role: str,
    obs: Mapping[str, Any],
    utterance: str,
    scan: str,
    steps_since: int = 0,
    lookahead: int = 5,
    style: str = "scripted",
    origin: str = "scripted",
) -> Example:
    """The example of one observation of ``role`` (the env's, or one rebuilt from human data) and the
    utterance said to it."""
    if role == GUIDE:
        path = _as_path(obs["path"])
        seen = {"target": obs["target"], "dialog": obs["dialog"], "question": obs["question"], "path": path}
        src = guide_input(obs["target"], obs["dialog"], obs["question"], path, style)
        return Example(GUIDE, src, utterance, scan, origin, step_features(path, lookahead).tolist(), seen)
    seen = {
        "target": obs["target"],
        "dialog": obs["dialog"],
        "tags": obs["tags"],
        "steps_since": int(steps_since),
    }
    room, moves = obs.get("room"), obs.get("moves")
    if room is not None:  # a blind guide's questioner (see questioner_input)
        seen.update(room=str(room), moves=None if moves is None else int(moves))
    src = questioner_input(
        obs["target"], obs["dialog"], obs["tags"], steps_since, style, room, seen.get("moves")
    )
    return Example(QUESTIONER, src, utterance, scan, origin, None, seen)


class RecordingPolicy:
    """Wraps a guide or questioner policy and records an :class:`Example` for every utterance it says.

    ``scan_of(slot)`` names the house the slot plays in (for splitting by house)."""

    def __init__(self, policy: Any, role: str, scan_of: Any, lookahead: int = 5):
        self.policy, self.role, self.scan_of, self.lookahead = policy, role, scan_of, lookahead
        self.examples: list[Example] = []
        self._steps = StepsSinceAnswer()

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        self.policy.reset(seeds, slots)
        self._steps.reset(len(seeds), slots)

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        slots = slot_ids(observations, slots)
        says = self.policy.act(observations, infos, slots)
        for obs, s, text in zip(observations, slots, says):
            n = self._steps.update(s, obs) if self.role == QUESTIONER else 0
            self.examples.append(
                example_from_observation(self.role, obs, text, self.scan_of(s), n, self.lookahead)
            )
        return says


def scripted_examples(
    games: Any,
    episodes: int,
    seed: int = 0,
    lookahead: int = 5,
    ask_every: int = 4,
    batch_size: int = 32,
    guide_blind: bool = False,
) -> tuple[list[Example], list[Example]]:
    """(guide examples, questioner examples) recorded from ``episodes`` games of the GameSet ``games``
    (every game once, then repeated with new seeds) played by FollowerNavigator (asking every
    ``ask_every`` steps, general mode) with TemplateQuestioner and TemplateGuide.

    With ``guide_blind`` the games have the blind guide (behind the filter localizer): the template
    questioner then says where the navigator is, and only its examples are recorded (the guide's
    would be answers from a belief, and its located viewpoint ids), so the guide list is empty."""
    from gameplay.env import raw_env
    from gameplay.play import BatchRunner
    from gameplay.policy import make_lineup

    lineup = make_lineup(
        "follower", "template", "template", f"every:{ask_every}", localizer="filter" if guide_blind else None
    )
    n = len(games)
    order = [(k % n, seed * 1_000_003 + k) for k in range(episodes)]
    runner_envs: list[Any] = []

    def make_env() -> Any:
        e = raw_env(games=games, mode="general", lookahead=lookahead, guide_blind=guide_blind)
        runner_envs.append(e)
        return e

    scan_of = lambda slot: runner_envs[slot].game.game.scan  # noqa: E731
    guide = None if guide_blind else RecordingPolicy(lineup["guide"], GUIDE, scan_of, lookahead)
    questioner = RecordingPolicy(lineup["questioner"], QUESTIONER, scan_of, lookahead)
    runner = BatchRunner(
        make_env,
        {
            "navigator": lineup["navigator"],
            "questioner": questioner,
            "guide": lineup["guide"] if guide is None else guide,
        },
        min(batch_size, max(1, episodes)),
    )
    runner.run(order)
    return ([] if guide is None else guide.examples), questioner.examples


# ----------------------------------------------------------------------------- files
def save_examples(path: Any, examples: Iterable[Example]) -> None:
    """Write examples as JSON lines."""
    from pathlib import Path

    p = Path(path)
    tmp = p.with_name(f".{p.name}.tmp")
    tmp.write_text("".join(e.to_json() + "\n" for e in examples))
    tmp.replace(p)


def load_examples(path: Any) -> list[Example]:
    """Read examples written by :func:`save_examples`."""
    from pathlib import Path

    return [Example(**json.loads(line)) for line in Path(path).read_text().splitlines() if line.strip()]
