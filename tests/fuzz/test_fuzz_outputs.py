"""Fuzzed files the project writes and reads back: prediction files (``gameplay score``), records folders
(``gameplay play --out``, read by ``gameplay view``) and tournament directories (``results.sqlite``,
read by ``gameplay tournament status|report`` and ``gameplay view``).

Starting points: the planner paths of the corpus's NDH instances as leaderboard predictions; a records
folder and a tournament directory written by the real commands. Each case ends in a one-line
:class:`~scenarios.errors.ScenarioError` naming the file, or a correct result. Cases in the normal
suite: predictions 200, records folders 100, tournament directories 60: 360. ``-m slow``: ten times.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sqlite3

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gameplay.score import score_predictions
from gameplay.tournament.report import build_report, status
from gameplay.tournament.runner import run_tournament
from gameplay.tournament.spec import parse_spec
from gameplay.view import build_site
from scenarios.errors import DataFileError, ScenarioError
from tests.fuzz.corpus import (
    Slots,
    clean_outcome,
    corrupted,
    count,
    fuzz_settings,
    mutated_file,
    mutated_tree,
    names_a_field,
    run_cli,
    write,
)

SCALES = [pytest.param(1, id="normal"), pytest.param(10, id="slow", marks=pytest.mark.slow)]


# ----------------------------------------------------------------------------- predictions
def _predictions(ndh: list) -> list:
    return [
        {"inst_idx": i["inst_idx"], "trajectory": [[v, 0.0, 0.0] for v in i["planner_path"]]} for i in ndh
    ]


@pytest.mark.parametrize("scale", SCALES)
def test_predictions(scale, corpus, scratch):
    slots = Slots(scratch, f"predictions-{scale}")
    ndh = corpus.data / "ndh" / "val_seen.json"
    base = _predictions(corpus.ndh)

    @fuzz_settings(200 * scale)
    @given(mutated_file(base))
    def case(m):
        count("predictions")
        path = write(slots.dir() / "preds.json", m.data)
        result, msg = clean_outcome(lambda: score_predictions(ndh, path, corpus.data), (str(path),))
        if msg is not None:
            single = m.single_tree_op
            if single is not None and single[0]:
                assert names_a_field(msg, single[0], ("inst_idx", "trajectory", "step", "viewpoint")), msg
            return
        summary, rows = result
        assert summary["instances"] == len(rows) == len(json.loads(m.data.decode()))
        assert all(math.isfinite(v) for v in summary.values())

    case()


def test_prediction_errors_name_the_file(corpus, tmp_path):
    """Found by the fuzzer: errors about one prediction did not say which file (``--against`` reads two)."""
    preds = _predictions(corpus.ndh)
    preds[1]["inst_idx"] = "x"
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(preds))
    with pytest.raises(ScenarioError, match=r"mine.json: prediction 1: field 'inst_idx' must be an integer"):
        score_predictions(corpus.data / "ndh" / "val_seen.json", path, corpus.data)
    preds[1]["inst_idx"] = "\u00b2"  # str.isdigit() but not int(): was a ValueError
    path.write_text(json.dumps(preds))
    with pytest.raises(ScenarioError, match="field 'inst_idx' must be an integer"):
        score_predictions(corpus.data / "ndh" / "val_seen.json", path, corpus.data)


# ----------------------------------------------------------------------------- records folders
@pytest.fixture(scope="module")
def records_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("records")
    argv = ["play", "--games", "procedural:2", "--episodes", "4", "--max-steps", "6"]
    code, _, err = run_cli([*argv, "--navigator", "follower", "--asking", "every:2", "--out", out])
    assert code == 0, err
    return out


def _jsonl(doc) -> bytes:
    if isinstance(doc, list):
        return "".join(json.dumps(r) + "\n" for r in doc).encode()
    return json.dumps(doc).encode()


RECORD_FIELDS = ("game_id", "scan", "seed", "target", "trajectory", "transcript", "ask_steps", "metrics")


@pytest.mark.parametrize("scale", SCALES)
def test_records_folders(scale, records_dir, scratch):
    slots = Slots(scratch, f"records-{scale}")
    base = [json.loads(line) for line in (records_dir / "records.jsonl").read_text().splitlines()]

    @fuzz_settings(100 * scale)
    @given(mutated_file(base, dump=_jsonl))
    def case(m):
        count("records-folder")
        folder = slots.dir()
        jsonl = write(folder / "records" / "records.jsonl", m.data)
        shutil.copyfile(records_dir / "summary.json", folder / "records" / "summary.json")
        result, msg = clean_outcome(lambda: build_site(folder / "records", folder / "site"), (str(jsonl),))
        if msg is not None:
            single = m.single_tree_op
            if single is not None and len(single[0]) > 1:
                assert names_a_field(
                    msg, single[0], RECORD_FIELDS + ("lineup", "terminated", "game ", "house ")
                ), msg
            return
        lines = [ln for ln in m.data.decode().splitlines() if ln.strip()]
        assert result.episodes == len(lines) and (folder / "site" / "data" / "index.js").is_file()

    case()


def test_records_regressions(records_dir, tmp_path):
    """Found by the fuzzer: records of the wrong types were tracebacks deep in the viewer."""
    base = json.loads((records_dir / "records.jsonl").read_text().splitlines()[0])
    for change, match in [
        ({"metrics": {**base["metrics"], "steps": float("nan")}}, "field 'metrics' must be an object"),
        ({"transcript": [{"step": "3", "speaker": "guide", "text": "hi"}]}, "field 'transcript'"),
        ({"lineup": ["follower"]}, "field 'lineup'"),
        ({"trajectory": [["a"]]}, "field 'trajectory' must be a list of viewpoint ids"),
        ({"trajectory": ["nowhere"]}, "field 'trajectory' step 0: viewpoint nowhere is not in house"),
        ({"scan": "proc-\u00b2"}, "house proc-\u00b2"),  # str.isdigit() but not int(): was a ValueError
    ]:
        folder = tmp_path / f"r{len(list(tmp_path.iterdir()))}"
        write(folder / "records.jsonl", (json.dumps({**base, **change}) + "\n").encode())
        with pytest.raises(ScenarioError, match=match) as err:
            build_site(folder, tmp_path / "site")
        assert "records.jsonl" in str(err.value) or "--data" in str(err.value)


# ----------------------------------------------------------------------------- tournament directories
TINY_SPEC = """\
scenarios: [procedural:1]
seeds: 1
max_steps: 4
lineups:
  - name: a
    navigator: oracle
  - name: b
    navigator: random
    asking: every:2
"""


@pytest.fixture(scope="module")
def tournament_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("tournament") / "t"
    with open(os.devnull, "w") as log:
        run_tournament(parse_spec(TINY_SPEC, source="tiny.yaml"), out, progress=False, log=log)
    report = build_report(out, n_resamples=20)  # the viewer reads it (a damaged one is built again)
    (out / "report.json").write_text(json.dumps(dict(report, plots=[])))
    return out


def _meta_and_record(db) -> tuple[dict, list]:
    conn = sqlite3.connect(db)
    try:
        meta = dict(conn.execute("SELECT key, value FROM meta"))
        records = [r[0] for r in conn.execute("SELECT record FROM episodes ORDER BY rowid")]
    finally:
        conn.close()
    return meta, records


def _tournament_cases(meta: dict, record: str):
    spec_json, plan = json.loads(meta["spec_json"]), json.loads(meta["plan"])
    return st.one_of(
        st.just(("db-bytes", "", None)),  # the file's bytes corrupted (drawn beside)
        mutated_tree(spec_json).map(lambda t: ("meta", "spec_json", json.dumps(t[0]))),
        mutated_tree(plan).map(lambda t: ("meta", "plan", json.dumps(t[0]))),
        st.sampled_from(["spec_json", "plan", "spec_hash"]).map(lambda k: ("meta-delete", k, None)),
        mutated_tree(json.loads(record)).map(lambda t: ("record", "record", json.dumps(t[0]))),
        st.one_of(
            st.none(), st.text(max_size=20), st.integers(-5, 5), st.sampled_from(["{}", "[]", "null"])
        ).map(lambda v: ("record", "record", v)),
    )


def _apply(folder, kind: str, key: str, value, data: bytes | None) -> None:
    db = folder / "results.sqlite"
    if kind == "db-bytes":
        db.write_bytes(data)
        return
    conn = sqlite3.connect(db)
    with conn:
        if kind == "meta":
            conn.execute("UPDATE meta SET value = ? WHERE key = ?", (value, key))
        elif kind == "meta-delete":
            conn.execute("DELETE FROM meta WHERE key = ?", (key,))
        else:
            conn.execute(
                "UPDATE episodes SET record = ? WHERE rowid = (SELECT MIN(rowid) FROM episodes)", (value,)
            )
    conn.close()


@pytest.mark.parametrize("scale", SCALES)
def test_tournament_directories(scale, tournament_dir, scratch):
    slots = Slots(scratch, f"tournament-{scale}")
    meta, records = _meta_and_record(tournament_dir / "results.sqlite")
    db_bytes = (tournament_dir / "results.sqlite").read_bytes()

    @fuzz_settings(60 * scale)
    @given(_tournament_cases(meta, records[0]), corrupted(db_bytes))
    def case(change, db_corrupt):
        kind, key, value = change
        count("tournament-dir")
        folder = slots.dir() / "t"
        shutil.copytree(tournament_dir, folder)
        _apply(folder, kind, key, value, db_corrupt[0])
        db = str(folder / "results.sqlite")
        for read in (
            lambda: status(folder),
            lambda: build_report(folder, n_resamples=20),
            lambda: build_site(folder, folder.parent / "site"),
        ):
            result, msg = clean_outcome(read, (db,))
            if msg is not None and kind != "record":
                break  # the store itself is refused: every reader refuses it

    case()


def test_tournament_regressions(tournament_dir, tmp_path):
    """Found by the fuzzer: a damaged results.sqlite was a sqlite3.DatabaseError, a damaged meta table a
    JSONDecodeError, KeyError or AttributeError."""
    for k, (kind, key, value, data, match) in enumerate(
        [
            (
                "db-bytes",
                "",
                None,
                b"not a database at all" * 100,
                "not a readable tournament results database",
            ),
            ("db-bytes", "", None, b"", "not a tournament results database"),
            ("meta", "spec_json", "{", None, "meta 'spec_json' is not a tournament spec"),
            ("meta", "spec_json", '{"lineups": []}', None, "meta 'spec_json' is not a tournament spec"),
            ("meta", "plan", '{"a": 3}', None, "meta 'plan' is damaged"),
        ]
    ):
        folder = tmp_path / f"t{k}"
        shutil.copytree(tournament_dir, folder)
        _apply(folder, kind, key, value, data)
        with pytest.raises(ScenarioError, match=match) as err:
            status(folder)
        assert "results.sqlite" in str(err.value)
    folder = tmp_path / "record"
    shutil.copytree(tournament_dir, folder)
    _apply(folder, "record", "record", '{"trajectory": ["x"], "metrics": []}', None)
    with pytest.raises(DataFileError, match="results.sqlite: episode .*field 'metrics'"):
        build_site(folder, tmp_path / "site")
