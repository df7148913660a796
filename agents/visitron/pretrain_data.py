"""Pre-training tuples for the VISITRON encoder: ``(dialog or instruction, object tags, views, next
direction)`` at every decision point of a navigation trajectory (Section 4.1 of the paper).

Sources:

* NDH games of the training houses, rebuilt whole (:func:`scenarios.datasets.reconstruct_games`):
  the human navigator's trajectory, with the dialog said at or before each node (a question asked at
  node t is answered before the navigator leaves t);
* R2R paths (the instruction as one guide answer, no target);
* games played by the scripted agents on procedural houses (regular game-play, a question every 4
  steps), with the exchanges up to each step.

Each node is walked with the env's own rules (:class:`agents.visitron.data.Simulator`), so the
heading, the object tags (``tags_by_direction``) and the 36 views are exactly what the navigator
sees in play. The direction label is the view (0..35, ``12 * elevation bin + heading bin``) of the
next node *relative to the agent's heading*: 0 is straight ahead, 3 is 90 degrees to the right.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from agents.visitron.data import NavExample, Simulator, dedup_path, dialog_text, teacher_toward
from agents.visitron.features import (
    SEG_ANSWER,
    SEG_QUESTION,
    SEG_TAG,
    SEG_TARGET,
    EncoderBatch,
    build_text,
    collate_text,
    tags_of,
    visual_tokens,
)
from agents.visitron.model import VisitronConfig
from scenarios.datasets import R2RPath
from scenarios.errors import ScenarioError
from scenarios.features import OBJECT_VOCAB
from scenarios.graph import wrap_angle
from scenarios.scene import DialogTurn, Game, Scene, view_index

__all__ = [
    "PretrainTuple",
    "PretrainBatch",
    "TAG_CLASSES",
    "next_direction",
    "PathWalk",
    "walk_tuples",
    "ndh_tuples",
    "r2r_tuples",
    "procedural_tuples",
    "tag_spans",
    "mask_tokens",
    "source_counts",
    "pretrain_batch",
]

#: Object-tag class of each name of the tag vocabulary (the 81 CVDN object classes).
TAG_CLASSES: dict[str, int] = {name: k for k, name in enumerate(OBJECT_VOCAB)}
_WORD_SEGMENTS = (SEG_TARGET, SEG_QUESTION, SEG_ANSWER)


@dataclass(frozen=True)
class PretrainTuple:
    """One decision point: what the navigator reads and sees at ``viewpoint``, and where it goes next."""

    source: str
    scan: str
    viewpoint: str
    heading: float
    "agent heading (radians) at the viewpoint"
    target: str
    dialog: str
    "the env's dialog text (``Q: ...\\nA: ...\\n``) visible at this node; R2R: the instruction as one answer"
    tags: tuple[str, ...]
    "object tags of the viewpoint, unique, the objects ahead first (:func:`agents.visitron.features.tags_of`)"
    direction: int
    "view (0..35) of the next node relative to the agent's heading"


def next_direction(scene: Scene, pos: int, nxt: int, heading: float, elevation: float = 0.0) -> int:
    """The view (0..35) in which neighbour ``nxt`` lies, seen from ``pos`` facing ``heading``."""
    g = scene.graph
    rel = float(wrap_angle(float(g.heading[pos, nxt]) - heading))
    return view_index(rel % (2 * math.pi), float(g.elevation[pos, nxt]) - elevation)


@dataclass(frozen=True)
class PathWalk:
    """One trajectory to walk for tuples: ``path`` from ``path[0]`` facing ``heading``, with
    ``dialog_at(t)`` the dialog visible at node t."""

    source: str
    scan: str
    target: str
    path: Sequence[str]
    heading: float
    dialog_at: Callable[[int], str]


def walk_tuples(sim: Simulator, walks: Sequence[PathWalk]) -> list[PretrainTuple]:
    """Walk each path with the env's rules (:meth:`Simulator.walk`, all in one batch); one tuple per
    node that has a next node, the walks' tuples in order."""
    walks = [w for w in walks if len(dedup_path(w.path)) >= 2]
    paths = [dedup_path(w.path) for w in walks]
    examples = [
        NavExample(w.source, w.scan, w.target, "", tuple(p), float(w.heading), (p[-1],))
        for w, p in zip(walks, paths)
    ]
    out: list[list[PretrainTuple]] = [[] for _ in walks]

    def step(k: int, st: Any) -> int:
        w, path, t = walks[k], paths[k], len(out[k])
        if t == len(path) - 1:
            return teacher_toward(st, st.pos)  # STOP: the walk is over
        nxt = st.graph.idx(path[t + 1])
        tags = tuple(tags_of(st.tags_by_direction()))
        direction = next_direction(st.scene, st.pos, nxt, st.heading, st.elevation)
        tup = PretrainTuple(
            w.source, w.scan, st.viewpoint, float(st.heading), w.target, w.dialog_at(t), tags, direction
        )
        out[k].append(tup)
        return teacher_toward(st, nxt)

    def decide(slots: list[int], states: list[Any], obs: list[dict], infos: list[dict]) -> list[int]:
        return [step(k, st) for k, st in zip(slots, states)]

    sim.walk(examples, "viewpoint", decide)
    return [t for ts in out for t in ts]


def _dialog_up_to(turns: Sequence[DialogTurn], upto: Callable[[int], bool]) -> str:
    return dialog_text(t for t in turns if upto(t.nav_idx))


def ndh_tuples(games: Iterable[Game], sim: Simulator) -> list[PretrainTuple]:
    """Tuples along the human trajectories of whole NDH games; node t sees the turns said at nodes <= t."""
    walks: list[PathWalk] = []
    for game in games:
        if not game.human_path:
            raise ScenarioError(
                f"game {game.game_id}: no human trajectory (rebuild NDH games with reconstruct_games)"
            )
        turns = game.dialog
        cache: dict[int, str] = {}

        def at(t: int, turns: Sequence[DialogTurn] = turns, cache: dict[int, str] = cache) -> str:
            n = sum(1 for x in turns if x.nav_idx <= t)
            if n not in cache:
                cache[n] = dialog_text(turns[:n])
            return cache[n]

        walks.append(PathWalk("ndh", game.scan, game.target, game.human_path, game.start_heading, at))
    return walk_tuples(sim, walks)


def r2r_tuples(
    paths: Iterable[R2RPath], sim: Simulator, instructions_per_path: int = 1, seed: int = 0
) -> list[PretrainTuple]:
    """Tuples along R2R paths, each with ``instructions_per_path`` of its instructions (drawn with ``seed``)."""
    rng = np.random.default_rng(seed)
    walks: list[PathWalk] = []
    for p in paths:
        k = min(instructions_per_path, len(p.instructions))
        for j in rng.choice(len(p.instructions), size=k, replace=False):
            text = f"A: {' '.join(p.instructions[int(j)].split())}\n"
            walks.append(PathWalk("r2r", p.scan, "", p.path, p.heading, lambda t, text=text: text))
    return walk_tuples(sim, walks)


def procedural_tuples(
    n_houses: int, seed: int, max_steps: int = 40
) -> tuple[list[PretrainTuple], dict[str, Scene]]:
    """Tuples along games played by the scripted agents on ``procedural:N:SEED`` (regular game-play):
    node t sees the exchanges asked at steps <= t. Returns (tuples, the houses)."""
    from agents.scripted.guide import TemplateGuide
    from agents.scripted.navigators import FollowerNavigator
    from agents.scripted.questioner import TemplateQuestioner
    from gameplay.env import raw_env
    from gameplay.play import play_episode
    from scenarios.sets import load_game_set

    gs = load_game_set(f"procedural:{n_houses}:{seed}")
    env = raw_env(games=gs, mode="regular", action_space="viewpoint", max_steps=max_steps)
    pols = {"navigator": FollowerNavigator(), "questioner": TemplateQuestioner(), "guide": TemplateGuide()}
    sim = Simulator(gs.scenes, env.features)
    walks: list[PathWalk] = []
    for k, game in enumerate(gs.games):
        rec = play_episode(env, pols, seed * 1_000_003 + k, game=k)
        qs = [u for u in rec.transcript if u.speaker == "questioner"]
        ans = [u for u in rec.transcript if u.speaker == "guide"]
        turns = [(a.step, f"Q: {q.text}\nA: {a.text}\n") for q, a in zip(qs, ans)]

        def at(t: int, turns: list[tuple[int, str]] = turns) -> str:
            return "".join(text for s, text in turns if s <= t)

        # the trajectory has one node per move (viewpoint selection): node t is reached after t steps
        walks.append(PathWalk("procedural", game.scan, game.target, rec.trajectory, game.start_heading, at))
    return walk_tuples(sim, walks), dict(gs.scenes)


# ----------------------------------------------------------------------------- masking and batches
@dataclass
class PretrainBatch:
    """A masked encoder batch and the labels of the three objectives (-100 = no label)."""

    encoder: EncoderBatch
    mlm_labels: torch.Tensor  # (B, L) word id at the masked word positions
    tag_labels: torch.Tensor  # (B, L) object class (0..80) at the masked tag positions
    direction: torch.Tensor  # (B,) view of the next node, 0..35


def tag_spans(
    tokenizer: Any, tags: Sequence[str], n_tag_tokens: int, cache: dict[str, int] | None = None
) -> list[tuple[int, int, int]]:
    """``(offset, length, class)`` of each object tag among the ``n_tag_tokens`` tag wordpieces of
    :func:`build_text` (tags are joined by spaces, so their wordpieces follow each other); class -1
    for a name outside the tag vocabulary. A tag cut by ``max_tag_tokens`` keeps its first pieces."""
    cache = {} if cache is None else cache
    out: list[tuple[int, int, int]] = []
    off = 0
    for name in tags:
        if off >= n_tag_tokens:
            break
        n = cache.get(name)
        if n is None:
            n = cache[name] = len(tokenizer(name, add_special_tokens=False)["input_ids"])
        out.append((off, min(n, n_tag_tokens - off), TAG_CLASSES.get(name, -1)))
        off += n
    return out


def mask_tokens(
    ids: Sequence[int],
    segs: Sequence[int],
    spans: Sequence[tuple[int, int, int]],
    rng: np.random.Generator,
    mask_id: int,
    n_words: int,
    mlm: bool,
    tags: bool,
    prob: float = 0.15,
) -> tuple[list[int], list[int], list[int]]:
    """Mask one :func:`build_text` sequence. Returns (masked ids, MLM labels, tag labels), -100 where
    nothing is predicted.

    MLM: each word token (target, question, answer segments) is chosen with ``prob``; a chosen token
    becomes [MASK] (80 %), a random word id in ``[1000, n_words)`` (10 %) or stays (10 %), and is
    predicted over the vocabulary. Tags: each object tag of ``spans`` (all its wordpieces together,
    offsets within the tag segment) is chosen with ``prob`` and becomes [MASK] tokens; each of them
    predicts the tag's object class.
    """
    ids = list(ids)
    n = len(ids)
    mlm_lab = [-100] * n
    tag_lab = [-100] * n
    if mlm:
        for i, s in enumerate(segs):
            if s in _WORD_SEGMENTS and rng.random() < prob:
                mlm_lab[i] = ids[i]
                r = rng.random()
                if r < 0.8:
                    ids[i] = mask_id
                elif r < 0.9:
                    ids[i] = int(rng.integers(1000, n_words))  # past [PAD], [unusedK] and the specials
    if tags and spans:
        first = next(i for i, s in enumerate(segs) if s == SEG_TAG)
        for off, length, cls in spans:
            if cls >= 0 and rng.random() < prob:
                for q in range(first + off, first + off + length):
                    tag_lab[q] = cls
                    ids[q] = mask_id
    return ids, mlm_lab, tag_lab


def pretrain_batch(
    tuples: Sequence[PretrainTuple],
    tokenizer: Any,
    cfg: VisitronConfig,
    features: Any,
    rng: np.random.Generator,
    mlm: bool = True,
    tags: bool = True,
    prob: float = 0.15,
    tag_cache: dict[str, int] | None = None,
) -> PretrainBatch:
    """Build, mask and collate the encoder inputs of ``tuples`` (text padded to the longest)."""
    tag_cache = {} if tag_cache is None else tag_cache
    items, vis, mlm_l, tag_l = [], [], [], []
    for tp in tuples:
        ids, types, segs = build_text(
            tokenizer, tp.target, tp.dialog, tp.tags, cfg.max_text_tokens, cfg.max_tag_tokens
        )
        n_tag = sum(1 for s in segs if s == SEG_TAG)
        spans = tag_spans(tokenizer, tp.tags, n_tag, tag_cache)
        mids, ml, tl = mask_tokens(
            ids, segs, spans, rng, tokenizer.mask_token_id, tokenizer.vocab_size, mlm, tags, prob
        )
        items.append((mids, types, segs))
        mlm_l.append(ml)
        tag_l.append(tl)
        vis.append(visual_tokens(features.views(tp.scan, tp.viewpoint), tp.heading, 0.0))
    enc = collate_text(items, vis)
    n = enc.input_ids.shape[1]
    ml_t = torch.full((len(items), n), -100, dtype=torch.long)
    tl_t = torch.full((len(items), n), -100, dtype=torch.long)
    for i, (a, b) in enumerate(zip(mlm_l, tag_l)):
        ml_t[i, : len(a)] = torch.tensor(a)
        tl_t[i, : len(b)] = torch.tensor(b)
    direction = torch.tensor([tp.direction for tp in tuples], dtype=torch.long)
    return PretrainBatch(enc, ml_t, tl_t, direction)


def source_counts(tuples: Iterable[PretrainTuple]) -> Mapping[str, int]:
    """Tuples per source."""
    out: dict[str, int] = {}
    for tp in tuples:
        out[tp.source] = out.get(tp.source, 0) + 1
    return out
