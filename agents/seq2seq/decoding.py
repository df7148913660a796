"""Decoding helpers of :meth:`agents.seq2seq.model.Seq2SeqModel.generate`: the model's own
key-value-cached decoding loop (:func:`cached_decode`, greedy and sampling), decoding ``transformers``'
``generate`` in the output vocabulary's own index space (beam search), and sampling each row from its
own seeded generator."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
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


def output_indices(model: Any, labels: torch.Tensor) -> torch.Tensor:
    """Token ids (-100: ignored) -> their indices into ``model.output_ids`` (the index space of the
    models' logits), -100 for ignored tokens and for tokens outside the output vocabulary."""
    remap = torch.full((len(model.output_mask),), -100, dtype=torch.long)
    remap[model.output_ids] = torch.arange(len(model.output_ids))
    return torch.where(labels >= 0, remap[labels.clamp(min=0)], -100)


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
        k = self.draw(scores[:, self.ids])  # (B,)
        return torch.full_like(scores, float("-inf")).scatter(1, self.ids[k].unsqueeze(1), 0.0)

    def draw(self, logits: torch.Tensor, rows: Sequence[int] | None = None) -> torch.Tensor:
        """(B, K) logits over the output vocabulary -> (B,) the index each row draws; ``rows``: the
        generators of the rows given (default all, in order)."""
        probs = torch.softmax(logits.float() / self.temperature, dim=-1)  # (B, K)
        if self.top_p < 1.0:
            sp, si = probs.sort(dim=-1, descending=True)
            keep = sp.cumsum(-1) - sp < self.top_p  # the smallest prefix with mass >= top_p
            probs = torch.zeros_like(probs).scatter(-1, si, sp * keep)
        # inverse CDF with one uniform draw per row from the row's own generator: vectorised, and a
        # row's draw still depends on its generator only (multinomial per row cost 1 ms a call)
        gens = self.generators if rows is None else [self.generators[r] for r in rows]
        u = torch.stack([torch.rand((), generator=g, dtype=torch.float64) for g in gens])  # (B,)
        cdf = probs.double().cumsum(dim=-1)  # (B, K)
        k = torch.searchsorted(cdf, (u * cdf[:, -1]).unsqueeze(1)).clamp(max=probs.shape[1] - 1)  # (B, 1)
        return k.squeeze(1)


@torch.no_grad()
def mean_logprobs(
    model: Any,
    sources: Sequence[str],
    features: Sequence[Any] | None,
    texts: Sequence[str],
    rows: Sequence[int] | None = None,
    batch: int = 64,
) -> torch.Tensor:
    """(N,) the mean log-probability of each text's tokens (and its ``[SEP]``) given its source under ``model``,
    teacher-forced over the output vocabulary (tokens outside it are skipped): how likely the model
    is to say that, per token, so that long and short answers compare. ``rows[i]`` is the index of
    text i's source (each source encoded once: the candidates of a reranked answer share theirs);
    by default text i has source i."""
    was_training = model.training
    model.eval()
    rows = list(range(len(texts))) if rows is None else [int(r) for r in rows]
    out = []
    if texts:
        src = model.encode_sources(sources, features)
        enc, mask = model.encode(src)
    for i in range(0, len(texts), batch):
        idx = torch.as_tensor(rows[i : i + batch], dtype=torch.long)
        targets = model.encode_targets(texts[i : i + batch])  # (B, U + 1)
        chunk = {k: v[idx] for k, v in src.items()}
        logits = model.decode(
            type(enc)(last_hidden_state=enc.last_hidden_state[idx]), mask[idx], chunk, targets
        )
        sub = output_indices(model, targets[:, 1:])  # (B, U)
        logp = torch.log_softmax(logits.logits, dim=-1).gather(2, sub.clamp(min=0)[..., None]).squeeze(-1)
        keep = (sub >= 0).to(logp.dtype)
        out.append((logp * keep).sum(1) / keep.sum(1).clamp(min=1.0))
    model.train(was_training)
    return torch.cat(out) if out else torch.zeros(0)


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


def hf_generate(
    model: Any,
    batch: dict[str, torch.Tensor],
    enc: Any,
    mask: torch.Tensor,
    method: str,
    num_beams: int,
    max_new_tokens: int,
    min_new_tokens: int,
    sampler: _SeededSampler | None,
) -> torch.Tensor:
    """A :class:`~agents.seq2seq.model.Seq2SeqModel`'s ``bart.generate`` (beam search; greedy and
    sampling for the tests that compare it with :func:`cached_decode`) in the output vocabulary's
    index space: the logits, masks and argmax of every step are K wide instead of the tokenizer's 30k,
    and a row's answer is the same (the other tokens could never be generated). (B, 1 + U) token ids."""
    from transformers import GenerationConfig, LogitsProcessorList

    tok = model.tokenizer
    sub = torch.unique(torch.cat([model.output_ids, torch.tensor([tok.cls_token_id, tok.pad_token_id])]))
    pos = {int(t): k for k, t in enumerate(sub.tolist())}
    gen = GenerationConfig(
        max_new_tokens=max_new_tokens,
        min_new_tokens=max(1, int(min_new_tokens)),
        num_beams=num_beams if method == "beam" else 1,
        do_sample=False,
        decoder_start_token_id=pos[tok.cls_token_id],
        bos_token_id=pos[tok.cls_token_id],
        eos_token_id=pos[tok.sep_token_id],
        pad_token_id=pos[tok.pad_token_id],
        suppress_tokens=[pos[tok.cls_token_id], pos[tok.pad_token_id]],
    )
    processors = LogitsProcessorList()
    if sampler is not None:  # its indices are into the output vocabulary: positions in sub
        sampler.ids = torch.tensor([pos[int(t)] for t in model.output_ids])
        processors.append(sampler)
    with model.decoder_context(batch), _in_sub_vocabulary(model.bart, sub):
        out = model.bart.generate(
            encoder_outputs=enc, attention_mask=mask, generation_config=gen, logits_processor=processors
        )  # (B, 1 + U) indices into sub
    return sub[out]


# ----------------------------------------------------------------------------- the decoding loop
class _Layer:
    """One BART decoder layer for :func:`cached_decode`: its weights (self-attention's q, k and v
    projections fused into one), the cross-attention keys (transposed) and values of the encoder states,
    computed once, and the self-attention cache, filled step by step. Attention is two matmuls on
    contiguous tensors: with one query a row, that is 3-4x faster here than ``scaled_dot_product_attention``
    on the strided views ``BartAttention`` hands it."""

    def __init__(self, layer: nn.Module, enc: torch.Tensor, enc_bias: torch.Tensor, max_len: int):
        self.layer = ly = layer
        att, cross = ly.self_attn, ly.encoder_attn
        self.H = H = att.num_heads
        B, S, D = enc.shape
        self.qkv_w = torch.cat([att.q_proj.weight, att.k_proj.weight, att.v_proj.weight])  # (3D, D)
        self.qkv_b = torch.cat([att.q_proj.bias, att.k_proj.bias, att.v_proj.bias])  # (3D,)
        self.cross_kt = _heads(cross.k_proj(enc), H).transpose(2, 3).contiguous()  # (B, H, dh, S)
        self.cross_v = _heads(cross.v_proj(enc), H).contiguous()  # (B, H, S, dh)
        self.enc_bias = enc_bias  # (B, 1, 1, S): 0 or -inf
        self.self_kt = enc.new_zeros(B, H, D // H, max_len)  # (B, H, dh, T)
        self.self_v = enc.new_zeros(B, H, max_len, D // H)  # (B, H, T, dh)

    def keep(self, rows: torch.Tensor) -> None:
        """Drop the batch rows not in ``rows`` (finished answers) from every tensor of the state."""
        for name in ("cross_kt", "cross_v", "enc_bias", "self_kt", "self_v"):
            setattr(self, name, getattr(self, name).index_select(0, rows))

    def step(self, h: torch.Tensor, t: int) -> torch.Tensor:
        """(B, D) -> (B, D): the layer on the tokens at position ``t``, as ``BartDecoderLayer.forward``
        computes it in eval mode (post-LayerNorm), attending to positions 0..t and the source."""
        ly, H = self.layer, self.H
        B, D = h.shape
        q, k, v = (
            nn.functional.linear(h, self.qkv_w, self.qkv_b).view(B, 3, H, D // H).unbind(1)
        )  # (B, H, dh)
        self.self_kt[:, :, :, t] = k
        self.self_v[:, :, t] = v
        a = _attend(q, self.self_kt[:, :, :, : t + 1], self.self_v[:, :, : t + 1], ly.self_attn.scaling)
        h = ly.self_attn_layer_norm(h + ly.self_attn.out_proj(a))
        cross = ly.encoder_attn
        q = cross.q_proj(h).view(B, H, D // H)
        a = _attend(q, self.cross_kt, self.cross_v, cross.scaling, self.enc_bias)
        h = ly.encoder_attn_layer_norm(h + cross.out_proj(a))
        return ly.final_layer_norm(h + ly.fc2(ly.activation_fn(ly.fc1(h))))


def _heads(x: torch.Tensor, heads: int) -> torch.Tensor:
    """(B, T, D) -> (B, H, T, D / H)."""
    B, T, D = x.shape
    return x.view(B, T, heads, D // heads).transpose(1, 2)


def _attend(
    q: torch.Tensor, kt: torch.Tensor, v: torch.Tensor, scale: float, bias: torch.Tensor | None = None
) -> torch.Tensor:
    """One query a row and head: q (B, H, dh), kt (B, H, dh, T), v (B, H, T, dh), bias (B, 1, 1, T) ->
    (B, H * dh)."""
    w = torch.matmul(q.unsqueeze(2), kt) * scale  # (B, H, 1, T)
    if bias is not None:
        w = w + bias
    out = torch.matmul(torch.softmax(w, dim=-1), v)  # (B, H, 1, dh)
    return out.flatten(1)


@torch.no_grad()
def cached_decode(
    bart: nn.Module,
    enc: torch.Tensor,
    mask: torch.Tensor,
    context: torch.Tensor | None,
    out_ids: torch.Tensor,
    start_id: int,
    eos_id: int,
    pad_id: int,
    max_new_tokens: int,
    min_new_tokens: int = 1,
    sampler: _SeededSampler | None = None,
) -> torch.Tensor:
    """Greedy (or, with ``sampler``, seeded sampling) decoding of a BART decoder over the output
    vocabulary ``out_ids`` with a key-value cache: (B, 1 + U) token ids, ``start_id`` first and
    ``pad_id`` after each row's ``eos_id``: the sequences ``bart.generate`` gives with the same settings
    (``tests/agents/seq2seq/test_decoding.py`` compares them), without its per-step machinery, and
    with the finished rows dropped from the batch as it goes.

    ``enc`` (B, S, D) and ``mask`` (B, S) are the encoder's states and mask; ``context`` (B, D) or None
    is added to every decoder input before its embedding LayerNorm (``step_context``). ``eos_id`` is
    impossible until ``min_new_tokens`` tokens are out. The sampler draws one number per row and
    token from the row's own generator (a finished row draws no more), as :class:`_SeededSampler` does
    inside ``generate``.
    """
    dec = bart.model.decoder
    norm = dec.layernorm_embedding
    norm = getattr(norm, "norm", norm)  # the model's _WithContext holds the LayerNorm
    B = enc.shape[0]
    enc_bias = torch.zeros(mask.shape, dtype=enc.dtype).masked_fill(mask == 0, float("-inf"))[:, None, None]
    layers = [_Layer(ly, enc, enc_bias, max_new_tokens + 1) for ly in dec.layers]
    weight = bart.lm_head.weight[out_ids]  # (K, D)
    bias = bart.final_logits_bias[0, out_ids]  # (K,)
    eos = int((out_ids == eos_id).nonzero()[0, 0])  # the index of eos in out_ids
    pos_w = dec.embed_positions.weight[dec.embed_positions.offset :]  # (P, D): position t is row t
    out = torch.full((B, max_new_tokens + 1), pad_id, dtype=torch.long)
    out[:, 0] = start_id
    rows = torch.arange(B)  # the batch rows still decoding
    tok = out[:, 0]  # (B,)
    ctx = context
    for t in range(max_new_tokens):
        h = dec.embed_tokens(tok) + pos_w[t]  # (B', D)
        if ctx is not None:
            h = h + ctx.to(h.dtype)
        h = norm(h)
        for ly in layers:
            h = ly.step(h, t)
        logits = h @ weight.T + bias  # (B', K)
        if t < min_new_tokens:
            logits[:, eos] = float("-inf")
        k = sampler.draw(logits, rows.tolist()) if sampler is not None else logits.argmax(-1)  # (B',)
        tok = out_ids[k]
        out[rows, t + 1] = tok
        going = k != eos
        if not bool(going.any()):
            return out[:, : t + 2]
        if not bool(going.all()):
            keep = going.nonzero().squeeze(1)
            rows, tok = rows[keep], tok[keep]
            ctx = ctx[keep] if ctx is not None else None
            for ly in layers:
                ly.keep(keep)
    return out
