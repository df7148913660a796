"""A trainer's run folder: one trainer at a time (``--out`` in use by another live process is a
one-line error, exit 2), and checkpoint folders written atomically, so a kill during a write leaves
the previous ``last`` whole, and the next start tidies what the kill left."""

from __future__ import annotations

import importlib
import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from agents.checkpoints import recover_folder, recover_run, replace_folder, writing_folder
from gameplay.cli import main
from gameplay.lock import lock_holder

REPO = Path(__file__).resolve().parents[2]
CONFIGS = REPO / "agents" / "configs"
ENV = {**os.environ, "PYTHONPATH": str(REPO)}
HOLD = """
import sys
from gameplay.lock import folder_lock
with folder_lock(sys.argv[1], "test holder"):
    print("held", flush=True)
    sys.stdin.read()
"""


@contextmanager
def holding(folder: Path) -> Iterator[subprocess.Popen]:
    """Another process holds ``folder``'s lock for the ``with`` block."""
    cmd = [sys.executable, "-c", HOLD, str(folder)]
    proc = subprocess.Popen(cmd, cwd=REPO, env=ENV, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        yield proc
    finally:
        proc.stdin.close()
        proc.wait(timeout=30)


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _tree(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted(folder.iterdir())}


# ----------------------------------------------------------------------------- one trainer per --out
#: kind -> (module, the function its main runs, config file, extra arguments)
TRAINERS = {
    "navigator": ("agents.visitron.train", "train", "navigator-tiny.yaml", []),
    "pretrain": ("agents.visitron.pretrain", "train", "pretrain-tiny.yaml", []),
    "asker": ("agents.asking.train", "train", "asker-tiny.yaml", []),
    "asker-search": ("agents.asking.search", "search", "asker-search-tiny.yaml", []),
    "guide": ("agents.seq2seq.train", "train", "guide-tiny.yaml", []),
    "questioner": ("agents.seq2seq.train", "train", "questioner-tiny.yaml", []),
    "guide-listener": ("agents.seq2seq.listener_train", "fit", "guide-listener-tiny.yaml", []),
    "finetune": ("agents.finetune.train", "train", "finetune-tiny.yaml", ["--navigator", "nav"]),
    "dagger": ("agents.dagger.train", "train", "dagger-tiny.yaml", ["--set", "real_houses=false"]),
}


@pytest.mark.parametrize("kind", sorted(TRAINERS))
def test_a_trainer_refuses_an_out_folder_in_use(kind, tmp_path, monkeypatch, capsys):
    pytest.importorskip("torch")
    module, attr, config, extra = TRAINERS[kind]
    out = tmp_path / "run"
    holders: list[int] = []

    def fit(*args, **kwargs):  # instead of training: who holds --out while it runs
        holders.append(lock_holder(out)["pid"])
        return {"evals": [{}]}

    monkeypatch.setattr(importlib.import_module(module), attr, fit)
    argv = ["train", kind, "--config", str(CONFIGS / config), "--out", str(out), *extra]
    with holding(out) as proc:
        assert main(argv) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and f"{out} is in use by process {proc.pid} " in lines[0], lines
        assert not holders  # nothing ran
    assert main(argv) == 0
    assert holders == [os.getpid()]  # the trainer held --out while it ran
    assert lock_holder(out) is None  # and let it go


# ----------------------------------------------------------------------------- atomic checkpoint folders
def test_a_save_replaces_the_folder_and_leaves_nothing_beside_it(tmp_path):
    last = tmp_path / "last"
    with writing_folder(last) as tmp:
        assert tmp.parent == tmp_path and tmp.name == f".last.tmp-{os.getpid()}" and not last.exists()
        (tmp / "weights").write_text("1")
        (tmp / "only-in-1").write_text("x")
    assert _tree(last) == {"only-in-1": "x", "weights": "1"}
    with writing_folder(last) as tmp:
        (tmp / "weights").write_text("2")
        assert _tree(last)["weights"] == "1"  # the old one stays whole until the swap
    assert _tree(last) == {"weights": "2"}  # replaced, not merged
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last"]


def test_an_error_during_a_write_keeps_the_previous_folder(tmp_path):
    last = tmp_path / "last"
    with writing_folder(last) as tmp:
        (tmp / "weights").write_text("1")
    with pytest.raises(OSError, match="disk full"), writing_folder(last) as tmp:
        (tmp / "weights").write_text("2 (half")
        raise OSError("disk full")
    assert _tree(last) == {"weights": "1"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last"]


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
@pytest.mark.parametrize("when", ["writing", "swapping"])
def test_a_kill_during_a_write_leaves_a_whole_folder(tmp_path, when):
    """SIGKILL while the new folder is half written, or between the two renames of the swap: the next
    start (recover_run) finds the previous folder whole and removes the leftovers."""
    last = tmp_path / "last"
    with writing_folder(last) as tmp:
        (tmp / "weights").write_text("1")
    child = f"""
import os, signal, sys
import agents.checkpoints as ck
last = ck.Path(sys.argv[1])
if {when!r} == "swapping":
    real, calls = os.replace, []
    def replace(a, b):
        calls.append(a)
        if len(calls) == 2:  # the old folder is aside, the new one not yet in place
            os.kill(os.getpid(), signal.SIGKILL)
        real(a, b)
    ck.os.replace = replace
with ck.writing_folder(last) as tmp:
    (tmp / "weights").write_text("2")
    if {when!r} == "writing":
        (tmp / "more").write_text("half")
        os.kill(os.getpid(), signal.SIGKILL)
"""
    proc = subprocess.Popen([sys.executable, "-c", child, str(last)], cwd=REPO, env=ENV)
    assert proc.wait(timeout=60) == -signal.SIGKILL
    left = sorted(p.name for p in tmp_path.iterdir())
    if when == "writing":
        assert left == [f".last.tmp-{proc.pid}", "last"] and _tree(last) == {"weights": "1"}
    else:  # no last for a moment: the old one aside, the new one whole beside it
        assert left == [f".last.old-{proc.pid}", f".last.tmp-{proc.pid}"]
    assert recover_run(tmp_path) == ["last"]
    assert _tree(last) == {"weights": "1"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last"]


def test_leftovers_of_a_live_writer_are_left_alone(tmp_path):
    last, dead = tmp_path / "last", _dead_pid()
    live = os.getppid()  # alive, and not this process
    (tmp_path / f".last.tmp-{dead}").mkdir()
    (tmp_path / f".last.tmp-{live}").mkdir()
    (tmp_path / f".last.old-{dead}").mkdir()
    (tmp_path / f".last.old-{dead}" / "weights").write_text("0")
    (tmp_path / ".best.tmp-0x").mkdir()  # not a leftover name
    recover_folder(last)
    assert _tree(last) == {"weights": "0"}  # a swap cut short: the old folder is put back
    assert sorted(p.name for p in tmp_path.iterdir()) == [".best.tmp-0x", f".last.tmp-{live}", "last"]
    replace_folder(tmp_path / f".last.tmp-{live}", last)
    assert sorted(p.name for p in tmp_path.iterdir()) == [".best.tmp-0x", "last"] and not _tree(last)


def test_a_crash_while_writing_the_weights_keeps_last_loadable(tmp_path, monkeypatch):
    """The navigator trainers' writer (visitron, dagger): the weight writer fails after part of the
    new checkpoint is written; ``last`` is still the previous checkpoint, and loads."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("transformers")
    import safetensors.torch

    from agents.text import load_tokenizer, minilm_path
    from agents.visitron.model import VisitronConfig, VisitronNavigator, build_model
    from agents.visitron.train import _save

    if minilm_path() is None:
        pytest.skip("the MiniLM tokenizer package is not installed")
    torch.manual_seed(0)
    tok = load_tokenizer()
    tiny = dict(hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, decoder_hidden=32)
    model = build_model(VisitronConfig(action_embed=16, **tiny), tok)
    last = tmp_path / "run" / "last"
    _save(model, tok, last, {"iter": 1}, {"iter": 1})
    first = {k: v.clone() for k, v in model.state_dict().items()}
    with torch.no_grad():
        for p in model.parameters():
            p.add_(1.0)
    real = safetensors.torch.save_file

    def failing(tensors, filename, metadata=None):
        Path(filename).write_bytes(b"half a file")
        raise OSError("simulated crash in the weight writer")

    monkeypatch.setattr(safetensors.torch, "save_file", failing)
    with pytest.raises(OSError, match="simulated crash"):
        _save(model, tok, last, {"iter": 2}, {"iter": 2})
    monkeypatch.setattr(safetensors.torch, "save_file", real)
    assert sorted(p.name for p in last.parent.iterdir()) == ["last"]
    loaded = VisitronNavigator.from_pretrained(last)
    assert all(torch.equal(loaded.state_dict()[k], v) for k, v in first.items())
    assert json.loads((last / "config.json").read_text())["iter"] == 1
    assert torch.load(last / "trainer_state.pt", weights_only=False) == {"iter": 1}
    _save(model, tok, last, {"iter": 2}, {"iter": 2})  # a normal save replaces it
    assert json.loads((last / "config.json").read_text())["iter"] == 2
    k = next(iter(first))
    assert not torch.equal(VisitronNavigator.from_pretrained(last).state_dict()[k], first[k])
