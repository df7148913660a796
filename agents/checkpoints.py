"""One rule for where a checkpoint is: a checkpoint folder itself, or a training run's ``--out`` folder.

Every trainer writes its run into ``--out DIR``; wherever a checkpoint is taken (``--checkpoint DIR``,
``visitron:DIR``, ``learned:DIR``, ``seq2seq:DIR``, ``--navigator DIR``, ``init=DIR``) the run folder
loads as the checkpoint the trainer chose, and the folders inside it stay addressable
(``DIR/best``, ``DIR/last``):

============  =======================================  ==========================================
kind          trained by                               ``DIR`` is
============  =======================================  ==========================================
navigator     ``gameplay train navigator``, ``gameplay  ``DIR/best`` (best validation GP), else
              train finetune``                          ``DIR/last``
encoder       ``gameplay train pretrain``               ``DIR/encoder`` (the last step)
asker         ``gameplay train asker``, ``gameplay train  ``DIR/head`` (the epoch of lowest
              asker-search``                            validation loss; the searched head), else
                                                        ``DIR`` itself (runs of earlier releases)
seq2seq       ``gameplay train guide|questioner``       ``DIR/best`` (lowest validation loss),
                                                        else ``DIR/last``
localizer     ``gameplay train localizer``              ``DIR/best`` (lowest validation LE), else
                                                        ``DIR/last``
============  =======================================  ==========================================

Checkpoint folders are written atomically (:func:`writing_folder`): into a hidden sibling
``.NAME.tmp-PID``, whose files are flushed to the disk (``fsync``) before it takes the place of
``NAME`` by renames, so a run killed at any moment (SIGKILL included) leaves either the previous
``NAME`` or the new one, whole, never half of one. Single files that a run rereads (its config, its
search state) are written the same way (:func:`write_file`), and log lines are appended whole
(:func:`append_line`). :func:`recover_run` tidies what a killed write leaves behind (half-written
folders and files, a torn last line of a ``*.jsonl`` log, a torn ``*.json`` file); trainers call it
when they start (:func:`agents.config.claim_out`).

A write that fails for want of space or permission (a full disk, a quota, a read-only folder) is an
:class:`OutputError`: one line, exit status 2 on the command line, and what was written before stays
as it was (:func:`write_failure` tells such a failure from other errors, also where the writer hides
the ``OSError``: torch's ``RuntimeError``, safetensors' ``SafetensorError``).

Nothing here imports torch: it only looks at which files a folder holds, and moves folders.
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

from scenarios.errors import ScenarioError

__all__ = [
    "CheckpointKind",
    "KINDS",
    "WrongCheckpointError",
    "resolve_checkpoint",
    "checkpoint_kind",
    "writing_folder",
    "replace_folder",
    "recover_folder",
    "recover_run",
    "OutputError",
    "write_failure",
    "output_error",
    "write_file",
    "append_line",
    "repair_jsonl",
    "trim_jsonl",
]


@dataclass(frozen=True)
class CheckpointKind:
    """What a checkpoint of one kind holds, and where a training run keeps it."""

    name: str
    "how messages call it"
    files: tuple[str, ...]
    "files that a checkpoint folder of this kind holds"
    run_order: tuple[str, ...]
    "the folders of a training run, in order of preference, that hold the run's checkpoint"
    trainer: str
    "the command that trains one"


KINDS: dict[str, CheckpointKind] = {
    "navigator": CheckpointKind(
        "VISITRON navigator",
        ("config.json", "model.safetensors"),
        ("best", "last"),
        "gameplay train navigator`, `gameplay train dagger` or `gameplay train finetune",
    ),
    "encoder": CheckpointKind(
        "pre-trained encoder (BERT)", ("config.json",), ("encoder",), "gameplay train pretrain"
    ),
    "asker": CheckpointKind(
        "asking head", ("asker.json", "asker.safetensors"), ("head",), "gameplay train asker"
    ),
    "seq2seq": CheckpointKind(
        "seq2seq", ("seq2seq_config.json", "model.safetensors"), ("best", "last"), "gameplay train guide"
    ),
    "localizer": CheckpointKind(
        "learned localizer",
        ("localizer_config.json", "model.safetensors"),
        ("best", "last"),
        "gameplay train localizer",
    ),
}


class WrongCheckpointError(ScenarioError):
    """A folder that is neither a checkpoint of the kind asked for nor a training run holding one."""


def _a(name: str) -> str:
    return ("an " if name[:1] in "aeiou" else "a ") + name


def _holds(folder: Path, kind: CheckpointKind) -> bool:
    return all((folder / f).is_file() for f in kind.files)


def _is_navigator(folder: Path) -> bool:
    """A VISITRON checkpoint, told from a BERT encoder folder (same file names) by its config."""
    import json

    try:
        info = json.loads((folder / "config.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(info, dict) and isinstance(info.get("config"), dict)


def _matches(folder: Path, kind: str) -> bool:
    if not _holds(folder, KINDS[kind]):
        return False
    if kind in ("navigator", "encoder"):  # both hold a config.json
        return _is_navigator(folder) == (kind == "navigator")
    return True


def checkpoint_kind(folder: str | Path) -> str | None:
    """The kind of checkpoint ``folder`` is, or holds as a training run; None when it is neither."""
    p = Path(folder).expanduser()
    for name, kind in KINDS.items():
        if _matches(p, name) or any(_matches(p / sub, name) for sub in kind.run_order):
            return name
    return None


def resolve_checkpoint(path: str | Path, kind: str) -> Path:
    """The checkpoint folder of kind ``kind`` that ``path`` names: ``path`` itself when it is one, else
    the training run's choice inside it (the table above). A folder of another kind, or none, is a
    :class:`WrongCheckpointError` that says what it is and which command trains the kind asked for."""
    if kind not in KINDS:
        raise ValueError(f"unknown checkpoint kind {kind!r}; kinds: {sorted(KINDS)}")
    want = KINDS[kind]
    p = Path(path).expanduser()
    if _matches(p, kind):
        return p
    for sub in want.run_order:
        if _matches(p / sub, kind):
            return p / sub
    if not p.exists():
        raise WrongCheckpointError(f"{p}: no such {want.name} checkpoint (the folder does not exist)")
    other = checkpoint_kind(p)
    where = " or a training run holding one (" + ", ".join(f"{s}/" for s in want.run_order) + ")"
    what = f"it holds {_a(KINDS[other].name)} checkpoint" if other else "it holds none"
    raise WrongCheckpointError(
        f"{p}: not {_a(want.name)} checkpoint{where if want.run_order else ''}; {what}. Train one with "
        f"`{want.trainer}`"
    )


# ----------------------------------------------------------------------------- atomic writes
#: ``.NAME.tmp-PID`` (a folder being written) and ``.NAME.old-PID`` (the folder it replaces, while the
#: two swap): what a killed write can leave beside ``NAME``.
_LEFTOVER = re.compile(r"^\.(?P<name>.+)\.(?P<kind>tmp|old)-(?P<pid>\d+)$")


def _sibling(path: Path, kind: str, pid: int | None = None) -> Path:
    return path.with_name(f".{path.name}.{kind}-{os.getpid() if pid is None else pid}")


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return False  # this process is not writing it now: a leftover of an earlier call
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # PermissionError: someone else's live process
        return True
    return True


def _leftovers(path: Path) -> list[tuple[Path, str, int]]:
    """(folder, "tmp" or "old", pid) of every leftover of writes of ``path``."""
    if not path.parent.is_dir():
        return []
    found = []
    for p in path.parent.iterdir():
        m = _LEFTOVER.match(p.name)
        if m and m["name"] == path.name:
            found.append((p, m["kind"], int(m["pid"])))
    return found


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p, ignore_errors=True)
    else:
        try:
            p.unlink()
        except OSError:
            pass


def recover_folder(path: str | Path) -> None:
    """Tidy what an interrupted write of checkpoint folder (or file) ``path`` left (see
    :func:`writing_folder`, :func:`write_file`).

    A kill between the two renames of a swap leaves no ``path`` but a whole ``.NAME.old-PID``: it is
    renamed back (the previous checkpoint, consistent with its trainer state). Every other leftover
    of a process that is no longer alive (a half-written ``.NAME.tmp-PID``) is removed."""
    path = Path(path)
    stale = [(p, kind) for p, kind, pid in _leftovers(path) if not _alive(pid)]
    olds = sorted((p for p, kind in stale if kind == "old"), key=lambda p: p.stat().st_mtime)
    if olds and not path.exists():
        os.replace(olds.pop(), path)
    for p, _ in stale:
        if p.exists():
            _remove(p)


def recover_run(out: str | Path) -> list[str]:
    """Tidy run folder ``out`` after a kill: :func:`recover_folder` for every checkpoint folder (or
    file) with leftovers of a write, :func:`repair_jsonl` for every ``*.jsonl`` log, and a ``*.json``
    file that a killed write left torn (it does not parse) is removed (each is rewritten whole by the
    run that wrote it). Returns the names of what it mended. Call it holding ``out``'s lock (no other
    process writes there)."""
    out = Path(out)
    if not out.is_dir():
        return []
    names = sorted({m["name"] for p in out.iterdir() if (m := _LEFTOVER.match(p.name))})
    for name in names:
        recover_folder(out / name)
    for log in sorted(out.glob("*.jsonl")):
        if repair_jsonl(log):
            names.append(log.name)
    for f in sorted(out.glob("*.json")):
        try:
            json.loads(f.read_bytes())
        except ValueError:  # torn (a write killed midway): whoever wrote it writes it again
            print(f"warning: {f}: removed a torn file (a write was killed midway)", file=sys.stderr)
            _remove(f)
            names.append(f.name)
        except OSError:
            pass
    return names


def _fsync_dir(folder: Path) -> None:
    """Make the names in ``folder`` (a rename, a new file) durable; a no-op where directories cannot
    be opened (Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.EBADF, errno.ENOTSUP):  # fsync unsupported for dirs
            raise
    finally:
        os.close(fd)


def _fsync_tree(folder: Path) -> None:
    """Flush every file under ``folder`` and the folders themselves to the disk."""
    for root, _dirs, files in os.walk(folder):
        for name in files:
            p = os.path.join(root, name)
            if os.path.islink(p):
                continue
            fd = os.open(p, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        _fsync_dir(Path(root))


def replace_folder(tmp: str | Path, path: str | Path) -> Path:
    """Put the whole folder ``tmp`` in the place of ``path`` (created or replaced) by renames: ``path``
    is renamed aside to ``.NAME.old-PID``, ``tmp`` renamed to ``path``, then the old one removed. At
    every moment either ``path`` or its ``.old`` holds a whole checkpoint; the files of ``tmp`` are on
    the disk before the renames, and the renames before this returns."""
    tmp, path = Path(tmp), Path(path)
    _fsync_tree(tmp)
    old = _sibling(path, "old")
    if old.exists():
        shutil.rmtree(old)
    if path.exists():
        os.replace(path, old)
    os.replace(tmp, path)
    _fsync_dir(path.parent)
    if old.exists():
        shutil.rmtree(old, ignore_errors=True)
    return path


@contextmanager
def writing_folder(path: str | Path) -> Iterator[Path]:
    """Write checkpoint folder ``path`` atomically: yields an empty temporary sibling
    (``.NAME.tmp-PID``) to write every file into; when the block ends normally it takes the place of
    ``path`` (:func:`replace_folder`); when it raises, it is removed and ``path`` is left as it was.
    Leftovers of earlier killed writes of ``path`` are tidied first (:func:`recover_folder`).

    A write that fails for want of space or permission is an :class:`OutputError` (one line)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        recover_folder(path)
        tmp = _sibling(path, "tmp")
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
    except OSError as exc:
        _raise_for(exc, path)
    try:
        yield tmp
        replace_folder(tmp, path)
    except BaseException as exc:
        failure = output_error(exc, path) if isinstance(exc, Exception) else None
        shutil.rmtree(tmp, ignore_errors=True)
        if failure is not None and failure is not exc:
            raise failure from exc
        raise


# ----------------------------------------------------------------------------- single files
def write_file(path: str | Path, data: str | bytes) -> Path:
    """Write file ``path`` atomically: ``data`` goes to a hidden sibling ``.NAME.tmp-PID``, flushed to
    the disk, which then takes the place of ``path`` by one rename; a kill leaves the old file or the
    new one. A failure for want of space or permission is an :class:`OutputError`."""
    path = Path(path)
    tmp = _sibling(path, "tmp")
    raw = data.encode() if isinstance(data, str) else bytes(data)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as f:
            f.write(raw)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except OSError as exc:
        _remove(tmp)
        _raise_for(exc, path)
    return path


def append_line(path: str | Path, line: str) -> None:
    """Append one line (a JSONL row) to ``path`` in one write, flushed to the disk: a kill leaves the
    line whole or torn at the end of the file, which :func:`repair_jsonl` drops."""
    path = Path(path)
    try:
        with open(path, "ab") as f:
            f.write(line.rstrip("\n").encode() + b"\n")
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        _raise_for(exc, path)


def repair_jsonl(path: str | Path) -> bool:
    """Drop the torn end of JSONL file ``path`` (what a kill in the middle of appending a row leaves:
    a last line without its newline, or one that does not parse); True when it changed the file."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError:
        return False
    keep = raw if raw.endswith(b"\n") or not raw else raw[: raw.rfind(b"\n") + 1]
    lines = keep.splitlines(keepends=True)
    while lines:
        try:
            json.loads(lines[-1])
            break
        except ValueError:
            if lines[-1].strip():
                lines.pop()
            else:
                break
    keep = b"".join(lines)
    if keep == raw:
        return False
    print(f"warning: {path}: dropped a torn last line (a write was killed midway)", file=sys.stderr)
    write_file(path, keep)
    return True


def trim_jsonl(path: str | Path, key: str, upto: float) -> None:
    """Keep the rows of JSONL log ``path`` whose ``key`` is at most ``upto`` (rows without it too):
    a resumed run drops the rows that a killed run logged after its last checkpoint, which it logs
    again as it redoes that work."""
    path = Path(path)
    if not path.is_file():
        return
    lines = path.read_text().splitlines(keepends=True)
    kept = []
    for line in lines:
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if not isinstance(row, dict) or not isinstance(row.get(key), (int, float)) or row[key] <= upto:
            kept.append(line if line.endswith("\n") else line + "\n")
    if kept != lines:
        write_file(path, "".join(kept))


# ----------------------------------------------------------------------------- failed writes
#: errno values of a write that fails for want of space or permission (not of a bug or bad input).
RESOURCE_ERRNOS = frozenset(
    getattr(errno, name)
    for name in ("ENOSPC", "EDQUOT", "EFBIG", "EROFS", "EACCES", "EPERM")
    if hasattr(errno, name)
)
#: ... whose system message is unambiguous in another error's text.
_SAID = frozenset(
    getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EFBIG", "EROFS", "EACCES") if hasattr(errno, n)
)
_PROBE_BYTES = 1 << 16


class OutputError(ScenarioError):
    """An output that could not be written: a full disk, a quota, a read-only or forbidden folder.
    ``path`` is what was being written; what was written before it stays as it was."""

    def __init__(self, path: str | Path, cause: OSError):
        self.path = str(path)
        self.cause = cause
        what = cause.strerror or str(cause) or type(cause).__name__
        culprit = f" ({cause.filename})" if cause.filename and str(cause.filename) != self.path else ""
        super().__init__(
            f"cannot write {self.path}: {what}{culprit}; what was written before is left as it was"
        )


def _probe(folder: Path) -> OSError | None:
    """What a small write (created, written, flushed, removed) into ``folder`` raises now, or None."""
    probe = folder / f".write-probe-{os.getpid()}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        try:
            os.write(fd, b"\0" * _PROBE_BYTES)
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        return OSError(exc.errno, exc.strerror)  # the folder's state, not the probe's own name
    finally:
        try:
            probe.unlink()
        except OSError:
            pass
    return None


def write_failure(exc: BaseException, folder: str | Path) -> OSError | None:
    """The ``OSError`` of a full disk, a quota or a read-only or forbidden folder behind ``exc``, an
    error raised while writing into ``folder``; None when ``exc`` is something else. Writers that hide
    the ``OSError`` (``torch.save`` raises a ``RuntimeError``, safetensors a ``SafetensorError``) are
    told apart by the system's message in theirs, else by what a small test write into ``folder``
    raises right away."""
    if isinstance(exc, ScenarioError) or not isinstance(exc, Exception):
        return None
    if isinstance(exc, OSError):
        return exc if exc.errno in RESOURCE_ERRNOS else None
    cause = exc.__cause__ or exc.__context__
    if isinstance(cause, OSError) and cause.errno in RESOURCE_ERRNOS:
        return cause
    said = str(exc)  # safetensors: "... I/O error: No space left on device (os error 28)"
    for code in sorted(RESOURCE_ERRNOS):
        if f"(os error {code})" in said or (code in _SAID and os.strerror(code) in said):
            return OSError(code, os.strerror(code))
    folder = Path(folder)
    while not folder.is_dir() and folder.parent != folder:
        folder = folder.parent
    found = _probe(folder)
    return found if found is not None and found.errno in RESOURCE_ERRNOS else None


def output_error(
    exc: BaseException, path: str | Path, folder: str | Path | None = None
) -> ScenarioError | None:
    """``exc`` as the one-line error of writing ``path``: itself when it already is a ScenarioError
    (an :class:`OutputError` of a nested write), an :class:`OutputError` when it is a write failure
    (:func:`write_failure`, probed in ``folder``, by default the one that holds ``path``), else None."""
    if isinstance(exc, ScenarioError):
        return exc
    cause = write_failure(exc, Path(path).parent if folder is None else folder)
    return OutputError(path, cause) if cause is not None else None


def _raise_for(exc: BaseException, path: str | Path) -> NoReturn:
    """Raise ``exc``, as an :class:`OutputError` when it is a failed write of ``path``."""
    failure = output_error(exc, path)
    if failure is None or failure is exc:
        raise exc
    raise failure from exc
