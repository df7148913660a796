"""Seq2seq partners that learn in game-play: ``train_guide`` / ``train_questioner`` of ``gameplay train finetune``.

A :class:`LearnablePartner` wraps a :class:`~agents.seq2seq.policy.Seq2SeqPolicy` (guide or questioner).
While ``sampling`` (training episodes) it draws each utterance token by token from the model's own
distribution (temperature 1, no top-p: the distribution REINFORCE differentiates) under the restrictions
of :meth:`Seq2SeqModel.generate` (the output vocabulary, no special token but ``[SEP]``, at least
``min_tokens`` tokens), and keeps each utterance's source, step features and token ids (:class:`Said`).
Otherwise (held-out evaluation) it is the wrapped policy itself, with its own decoding (greedy by
default). :func:`utterance_logps` scores kept utterances again with grad, by teacher forcing through
:meth:`Seq2SeqModel.forward` under the same restrictions, so a sampled utterance's log-probability is
the one it was drawn with. The REINFORCE loss over them is :func:`agents.finetune.losses.reinforce_loss`.

In training episodes each slot samples with its episode's own generator (:meth:`LearnablePartner.use_rngs`,
set by :func:`agents.finetune.rollout.play_batch`), so what a partner says in an episode does not depend
on the other episodes of its batch (nor on which process plays it); without them it draws from ``rng``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import torch

from agents.seq2seq.decoding import output_indices
from agents.seq2seq.model import Seq2SeqModel
from agents.seq2seq.policy import _FALLBACK, Seq2SeqPolicy
from agents.text import sanitize
from gameplay.policy import slot_ids

__all__ = ["LearnablePartner", "Said", "sample_ids", "utterance_logps"]

_NEG = -1e9


@dataclass
class Said:
    """One sampled utterance: the model's input and the tokens drawn (``w1 .. wn [SEP]``, no ``[CLS]``)."""

    source: str
    features: Any
    ids: torch.Tensor  # (U,) token ids; no [SEP] at the end when cut at max_target_len
    logp: float  # its log-probability when drawn


class LearnablePartner:
    """A seq2seq guide or questioner whose sampled utterances are kept for REINFORCE (module docstring)."""

    def __init__(self, policy: Seq2SeqPolicy, rng: torch.Generator):
        self.policy = policy
        self.model: Seq2SeqModel = policy.model
        self.role: str = policy.role
        self.rng = rng
        self.sampling = True
        self.last: list[Said | None] = []  # the utterances of the last act (None: not what was said)
        self.slot_rngs: Sequence[torch.Generator] | None = None

    def use_rngs(self, rngs: Sequence[torch.Generator] | None) -> None:
        """Sample slot ``i``'s utterances with ``rngs[i]`` (its episode's generator); None: with ``rng``."""
        self.slot_rngs = rngs

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Start episodes (as the wrapped policy)."""
        self.policy.reset(seeds, slots)

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        """One utterance per observation: sampled and kept while ``sampling``, else the policy's own."""
        if not self.sampling:
            self.last = []
            return self.policy.act(observations, infos, slots)
        ids_of = slot_ids(observations, slots)
        sources, feats = self.policy.inputs(observations, ids_of)
        feats = list(feats) if feats is not None else [None] * len(sources)
        rng = self.rng if self.slot_rngs is None else [self.slot_rngs[i] for i in ids_of]
        ids, logps = sample_ids(self.model, sources, feats, rng, self.policy.min_tokens)
        tok = self.model.tokenizer
        texts, self.last = [], []
        for src, f, row, lp in zip(sources, feats, ids, logps):
            text = sanitize(
                " ".join(tok.decode(row.tolist(), skip_special_tokens=True).split()), self.policy.max_len
            )
            texts.append(text or _FALLBACK[self.role])
            self.last.append(Said(src, f, row, float(lp)) if text else None)  # a fallback was not sampled
        return texts


def _restrict(model: Seq2SeqModel, logits: torch.Tensor, min_tokens: int, start: int = 0) -> torch.Tensor:
    """Rule out what :meth:`Seq2SeqModel.generate` never produces: special tokens but ``[SEP]``, and
    ``[SEP]`` before ``min_tokens`` tokens. ``logits`` (B, U, K) over :attr:`output_ids` for positions
    ``start .. start + U - 1``."""
    tok = model.tokenizer
    vocab = model.output_ids  # (K,)
    special = torch.tensor(sorted(set(tok.all_special_ids) - {tok.sep_token_id}), dtype=vocab.dtype)
    logits = logits.masked_fill(torch.isin(vocab, special), _NEG)
    pos = torch.arange(start, start + logits.shape[1])
    early = (pos < max(1, int(min_tokens)))[:, None] & (vocab == tok.sep_token_id)[None]  # (U, K)
    return logits.masked_fill(early, _NEG)


def _vocab_logits(model: Seq2SeqModel, enc: Any, mask: torch.Tensor, dec_in: torch.Tensor) -> torch.Tensor:
    """(B, U, K) decoder logits over the output vocabulary, as :meth:`Seq2SeqModel.forward` computes them."""
    hidden = model.bart.model(
        encoder_outputs=enc, attention_mask=mask, decoder_input_ids=dec_in, use_cache=False
    ).last_hidden_state
    ids = model.output_ids
    return hidden @ model.bart.lm_head.weight[ids].T + model.bart.final_logits_bias[0, ids]


def _draw_tokens(
    probs: torch.Tensor, rng: torch.Generator | Sequence[torch.Generator], done: torch.Tensor
) -> torch.Tensor:
    """(B,) one token index per row of ``probs`` (B, K): all rows from one shared generator, or each
    unfinished row from its own (a finished row draws nothing, so a row's draws are its own)."""
    if isinstance(rng, torch.Generator):
        return torch.multinomial(probs, 1, generator=rng).squeeze(1)
    k = torch.zeros(len(probs), dtype=torch.long)
    for i in (~done).nonzero().flatten().tolist():
        k[i] = torch.multinomial(probs[i], 1, generator=rng[i])[0]
    return k


@torch.no_grad()
def sample_ids(
    model: Seq2SeqModel,
    sources: Sequence[str],
    features: Sequence[Any],
    rng: torch.Generator | Sequence[torch.Generator],
    min_tokens: int = 1,
) -> tuple[list[torch.Tensor], list[float]]:
    """Draw one utterance per source from the model (temperature 1, restricted as ``generate``), batched,
    with one shared generator or one per source; returns the token ids of each (``w1 .. wn [SEP]``,
    own copies) and their log-probabilities."""
    model.eval()
    tok = model.tokenizer
    batch = model.encode_sources(sources, features)
    enc, mask = model.encode(batch)
    with model.decoder_context(batch):
        dec, total = _draw(model, enc, mask, rng, min_tokens, len(sources))
    rows = []
    for row in dec[:, 1:]:
        end = (row == tok.sep_token_id).nonzero()
        rows.append((row[: int(end[0]) + 1] if len(end) else row).clone())  # not a view: pickles alone
    return rows, total.tolist()


def _draw(
    model: Seq2SeqModel, enc: Any, mask: torch.Tensor, rng: Any, min_tokens: int, b: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """The token-by-token draws of :func:`sample_ids`: (decoder ids (B, 1 + U), log-probabilities (B,))."""
    tok = model.tokenizer
    dec = torch.full((b, 1), tok.cls_token_id, dtype=torch.long)
    done = torch.zeros(b, dtype=torch.bool)
    total = torch.zeros(b)
    vocab = model.output_ids
    for t in range(model.config.max_target_len):
        logits = _restrict(model, _vocab_logits(model, enc, mask, dec)[:, -1:], min_tokens, start=t)[:, 0]
        logp = torch.log_softmax(logits, dim=-1)  # (B, K)
        k = _draw_tokens(logp.exp(), rng, done)
        total += torch.where(done, 0.0, logp.gather(1, k[:, None]).squeeze(1))
        nxt = torch.where(done, tok.pad_token_id, vocab[k])
        dec = torch.cat([dec, nxt[:, None]], dim=1)
        done |= nxt == tok.sep_token_id
        if bool(done.all()):
            break
    return dec, total


def utterance_logps(model: Seq2SeqModel, said: Sequence[Said], min_tokens: int = 1) -> torch.Tensor:
    """(N,) log-probability of each kept utterance under the model's current weights, with grad."""
    model.eval()  # no dropout: the distribution the utterances were sampled from
    tok = model.tokenizer
    n = max(len(u.ids) for u in said)
    targets = torch.full((len(said), n + 1), -100, dtype=torch.long)
    targets[:, 0] = tok.cls_token_id
    for i, u in enumerate(said):
        targets[i, 1 : 1 + len(u.ids)] = u.ids
    batch = model.encode_sources([u.source for u in said], [u.features for u in said])
    logits = _restrict(model, model(batch, targets).logits, min_tokens)  # (N, U, K)
    sub = output_indices(model, targets[:, 1:])  # (N, U) indices into output_ids
    logp = torch.log_softmax(logits, dim=-1).gather(2, sub.clamp(min=0)[..., None]).squeeze(-1)
    return (logp * (sub >= 0)).sum(dim=1)
