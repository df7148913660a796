"""The seq2seq Guide and Questioner: model, decoding, checkpoints, data, policy, training and evaluation."""

from __future__ import annotations

import json
import os
import string
from argparse import Namespace

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

torch = pytest.importorskip("torch")
pytest.importorskip("transformers")

from agents.seq2seq.data import (  # noqa: E402
    GUIDE,
    QUESTIONER,
    guide_input,
    lookahead_from_path,
    ndh_examples,
    render_dialog,
    scripted_examples,
    tags_by_direction,
)
from agents.seq2seq.model import CheckpointError, Seq2SeqConfig, Seq2SeqModel, init_encoder_from_bert  # noqa: E402
from agents.text import minilm_path  # noqa: E402

pytestmark = pytest.mark.skipif(minilm_path() is None, reason="the MiniLM tokenizer package is not installed")

TINY = dict(
    d_model=32,
    encoder_layers=1,
    decoder_layers=1,
    attention_heads=2,
    ffn_dim=64,
    max_source_len=96,
    max_target_len=16,
)


@pytest.fixture(scope="module", autouse=True)
def _threads():
    old = torch.get_num_threads()
    torch.set_num_threads(2)
    yield
    torch.set_num_threads(old)


@pytest.fixture(scope="module")
def games():
    from scenarios.sets import load_game_set

    return load_game_set("procedural:2:5")


@pytest.fixture(scope="module")
def scripted(games):
    return scripted_examples(games, 8, seed=0)


def tiny_model(role: str, examples=None, seed: int = 0) -> Seq2SeqModel:
    torch.manual_seed(seed)
    m = Seq2SeqModel(Seq2SeqConfig(role=role, **TINY))
    if examples:
        m.set_output_vocab([e.target for e in examples])
    return m


@pytest.fixture(scope="module")
def guide_ckpt(tmp_path_factory, scripted):
    """A tiny guide trained a few steps on scripted answers, saved."""
    ex = scripted[0][:16]
    m = tiny_model(GUIDE, scripted[0])
    opt = torch.optim.AdamW(m.parameters(), lr=3e-3)
    batch = m.encode_sources([e.source for e in ex], [e.features for e in ex])
    tgt = m.encode_targets([e.target for e in ex])
    for _ in range(6):
        loss = m(batch, tgt).loss
        opt.zero_grad()
        loss.backward()
        opt.step()
    out = tmp_path_factory.mktemp("ckpt") / "guide"
    m.save_pretrained(out, extra={"train_info": {"seen_scans": []}})
    from agents.seq2seq.data import save_examples

    save_examples(out / "train_pairs.jsonl", ex)
    return out


# ----------------------------------------------------------------------------- model
def test_training_lowers_loss(scripted):
    ex = scripted[0][:8]
    m = tiny_model(GUIDE, scripted[0])
    batch = m.encode_sources([e.source for e in ex], [e.features for e in ex])
    tgt = m.encode_targets([e.target for e in ex])
    out = m(batch, tgt)
    assert out.logits.shape[:2] == (len(ex), tgt.shape[1] - 1)
    assert out.logits.shape[2] == len(m.output_ids)
    first = float(out.loss.detach())
    opt = torch.optim.AdamW(m.parameters(), lr=5e-3)
    for _ in range(8):
        loss = m(batch, tgt).loss
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert float(m(batch, tgt).loss.detach()) < first - 0.5


def test_save_load_roundtrip(guide_ckpt, scripted):
    m = Seq2SeqModel.from_pretrained(guide_ckpt)
    again = Seq2SeqModel.from_pretrained(guide_ckpt)
    assert (guide_ckpt / "model.safetensors").is_file() and (guide_ckpt / "tokenizer.json").is_file()
    ex = scripted[0][:4]
    b = m.encode_sources([e.source for e in ex], [e.features for e in ex])
    t = m.encode_targets([e.target for e in ex])
    assert torch.allclose(m(b, t).logits, again(b, t).logits)
    assert torch.equal(m.output_mask, again.output_mask)
    assert m.generate([e.source for e in ex], [e.features for e in ex]) == again.generate(
        [e.source for e in ex], [e.features for e in ex]
    )


def test_mismatched_config_is_a_clear_error(guide_ckpt, tmp_path):
    with pytest.raises(CheckpointError, match="d_model"):
        Seq2SeqModel.from_pretrained(guide_ckpt, Seq2SeqConfig(role=GUIDE, **{**TINY, "d_model": 64}))
    with pytest.raises(CheckpointError, match="role"):
        Seq2SeqModel.from_pretrained(guide_ckpt, Seq2SeqConfig(role=QUESTIONER, **TINY))
    # a config JSON that does not describe its weights
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(guide_ckpt, bad)
    meta = json.loads((bad / "seq2seq_config.json").read_text())
    meta["config"]["ffn_dim"] = 128
    (bad / "seq2seq_config.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="weights do not fit"):
        Seq2SeqModel.from_pretrained(bad)
    with pytest.raises(CheckpointError, match="not a seq2seq checkpoint"):
        Seq2SeqModel.from_pretrained(tmp_path)


def test_decoding_is_deterministic_and_batch_independent(guide_ckpt, scripted):
    m = Seq2SeqModel.from_pretrained(guide_ckpt)
    ex = scripted[0][:3]
    src, feats = [e.source for e in ex], [e.features for e in ex]
    greedy = m.generate(src, feats, method="greedy", max_new_tokens=8)
    assert greedy == m.generate(src, feats, method="greedy", max_new_tokens=8)
    assert all(g.strip() for g in greedy)
    beam = m.generate(src, feats, method="beam", num_beams=3, max_new_tokens=8)
    assert beam == m.generate(src, feats, method="beam", num_beams=3, max_new_tokens=8) and len(beam) == 3
    kw = dict(method="sample", temperature=1.5, top_p=0.95, max_new_tokens=8)
    s1 = m.generate(src, feats, seed=[11, 12, 13], **kw)
    assert s1 == m.generate(src, feats, seed=[11, 12, 13], **kw)
    assert m.generate(src[1:2], feats[1:2], seed=[12], **kw) == s1[1:2]  # a row's sample ignores the batch
    assert m.generate(src, feats, seed=[101, 202, 303], **kw) != s1
    ids = m.tokenizer(m.generate(src, feats, min_new_tokens=6, max_new_tokens=8), add_special_tokens=False)
    assert all(len(i) >= 6 for i in ids["input_ids"])  # at least min_new_tokens before [SEP]


def test_encoder_init_from_bert_matches_bert(tmp_path):
    from transformers import BertConfig, BertModel

    torch.manual_seed(0)
    bert = BertModel(
        BertConfig(
            vocab_size=30522, hidden_size=32, num_hidden_layers=1, num_attention_heads=2, intermediate_size=64
        )
    )
    bert.save_pretrained(tmp_path / "bert")
    m = Seq2SeqModel(Seq2SeqConfig(role=QUESTIONER, **TINY))
    init_encoder_from_bert(m, tmp_path / "bert")
    m.eval()
    bert.eval()
    b = m.encode_sources(["sofa [SEP] where is the kitchen?", "go left"])  # BERT's own vocabulary
    emb, mask = m._encoder_inputs(b)
    ours = m.bart.get_encoder()(inputs_embeds=emb, attention_mask=mask).last_hidden_state  # before centring
    theirs = bert(input_ids=b["input_ids"], attention_mask=b["attention_mask"]).last_hidden_state
    valid = b["attention_mask"].bool()
    assert torch.allclose(ours[valid], theirs[valid], atol=2e-3)  # LayerNorm eps differs (1e-5 vs 1e-12)
    with pytest.raises(CheckpointError, match="d_model"):
        init_encoder_from_bert(
            Seq2SeqModel(Seq2SeqConfig(role=QUESTIONER, **{**TINY, "d_model": 64})), tmp_path / "bert"
        )


# ----------------------------------------------------------------------------- data
def test_serialisation_matches_the_env(games):
    from gameplay.env import raw_env

    e = raw_env(games=games, mode="general")
    e.reset(seed=3)
    st = e.game
    for _ in range(3):  # walk a few steps so the heading is the last move's
        st.apply(st.oracle_action())
    obs = e.observe("guide")
    path = st.graph.shortest_path_idx(st.pos, int(st.goal_near[st.pos]))
    ids = [st.graph.ids[i] for i in path]
    assert lookahead_from_path(st.scene, ids, st.heading, st.game.end_panos, 5) == json.loads(obs["path"])
    assert tags_by_direction(st.scene, st.viewpoint, st.heading) == st.tags_by_direction()
    src = guide_input(obs["target"], "Q: where?\nA: go left\nQ: now?\nA: right\n", "which way?", obs["path"])
    assert src.startswith("human [TAR] ") and src.index("[GUI] right") < src.index("[GUI] go left")
    assert render_dialog("Q: a\nA: b\n") == "[GUI] b [NAV] a"


def test_scripted_examples_record_both_roles(scripted):
    guide, questioner = scripted
    assert guide and len(guide) == len(questioner)
    assert all(
        e.role == GUIDE and e.source.startswith("scripted [TAR]") and len(e.features) == 5 for e in guide
    )
    assert all(e.role == QUESTIONER and "moved" in e.source and e.target for e in questioner)


def test_blind_scripted_examples_describe_where_the_navigator_is(games):
    from agents.seq2seq.policy import Seq2SeqPolicy

    guide, questioner = scripted_examples(games, 6, seed=0, guide_blind=True)
    assert guide == [] and questioner  # the blind guide's answers come from a belief: not recorded
    for e in questioner:
        room, moves = e.observation["room"], e.observation["moves"]
        assert f"here: {room}, {moves} moves. [SEP]" in e.source and e.target.startswith("I'm in")
    sighted = scripted_examples(games, 6, seed=0)[1]
    assert all("here:" not in e.source and "room" not in e.observation for e in sighted)
    # the policy builds the same source from the env's observation
    obs = {
        "target": "lamp",
        "dialog": "",
        "tags": "ahead: bed",
        "state": [0, 0, 0, 0],
        "room": "bedroom",
        "moves": 0,
    }
    policy = Seq2SeqPolicy.__new__(Seq2SeqPolicy)
    policy.role, policy.style = QUESTIONER, "scripted"
    from agents.seq2seq.data import StepsSinceAnswer

    policy._steps = StepsSinceAnswer()
    policy._steps.reset(1)
    src, _ = policy.inputs([obs], [0])
    assert src == ["scripted [TAR] lamp [SEP] moved 0 steps. here: bedroom, 0 moves. [SEP] ahead: bed [SEP]"]


@pytest.mark.parametrize(
    "question, room, tags, says",
    [
        ("I'm in the bathroom, where now?", "room 3", "", True),
        ("okay, kitchen or hall?", "kitchen", "", True),
        ("which way?", "room 7", "ahead: sofa", False),
        ("go past the sofa?", "room 7", "ahead: sofa, lamp", True),
        ("is it in room 7?", "room 7", "", False),  # a region id is not a description
    ],
)
def test_describes(question, room, tags, says):
    from agents.seq2seq.data import describes

    assert describes(question, room, tags) is says


def test_ndh_examples(data_dir):
    from scenarios.datasets import read_ndh
    from scenarios.scene import load_matterport_scene

    insts = read_ndh(data_dir / "ndh" / "val_seen.json")
    scans = sorted({i.scan for i in insts})[:4]
    insts = [i for i in insts if i.scan in scans]
    scenes = {s: load_matterport_scene(data_dir, s) for s in scans}
    guide = ndh_examples(insts, scenes, GUIDE)
    questioner = ndh_examples(insts, scenes, QUESTIONER)
    with_dialog = [i for i in insts if i.dialog]
    assert len(guide) == len(questioner) == len(with_dialog)
    for ex, inst in zip(guide, with_dialog):
        assert ex.target == " ".join(inst.dialog[-1].text.split()) and ex.origin == "ndh"
        steps = ex.observation["path"]["steps"]
        assert [s["viewpoint"] for s in steps] == list(inst.planner_path[1:6])
    assert all(q.target == " ".join(i.dialog[-2].text.split()) for q, i in zip(questioner, with_dialog))
    blind = ndh_examples(insts, scenes, QUESTIONER, blind=True)
    marked = [b for b in blind if "room" in b.observation]
    assert [b.target for b in blind] == [q.target for q in questioner] and marked
    assert all(" here: " in b.source for b in marked)
    assert all(b.source == q.source for b, q in zip(blind, questioner) if "room" not in b.observation)


# ----------------------------------------------------------------------------- policy
@pytest.mark.parametrize("role", [GUIDE, QUESTIONER])
def test_policy_plays_an_episode(role, tmp_path, games, guide_ckpt):
    from agents.seq2seq.policy import Seq2SeqPolicy
    from gameplay.env import env
    from gameplay.play import play_episode
    from gameplay.policy import make_lineup, resolve

    ckpt = guide_ckpt
    if role == QUESTIONER:
        ckpt = tmp_path / "q"
        tiny_model(QUESTIONER).save_pretrained(ckpt)
    policy = resolve(role, f"seq2seq:{ckpt},method=sample,top_p=0.8")
    assert isinstance(policy, Seq2SeqPolicy) and policy.role == role and policy.method == "sample"
    lineup = make_lineup("follower", "template", "template", "every:4")
    lineup[role] = policy
    e = env(games=games, mode="general", max_steps=8)
    rec = play_episode(e, lineup, seed=1, game=0)
    said = [u.text for u in rec.transcript if u.speaker == role]
    assert said and all(t and set(t) <= set(string.printable) for t in said)
    again = play_episode(e, lineup, seed=1, game=0)
    assert [u.text for u in again.transcript] == [u.text for u in rec.transcript]


def test_policy_options_are_checked(guide_ckpt):
    from gameplay.policy import resolve

    assert resolve(GUIDE, f"seq2seq:{guide_ckpt},min_tokens=5").min_tokens == 5
    with pytest.raises(ValueError, match="unknown option.*min_tokens"):
        resolve(GUIDE, f"seq2seq:{guide_ckpt},min_tokenz=5")


# ----------------------------------------------------------------------------- training and evaluation
def test_train_cli_resumes(tmp_path, monkeypatch):
    from agents.seq2seq.train import main_questioner

    sets = [f"{k}={v}" for k, v in TINY.items()] + [
        "scripted_games=procedural:1:3",
        "scripted_episodes=6",
        "scripted_val_games=procedural:1:4",
        "scripted_val_episodes=2",
        "batch_size=4",
        "warmup_steps=1",
        "eval_every=2",
        "pretrain_steps=2",
    ]
    out = tmp_path / "run"
    args = Namespace(
        config="agents/configs/questioner-tiny.yaml",
        data=None,
        out=str(out),
        overrides=sets,
        show_config=False,
    )
    assert main_questioner(args) == 0
    assert (out / "best" / "model.safetensors").is_file() and (out / "last" / "trainer_state.pt").is_file()
    assert json.loads((out / "log.jsonl").read_text().splitlines()[-1])["step"] == 2
    # a rerun resumes from last/ (here: already done, so it trains no further step)
    state = torch.load(out / "last" / "trainer_state.pt", weights_only=False)
    assert state["step"] == 2 and state["phase"] == "pretrain"
    lines = (out / "log.jsonl").read_text()
    assert main_questioner(args) == 0
    assert (out / "log.jsonl").read_text() == lines
    with pytest.raises(Exception, match="another config"):
        main_questioner(Namespace(**{**vars(args), "overrides": sets + ["lr=0.5"]}))
    # the run folder is a checkpoint: its best (by validation loss)
    from agents.checkpoints import resolve_checkpoint
    from gameplay.policy import resolve

    assert resolve_checkpoint(out, "seq2seq") == out / "best"
    assert resolve("questioner", f"seq2seq:{out}").role == "questioner"


def test_show_config_lists_documented_fields(capsys):
    from agents.seq2seq.train import main_guide

    assert main_guide(Namespace(show_config=True, config=None, overrides=[], out=None, data=None)) == 0
    text = capsys.readouterr().out
    assert "d_model (int, default 128)" in text and "hidden size of encoder and decoder" in text
    assert "finetune_mix" in text


def test_eval_prints_the_json(guide_ckpt, data_dir, tmp_path, capsys):
    import shutil

    from agents.seq2seq.eval import main_guide
    from scenarios.datasets import read_ndh

    ckpt = tmp_path / "g"
    shutil.copytree(guide_ckpt, ckpt)
    scans = sorted({i.scan for i in read_ndh(data_dir / "ndh" / "val_seen.json")})
    meta = json.loads((ckpt / "seq2seq_config.json").read_text())
    meta["train_info"] = {"seen_scans": scans[2:]}  # two held-out houses keep it fast
    (ckpt / "seq2seq_config.json").write_text(json.dumps(meta))
    args = Namespace(checkpoint=str(ckpt), ndh="ndh/val_seen.json", data=str(data_dir), batch_size=16)
    assert main_guide(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result) >= {"bleu", "mean_length", "baselines"}
    assert set(result["baselines"]) == {"template", "retrieval"}
    for r in (result, result["baselines"]["template"], result["baselines"]["retrieval"]):
        assert r["bleu"] >= 0 and r["mean_length"] > 0
    assert result["houses"] == 2


def test_the_decoder_reads_the_source():
    """A guide-shaped model learns to copy a word from its input: its output depends on the source
    (the trained tiny guides collapsed to one sentence; this separates the model from the training)."""
    import random

    torch.manual_seed(0)
    model = Seq2SeqModel(Seq2SeqConfig(role="guide", step_features=True))
    words = ["left", "right", "straight", "around"]
    model.set_output_vocab(words)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
    rng = random.Random(0)
    sources = lambda ws: [f"scripted [TAR] towel [NAV] where? [SEP] 1: {w} 2.0 m. [SEP]" for w in ws]  # noqa: E731
    for _ in range(80):
        ws = [rng.choice(words) for _ in range(16)]
        loss = model(model.encode_sources(sources(ws), [None] * 16), model.encode_targets(ws)).loss
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    assert model.generate(sources(words), [None] * 4, method="greedy") == words


def test_the_output_layer_is_not_tied_to_the_embeddings():
    """Tied to the input embeddings, the output layer's Adam updates moved every token's embedding in
    one direction and the guide's encoder collapsed on the scripted dialogs (std of its states across
    tokens 0.03 after 30 steps, loss equal with shuffled sources); untied it kept 0.70 and read them."""
    model = Seq2SeqModel(Seq2SeqConfig(role="guide"))
    emb = model.bart.get_input_embeddings().weight
    assert model.bart.lm_head.weight.data_ptr() != emb.data_ptr()
    assert model.bart.get_encoder().embed_tokens.weight.data_ptr() == emb.data_ptr()
