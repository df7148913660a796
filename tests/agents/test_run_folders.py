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
    "localizer": ("agents.localizer.train", "fit", "localizer-tiny.yaml", ["--set", "real_houses=false"]),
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


# ----------------------------------------------------------------------------- files written whole, torn logs
def test_files_are_written_whole_and_a_killed_write_is_tidied(tmp_path):
    from agents.checkpoints import write_file

    cfg = write_file(tmp_path / "train_config.json", '{"lr": 1}\n')
    write_file(cfg, '{"lr": 2}\n')
    assert cfg.read_text() == '{"lr": 2}\n' and sorted(p.name for p in tmp_path.iterdir()) == [cfg.name]
    dead = _dead_pid()
    (tmp_path / f".train_config.json.tmp-{dead}").write_text('{"lr": 3')  # a write killed midway
    (tmp_path / "summary.json").write_text('{"iters": 4, "be')  # torn by an older, plain write
    assert recover_run(tmp_path) == ["train_config.json", "summary.json"]  # the leftover, the torn file
    assert sorted(p.name for p in tmp_path.iterdir()) == [cfg.name] and cfg.read_text() == '{"lr": 2}\n'


def test_a_torn_last_log_line_is_dropped_and_resumed_rows_are_not_repeated(tmp_path):
    from agents.checkpoints import append_line, repair_jsonl, trim_jsonl

    log = tmp_path / "log.jsonl"
    for step in (2, 4, 6):
        append_line(log, json.dumps({"step": step, "loss": 1.0 / step}))
    whole = log.read_text()
    log.write_text(whole + '{"step": 8, "lo')  # killed while appending a row
    assert repair_jsonl(log) and log.read_text() == whole
    assert not repair_jsonl(log)  # nothing more to mend
    log.write_text(whole + "{not json}\n")
    assert recover_run(tmp_path) == ["log.jsonl"] and log.read_text() == whole
    trim_jsonl(log, "step", 4)  # the run resumes from step 4: rows 6 come again
    assert [json.loads(x)["step"] for x in log.read_text().splitlines()] == [2, 4]


# ----------------------------------------------------------------------------- a full disk, a read-only folder
def _questioner(tmp_path: Path, steps: int = 4) -> list[str]:
    """``gameplay train questioner`` of a tiny seq2seq model on scripted dialogs (no data): 2 s."""
    keys = dict(
        d_model=32, encoder_layers=1, decoder_layers=1, attention_heads=2, ffn_dim=64,
        max_source_len=96, max_target_len=12, scripted_games="procedural:1:3", scripted_episodes=6,
        scripted_real_episodes=0, scripted_val_games="procedural:1:4", scripted_val_episodes=2,
        batch_size=4, pretrain_steps=steps, eval_every=2, threads=1,
    )  # fmt: skip
    cfg = tmp_path / "questioner.yaml"
    cfg.write_text("".join(f"{k}: {json.dumps(v)}\n" for k, v in keys.items()))
    return ["train", "questioner", "--config", str(cfg), "--out", str(tmp_path / "run")]


def _snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` but the lock (which each run rewrites with its pid)."""
    files = [p for p in sorted(folder.rglob("*")) if p.is_file() and p.name != ".lock"]
    return {str(p.relative_to(folder)): p.read_bytes() for p in files}


def _one_line(capsys) -> str:
    """The error line the command ended with (its progress lines aside); no traceback."""
    err = capsys.readouterr().err
    lines = err.replace("]gameplay ", "]\ngameplay ").splitlines()  # (after a progress bar's last draw)
    errors = [line for line in lines if line.startswith("gameplay ")]
    assert len(errors) == 1 and err.rstrip().endswith(errors[0]) and "Traceback" not in err, err[-2000:]
    return errors[0]


def test_a_full_disk_during_a_checkpoint_is_one_line_and_keeps_the_last_checkpoint(
    tmp_path, monkeypatch, capsys
):
    """ENOSPC while ``last`` is written again (flushing its files): exit status 2, one line; the
    previous ``last`` stays whole and loads, and a rerun with space again resumes from it."""
    torch = pytest.importorskip("torch")
    import errno

    import agents.checkpoints as ck
    from agents.seq2seq.model import Seq2SeqModel

    run = tmp_path / "run"
    real = ck._fsync_tree

    def full(folder):
        if Path(folder).name.startswith(".last.tmp-") and (run / "last").is_dir():
            raise OSError(errno.ENOSPC, "No space left on device", str(Path(folder) / "model.safetensors"))
        real(folder)

    monkeypatch.setattr(ck, "_fsync_tree", full)
    assert main(_questioner(tmp_path)) == 2
    line = _one_line(capsys)
    assert line.startswith("gameplay train: error: cannot write ") and "No space left on device" in line, line
    assert torch.load(run / "last" / "trainer_state.pt", weights_only=False)["step"] == 2
    Seq2SeqModel.from_pretrained(run / "last")
    assert not [p.name for p in run.iterdir() if p.name.startswith(".last.")]
    monkeypatch.setattr(ck, "_fsync_tree", real)
    assert main(_questioner(tmp_path)) == 0  # space again: it resumes at step 2 and finishes
    assert torch.load(run / "last" / "trainer_state.pt", weights_only=False)["step"] == 4


@pytest.mark.parametrize("errno_name", ["ENOSPC", "EROFS"])
def test_a_write_refused_by_the_disk_is_one_line_and_leaves_the_run_as_it_was(
    tmp_path, monkeypatch, capsys, errno_name
):
    """Any write of a finished run's rerun (its config first) on a full or read-only disk."""
    pytest.importorskip("torch")
    import errno

    import agents.checkpoints as ck

    assert main(_questioner(tmp_path, steps=2)) == 0
    run = tmp_path / "run"
    before = _snapshot(run)
    capsys.readouterr()
    code = getattr(errno, errno_name)

    def refuse(src, dst):
        raise OSError(code, os.strerror(code), str(dst))

    monkeypatch.setattr(ck.os, "replace", refuse)
    assert main(_questioner(tmp_path, steps=2)) == 2
    line = _one_line(capsys)
    assert f"cannot write {run / 'train_config.json'}: {os.strerror(code)}" in line, line
    monkeypatch.undo()
    assert _snapshot(run) == before  # nothing changed, nothing left behind


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root ignores permissions")
def test_a_read_only_run_folder_is_one_line_and_stays_readable(tmp_path, capsys):
    pytest.importorskip("torch")
    from agents.seq2seq.model import Seq2SeqModel

    assert main(_questioner(tmp_path, steps=2)) == 0
    run = tmp_path / "run"
    before = _snapshot(run)
    capsys.readouterr()
    paths = [run, *run.rglob("*")]
    modes = {p: p.stat().st_mode for p in paths}
    try:
        for p in paths:
            p.chmod(modes[p] & ~0o222)
        assert main(_questioner(tmp_path, steps=2)) == 2
        line = _one_line(capsys)
        assert "cannot write" in line and "Permission denied" in line, line
        assert _snapshot(run) == before
        Seq2SeqModel.from_pretrained(run / "best")  # what it holds stays readable
    finally:
        for p in reversed(paths):
            p.chmod(modes[p])


def test_write_failures_are_told_from_other_errors(tmp_path, monkeypatch):
    """A full disk shows as an OSError, in a writer's message (safetensors), or, where the writer says
    nothing useful (torch.save's "unexpected pos"), by a test write that fails there too."""
    import errno

    import agents.checkpoints as ck

    full = OSError(errno.ENOSPC, "No space left on device")
    assert ck.write_failure(full, tmp_path) is full
    assert ck.write_failure(OSError(errno.ENOENT, "No such file or directory"), tmp_path) is None
    said = RuntimeError("Error while serializing: I/O error: No space left on device (os error 28)")
    assert ck.write_failure(said, tmp_path).errno == errno.ENOSPC
    opaque = RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos 576 vs 534")
    assert ck.write_failure(opaque, tmp_path) is None  # the folder takes writes: another error
    assert ck.write_failure(ValueError("a bug"), tmp_path) is None
    monkeypatch.setattr(ck, "_probe", lambda folder: OSError(errno.ENOSPC, "No space left on device"))
    assert ck.write_failure(opaque, tmp_path).errno == errno.ENOSPC
    err = ck.output_error(opaque, tmp_path / "last")
    assert isinstance(err, ck.OutputError) and str(err) == (
        f"cannot write {tmp_path / 'last'}: No space left on device; what was written before is left as it was"
    )
