"""The visual tokens' position ids (``visual_positions``): with ``fixed`` an encoding does not depend on
how far its text is padded (pre-training at 128 tokens and the navigator at 96 place the views alike);
``after_text``, the layout of older checkpoints, does. Old checkpoints load with their layout, and a
navigator refuses a pre-trained encoder of the other layout."""

from __future__ import annotations

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("transformers")

from agents.text import load_tokenizer, minilm_path  # noqa: E402
from agents.visitron.features import build_text, collate_text  # noqa: E402
from agents.visitron.model import VisitronConfig, VisitronNavigator, build_model  # noqa: E402
from scenarios.errors import ScenarioError  # noqa: E402

pytestmark = pytest.mark.skipif(minilm_path() is None, reason="the MiniLM tokenizer package is not installed")

TINY = dict(
    hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, decoder_hidden=64, action_embed=16
)


@pytest.fixture(scope="module")
def tok():
    return load_tokenizer()


def _encode(model: VisitronNavigator, tok, pad_to: int) -> torch.Tensor:
    """The hidden states of one dialog state's real tokens (text and views), its text padded to ``pad_to``."""
    cfg = model.config
    item = build_text(
        tok, "lamp", "Q: where?\nA: go left.\n", ["sofa"], cfg.max_text_tokens, cfg.max_tag_tokens
    )
    vis = np.random.default_rng(0).normal(size=(36, cfg.view_dim)).astype(np.float32)
    with torch.no_grad():
        enc = model.eval().encode(collate_text([item], [vis], pad_to=pad_to))
    return enc.hidden[0][enc.mask[0]]


@pytest.mark.parametrize("layout", ["fixed", "after_text"])
def test_fixed_positions_make_an_encoding_independent_of_the_padding(tok, layout):
    torch.manual_seed(0)
    model = build_model(VisitronConfig(visual_positions=layout, **TINY), tok)
    short, long = _encode(model, tok, 0), _encode(model, tok, 96)
    assert short.shape == long.shape
    same = torch.allclose(short, long, atol=1e-5)
    assert same == (layout == "fixed")


def test_old_checkpoints_keep_their_layout_and_a_bad_layout_is_refused(tok, tmp_path):
    torch.manual_seed(0)
    model = build_model(VisitronConfig(**TINY), tok)
    ckpt = model.save_pretrained(tmp_path / "old", tok)
    info = json.loads((ckpt / "config.json").read_text())
    info["config"].pop("visual_positions")  # written before the field existed
    (ckpt / "config.json").write_text(json.dumps(info))
    assert VisitronNavigator.from_pretrained(ckpt).config.visual_positions == "after_text"
    with pytest.raises(ScenarioError, match="visual_positions must be one of after_text, fixed"):
        VisitronConfig(visual_positions="middle")


def test_a_navigator_refuses_an_encoder_pretrained_with_the_other_layout(tok, tmp_path):
    torch.manual_seed(0)
    enc = tmp_path / "encoder"
    build_model(VisitronConfig(**TINY), tok).bert.save_pretrained(str(enc))
    (enc / "pretrain_info.json").write_text(json.dumps({"config": {"visual_positions": "fixed"}}))
    with pytest.raises(
        ScenarioError, match="pre-trained with visual_positions 'fixed'.*set visual_positions: fixed"
    ):
        build_model(VisitronConfig(init=str(enc)), tok)
    nav = build_model(VisitronConfig(init=str(enc), visual_positions="fixed"), tok)
    assert nav.config.visual_positions == "fixed"
