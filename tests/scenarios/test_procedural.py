"""Procedural houses: determinism, connectivity, game constraints, statistics, view tags."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import pytest

from scenarios.errors import ScenarioError
from scenarios.features import OBJECT_VOCAB
from scenarios.graph import load_connectivity
from scenarios.procedural import ROOM_OBJECTS, ROOM_TYPES, generate_house, house_statistics
from scenarios.scene import N_VIEWS, view_index


@pytest.fixture(scope="module")
def houses():
    return [generate_house(s) for s in range(24)]


def _fingerprint(sc):
    return (
        sc.graph.ids,
        sc.graph.positions.tobytes(),
        sc.graph.edges.tobytes(),
        sc.region_of,
        sc.region_label,
        sc.region_objects,
        sc.view_tags,
        sc.games,
        repr(sc.layout),
    )


def test_same_seed_same_house_different_seed_different():
    a, b, c = generate_house(11), generate_house(11), generate_house(12)
    assert _fingerprint(a) == _fingerprint(b)
    assert a.graph.positions.shape != c.graph.positions.shape or not np.allclose(
        a.graph.positions, c.graph.positions
    )
    assert [g.start for g in a.games] != [g.start for g in c.games]


def test_names_kind_and_ids(houses):
    for seed, sc in enumerate(houses):
        assert sc.name == f"proc-{seed}" and sc.kind == "procedural"
        assert [g.game_id for g in sc.games] == [f"proc:{seed}:{k}" for k in range(len(sc.games))]
        assert all(g.scan == sc.name for g in sc.games)


def test_connected_and_every_viewpoint_in_a_room(houses):
    for sc in houses:
        g = sc.graph
        assert np.isfinite(g.dist).all()
        assert set(sc.region_of) == set(g.ids)
        assert set(sc.region_of.values()) == set(sc.region_label) == set(sc.region_objects)
        assert set(sc.region_label.values()) <= set(ROOM_TYPES)
        assert 5 <= len(sc.region_label) <= 14
        assert "hallway" in sc.region_label.values()


def test_n_rooms_floors_and_stairs():
    sc = generate_house(3, n_rooms=12, n_floors=2)
    assert len(sc.region_label) == 12
    assert len(sc.layout["floors"]) == 2 and len(sc.layout["stairs"]) == 1
    stairs = sc.layout["stairs"][0]["region"]
    vs = sc.region_viewpoints[stairs]
    z = sorted(sc.graph.positions[sc.graph.idx(v), 2] for v in vs)
    assert len(vs) == 3 and 2.5 < z[-1] - z[0] < 3.6
    # Stairs edges are longer than a typical in-room edge.
    g = sc.graph
    lengths = [g.dist[g.idx(a), g.idx(b)] for a in vs for b in g.neighbours(a) if b in vs]
    assert min(lengths) > 1.9
    for n in (5, 9, 14):
        assert len(generate_house(40 + n, n_rooms=n).region_label) == n
    with pytest.raises(ScenarioError):
        generate_house(0, n_rooms=2)


def test_game_constraints(houses):
    for sc in houses:
        g = sc.graph
        assert len(sc.games) == 8
        rooms_of = defaultdict(set)
        for r, objs in sc.region_objects.items():
            for o in objs:
                rooms_of[o].add(r)
        for game in sc.games:
            assert 2 <= len(rooms_of[game.target]) <= 3
            assert game.end_region in rooms_of[game.target]
            assert set(game.end_panos) == set(sc.region_viewpoints[game.end_region])
            assert sc.region_of[game.start] not in rooms_of[game.target]
            end, _ = g.closest(game.start, game.end_panos)
            assert 4 <= g.hops[g.idx(game.start), g.idx(end)] <= 35
            assert 0.0 <= game.start_heading < 2 * math.pi
        assert len({(x.target, x.end_region, x.start) for x in sc.games}) == len(sc.games)


def test_objects_from_cvdn_vocabulary(houses):
    names = {n for table in ROOM_OBJECTS.values() for n, _ in table}
    assert names <= set(OBJECT_VOCAB)
    for sc in houses:
        assert set(sc.object_vocab) <= set(OBJECT_VOCAB)


def test_view_tags_consistent(houses):
    for sc in houses[:8]:
        g = sc.graph
        assert len(sc.view_tags) == len(g)
        for i, v in enumerate(g.ids):
            views = sc.view_tags[i]
            assert len(views) == N_VIEWS
            assert all(list(t) == sorted(set(t)) for t in views)
            # Every object of the viewpoint's own room is in some view.
            assert set(sc.room_objects(v)) <= set(sc.viewpoint_tags(v))
            # What is seen comes from the own room or a room joined by a door.
            allowed = set(sc.room_objects(v))
            here = sc.region_of[v]
            for d in sc.layout["doors"]:
                if here in d["rooms"]:
                    other = d["rooms"][1] if d["rooms"][0] == here else d["rooms"][0]
                    allowed |= set(sc.region_objects[other])
            assert set(sc.viewpoint_tags(v)) <= allowed


def test_view_binning_matches_view_index():
    # The vectorised binning of procedural view tags agrees with scene.view_index.
    from scenarios.house_objects import view_tags as _view_tags

    g = generate_house(5).graph
    vp_room = np.zeros(len(g), dtype=np.int64)
    obj_pos = g.positions[:40] + np.array([0.0, 0.0, -0.8])
    tags = _view_tags(
        g.positions,
        vp_room,
        obj_pos,
        np.zeros(40, dtype=np.int64),
        [f"o{k}" for k in range(40)],
        np.zeros((1, 1), bool),
    )
    for i in range(0, len(g), 7):
        for j in range(40):
            d = obj_pos[j] - g.positions[i]
            h = math.atan2(d[0], d[1])
            e = math.atan2(d[2], math.hypot(d[0], d[1]))
            assert f"o{j}" in tags[i][view_index(h, e)]


def test_layout_for_rendering(houses):
    for sc in houses[:5]:
        lay = sc.layout
        ids = {r["id"] for r in lay["rooms"]}
        assert ids == set(sc.region_label)
        for r in lay["rooms"]:
            assert r["x1"] > r["x0"] and r["y1"] > r["y0"] and r["type"] == sc.region_label[r["id"]]
        for d in lay["doors"]:
            assert set(d["rooms"]) <= ids and {"x", "y", "floor"} <= set(d)
        # Viewpoints lie inside their room's rectangle.
        rect = {r["id"]: r for r in lay["rooms"]}
        for v, rid in sc.region_of.items():
            x, y, _ = sc.graph.positions[sc.graph.idx(v)]
            r = rect[rid]
            assert r["x0"] <= x <= r["x1"] and r["y0"] <= y <= r["y1"]


def test_statistics_plausible_vs_real(houses, data_dir):
    st = house_statistics(houses)
    assert st["houses"]["count"] == len(houses)
    scans = (data_dir / "matterport" / "connectivity" / "scans.txt").read_text().split()[::3]
    real = [
        load_connectivity(data_dir / "matterport" / "connectivity" / f"{s}_connectivity.json")[0]
        for s in scans
    ]
    real_deg = np.median([g.stats()["mean_degree"] for g in real])
    real_len = np.median([g.stats()["mean_edge_length"] for g in real])
    real_max = np.median([g.max_degree for g in real])
    assert abs(st["mean_degree"]["median"] - real_deg) < 0.6
    assert abs(st["mean_edge_length"]["median"] - real_len) < 0.4
    assert abs(st["max_degree"]["median"] - real_max) <= 3
    assert 40 <= st["viewpoints"]["median"] <= 200
    assert st["games"]["min"] == 8
