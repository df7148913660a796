"""VISITRON pre-training: tuple extraction, masking, the three objectives, the encoder checkpoint."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest
import torch

pytest.importorskip("transformers")

from agents.visitron.data import Simulator  # noqa: E402
from agents.visitron.features import SEG_ANSWER, SEG_TAG, SEG_TARGET, build_text
from agents.visitron.model import VisitronConfig, build_model, load_visual_projection
from agents.visitron.pretrain import PretrainConfig, PretrainModel, corpus_word_ids  # noqa: E402
from agents.visitron.pretrain import main as pretrain_main  # noqa: E402
from agents.visitron.pretrain_data import (
    TAG_CLASSES,
    mask_tokens,
    ndh_tuples,
    next_direction,
    pretrain_batch,
    procedural_tuples,
    tag_spans,
)

TINY = dict(
    hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, max_text_tokens=48, max_tag_tokens=24
)


@pytest.fixture(scope="module")
def tok():
    from agents.text import load_tokenizer

    return load_tokenizer()


@pytest.fixture(scope="module")
def proc():
    tuples, scenes = procedural_tuples(1, 1)
    return tuples, Simulator(scenes)


def test_procedural_tuples_follow_the_trajectory(proc):
    tuples, sim = proc
    assert len(tuples) > 20
    assert {t.source for t in tuples} == {"procedural"}
    assert all(0 <= t.direction < 36 for t in tuples)
    assert all(set(t.tags) <= set(TAG_CLASSES) for t in tuples)
    # dialogs only grow along one game, and the first node of a regular game already has the step-0 exchange
    assert tuples[0].dialog.startswith("Q: ")


def test_next_direction_is_relative_to_the_heading(proc):
    _, sim = proc
    scene = next(iter(sim.scenes.values()))
    g = scene.graph
    for pos in range(5):
        for nxt in g.adj[pos]:
            head = float(g.heading[pos, nxt])
            assert next_direction(scene, pos, int(nxt), head) % 12 == 0  # straight ahead
            assert next_direction(scene, pos, int(nxt), head - math.pi / 2) % 12 == 3  # 90 degrees right


def test_ndh_tuples_see_the_dialog_up_to_each_node(data_dir):
    from agents.visitron.eval import load_scenes
    from scenarios.datasets import read_ndh, reconstruct_games

    games = reconstruct_games(read_ndh(data_dir / "ndh" / "val_seen.json"))[:3]
    sim = Simulator(load_scenes(data_dir, [g.scan for g in games]))
    tuples = ndh_tuples(games, sim)
    k = 0
    for g in games:
        for t, vp in enumerate(g.human_path[:-1]):
            tp = tuples[k]
            k += 1
            assert tp.viewpoint == vp  # on the human trajectory
            said = [d for d in g.dialog if d.nav_idx <= t]
            later = [d for d in g.dialog if d.nav_idx > t]
            assert tp.dialog.count("\n") == len(said)
            for d in later:
                assert " ".join(d.text.split()) not in tp.dialog
    assert k == len(tuples)


def test_tag_spans_align_with_build_text(tok, proc):
    tuples, _ = proc
    for tp in tuples[:30]:
        ids, _, segs = build_text(tok, tp.target, tp.dialog, tp.tags, 128, 24)
        pos = [i for i, s in enumerate(segs) if s == SEG_TAG]
        spans = tag_spans(tok, tp.tags, len(pos))
        assert sum(n for _, n, _ in spans) == len(pos)
        for (off, n, cls), name in zip(spans, tp.tags):
            want = tok(name, add_special_tokens=False)["input_ids"][:n]
            assert [ids[pos[off + j]] for j in range(n)] == want
            assert cls == TAG_CLASSES[name]


def test_masking_rates(tok):
    rng = np.random.default_rng(0)
    n_words, n_tags = 20000, 4000
    ids = list(rng.integers(2000, 20000, size=n_words)) + [5000 + (k % 7) for k in range(2 * n_tags)]
    segs = [SEG_ANSWER] * (n_words // 2) + [SEG_TARGET] * (n_words // 2) + [SEG_TAG] * (2 * n_tags)
    spans = [(2 * k, 2, k % 81) for k in range(n_tags)]  # two wordpieces per tag
    m_ids, mlm, tags = mask_tokens(ids, segs, spans, rng, tok.mask_token_id, tok.vocab_size, True, True, 0.15)
    chosen = [i for i in range(n_words) if mlm[i] != -100]
    assert abs(len(chosen) / n_words - 0.15) < 0.01
    masked = sum(m_ids[i] == tok.mask_token_id for i in chosen) / len(chosen)
    kept = sum(m_ids[i] == ids[i] for i in chosen) / len(chosen)
    assert abs(masked - 0.8) < 0.03 and abs(kept - 0.1) < 0.03  # the rest: random words
    assert all(mlm[i] == ids[i] for i in chosen)
    assert all(m_ids[i] == ids[i] for i in range(n_words) if mlm[i] == -100)
    assert all(x == -100 for x in tags[:n_words]) and all(x == -100 for x in mlm[n_words:])
    tag_masked = [k for k in range(n_tags) if tags[n_words + 2 * k] != -100]
    assert abs(len(tag_masked) / n_tags - 0.15) < 0.02
    for k in tag_masked:  # whole tags, labelled with the object class (not a word id)
        for j in (0, 1):
            assert m_ids[n_words + 2 * k + j] == tok.mask_token_id and tags[n_words + 2 * k + j] == k % 81
    # objectives off: nothing masked
    same, mlm0, tags0 = mask_tokens(ids, segs, spans, rng, tok.mask_token_id, tok.vocab_size, False, False)
    assert same == ids and set(mlm0) == {-100} and set(tags0) == {-100}


@pytest.mark.parametrize("objectives", [("mlm",), ("tags",), ("direction",), ("mlm", "tags", "direction")])
def test_a_few_steps_lower_each_enabled_loss(tok, proc, objectives):
    tuples, sim = proc
    torch.manual_seed(0)
    cfg = VisitronConfig(**TINY)
    model = PretrainModel(build_model(cfg, tok), corpus_word_ids(tuples[:16], tok, cfg))
    batch = pretrain_batch(tuples[:16], tok, model.nav.config, sim.features, np.random.default_rng(1), "mlm" in objectives, "tags" in objectives, 0.3)  # fmt: skip
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    model.eval()  # no dropout: the same batch gives the same loss
    with torch.no_grad():
        first = {k: float(v) for k, v in model(batch, objectives).items() if k in objectives}
    assert set(first) == set(objectives)
    for _ in range(10):
        losses = model(batch, objectives)
        opt.zero_grad()
        sum(losses[o] for o in objectives).backward()
        opt.step()
    with torch.no_grad():
        last = {k: float(v) for k, v in model(batch, objectives).items() if k in objectives}
    for o in objectives:
        assert last[o] < first[o] - 0.05, (o, first[o], last[o])


def test_cli_writes_an_encoder_the_navigator_starts_from(tmp_path, tok, capsys):
    cfg_file = tmp_path / "pre.yaml"
    keys = dict(TINY, ndh="", r2r="", procedural_houses=1, iters=3, batch_size=8, eval_every=2, threads=1)
    cfg_file.write_text("".join(f"{k}: {json.dumps(v)}\n" for k, v in keys.items()))
    out = tmp_path / "pre"
    args = argparse.Namespace(
        config=str(cfg_file), data=str(tmp_path), out=str(out), overrides=[], show_config=False
    )
    assert pretrain_main(args) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["iters"] == 3 and summary["objectives"] == ["mlm", "tags", "direction"]
    assert (out / "last" / "trainer_state.pt").is_file()
    state = torch.load(out / "last" / "trainer_state.pt", weights_only=False)["model"]

    def holds_the_pretrained_bert(model) -> None:
        for k, v in model.bert.state_dict().items():
            assert torch.equal(v, state[f"nav.bert.{k}"]), k

    # the navigator's own initialisation hook reads the encoder directory
    nav = build_model(VisitronConfig(init=str(out / "encoder")), tok)
    assert nav.config.hidden_size == 32 and nav.config.num_layers == 1
    holds_the_pretrained_bert(nav)
    assert load_visual_projection(nav, out / "encoder")
    assert torch.equal(nav.vis_proj[0].weight, state["nav.vis_proj.0.weight"])
    # the run folder is a checkpoint: init=OUT starts from OUT/encoder
    holds_the_pretrained_bert(build_model(VisitronConfig(init=str(out)), tok))
    # so does the game-play trainer (`gameplay train dagger --set init=DIR`, the Table 1 rerun)
    from agents.dagger.train import DaggerConfig, _build_model

    model, _, _ = _build_model(DaggerConfig(**TINY, init=str(out)), tmp_path / "dagger", resume=False)
    holds_the_pretrained_bert(model)
    assert torch.equal(model.vis_proj[0].weight, state["nav.vis_proj.0.weight"])
    assert model.config.reset_on_dialog  # the trainer's own setting survives the init
    # a rerun resumes (nothing left to do) and keeps the same config
    assert pretrain_main(args) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["iters"] == 3
    assert PretrainConfig().mask_prob == 0.15
