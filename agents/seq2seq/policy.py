"""The seq2seq models as game policies: ``--guide seq2seq:CHECKPOINT`` and ``--questioner seq2seq:CHECKPOINT``.

One class serves both roles; the role comes from the checkpoint's config. Each ``act`` is one batched
``generate`` call over the episodes whose turn it is. Inputs are built by the same functions as the
training examples (:func:`agents.seq2seq.data.guide_input`, :func:`~agents.seq2seq.data.questioner_input`).
Sampling is seeded per episode and per utterance (from the slot's reset seed), so what an episode hears
does not depend on the other episodes in the batch.

Pragmatic reranking (``rerank=K``, guide only): besides the decoded answer, K answers are sampled (all
games and candidates in one batched ``generate``), and the one under which the listener
(:data:`agents.seq2seq.listener.LISTENERS`, ``listener=follower``) gets furthest along the look-ahead is
said; ties keep the decoded answer. ``pool=human+scripted`` samples K answers in each style named
(the same model, another style word), and ``prior=W`` adds W times each candidate's mean token
log-probability under the policy's own ``style`` to its listener score (``prior_norm=z``: standardised
over the answer's candidates): Fried et al.'s mix of the
speaker's and the listener's score, which keeps answers that both carry the route and sound like the
style imitated.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import torch

from agents.checkpoints import resolve_checkpoint
from agents.seq2seq.data import GUIDE, STYLES, StepsSinceAnswer, guide_input, questioner_input, step_features
from agents.seq2seq.listener import LISTENERS
from agents.seq2seq.model import Seq2SeqModel
from agents.text import sanitize
from gameplay.policy import reset_pairs, slot_ids

__all__ = ["Seq2SeqPolicy", "parse_spec"]

#: Said when a decoded utterance is empty after sanitising (cannot happen with at least one
#: non-special token generated, kept as a guard so the env always gets a legal, non-empty utterance).
_FALLBACK = {"guide": "I'm not sure.", "questioner": "Where should I go?"}


class Seq2SeqPolicy:
    """A seq2seq Guide or Questioner.

    Args:
        checkpoint: a folder written by :meth:`Seq2SeqModel.save_pretrained` (e.g. ``runs/guide-tiny/best``),
            optionally followed by ``,KEY=VALUE`` options (see :func:`parse_spec`).
        method: ``greedy``, ``beam`` or ``sample``.
        temperature, top_p: sampling parameters.
        num_beams: beam width for ``beam``.
        seed_offset: added to each episode's seed for sampling.
        style: ``human`` (default), ``scripted`` or ``r2r`` (a guide trained with ``r2r_style: r2r``):
            which kind of dialogs the model should imitate.
        max_len: longest utterance in characters (the env allows 512).
        min_tokens: generate at least this many tokens (as ``gameplay eval ... --min-tokens``).
        threads: torch CPU threads (0: leave torch's setting).
        rerank: guide only: sample this many more candidates and say the one the listener follows best
            (0: off).
        listener: the listener that scores candidates (:data:`agents.seq2seq.listener.LISTENERS`).
        pool: the styles reranking samples from, joined by ``+`` (default: ``style``); ``rerank``
            candidates each.
        prior: the weight of a candidate's mean token log-probability under ``style`` in its score
            (0: the listener alone).
        prior_norm: ``raw`` (the log-probability as it is) or ``z`` (standardised over the answer's
            candidates, so that one weight means the same for models whose log-probabilities differ in
            scale).
    """

    #: One ``generate`` costs about the same for one game as for many: BatchRunner gathers the games.
    gathers_batch = True

    def __init__(
        self,
        checkpoint: str,
        method: str = "greedy",
        temperature: float | str = 1.0,
        top_p: float | str = 0.9,
        num_beams: int | str = 4,
        seed_offset: int | str = 0,
        style: str = "human",
        max_len: int | str = 512,
        min_tokens: int | str = 1,
        threads: int | str = 0,
        rerank: int | str = 0,
        listener: str = "follower",
        pool: str = "",
        prior: float | str = 0.0,
        prior_norm: str = "raw",
        **_: Any,
    ):
        if not checkpoint:
            raise ValueError("seq2seq: give a checkpoint folder, e.g. --guide seq2seq:runs/guide-tiny/best")
        checkpoint, opts = parse_spec(checkpoint)
        method = opts.pop("method", method)
        temperature = opts.pop("temperature", temperature)
        top_p = opts.pop("top_p", top_p)
        num_beams = opts.pop("num_beams", num_beams)
        seed_offset = opts.pop("seed_offset", seed_offset)
        style = opts.pop("style", style)
        min_tokens = opts.pop("min_tokens", min_tokens)
        rerank = opts.pop("rerank", rerank)
        listener = opts.pop("listener", listener)
        pool = opts.pop("pool", pool) or style
        prior = opts.pop("prior", prior)
        prior_norm = opts.pop("prior_norm", prior_norm)
        if opts:
            raise ValueError(
                f"seq2seq: unknown option(s) {sorted(opts)}; valid: method, temperature, top_p, num_beams, seed_offset, style, min_tokens, rerank, listener, pool, prior, prior_norm"
            )
        if listener not in LISTENERS:
            raise ValueError(f"seq2seq: listener must be one of {sorted(LISTENERS)}, not {listener!r}")
        rerank = _at_least_0("rerank", rerank, int)
        if style not in STYLES:
            raise ValueError(f"seq2seq: style must be one of {STYLES}, not {style!r}")
        pools = tuple(pool.split("+"))
        if any(p not in STYLES for p in pools) or len(set(pools)) != len(pools):
            raise ValueError(f"seq2seq: pool must be styles of {STYLES} joined by +, not {pool!r}")
        prior = _at_least_0("prior", prior, float)
        if prior_norm not in ("raw", "z"):
            raise ValueError(f"seq2seq: prior_norm must be raw or z, not {prior_norm!r}")
        if int(threads) > 0:
            torch.set_num_threads(int(threads))
        self.model = Seq2SeqModel.from_pretrained(resolve_checkpoint(checkpoint, "seq2seq"))
        self.role = self.model.config.role
        self.method, self.temperature, self.top_p = method, float(temperature), float(top_p)
        self.num_beams, self.seed_offset, self.style, self.max_len = (
            int(num_beams),
            int(seed_offset),
            style,
            int(max_len),
        )
        self.min_tokens = int(min_tokens)
        if rerank and self.role != GUIDE:
            raise ValueError("seq2seq: rerank is a guide option (the checkpoint is a questioner)")
        if (prior or pools != (style,)) and not rerank:
            raise ValueError("seq2seq: pool and prior choose among reranked candidates: set rerank=K too")
        self.rerank, self.listener, self.pool, self.prior = rerank, LISTENERS[listener], pools, prior
        self.prior_norm = prior_norm
        self._seeds: dict[int, int] = {}
        self._count: dict[int, int] = {}
        self._steps = StepsSinceAnswer()

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Start episodes in ``slots`` (default 0..len(seeds)-1, forgetting the others)."""
        fresh, pairs = reset_pairs(seeds, slots)
        if fresh:
            self._seeds, self._count = {}, {}
        for s, seed in pairs:
            self._seeds[s], self._count[s] = seed, 0
        self._steps.reset(len(pairs), [s for s, _ in pairs])

    def inputs(
        self, observations: Sequence[Mapping[str, Any]], slots: Sequence[int]
    ) -> tuple[list[str], list | None]:
        """The model's source texts (and the guide's step features) for these observations."""
        if self.role == GUIDE:
            # the guide reads the env's look-ahead JSON; the step features come from the same JSON
            sources = self._sources(observations, self.style)
            feats = [step_features(o["path"], self.model.config.lookahead) for o in observations]
            return sources, feats
        sources = [
            questioner_input(
                o["target"],
                o["dialog"],
                o["tags"],
                self._steps.update(s, o),
                self.style,
                o.get("room"),
                o.get("moves"),
            )
            for o, s in zip(observations, slots)
        ]
        return sources, None

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        """One utterance per observation, decoded in one batch."""
        slots = slot_ids(observations, slots)
        sources, feats = self.inputs(observations, slots)
        seeds = []
        for s in slots:
            k = self._count.get(s, 0)
            self._count[s] = k + 1
            seeds.append(_mix(self._seeds.get(s, 0), self.seed_offset, k))
        texts = self.model.generate(
            sources,
            feats,
            method=self.method,
            temperature=self.temperature,
            top_p=self.top_p,
            num_beams=self.num_beams,
            seed=seeds,
            min_new_tokens=self.min_tokens,
        )
        if self.rerank:
            texts = self._reranked(observations, sources, feats, seeds, texts)
        return [sanitize(t, self.max_len) or _FALLBACK[self.role] for t in texts]

    def _reranked(
        self,
        observations: Sequence[Mapping[str, Any]],
        sources: list[str],
        feats: list | None,
        seeds: list[int],
        decoded: list[str],
    ) -> list[str]:
        """Per observation, the best of its decoded answer and ``rerank`` samples per pool style under
        the listener (plus ``prior`` times the mean token log-probability under ``style``)."""
        K, n = self.rerank, len(sources)
        candidates: list[list[str]] = [[d] for d in decoded]
        for j, style in enumerate(self.pool):
            srcs = sources if style == self.style else self._sources(observations, style)
            samples = self.model.generate(
                srcs,
                feats,
                repeat=K,
                method="sample",
                temperature=self.temperature,
                top_p=self.top_p,
                seed=[_mix(seeds[i], 1 + j * K + r, K) for i in range(n) for r in range(K)],
                min_new_tokens=self.min_tokens,
            )
            for i in range(n):
                candidates[i] += samples[i * K : (i + 1) * K]
        scores = [[self.listener(o["path"], c) for c in cs] for o, cs in zip(observations, candidates)]
        if self.prior:
            flat = [c for cs in candidates for c in cs]
            rows = [i for i, cs in enumerate(candidates) for _ in cs]
            logp = self.model.mean_logprobs(sources, feats, flat, rows=rows)  # each source encoded once
            k = 0
            for row in scores:
                lp = logp[k : k + len(row)]
                k += len(row)
                if self.prior_norm == "z":  # in standard deviations of this answer's candidates
                    lp = (lp - lp.mean()) / lp.std(correction=0).clamp(min=1e-3)
                for c in range(len(row)):
                    row[c] += self.prior * float(lp[c])
        return [cs[sc.index(max(sc))] for cs, sc in zip(candidates, scores)]

    def _sources(self, observations: Sequence[Mapping[str, Any]], style: str) -> list[str]:
        """The guide's source texts for these observations in another style."""
        return [guide_input(o["target"], o["dialog"], o["question"], o["path"], style) for o in observations]


def parse_spec(spec: str) -> tuple[str, dict[str, str]]:
    """``"DIR,style=scripted,method=sample"`` -> ``("DIR", {"style": "scripted", "method": "sample"})``:
    options after the checkpoint folder, so that the command line can set them
    (``--guide seq2seq:runs/guide-tiny/best,method=sample,top_p=0.8``)."""
    head, *rest = str(spec).split(",")
    opts = {}
    for item in rest:
        k, sep, v = item.partition("=")
        if not sep:
            raise ValueError(f"seq2seq: option {item!r} in {spec!r} is not KEY=VALUE")
        opts[k.strip()] = v.strip()
    return head, opts


def _at_least_0(name: str, value: Any, kind: type) -> Any:
    """``value`` as an ``int`` or ``float`` that is >= 0, or a one-line error naming the option."""
    try:
        out = kind(value)
    except ValueError:
        what = "a whole number" if kind is int else "a number"
        raise ValueError(f"seq2seq: {name} must be {what}, not {value!r}") from None
    if out < 0:
        raise ValueError(f"seq2seq: {name} must be >= 0, not {out}")
    return out


def _mix(seed: int, offset: int, k: int) -> int:
    """A 63-bit seed from (episode seed, offset, utterance number)."""
    x = (seed * 1_000_003 + offset * 7919 + k * 104_729 + 0x5EED) & ((1 << 63) - 1)
    x ^= x >> 31
    return (x * 0x9E3779B97F4A7C15) & ((1 << 63) - 1)


class RetrievalGuide:
    """``--guide retrieval:DIR``: says the human training answer whose input is nearest to this one
    (TF-IDF cosine of the guide's source texts; :class:`agents.seq2seq.eval.Retriever`), from the pairs a
    guide run saved beside its checkpoint (``DIR/train_pairs.jsonl``): the human-likeness baseline."""

    def __init__(self, checkpoint: str, style: str = "human", max_len: int | str = 512, **_: Any):
        from agents.seq2seq.data import load_examples
        from agents.seq2seq.eval import Retriever
        from scenarios.errors import DataFileError

        if not checkpoint:
            raise ValueError("retrieval: give a guide run folder, e.g. --guide retrieval:runs/guide-tiny")
        pool = resolve_checkpoint(checkpoint, "seq2seq") / "train_pairs.jsonl"
        if not pool.is_file():
            raise DataFileError(pool, "no human training pairs to retrieve from")
        pairs = [e for e in load_examples(pool) if e.role == GUIDE]
        self.retrieve, self.style, self.max_len = Retriever(pairs), style, int(max_len)

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Nothing to reset: the answer depends on the observation only."""

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[str]:
        srcs = [
            guide_input(o["target"], o["dialog"], o["question"], o["path"], self.style) for o in observations
        ]
        return [sanitize(self.retrieve(s), self.max_len) or _FALLBACK[GUIDE] for s in srcs]
