"""Described-route episodes of the DAgger trainer (agents/dagger/routes.py): NDH instances and R2R
instructions of the training houses, followed with a fixed dialog to a goal within 3 m of the route's
end, where the oracle's label is STOP."""

from __future__ import annotations

import pytest
import torch

from agents.dagger.collect import DaggerNavigator
from agents.dagger.houses import house_split
from agents.dagger.routes import near, route_games
from agents.text import load_tokenizer
from agents.visitron.data import dialog_text
from agents.visitron.eval import FixedDialogRunner
from agents.visitron.model import VisitronConfig, build_model
from agents.visitron.policy import VisitronNavigatorPolicy
from gameplay.state import STOP
from scenarios.datasets import read_ndh

TINY = dict(hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, decoder_hidden=32)


def test_ndh_routes_are_the_training_houses_instances_with_the_planner_end_as_goal(data_dir):
    split = house_split(data_dir, "ndh/val_seen.json", 0.33, 0.15, 0)
    routes = route_games("ndh", data_dir, split.train)
    by_idx = {i.inst_idx: i for i in read_ndh(data_dir / "ndh/val_seen.json")}
    assert len(routes.games) == len(routes.dialogs) > 100
    assert {g.scan for g in routes.games} <= set(split.train)
    for g, text in zip(routes.games.games[:40], routes.dialogs):
        inst = by_idx[int(g.game_id.split(":")[1])]
        graph = routes.games.scenes[g.scan].graph
        assert g.start == inst.start_pano and text == dialog_text(inst.dialog)
        assert inst.planner_path[-1] in g.end_panos
        assert all(graph.distance(v, inst.planner_path[-1]) < 3.0 for v in g.end_panos)
        assert set(near(routes.games.scenes[g.scan], inst.planner_path[-1])) == set(g.end_panos)


def test_r2r_routes_give_each_instruction_as_one_answer(data_dir):
    split = house_split(data_dir, "ndh/val_seen.json", 0.33, 0.15, 0)
    routes = route_games("r2r", data_dir, split.train[:3])
    assert routes.games.games and {g.scan for g in routes.games} <= set(split.train[:3])
    assert all(d.startswith("A: ") and d.count("\n") == 1 for d in routes.dialogs)


def test_route_episodes_end_with_the_oracle_stopping_inside_the_goal(data_dir):
    split = house_split(data_dir, "ndh/val_seen.json", 0.33, 0.15, 0)
    routes = route_games("ndh", data_dir, split.train)
    tok = load_tokenizer()
    torch.manual_seed(0)
    model = build_model(VisitronConfig(**TINY, reset_on_dialog=True), tok).eval()
    dagger = DaggerNavigator(VisitronNavigatorPolicy(model=model, tokenizer=tok), beta=1.0)
    runner = FixedDialogRunner(
        routes.games, routes.dialogs, dagger, batch=4, action_space="viewpoint", max_steps=20
    )
    recs = runner.run([(k, k) for k in range(8)])
    trajs = dagger.take()
    assert len(recs) == len(trajs) == 8
    for k, rec in enumerate(recs):
        assert rec.trajectory[-1] in routes.games.games[k].end_panos and rec.metrics["questions"] == 0
    for tr in trajs:  # (in the order the episodes ended)
        assert tr.moves[-1].label == STOP and all(m.label != STOP for m in tr.moves[:-1])
        assert len({s.dialog for s in tr.segments}) == 1
    assert sorted(tr.segments[0].dialog for tr in trajs) == sorted(routes.dialogs[:8])


def test_add_routes_appends_each_source_with_its_share_and_scales_the_rest(data_dir):
    from types import SimpleNamespace

    from agents.dagger.routes import add_routes

    split = house_split(data_dir, "ndh/val_seen.json", 0.33, 0.15, 0)
    split = type(split)(split.train[:4], split.val, split.test)
    cfg = SimpleNamespace(ndh_share=0.1, r2r_share=0.2, ndh="ndh/val_seen.json")
    sets: list = ["procedural", "cvdn"]
    routes, shares = add_routes(cfg, data_dir, split, sets, [0.5, 0.5])
    assert sorted(routes) == [2, 3] and sets[2:] == [routes[2].games, routes[3].games]
    assert routes[2].games.spec == "ndh-routes" and routes[3].games.spec == "r2r-routes"
    assert shares == pytest.approx([0.35, 0.35, 0.1, 0.2])
    none = SimpleNamespace(ndh_share=0.0, r2r_share=0.0, ndh="ndh/val_seen.json")
    assert add_routes(none, data_dir, split, ["x"], [1.0]) == ({}, [1.0])


def test_fixed_dialog_end_is_the_last_turn_in_routes_and_in_ndh_evaluation(data_dir):
    """The navigator's ``fixed_dialog_end``: its words as the navigator's last turn of every fixed
    dialog, in the described-route episodes it trains on and in the NDH evaluation that plays it."""
    from agents.visitron.eval import load_scenes, rollout
    from agents.visitron.features import parse_dialog

    split = house_split(data_dir, "ndh/val_seen.json", 0.33, 0.15, 0)
    routes = route_games("ndh", data_dir, split.train[:4], end="no  more questions")
    assert all(d.endswith("Q: no more questions\n") for d in routes.dialogs)
    assert all(parse_dialog(d)[-1] == ("Q", "no more questions") for d in routes.dialogs)

    class Recorder:  # stops at once, keeping the dialog it read
        action_space = "viewpoint"
        seen: list[str] = []

        def reset(self, seeds, slots=None):
            pass

        def act(self, observations, infos=None, slots=None):
            self.seen += [o["dialog"] for o in observations]
            return [STOP] * len(observations)

    insts = [i for i in read_ndh(data_dir / "ndh/val_seen.json") if i.scan in split.train[:2]][:3]
    scenes = load_scenes(data_dir, [i.scan for i in insts])
    rec = Recorder()
    rollout(rec, insts, scenes, dialog_end="no more questions")
    assert sorted(rec.seen) == sorted(dialog_text(i.dialog) + "Q: no more questions\n" for i in insts)
