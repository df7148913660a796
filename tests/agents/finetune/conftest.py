"""Fixtures of the game-play fine-tuning tests: a tiny random navigator checkpoint (and its sizes)."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

#: The tiny navigator's architecture (fast on 2 CPU cores).
TINY = dict(
    hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, decoder_hidden=64, action_embed=16
)


@pytest.fixture(scope="session")
def tiny_dims() -> dict:
    """The architecture fields of the ``navigator`` fixture."""
    return dict(TINY)


@pytest.fixture(scope="session")
def navigator(tmp_path_factory):
    """A randomly initialised tiny navigator checkpoint (skips without torch or the MiniLM tokenizer)."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("transformers")
    from agents.text import load_tokenizer, minilm_path
    from agents.visitron.model import VisitronConfig, build_model

    if minilm_path() is None:
        pytest.skip("the MiniLM tokenizer package is not installed")
    tok = load_tokenizer()
    torch.manual_seed(0)
    model = build_model(VisitronConfig(action_space="viewpoint", **TINY), tok)
    return model.save_pretrained(tmp_path_factory.mktemp("nav") / "ckpt", tok)
