"""The VISITRON navigator's inputs: the Word-Tag text of a dialog state, the 36 visual tokens, the
decoder's per-step panorama and candidates, and the batches the model takes (:mod:`agents.visitron.model`).

Every encoder token carries a segment id (:data:`SEG_TARGET`, :data:`SEG_TAG`, :data:`SEG_VISUAL`...)
so that pre-training heads can pick their positions.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from agents.visitron.configuration import DIR_DIM, VisitronConfig

__all__ = [
    "EncoderBatch",
    "StepBatch",
    "build_text",
    "collate_text",
    "parse_dialog",
    "direction_embedding",
    "featurize_steps",
    "visual_tokens",
    "target_channel",
    "tags_of",
    "VisitMemory",
    "new_memories",
    "visited_flags",
    "SEG_SPECIAL",
    "SEG_TARGET",
    "SEG_QUESTION",
    "SEG_ANSWER",
    "SEG_TAG",
    "SEG_VISUAL",
    "SEG_PAD",
    "N_VIEWS",
    "DIR_DIM",
]

# Segment ids of the encoder tokens (for pre-training heads; BERT's token_type is 0 text, 1 tags+image).
SEG_SPECIAL, SEG_TARGET, SEG_QUESTION, SEG_ANSWER, SEG_TAG, SEG_VISUAL, SEG_PAD = 0, 1, 2, 3, 4, 5, -1
N_VIEWS = 36
N_TURN = 6  # left, right, up, down, forward, stop (ASK = index 6 is masked)
_VIEW_H = np.tile(np.deg2rad(np.arange(12) * 30.0), 3)  # (36,) absolute view headings
_VIEW_E = np.repeat(np.deg2rad(np.array([-30.0, 0.0, 30.0])), 12)  # (36,) view elevations


# ----------------------------------------------------------------------------- text (Word-Tag)
def parse_dialog(dialog: str) -> list[tuple[str, str]]:
    """``"Q: ...\\nA: ...\\n"`` -> [("Q", text), ("A", text)...]; other lines continue the previous turn."""
    turns: list[tuple[str, str]] = []
    for line in dialog.split("\n"):
        s = line.strip()
        if not s:
            continue
        if line.startswith("Q: ") or line.startswith("A: "):
            turns.append((line[0], line[3:].strip()))
        elif turns:
            turns[-1] = (turns[-1][0], f"{turns[-1][1]} {s}")
        else:
            turns.append(("A", s))
    return turns


def tags_of(tags: str) -> list[str]:
    """The object names of an observation's ``tags`` text (``"ahead: sofa, tv; left: fridge"``), unique,
    in order of first appearance (the objects ahead first)."""
    out: dict[str, None] = {}
    for part in tags.split(";"):
        _, sep, names = part.partition(":")
        for n in (names if sep else part).split(","):
            n = n.strip()
            if n:
                out.setdefault(n, None)
    return list(out)


class _TokenCache:
    """Tokenizes strings once (dialogs repeat across epochs and steps)."""

    def __init__(self, tokenizer: Any):
        self.tok = tokenizer
        self.cache: dict[str, list[int]] = {}

    def __call__(self, texts: Sequence[str]) -> list[list[int]]:
        todo = [t for t in dict.fromkeys(texts) if t not in self.cache]
        if todo:
            enc = self.tok(todo, add_special_tokens=False)["input_ids"]
            for t, ids in zip(todo, enc):
                self.cache[t] = list(ids)
            if len(self.cache) > 200_000:
                self.cache.clear()
                return self(texts)
        return [self.cache[t] for t in texts]


_TOKEN_CACHES: dict[int, _TokenCache] = {}


def _token_cache(tokenizer: Any) -> _TokenCache:
    c = _TOKEN_CACHES.get(id(tokenizer))
    if c is None or c.tok is not tokenizer:
        c = _TOKEN_CACHES[id(tokenizer)] = _TokenCache(tokenizer)
    return c


def build_text(
    tokenizer: Any, target: str, dialog: str, tags: Sequence[str], max_text_tokens: int, max_tag_tokens: int
) -> tuple[list[int], list[int], list[int]]:
    """Word-Tag ids of one example: ``(input_ids, token_type_ids, segments)``.

    ``[CLS] [TAR] target ([NAV] q | [GUI] a)* [SEP] tags [SEP]``; whole turns are dropped from the oldest
    until the text fits ``max_text_tokens`` (the newest turn is cut from its start if alone too long).
    """
    enc = _token_cache(tokenizer)
    tar, nav, gui = tokenizer.convert_tokens_to_ids(["[TAR]", "[NAV]", "[GUI]"])
    turns = parse_dialog(dialog)
    pieces = enc([target] + [t for _, t in turns] + [" ".join(tags)])
    t_ids, turn_ids, tag_ids = pieces[0][:16], pieces[1:-1], pieces[-1][:max_tag_tokens]
    budget = max(0, max_text_tokens - 3 - len(t_ids))
    keep: list[tuple[int, int, list[int]]] = []
    used = 0
    for (who, _), ids in zip(reversed(turns), reversed(turn_ids)):
        marker, seg = (nav, SEG_QUESTION) if who == "Q" else (gui, SEG_ANSWER)
        if used + 1 + len(ids) <= budget:
            keep.append((marker, seg, ids))
            used += 1 + len(ids)
            continue
        if not keep and budget > 1:
            keep.append((marker, seg, ids[len(ids) - (budget - 1) :]))
        break
    keep.reverse()
    ids = [tokenizer.cls_token_id, tar] + t_ids
    segs = [SEG_SPECIAL, SEG_SPECIAL] + [SEG_TARGET] * len(t_ids)
    for marker, seg, tids in keep:
        ids += [marker] + tids
        segs += [SEG_SPECIAL] + [seg] * len(tids)
    ids.append(tokenizer.sep_token_id)
    segs.append(SEG_SPECIAL)
    n_text = len(ids)
    ids += tag_ids + [tokenizer.sep_token_id]
    segs += [SEG_TAG] * len(tag_ids) + [SEG_SPECIAL]
    types = [0] * n_text + [1] * (len(ids) - n_text)
    return ids, types, segs


# ----------------------------------------------------------------------------- visual features
def direction_embedding(rel_heading: np.ndarray, rel_elevation: np.ndarray) -> np.ndarray:
    """(..., 128) float32: ``[sin h, cos h, sin e, cos e]`` repeated 32 times."""
    h = np.asarray(rel_heading, dtype=np.float32)
    e = np.asarray(rel_elevation, dtype=np.float32)
    four = np.stack([np.sin(h), np.cos(h), np.sin(e), np.cos(e)], axis=-1)  # (..., 4)
    return np.tile(four, DIR_DIM // 4).astype(np.float32)


def target_channel(feats: np.ndarray, targets: Sequence[str], enabled: bool = True) -> np.ndarray:
    """(B, 36, 1): 1 where the view's semantic features tag the target object. Only for the semantic
    features (:data:`scenarios.features.OBJECT_VOCAB` multi-hot + 3 elevation dims); zeros otherwise."""
    from scenarios.features import OBJECT_VOCAB

    out = np.zeros(feats.shape[:2] + (1,), dtype=np.float32)
    if not enabled or feats.shape[-1] != len(OBJECT_VOCAB) + 3:
        return out
    if not _VOCAB_SLOT:
        _VOCAB_SLOT.update({n: k for k, n in enumerate(OBJECT_VOCAB)})
    for i, t in enumerate(targets):
        k = _VOCAB_SLOT.get(str(t).strip().lower().replace(" ", ""))
        if k is not None:
            out[i, :, 0] = feats[i, :, k]
    return out


_VOCAB_SLOT: dict[str, int] = {}


def visual_tokens(
    views: np.ndarray, heading: float, elevation: float, target: str = "", use_target: bool = True
) -> np.ndarray:
    """(36, F + 1 + 128): each view's feature, the target channel and its direction relative to the agent."""
    v = np.asarray(views, dtype=np.float32)
    d = direction_embedding(_VIEW_H - heading, _VIEW_E - elevation)  # (36, 128)
    tc = target_channel(v[None], [target], use_target)[0]  # (36, 1)
    return np.concatenate([v, tc, d], axis=1)


def _view_of(abs_heading: np.ndarray, elevation: np.ndarray) -> np.ndarray:
    """Vectorised :func:`scenarios.scene.view_index`."""
    h = np.rint(np.mod(abs_heading, 2 * math.pi) / (math.pi / 6)).astype(np.int64) % 12
    e = np.where(elevation < -math.pi / 12, 0, np.where(elevation > math.pi / 12, 2, 1))
    return 12 * e + h


class VisitMemory:
    """Where one episode's navigator has been, dead-reckoned from its own observations.

    Positions are integrated from the chosen candidate's ``[rel heading, rel elevation, distance]``
    (relative to the agent's heading and camera elevation), the same in training, where the teacher's
    path is replayed, and in play, where the env gives nothing but those rows; two positions within
    ``radius`` metres are one place. :meth:`flags` says which candidates lead back to a visited place.
    """

    radius = 0.3

    def __init__(self) -> None:
        self.pos = np.zeros(3)
        self.places: list[np.ndarray] = [self.pos.copy()]

    @staticmethod
    def _offsets(obs: Mapping[str, Any]) -> np.ndarray:
        """(K, 3) metres from here to each candidate row."""
        c = np.asarray(obs["candidates"], dtype=np.float64).reshape(-1, 4)
        st = obs["state"]
        h = float(st[2]) + c[:, 0]
        e = float(st[3]) + c[:, 1]
        flat = c[:, 2] * np.cos(e)
        return np.stack([flat * np.sin(h), flat * np.cos(h), c[:, 2] * np.sin(e)], axis=1)

    def flags(self, obs: Mapping[str, Any]) -> np.ndarray:
        """(K,) float32: 1 for each valid candidate whose position is one already visited."""
        c = np.asarray(obs["candidates"], dtype=np.float64).reshape(-1, 4)
        ends = self.pos + self._offsets(obs)  # (K, 3)
        seen = np.stack(self.places)  # (N, 3)
        near = (np.abs(ends[:, None, :] - seen[None]).max(axis=2) < self.radius).any(axis=1)
        return (near & (c[:, 3] > 0.5)).astype(np.float32)

    def moved(self, obs: Mapping[str, Any], action: int) -> None:
        """Record viewpoint-selection ``action`` (``2 + k`` moves to candidate k; others stay)."""
        if action >= 2:
            self.pos = self.pos + self._offsets(obs)[action - 2]
            if not (np.abs(np.stack(self.places) - self.pos).max(axis=1) < self.radius).any():
                self.places.append(self.pos.copy())


def new_memories(config: VisitronConfig, n: int) -> list[VisitMemory] | None:
    """``n`` fresh :class:`VisitMemory` when the model reads the visited flag, else None."""
    return [VisitMemory() for _ in range(n)] if config.visited_channel else None


def visited_flags(
    memories: Sequence[VisitMemory] | None, observations: Sequence[Mapping[str, Any]]
) -> list[np.ndarray] | None:
    """Each observation's candidate flags from its memory (the ``visited`` of :func:`featurize_steps`);
    None without memories."""
    return None if memories is None else [m.flags(o) for m, o in zip(memories, observations)]


@dataclass
class StepBatch:
    """Decoder inputs of one step for B episodes (numpy or torch)."""

    pano: Any  # (B, 36, F+1+128) views + target channel + direction relative to the agent
    cand: Any  # (B, K, F+1+128+2[+1]) candidates: view feature, target channel, direction, distance, valid[, visited]
    mask: Any  # (B, A) legal actions (ASK never legal here)
    bits: Any  # (B, 6) turn-based legality of left..stop (zeros in viewpoint selection)

    def to_torch(self) -> StepBatch:
        return StepBatch(*(torch.as_tensor(x) for x in (self.pano, self.cand, self.mask, self.bits)))


def featurize_steps(
    observations: Sequence[Mapping[str, Any]],
    action_space: str,
    n_cand: int | None = None,
    use_target: bool = True,
    visited: Sequence[np.ndarray] | None = None,
) -> StepBatch:
    """Decoder inputs from navigator observations (the env's dict: observation, candidates, state,
    target, action_mask). ``n_cand`` pads the candidates to at least that many (default: the batch's
    largest). With ``visited`` (per observation, its candidates' :meth:`VisitMemory.flags`) each
    candidate gets a last column: visited or not."""
    b = len(observations)
    feats = np.stack([np.asarray(o["observation"], dtype=np.float32) for o in observations])  # (B, 36, F)
    feats = np.concatenate(
        [feats, target_channel(feats, [str(o.get("target", "")) for o in observations], use_target)], axis=2
    )
    state = np.stack([np.asarray(o["state"], dtype=np.float32) for o in observations])  # (B, 4)
    heading, elev = state[:, 2].astype(np.float64), state[:, 3].astype(np.float64)
    dirs = direction_embedding(
        _VIEW_H[None] - heading[:, None], _VIEW_E[None] - elev[:, None]
    )  # (B, 36, 128)
    pano = np.concatenate([feats, dirs], axis=2)
    cands = [np.asarray(o["candidates"], dtype=np.float32) for o in observations]
    k = max([len(c) for c in cands] + [n_cand or 0, 1])
    c = np.zeros((b, k, 4), dtype=np.float32)
    for i, ci in enumerate(cands):
        c[i, : len(ci)] = ci
    valid = c[:, :, 3] > 0.5  # (B, K)
    views = _view_of(heading[:, None] + c[:, :, 0], elev[:, None] + c[:, :, 1])  # (B, K)
    cview = np.take_along_axis(feats, views[:, :, None], axis=1)  # (B, K, F)
    cdir = direction_embedding(c[:, :, 0], c[:, :, 1])  # (B, K, 128)
    cols = [cview, cdir, c[:, :, 2:3], c[:, :, 3:4]]
    if visited is not None:
        seen = np.zeros((b, k, 1), dtype=np.float32)
        for i, f in enumerate(visited):
            seen[i, : len(f), 0] = f
        cols.append(seen)
    cand = np.concatenate(cols, axis=2) * valid[:, :, None]
    if action_space == "viewpoint":
        mask = np.zeros((b, 2 + k), dtype=bool)
        for i, o in enumerate(observations):
            m = np.asarray(o["action_mask"]).astype(bool)
            mask[i, : len(m)] = m
        mask[:, 1] = False  # ASK
        mask[:, 2:] &= valid
        bits = np.zeros((b, N_TURN), dtype=np.float32)
    else:
        mask = np.stack([np.asarray(o["action_mask"]).astype(bool) for o in observations])  # (B, 7)
        mask[:, N_TURN] = False
        bits = mask[:, :N_TURN].astype(np.float32)
    return StepBatch(pano, cand.astype(np.float32), mask, bits)


# ----------------------------------------------------------------------------- batches
@dataclass
class EncoderBatch:
    """Encoder inputs for B dialog states, text padded to the longest in the batch."""

    input_ids: torch.Tensor  # (B, L)
    token_type_ids: torch.Tensor  # (B, L)
    segments: torch.Tensor  # (B, L) SEG_* ids, SEG_PAD on padding
    attention_mask: torch.Tensor  # (B, L)
    visual: torch.Tensor  # (B, 36, F+128)

    def select(self, idx: torch.Tensor) -> EncoderBatch:
        return EncoderBatch(*(getattr(self, f.name)[idx] for f in dataclasses.fields(self)))


def collate_text(
    items: Sequence[tuple[list[int], list[int], list[int]]],
    visual: Sequence[np.ndarray],
    pad_to: int | None = None,
) -> EncoderBatch:
    """Pad :func:`build_text` outputs to the longest (or ``pad_to``) and stack the visual tokens."""
    n = max([len(x[0]) for x in items] + [pad_to or 0])
    b = len(items)
    ids = torch.zeros((b, n), dtype=torch.long)
    types = torch.zeros((b, n), dtype=torch.long)
    segs = torch.full((b, n), SEG_PAD, dtype=torch.long)
    att = torch.zeros((b, n), dtype=torch.long)
    for i, (a, t, s) in enumerate(items):
        m = len(a)
        ids[i, :m] = torch.tensor(a)
        types[i, :m] = torch.tensor(t)
        segs[i, :m] = torch.tensor(s)
        att[i, :m] = 1
    vis = torch.from_numpy(np.stack([np.asarray(v, dtype=np.float32) for v in visual]))
    return EncoderBatch(ids, types, segs, att, vis)
