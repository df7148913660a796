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
asker         ``gameplay train asker``                  ``DIR`` itself (the epoch of lowest
                                                        validation loss)
seq2seq       ``gameplay train guide|questioner``       ``DIR/best`` (lowest validation loss),
                                                        else ``DIR/last``
============  =======================================  ==========================================

Checkpoint folders are written atomically (:func:`writing_folder`): into a hidden sibling
``.NAME.tmp-PID``, which then takes the place of ``NAME`` by renames, so a run killed at any moment
(SIGKILL included) leaves either the previous ``NAME`` or the new one, whole, never half of one.
:func:`recover_run` tidies what a killed write leaves behind; trainers call it when they start.

Nothing here imports torch: it only looks at which files a folder holds, and moves folders.
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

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
    "asker": CheckpointKind("asking head", ("asker.json", "asker.safetensors"), (), "gameplay train asker"),
    "seq2seq": CheckpointKind(
        "seq2seq", ("seq2seq_config.json", "model.safetensors"), ("best", "last"), "gameplay train guide"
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


def recover_folder(path: str | Path) -> None:
    """Tidy what an interrupted write of checkpoint folder ``path`` left (see :func:`writing_folder`).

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
            shutil.rmtree(p, ignore_errors=True)


def recover_run(out: str | Path) -> list[str]:
    """:func:`recover_folder` for every checkpoint folder of run folder ``out`` that has leftovers;
    returns their names. Call it holding ``out``'s lock (no other process writes there)."""
    out = Path(out)
    if not out.is_dir():
        return []
    names = sorted({m["name"] for p in out.iterdir() if (m := _LEFTOVER.match(p.name))})
    for name in names:
        recover_folder(out / name)
    return names


def replace_folder(tmp: str | Path, path: str | Path) -> Path:
    """Put the whole folder ``tmp`` in the place of ``path`` (created or replaced) by renames: ``path``
    is renamed aside to ``.NAME.old-PID``, ``tmp`` renamed to ``path``, then the old one removed. At
    every moment either ``path`` or its ``.old`` holds a whole checkpoint."""
    tmp, path = Path(tmp), Path(path)
    old = _sibling(path, "old")
    if old.exists():
        shutil.rmtree(old)
    if path.exists():
        os.replace(path, old)
    os.replace(tmp, path)
    if old.exists():
        shutil.rmtree(old, ignore_errors=True)
    return path


@contextmanager
def writing_folder(path: str | Path) -> Iterator[Path]:
    """Write checkpoint folder ``path`` atomically: yields an empty temporary sibling
    (``.NAME.tmp-PID``) to write every file into; when the block ends normally it takes the place of
    ``path`` (:func:`replace_folder`); when it raises, it is removed and ``path`` is left as it was.
    Leftovers of earlier killed writes of ``path`` are tidied first (:func:`recover_folder`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    recover_folder(path)
    tmp = _sibling(path, "tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    replace_folder(tmp, path)
