"""What the fuzz tests share: a small valid corpus cut from the real data, the mutations applied to
it, and the one check every case ends with (:func:`clean_outcome`: a one-line ScenarioError that names
the file, or a result).

Mutations start from VALID documents and change them the ways a user's files go wrong: keys deleted or
renamed, values of the wrong type (None, bools, strings for numbers, lists for objects), huge numbers
(``10**400``), NaN and infinities, negative counts, truncated or emptied lists; then the bytes
themselves: a file cut short, random bytes flipped or inserted, UTF-16, Latin-1 or a UTF-8 BOM, an
empty file, random bytes only.
"""

from __future__ import annotations

import copy
import io
import json
import os
import re
import shutil
import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from dataclasses import dataclass, field
from datetime import timedelta
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from scenarios.errors import ScenarioError

REPO_ROOT = Path(__file__).resolve().parents[2]
SHARED_DATA = REPO_ROOT.parent / "shared" / "data"

#: Two small real houses that have NDH instances, R2R paths (the second) and CVDN games.
SCANS = ("GdvgFV5R1Z5", "Pm6F8kyY3z2")

#: Seconds after which one fuzz case counts as a hang (SIGALRM raises :class:`Hang`).
HANG_SECONDS = int(os.environ.get("FUZZ_HANG_SECONDS", "30"))

#: Cases run in this session, per test (printed at the end of the run by tests/fuzz/conftest.py).
CASES: dict[str, int] = {}


class Hang(BaseException):
    """A fuzz case that ran past :data:`HANG_SECONDS` (a BaseException: no reader's ``except
    Exception`` turns it into a clean error)."""


def fuzz_settings(n: int, **kw: Any) -> settings:
    """The Hypothesis settings of a fuzz test of ``n`` cases: a deadline of 10 s a case (cases take
    milliseconds; the margin is for a loaded shared machine), a hang stopped by :func:`time_limit`, no
    database written into the checkout."""
    return settings(
        max_examples=n,
        deadline=timedelta(seconds=10),
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
        **kw,
    )


def count(name: str) -> None:
    CASES[name] = CASES.get(name, 0) + 1


@contextmanager
def time_limit(seconds: int = HANG_SECONDS) -> Iterator[None]:
    """Raise :class:`Hang` in the block after ``seconds`` (main thread, POSIX; a no-op elsewhere)."""
    if not hasattr(signal, "SIGALRM"):
        yield
        return

    def on_alarm(signum, frame):
        raise Hang(f"a fuzz case ran for more than {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


# ----------------------------------------------------------------------------- the corpus
@dataclass
class Corpus:
    """The valid starting points, loaded once per session."""

    data: Path  # a data directory laid out as ../shared/data, holding only SCANS
    connectivity: dict[str, list]  # scan -> the parsed connectivity JSON
    tables: dict[str, dict]  # CVDN table file name -> the table restricted to SCANS
    ndh: list  # the NDH val_seen instances of SCANS
    r2r: list  # the R2R val_seen paths of SCANS
    splits: dict
    extra: dict[str, Any] = field(default_factory=dict)


def build_corpus(dest: Path) -> Corpus:
    """Cut the corpus out of ../shared/data into ``dest`` (a data directory of its own)."""
    src = SHARED_DATA
    conn = {}
    (dest / "matterport" / "connectivity").mkdir(parents=True)
    (dest / "cvdn").mkdir()
    (dest / "ndh").mkdir()
    (dest / "r2r").mkdir()
    for scan in SCANS:
        name = f"{scan}_connectivity.json"
        shutil.copyfile(
            src / "matterport" / "connectivity" / name, dest / "matterport" / "connectivity" / name
        )
        conn[scan] = json.loads((src / "matterport" / "connectivity" / name).read_text())
    tables = {}
    for f in ("house_region_to_panorama.json", "house_obj_regions.json", "house_target_tuple.json"):
        full = json.loads((src / "cvdn" / f).read_text())
        tables[f] = {s: full[s] for s in SCANS if s in full}
        (dest / "cvdn" / f).write_text(json.dumps(tables[f]))
    ndh = [i for i in json.loads((src / "ndh" / "val_seen.json").read_text()) if i["scan"] in SCANS]
    (dest / "ndh" / "val_seen.json").write_text(json.dumps(ndh))
    r2r = [p for p in json.loads((src / "r2r" / "R2R_val_seen.json").read_text()) if p["scan"] in SCANS]
    (dest / "r2r" / "R2R_val_seen.json").write_text(json.dumps(r2r))
    splits = json.loads((src / "splits.json").read_text())
    shutil.copyfile(src / "splits.json", dest / "splits.json")
    return Corpus(dest, conn, tables, ndh, r2r, splits)


def cvdn_dialogs(ndh: list) -> list:
    """Whole CVDN dialogs (the dataset's own format) made from the last NDH instance of each game."""
    last: dict[tuple, dict] = {}
    for inst in ndh:
        key = (inst["scan"], inst["game_idx"])
        if key not in last or len(inst["nav_history"]) > len(last[key]["nav_history"]):
            last[key] = inst
    out = []
    for inst in last.values():
        steps = (
            (inst["nav_history"] + inst["player_path"][1:]) if inst["nav_history"] else inst["player_path"]
        )
        out.append(
            {
                "idx": inst["game_idx"],
                "scan": inst["scan"],
                "target": inst["target"],
                "start_pano": dict(inst["start_pano"], pano=steps[0]),
                "nav_steps": steps,
                "dialog_history": inst["dialog_history"],
                "planner_nav_steps": inst["planner_path"],
                "end_panos": inst["end_panos"],
                "stop_history": [steps[-1], len(steps) - 1],
            }
        )
    return out


# ----------------------------------------------------------------------------- mutations
HUGE = 10**400
#: Values of the wrong type or out of every sane range.
JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, -1, -7, 10**30, HUGE, -HUGE]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([float("nan"), float("inf"), float("-inf"), -0.0, 1e308]),
    st.text(max_size=6),
    st.sampled_from(["", " ", "\x00", "é", "NaN", "1", "-1", "true", "[]", "../x", "a\nb"]),
    st.lists(st.one_of(st.integers(), st.text(max_size=3)), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)
OPS = (
    "delete",
    "replace",
    "replace",
    "rename",
    "truncate",
    "empty",
    "duplicate",
    "wrap",
    "stringify",
    "negate",
)


def paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys and indices) to a node of a JSON-like tree, the root included."""
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += paths(v, prefix + (i,))
    return out


def _get(doc: Any, path: tuple) -> Any:
    for k in path:
        doc = doc[k]
    return doc


def _set(doc: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    _get(doc, path[:-1])[path[-1]] = value
    return doc


def apply_op(doc: Any, path: tuple, op: str, junk: Any, cut: int) -> Any:
    """``doc`` (a deep copy, changed in place where it can be) with ``op`` applied at ``path``."""
    node = _get(doc, path)
    parent = _get(doc, path[:-1]) if path else None
    if op == "delete" and path:
        del parent[path[-1]]
        return doc
    if op == "rename" and path and isinstance(parent, dict):
        parent[f"{path[-1]}_x" if cut % 2 else str(path[-1]).upper() + "!"] = parent.pop(path[-1])
        return doc
    if op == "truncate" and isinstance(node, (list, str)):
        return _set(doc, path, node[: cut % (len(node) + 1)])
    if op == "empty":
        return _set(doc, path, type(node)() if isinstance(node, (list, dict, str)) else junk)
    if op == "duplicate" and path and isinstance(parent, list):
        parent.insert(path[-1], copy.deepcopy(node))
        return doc
    if op == "wrap":
        return _set(doc, path, [node] if cut % 2 else {"value": node})
    if op == "stringify":
        return _set(doc, path, json.dumps(node) if not isinstance(node, str) else node + "\u00e9")
    if op == "negate" and isinstance(node, (int, float)) and not isinstance(node, bool):
        return _set(doc, path, -node - 1 if cut % 2 else node * 10**300)
    return _set(doc, path, junk)


class Mutation:
    """A mutated file: ``doc`` (the mutated tree; None when the bytes were corrupted too), ``data``
    (the file's bytes), ``ops`` ((path, op) applied to the tree), ``corrupt`` (the byte-level change,
    "" for none)."""

    def __init__(self, doc: Any, data: bytes, ops: list[tuple[tuple, str]], corrupt: str):
        self.doc, self.data, self.ops, self.corrupt = doc, data, ops, corrupt

    def __repr__(self) -> str:  # short: failing cases print it
        head = self.data[:200]
        return f"Mutation(ops={self.ops!r}, corrupt={self.corrupt!r}, {len(self.data)} bytes: {head!r}...)"

    def _repr_pretty_(self, p, cycle) -> None:  # Hypothesis's printer
        p.text(repr(self))

    @property
    def single_tree_op(self) -> tuple[tuple, str] | None:
        """The one tree mutation when there is exactly one and the bytes are intact."""
        return self.ops[0] if len(self.ops) == 1 and not self.corrupt else None


@st.composite
def mutated_tree(draw, doc: Any, max_ops: int = 3) -> tuple[Any, list[tuple[tuple, str]]]:
    """A deep copy of ``doc`` with 1..max_ops mutations at paths chosen among its nodes (keyed nodes
    preferred: they are the fields readers check)."""
    out = copy.deepcopy(doc)
    ops = []
    for _ in range(draw(st.integers(1, max_ops))):
        every = paths(out)
        keyed = [p for p in every if p and isinstance(p[-1], str)]
        pool = keyed if keyed and draw(st.booleans()) else every
        path = draw(st.sampled_from(pool))
        op = draw(st.sampled_from(OPS))
        out = apply_op(out, path, op, draw(JUNK), draw(st.integers(0, 10**6)))
        ops.append((path, op))
    return out, ops


CORRUPTIONS = (
    "truncate",
    "flip",
    "insert",
    "utf16",
    "latin1",
    "bom",
    "empty",
    "random",
    "nul",
    "prefix",
    "digits",
)


@st.composite
def corrupted(draw, data: bytes) -> tuple[bytes, str]:
    """``data`` with one byte-level corruption."""
    how = draw(st.sampled_from(CORRUPTIONS))
    n = len(data)
    at = draw(st.integers(0, max(n - 1, 0)))
    if how == "truncate":
        return data[:at], how
    if how == "flip" and n:
        return data[:at] + bytes([data[at] ^ draw(st.integers(1, 255))]) + data[at + 1 :], how
    if how == "insert":
        return data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:], how
    if how == "utf16":
        return data.decode("utf-8", "replace").encode("utf-16"), how
    if how == "latin1":  # a non-ASCII character, written in Latin-1 (invalid UTF-8)
        text = data.decode("utf-8", "replace")
        return (text[:at] + "\u00e9" + text[at:]).encode("latin-1", "replace"), how
    if how == "bom":
        return b"\xef\xbb\xbf" + data, how
    if how == "empty":
        return b"", how
    if how == "nul":
        return data[:at] + b"\x00" + data[at:], how
    if how == "digits":  # a number of 5,000 digits (past Python's int-to-str limit)
        runs = list(re.finditer(rb"\d+", data))
        if runs:
            r = runs[at % len(runs)]
            return data[: r.start()] + b"9" * 5000 + data[r.end() :], how
        return data + b"9" * 5000, how
    if how == "prefix":
        return draw(st.sampled_from([b"\n", b" ", b"#", b"{", b"]", b"\xff"])) + data, how
    return draw(st.binary(max_size=64)), "random"


def to_json_bytes(doc: Any) -> bytes:
    return json.dumps(doc).encode()


def to_yaml_bytes(doc: Any) -> bytes:
    import yaml

    try:
        return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True).encode()
    except (yaml.YAMLError, TypeError, ValueError, OverflowError):
        return json.dumps(doc).encode()  # YAML reads JSON


@st.composite
def mutated_file(
    draw, doc: Any, dump: Callable[[Any], bytes] = to_json_bytes, max_ops: int = 3, p_corrupt: float = 0.3
) -> Mutation:
    """A mutated file of ``doc``: tree mutations (usually), byte corruption (sometimes), or both."""
    kind = draw(st.sampled_from(["tree"] * 6 + ["bytes"] * 2 + ["both"] * 2))
    ops: list = []
    out = doc
    if kind in ("tree", "both"):
        out, ops = draw(mutated_tree(doc, max_ops))
    data = dump(out)
    corrupt = ""
    if kind in ("bytes", "both"):
        data, corrupt = draw(corrupted(data))
    return Mutation(out if not corrupt else None, data, ops, corrupt)


# ----------------------------------------------------------------------------- the outcome check
def check_error(exc: BaseException, names: tuple[str, ...]) -> str:
    """A ScenarioError message: one line, naming one of ``names`` (the file). Returns the message."""
    msg = str(exc)
    assert msg.strip(), f"an empty error message ({type(exc).__name__})"
    assert len(msg.splitlines()) == 1, f"a multi-line error message: {msg!r}"
    assert "Traceback" not in msg, msg
    if names:
        assert any(n in msg for n in names), f"the error names none of {names}: {msg!r}"
    return msg


def names_a_field(msg: str, path: tuple, fields: tuple[str, ...] = ()) -> bool:
    """Whether ``msg`` names a field: a key on the mutated ``path``, a record or item of it by its
    index (``record 3``, ``index 3``, ``[3]``, ``turn 3``...), or any field name of the format."""
    keys = [str(k) for k in path if isinstance(k, str)]
    keys += [k.upper() + "!" for k in keys]  # a renamed key (apply_op's "rename")
    if any(k in msg for k in keys) or any(f in msg for f in fields):
        return True
    forms = ("record {}", "index {}", "[{}]", "turn {}", "game {}", "step {}", "prediction {}", "line {}")
    return any(f.format(i) in msg for i in path if isinstance(i, int) for f in forms)


def clean_outcome(fn: Callable[[], Any], names: tuple[str, ...] = ()) -> tuple[Any, str | None]:
    """Run ``fn`` (under :func:`time_limit`): ``(result, None)``, or ``(None, message)`` for a
    ScenarioError that is one line and names one of ``names``. Any other exception propagates (the
    fuzz case fails with its traceback)."""
    with time_limit():
        try:
            return fn(), None
        except ScenarioError as exc:
            return None, check_error(exc, names)


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """``gameplay.cli.main(argv)`` in this process: (exit status, stdout, stderr). argparse's own
    errors (SystemExit) count with their status."""
    from gameplay.cli import main

    out, err = io.StringIO(), io.StringIO()
    with time_limit(), redirect_stdout(out), redirect_stderr(err):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    return int(code), out.getvalue(), err.getvalue()


def check_cli(argv: list[str], names: tuple[str, ...] = ()) -> tuple[int, str, str]:
    """Run the CLI; exit 0 (a result), or 2 with one stderr line that names one of ``names``."""
    code, out, err = run_cli(argv)
    if code == 0:
        return code, out, err
    assert code == 2, f"exit status {code}, stderr: {err[-2000:]}"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"not one line on stderr: {err[-2000:]!r}"
    assert "Traceback" not in err
    if names:
        assert any(n in lines[0] for n in names), f"the error names none of {names}: {lines[0]!r}"
    return code, out, err


def write(path: Path, data: bytes) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


class Slots:
    """Fresh file names for the cases of one test (readers cache by path, mtime and size: a new name
    per case keeps one case's file from being taken for another's)."""

    def __init__(self, root: Path, name: str):
        self.root = root / name
        self.root.mkdir(parents=True, exist_ok=True)
        self.n = 0

    def dir(self) -> Path:
        self.n += 1
        d = self.root / f"case{self.n}"
        d.mkdir()
        return d
