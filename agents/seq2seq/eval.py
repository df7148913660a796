"""``gameplay eval guide|questioner --checkpoint DIR --ndh FILE [--data DIR]``: BLEU against human utterances.

The held-out examples are the NDH instances of FILE (one question-answer pair each, as in training:
:func:`agents.seq2seq.data.ndh_examples`) in houses the checkpoint has not seen: the training and
validation houses saved in the checkpoint are left out, so ``--ndh ndh/val_seen.json`` scores exactly the
test houses of the training split, and a file of other houses (``val_unseen``) is scored whole.

Prints one JSON object::

    {"bleu": ..., "mean_length": ..., "baselines": {"template": {...}, "retrieval": {...}},
     "examples": N, "houses": H, "reference_mean_length": ...}

BLEU is sacrebleu's corpus BLEU on lower-cased text (the tokenizer is uncased); lengths are in words.
Baselines: ``template`` is the scripted TemplateGuide / TemplateQuestioner on the same inputs;
``retrieval`` says the human training utterance whose input is nearest (TF-IDF cosine of the source
texts) to the example's input.
"""

from __future__ import annotations

import json
import math
import re
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.checkpoints import resolve_checkpoint
from agents.seq2seq.data import GUIDE, QUESTIONER, Example, load_examples, ndh_examples
from agents.seq2seq.model import CheckpointError, Seq2SeqModel, read_checkpoint_meta
from scenarios.errors import ScenarioError

__all__ = ["main_guide", "main_questioner", "evaluate", "bleu_and_length", "Retriever", "template_utterances"]


def bleu_and_length(hypotheses: Sequence[str], references: Sequence[str]) -> dict[str, float]:
    """Corpus BLEU (sacrebleu, lower-cased) and the mean hypothesis length in words."""
    import sacrebleu

    hyps = [h.lower() for h in hypotheses]
    refs = [r.lower() for r in references]
    bleu = sacrebleu.corpus_bleu(hyps, [refs]).score if hyps else 0.0
    return {
        "bleu": round(float(bleu), 2),
        "mean_length": round(float(np.mean([len(h.split()) for h in hyps])) if hyps else 0.0, 2),
    }


_WORD = re.compile(r"[a-z0-9]+|\[[a-z]+\]")


class Retriever:
    """Nearest training utterance by input: TF-IDF cosine similarity of the source texts."""

    def __init__(self, examples: Sequence[Example]):
        if not examples:
            raise ScenarioError("retrieval baseline: no training pairs in the checkpoint")
        self.targets = [e.target for e in examples]
        docs = [Counter(_WORD.findall(e.source.lower())) for e in examples]
        df = Counter(w for d in docs for w in d)
        n = len(docs)
        self.idf = {w: math.log((1 + n) / (1 + c)) + 1.0 for w, c in df.items()}
        self.vocab = {w: i for i, w in enumerate(sorted(df))}
        self.matrix = np.stack([self._vector(d) for d in docs])  # (N, W)

    def _vector(self, counts: Counter) -> np.ndarray:
        v = np.zeros(len(self.vocab), dtype=np.float32)
        for w, c in counts.items():
            if w in self.vocab:
                v[self.vocab[w]] = (1 + math.log(c)) * self.idf[w]
        norm = float(np.linalg.norm(v))
        return v / norm if norm > 0 else v

    def __call__(self, source: str) -> str:
        sims = self.matrix @ self._vector(Counter(_WORD.findall(source.lower())))  # (N,)
        return self.targets[int(np.argmax(sims))]


def template_utterances(examples: Sequence[Example], seed: int = 0) -> list[str]:
    """What the scripted TemplateGuide / TemplateQuestioner says on each example's observation."""
    from agents.scripted.common import make_rng
    from agents.scripted.guide import TemplateGuide
    from agents.scripted.questioner import TemplateQuestioner

    out = []
    for k, e in enumerate(examples):
        rng = make_rng(seed + k)
        obs = dict(e.observation or {})
        if e.role == GUIDE:
            out.append(TemplateGuide().answer(obs, rng))
        else:
            out.append(TemplateQuestioner().question(obs, rng))
    return out


def evaluate(
    model: Seq2SeqModel,
    examples: Sequence[Example],
    train_pairs: Sequence[Example],
    batch_size: int = 32,
    method: str = "greedy",
    min_new_tokens: int = 1,
) -> dict[str, Any]:
    """The evaluation JSON of ``model`` on ``examples`` (see the module doc)."""
    hyps: list[str] = []
    for i in range(0, len(examples), batch_size):
        chunk = examples[i : i + batch_size]
        sources, feats = [e.source for e in chunk], [e.features for e in chunk]
        hyps += model.generate(sources, feats, method=method, min_new_tokens=min_new_tokens)
    refs = [e.target for e in examples]
    result = bleu_and_length(hyps, refs)
    result["baselines"] = {
        "template": bleu_and_length(template_utterances(examples), refs),
        "retrieval": None,  # no human training pairs to retrieve from
    }
    if train_pairs:
        retrieve = Retriever(train_pairs)
        result["baselines"]["retrieval"] = bleu_and_length([retrieve(e.source) for e in examples], refs)
    result["examples"] = len(examples)
    result["houses"] = len({e.scan for e in examples})
    result["reference_mean_length"] = round(
        float(np.mean([len(r.split()) for r in refs])) if refs else 0.0, 2
    )
    return result


def held_out_examples(
    checkpoint: Path, ndh_file: str, data_dir: Path | None, role: str, lookahead: int
) -> list[Example]:
    """The examples of ``ndh_file`` in houses the checkpoint has not trained or validated on."""
    from agents.seq2seq.train import resolve_data_file
    from scenarios.datasets import read_ndh
    from scenarios.scene import load_matterport_scene

    if data_dir is None:
        default = Path(__file__).resolve().parents[3] / "shared" / "data"
        if not (default / "matterport").is_dir():
            raise ScenarioError("gameplay eval: NDH houses need the data directory: pass --data DIR")
        data_dir = default
    seen = set(read_checkpoint_meta(checkpoint).get("train_info", {}).get("seen_scans", []))
    insts = [i for i in read_ndh(resolve_data_file(ndh_file, data_dir)) if i.scan not in seen]
    scenes = {s: load_matterport_scene(data_dir, s) for s in sorted({i.scan for i in insts})}
    examples = ndh_examples(insts, scenes, role, lookahead)
    if not examples:
        raise ScenarioError(f"{ndh_file}: no question-answer pairs in houses the checkpoint has not seen")
    return examples


def _main(args: Any, role: str) -> int:
    ckpt = resolve_checkpoint(args.checkpoint, "seq2seq")
    model = Seq2SeqModel.from_pretrained(ckpt)
    if model.config.role != role:
        raise CheckpointError(f"{ckpt}: a {model.config.role} checkpoint, not a {role} one")
    pool = ckpt / "train_pairs.jsonl"
    train_pairs = load_examples(pool) if pool.is_file() else []
    data_dir = Path(args.data).expanduser() if getattr(args, "data", None) else None
    examples = held_out_examples(ckpt, args.ndh, data_dir, role, model.config.lookahead)
    batch = int(getattr(args, "batch_size", 32) or 32)
    min_tokens = int(getattr(args, "min_tokens", 1) or 1)
    print(json.dumps(evaluate(model, examples, train_pairs, batch, min_new_tokens=min_tokens)))
    return 0


def main_guide(args: Any) -> int:
    """``gameplay eval guide``."""
    return _main(args, GUIDE)


def main_questioner(args: Any) -> int:
    """``gameplay eval questioner``."""
    return _main(args, QUESTIONER)
