"""Fuzzed checkpoint folders: a VISITRON navigator (``--navigator visitron:DIR``), a seq2seq guide
(``--guide seq2seq:DIR``) and an asking head (``--asking learned:DIR``), each loaded by name through
:func:`gameplay.policy.resolve` as every command does.

Starting points: tiny random models saved by their own ``save_*``. Mutations: a file deleted, emptied,
truncated or overwritten with random bytes (``model.safetensors`` above all), bytes flipped in the
weights' header, the config JSON mutated, or replaced by the config of another model (a seq2seq config
in a navigator folder, a navigator's in a guide folder, a BERT encoder's), the weights of another model,
a file made a folder. Each case ends in a one-line :class:`~scenarios.errors.ScenarioError` naming the
folder, or a loaded agent. Cases in the normal suite: 40 + 30 + 30 = 100. ``-m slow``: ten times.
"""

from __future__ import annotations

import json
import shutil

import pytest
from hypothesis import Phase, given
from hypothesis import strategies as st

pytest.importorskip("torch")
pytest.importorskip("safetensors")

from gameplay.policy import resolve  # noqa: E402
from tests.fuzz.corpus import (  # noqa: E402
    Slots,
    clean_outcome,
    corrupted,
    count,
    fuzz_settings,
    mutated_tree,
)

SCALES = [pytest.param(1, id="normal"), pytest.param(10, id="slow", marks=pytest.mark.slow)]

NAV_TINY = dict(
    hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, decoder_hidden=32, action_embed=16,
    max_text_tokens=96, max_tag_tokens=24,
)  # fmt: skip
SEQ_TINY = dict(
    d_model=32,
    encoder_layers=1,
    decoder_layers=1,
    attention_heads=2,
    ffn_dim=64,
    max_source_len=64,
    max_target_len=6,
)


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    """Valid tiny checkpoints: navigator, seq2seq guide, asking head (of that navigator), BERT encoder config."""
    import torch

    from agents.asking.head import AskerHead, navigator_fingerprint, save_asker
    from agents.seq2seq.model import Seq2SeqConfig, Seq2SeqModel
    from agents.text import load_tokenizer
    from agents.visitron.model import VisitronConfig, VisitronNavigator, build_model

    root = tmp_path_factory.mktemp("checkpoints")
    torch.manual_seed(0)
    tok = load_tokenizer()
    build_model(VisitronConfig(**NAV_TINY), tok).save_pretrained(root / "navigator", tok)
    guide = Seq2SeqModel(Seq2SeqConfig(role="guide", **SEQ_TINY))
    guide.set_output_vocab(["go left", "stop here", "turn around"])
    guide.save_pretrained(root / "guide")
    nav = VisitronNavigator.from_pretrained(root / "navigator")
    info = {"navigator": str(root / "navigator"), "navigator_fingerprint": navigator_fingerprint(nav)}
    save_asker(AskerHead(40, hidden=8), root / "asker", info)
    return root


#: kind -> (role, name prefix, folder, the files to mutate)
KINDS = {
    "navigator": ("navigator", "visitron:", "navigator", ("model.safetensors", "config.json")),
    "guide": ("guide", "seq2seq:", "guide", ("model.safetensors", "seq2seq_config.json")),
    "asker": ("asking", "learned:", "asker", ("asker.safetensors", "asker.json")),
}
#: configs of other models, put in place of a checkpoint's own
FOREIGN_CONFIGS = {
    "encoder": {"hidden_size": 32, "num_hidden_layers": 1, "architectures": ["BertModel"]},
    "navigator": "navigator/config.json",
    "guide": "guide/seq2seq_config.json",
    "asker": "asker/asker.json",
}


def _load(kind: str, folder):
    role, prefix, _, _ = KINDS[kind]
    return resolve(role, f"{prefix}{folder}")


@st.composite
def folder_change(draw, checkpoints, kind: str):
    """(description, a function that changes a copy of the checkpoint folder)."""
    _, _, name, files = KINDS[kind]
    target = draw(st.sampled_from(files + ("tokenizer.json", "vocab.txt", "tokenizer_config.json")))
    how = draw(
        st.sampled_from(
            ["delete", "bytes", "bytes", "config", "config", "foreign-config", "foreign-weights", "dir"]
        )
    )
    if how == "bytes":
        data, corrupt = draw(corrupted((checkpoints / name / files[0]).read_bytes()[:4096]))
        full = (checkpoints / name / target).read_bytes() if (checkpoints / name / target).is_file() else b""
        tail = full[len(data) :] if corrupt in ("flip", "insert", "nul", "digits") else b""

        def change(folder, data=data + tail, target=target):
            (folder / target).write_bytes(data)

        return f"{target}: {corrupt}", change
    if how == "config":
        cfg = json.loads((checkpoints / name / files[1]).read_text())
        new, ops = draw(mutated_tree(cfg))

        def change(folder, new=new):
            (folder / files[1]).write_text(json.dumps(new))

        return f"{files[1]}: {ops}", change
    if how == "foreign-config":
        other = draw(st.sampled_from(sorted(FOREIGN_CONFIGS)))
        src = FOREIGN_CONFIGS[other]
        text = json.dumps(src) if isinstance(src, dict) else (checkpoints / src).read_text()

        def change(folder, text=text):
            (folder / files[1]).write_text(text)

        return f"{files[1]}: the config of a {other}", change
    if how == "foreign-weights":
        other = draw(st.sampled_from([k for k in KINDS if k != kind]))
        src = checkpoints / KINDS[other][2] / KINDS[other][3][0]

        def change(folder, src=src):
            shutil.copyfile(src, folder / files[0])

        return f"{files[0]}: the weights of a {other}", change
    if how == "dir":

        def change(folder, target=target):
            p = folder / target
            if p.exists():
                p.unlink()
            p.mkdir()

        return f"{target}: a folder", change

    def change(folder, target=target):
        (folder / target).unlink(missing_ok=True)

    return f"{target}: deleted", change


@pytest.mark.parametrize("scale", SCALES)
@pytest.mark.parametrize("kind, n", [("navigator", 40), ("guide", 30), ("asker", 30)])
def test_checkpoint_folders(kind, n, scale, checkpoints, scratch):
    slots = Slots(scratch, f"ckpt-{kind}-{scale}")
    name = KINDS[kind][2]

    # no shrinking: each case loads a model, and a slow case shrinks for many minutes
    @fuzz_settings(n * scale, phases=[Phase.explicit, Phase.reuse, Phase.generate])
    @given(folder_change(checkpoints, kind))
    def case(arg):
        what, change = arg
        count(f"checkpoint-{kind}")
        root = slots.dir()
        folder = root / name
        shutil.copytree(checkpoints / name, folder)
        change(folder)
        result, msg = clean_outcome(lambda: _load(kind, folder), (str(folder),))
        assert msg is not None or result is not None, what

    case()


def test_checkpoints_load(checkpoints):
    for kind in KINDS:
        assert _load(kind, checkpoints / KINDS[kind][2]) is not None
