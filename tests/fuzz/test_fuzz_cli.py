"""Fuzzed command lines: every file a ``gameplay`` command reads, mutated, given to the real entry point
(:func:`gameplay.cli.main`, in this process), and the option values of ``play``.

Each case must exit 0 (a result) or 2 with exactly one line on stderr that names the file (or the
option) at fault; a traceback (any other exception out of ``main``) fails the case. Commands that would
then train or play a whole tournament are stopped where the work would begin (their input is accepted:
the case passes). A handful of cases run the installed ``gameplay`` script in a subprocess. Cases in the
normal suite: score 80, info 80, tournament run 60, train 60, view 30, tournament status/report 20,
play options 80: 410. ``-m slow``: ten times.
"""

from __future__ import annotations

import importlib
import json
import shutil
import subprocess
import sys
from contextlib import contextmanager

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from tests.fuzz.corpus import (
    REPO_ROOT,
    SCANS,
    Slots,
    check_cli,
    corrupted,
    count,
    fuzz_settings,
    mutated_file,
    run_cli,
    to_yaml_bytes,
    write,
)

SCALES = [pytest.param(1, id="normal"), pytest.param(10, id="slow", marks=pytest.mark.slow)]


class Accepted(Exception):
    """Raised where a command would start its long work: its input was accepted."""


@contextmanager
def stopped_before_work():
    """Tournament runs and trainers stop (raising :class:`Accepted`) once their input is read."""

    def stop(*args, **kwargs):
        raise Accepted()

    targets = [("gameplay.tournament.runner", "run_tournament")]
    for mod in (
        "agents.config",
        "agents.visitron.train",
        "agents.seq2seq.train",
        "agents.dagger.train",
        "agents.finetune.train",
    ):
        targets.append((mod, "claim_out"))
    with pytest.MonkeyPatch.context() as mp:
        for mod, name in targets:
            module = importlib.import_module(mod)
            if hasattr(module, name):
                mp.setattr(module, name, stop)
        yield


def cli_case(argv, names) -> int:
    """:func:`check_cli`, counting a command stopped before its work as accepted (0)."""
    try:
        return check_cli(argv, names)[0]
    except Accepted:
        return 0


# ----------------------------------------------------------------------------- score
@pytest.mark.parametrize("scale", SCALES)
def test_score(scale, corpus, scratch):
    slots = Slots(scratch, f"cli-score-{scale}")
    preds = [
        {"inst_idx": i["inst_idx"], "trajectory": [[v, 0, 0] for v in i["planner_path"]]} for i in corpus.ndh
    ]
    which = st.sampled_from(["predictions", "ndh"])
    cases = which.flatmap(
        lambda w: st.tuples(st.just(w), mutated_file(preds if w == "predictions" else corpus.ndh))
    )

    @fuzz_settings(80 * scale)
    @given(cases)
    def case(arg):
        target, m = arg
        count("cli-score")
        d = slots.dir()
        p = write(d / "preds.json", m.data if target == "predictions" else json.dumps(preds).encode())
        ndh = write(d / "ndh.json", m.data if target == "ndh" else json.dumps(corpus.ndh).encode())
        bad = p if target == "predictions" else ndh
        argv = [
            "score",
            "--ndh",
            ndh,
            "--predictions",
            p,
            "--data",
            corpus.data,
            "--per-instance",
            d / "o.jsonl",
        ]
        cli_case(argv, (str(bad), "prediction "))

    case()


# ----------------------------------------------------------------------------- info (game sets and houses)
@pytest.mark.parametrize("scale", SCALES)
def test_info(scale, corpus, scratch):
    """``gameplay info --games ndh:FILE|r2r:FILE|cvdn:SCAN --data DIR`` with one of its files mutated."""
    slots = Slots(scratch, f"cli-info-{scale}")
    docs = {
        "ndh/val_seen.json": corpus.ndh,
        "r2r/R2R_val_seen.json": corpus.r2r,
        f"matterport/connectivity/{SCANS[1]}_connectivity.json": corpus.connectivity[SCANS[1]],
        "cvdn/house_target_tuple.json": corpus.tables["house_target_tuple.json"],
        "cvdn/house_region_to_panorama.json": corpus.tables["house_region_to_panorama.json"],
    }
    specs = {
        "ndh/val_seen.json": "ndh:ndh/val_seen.json",  # relative: found under --data
        "r2r/R2R_val_seen.json": "r2r:r2r/R2R_val_seen.json",
        f"matterport/connectivity/{SCANS[1]}_connectivity.json": f"cvdn:{SCANS[1]}",
    }
    cases = st.sampled_from(sorted(docs)).flatmap(lambda f: st.tuples(st.just(f), mutated_file(docs[f])))

    @fuzz_settings(80 * scale)
    @given(cases)
    def case(arg):
        name, m = arg
        count("cli-info")
        data = slots.dir()
        shutil.copytree(corpus.data, data, dirs_exist_ok=True)
        write(data / name, m.data)
        spec = specs.get(name, f"cvdn:{SCANS[0]},{SCANS[1]}")
        # ndh/r2r games are checked against their houses: an error may name the game and its house
        cli_case(["info", "--games", spec, "--data", data, "--json"], (str(data / name), "game ", "scan "))

    case()


# ----------------------------------------------------------------------------- tournament run
TINY_SPEC = {
    "name": "tiny",
    "scenarios": ["procedural:1"],
    "seeds": 1,
    "max_steps": 4,
    "question_cost": 0.1,
    "lineups": [
        {"name": "oracle", "navigator": "oracle"},
        {"name": "f", "navigator": "follower", "asking": "every:2", "guide": "random-answer"},
        "random",
    ],
}


@pytest.mark.parametrize("scale", SCALES)
def test_tournament_run(scale, scratch):
    slots = Slots(scratch, f"cli-spec-{scale}")

    @fuzz_settings(60 * scale)
    @given(mutated_file(TINY_SPEC, dump=to_yaml_bytes))
    def case(m):
        count("cli-tournament-run")
        d = slots.dir()
        spec = write(d / "spec.yaml", m.data)
        cli_case(["tournament", "run", spec, "--out", d / "out", "--no-progress"], ("spec.yaml",))

    with stopped_before_work():
        case()


# ----------------------------------------------------------------------------- train
TRAIN = {
    "navigator": "navigator-tiny.yaml",
    "guide": "guide-tiny.yaml",
    "questioner": "questioner-tiny.yaml",
    "dagger": "dagger-procedural.yaml",
    "finetune": "finetune-tiny.yaml",
    "pretrain": "pretrain-tiny.yaml",
    "asker": "asker-tiny.yaml",
}


@pytest.mark.parametrize("scale", SCALES)
def test_train(scale, corpus, scratch):
    """``gameplay train KIND --config FILE`` (stopped where training would start)."""
    slots = Slots(scratch, f"cli-train-{scale}")
    configs = {
        k: yaml.safe_load((REPO_ROOT / "agents" / "configs" / f).read_text()) for k, f in TRAIN.items()
    }
    cases = st.sampled_from(sorted(TRAIN)).flatmap(
        lambda k: st.tuples(st.just(k), mutated_file(configs[k], dump=to_yaml_bytes))
    )

    @fuzz_settings(60 * scale)
    @given(cases)
    def case(arg):
        kind, m = arg
        count("cli-train")
        d = slots.dir()
        cfg = write(d / TRAIN[kind], m.data)
        argv = ["train", kind, "--config", cfg, "--data", corpus.data, "--out", d / "out", "--navigator", d]
        cli_case(argv, (str(cfg), "--set"))

    with stopped_before_work():
        case()


# ----------------------------------------------------------------------------- view, tournament status/report
@pytest.fixture(scope="module")
def played(tmp_path_factory):
    """A `play --out` records folder and a tournament directory, written by the commands."""
    root = tmp_path_factory.mktemp("played")
    argv = ["play", "--games", "procedural:1", "--episodes", "3", "--max-steps", "5", "--out", root / "rec"]
    assert check_cli(argv)[0] == 0
    spec = write(root / "tiny.yaml", to_yaml_bytes(TINY_SPEC))
    assert check_cli(["tournament", "run", spec, "--out", root / "t", "--no-progress"])[0] == 0
    return root


@pytest.mark.parametrize("scale", SCALES)
def test_view_records(scale, played, scratch):
    slots = Slots(scratch, f"cli-view-{scale}")
    base = [json.loads(x) for x in (played / "rec" / "records.jsonl").read_text().splitlines()]

    def jsonl(doc) -> bytes:
        return (
            "".join(json.dumps(r) + "\n" for r in doc) if isinstance(doc, list) else json.dumps(doc)
        ).encode()

    @fuzz_settings(30 * scale)
    @given(mutated_file(base, dump=jsonl))
    def case(m):
        count("cli-view")
        d = slots.dir()
        rec = write(d / "rec" / "records.jsonl", m.data)
        cli_case(["view", d / "rec", "--out", d / "site"], (str(rec),))

    case()


@pytest.mark.parametrize("scale", SCALES)
def test_tournament_status_and_report(scale, played, scratch):
    slots = Slots(scratch, f"cli-status-{scale}")
    db = (played / "t" / "results.sqlite").read_bytes()

    @fuzz_settings(20 * scale)
    @given(corrupted(db), st.sampled_from(["status", "report"]))
    def case(arg, action):
        data, _ = arg
        count("cli-tournament-status")
        d = slots.dir() / "t"
        shutil.copytree(played / "t", d)
        write(d / "results.sqlite", data)
        extra = ["--resamples", "20"] if action == "report" else []
        cli_case(["tournament", action, d, *extra], (str(d / "results.sqlite"),))

    case()


# ----------------------------------------------------------------------------- play options
SMALL_INTS = st.one_of(st.integers(-3, 6), st.sampled_from(["abc", "", "1.5", "nan", "-0", "1e3", "\u00b2"]))
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr), st.sampled_from(["x", "", "1e400", "-1"])
)
OPTIONS = {
    "--max-steps": SMALL_INTS,
    "--max-turns": SMALL_INTS,
    "--lookahead": SMALL_INTS,
    "--ask-every": SMALL_INTS,
    "--question-budget": SMALL_INTS,
    "--episodes": SMALL_INTS,
    "--batch-size": SMALL_INTS,
    "--seed": st.one_of(SMALL_INTS, st.sampled_from([str(2**64), "-5"])),
    "--question-cost": NUMBERS,
    "--mode": st.sampled_from(["general", "regular", "bogus", ""]),
    "--action-space": st.sampled_from(["viewpoint", "turn", "x"]),
    "--games": st.sampled_from(
        ["procedural:1", "procedural:0", "procedural:1:5", "bogus", "ndh:missing.json", ""]
    ),
    "--navigator": st.sampled_from(
        ["oracle", "random", "follower", "bogus", "visitron:/nowhere", "os:Path", ""]
    ),
    "--guide": st.sampled_from(["template", "random-answer", "seq2seq:/nowhere", "nope"]),
    "--asking": st.sampled_from(
        ["every:2", "every:x", "random:2", "always,budget=1", "always,budget=-1", "never"]
    ),
    "--threads": st.sampled_from(["1", "0", "-1", "x"]),
}


@pytest.mark.parametrize("scale", SCALES)
def test_play_options(scale):
    cases = st.dictionaries(st.sampled_from(sorted(OPTIONS)), st.none(), min_size=1, max_size=5).flatmap(
        lambda keys: st.fixed_dictionaries({k: OPTIONS[k] for k in keys})
    )

    @fuzz_settings(80 * scale)
    @given(cases)
    def case(options):
        count("cli-play-options")
        argv = ["play", "--games", "procedural:1", "--episodes", "2", "--max-steps", "4"]
        for k, v in options.items():
            argv += [f"{k}={v}"]
        code, out, err = check_cli(argv)
        if code == 2 and "error:" not in err and ": --" not in err and "gameplay play:" not in err:
            raise AssertionError(f"an exit-2 line that names no option: {err!r}")

    case()


# ----------------------------------------------------------------------------- the real script
def test_installed_script_exits_2_with_one_line(corpus, tmp_path):
    """A few cases through the ``gameplay`` console script itself (a subprocess each)."""
    bad = write(tmp_path / "preds.json", b'[{"inst_idx": "x", "trajectory": []}]')
    spec = write(tmp_path / "spec.yaml", b"scenarios: [procedural:1]\nlineups: [{navigator: nobody}]\n")
    for argv, culprit in [
        (
            [
                "score",
                "--ndh",
                corpus.data / "ndh" / "val_seen.json",
                "--predictions",
                bad,
                "--data",
                corpus.data,
            ],
            bad,
        ),
        (["tournament", "run", spec, "--out", tmp_path / "o"], "spec.yaml: lineups[0].navigator"),
    ]:
        proc = subprocess.run(
            [sys.executable, "-m", "gameplay.cli", *map(str, argv)],
            cwd=REPO_ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1, proc.stderr
        assert str(culprit) in lines[0] and "Traceback" not in proc.stderr


# ----------------------------------------------------------------------------- found by the fuzzer
def test_cli_regressions(corpus, tmp_path):
    """Found by the fuzzer: argparse's errors spanned several lines (usage first); ``play`` with a
    negative --seed, --episodes or a --batch-size of 0 was a traceback; a scan id too long for a file
    name (ENAMETOOLONG) was an OSError; a scan with no connectivity file did not say which instance of
    which file needed it."""
    for argv, culprit in [
        (["play", "--max-steps", "x"], "argument --max-steps: invalid int value: 'x'"),
        (["play", "--games", "procedural:1", "--seed", "-5"], "--seed: must be an integer >= 0"),
        (["play", "--games", "procedural:1", "--episodes", "-3"], "--episodes: must be an integer >= 0"),
        (["play", "--games", "procedural:1", "--batch-size", "0"], "--batch-size: must be an integer >= 1"),
        (
            ["info", "--games", "ndh:" + "x" * 5000 + ".json", "--data", corpus.data],
            "not a readable file name",
        ),
    ]:
        code, _, err = run_cli(argv)
        assert code == 2 and len(err.strip().splitlines()) == 1 and culprit in err, err
    ndh = [dict(i) for i in corpus.ndh[:1]]
    ndh[0]["scan"] = "nowhere"
    f = write(tmp_path / "ndh.json", json.dumps(ndh).encode())
    p = write(
        tmp_path / "p.json", json.dumps([{"inst_idx": ndh[0]["inst_idx"], "trajectory": ["a"]}]).encode()
    )
    code, _, err = run_cli(["score", "--ndh", f, "--predictions", p, "--data", corpus.data])
    assert code == 2 and "nowhere_connectivity.json: connectivity file not found" in err
    assert f"needed by instance {ndh[0]['inst_idx']} of {f}" in err
