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

import torch

from agents.dagger.collect import Piece
from agents.visitron.data import padded_steps
from agents.visitron.features import (
    build_text,
    collate_text,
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
    of each piece: the executed actions give the previous-action inputs, the oracle's labels are the
    targets (-100 on padding, and where a label is not a legal action of its step)."""
    if cfg.visited_channel:
        raise ValueError("game-play imitation does not support visited_channel (flags span dialog changes)")
    n_steps = [min(len(p.moves), max_steps) for p in pieces]
    per_obs = [[p.observation(k) for k in range(n)] for p, n in zip(pieces, n_steps)]
    per_act = [[m.action for m in p.moves[:n]] for p, n in zip(pieces, n_steps)]
    per_label = [[m.label for m in p.moves[:n]] for p, n in zip(pieces, n_steps)]
    steps, prev, targets = padded_steps(per_obs, per_act, [], cfg, per_target=per_label)
    a_dim = steps.mask.shape[-1]
    idx = targets.clamp(0, a_dim - 1).unsqueeze(-1)
    legal = steps.mask.gather(-1, idx).squeeze(-1) & (targets < a_dim)
    targets = torch.where((targets >= 0) & ~legal, torch.full_like(targets, -100), targets)
    return {"encoder": _encoder_batch(tokenizer, cfg, pieces), "steps": steps, "prev": prev}, targets
