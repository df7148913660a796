"""Two runs never write one folder: ``tournament run`` and ``compare-asking`` refuse a folder that
another live process holds (one line naming it, exit status 2), the lock goes when its holder ends
(SIGKILL included), and readers (``view``, ``tournament status``) still read the folder meanwhile."""

from __future__ import annotations

import json
import os
import re
import signal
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
