"""Killed trainers resume: every ``gameplay train KIND`` runs in another process and is killed with
SIGKILL, at random moments of its run and while it writes a checkpoint folder (the moment a
``.NAME.tmp-PID`` folder appears in ``--out`` once it holds a resumable state); rerunning the same
command on the same ``--out`` then finishes the run, the run folder loads as a checkpoint, no leftover
of a killed write stays, every log line is whole, and, where the trainer is deterministic, every saved
tensor (weights, optimizer and trainer state, random state) and every log row (timings aside) equals
that of an uninterrupted run.

The normal suite kills each trainer once, during a checkpoint write, in a fork of the test process (so
that torch is not imported again); the ``slow`` profile runs ``python -m gameplay.cli`` as a user does
and kills each trainer five times, at random moments, during checkpoint writes and during writes of
single files, before the resume. ``finetune`` is resumed by its old name, ``gameplay``.

Every trainer is deterministic across a resume (its random state is saved with ``last``), unless
its config sets ``time_limit_min`` (it then stops on wall-clock time).
"""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import tqdm

torch = pytest.importorskip("torch")

from agents.checkpoints import resolve_checkpoint  # noqa: E402
from gameplay.cli import main as cli  # noqa: E402
from gameplay.lock import lock_holder  # noqa: E402

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
#: No tqdm monitor thread in this process: a fork must not inherit a lock that thread holds.
tqdm.tqdm.monitor_interval = 0

REPO = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(REPO), "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
#: What a checkpoint write in progress looks like in ``--out`` (agents.checkpoints.writing_folder).
WRITING = re.compile(r"^\.(?P<name>.+)\.tmp-(?P<pid>\d+)$")
LEFTOVER = re.compile(r"^\..+\.(tmp|old)-\d+$")

NAV = dict(
    hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, decoder_hidden=64, action_embed=16
)
S2S = dict(d_model=32, encoder_layers=1, decoder_layers=1, attention_heads=2, ffn_dim=64)
S2S_DATA = dict(
    S2S, max_source_len=96, max_target_len=12, scripted_games="procedural:1:3", scripted_episodes=6,
    scripted_real_episodes=0, scripted_val_games="procedural:1:4", scripted_val_episodes=2, r2r=[],
    batch_size=4, threads=1, time_limit_min=0,
)  # fmt: skip


@dataclass
class Trainer:
    """A tiny run of one trainer: its config (YAML keys), what it needs, where its checkpoints are."""

    config: dict[str, Any]
    checkpoint: str  # the kind its run folder loads as (agents.checkpoints.KINDS)
    folders: tuple[str, ...]  # the checkpoint folders compared with an uninterrupted run
    needs: tuple[str, ...] = ()  # navigator, guide, data, ndh
    slow: dict[str, Any] = field(default_factory=dict)  # config changes of the slow profile (longer runs)
    state: str = "last/trainer_state.pt"  # what a rerun resumes from ("" = it starts over)
    files: bool = True  # it writes files whole (agents.checkpoints.write_file), not only folders
    deterministic: bool = True


TRAINERS: dict[str, Trainer] = {
    "navigator": Trainer(
        dict(
            NAV,
            ndh="{ndh}",
            iters=6,
            batch_size=4,
            val_every=2,
            r2r="",
            procedural_houses=1,
            procedural_weight=0.3,
            max_steps=6,
            train_max_steps=8,
            threads=1,
            time_limit_min=0,
        ),
        "navigator",
        ("best", "last"),
        ("data", "ndh"),
        dict(iters=24),
        files=False,  # agents/visitron/train.py writes its config and summary plainly
    ),
    "dagger": Trainer(
        dict(
            NAV,
            procedural_games="procedural:2:1",
            real_houses=False,
            val_games="procedural:1:91",
            rounds=4,
            episodes_per_round=4,
            batch_envs=4,
            updates_per_round=2,
            batch_size=8,
            val_every=2,
            game_max_steps=8,
            threads=1,
            time_limit_min=0,
        ),
        "navigator",
        ("best", "last"),
        (),
        dict(rounds=10),
    ),
    "pretrain": Trainer(
        dict(
            NAV,
            ndh="{ndh}",
            r2r="",
            procedural_houses=1,
            iters=6,
            batch_size=8,
            eval_every=2,
            threads=1,
            max_text_tokens=48,
            max_tag_tokens=24,
            eval_batches=1,
            time_limit_min=0,
        ),
        "encoder",
        ("encoder", "last"),
        ("data", "ndh"),
        dict(iters=20),
    ),
    "asker": Trainer(
        dict(
            ndh="{ndh}",
            oracle_procedural_houses=1,
            oracle_ndh_train=False,
            oracle_drivers="oracle",
            max_steps=8,
            epochs=6,
            threads=1,
        ),
        "asker",
        ("head",),
        ("navigator", "data", "ndh"),
        dict(epochs=40),
        state="",
    ),
    "asker-search": Trainer(
        dict(
            games="procedural:3:5",
            val_games="procedural:1:9",
            iterations=4,
            population=3,
            elite=1,
            games_per_iteration=3,
            max_steps=8,
            rollout_batch=4,
            target_questions=0.0,
            threads=1,
        ),
        "asker",
        ("head",),
        ("navigator",),
        dict(iterations=12),
        state="search.json",
    ),
    "guide": Trainer(
        dict(S2S_DATA, role="guide", ndh=["{ndh}"], pretrain_steps=4, finetune_steps=4, eval_every=2),
        "seq2seq",
        ("best", "last", "pretrained"),
        ("data", "ndh"),
        dict(pretrain_steps=10, finetune_steps=10),
    ),
    "questioner": Trainer(
        dict(S2S_DATA, role="questioner", ndh=["{ndh}"], pretrain_steps=4, finetune_steps=4, eval_every=2),
        "seq2seq",
        ("best", "last", "pretrained"),
        ("data", "ndh"),
        dict(pretrain_steps=10, finetune_steps=10),
    ),
    "guide-listener": Trainer(
        dict(style="scripted", steps=4, eval_every=2, batch_size=2, samples=2, val_inputs=4, threads=1),
        "seq2seq",
        ("best", "last"),
        ("guide",),
        dict(steps=12),
    ),
    "localizer": Trainer(
        dict(
            procedural_games="procedural:2:1",
            real_houses=False,
            val_games="procedural:1:91",
            val_ask_every=[4],
            rounds=4,
            episodes_per_round=4,
            batch_envs=4,
            updates_per_round=2,
            batch_size=8,
            val_every=2,
            dim=8,
            hidden=8,
            tag_buckets=64,
            threads=1,
            time_limit_min=0,
        ),
        "localizer",
        ("best", "last"),
        (),
        dict(rounds=12),
    ),
    "finetune": Trainer(
        dict(
            train_games="procedural:1:7",
            eval_games="procedural:1:7",
            iters=4,
            batch_size=4,
            eval_every=2,
            max_steps=6,
            threads=1,
            time_limit_min=0,
        ),
        "navigator",
        ("best", "last"),
        ("navigator",),
        dict(iters=12),
    ),
}


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def models(tmp_path_factory) -> dict[str, Path]:
    """What the tiny runs start from: a random navigator, a tiny guide run (scripted dialogs)."""
    from agents.text import load_tokenizer, minilm_path
    from agents.visitron.model import VisitronConfig, build_model

    if minilm_path() is None:
        pytest.skip("the MiniLM tokenizer package is not installed")
    root = tmp_path_factory.mktemp("models")
    tok = load_tokenizer()
    torch.manual_seed(0)
    nav = build_model(VisitronConfig(action_space="viewpoint", **NAV), tok).save_pretrained(root / "nav", tok)
    guide = root / "guide"
    cfg = _write_config(
        root / "guide.yaml", dict(S2S_DATA, role="guide", ndh=[], pretrain_steps=2, eval_every=2)
    )
    assert cli(["train", "guide", "--config", str(cfg), "--out", str(guide)]) == 0
    return {"navigator": nav, "guide": guide}


@pytest.fixture(scope="module")
def real_data(tmp_path_factory, data_dir) -> dict[str, Path]:
    """The data directory and a small NDH file of it (4 houses: 2 train, 1 validation, 1 test)."""
    raw = json.loads((data_dir / "ndh" / "val_seen.json").read_text())
    scans = sorted({r["scan"] for r in raw})[:4]
    ndh = tmp_path_factory.mktemp("ndh") / "ndh_small.json"
    ndh.write_text(json.dumps([r for r in raw if r["scan"] in scans]))
    return {"ndh": ndh, "data": data_dir}


@pytest.fixture
def inputs(kind, request, models) -> dict[str, Path]:
    """What trainer ``kind`` reads (the real data only for those that need it)."""
    return {**models, **(request.getfixturevalue("real_data") if "data" in TRAINERS[kind].needs else {})}


def _write_config(path: Path, keys: dict[str, Any]) -> Path:
    path.write_text("".join(f"{k}: {json.dumps(v)}\n" for k, v in keys.items()))
    return path


def _argv(kind: str, config: Path, out: Path, inputs: dict[str, Path]) -> list[str]:
    argv = ["train", kind, "--config", str(config), "--out", str(out)]
    needs = TRAINERS[kind].needs
    if "navigator" in needs:
        argv += ["--navigator", str(inputs["navigator"])]
    if "guide" in needs:
        argv += ["--guide", str(inputs["guide"])]
    elif kind == "finetune":
        argv += ["--guide", "template"]
    if "data" in needs:
        argv += ["--data", str(inputs["data"])]
    return argv


def _config(kind: str, root: Path, inputs: dict[str, Path], slow: bool) -> Path:
    t = TRAINERS[kind]
    keys = {**t.config, **(t.slow if slow else {})}
    text = json.dumps(keys).replace('"{ndh}"', json.dumps(str(inputs.get("ndh", ""))))
    return _write_config(root / f"{kind}.yaml", json.loads(text))


# ----------------------------------------------------------------------------- killing
def _writing(out: Path, pid: int, state: str, folder: bool) -> bool:
    """True while process ``pid`` writes a checkpoint folder (``folder``; else a file written whole,
    agents.checkpoints.write_file) in ``out`` holding a resumable ``state``."""
    try:
        writing = any(
            (m := WRITING.match(p.name)) and int(m["pid"]) == pid and p.is_dir() == folder
            for p in os.scandir(out)
        )
    except FileNotFoundError:
        return False
    return writing and (not state or (out / state).exists())


def _started(out: Path, pid: int) -> bool:
    """True once process ``pid`` holds ``out`` (the trainer has started: torch is imported)."""
    return (lock_holder(out, wait=0.0) or {}).get("pid") == pid


class _Run:
    """``gameplay ARGV`` in another process: ``python -m gameplay.cli`` (as a user runs it), or, with
    ``fork``, a fork of this one (torch already imported: a second instead of five to start)."""

    def __init__(self, argv: list[str], log: Path, fork: bool):
        self.log, self.returncode = log, None
        if not fork:
            cmd = [sys.executable, "-m", "gameplay.cli", *argv]
            with open(log, "wb") as err:
                self.proc = subprocess.Popen(cmd, cwd=REPO, env=ENV, stdout=subprocess.DEVNULL, stderr=err)
            self.pid = self.proc.pid
            return
        self.proc = None
        self.pid = os.fork()
        if self.pid == 0:  # the child: run the command, never return into pytest
            code = 1
            try:
                fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
                os.dup2(fd, 2)
                os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
                torch.set_num_threads(1)  # no thread pool inherited half-made
                code = cli(argv)
            except BaseException:
                import traceback

                traceback.print_exc()
            finally:
                os._exit(code)

    def poll(self) -> int | None:
        if self.proc is not None:
            self.returncode = self.proc.poll()
        elif self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def kill(self) -> None:
        if self.poll() is None:
            os.kill(self.pid, signal.SIGKILL)
            while self.poll() is None:
                time.sleep(0.01)


def run_and_kill(
    argv: list[str], out: Path, when: str, delay: float, state: str = "", fork: bool = False,
    timeout: float = 240.0,
) -> str:  # fmt: skip
    """Run ``gameplay ARGV`` in another process (:class:`_Run`) and SIGKILL it: ``when`` = "write" the
    moment it writes a checkpoint folder while ``out`` holds a resumable ``state`` (a later checkpoint,
    so that the rerun resumes rather than starts over), "file" the moment it writes a file whole (its
    config, a log, a search state, a cache), "random" ``delay`` seconds after it took ``out``'s lock.
    Returns what happened: "killed at write", "killed at file", "killed at random" or "finished" (it
    ended before the moment came)."""
    log = out.parent / f"{out.name}.stderr"
    proc = _Run(argv, log, fork)
    deadline = time.monotonic() + timeout
    t_start = None
    try:
        while proc.poll() is None:
            if time.monotonic() > deadline:
                raise AssertionError(f"{argv[:2]} ran past {timeout} s")
            if when in ("write", "file") and _writing(out, proc.pid, state, folder=when == "write"):
                break
            if when == "random":
                if t_start is None and _started(out, proc.pid):
                    t_start = time.monotonic()
                if t_start is not None and time.monotonic() - t_start >= delay:
                    break
            time.sleep(0.001 if when != "random" else 0.01)
        else:
            err = log.read_text(errors="replace")
            assert proc.returncode == 0, f"{argv[:2]} failed ({proc.returncode}):\n{err[-3000:]}"
            return "finished"
        proc.kill()
        assert proc.returncode == -signal.SIGKILL, proc.returncode
        return f"killed at {when}"
    finally:
        proc.kill()


# ----------------------------------------------------------------------------- checks
def _tensors(obj: Any, prefix: str = "") -> dict[str, torch.Tensor]:
    """Every tensor in a nested state (dicts, lists), by its path."""
    if isinstance(obj, torch.Tensor):
        return {prefix: obj}
    items = obj.items() if isinstance(obj, dict) else enumerate(obj) if isinstance(obj, (list, tuple)) else ()
    out: dict[str, torch.Tensor] = {}
    for k, v in items:
        out.update(_tensors(v, f"{prefix}/{k}"))
    return out


def saved_tensors(folder: Path) -> dict[str, torch.Tensor]:
    """Every tensor a checkpoint folder holds: its ``*.safetensors`` files (sub-folders too) and the
    trainer state (``trainer_state.pt``: optimizer, random states, model for the pre-trainer)."""
    from safetensors.torch import load_file

    out: dict[str, torch.Tensor] = {}
    for f in sorted(folder.rglob("*.safetensors")):
        out.update({f"{f.relative_to(folder)}:{k}": v for k, v in load_file(str(f)).items()})
    for f in sorted(folder.rglob("*.pt")):
        out.update(_tensors(torch.load(f, weights_only=False), f"{f.relative_to(folder)}:"))
    return out


def assert_same_tensors(a: Path, b: Path) -> int:
    """The checkpoint folders ``a`` and ``b`` hold the same tensors, bit for bit; returns how many."""
    ta, tb = saved_tensors(a), saved_tensors(b)
    assert ta, f"{a}: no tensors"
    assert sorted(ta) == sorted(tb), f"{a} and {b} hold different tensors"
    differ = [k for k in ta if ta[k].dtype != tb[k].dtype or not torch.equal(ta[k], tb[k])]
    assert not differ, (
        f"{a.name}: {len(differ)} of {len(ta)} tensors differ from the uninterrupted run: {differ[:5]}"
    )
    return len(ta)


def assert_loads(kind: str, out: Path) -> None:
    """The run folder loads as the checkpoint its trainer makes, and nothing of a killed write is left."""
    ckpt = resolve_checkpoint(out, TRAINERS[kind].checkpoint)
    if TRAINERS[kind].checkpoint == "navigator":
        from agents.visitron.model import VisitronNavigator

        VisitronNavigator.from_pretrained(ckpt)
    elif TRAINERS[kind].checkpoint == "seq2seq":
        from agents.seq2seq.model import Seq2SeqModel

        Seq2SeqModel.from_pretrained(ckpt)
    elif TRAINERS[kind].checkpoint == "asker":
        from agents.asking.head import load_asker

        load_asker(out)
    elif TRAINERS[kind].checkpoint == "localizer":
        from agents.localizer.model import LocalizerModel

        LocalizerModel.from_pretrained(ckpt)
    else:
        from agents.text import load_tokenizer
        from agents.visitron.model import VisitronConfig, build_model

        build_model(VisitronConfig(**NAV, init=str(out)), load_tokenizer())
    left = [p.name for p in out.rglob("*") if LEFTOVER.match(p.name)]
    assert not left, f"{out}: leftovers of killed writes after the resume: {left}"
    for log in out.glob("*.jsonl"):
        for line in log.read_text().splitlines():
            json.loads(line)  # every line whole


def kill_and_resume(kind: str, tmp_path: Path, inputs: dict[str, Path], kills: list[tuple[str, float]],
                    slow: bool = False, fork: bool = False) -> list[str]:  # fmt: skip
    """An uninterrupted run, and a run killed at ``kills`` ((when, delay as a share of the uninterrupted
    run's time) each, see :func:`run_and_kill`) then resumed to the end; checks that it loads and, for
    a deterministic trainer, that its checkpoints and log equal the uninterrupted run's. Returns what
    each kill did."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    cfg = _config(kind, tmp_path, inputs, slow)
    ref, out = tmp_path / "uninterrupted", tmp_path / "killed"
    t0 = time.monotonic()
    assert cli(_argv(kind, cfg, ref, inputs)) == 0
    took = time.monotonic() - t0
    happened = []
    for when, delay in kills:
        state = TRAINERS[kind].state
        argv = _argv(kind, cfg, out, inputs)
        happened.append(run_and_kill(argv, out, when, delay * took, state, fork))
    resume = _argv(kind, cfg, out, inputs)
    if kind == "finetune":
        resume[1] = "gameplay"  # its old name: the same trainer
    assert cli(resume) == 0
    assert_loads(kind, out)
    if TRAINERS[kind].deterministic:
        for name in TRAINERS[kind].folders:
            assert (ref / name).is_dir() and (out / name).is_dir(), name
            assert_same_tensors(ref / name, out / name)
        assert _log(out) == _log(ref)  # every row once, with the same figures
    return happened


#: Log fields that time the run (they differ between any two runs).
TIMING = ("elapsed_s", "seconds", "rollout_share")


def _log(out: Path) -> list[dict[str, Any]]:
    path = out / "log.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines()] if path.is_file() else []
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


@pytest.mark.parametrize("kind", sorted(TRAINERS))
def test_a_trainer_killed_during_a_checkpoint_write_resumes_to_the_same_weights(kind, tmp_path, inputs):
    for attempt in range(3):  # (a write that came and went between two looks: again, from the start)
        happened = kill_and_resume(kind, tmp_path / str(attempt), inputs, [("write", 0.0)], fork=True)
        if happened != ["finished"]:
            break
    assert happened == ["killed at write"], happened


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(TRAINERS))
def test_a_trainer_killed_five_times_resumes_to_the_same_weights(kind, tmp_path, inputs):
    rng = random.Random(f"kills-{kind}")
    file = "file" if TRAINERS[kind].files else "random"
    kills = [(when, rng.uniform(0.05, 0.6)) for when in ("write", "random", file, "random", "write")]
    happened = kill_and_resume(kind, tmp_path, inputs, kills, slow=True)
    print(f"{kind}: {happened}")
    assert happened.count("finished") <= 1, happened  # the runs are long enough for the kills to land
