"""The guide's R2R speaker data, the listener that reranks its answers, and the retrieval guide."""

from __future__ import annotations

import json
import math
import os

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

from agents.seq2seq.data import instruction_prefix, step_features  # noqa: E402
from agents.seq2seq.listener import follower_score, path_moves  # noqa: E402
from scenarios.errors import ScenarioError  # noqa: E402

#: The sizes of the tiny models these tests build (as tests/agents/seq2seq/test_seq2seq.py).
TINY = dict(d_model=32, encoder_layers=1, decoder_layers=1, attention_heads=2, ffn_dim=64)


def _path(turns_deg, goal_at=None, here_in_goal=False):
    steps = [
        {"rel_heading": math.radians(d), "in_goal": goal_at is not None and k >= goal_at, "distance": 2.0}
        for k, d in enumerate(turns_deg)
    ]
    return {"here": {"in_goal": here_in_goal, "room": "room 1", "distance_to_goal": 5.0}, "steps": steps}


# ----------------------------------------------------------------------------- R2R instructions
def test_instruction_prefix_keeps_whole_sentences_covering_the_share():
    text = "Walk past the sofa. Turn left at the door. Stop by the bed."
    assert instruction_prefix(text, 1.0) == text
    assert instruction_prefix(text, 0.5) == "Walk past the sofa. Turn left at the door."
    assert instruction_prefix(text, 0.1) == "Walk past the sofa."
    assert instruction_prefix("one sentence only", 0.2) == "one sentence only"


def test_r2r_examples_are_the_guides_own_input(data_dir):
    from agents.seq2seq.data import GUIDE, lookahead_from_path, r2r_examples
    from scenarios.datasets import read_r2r
    from scenarios.scene import load_matterport_scene

    paths = read_r2r(data_dir / "r2r" / "R2R_val_seen.json")[:6]
    scenes = {s: load_matterport_scene(data_dir, s, with_games=False) for s in {p.scan for p in paths}}
    ex = r2r_examples(paths, scenes, lookahead=5)
    assert len(ex) == sum(len(p.instructions) for p in paths)
    first, p = ex[0], paths[0]
    assert first.role == GUIDE and first.origin == "r2r" and first.source.startswith("human [TAR] ")
    steps = first.observation["path"]["steps"]
    assert [s["viewpoint"] for s in steps] == list(p.path[1:6])
    scene = scenes[p.scan]
    region = scene.region(p.path[-1])
    ends = scene.region_viewpoints[region] if region is not None else (p.path[-1],)
    assert first.observation["path"] == lookahead_from_path(scene, p.path, p.heading, ends, 5)
    assert steps[-1]["in_goal"] or len(p.path) > 6
    assert len(first.features) == 5
    share = 5 / (len(p.path) - 1)
    assert first.target == instruction_prefix(p.instructions[0], share)
    # r2r_style: r2r keeps them under a style word of their own, which a guide policy can ask for
    own = r2r_examples(paths[:1], scenes, lookahead=5, style="r2r")
    assert own[0].source.startswith("r2r [TAR] ") and own[0].target == first.target


def test_r2r_style_is_checked(tmp_path, data_dir):
    from agents.seq2seq.train import TrainConfig, _r2r_parts

    cfg = TrainConfig(role="guide", r2r=["r2r/R2R_val_seen.json"], r2r_style="speaker")
    with pytest.raises(ScenarioError, match="r2r_style: 'speaker' is not one of human, r2r"):
        _r2r_parts(cfg, data_dir, {"test": [], "val": []}, {})


# ----------------------------------------------------------------------------- the listener
def test_follower_score_counts_the_steps_the_follower_takes():
    path = _path([-90, 0, 90], goal_at=2)
    assert path_moves(path) == ([math.radians(-90), 0.0, math.radians(90)], True)
    assert follower_score(path, "Turn left, then go straight, then turn right. Stop there.") == 4.0
    assert follower_score(path, "Turn left, then go straight, then turn right.") == 3.0  # no stop
    assert follower_score(path, "Turn right and go straight.") == 0.0  # wrong first turn
    assert follower_score(path, "Bear slightly left, go straight.") == 1.5  # near: half credit
    assert follower_score(path, "Go through the door.") == 0.0
    # past the goal: every extra word walks the listener out
    extra = "Turn left, go straight, turn right, turn left. Stop."
    assert follower_score(path, extra) == 3.5
    # not reaching the goal: a stop would end the game short of it
    open_path = _path([0, 0])
    assert follower_score(open_path, "Go straight, then go straight.") == 2.0
    assert follower_score(open_path, "Go straight, then go straight, and stop.") == 1.0
    # in the goal already: only "stop" helps
    inside = _path([], here_in_goal=True)
    assert follower_score(inside, "You're in the goal room, stop here.") == 1.0
    assert follower_score(inside, "Turn left.") == -0.5


def test_the_template_guide_is_followed_best():
    import numpy as np

    from agents.scripted.guide import TemplateGuide

    rng = np.random.default_rng(0)
    path = _path([-90, 0, 45, 180], goal_at=3)
    for r in ("room 2", "kitchen"):
        for s in path["steps"]:
            s["room"], s["objects"] = r, []
    answer = TemplateGuide().answer({"target": "bed", "path": json.dumps(path)}, rng)
    assert follower_score(path, answer) == 5.0


# ----------------------------------------------------------------------------- reranking and retrieval
torch = pytest.importorskip("torch")
pytest.importorskip("transformers")


@pytest.fixture(scope="module")
def guide_dir(tmp_path_factory):
    from agents.seq2seq.data import save_examples, scripted_examples
    from agents.seq2seq.model import Seq2SeqConfig, Seq2SeqModel
    from agents.text import minilm_path
    from scenarios.sets import load_game_set

    if minilm_path() is None:
        pytest.skip("the MiniLM tokenizer package is not installed")
    guide_ex, _ = scripted_examples(load_game_set("procedural:2:5"), 6, seed=0)
    torch.manual_seed(0)
    cfg = Seq2SeqConfig(role="guide", **TINY, max_source_len=96, max_target_len=16)
    m = Seq2SeqModel(cfg)
    m.set_output_vocab([e.target for e in guide_ex])
    out = tmp_path_factory.mktemp("guide") / "g"
    m.save_pretrained(out, extra={"train_info": {"seen_scans": []}})
    save_examples(out / "train_pairs.jsonl", guide_ex)
    return out, guide_ex


def test_reranking_says_the_candidate_the_listener_follows_best(guide_dir):
    from gameplay.policy import resolve

    ckpt, examples = guide_dir
    obs = [dict(e.observation, path=json.dumps(e.observation["path"])) for e in examples[:6]]
    plain = resolve("guide", f"seq2seq:{ckpt}")
    ranked = resolve("guide", f"seq2seq:{ckpt},rerank=4")
    for p in (plain, ranked):
        p.reset(list(range(len(obs))))
    base, best = plain.act(obs), ranked.act(obs)
    scores = [
        (follower_score(o["path"], a), follower_score(o["path"], b)) for o, a, b in zip(obs, base, best)
    ]
    assert all(b >= a for a, b in scores)
    ranked.reset(list(range(len(obs))))
    assert ranked.act(obs) == best  # seeded: the same candidates again
    # one game's answer does not depend on the others in the batch
    ranked.reset(list(range(len(obs))))
    assert ranked.act(obs[2:3], slots=[2]) == best[2:3]


def test_generation_runs_in_the_output_vocabulary_and_repeats_without_reencoding(guide_dir):
    from agents.seq2seq.decoding import _in_sub_vocabulary
    from agents.seq2seq.model import Seq2SeqModel

    ckpt, examples = guide_dir
    m = Seq2SeqModel.from_pretrained(ckpt).eval()
    sub = m.output_ids[:7]
    h = torch.randn(3, 5, m.config.d_model)
    full = m.bart.lm_head(h) + m.bart.final_logits_bias  # (3, 5, V)
    head, embed = m.bart.lm_head, m.bart.model.decoder.embed_tokens
    with _in_sub_vocabulary(m.bart, sub):
        small = m.bart.lm_head(h) + m.bart.final_logits_bias  # (3, 5, 7)
        emb = m.bart.model.decoder.embed_tokens(torch.arange(7))
    assert torch.allclose(small, full[..., sub], atol=1e-5)
    assert torch.equal(emb, embed(sub))
    assert m.bart.lm_head is head and m.bart.model.decoder.embed_tokens is embed  # put back
    # greedy answers are the argmax over the output vocabulary, whatever the batch
    sources = [e.source for e in examples[:3]]
    feats = [e.features for e in examples[:3]]
    assert m.generate(sources, feats) == [m.generate([s], [f])[0] for s, f in zip(sources, feats)]
    seeds = [11, 12, 13, 21, 22, 23, 31, 32, 33]
    once = m.generate(sources, feats, method="sample", seed=seeds, repeat=3)
    rows = [i for i in range(3) for _ in range(3)]
    dup = m.generate([sources[i] for i in rows], [feats[i] for i in rows], method="sample", seed=seeds)
    assert once == dup and len(once) == 9
    texts, ids = m.generate(sources, feats, return_ids=True)
    assert all(bool(m.output_mask[row].all()) for row in ids)  # real token ids, all of the output vocabulary


def test_rerank_options_are_checked(guide_dir):
    from gameplay.policy import resolve

    ckpt, _ = guide_dir
    for bad, msg in (("rerank=-1", ">= 0"), ("rerank=x", "whole number"), ("listener=oracle", "listener")):
        with pytest.raises(ValueError, match=msg):
            resolve("guide", f"seq2seq:{ckpt},{bad}")


def test_retrieval_guide_says_the_nearest_human_answer(guide_dir):
    from gameplay.policy import resolve

    ckpt, examples = guide_dir
    guide = resolve("guide", f"retrieval:{ckpt}")
    guide.reset([0, 1])
    obs = [dict(e.observation) for e in examples[:2]]
    assert guide.act(obs) == [e.target for e in examples[:2]]  # its own inputs: its own answers


def test_guide_listener_trainer_runs_resumes_and_loads(tmp_path):
    from argparse import Namespace

    from agents.seq2seq.listener_train import main as listener_main
    from agents.seq2seq.train import main_guide
    from agents.text import minilm_path
    from gameplay.policy import resolve

    if minilm_path() is None:
        pytest.skip("the MiniLM tokenizer package is not installed")
    sizes = dict(TINY, max_source_len=96, max_target_len=12)
    sets = [f"{k}={v}" for k, v in sizes.items()] + [
        "scripted_games=procedural:1:3",
        "scripted_episodes=6",
        "scripted_val_games=procedural:1:4",
        "scripted_val_episodes=2",
        "batch_size=4",
        "eval_every=2",
        "pretrain_steps=2",
        "threads=1",
    ]
    run = tmp_path / "guide"
    args = Namespace(
        config="agents/configs/guide-tiny.yaml",
        data=None,
        out=str(run),
        overrides=sets + ["r2r=[]"],
        show_config=False,
    )
    assert main_guide(args) == 0
    out = tmp_path / "tuned"
    largs = Namespace(
        config="agents/configs/guide-listener-tiny.yaml",
        data=None,
        out=str(out),
        guide=str(run),
        overrides=["style=scripted", "steps=2", "eval_every=1", "batch_size=2", "samples=2", "val_inputs=4"],
        show_config=False,
    )
    assert listener_main(largs) == 0
    assert json.loads((out / "summary.json").read_text())["steps"] == 2
    log = (out / "log.jsonl").read_text().splitlines()
    assert [json.loads(x)["step"] for x in log] == [1, 2]
    assert listener_main(largs) == 0 and (out / "log.jsonl").read_text().splitlines() == log  # resumed: done
    policy = resolve("guide", f"seq2seq:{out}")  # the run folder is the checkpoint
    assert policy.role == "guide"
    assert (out / "best" / "train_pairs.jsonl").is_file() or not (
        run / "best" / "train_pairs.jsonl"
    ).is_file()
    with pytest.raises(ScenarioError, match="another config"):
        listener_main(Namespace(**{**vars(largs), "overrides": largs.overrides + ["kl_coef=1.0"]}))
    with pytest.raises(ScenarioError, match="no 'human'-style"):
        listener_main(Namespace(**{**vars(largs), "out": str(tmp_path / "t2"), "overrides": ["steps=1"]}))


# ----------------------------------------------------------------------------- the model reads its input
def test_encoder_states_cannot_collapse_to_a_constant():
    """The states the decoder attends to are centred over the source and normalised per position, so
    a constant encoder (the collapse of the earlier tiny guides) gives no shortcut to the decoder."""
    from agents.seq2seq.model import Seq2SeqConfig, Seq2SeqModel
    from agents.text import minilm_path

    if minilm_path() is None:
        pytest.skip("the MiniLM tokenizer package is not installed")
    torch.manual_seed(0)
    m = Seq2SeqModel(Seq2SeqConfig(role="guide", **TINY))
    with torch.no_grad():
        for p in m.bart.get_encoder().layers[-1].fc2.parameters():
            p.zero_()
        m.bart.get_encoder().layers[-1].final_layer_norm.weight.zero_()  # force a constant raw output
    b = m.encode_sources(["human [TAR] bed [NAV] where? [SEP] 1: left", "go"], None)
    out, mask = m.encode(b)
    h = out.last_hidden_state  # (B, S, D)
    valid = mask.bool()
    assert torch.allclose(h[valid], torch.zeros_like(h[valid]), atol=1e-4)  # constant in -> zeros out
    with torch.no_grad():
        torch.manual_seed(1)
        m2 = Seq2SeqModel(m.config)
        h2 = m2.encode(b)[0].last_hidden_state
    assert torch.allclose(h2[valid].pow(2).mean(-1), torch.ones(int(valid.sum())), atol=1e-3)


def test_step_context_conditions_the_decoder_on_the_route():
    from agents.seq2seq.model import Seq2SeqConfig, Seq2SeqModel
    from agents.text import minilm_path

    if minilm_path() is None:
        pytest.skip("the MiniLM tokenizer package is not installed")
    torch.manual_seed(0)
    cfg = Seq2SeqConfig(role="guide", **TINY, dropout=0.0)
    m = Seq2SeqModel(cfg)
    assert (
        m.context_proj is not None and float(m.context_proj.weight.detach().abs().sum()) == 0.0
    )  # starts neutral
    with torch.no_grad():
        m.context_proj.weight.normal_()
    m.eval()
    feats_a = [[[0.0, 1.0, 0, 0, 0.4, 0, 1]] * 5]
    feats_b = [[[1.0, 0.0, 0, 0, 0.4, 0, 1]] * 5]
    src = ["human [TAR] bed [NAV] where? [SEP]"]
    tgt = m.encode_targets(["turn left"])
    with torch.no_grad():
        la = m(m.encode_sources(src, feats_a), tgt).logits
        lb = m(m.encode_sources(src, feats_b), tgt).logits
    assert not torch.allclose(la, lb)
    assert m.bart.model.decoder.layernorm_embedding.context is None  # only set around a decoder call
    # generate (greedy and beam) runs with the context too, and without a step_context it is off
    assert m.generate(src, feats_a, max_new_tokens=3) and m.generate(
        src, feats_a, method="beam", max_new_tokens=3
    )
    plain = Seq2SeqModel(Seq2SeqConfig(role="guide", **TINY, step_context=False))
    assert plain.context_proj is None


def test_generate_returns_the_ids_it_sampled(guide_dir):
    from agents.finetune.partners import Said, utterance_logps
    from agents.seq2seq.model import Seq2SeqModel

    ckpt, examples = guide_dir
    m = Seq2SeqModel.from_pretrained(ckpt)
    ex = examples[:4]
    srcs, feats = [e.source for e in ex], [e.features for e in ex]
    texts, ids = m.generate(srcs, feats, method="sample", top_p=1.0, seed=[5, 6, 7, 8], return_ids=True)
    assert texts == m.generate(srcs, feats, method="sample", top_p=1.0, seed=[5, 6, 7, 8])
    tok = m.tokenizer
    for t, row in zip(texts, ids):
        assert " ".join(tok.decode(row.tolist(), skip_special_tokens=True).split()) == t
    lp = utterance_logps(m, [Said(s, f, r, 0.0) for s, f, r in zip(srcs, feats, ids)])
    assert lp.shape == (4,) and bool((lp < 0).all())


def test_reranking_pools_styles_and_weighs_the_speaker(guide_dir):
    from gameplay.policy import resolve

    ckpt, examples = guide_dir
    obs = [dict(e.observation, path=json.dumps(e.observation["path"])) for e in examples[:6]]
    ranked = resolve("guide", f"seq2seq:{ckpt},rerank=3")
    pooled = resolve("guide", f"seq2seq:{ckpt},rerank=3,pool=human+scripted")
    speaker = resolve("guide", f"seq2seq:{ckpt},rerank=3,pool=human+scripted,prior=100")
    standard = resolve("guide", f"seq2seq:{ckpt},rerank=3,pool=human+scripted,prior=1,prior_norm=z")
    for p in (ranked, pooled, speaker, standard):
        p.reset(list(range(len(obs))))
    a, b, c, z = ranked.act(obs), pooled.act(obs), speaker.act(obs), standard.act(obs)
    # the pooled candidates hold the single-style ones: the listener never does worse
    assert all(follower_score(o["path"], y) >= follower_score(o["path"], x) for o, x, y in zip(obs, a, b))
    # with a heavy prior the answer is the likeliest candidate under the guide's style
    m = pooled.model
    src = pooled._sources(obs, "human")
    feats = [step_features(o["path"], m.config.lookahead) for o in obs]
    assert (m.mean_logprobs(src, feats, c) >= m.mean_logprobs(src, feats, b) - 1e-6).all()
    # any weight of either kind trades listener score for likelihood, never the other way
    assert (m.mean_logprobs(src, feats, z) >= m.mean_logprobs(src, feats, b) - 1e-6).all()
    for bad, msg in (
        ("pool=human+x", "pool"),
        ("prior=-1", ">= 0"),
        ("prior=1", "rerank"),
        ("rerank=2,prior_norm=q", "prior_norm"),
    ):
        with pytest.raises(ValueError, match=msg):
            resolve("guide", f"seq2seq:{ckpt},{bad}")


def test_mean_logprobs_rank_the_models_own_answer_first(guide_dir):
    from agents.seq2seq.model import Seq2SeqModel

    ckpt, examples = guide_dir
    m = Seq2SeqModel.from_pretrained(ckpt)
    src, feats = [e.source for e in examples[:4]], [e.features for e in examples[:4]]
    greedy = m.generate(src, feats)  # each token the likeliest after its prefix
    backwards = [" ".join(g.split()[::-1]) for g in greedy]
    own, other = m.mean_logprobs(src, feats, greedy), m.mean_logprobs(src, feats, backwards)
    assert own.shape == (4,) and (own <= 0).all()
    assert (own > other).all()


def test_mean_logprobs_of_shared_sources_match_one_source_per_text(guide_dir):
    """``rows``: the candidates of an answer share its source, encoded once; the same figures as
    one copy of the source per text."""
    from agents.seq2seq.model import Seq2SeqModel

    ckpt, examples = guide_dir
    m = Seq2SeqModel.from_pretrained(ckpt)
    src, feats = [e.source for e in examples[:3]], [e.features for e in examples[:3]]
    texts = ["go straight", "turn left into the kitchen", "stop", "go up the stairs", "", "left"]
    rows = [0, 0, 1, 2, 2, 2]
    shared = m.mean_logprobs(src, feats, texts, rows=rows, batch=4)
    copied = m.mean_logprobs([src[r] for r in rows], [feats[r] for r in rows], texts)
    assert shared.shape == (6,) and torch.allclose(shared, copied, atol=1e-5)
