"""--threads: the intra-op threads of a game-play process (gameplay.threads)."""

from __future__ import annotations

import os

import pytest

from gameplay.cli import main
from gameplay.threads import limit_threads


def test_limit_threads_sets_the_environment_and_a_loaded_torch(monkeypatch):
    torch = pytest.importorskip("torch")
    before = torch.get_num_threads()
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    try:
        limit_threads(None)  # the defaults stay
        assert "OMP_NUM_THREADS" not in os.environ and torch.get_num_threads() == before
        limit_threads(1)
        assert os.environ["OMP_NUM_THREADS"] == os.environ["MKL_NUM_THREADS"] == "1"
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)
    with pytest.raises(ValueError, match="--threads must be >= 0"):
        limit_threads(-1)


def test_a_negative_thread_count_is_a_one_line_error(tmp_path, capsys):
    spec = tmp_path / "t.yaml"
    spec.write_text("name: t\nscenarios: [procedural:1]\nlineups:\n  - {name: a, navigator: random}\n")
    assert main(["tournament", "run", str(spec), "--out", str(tmp_path / "o"), "--threads", "-1"]) == 2
    assert main(["compare-asking", "--out", str(tmp_path / "c"), "--threads", "-1"]) == 2
    assert main(["play", "--games", "procedural:1", "--threads", "-1"]) == 2
    ndh = ["--checkpoint", str(tmp_path / "none"), "--ndh", str(tmp_path / "none.json")]
    assert main(["eval", "navigator", *ndh, "--threads", "-1"]) == 2  # refused before the checkpoint loads
    err = capsys.readouterr().err
    assert err.count("\n") == 4 and err.count("--threads must be >= 0") == 4


def test_play_threads_limits_the_process(monkeypatch, capsys):
    import sys

    torch = sys.modules.get("torch")
    before = torch.get_num_threads() if torch is not None else None
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    try:
        assert main(["play", "--games", "procedural:1", "--max-steps", "2", "--threads", "1"]) == 0
        assert os.environ["OMP_NUM_THREADS"] == "1" and "gp" in capsys.readouterr().out
    finally:
        if torch is not None:
            torch.set_num_threads(before)
