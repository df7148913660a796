"""The seq2seq models' own cached decoding loop says what ``transformers``' ``generate`` says."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

torch = pytest.importorskip("torch")
pytest.importorskip("transformers")

from agents.seq2seq.model import Seq2SeqConfig, Seq2SeqModel, _n_step_features  # noqa: E402
from agents.text import minilm_path  # noqa: E402

pytestmark = pytest.mark.skipif(minilm_path() is None, reason="the MiniLM tokenizer package is not installed")

WORDS = (
    "go straight left right turn around into the kitchen bedroom hall stairs up down stop and then".split()
)


def _model(role: str, layers: int, seed: int) -> Seq2SeqModel:
    """A small random model whose answers vary in length: larger weights than at init, a random step
    context, and [SEP] made likelier so that some rows end early."""
    torch.manual_seed(seed)
    cfg = Seq2SeqConfig(
        role=role, d_model=32, encoder_layers=1, decoder_layers=layers, attention_heads=4, ffn_dim=64,
        max_source_len=64, max_target_len=12, dropout=0.0,
    )  # fmt: skip
    m = Seq2SeqModel(cfg)
    m.set_output_vocab([" ".join(WORDS)])
    with torch.no_grad():
        for p in m.bart.model.decoder.parameters():
            p.mul_(4.0)
        if m.context_proj is not None:
            m.context_proj.weight.normal_(0.0, 0.5)
        m.bart.final_logits_bias[0, m.tokenizer.sep_token_id] = 0.6
    return m.eval()


def _inputs(n: int, seed: int) -> tuple[list[str], list]:
    g = torch.Generator().manual_seed(seed)
    sources = [
        " ".join(WORDS[int(i)] for i in torch.randint(len(WORDS), (3 + k % 7,), generator=g))
        for k in range(n)
    ]
    feats = [torch.rand(5, _n_step_features(), generator=g).numpy() for _ in range(n)]
    return sources, feats


@pytest.mark.parametrize("role,layers", [("guide", 2), ("questioner", 1)])
def test_cached_decoding_equals_generate(role, layers):
    m = _model(role, layers, seed=3)
    sources, feats = _inputs(9, seed=4)
    feats = feats if role == "guide" else None
    for kw in (
        dict(method="greedy"),
        dict(method="greedy", min_new_tokens=5),
        dict(method="sample", seed=list(range(100, 109))),
        dict(method="sample", temperature=0.7, top_p=0.8, seed=list(range(9))),
        dict(method="sample", seed=7, repeat=3, max_new_tokens=6),
    ):
        ours, ours_ids = m.generate(sources, feats, return_ids=True, **kw)
        theirs, their_ids = m.generate(sources, feats, return_ids=True, _hf=True, **kw)
        assert ours == theirs, kw
        assert all(torch.equal(a, b) for a, b in zip(ours_ids, their_ids)), kw
    lengths = {len(i) for i in m.generate(sources, feats, return_ids=True, method="sample", seed=1)[1]}
    assert len(lengths) > 1  # the rows end at different steps: the padding after [SEP] is exercised
