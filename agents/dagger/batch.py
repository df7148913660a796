"""Replaying labelled dialog states through the navigator as play ran them, for the imitation loss.

A navigator with ``reset_on_dialog`` (:class:`~agents.visitron.policy.VisitronNavigatorPolicy`)
encodes each new dialog state once and restarts its decoder from that encoding's ``[CLS]`` state,
with the executed action as the next step's previous-action input. One :class:`Piece` (a dialog
state and the moves made under it) is therefore one teacher-forced sequence: :func:`piece_batch`
lays B of them out as (B, T) steps for :meth:`VisitronNavigator.forward`, with the oracle's labels
as targets.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from agents.dagger.collect import Piece
from agents.visitron.features import (
    StepBatch,
    build_text,
    collate_text,
    featurize_steps,
    tags_of,
    visual_tokens,
)
from agents.visitron.model import VisitronConfig

__all__ = ["piece_batch"]


def _encoder_batch(tokenizer: Any, cfg: VisitronConfig, pieces: Sequence[Piece]):
    """The encoder inputs of each piece's dialog state (no dialog for the target-only ablation)."""
    items, vis = [], []
    for p in pieces:
        seg = p.segment
        dialog = seg.dialog if cfg.use_dialog else ""
        items.append(
            build_text(
                tokenizer, seg.target, dialog, tags_of(seg.tags), cfg.max_text_tokens, cfg.max_tag_tokens
            )
        )
        vis.append(visual_tokens(seg.views, seg.heading, seg.elevation, seg.target, cfg.target_channel))
    return collate_text(items, vis)


def piece_batch(
    pieces: Sequence[Piece], tokenizer: Any, cfg: VisitronConfig, max_steps: int
) -> tuple[dict[str, Any], torch.Tensor]:
    """(batch for :meth:`VisitronNavigator.forward`, targets (B, T)) of the first ``max_steps`` moves
    of each piece; targets are the oracle's labels, -100 on padding."""
    if cfg.visited_channel:
        raise ValueError("game-play imitation does not support visited_channel (flags span dialog changes)")
    space = cfg.action_space
    n_steps = [min(len(p.moves), max_steps) for p in pieces]
    flat = [p.observation(k) for p, n in zip(pieces, n_steps) for k in range(n)]
    kmax = max(len(o["candidates"]) for o in flat)
    fs = featurize_steps(flat, space, n_cand=kmax, use_target=cfg.target_channel)
    b, n_t, a_dim = len(pieces), max(n_steps), fs.mask.shape[1]
    pano = np.zeros((b, n_t) + fs.pano.shape[1:], dtype=np.float32)  # (B, T, 36, .)
    cand = np.zeros((b, n_t) + fs.cand.shape[1:], dtype=np.float32)  # (B, T, K, .)
    mask = np.zeros((b, n_t, a_dim), dtype=bool)
    mask[:, :, 0] = True  # padding steps: STOP legal (no target there)
    bits = np.zeros((b, n_t, fs.bits.shape[1]), dtype=np.float32)
    targets = np.full((b, n_t), -100, dtype=np.int64)
    if space == "viewpoint":
        prev = np.zeros((b, n_t, cfg.cand_dim), dtype=np.float32)  # (B, T, F+130): start = zeros
    else:
        prev = np.full((b, n_t), 6, dtype=np.int64)  # (B, T): start = 6
    j = 0
    for bi, (p, n) in enumerate(zip(pieces, n_steps)):
        sl = slice(j, j + n)
        pano[bi, :n], cand[bi, :n], mask[bi, :n], bits[bi, :n] = (
            fs.pano[sl],
            fs.cand[sl],
            fs.mask[sl],
            fs.bits[sl],
        )
        for t in range(n):
            mv = p.moves[t]
            targets[bi, t] = mv.label if mv.label < a_dim and mask[bi, t, mv.label] else -100
            if t + 1 < n:
                if space == "viewpoint":
                    prev[bi, t + 1] = fs.cand[j + t, mv.action - 2] if mv.action >= 2 else 0.0
                else:
                    prev[bi, t + 1] = min(mv.action, 5)
        j += n
    batch = {
        "encoder": _encoder_batch(tokenizer, cfg, pieces),
        "steps": StepBatch(*(torch.from_numpy(x) for x in (pano, cand, mask, bits))),
        "prev": torch.from_numpy(prev),
    }
    return batch, torch.from_numpy(targets)
