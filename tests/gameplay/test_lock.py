"""Two runs never write one folder: ``tournament run`` and ``compare-asking`` refuse a folder that
another live process holds (one line naming it, exit status 2), the lock goes when its holder ends
(SIGKILL included), and readers (``view``, ``tournament status``) still read the folder meanwhile."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from gameplay.cli import main
from gameplay.lock import LOCK_NAME, FolderInUse, folder_lock, lock_holder

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="folders are locked with flock")

#: A child process that holds the lock of argv[1] until its stdin closes.
HOLD = """
import sys
from gameplay.lock import folder_lock
with folder_lock(sys.argv[1], "test holder"):
    print("held", flush=True)
    sys.stdin.read()
"""
SPEC = """
name: lock
scenarios: [procedural:2]
seeds: 1
lineups:
  - {name: follower, navigator: follower, asking: "every:4"}
"""


@contextmanager
def holding(folder: Path) -> Iterator[subprocess.Popen]:
    """Another process holds ``folder``'s lock for the ``with`` block."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(folder)],
        cwd=REPO,
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout.readline().strip() == "held"
        yield proc
    finally:
        if proc.poll() is None:
            proc.stdin.close()
        proc.wait(timeout=30)


def _one_line_naming(err: str, folder: Path, pid: int) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(folder) in lines[0] and f"process {pid} " in lines[0] and "another --out" in lines[0], err


def test_the_lock_is_exclusive_reentrant_and_released(tmp_path: Path) -> None:
    folder = tmp_path / "out"
    assert lock_holder(folder) is None
    with folder_lock(folder, "first") as f:
        assert f == folder and (folder / LOCK_NAME).is_file()
        info = lock_holder(folder)
        assert info["pid"] == os.getpid() and info["entry"] == "first"
        with folder_lock(folder, "nested"):  # the same process enters again
            pass
        assert lock_holder(folder)["pid"] == os.getpid()  # still held after the nested block
    assert lock_holder(folder) is None
    with holding(folder) as proc:
        assert lock_holder(folder)["pid"] == proc.pid
        with pytest.raises(FolderInUse) as err, folder_lock(folder):
            pass
        assert err.value.pid == proc.pid and "test holder" not in str(err.value)  # the command line
        assert "-c" in str(err.value) and "\n" not in str(err.value)
    with folder_lock(folder):  # the holder ended
        pass


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_a_killed_holder_leaves_no_stale_lock(tmp_path: Path) -> None:
    folder = tmp_path / "out"
    with holding(folder) as proc:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        assert lock_holder(folder) is None
        assert json.loads((folder / LOCK_NAME).read_text())["pid"] == proc.pid  # stale text, no lock
        with folder_lock(folder):
            assert lock_holder(folder)["pid"] == os.getpid()


def test_tournament_run_refuses_a_folder_in_use_and_readers_still_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "lock.yaml"
    spec.write_text(SPEC)
    out, fresh = tmp_path / "run", tmp_path / "fresh"
    run = ["tournament", "run", str(spec), "--no-progress", "--out"]
    assert main([*run, str(out)]) == 0
    capsys.readouterr()
    with holding(out) as proc, holding(fresh) as other:
        assert main([*run, str(fresh)]) == 2
        _one_line_naming(capsys.readouterr().err, fresh, other.pid)
        assert not (fresh / "results.sqlite").exists()  # nothing played
        assert main([*run, str(out)]) == 2
        _one_line_naming(capsys.readouterr().err, out, proc.pid)
        assert main(["tournament", "status", str(out)]) == 0  # readers take no lock
        assert re.search(r"^all +(\d+) / \1$", capsys.readouterr().out, re.M)  # every episode
        assert main(["view", str(out), "--out", str(tmp_path / "site")]) == 0
        assert (tmp_path / "site" / "index.html").is_file()
    capsys.readouterr()
    assert main([*run, str(fresh)]) == 0  # the holder ended: the run plays
    assert re.search(r"played [1-9]\d* episodes", capsys.readouterr().err)


def test_compare_asking_refuses_a_folder_in_use(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cmp"
    argv = ["compare-asking", "--out", str(out), "--games", "procedural:2", "--seeds", "1", "--every", "2"]
    argv += ["--random", "none", "--uncertainty", "none", "--budgets", "none", "--no-progress"]
    with holding(out) as proc:
        assert main(argv) == 2
        _one_line_naming(capsys.readouterr().err, out, proc.pid)
        assert not (out / "results.sqlite").exists()


# ----------------------------------------------------------------------------- the viewer meanwhile
TWO = """
name: partial
scenarios: [procedural:2]
seeds: 1
lineups:
  - {name: follower, navigator: follower, asking: "every:4"}
  - {name: random, navigator: random}
"""


@pytest.fixture(scope="module")
def played(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished tournament of 2 x 16 episodes, with its report.json."""
    from gameplay.tournament import build_report, parse_spec, run_tournament

    out = tmp_path_factory.mktemp("played") / "t"
    run_tournament(parse_spec(TWO, source="partial.yaml"), out, progress=False)
    (out / "report.json").write_text(json.dumps(dict(build_report(out, n_resamples=100), plots=[])))
    return out


def _part_of(played: Path, folder: Path) -> list[tuple]:
    """``folder``: a copy of ``played`` with part of its episodes (random's all gone, a third of the
    follower's), as a run that is still playing (or was stopped) leaves it; returns the deleted rows."""
    shutil.copytree(played, folder)
    conn = sqlite3.connect(folder / "results.sqlite")
    with conn:
        gone = "lineup = 'random' OR rowid % 3 = 0"
        rows = conn.execute(f"SELECT * FROM episodes WHERE {gone}").fetchall()
        conn.execute(f"DELETE FROM episodes WHERE {gone}")
    conn.close()
    return rows


def _site_keys(site: Path) -> list[tuple[str, str, int]]:
    from gameplay.view import read_data

    ix = read_data(site, "index")
    return [(ix["lineups"][r[0]]["name"], ix["games"][r[2]][0], r[3]) for r in ix["rows"]]


def test_view_of_a_tournament_being_written_shows_what_is_there(
    played: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from gameplay.tournament import ResultStore, build_report
    from gameplay.view import read_data

    out = tmp_path / "t"
    _part_of(played, out)
    with ResultStore.read(out) as store:
        present = [(r["lineup"], r["game_id"], r["seed"]) for r in store.rows(["lineup", "game_id", "seed"])]
    assert 0 < len(present) < 16
    with holding(out):  # the run that writes the folder is still going
        assert main(["view", str(out), "--out", str(tmp_path / "site")]) == 0
        assert f"viewer of {len(present)} episodes" in capsys.readouterr().out
    site = tmp_path / "site"
    ix = read_data(site, "index")
    assert _site_keys(site) == present  # exactly the episodes stored, none twice
    assert ix["progress"] == {"stored": len(present), "planned": 32}
    assert ix["notes"][0].startswith(f"{len(present)} / 32 episodes played: the run is still going")
    # the leaderboard is of these episodes (report.json is of all 32: it is not used)
    rep = build_report(out)
    by = {x["name"]: x for x in ix["lineups"]}
    assert [x["name"] for x in ix["lineups"]] == rep["order"] == ["follower", "random"]
    assert (by["follower"]["episodes"], by["follower"]["planned"]) == (len(present), 16)
    assert (by["random"]["episodes"], by["random"]["planned"]) == (0, 16)
    assert by["random"]["metrics"]["gp"]["mean"] is None
    assert by["follower"]["metrics"]["gp"]["mean"] == pytest.approx(
        rep["lineups"][0]["metrics"]["gp"]["mean"], abs=1e-4
    )
    assert ix["plots"] == []  # the plots are of the report.json's episodes
    # once the run has finished: every episode, and the written report
    shutil.copyfile(played / "results.sqlite", out / "results.sqlite")
    assert main(["view", str(out), "--out", str(site)]) == 0
    ix = read_data(site, "index")
    assert len(ix["rows"]) == 32 and ix["notes"][0] == "32 / 32 episodes played"


def test_episodes_committed_while_the_site_is_built_are_left_for_the_next_build(
    played: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The site is of one snapshot of the store: the leaderboard and the episode table agree even when
    the run commits episodes in the middle of the build (between reading the rows and the report)."""
    import gameplay.tournament
    from gameplay.view import build_site, read_data

    out = tmp_path / "t"
    gone = _part_of(played, out)
    real = gameplay.tournament.build_report

    def commit_then_report(*args, **kwargs):
        conn = sqlite3.connect(out / "results.sqlite")
        with conn:  # the run commits the rest meanwhile
            conn.executemany(f"INSERT INTO episodes VALUES ({', '.join('?' * len(gone[0]))})", gone)
        conn.close()
        return real(*args, **kwargs)

    monkeypatch.setattr(gameplay.tournament, "build_report", commit_then_report)
    s = build_site(out, tmp_path / "site")
    ix = read_data(tmp_path / "site", "index")
    n = 32 - len(gone)
    assert s.episodes == len(ix["rows"]) == ix["progress"]["stored"] == n
    assert sum(x["episodes"] for x in ix["lineups"]) == n  # not the 32 the store holds now
    monkeypatch.undo()
    build_site(out, tmp_path / "site")
    assert len(read_data(tmp_path / "site", "index")["rows"]) == 32
