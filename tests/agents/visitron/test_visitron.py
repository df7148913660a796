"""The VISITRON navigator: input building, training, checkpoints, the policy in the env, evaluation."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os

import numpy as np
import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
torch = pytest.importorskip("torch")
pytest.importorskip("transformers")

from agents.text import load_tokenizer, minilm_path  # noqa: E402
from agents.visitron.data import Simulator, extend_to_goal, procedural_examples, teacher_batch  # noqa: E402
from agents.visitron.features import SEG_ANSWER, SEG_QUESTION, SEG_TAG, SEG_VISUAL, build_text  # noqa: E402
from agents.visitron.model import CheckpointError, VisitronConfig, VisitronNavigator, build_model  # noqa: E402

torch.set_num_threads(1)  # tiny models: one thread is fastest, and robust on a loaded machine
pytestmark = pytest.mark.skipif(minilm_path() is None, reason="the MiniLM tokenizer package is not installed")

TINY = dict(
    hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, decoder_hidden=64, action_embed=16
)


@pytest.fixture(scope="module")
def tok():
    return load_tokenizer()


@pytest.fixture(scope="module")
def proc():
    """Scripted dialogs on two procedural houses and a simulator over them."""
    examples, scenes = procedural_examples(2, 7, "mixed")
    return examples, Simulator(scenes)


def _model(tok, space: str = "viewpoint", seed: int = 0) -> VisitronNavigator:
    torch.manual_seed(seed)
    return build_model(VisitronConfig(action_space=space, **TINY), tok)


def test_text_input_cuts_oldest_turns_and_marks_segments(tok):
    dialog = "".join(f"Q: question number {k} here\nA: answer number {k} there\n" for k in range(30))
    ids, types, segs = build_text(tok, "plant", dialog, ["sofa", "tv"], max_text_tokens=40, max_tag_tokens=8)
    toks = tok.convert_ids_to_tokens(ids)
    assert toks[:3] == ["[CLS]", "[TAR]", "plant"]
    assert "29" in toks and "0" not in toks  # newest turn kept, oldest dropped
    first_sep = toks.index("[SEP]")
    assert first_sep < 40 and toks[-1] == "[SEP]"
    assert [toks[i] for i, s in enumerate(segs) if s == SEG_TAG] == ["sofa", "tv"]
    assert SEG_QUESTION in segs and SEG_ANSWER in segs
    assert types[: first_sep + 1] == [0] * (first_sep + 1) and set(types[first_sep + 1 :]) == {1}
    assert {"[NAV]", "[GUI]"} <= set(toks)


def test_small_training_run_lowers_loss(tok, proc):
    examples, sim = proc
    for space in ("viewpoint", "turn"):
        model = _model(tok, space)
        opt = torch.optim.AdamW(model.parameters(), lr=3e-3)
        batch, targets = teacher_batch(examples[:16], sim, tok, model.config, max_steps=30)
        losses = []
        for _ in range(25):
            out = model(batch, targets)
            opt.zero_grad()
            out["loss"].backward()
            opt.step()
            losses.append(float(out["loss"].detach()))
        assert losses[-1] < 0.7 * losses[0], (space, losses)
        assert out["attended"].shape[:2] == targets.shape  # (B, T, D) per-step attended state


def test_encoder_output_exposes_token_segments(tok, proc):
    examples, sim = proc
    model = _model(tok)
    batch, _ = teacher_batch(examples[:3], sim, tok, model.config, max_steps=5)
    enc = model.encode(batch["encoder"])
    assert enc.hidden.shape[:2] == enc.segments.shape == enc.mask.shape
    assert (enc.segments == SEG_VISUAL).sum(dim=1).tolist() == [36, 36, 36]
    assert enc.cls.shape == (3, model.config.hidden_size)


def test_checkpoint_roundtrip_and_mismatched_config(tok, proc, tmp_path):
    examples, sim = proc
    model = _model(tok).eval()
    path = model.save_pretrained(tmp_path / "ckpt", tok)
    assert (path / "model.safetensors").is_file() and (path / "tokenizer.json").is_file()
    loaded = VisitronNavigator.from_pretrained(path).eval()
    batch, targets = teacher_batch(examples[:4], sim, tok, model.config, max_steps=10)
    with torch.no_grad():
        a, b = model(batch)["logits"], loaded(batch)["logits"]
    assert torch.equal(a, b)
    bigger = dataclasses.replace(model.config, hidden_size=64)
    with pytest.raises(CheckpointError, match="hidden_size"):
        VisitronNavigator.from_pretrained(path, config=bigger)
    cfg = json.loads((path / "config.json").read_text())
    cfg["config"]["decoder_hidden"] = 32
    (path / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(CheckpointError, match="does not match|do not fit"):
        VisitronNavigator.from_pretrained(path)
    with pytest.raises(CheckpointError, match="not a VISITRON checkpoint"):
        VisitronNavigator.from_pretrained(tmp_path)


def test_checkpoint_from_before_a_new_config_field_loads(tok, tmp_path):
    """A checkpoint written before a config field existed (missing from config.json and from the
    safetensors metadata) loads with the field's default."""
    from safetensors import safe_open
    from safetensors.torch import load_file, save_file

    path = _model(tok).save_pretrained(tmp_path / "old", tok)
    info = json.loads((path / "config.json").read_text())
    del info["config"]["use_dialog"]
    (path / "config.json").write_text(json.dumps(info))
    w = path / "model.safetensors"
    with safe_open(str(w), framework="pt") as f:
        meta = dict(f.metadata())
    stored = json.loads(meta["visitron_config"])
    del stored["use_dialog"]
    meta["visitron_config"] = json.dumps(stored)
    save_file(load_file(str(w)), str(w), metadata=meta)
    assert VisitronNavigator.from_pretrained(path).config.use_dialog is True


@pytest.mark.parametrize("space", ["viewpoint", "turn"])
def test_policy_plays_in_env(tok, tmp_path, space):
    from agents.visitron.policy import VisitronNavigatorPolicy
    from gameplay.env import env
    from gameplay.play import play_episode
    from gameplay.policy import make_lineup

    _model(tok, space).save_pretrained(tmp_path / space, tok)
    lineup = make_lineup(f"visitron:{tmp_path / space}", "template", "template")
    assert isinstance(lineup["navigator"], VisitronNavigatorPolicy)
    e = env(games="procedural:1", mode="regular", action_space=space, max_steps=12)
    rec = play_episode(e, lineup, seed=3, game=0)
    assert rec.metrics["steps"] >= 1 and rec.ask_steps[0] == 0  # regular mode: the dialog changed mid-episode
    again = play_episode(e, lineup, seed=3, game=0)
    assert again.trajectory == rec.trajectory

    # action_probs / peek are pure and agree with act
    nav = lineup["navigator"]
    e.reset(seed=5, options={"game": 0})
    nav.reset([5])
    for _ in range(4):
        while e.agent_selection != "navigator":
            e.step(lineup[e.agent_selection].act([e.observe(e.agent_selection)])[0])
        obs = e.observe("navigator")
        p = nav.action_probs([obs])
        assert p.shape == (1, len(obs["action_mask"])) and abs(p.sum() - 1) < 1e-6
        assert p[0, 1 if space == "viewpoint" else 6] == 0.0 and np.all(p[0][obs["action_mask"] == 0] == 0)
        peeked = nav.peek([obs])
        assert nav.peek([obs]) == peeked and nav.act([obs]) == peeked
        e.step(peeked[0])
        if e.unwrapped.game.done:
            break


def test_ensemble_averages_members_and_plays(tok, tmp_path):
    from agents.visitron.policy import VisitronEnsemble, VisitronNavigatorPolicy
    from gameplay.env import env, raw_env
    from gameplay.play import play_episode
    from gameplay.policy import make_lineup

    for seed in (0, 1):
        _model(tok, seed=seed).save_pretrained(tmp_path / f"m{seed}", tok)
    a, b = str(tmp_path / "m0"), str(tmp_path / "m1")
    lineup = make_lineup(f"visitron:{a}+{b}", "template", "template")
    ens = lineup["navigator"]
    assert isinstance(ens, VisitronEnsemble) and len(ens.members) == 2
    e = env(games="procedural:1", mode="regular", max_steps=10)
    rec = play_episode(e, lineup, seed=2, game=0)
    assert play_episode(e, lineup, seed=2, game=0).trajectory == rec.trajectory

    # the ensemble's distribution is the mean of its members' (each at its own decoder state)
    singles = [VisitronNavigatorPolicy(a), VisitronNavigatorPolicy(b)]
    raw = raw_env(games="procedural:1", mode="general", max_steps=10)
    raw.reset(seed=4, options={"game": 0})
    ens.reset([4])
    for m in singles:
        m.reset([4])
    for _ in range(3):
        obs = raw.observe("navigator")
        want = np.mean([m.action_probs([obs]) for m in singles], axis=0)
        np.testing.assert_allclose(ens.action_probs([obs]), want, atol=1e-6)
        act = ens.act([obs])
        for m in singles:  # advance the singles past the ensemble's action
            probs, step, out = m.decide([obs], [0])
            m.advance([0], [obs], step, out, act)
        raw.step(act[0])
        if raw.game.done:
            break

    # an ensemble of one model twice acts exactly as the model
    twice = make_lineup(f"visitron:{a}+{a}", "template", "template")
    one = make_lineup(f"visitron:{a}", "template", "template")
    assert (
        play_episode(e, twice, seed=6, game=0).trajectory == play_episode(e, one, seed=6, game=0).trajectory
    )

    _model(tok, "turn").save_pretrained(tmp_path / "t", tok)
    with pytest.raises(ValueError, match="action_space"):
        VisitronEnsemble(f"{a}+{tmp_path / 't'}")
    with pytest.raises(ValueError, match="at least two"):
        VisitronEnsemble([a])


def test_policy_rejects_the_wrong_action_space(tok, tmp_path):
    from agents.visitron.policy import VisitronNavigatorPolicy
    from gameplay.env import raw_env

    _model(tok, "turn").save_pretrained(tmp_path / "t", tok)
    pol = VisitronNavigatorPolicy(str(tmp_path / "t"))
    e = raw_env(games="procedural:1", action_space="viewpoint")
    e.reset(seed=0)
    with pytest.raises(ValueError, match="action space"):
        pol.act([e.observe("navigator")])


def test_eval_predictions_score_the_same(tok, tmp_path, data_dir, capsys):
    from agents.visitron.eval import main
    from gameplay.score import score_predictions

    raw = json.loads((data_dir / "ndh" / "val_seen.json").read_text())
    scans = sorted({r["scan"] for r in raw})[:2]
    sub = tmp_path / "ndh_small.json"
    chosen = [r for r in raw if r["scan"] in scans][:12]
    sub.write_text(json.dumps(chosen))
    ckpt = _model(tok).save_pretrained(tmp_path / "ckpt", tok)
    for path_type in ("planner_path", "trusted_path"):
        preds = tmp_path / f"pred_{path_type}.json"
        args = argparse.Namespace(
            checkpoint=str(ckpt),
            ndh=str(sub),
            data=str(data_dir),
            path_type=path_type,
            predictions=str(preds),
            batch_size=5,
        )
        assert main(args) == 0
        printed = json.loads(capsys.readouterr().out)
        scored, _ = score_predictions(sub, str(preds), data_dir, path_type)
        assert printed == scored and printed["instances"] == len(chosen)
        assert {"gp", "spl", "sr", "ndtw"} <= set(printed)


def test_rollout_plays_each_instance_with_its_dialog_whatever_the_batch(tok, data_dir):
    from agents.visitron.eval import load_scenes, rollout
    from agents.visitron.policy import VisitronNavigatorPolicy
    from scenarios.datasets import read_ndh

    insts = read_ndh(data_dir / "ndh" / "val_seen.json")[:9]
    scenes = load_scenes(data_dir, [i.scan for i in insts])
    model = _model(tok)
    play = [
        rollout(VisitronNavigatorPolicy(model=model, tokenizer=tok, sample=True), insts, scenes, batch_size=b)
        for b in (1, 4)
    ]
    assert play[0] == play[1]  # each episode is seeded by its instance, not by its slot
    for inst, pred in zip(insts, play[0]):
        assert pred["inst_idx"] == inst.inst_idx and pred["trajectory"][0][0] == inst.start_pano

    class Asks:
        def reset(self, seeds, slots=None):
            pass

        def act(self, observations, infos=None, slots=None):
            return [1] * len(observations)  # ASK

    with pytest.raises(RuntimeError, match="fixed dialog"):
        rollout(Asks(), insts[:2], scenes)


def test_train_command_runs_validates_and_resumes(tmp_path, data_dir):
    from agents.visitron.train import NavigatorTrainConfig, train

    cfg = NavigatorTrainConfig(
        **TINY,
        iters=6,
        batch_size=8,
        val_every=3,
        r2r="",
        procedural_houses=1,
        procedural_weight=0.3,
        ndh_goal="goal",
        threads=0,
        env_drop=0.3,
    )
    out = tmp_path / "run"
    s = train(cfg, data_dir, out, quiet=True)
    assert s["iters"] == 6 and (out / "best" / "model.safetensors").is_file()
    assert (out / "last" / "trainer_state.pt").is_file() and (out / "splits" / "ndh_test.json").is_file()
    test_scans = {r["scan"] for r in json.loads((out / "splits" / "ndh_test.json").read_text())}
    train_scans = {r["scan"] for r in json.loads((out / "splits" / "ndh_train.json").read_text())}
    assert test_scans and not (test_scans & train_scans)
    rows = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [r["iter"] for r in rows] == [3, 6] and "val_gp" in rows[0]
    saved = json.loads((out / "train_config.json").read_text())
    del saved["visited_channel"]  # a run started before that field existed resumes with its default
    (out / "train_config.json").write_text(json.dumps(saved))
    # resumes at 6, switching to student forcing (with the same environmental dropout)
    s2 = train(
        dataclasses.replace(cfg, iters=9, feedback="sample", student_after=6), data_dir, out, quiet=True
    )
    assert s2["iters"] == 9
    rows = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [r["iter"] for r in rows] == [3, 6, 9]
    # the run folder is a checkpoint: its best (by validation GP); best/ and last/ stay addressable
    from agents.visitron.eval import _policy_for
    from gameplay.policy import resolve

    assert resolve("navigator", f"visitron:{out}").checkpoint_dir == out / "best"
    assert resolve("navigator", f"visitron:{out}/last").checkpoint_dir == out / "last"
    assert _policy_for(str(out))[0].checkpoint_dir == out / "best"


def test_extend_to_goal_continues_segments_to_the_goal(proc):
    """A dialog segment that ends short of the goal continues along the shortest path to the closest
    goal viewpoint (so STOP is taught only there); one that ends at the goal is left alone."""
    examples, sim = proc
    short = [e for e in examples if e.path[-1] not in e.end_panos]
    done = [e for e in examples if e.path[-1] in e.end_panos]
    assert short and done
    for ex in short[:20]:
        g = sim.scenes[ex.scan].graph
        ext = extend_to_goal(ex, sim.scenes[ex.scan])
        assert ext.path[: len(ex.path)] == ex.path and ext.path[-1] in ex.end_panos
        assert all(
            g.is_adjacent(a, b) for a, b in zip(ext.path[len(ex.path) - 1 :], ext.path[len(ex.path) :])
        )
        tail = g.path_length(ext.path[len(ex.path) - 1 :])
        assert tail == pytest.approx(g.closest(ex.path[-1], ex.end_panos)[1])
    assert extend_to_goal(done[0], sim.scenes[done[0].scan]) == done[0]


def test_eval_checkpoint_spec_takes_an_ensemble(tok, tmp_path):
    from agents.visitron.eval import _policy_for
    from agents.visitron.policy import VisitronEnsemble

    _model(tok).save_pretrained(tmp_path / "a", tok)
    _model(tok, seed=1).save_pretrained(tmp_path / "b", tok)
    pol, space, max_steps, feats = _policy_for(f"{tmp_path / 'a'}+{tmp_path / 'b'}")
    assert isinstance(pol, VisitronEnsemble) and space == "viewpoint" and feats is None
    with pytest.raises(ValueError, match="not checkpoint directories: .*missing"):
        _policy_for(f"{tmp_path / 'a'}+{tmp_path / 'missing'}")


def test_cvdn_dialog_examples_are_scripted_games_in_real_houses(data_dir):
    from agents.visitron.data import cvdn_dialog_examples, cvdn_games
    from agents.visitron.eval import load_scenes
    from scenarios.scene import load_cvdn_tables

    scans = sorted(load_cvdn_tables(data_dir)[2])[:3]
    scenes = load_scenes(data_dir, scans)
    games = cvdn_games(data_dir, scenes, exclude={scans[2]})
    assert games and {g.scan for g in games} == set(scans[:2])
    examples = cvdn_dialog_examples(data_dir, scenes, {scans[2]}, seed=1, mode="mixed")
    assert len(examples) > len(games)  # several exchanges per game
    starts = {(g.scan, g.start) for g in games}
    assert sum((e.scan, e.path[0]) in starts for e in examples) >= len(games) * 0.9
    for e in examples:
        g = scenes[e.scan].graph
        assert e.source == "cvdn-dialog" and e.scan != scans[2]
        assert e.dialog.startswith("Q: ") and "\nA: " in e.dialog
        assert all(g.is_adjacent(a, b) for a, b in zip(e.path, e.path[1:]))
    again = cvdn_dialog_examples(data_dir, scenes, {scans[2]}, seed=1, mode="mixed")
    assert again == examples  # seeded


def test_target_only_ablation_ignores_the_dialog(tok, tmp_path):
    """``use_dialog=False`` (CVDN's target-only input) blanks the dialog in training and in play."""
    from agents.visitron.data import encoder_inputs
    from agents.visitron.policy import VisitronNavigatorPolicy
    from gameplay.env import raw_env

    e = raw_env(games="procedural:1", mode="general", max_steps=10)
    e.reset(seed=1, options={"game": 0})
    obs = dict(e.observe("navigator"))
    talk = {**obs, "dialog": "Q: where now?\nA: turn left and go up the stairs to the bedroom"}
    for use_dialog in (True, False):
        torch.manual_seed(0)
        cfg = VisitronConfig(use_dialog=use_dialog, **TINY)
        a = encoder_inputs(tok, cfg, obs["target"], talk["dialog"], "", obs)[0][0]
        b = encoder_inputs(tok, cfg, obs["target"], "", "", obs)[0][0]
        assert (a == b) is (not use_dialog)
        d = tmp_path / str(use_dialog)
        build_model(cfg, tok).save_pretrained(d, tok)
        pol = VisitronNavigatorPolicy(str(d))
        pol.reset([1])
        p_talk, p_quiet = pol.action_probs([talk]), pol.action_probs([obs])
        assert np.allclose(p_talk, p_quiet) is (not use_dialog)


def test_visit_memory_flags_the_places_the_episode_has_been(proc):
    """Dead-reckoned from the observations alone, the visited flags equal the graph's truth along a
    random walk with backtracking, and teacher batches carry them as the candidates' last column."""
    from agents.visitron.features import VisitMemory, featurize_steps

    examples, sim = proc
    rng = np.random.default_rng(3)
    mem, been, checked, last = VisitMemory(), set(), [], {}

    def decide(slots, states, obs, infos):  # a random walk with backtracking, one game
        st, o = states[0], obs[0]
        been.add(st.pos)
        cands = st.candidates()
        truth = [float(int(c) in been) for c in cands]
        assert mem.flags(o)[: len(cands)].tolist() == truth
        checked.append(sum(truth))
        a = 2 + int(rng.integers(len(cands)))
        mem.moved(o, a)
        last.update(obs=o, st=st)
        return [a]

    sim.walk(examples[:1], "viewpoint", decide, max_steps=25)
    st = last["st"]
    been.add(st.pos)
    assert len(checked) == 25 and len(mem.places) == len(been)
    assert sum(checked[1:]) > 0  # the walk came back somewhere

    obs = last["obs"]
    plain = featurize_steps([obs], "viewpoint")
    marked = featurize_steps([obs], "viewpoint", visited=[mem.flags(obs)])
    assert marked.cand.shape[-1] == plain.cand.shape[-1] + 1
    assert np.array_equal(marked.cand[0, :, :-1], plain.cand[0])
    cfg = VisitronConfig(visited_channel=True, **TINY)
    assert cfg.cand_dim == VisitronConfig(**TINY).cand_dim + 1
    with pytest.raises(Exception, match="visited_channel"):
        VisitronConfig(visited_channel=True, action_space="turn")


def test_visited_channel_trains_and_plays(tok, proc, tmp_path):
    """A model with the visited flag: teacher batches flag the node just left (never the next one),
    the policy plays it in the env, and the flag changes its choice when a candidate is marked."""
    from gameplay.env import env, raw_env
    from gameplay.play import play_episode
    from gameplay.policy import make_lineup

    examples, sim = proc
    torch.manual_seed(0)
    model = build_model(VisitronConfig(visited_channel=True, **TINY), tok)
    batch, targets = teacher_batch(examples[:8], sim, tok, model.config, max_steps=30)
    cand = batch["steps"].cand  # (B, T, K, C)
    seen = cand[..., -1]
    assert float(seen[:, 0].sum()) == 0.0  # nothing visited at the first step
    assert float(seen[:, 1:].sum()) > 0  # the node just left is flagged afterwards
    k = (targets - 2).clamp(min=0)
    chosen = torch.gather(seen, 2, k[..., None])[..., 0]
    assert float(chosen[targets >= 2].sum()) == 0.0  # shortest paths never go back
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3)
    first = float(model(batch, targets)["loss"].detach())
    for _ in range(15):
        loss = model(batch, targets)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert float(loss.detach()) < first

    model.save_pretrained(tmp_path / "ck", tok)
    lineup = make_lineup(f"visitron:{tmp_path / 'ck'}", "template", "template")
    pol = lineup["navigator"]
    rec = play_episode(env(games="procedural:1", mode="regular", max_steps=12), lineup, seed=3, game=0)
    assert rec.metrics["steps"] >= 1
    assert len(pol._slot(0).memory.places) > 1  # the memory followed the moves
    pol.reset([5])
    e = raw_env(games="procedural:1", mode="general", max_steps=8)
    e.reset(seed=5, options={"game": 0})
    obs = dict(e.observe("navigator"))
    before = pol.action_probs([obs])
    pol._slot(0).memory.places.append(pol._slot(0).memory._offsets(obs)[0].copy())
    after = pol.action_probs([obs])
    assert not np.allclose(before, after)


def test_env_drop_removes_the_same_objects_from_features_and_tags(tok, proc):
    """Environmental dropout: an episode's dropped objects vanish from every view's features and from
    the tags text at every step, the target is never dropped, and p = 0 changes nothing."""
    from agents.visitron.data import EnvDrop
    from scenarios.features import OBJECT_VOCAB

    rng = np.random.default_rng(0)
    d = EnvDrop.draw(rng, len(OBJECT_VOCAB) + 3, 0.5, keep="plant")
    assert d.names and "plant" not in d.names and d.scale[-3:].tolist() == [1, 1, 1]
    assert {OBJECT_VOCAB[k] for k in np.flatnonzero(d.scale == 0)} == set(d.names)
    gone = sorted(d.names)[:2]
    text = f"ahead: {gone[0]}, plant; left: {gone[1]}; behind: sofa"
    kept = d.tags(text)
    assert gone[0] not in kept and gone[1] not in kept and "plant" in kept
    assert EnvDrop.draw(rng, 84, 0.0).tags(text) == text and EnvDrop.none().observe({"a": 1}) == {"a": 1}
    dense = EnvDrop.draw(np.random.default_rng(1), 16, 0.25)
    assert np.allclose(dense.scale * (dense.scale - 1 / 0.75), 0) and (dense.scale == 0).any()
    with pytest.raises(Exception, match="env_drop"):
        EnvDrop.draw(rng, 84, 1.0)

    examples, sim = proc
    cfg = VisitronConfig(**TINY)
    plain, t0 = teacher_batch(examples[:6], sim, tok, cfg, max_steps=30)
    drop, t1 = teacher_batch(examples[:6], sim, tok, cfg, 30, env_drop=0.5, rng=np.random.default_rng(2))
    assert torch.equal(t0, t1)  # the same paths and actions
    a, b = plain["steps"].pano.numpy(), drop["steps"].pano.numpy()
    assert not np.array_equal(a, b)
    steps = t0 != -100
    for i in range(len(a)):
        x, y = a[i][steps[i]], b[i][steps[i]]  # (T, 36, C)
        same = np.all(x == y, axis=(0, 1))
        zeroed = np.all(y == 0, axis=(0, 1))
        assert np.all(same | zeroed)  # each channel kept or gone for the whole episode
    assert not torch.equal(plain["encoder"].input_ids, drop["encoder"].input_ids)  # tags text as well


def test_train_command_starts_from_another_navigator(tmp_path, data_dir, tok):
    """``init_navigator``: NDH fine-tuning of a navigator trained elsewhere (e.g. in game-play) keeps its
    weights and architecture (here a non-default decoder size) as the starting point."""
    from safetensors.torch import load_file

    from agents.visitron.train import NavigatorTrainConfig, train

    start = tmp_path / "start"
    build_model(VisitronConfig(**{**TINY, "decoder_hidden": 24}), tok).save_pretrained(start / "best", tok)
    cfg = NavigatorTrainConfig(
        **TINY, iters=2, batch_size=4, val_every=2, r2r="", procedural_houses=0, init_navigator=str(start)
    )
    train(cfg, data_dir, tmp_path / "run", quiet=True)
    tuned = VisitronNavigator.from_pretrained(tmp_path / "run" / "last")
    assert tuned.config.decoder_hidden == 24
    before = load_file(str(start / "best" / "model.safetensors"))
    after = load_file(str(tmp_path / "run" / "last" / "model.safetensors"))
    assert before.keys() == after.keys() and any(not torch.equal(before[k], after[k]) for k in before)


def test_a_damaged_checkpoint_is_a_one_line_error(tok, tmp_path):
    """A truncated model.safetensors, and a config.json asking for sizes its weights do not have (which
    would build a huge model first), are CheckpointErrors naming the file, before any model is built."""
    ckpt = _model(tok).save_pretrained(tmp_path / "ok", tok)
    weights = (ckpt / "model.safetensors").read_bytes()
    (ckpt / "model.safetensors").write_bytes(weights[: len(weights) // 2])
    with pytest.raises(CheckpointError, match="model.safetensors: not a readable safetensors file"):
        VisitronNavigator.from_pretrained(ckpt)
    (ckpt / "model.safetensors").write_bytes(weights)
    info = json.loads((ckpt / "config.json").read_text())
    info["config"]["hidden_size"] = 10**6
    (ckpt / "config.json").write_text(json.dumps(info))
    with pytest.raises(CheckpointError, match="the weights do not fit config.json"):
        VisitronNavigator.from_pretrained(ckpt)
