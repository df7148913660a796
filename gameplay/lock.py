"""One process at a time per output folder: an exclusive advisory lock on ``DIR/.lock``.

``gameplay tournament run``, ``gameplay compare-asking`` and every ``gameplay train`` hold the lock
of their ``--out`` folder while they write it, so two runs never do the same work twice: the second
one stops at once with :class:`FolderInUse` (exit status 2 on the command line), whose one-line
message names the folder and the process holding it. The lock is ``flock(2)`` on ``DIR/.lock``, which
holds the holder's pid and command line (JSON); the kernel drops it when the holder ends, however it
ends (SIGKILL included), so a killed run resumes with no stale lock to delete. The file itself stays.

Readers (``gameplay view``, ``tournament report|status``) take no lock: they may read a folder that
is being written. The lock is re-entrant within a process (``compare-asking`` holds it around the
tournament it runs). Where ``fcntl`` is missing (Windows) folders are not locked.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import shlex
import socket
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from scenarios.errors import ScenarioError

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["LOCK_NAME", "FolderInUse", "folder_lock", "lock_holder"]

LOCK_NAME = ".lock"
#: Folders this process holds: resolved path -> [file descriptor, depth of nested folder_lock calls].
_HELD: dict[str, list[int]] = {}
_MAX_COMMAND = 160


class FolderInUse(ScenarioError):
    """An output folder whose lock another live process holds; ``pid`` and ``command`` name it."""

    def __init__(self, folder: str | Path, holder: dict[str, Any] | None):
        holder = holder or {}
        self.folder = str(folder)
        self.pid = holder.get("pid")
        self.command = holder.get("command")
        who = f"process {self.pid}" if self.pid else "another process"
        if holder.get("host") and holder["host"] != socket.gethostname():
            who += f" on {holder['host']}"
        what = f" ({_shorten(str(self.command))})" if self.command else ""
        super().__init__(f"{self.folder} is in use by {who}{what}; wait for it or use another --out")


def _shorten(text: str) -> str:
    text = " ".join(text.split())  # one line
    return text if len(text) <= _MAX_COMMAND else text[: _MAX_COMMAND - 3] + "..."


def _command_line() -> str:
    argv = list(sys.argv) or ["python"]
    is_cli = argv[0].endswith(os.path.join("gameplay", "cli.py"))  # python -m gameplay.cli
    argv[0] = "gameplay" if is_cli else os.path.basename(argv[0])
    return shlex.join(argv)


def _read_info(path: Path) -> dict[str, Any] | None:
    try:
        info = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return info if isinstance(info, dict) else None


def lock_holder(folder: str | Path, wait: float = 0.5) -> dict[str, Any] | None:
    """What ``folder/.lock`` says of the live process holding the folder (pid, command, host,
    started), or None when no process holds it. ``wait``: how long to wait for a holder that has just
    taken the lock to write its details."""
    path = Path(folder).expanduser() / LOCK_NAME
    if fcntl is None or not path.is_file():
        return None
    key = str(path.parent.resolve())
    if key in _HELD:
        return _read_info(path)
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            pass  # held
        else:
            return None
    finally:
        os.close(fd)
    deadline = time.monotonic() + wait
    info = _read_info(path)
    while (info is None or "pid" not in info) and time.monotonic() < deadline:
        time.sleep(0.02)
        info = _read_info(path)
    return info or {}


@contextmanager
def folder_lock(folder: str | Path, command: str | None = None) -> Iterator[Path]:
    """Hold ``folder``'s lock (the folder is created) for the ``with`` block; yields the folder. A
    folder created here that holds nothing but the lock file at the end is removed again.

    Raises :class:`FolderInUse` at once when another live process holds it. ``command`` names the
    entry point in the lock file (default: this process's command line). Nested calls on the same
    folder in one process just enter."""
    path = Path(folder).expanduser()
    created = not path.exists()
    path.mkdir(parents=True, exist_ok=True)
    key = str(path.resolve())
    if fcntl is None:  # pragma: no cover - Windows
        yield path
        return
    if key in _HELD:
        _HELD[key][1] += 1
        try:
            yield path
        finally:
            _HELD[key][1] -= 1
        return
    fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise FolderInUse(folder, lock_holder(path)) from None
    except OSError as exc:  # a file system without locks: run unlocked, and say so
        os.close(fd)
        print(f"warning: {folder}: cannot lock {LOCK_NAME} ({exc}); running unlocked", file=sys.stderr)
        fd = -1
    if fd < 0:
        yield path
        return
    info = {
        "pid": os.getpid(),
        "command": _command_line(),
        "entry": command,
        "host": socket.gethostname(),
        "started": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    os.ftruncate(fd, 0)
    os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
    _HELD[key] = [fd, 1]
    try:
        yield path
    finally:
        del _HELD[key]
        if created:  # a run that wrote nothing (a bad config, say) leaves no folder behind
            _remove_if_only_lock(path)
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def _remove_if_only_lock(path: Path) -> None:
    try:
        if [p.name for p in path.iterdir()] == [LOCK_NAME]:
            (path / LOCK_NAME).unlink()
            path.rmdir()
    except OSError:
        pass
