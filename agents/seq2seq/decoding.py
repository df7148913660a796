"""Decoding helpers of :meth:`agents.seq2seq.model.Seq2SeqModel.generate`: decoding in the output
vocabulary's own index space, and sampling each row from its own seeded generator."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import numpy as np
import torch
from torch import nn


class _SubHead(nn.Module):
    """The LM head while generating: the logits of the tokens ``sub`` only, (B, U, D) -> (B, U, K)."""

    def __init__(self, weight: torch.Tensor, sub: torch.Tensor):
        super().__init__()
        self.weight, self.sub = weight, sub  # (V, D), (K,)

    def forward(self, hidden: torch.Tensor) -> torch.Tensor:
        return hidden @ self.weight[self.sub].T


class _SubEmbedding(nn.Module):
    """The decoder's token embedding while generating: index k of ``sub`` embeds as token ``sub[k]``."""

    def __init__(self, embed: nn.Module, sub: torch.Tensor):
        super().__init__()
        self.embed, self.sub = embed, sub

    def forward(self, ids: torch.Tensor) -> torch.Tensor:
        return self.embed(self.sub[ids])


@contextlib.contextmanager
def _in_sub_vocabulary(bart: nn.Module, sub: torch.Tensor) -> Iterator[None]:
    """While inside, ``bart`` reads and writes indices into ``sub`` instead of token ids: its LM head,
    final logits bias and decoder token embedding are the ``sub`` rows of its own."""
    decoder = bart.model.decoder
    head, bias, embed = bart.lm_head, bart.final_logits_bias, decoder.embed_tokens
    bart.lm_head = _SubHead(head.weight, sub)
    bart.final_logits_bias = bias[:, sub]
    decoder.embed_tokens = _SubEmbedding(embed, sub)
    try:
        yield
    finally:
        bart.lm_head, bart.final_logits_bias, decoder.embed_tokens = head, bias, embed


class _SeededSampler:
    """A logits processor that samples each row from its own generator (temperature, top-p) over the
    output vocabulary ``ids`` and leaves only the drawn token possible, so that greedy search then
    takes it."""

    def __init__(
        self, generators: list[torch.Generator], temperature: float, top_p: float, ids: torch.Tensor
    ):
        if temperature <= 0:
            raise ValueError(f"temperature must be > 0, got {temperature}")
        if not 0 < top_p <= 1:
            raise ValueError(f"top_p must be in (0, 1], got {top_p}")
        self.generators, self.temperature, self.top_p, self.ids = generators, temperature, top_p, ids

    def __call__(self, input_ids: torch.Tensor, scores: torch.Tensor) -> torch.Tensor:
        probs = torch.softmax(scores[:, self.ids].float() / self.temperature, dim=-1)  # (B, K)
        if self.top_p < 1.0:
            sp, si = probs.sort(dim=-1, descending=True)
            keep = sp.cumsum(-1) - sp < self.top_p  # the smallest prefix with mass >= top_p
            probs = torch.zeros_like(probs).scatter(-1, si, sp * keep)
        # inverse CDF with one uniform draw per row from the row's own generator: vectorised, and a
        # row's draw still depends on its generator only (multinomial per row cost 1 ms a call)
        u = torch.stack([torch.rand((), generator=g, dtype=torch.float64) for g in self.generators])  # (B,)
        cdf = probs.double().cumsum(dim=-1)  # (B, K)
        k = torch.searchsorted(cdf, (u * cdf[:, -1]).unsqueeze(1)).clamp(max=probs.shape[1] - 1)  # (B, 1)
        return torch.full_like(scores, float("-inf")).scatter(1, self.ids[k], 0.0)


def _generators(seed: Any, n: int) -> list[torch.Generator]:
    if seed is None:
        seed = 0
    if isinstance(seed, (int, np.integer)):
        seeds: list[Any] = [int(seed) + i for i in range(n)]
    else:
        seeds = list(seed)
        if len(seeds) != n:
            raise ValueError(f"generate: {len(seeds)} seeds for {n} sources")
    out = []
    for s in seeds:
        if isinstance(s, torch.Generator):
            out.append(s)
        else:
            g = torch.Generator()
            g.manual_seed(int(s))
            out.append(g)
    return out
