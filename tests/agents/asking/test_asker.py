"""The question-asking head: labels done right, training, evaluation, and the learned asking policy."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
import torch

pytest.importorskip("transformers")

from agents.asking.eval import evaluate_main
from agents.asking.head import AskerNavigatorMismatch, LearnedAsker, load_asker, navigator_fingerprint  # noqa: E402
from agents.asking.train import AskerTrainConfig, replay_human, train, visible_dialog
from agents.visitron.data import Simulator  # noqa: E402
from agents.visitron.model import VisitronConfig, VisitronNavigator, build_model  # noqa: E402
from scenarios.datasets import asking_labels  # noqa: E402
from scenarios.scene import DialogTurn, Game  # noqa: E402

TINY = dict(
    hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, decoder_hidden=32, action_embed=16,
    max_text_tokens=96, max_tag_tokens=24,
)  # fmt: skip
MARKERS = ("alpha", "bravo", "charlie", "delta", "echo", "foxtrot")


@pytest.fixture(scope="module")
def tok():
    from agents.text import load_tokenizer

    return load_tokenizer()


def _navigator(path, tok, seed: int = 0):
    torch.manual_seed(seed)
    model = build_model(VisitronConfig(**TINY), tok)
    model.save_pretrained(path, tok)
    return VisitronNavigator.from_pretrained(path)


@pytest.fixture(scope="module")
def nav_dir(tmp_path_factory, tok):
    d = tmp_path_factory.mktemp("nav")
    _navigator(d, tok)
    return d


@pytest.fixture(scope="module")
def detour():
    """A procedural house and a game whose human trajectory is not the shortest path (a detour)."""
    from scenarios.sets import load_game_set

    gs = load_game_set("procedural:1:3")
    scene = next(iter(gs.scenes.values()))
    g = scene.graph
    game = gs.games[0]
    start, goal = g.idx(game.start), g.idx(game.end_panos[0])
    sp = g.shortest_path_idx(start, goal)
    # go to a neighbour off the shortest path and back, then follow the shortest path
    off = next(int(n) for n in g.adj[start] if int(n) not in sp)
    human = [start, off, start] + list(sp[1:])
    ids = tuple(g.ids[i] for i in human)
    asks = (1, 3, len(ids) - 2)  # by human position; hop counts differ after the detour
    dialog = []
    for k, t in enumerate(asks):
        dialog += [
            DialogTurn(t, "navigator", f"{MARKERS[2 * k]} question"),
            DialogTurn(t, "guide", f"{MARKERS[2 * k + 1]} answer"),
        ]
    human_game = Game(
        "detour", game.scan, game.target, ids[0], "", game.end_panos, game.start_heading, ids, tuple(dialog)
    )
    return gs, human_game


def test_visible_dialog_is_the_past_only(detour):
    _, game = detour
    assert visible_dialog(game, 0) == ""
    assert visible_dialog(game, 1) == ""  # the question at node 1 is not yet asked when deciding at 1
    assert "alpha" in visible_dialog(game, 1, after_asking=True)
    assert "alpha" in visible_dialog(game, 2) and "charlie" not in visible_dialog(game, 3)


def test_labels_on_the_human_trajectory_without_later_turns(detour, nav_dir, tok):
    """Would fail with the released VISITRON classifier: it indexes labels by shortest-path hop counts
    and feeds every step the whole dialog."""
    gs, game = detour
    model = VisitronNavigator.from_pretrained(nav_dir)
    sim = Simulator(gs.scenes)
    seen_at, dialog_at_decode = [], []
    walk, encode, decode = sim.walk, model.encode, model.decode_step
    current = {"text": ""}

    def spy_walk(examples, space, decide, **kw):
        def spied(slots, states, obs, infos):
            seen_at.extend(st.viewpoint for st in states)
            return decide(slots, states, obs, infos)

        return walk(examples, space, spied, **kw)

    def spy_encode(batch):
        current["text"] = tok.decode(batch.input_ids[0])
        return encode(batch)

    def spy_decode(*a, **k):
        dialog_at_decode.append(current["text"])
        return decode(*a, **k)

    sim.walk, model.encode, model.decode_step = spy_walk, spy_encode, spy_decode
    steps = replay_human(model, tok, sim, [game])
    path = game.human_path
    assert seen_at == list(path)  # the agent stands where the human was, detour included (STOP at the end)
    assert (
        steps.y.tolist()
        == asking_labels(game)
        == [int(t in (1, 3, len(path) - 2)) for t in range(len(path) - 1)]
    )
    assert steps.x.shape == (len(path) - 1, TINY["decoder_hidden"])
    # the decode whose state is the head's input at node t sees the turns of nodes < t and nothing later
    k = 0
    for t in range(len(path) - 1):
        text = dialog_at_decode[k]
        for turn, marker in zip(game.dialog, [m for m in MARKERS]):
            assert (marker in text) == (turn.nav_idx < t), (t, marker, text)
        k += 2 if t in game.ask_nodes else 1  # after a question, a second decode with the answer (the move)
    assert k == len(dialog_at_decode)


@pytest.fixture(scope="module")
def small_ndh(tmp_path_factory, data_dir):
    """The NDH instances of 4 houses of val_seen (the split: 2 train houses, 1 validation, 1 test)."""
    raw = json.loads((data_dir / "ndh" / "val_seen.json").read_text())
    scans = sorted({r["scan"] for r in raw})[:4]
    p = tmp_path_factory.mktemp("ndh") / "ndh_small.json"
    p.write_text(json.dumps([r for r in raw if r["scan"] in scans]))
    return p


@pytest.fixture(scope="module")
def asker_dir(tmp_path_factory, nav_dir, small_ndh, data_dir):
    out = tmp_path_factory.mktemp("asker")
    cfg = AskerTrainConfig(
        navigator=str(nav_dir), ndh=str(small_ndh), oracle_procedural_houses=2, oracle_ndh_train=False,
        oracle_drivers="oracle", max_steps=12, epochs=150, lr=1e-2, threads=1,
    )  # fmt: skip
    summary = train(cfg, data_dir, out, quiet=True)
    return out, summary


def test_the_asker_run_folder_is_the_checkpoint(asker_dir, nav_dir):
    from agents.asking.policies import LearnedAsk
    from agents.checkpoints import resolve_checkpoint

    out, _ = asker_dir
    assert resolve_checkpoint(out, "asker") == out / "head"
    assert LearnedAsk(f"{out}:0.3").threshold == 0.3


def test_head_training_lowers_the_loss(asker_dir):
    out, summary = asker_dir
    assert summary["steps"]["human"]["steps"] > 20 and summary["steps"]["oracle"]["steps"] > 5
    assert summary["last_train_loss"] < summary["initial_train_loss"] - 0.01
    head, info = load_asker(out)
    assert [m.__class__.__name__ for m in head.net] == ["Linear", "Tanh", "Linear"]
    assert head.net[0].out_features == 256 and head.net[0].in_features == TINY["decoder_hidden"]
    assert info["navigator_fingerprint"] == navigator_fingerprint(
        VisitronNavigator.from_pretrained(info["navigator"])
    )


def test_eval_prints_one_json_object(asker_dir, small_ndh, data_dir, capsys):
    out, _ = asker_dir
    args = argparse.Namespace(checkpoint=f"{out}:0.5", ndh=str(small_ndh), data=str(data_dir), batch_size=8)
    assert evaluate_main(args) == 0
    res = json.loads(capsys.readouterr().out)
    assert {"accuracy", "balanced_accuracy", "asks", "steps"} <= set(res)
    assert 0 <= res["accuracy"] <= 1 and 0 <= res["balanced_accuracy"] <= 1 and res["steps"] > 50


def test_learned_policy_plays_general_game(asker_dir, nav_dir, tok, tmp_path):
    from agents.asking.policies import AskingNavigator, LearnedAsk
    from agents.scripted.guide import TemplateGuide
    from agents.scripted.questioner import TemplateQuestioner
    from agents.visitron.policy import VisitronNavigatorPolicy
    from gameplay.env import raw_env
    from gameplay.play import play_episode

    out, _ = asker_dir
    env = raw_env(games="procedural:2:5", mode="general", max_steps=10)
    questions = []
    for thr in (0.0, 1.0):
        nav = AskingNavigator(VisitronNavigatorPolicy(str(nav_dir)), LearnedAsk(f"{out}:{thr}"))
        lineup = {"navigator": nav, "questioner": TemplateQuestioner(), "guide": TemplateGuide()}
        rec = play_episode(env, lineup, seed=3, game=0)
        questions.append(rec.metrics["questions"])
        assert np.isfinite(rec.metrics["gp"])
    assert questions[0] >= 1 and questions[1] == 0  # threshold 0: asks whenever it may; 1: never
    # another navigator's decoder state is refused, with the navigator to use in the message
    other = tmp_path / "other"
    _navigator(other, tok, seed=1)
    for asker in (LearnedAsker(out), LearnedAsk(str(out))):  # AskingNavigator checks at once
        with pytest.raises(AskerNavigatorMismatch, match=str(nav_dir)):
            AskingNavigator(VisitronNavigatorPolicy(str(other)), asker)
    lineup = {"navigator": nav, "questioner": TemplateQuestioner(), "guide": TemplateGuide()}
    nav.navigator = VisitronNavigatorPolicy(str(other))  # swapped after construction: refused in play
    with pytest.raises(AskerNavigatorMismatch, match="other weights"):
        play_episode(env, lineup, seed=3, game=0)


def test_a_head_with_the_dialog_clock_and_uncertainty_trains_and_plays(
    tmp_path, nav_dir, small_ndh, data_dir
):
    from agents.asking.policies import AskingNavigator, LearnedAsk
    from agents.scripted.guide import TemplateGuide
    from agents.scripted.questioner import TemplateQuestioner
    from agents.visitron.policy import VisitronNavigatorPolicy
    from gameplay.env import raw_env
    from gameplay.play import play_episode

    cfg = AskerTrainConfig(
        navigator=str(nav_dir), ndh=str(small_ndh), oracle_procedural_houses=2, oracle_ndh_train=False,
        oracle_drivers="teacher", rule_regress_k=2, counterfactual_states=4, counterfactual_drivers="never",
        counterfactual_fork_max=6, timing_features=True, uncertainty_features=True, max_steps=12, epochs=5,
        threads=1,
    )  # fmt: skip
    summary = train(cfg, data_dir, tmp_path / "asker", quiet=True)
    assert summary["steps"]["counterfactual"]["steps"] > 0
    head, info = load_asker(tmp_path / "asker")
    assert info["timing_features"] and info["uncertainty_features"]
    assert head.in_dim == TINY["decoder_hidden"] + 3 + 2
    from agents.asking.eval import evaluate

    human = evaluate(tmp_path / "asker", small_ndh, data_dir)  # the human labels, with the same inputs
    seen = summary["steps"]["human"]["steps"] + summary["steps"]["human_val"]["steps"]
    assert human["steps"] > seen and 0.0 <= human["balanced_accuracy"] <= 1.0  # the whole file: test too
    nav = AskingNavigator(VisitronNavigatorPolicy(str(nav_dir)), LearnedAsk(f"{tmp_path / 'asker'}:0.0"))
    lineup = {"navigator": nav, "questioner": TemplateQuestioner(), "guide": TemplateGuide()}
    rec = play_episode(raw_env(games="procedural:2:5", mode="general", max_steps=8), lineup, seed=3, game=0)
    assert rec.metrics["questions"] >= 1


def test_soft_counterfactual_targets_regress_the_value_on_the_labels_side():
    from agents.asking.labels import LabelledSteps
    from agents.asking.train import soft_targets

    value = torch.tensor([-2.0, 0.4, 0.6, 5.0])
    hard = (value > 0.5).float()
    steps = {"counterfactual": LabelledSteps(torch.zeros((4, 3)), hard, ["g"] * 4, value)}
    assert soft_targets(AskerTrainConfig(), steps)["counterfactual"].y is hard  # off by default
    soft = soft_targets(AskerTrainConfig(counterfactual_soft=1.0), steps)["counterfactual"]
    assert torch.allclose(soft.y, torch.sigmoid(value - 0.5)) and torch.equal(soft.y > 0.5, hard > 0.5)
    assert soft.positives == 2 and 0 < float(soft.y.min()) < float(soft.y.max()) < 1
