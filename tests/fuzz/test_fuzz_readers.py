"""Fuzzed data readers (:mod:`scenarios`): connectivity graphs, NDH, R2R, CVDN dialogs, the CVDN tables,
the house splits, game-set specs and image-feature TSVs.

Every case starts from a valid file cut from ../shared/data and mutates it (tests/fuzz/corpus.py); it
must end in a one-line :class:`~scenarios.errors.ScenarioError` naming the file (and, for a single
mutation of a field, the field), or in a correct result. Cases in the normal suite (``max_examples``):
connectivity 250, NDH 250, R2R 120, CVDN dialogs 120, CVDN tables 150, splits 60, game-set specs 150,
feature TSVs 80: 1,180. ``-m slow`` runs ten times as many.
"""

from __future__ import annotations

import base64
import json
import math
import shutil

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from scenarios.datasets import read_cvdn, read_ndh, read_r2r, reconstruct_games
from scenarios.errors import DataFileError, ScenarioError
from scenarios.features import ImageFeatureTSV
from scenarios.graph import load_connectivity
from scenarios.scene import load_matterport_scene
from scenarios.sets import house_splits, load_game_set, parse_game_set_spec
from tests.fuzz.corpus import (
    SCANS,
    Slots,
    clean_outcome,
    count,
    cvdn_dialogs,
    fuzz_settings,
    mutated_file,
    names_a_field,
    write,
)

#: Normal suite, and the slow profile (ten times the cases).
SCALES = [pytest.param(1, id="normal"), pytest.param(10, id="slow", marks=pytest.mark.slow)]

CONNECTIVITY_FIELDS = ("image_id", "pose", "included", "unobstructed", "visible")
NDH_FIELDS = (
    "inst_idx",
    "game_idx",
    "scan",
    "target",
    "start_pano",
    "nav_history",
    "dialog_history",
    "player_path",
    "planner_path",
    "end_panos",
    "nav_idx",
    "role",
    "message",
)
R2R_FIELDS = ("path_id", "scan", "path", "heading", "distance", "instructions")


def _field_named(msg: str, m, fields: tuple[str, ...]) -> None:
    """A single mutation of the tree that the reader refuses: the message names a field."""
    single = m.single_tree_op
    if single is not None and single[0]:
        assert names_a_field(msg, single[0], fields), f"{single}: the error names no field: {msg!r}"


# ----------------------------------------------------------------------------- connectivity
@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # positions of 1e308 metres
@pytest.mark.parametrize("scale", SCALES)
def test_connectivity(scale, corpus, scratch):
    slots = Slots(scratch, f"connectivity-{scale}")
    base = corpus.connectivity[SCANS[0]]

    @fuzz_settings(250 * scale)
    @given(mutated_file(base))
    def case(m):
        count("connectivity")
        path = write(slots.dir() / f"{SCANS[0]}_connectivity.json", m.data)
        result, msg = clean_outcome(lambda: load_connectivity(path), (str(path),))
        if msg is not None:
            _field_named(msg, m, CONNECTIVITY_FIELDS)
            return
        graph, visible = result
        # a graph was read: it is a graph of the file's included viewpoints, with finite geometry
        records = json.loads(m.data.decode("utf-8"))
        ids = [r["image_id"] for r in records if r["included"]]
        assert graph.ids == ids and len(visible) == len(ids)
        assert np.isfinite(graph.positions).all(), "a graph with non-finite positions"
        assert np.allclose(graph.dist, graph.dist.T)

    case()


def test_connectivity_regressions(tmp_path):
    """Found by the fuzzer: these were tracebacks (OverflowError, UnicodeDecodeError) or NaN graphs."""
    base = _two_viewpoints()
    cases = {
        "huge": (lambda d: d[0]["pose"].__setitem__(3, 10**400), "field 'pose'"),
        "nan": (lambda d: d[1]["pose"].__setitem__(7, float("nan")), "field 'pose'"),
        "inf": (lambda d: d[1]["pose"].__setitem__(11, float("inf")), "field 'pose'"),
    }
    for name, (change, match) in cases.items():
        doc = json.loads(json.dumps(base))
        change(doc)
        p = tmp_path / f"{name}_connectivity.json"
        p.write_text(json.dumps(doc))
        with pytest.raises(DataFileError, match=match) as err:
            load_connectivity(p)
        assert str(p) in str(err.value)
    p = tmp_path / "latin_connectivity.json"
    p.write_bytes(json.dumps(base).replace('"a"', '"\u00e9"').encode("latin-1"))
    with pytest.raises(DataFileError, match="not a UTF-8 text file"):
        load_connectivity(p)


def _two_viewpoints() -> list:
    pose = [1, 0, 0, 0.0, 0, 1, 0, 0.0, 0, 0, 1, 1.5, 0, 0, 0, 1]
    other = list(pose)
    other[3] = 2.0
    return [
        {
            "image_id": "a",
            "pose": pose,
            "included": True,
            "unobstructed": [False, True],
            "visible": [False, True],
        },
        {
            "image_id": "b",
            "pose": other,
            "included": True,
            "unobstructed": [True, False],
            "visible": [True, False],
        },
    ]


# ----------------------------------------------------------------------------- NDH
@pytest.mark.parametrize("scale", SCALES)
def test_ndh(scale, corpus, scratch):
    slots = Slots(scratch, f"ndh-{scale}")
    base = corpus.ndh[:5]

    @fuzz_settings(250 * scale)
    @given(mutated_file(base))
    def case(m):
        count("ndh")
        path = write(slots.dir() / "val_seen.json", m.data)

        def read():
            return read_ndh(path), reconstruct_games(read_ndh(path), path=path)

        result, msg = clean_outcome(read, (str(path),))
        if msg is not None:
            _field_named(msg, m, NDH_FIELDS)
            return
        instances, games = result
        doc = json.loads(m.data.decode("utf-8"))
        assert [i.inst_idx for i in instances] == [r["inst_idx"] for r in doc]
        for inst in instances:
            assert math.isfinite(inst.start_heading) and math.isfinite(inst.start_elevation)
            assert inst.player_path[0] == inst.start_pano == inst.planner_path[0]
        assert len(games) == len({(i.scan, i.game_idx) for i in instances})

    case()


# ----------------------------------------------------------------------------- R2R
@pytest.mark.parametrize("scale", SCALES)
def test_r2r(scale, corpus, scratch):
    slots = Slots(scratch, f"r2r-{scale}")
    base = corpus.r2r[:3]

    @fuzz_settings(120 * scale)
    @given(mutated_file(base))
    def case(m):
        count("r2r")
        path = write(slots.dir() / "R2R_val_seen.json", m.data)
        result, msg = clean_outcome(lambda: read_r2r(path), (str(path),))
        if msg is not None:
            _field_named(msg, m, R2R_FIELDS)
            return
        doc = json.loads(m.data.decode("utf-8"))
        assert [p.path_id for p in result] == [r["path_id"] for r in doc]
        assert all(math.isfinite(p.heading) and math.isfinite(p.distance) for p in result)

    case()


# ----------------------------------------------------------------------------- CVDN dialogs
@pytest.mark.parametrize("scale", SCALES)
def test_cvdn_dialogs(scale, corpus, scratch):
    slots = Slots(scratch, f"cvdn-{scale}")
    base = cvdn_dialogs(corpus.ndh)[:3]
    assert read_cvdn(write(slots.dir() / "dialogs.json", json.dumps(base).encode()))  # valid to start with

    @fuzz_settings(120 * scale)
    @given(mutated_file(base))
    def case(m):
        count("cvdn-dialogs")
        path = write(slots.dir() / "dialogs.json", m.data)
        result, msg = clean_outcome(lambda: read_cvdn(path), (str(path),))
        if msg is not None:
            _field_named(msg, m, NDH_FIELDS + ("idx", "nav_steps", "planner_nav_steps", "stop_history"))
            return
        doc = json.loads(m.data.decode("utf-8"))
        assert [d.idx for d in result] == [r["idx"] for r in doc]
        for d in result:
            assert d.nav_steps[0] == d.start_pano and set(d.stop_history) <= set(d.nav_steps) | set(
                s for r in doc for s in r["stop_history"] if isinstance(s, str)
            )

    case()


# ----------------------------------------------------------------------------- CVDN tables + houses
TABLES = ("house_region_to_panorama.json", "house_obj_regions.json", "house_target_tuple.json")


@pytest.mark.parametrize("scale", SCALES)
def test_cvdn_tables_and_houses(scale, corpus, scratch):
    """One of the three CVDN tables mutated; the house is loaded from a data directory holding it."""
    slots = Slots(scratch, f"tables-{scale}")

    @fuzz_settings(150 * scale)
    @given(st.sampled_from(TABLES).flatmap(lambda t: st.tuples(st.just(t), mutated_file(corpus.tables[t]))))
    def case(arg):
        table, m = arg
        count("cvdn-tables")
        data = slots.dir()
        shutil.copytree(corpus.data / "matterport", data / "matterport")
        for t in TABLES:
            write(data / "cvdn" / t, m.data if t == table else json.dumps(corpus.tables[t]).encode())

        def load():
            return [load_matterport_scene(data, scan) for scan in SCANS]

        result, msg = clean_outcome(load, (str(data / "cvdn" / table),))
        if msg is not None:
            return
        for scene in result:
            assert len(scene.view_tags) == len(scene.graph)
            for g in scene.games:
                assert g.start in scene.graph and all(v in scene.graph for v in g.end_panos)

    case()


@pytest.mark.parametrize("scale", SCALES)
def test_house_splits(scale, corpus, scratch):
    slots = Slots(scratch, f"splits-{scale}")
    base = {k: v[:4] for k, v in corpus.splits.items()}

    @fuzz_settings(60 * scale)
    @given(mutated_file(base))
    def case(m):
        count("splits")
        data = slots.dir()
        write(data / "splits.json", m.data)
        result, msg = clean_outcome(lambda: house_splits(data), (str(data / "splits.json"),))
        if msg is None:
            assert set(result) == {"train", "val_unseen", "test"}
            assert all(isinstance(s, str) for v in result.values() for s in v)

    case()


# ----------------------------------------------------------------------------- game-set specs
SPEC_PARTS = st.one_of(
    st.sampled_from(
        [
            "procedural:1",
            "procedural:2:7",
            "procedural:0",
            "procedural:-1",
            "procedural:x",
            "procedural:1:2:3",
            "procedural:",
            "procedural:1:",
            "procedural:\u0661",
            "procedural:\u00b2",
            "procedural:" + "9" * 5000,
            "procedural:1:" + "9" * 30,
            "cvdn",
            f"cvdn:{SCANS[0]}",
            f"cvdn:{SCANS[0]},{SCANS[1]}",
            "cvdn:nope",
            "cvdn:,",
            "ndh:ndh/val_seen.json",
            "ndh:missing.json",
            "ndh:",
            "r2r:r2r/R2R_val_seen.json",
            "r2r:/nowhere/x.json",
            "r2r:cvdn/house_obj_regions.json",
            "ndh:r2r/R2R_val_seen.json",
            "ndh:matterport",
            "ndh:a\x00b",
            "",
            " ",
            "+",
            "bogus:1",
            ":",
        ]
    ),
    st.text(max_size=12),
)


@pytest.mark.parametrize("scale", SCALES)
def test_game_set_specs(scale, corpus):
    """Spec strings joined with '+': parsed, then loaded with the corpus as data directory."""

    @fuzz_settings(150 * scale)
    @given(st.lists(SPEC_PARTS, min_size=1, max_size=3).map("+".join))
    def case(spec):
        count("game-set-specs")
        parts = spec.split("+")
        for part in parts:
            clean_outcome(lambda part=part: parse_game_set_spec(part))
        result, msg = clean_outcome(lambda: load_game_set(spec, corpus.data))
        if msg is None:
            assert len(result) >= 1 or all(p.startswith("cvdn") for p in parts)
            for g in result:
                scene = result.scene(g)
                assert g.start in scene.graph

    case()


def test_game_set_spec_regressions():
    """Found by the fuzzer: a 5,000-digit N was a ValueError from int()."""
    with pytest.raises(ScenarioError, match="N must be a positive integer, got '9999"):
        parse_game_set_spec("procedural:" + "9" * 5000)


def test_reader_regressions(tmp_path):
    """Found by the fuzzer: tracebacks of the NDH, CVDN-table and TSV readers, now one-line errors."""
    inst = {"inst_idx": 1, "game_idx": 1, "scan": "s", "target": "t", "end_panos": ["a"]}
    inst |= {"start_pano": {"pano": "a", "heading": 10**400, "elevation": 0}, "nav_history": []}
    inst |= {"player_path": ["a"], "planner_path": ["a"], "dialog_history": []}
    for name, change, match in [
        ("huge", {}, "field 'start_pano.heading' must be a finite number"),  # OverflowError
        ("role", {"dialog_history": [{"nav_idx": 0, "role": ["oracle"], "message": ""}]}, "'role' must be"),
    ]:
        p = tmp_path / f"{name}.json"
        doc = dict(inst, **change)
        if name == "role":
            doc["start_pano"] = {"pano": "a", "heading": 0, "elevation": 0}
        p.write_text(json.dumps([doc]))
        with pytest.raises(DataFileError, match=match):
            read_ndh(p)
    p = tmp_path / "digits.json"
    p.write_text("[" + "9" * 5000 + "]")  # past Python's int-to-str limit: a ValueError from json
    with pytest.raises(DataFileError, match="digits.json: not valid JSON"):
        read_r2r(p)
    tsv = tmp_path / "f.tsv"
    tsv.write_bytes(b"scanId\tviewpointId\n\xff\xfe")
    with pytest.raises(DataFileError, match="f.tsv: not a UTF-8 text file"):
        ImageFeatureTSV(tsv)


def test_cvdn_table_regressions(corpus, tmp_path):
    """Found by the fuzzer: a scan's entry of the wrong type (AttributeError), a 5,000-digit region id
    (ValueError from int())."""
    scan = SCANS[0]
    for k, (table, entry, match) in enumerate(
        [
            (TABLES[0], True, f"{TABLES[0]}: scan {scan}: expected an object keyed by id, got bool"),
            (TABLES[1], [], f"{TABLES[1]}: scan {scan}: expected an object keyed by id, got list"),
            (TABLES[2], 7, f"{TABLES[2]}: scan {scan}: expected a list of games, got int"),
            (TABLES[0], {"1": [["x"]]}, f"scan {scan}, region 1: expected a list of panoramas"),
        ]
    ):
        data = tmp_path / f"data{k}"  # the tables are cached per directory
        shutil.copytree(corpus.data, data)
        doc = dict(corpus.tables[table], **{scan: entry})
        (data / "cvdn" / table).write_text(json.dumps(doc))
        with pytest.raises(DataFileError, match=match):
            load_matterport_scene(data, scan)
    data = tmp_path / "digits"
    shutil.copytree(corpus.data, data)
    doc = dict(corpus.tables[TABLES[1]], **{scan: {"sofa": ["9" * 5000]}})
    (data / "cvdn" / TABLES[1]).write_text(json.dumps(doc))
    scene = load_matterport_scene(data, scan)
    assert scene.region_label["9" * 5000] == "living room"


# ----------------------------------------------------------------------------- image features
def _tsv(rows: int = 2, dim: int = 2) -> bytes:
    rng = np.random.default_rng(0)
    lines = ["scanId\tviewpointId\timage_w\timage_h\tvfov\tfeatures"]
    for k in range(rows):
        feats = rng.standard_normal((36, dim)).astype("<f4")
        lines.append(f"s\tv{k}\t640\t480\t60\t{base64.b64encode(feats.tobytes()).decode()}")
    return ("\n".join(lines) + "\n").encode()


@pytest.mark.parametrize("scale", SCALES)
def test_feature_tsv(scale, scratch):
    slots = Slots(scratch, f"tsv-{scale}")
    from tests.fuzz.corpus import corrupted

    @fuzz_settings(80 * scale)
    @given(st.one_of(corrupted(_tsv()), st.tuples(st.just(_tsv(rows=0)), st.just("header only"))))
    def case(arg):
        data, _ = arg
        count("feature-tsv")
        path = write(slots.dir() / "features.tsv", data)
        result, msg = clean_outcome(lambda: ImageFeatureTSV(path), (str(path),))
        if msg is None:
            assert len(result) >= 1 and result.dim >= 1
            for key in result.keys():
                assert result.views(*key).shape == (36, result.dim)

    case()


def test_errors_are_scenario_errors():
    assert issubclass(DataFileError, ScenarioError)
