"""Per-view features: semantic features from tags, and the VLN image-feature TSV."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest

from scenarios.errors import DataFileError, ScenarioError, UnknownViewpointError
from scenarios.features import (
    OBJECT_VOCAB,
    FeatureStore,
    ImageFeatureTSV,
    SemanticFeatures,
    write_feature_tsv,
)
from scenarios.procedural import generate_house
from scenarios.scene import N_VIEWS


@pytest.fixture(scope="module")
def scenes():
    return [generate_house(1), generate_house(2)]


def test_vocab_is_cvdn_object_names(data_dir):
    assert len(OBJECT_VOCAB) == 81 and list(OBJECT_VOCAB) == sorted(set(OBJECT_VOCAB))
    table = json.loads((data_dir / "cvdn" / "house_obj_regions.json").read_text())
    assert set(OBJECT_VOCAB) == {o for per_scan in table.values() for o in per_scan}


def test_semantic_features_shape_and_content(scenes):
    feats = SemanticFeatures(scenes)
    assert isinstance(feats, FeatureStore)
    assert feats.dim == len(OBJECT_VOCAB) + 3
    sc = scenes[0]
    slot = {n: k for k, n in enumerate(OBJECT_VOCAB)}
    for v in sc.graph.ids[:10]:
        x = feats.views(sc.name, v)
        assert x.shape == (N_VIEWS, feats.dim) and x.dtype == np.float32
        for k, tags in enumerate(sc.views_of(v)):
            hot = set(np.flatnonzero(x[k, : len(OBJECT_VOCAB)]).tolist())
            assert hot == {slot[t] for t in tags}
            assert x[k, len(OBJECT_VOCAB) + k // 12] == 1.0 and x[k, len(OBJECT_VOCAB) :].sum() == 1.0
    assert feats.scene_array(sc.name).shape == (len(sc.graph), N_VIEWS, feats.dim)
    with pytest.raises(ValueError):
        feats.views(sc.name, sc.graph.ids[0])[0, 0] = 2.0  # cached arrays are read-only


def test_semantic_features_mapping_custom_vocab_and_errors(scenes):
    feats = SemanticFeatures({sc.name: sc for sc in scenes}, vocab=["bed", "sofa"])
    assert feats.dim == 5
    sc = scenes[1]
    v = sc.graph.ids[0]
    x = feats.views(sc.name, v)
    seen = {t for tags in sc.views_of(v) for t in tags}
    assert bool(x[:, 0].any()) == ("bed" in seen) and bool(x[:, 1].any()) == ("sofa" in seen)
    with pytest.raises(ScenarioError):
        feats.views("no-such-scan", v)
    with pytest.raises(UnknownViewpointError):
        feats.views(sc.name, "no-such-viewpoint")
    with pytest.raises(ScenarioError):
        SemanticFeatures(scenes, vocab=["bed", "bed"])


def test_tsv_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    rows = [("scanA", f"vp{k}", rng.standard_normal((N_VIEWS, 16)).astype(np.float32)) for k in range(3)]
    rows.append(("scanB", "vp0", np.zeros((N_VIEWS, 16), np.float32)))
    path = tmp_path / "feats.tsv"
    assert write_feature_tsv(path, rows) == 4
    store = ImageFeatureTSV(path)
    assert isinstance(store, FeatureStore)
    assert store.dim == 16 and len(store) == 4 and ("scanA", "vp1") in store
    for scan, vp, arr in rows:
        got = store.views(scan, vp)
        assert got.dtype == np.float32 and got.shape == (N_VIEWS, 16)
        np.testing.assert_array_equal(got, arr)
    with pytest.raises(UnknownViewpointError):
        store.views("scanA", "missing")
    with pytest.raises(DataFileError):
        ImageFeatureTSV(path, dim=2048)  # declared dimension disagrees


def test_tsv_standard_layout_and_header(tmp_path):
    arr = np.arange(N_VIEWS * 2048, dtype=np.float32).reshape(N_VIEWS, 2048)
    b64 = base64.b64encode(arr.tobytes()).decode()
    path = tmp_path / "resnet.tsv"
    path.write_text("\t".join(["scanId", "viewpointId", "image_w", "image_h", "vfov", "features"]) + "\n")
    with path.open("a") as fh:
        fh.write(f"s1\tv1\t640\t480\t60\t{b64}\n")
    store = ImageFeatureTSV(path)
    assert store.dim == 2048
    np.testing.assert_array_equal(store.views("s1", "v1"), arr)


@pytest.mark.parametrize(
    "line, message",
    [
        ("s\tv\t640\t480\t60", "columns"),
        ("s\tv\t640\t480\t60\t!!!notbase64", "base64"),
        ("s\tv\t640\t480\t60\t" + base64.b64encode(b"\0" * 20).decode(), "float32"),
    ],
)
def test_tsv_malformed_row_names_file_and_line(tmp_path, line, message):
    good = base64.b64encode(np.zeros((N_VIEWS, 4), np.float32).tobytes()).decode()
    path = tmp_path / "bad.tsv"
    path.write_text(f"s\tok\t640\t480\t60\t{good}\n{line}\n")
    with pytest.raises(DataFileError) as err:
        ImageFeatureTSV(path)
    assert str(path) in str(err.value) and "line 2" in str(err.value) and message in str(err.value)


def test_tsv_other_errors(tmp_path):
    with pytest.raises(DataFileError):
        ImageFeatureTSV(tmp_path / "missing.tsv")
    empty = tmp_path / "empty.tsv"
    empty.write_text("")
    with pytest.raises(DataFileError):
        ImageFeatureTSV(empty)
    a = np.zeros((N_VIEWS, 4), np.float32)
    dup = tmp_path / "dup.tsv"
    write_feature_tsv(dup, [("s", "v", a), ("s", "v", a)])
    with pytest.raises(DataFileError, match="twice"):
        ImageFeatureTSV(dup)
    mixed = tmp_path / "mixed.tsv"
    write_feature_tsv(mixed, [("s", "v", a), ("s", "w", np.zeros((N_VIEWS, 8), np.float32))])
    with pytest.raises(DataFileError, match="dimension"):
        ImageFeatureTSV(mixed)
    with pytest.raises(ScenarioError):
        write_feature_tsv(tmp_path / "x.tsv", [("s", "v", np.zeros((3, 4)))])
