"""Co-trained seq2seq partners: utterances sampled token by token score, by teacher forcing, as they were
drawn; a tiny run fine-tunes guide and questioner with the navigator (REINFORCE on the shared reward),
saves them beside it, plays them back as ``seq2seq:OUT/best/guide`` and resumes."""

from __future__ import annotations

import json

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("transformers")

from agents.finetune.partners import Said, sample_ids, utterance_logps  # noqa: E402
from agents.seq2seq.model import Seq2SeqConfig, Seq2SeqModel  # noqa: E402

SEQ_TINY = dict(
    d_model=32,
    encoder_layers=1,
    decoder_layers=1,
    attention_heads=2,
    ffn_dim=64,
    max_source_len=64,
    max_target_len=6,
)
WORDS = ["go left then right and straight ahead", "stop in the room there", "where should i go now"]


def _tiny(role: str, seed: int = 0) -> Seq2SeqModel:
    torch.manual_seed(seed)
    m = Seq2SeqModel(Seq2SeqConfig(role=role, **SEQ_TINY))
    m.set_output_vocab(WORDS)
    return m


@pytest.fixture(scope="module")
def partners(navigator, tmp_path_factory):
    """Tiny random seq2seq guide and questioner checkpoints (after the navigator: it skips without MiniLM)."""
    root = tmp_path_factory.mktemp("partners")
    for role in ("guide", "questioner"):
        _tiny(role).save_pretrained(root / role)
    return root / "guide", root / "questioner"


def test_sampled_utterances_score_as_drawn(partners):
    model = Seq2SeqModel.from_pretrained(partners[0])
    tok = model.tokenizer
    sources = ["where now ?", "the room is ahead of you , then left", "stop"]
    rng = torch.Generator().manual_seed(5)
    ids, logps = sample_ids(model, sources, [None] * 3, rng, min_tokens=2)
    special = set(tok.all_special_ids) - {tok.sep_token_id}
    for row in ids:
        sep = (row == tok.sep_token_id).nonzero()
        assert len(row) == SEQ_TINY["max_target_len"] or int(sep[0]) == len(row) - 1
        assert not (set(row.tolist()) & special) and tok.sep_token_id not in row[:2].tolist()
        assert set(row.tolist()) <= set(model.output_ids.tolist())
    said = [Said(s, None, r, lp) for s, r, lp in zip(sources, ids, logps)]
    scored = utterance_logps(model, said, min_tokens=2)
    assert scored.requires_grad
    torch.testing.assert_close(scored.detach(), torch.tensor(logps), atol=1e-4, rtol=1e-4)


def test_guide_and_questioner_learn_with_the_navigator(navigator, partners, tmp_path):
    from safetensors.torch import load_file

    from agents.finetune.train import GameplayTrainConfig, train
    from gameplay.policy import resolve

    guide, questioner = (f"seq2seq:{p}" for p in partners)
    kw = dict(train_games="procedural:1:7", eval_games="procedural:1:7", max_steps=6, batch_size=4)
    kw |= dict(eval_every=2, threads=1, algorithm="ppo", ppo_epochs=1, ppo_minibatches=1, partner_lr=1e-3)
    kw |= dict(train_guide=True, train_questioner=True)
    out = tmp_path / "co"
    summary = train(GameplayTrainConfig(iters=2, **kw), navigator, guide, questioner, out, progress=False)
    assert summary["iters"] == 2
    logs = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    train_logs = [r for r in logs if r["split"] == "train"]
    assert all(r["guide_utterances"] > 0 and r["questioner_utterances"] > 0 for r in train_logs)
    assert all("partner_loss" in r for r in train_logs)
    for role, src in zip(("guide", "questioner"), partners):
        start, now = (
            load_file(str(src / "model.safetensors")),
            load_file(str(out / "last" / role / "model.safetensors")),
        )
        assert any(not torch.equal(start[k], now[k]) for k in start), role  # it learned
        assert (out / "best" / role / "seq2seq_config.json").is_file()
    assert json.loads((out / "best" / "config.json").read_text())["gameplay"]["co_trained"] == [
        "guide",
        "questioner",
    ]
    played = resolve("guide", f"seq2seq:{out}/best/guide")
    assert played.role == "guide"
    # a rerun resumes the navigator and both partners from last/
    summary = train(GameplayTrainConfig(iters=3, **kw), navigator, guide, questioner, out, progress=False)
    assert summary["iters"] == 3
