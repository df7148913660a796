"""The results store of a tournament: one SQLite database, ``DIR/results.sqlite``, one row per episode.

Rows are keyed by (lineup, scenario, game_id, seed) (``seed`` is the seed index, ``env_seed`` the
environment seed derived from it) and written with ``INSERT OR IGNORE`` in small transactions (WAL
journal), so a run killed at any moment loses only the episodes it had not committed yet, and a rerun
plays exactly those. The ``meta`` table holds the spec hash and text: a directory belongs to one spec.
Only one process (the runner's parent) writes: the runner holds the folder's lock (:mod:`gameplay.lock`).
"""

from __future__ import annotations

import datetime as _dt
import json
import re
import sqlite3
import subprocess
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import Any

from gameplay.tournament.spec import SpecError, TournamentSpec
from scenarios.errors import one_line

__all__ = ["ResultStore", "METRIC_COLUMNS", "KEY_COLUMNS", "DB_NAME", "code_version", "EpisodeKey"]

DB_NAME = "results.sqlite"
#: One episode: (lineup, scenario, game_id, seed index).
EpisodeKey = tuple[str, str, str, int]
KEY_COLUMNS = ("lineup", "scenario", "game_id", "seed")
#: The metrics of :class:`~gameplay.record.EpisodeRecord`, one REAL column each (others are added as met).
METRIC_COLUMNS = (
    "gp",
    "spl",
    "sr",
    "osr",
    "ndtw",
    "sdtw",
    "nav_error",
    "path_length",
    "questions",
    "steps",
    "reward",
)
_INFO_COLUMNS = (
    ("env_seed", "INTEGER"),
    ("game_index", "INTEGER"),
    ("scan", "TEXT"),
    ("navigator", "TEXT"),
    ("questioner", "TEXT"),
    ("guide", "TEXT"),
    ("asking", "TEXT"),
    ("mode", "TEXT"),
    ("terminated", "INTEGER"),
    ("truncated", "INTEGER"),
)
_TAIL_COLUMNS = (
    ("transcript", "TEXT"),
    ("record", "TEXT"),
    ("code_version", "TEXT"),
    ("spec_hash", "TEXT"),
    ("timestamp", "TEXT"),
)
_IDENT = re.compile(r"^[a-z_][a-z0-9_]*$")


@lru_cache(maxsize=1)
def code_version() -> str:
    """``gameplay.__version__``, plus ``git describe --always --dirty`` of the checkout when there is one."""
    import gameplay

    version = gameplay.__version__
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--tags"],
            cwd=Path(gameplay.__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
        if out.returncode == 0 and out.stdout.strip():
            version += f"+git.{out.stdout.strip()}"
    except (OSError, subprocess.SubprocessError):
        pass
    return version


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")


class ResultStore:
    """The SQLite store of one tournament directory.

    ``ResultStore.open(dir, spec)`` creates or reopens it for ``spec`` (refusing a directory that
    holds another spec); ``ResultStore.read(dir)`` opens an existing one for reading.
    """

    def __init__(self, path: Path, conn: sqlite3.Connection):
        self.path = path
        self.conn = conn
        self._columns = {r[1] for r in conn.execute("PRAGMA table_info(episodes)")}

    # ------------------------------------------------------------------ opening
    @classmethod
    def open(cls, out_dir: str | Path, spec: TournamentSpec) -> ResultStore:
        """Create (or resume) the store in ``out_dir`` for ``spec``; also writes ``out_dir/spec.yaml``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        conn = _connect(out / DB_NAME)
        _create(conn)
        meta = dict(conn.execute("SELECT key, value FROM meta"))
        if "spec_hash" in meta and meta["spec_hash"] != spec.hash:
            conn.close()
            raise SpecError(
                f"{out}: holds the results of another spec (hash {meta['spec_hash'][:12]}, from "
                f"{meta.get('spec_source', '?')}); {spec.source} has hash {spec.hash[:12]}. A changed spec "
                f"needs a fresh --out directory (or delete {out / DB_NAME} to start over)"
            )
        if "spec_hash" not in meta:
            with conn:
                conn.executemany(
                    "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
                    [
                        ("spec_hash", spec.hash),
                        ("spec_json", json.dumps(spec.to_dict(), sort_keys=True)),
                        ("spec_text", spec.text),
                        ("spec_source", spec.source),
                        ("spec_name", spec.name),
                        ("created", _now()),
                        ("code_version", code_version()),
                    ],
                )
        copy = out / "spec.yaml"
        if not copy.exists() and spec.text:
            tmp = out / ".spec.yaml.tmp"
            tmp.write_text(spec.text)
            tmp.replace(copy)
        return cls(out / DB_NAME, conn)

    @classmethod
    def read(cls, out_dir: str | Path) -> ResultStore:
        """Open an existing store (no spec check)."""
        path = Path(out_dir) / DB_NAME
        if not path.is_file():
            raise SpecError(
                f"{out_dir}: no tournament results here (no {DB_NAME}); run `gameplay tournament run` first"
            )
        conn = None
        try:
            conn = _connect(path)
            tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            if not {"meta", "episodes"} <= tables:
                raise SpecError(f"{path}: not a tournament results database (no meta and episodes tables)")
            check = conn.execute("PRAGMA quick_check").fetchone()
            if not check or check[0] != "ok":
                raise SpecError(f"{path}: the database is damaged ({check[0] if check else 'no answer'})")
            return cls(path, conn)
        except (sqlite3.DatabaseError, UnicodeDecodeError) as exc:  # not SQLite at all, or a damaged file
            if conn is not None:
                conn.close()
            raise SpecError(f"{path}: not a readable tournament results database ({exc})") from None
        except SpecError:
            if conn is not None:
                conn.close()
            raise

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @contextmanager
    def reading(self) -> Iterator[None]:
        """Reads of a damaged store (a page or a text that cannot be decoded) as a SpecError naming it."""
        try:
            yield
        except (sqlite3.DatabaseError, UnicodeDecodeError) as exc:
            raise SpecError(f"{self.path}: a damaged tournament results database ({one_line(exc)})") from None

    # ------------------------------------------------------------------ meta
    def meta(self) -> dict[str, str]:
        with self.reading():
            return dict(self.conn.execute("SELECT key, value FROM meta"))

    def set_meta(self, key: str, value: str) -> None:
        with self.conn:
            self.conn.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (key, value))

    def spec(self) -> TournamentSpec:
        """The spec this store was created for (from its canonical JSON)."""
        m = self.meta()
        if "spec_json" not in m:
            raise SpecError(f"{self.path}: no spec recorded in its meta table")
        try:
            spec = TournamentSpec.from_dict(
                json.loads(m["spec_json"]), name=m.get("spec_name", "tournament"),
                source=m.get("spec_source", "?"), text=m.get("spec_text", ""),
            )  # fmt: skip
            same = spec.hash == m.get("spec_hash")
        except (ValueError, KeyError, TypeError, AttributeError, OverflowError) as exc:  # not a spec's form
            raise SpecError(f"{self.path}: meta 'spec_json' is not a tournament spec ({exc!r})") from None
        if not same:  # the canonical form is hashed when the store is created
            raise SpecError(
                f"{self.path}: meta 'spec_json' does not match meta 'spec_hash' (a damaged store)"
            )
        return spec

    def plan(self) -> dict[str, dict[str, int]]:
        """The plan a run recorded (lineup -> scenario -> episodes), ``{}`` before the first run."""
        raw = self.meta().get("plan")
        if raw is None:
            return {}
        try:
            plan = json.loads(raw)
        except (TypeError, ValueError):
            plan = None
        ok = isinstance(plan, dict) and all(
            isinstance(v, dict) and all(isinstance(n, int) and not isinstance(n, bool) for n in v.values())
            for v in plan.values()
        )
        if not ok:
            raise SpecError(
                f"{self.path}: meta 'plan' is damaged; `gameplay tournament run` on the folder writes it again"
            )
        return plan

    # ------------------------------------------------------------------ rows
    def done_keys(self) -> set[EpisodeKey]:
        return {
            (a, b, c, int(d))
            for a, b, c, d in self.conn.execute("SELECT lineup, scenario, game_id, seed FROM episodes")
        }

    def count(self) -> int:
        return int(self.conn.execute("SELECT COUNT(*) FROM episodes").fetchone()[0])

    def add(self, rows: Iterable[Mapping[str, Any]], spec_hash: str) -> int:
        """Insert episode rows (dicts from the runner) in one transaction; returns how many were new."""
        rows = list(rows)
        if not rows:
            return 0
        self._ensure_metric_columns(rows)
        now, version = _now(), code_version()
        cols = [c for c in self._column_order()]
        sql = f"INSERT OR IGNORE INTO episodes ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})"
        values = []
        for r in rows:
            full = {
                **r.get("metrics", {}),
                **r,
                "code_version": version,
                "spec_hash": spec_hash,
                "timestamp": now,
            }
            values.append([full.get(c) for c in cols])
        with self.conn:
            before = self.conn.total_changes
            self.conn.executemany(sql, values)
            return self.conn.total_changes - before

    def rows(self, columns: Iterable[str] | None = None) -> list[dict[str, Any]]:
        """Every row as a dict (all columns by default), in key order."""
        cols = list(columns) if columns is not None else self._column_order()
        with self.reading():
            cur = self.conn.execute(
                f"SELECT {', '.join(cols)} FROM episodes ORDER BY lineup, scenario, game_id, seed"
            )
            return [dict(zip(cols, r)) for r in cur]

    def metric_columns(self) -> list[str]:
        """The metric columns present (the standard ones first)."""
        extra = sorted(
            self._columns
            - set(KEY_COLUMNS)
            - {c for c, _ in _INFO_COLUMNS + _TAIL_COLUMNS}
            - set(METRIC_COLUMNS)
        )
        return list(METRIC_COLUMNS) + extra

    # ------------------------------------------------------------------ internals
    def _column_order(self) -> list[str]:
        return (
            list(KEY_COLUMNS)
            + [c for c, _ in _INFO_COLUMNS]
            + self.metric_columns()
            + [c for c, _ in _TAIL_COLUMNS]
        )

    def _ensure_metric_columns(self, rows: list[Mapping[str, Any]]) -> None:
        new = sorted({k for r in rows for k in r.get("metrics", {})} - self._columns)
        for name in new:
            if not _IDENT.match(name):
                continue  # kept in the record JSON only
            with self.conn:
                self.conn.execute(f"ALTER TABLE episodes ADD COLUMN {name} REAL")
            self._columns.add(name)


def _connect(path: Path) -> sqlite3.Connection:
    conn = sqlite3.connect(path, timeout=30.0)
    conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("PRAGMA synchronous=NORMAL")  # in WAL: durable across process kills, atomic always
    return conn


def _create(conn: sqlite3.Connection) -> None:
    cols = [f"{c} TEXT NOT NULL" if c != "seed" else "seed INTEGER NOT NULL" for c in KEY_COLUMNS]
    cols += [f"{c} {t}" for c, t in _INFO_COLUMNS]
    cols += [f"{c} REAL" for c in METRIC_COLUMNS]
    cols += [f"{c} {t}" for c, t in _TAIL_COLUMNS]
    with conn:
        conn.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)")
        conn.execute(
            f"CREATE TABLE IF NOT EXISTS episodes ({', '.join(cols)}, PRIMARY KEY ({', '.join(KEY_COLUMNS)}))"
        )
