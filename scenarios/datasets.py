"""Readers for the human data sets (NDH, CVDN dialogs, R2R) and their conversion to :class:`Game`.

Every reader validates what it reads and names the file, the record and the field at fault
(``DataFileError: <path>: instance 109 (index 3): field 'player_path' must be ...``), so a user
with a different split (NDH ``val_unseen``, the CVDN train dialogs) sees at once what is wrong.

Units: headings are radians in the files (Matterport convention) and are kept as they are. The
NDH/CVDN ``start_pano.elevation`` is stored in degrees (5.6 to 27.3 in NDH ``val_seen``; the
reference code never reads it); it is converted to radians here so that every angle in the
library is in radians.

Whole NDH games: an NDH instance is a slice of one CVDN game (the dialog up to one question, the
navigator's path so far and the next steps). :func:`reconstruct_games` puts the slices of a game
back together and checks that they agree with each other.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from scenarios.errors import DataFileError, ScenarioError
from scenarios.scene import DialogTurn, Game

__all__ = [
    "PATH_TYPES",
    "NDHInstance",
    "CVDNDialog",
    "R2RPath",
    "read_ndh",
    "read_cvdn",
    "read_r2r",
    "reconstruct_games",
    "cvdn_dialogs_to_games",
    "r2r_to_games",
    "asking_labels",
]

#: Reference paths an NDH instance can be scored against (as in the CVDN evaluation).
PATH_TYPES = ("planner_path", "player_path", "trusted_path")

#: Dialog roles in the files -> speakers in :class:`DialogTurn`.
_ROLES = {"navigator": "navigator", "oracle": "guide"}


# ----------------------------------------------------------------------------- records
@dataclass(frozen=True)
class NDHInstance:
    """One NDH instance: a game's dialog up to a question, the path so far and the next steps.

    ``nav_history`` ends at ``start_pano`` (it is empty for the instance before the first
    question); ``player_path`` is what the human navigator did next and ``planner_path`` the
    shortest-path steps shown to the guide; both start at ``start_pano``. Dialog ``nav_idx``
    values index the whole game's trajectory (see :func:`reconstruct_games`).
    """

    inst_idx: int
    game_idx: int
    scan: str
    target: str
    start_pano: str
    start_heading: float
    start_elevation: float
    nav_history: tuple[str, ...]
    dialog: tuple[DialogTurn, ...]
    player_path: tuple[str, ...]
    planner_path: tuple[str, ...]
    end_panos: tuple[str, ...]

    @property
    def trusted_path(self) -> tuple[str, ...]:
        """The CVDN "trusted" reference: the player's path when it reaches the planner's goal
        after its first node (``planner_path[-1] in player_path[1:]``), else the planner's path."""
        return self.player_path if self.planner_path[-1] in self.player_path[1:] else self.planner_path

    def reference_path(self, path_type: str) -> tuple[str, ...]:
        """The reference path named ``planner_path``, ``player_path`` or ``trusted_path``."""
        if path_type not in PATH_TYPES:
            raise ScenarioError(f"unknown path type {path_type!r}: choose one of {', '.join(PATH_TYPES)}")
        return getattr(self, path_type)


@dataclass(frozen=True)
class CVDNDialog:
    """One whole CVDN dialog (the dataset's own format, of which NDH instances are slices).

    ``nav_steps`` is every viewpoint the navigator visited, from ``start_pano``; dialog ``nav_idx``
    values index it. ``stop_history`` holds the viewpoint ids where the navigator guessed it had
    arrived (the file may give them as viewpoint ids or as indices into ``nav_steps``).
    """

    idx: int
    game_idx: int
    scan: str
    target: str
    start_pano: str
    start_heading: float
    start_elevation: float
    nav_steps: tuple[str, ...]
    dialog: tuple[DialogTurn, ...]
    planner_nav_steps: tuple[str, ...]
    end_panos: tuple[str, ...]
    stop_history: tuple[str, ...]


@dataclass(frozen=True)
class R2RPath:
    """One Room-to-Room path and its instructions (heading in radians, distance in metres)."""

    path_id: int
    scan: str
    path: tuple[str, ...]
    heading: float
    distance: float
    instructions: tuple[str, ...]


# ----------------------------------------------------------------------------- field checks
class _Record:
    """Typed access to the fields of one JSON record, raising DataFileError that names the
    file, the record and the field."""

    def __init__(self, path: str, where: str, rec: dict):
        self.path, self.where, self.rec = path, where, rec

    def fail(self, message: str) -> DataFileError:
        return DataFileError(self.path, f"{self.where}: {message}")

    def get(self, name: str) -> object:
        if name not in self.rec:
            raise self.fail(f"missing field {name!r}")
        return self.rec[name]

    def integer(self, name: str) -> int:
        v = self.get(name)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(f"field {name!r} must be an integer, got {_short(v)}")
        return v

    def text(self, name: str, allow_empty: bool = False) -> str:
        v = self.get(name)
        if not isinstance(v, str) or (not v and not allow_empty):
            raise self.fail(
                f"field {name!r} must be a {'' if allow_empty else 'non-empty '}string, got {_short(v)}"
            )
        return v

    def number(self, name: str, value: object | None = None) -> float:
        v = self.get(name) if value is None else value
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not _finite(v):
            raise self.fail(f"field {name!r} must be a finite number, got {_short(v)}")
        return float(v)

    def ids(self, name: str, allow_empty: bool = False) -> tuple[str, ...]:
        v = self.get(name)
        if (
            not isinstance(v, list)
            or (not v and not allow_empty)
            or not all(isinstance(x, str) and x for x in v)
        ):
            kind = "a list" if allow_empty else "a non-empty list"
            raise self.fail(f"field {name!r} must be {kind} of viewpoint ids")
        return tuple(v)

    def strings(self, name: str) -> tuple[str, ...]:
        v = self.get(name)
        if not isinstance(v, list) or not v or not all(isinstance(x, str) for x in v):
            raise self.fail(f"field {name!r} must be a non-empty list of strings")
        return tuple(v)

    def start_pano(self) -> tuple[str, float, float]:
        """(pano, heading radians, elevation radians) of ``start_pano``; the file's elevation is degrees."""
        sp = self.get("start_pano")
        if not isinstance(sp, dict):
            raise self.fail("field 'start_pano' must be an object {pano, heading, elevation}")
        for k in ("pano", "heading", "elevation"):
            if k not in sp:
                raise self.fail(f"field 'start_pano' is missing {k!r}")
        if not isinstance(sp["pano"], str) or not sp["pano"]:
            raise self.fail(f"field 'start_pano.pano' must be a viewpoint id, got {_short(sp['pano'])}")
        heading = self.number("start_pano.heading", sp["heading"])
        elevation = self.number("start_pano.elevation", sp["elevation"])
        return sp["pano"], heading, math.radians(elevation)

    def dialog(self, n_nodes: int | None = None) -> tuple[DialogTurn, ...]:
        """``dialog_history`` as DialogTurns; ``nav_idx`` must be in ``range(n_nodes)`` when given."""
        v = self.get("dialog_history")
        if not isinstance(v, list):
            raise self.fail("field 'dialog_history' must be a list of turns")
        turns = []
        for k, t in enumerate(v):
            at = f"field 'dialog_history' turn {k}"
            if not isinstance(t, dict):
                raise self.fail(f"{at} must be an object {{nav_idx, role, message}}")
            for f in ("nav_idx", "role", "message"):
                if f not in t:
                    raise self.fail(f"{at} is missing {f!r}")
            nav_idx, role, message = t["nav_idx"], t["role"], t["message"]
            if isinstance(nav_idx, bool) or not isinstance(nav_idx, int) or nav_idx < 0:
                raise self.fail(f"{at}: 'nav_idx' must be a non-negative integer, got {nav_idx!r}")
            if n_nodes is not None and nav_idx >= n_nodes:
                raise self.fail(f"{at}: 'nav_idx' {nav_idx} is past the last of {n_nodes} navigation steps")
            if not isinstance(role, str) or role not in _ROLES:
                raise self.fail(f"{at}: 'role' must be 'navigator' or 'oracle', got {role!r}")
            if not isinstance(message, str):
                raise self.fail(f"{at}: 'message' must be a string")
            turns.append(DialogTurn(nav_idx, _ROLES[role], message))
        return tuple(turns)


def _finite(v: int | float) -> bool:
    """A number that is a finite float (an integer too large for a float is not)."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _short(v: object) -> str:
    """``repr(v)``, cut to one readable line (a huge integer, a long string)."""
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _load_list(path: str | Path, what: str) -> tuple[str, list]:
    p = Path(path)
    if not p.is_file():
        raise DataFileError(p, "file not found")
    try:
        data = json.loads(p.read_text())
    except UnicodeDecodeError:
        raise DataFileError(p, "not a UTF-8 text file") from None
    except ValueError as exc:  # JSONDecodeError, or a number past Python's 4,300-digit limit
        raise DataFileError(p, f"not valid JSON ({exc})") from None
    if not isinstance(data, list):
        raise DataFileError(p, f"expected a JSON list of {what}, got {type(data).__name__}")
    return str(p), data


def _records(path: str, data: list, id_field: str, label: str) -> Iterable[tuple[int, _Record]]:
    """Yield (index, record accessor), the accessor naming ``<label> <id> (index k)``."""
    for k, rec in enumerate(data):
        if not isinstance(rec, dict):
            raise DataFileError(path, f"record {k}: expected an object, got {type(rec).__name__}")
        rid = rec.get(id_field)
        where = f"{label} {rid} (index {k})" if isinstance(rid, (int, str)) else f"record {k}"
        yield k, _Record(path, where, rec)


_CACHE: dict[tuple[str, str], tuple[tuple[int, int], list]] = {}


def _cached(path: str | Path, kind: str, parse) -> list:
    """Parse a file once per (resolved path, mtime, size); return a fresh list of the frozen records."""
    p = Path(path)
    try:
        st = p.resolve().stat()
    except OSError:
        raise DataFileError(p, "file not found") from None
    key, stamp = (str(p.resolve()), kind), (st.st_mtime_ns, st.st_size)
    hit = _CACHE.get(key)
    if hit is None or hit[0] != stamp:
        hit = (stamp, parse(p))
        _CACHE[key] = hit
    return list(hit[1])


# ----------------------------------------------------------------------------- readers
def read_ndh(path: str | Path) -> list[NDHInstance]:
    """Read an NDH split (``val_seen.json`` format) into validated :class:`NDHInstance` records."""
    return _cached(path, "ndh", _parse_ndh)


def _parse_ndh(path: Path) -> list[NDHInstance]:
    spath, data = _load_list(path, "NDH instances")
    out = []
    for _, r in _records(spath, data, "inst_idx", "instance"):
        pano, heading, elevation = r.start_pano()
        nav_history = r.ids("nav_history", allow_empty=True)
        player, planner = r.ids("player_path"), r.ids("planner_path")
        if player[0] != pano:
            raise r.fail(f"field 'player_path' starts at {player[0]}, not at start_pano {pano}")
        if planner[0] != pano:
            raise r.fail(f"field 'planner_path' starts at {planner[0]}, not at start_pano {pano}")
        if nav_history and nav_history[-1] != pano:
            raise r.fail(f"field 'nav_history' ends at {nav_history[-1]}, not at start_pano {pano}")
        out.append(
            NDHInstance(
                inst_idx=r.integer("inst_idx"),
                game_idx=r.integer("game_idx"),
                scan=r.text("scan"),
                target=r.text("target", allow_empty=True),
                start_pano=pano,
                start_heading=heading,
                start_elevation=elevation,
                nav_history=nav_history,
                dialog=r.dialog(max(len(nav_history), 1)),
                player_path=player,
                planner_path=planner,
                end_panos=r.ids("end_panos"),
            )
        )
    return out


def read_cvdn(path: str | Path) -> list[CVDNDialog]:
    """Read whole CVDN dialogs (the CVDN dataset README format) into :class:`CVDNDialog` records."""
    return _cached(path, "cvdn", _parse_cvdn)


def _parse_cvdn(path: Path) -> list[CVDNDialog]:
    spath, data = _load_list(path, "CVDN dialogs")
    out = []
    for _, r in _records(spath, data, "idx", "dialog"):
        idx = r.integer("idx")
        pano, heading, elevation = r.start_pano()
        steps = r.ids("nav_steps")
        if steps[0] != pano:
            raise r.fail(f"field 'nav_steps' starts at {steps[0]}, not at start_pano {pano}")
        raw_stops = r.get("stop_history")
        if not isinstance(raw_stops, list):
            raise r.fail("field 'stop_history' must be a list of viewpoint ids or nav_steps indices")
        stops = []
        for s in raw_stops:
            if isinstance(s, int) and not isinstance(s, bool):
                if not 0 <= s < len(steps):
                    raise r.fail(
                        f"field 'stop_history': index {s} is outside nav_steps (0..{len(steps) - 1})"
                    )
                stops.append(steps[s])
            elif isinstance(s, str) and s:
                stops.append(s)
            else:
                raise r.fail(
                    f"field 'stop_history': {_short(s)} is neither a viewpoint id nor a nav_steps index"
                )
        out.append(
            CVDNDialog(
                idx=idx,
                game_idx=idx,
                scan=r.text("scan"),
                target=r.text("target", allow_empty=True),
                start_pano=pano,
                start_heading=heading,
                start_elevation=elevation,
                nav_steps=steps,
                dialog=r.dialog(len(steps)),
                planner_nav_steps=r.ids("planner_nav_steps"),
                end_panos=r.ids("end_panos"),
                stop_history=tuple(stops),
            )
        )
    return out


def read_r2r(path: str | Path) -> list[R2RPath]:
    """Read an R2R split (``R2R_val_seen.json`` format) into :class:`R2RPath` records."""
    return _cached(path, "r2r", _parse_r2r)


def _parse_r2r(path: Path) -> list[R2RPath]:
    spath, data = _load_list(path, "R2R paths")
    return [
        R2RPath(
            path_id=r.integer("path_id"),
            scan=r.text("scan"),
            path=r.ids("path"),
            heading=r.number("heading"),
            distance=r.number("distance"),
            instructions=r.strings("instructions"),
        )
        for _, r in _records(spath, data, "path_id", "path")
    ]


# ----------------------------------------------------------------------------- games
def _ndh_where(inst: NDHInstance) -> str:
    return f"instance {inst.inst_idx} (scan {inst.scan}, game {inst.game_idx})"


def reconstruct_games(
    instances: Sequence[NDHInstance], source: str = "ndh", path: str | Path | None = None
) -> list[Game]:
    """Rebuild whole CVDN games from NDH instances, grouped by (scan, game_idx).

    The trajectory is the last instance's (longest ``nav_history``) ``nav_history + player_path[1:]``
    (its ``player_path`` when the history is empty); the dialog is the last instance's, which holds
    every turn up to its start. Every instance must tile that trajectory: its ``nav_history`` must
    be a prefix of it and its ``player_path`` must follow on; its dialog must be a prefix of the
    last one's, with the same target and end panoramas. ``start_heading`` is the heading of the
    first instance (shortest history): the game's start heading, except in games whose first
    question was asked at node 0 (NDH then has no empty-history instance).

    Games come out sorted by (game_idx, scan); ``game_id`` is ``ndh:<scan>:<game_idx>`` and
    ``source`` is stored in :attr:`Game.source`. A mismatch raises DataFileError naming the instance
    and ``path`` (the file the instances came from; ``source`` when not given).
    """
    where_file = str(path) if path is not None else source
    groups: dict[tuple[str, int], list[NDHInstance]] = {}
    for inst in instances:
        groups.setdefault((inst.scan, inst.game_idx), []).append(inst)
    games = []
    for (scan, game_idx), insts in sorted(groups.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        insts = sorted(insts, key=lambda i: (len(i.nav_history), i.inst_idx))
        first, last = insts[0], insts[-1]
        traj = _continued(last.nav_history, last.player_path)
        for inst in insts:
            where = _ndh_where(inst)
            n = len(inst.nav_history)
            if traj[:n] != inst.nav_history:
                raise DataFileError(
                    where_file,
                    f"{where}: 'nav_history' is not a prefix of the game's trajectory (from {_ndh_where(last)})",
                )
            tiled = _continued(inst.nav_history, inst.player_path)
            if traj[: len(tiled)] != tiled:
                raise DataFileError(
                    where_file, f"{where}: 'player_path' does not follow the game's trajectory"
                )
            if inst.dialog != last.dialog[: len(inst.dialog)]:
                raise DataFileError(
                    where_file, f"{where}: 'dialog_history' is not a prefix of {_ndh_where(last)}'s"
                )
            if inst.target != last.target or set(inst.end_panos) != set(last.end_panos):
                raise DataFileError(
                    where_file, f"{where}: target or end_panos differ from {_ndh_where(last)}'s"
                )
        games.append(
            Game(
                game_id=f"ndh:{scan}:{game_idx}",
                scan=scan,
                target=last.target,
                start=traj[0],
                end_region="",
                end_panos=last.end_panos,
                start_heading=first.start_heading,
                human_path=traj,
                dialog=last.dialog,
                source=source,
            )
        )
    return games


def _continued(history: tuple[str, ...], path: tuple[str, ...]) -> tuple[str, ...]:
    """The history followed by the path, which starts where the history ends."""
    return history + path[1:] if history else path


def cvdn_dialogs_to_games(dialogs: Iterable[CVDNDialog], source: str = "cvdn-dialog") -> list[Game]:
    """One game per whole CVDN dialog: ``game_id`` ``cvdn-dialog:<scan>:<idx>``, human_path = nav_steps."""
    return [
        Game(
            game_id=f"cvdn-dialog:{d.scan}:{d.idx}",
            scan=d.scan,
            target=d.target,
            start=d.start_pano,
            end_region="",
            end_panos=d.end_panos,
            start_heading=d.start_heading,
            human_path=d.nav_steps,
            dialog=d.dialog,
            source=source,
        )
        for d in dialogs
    ]


def r2r_to_games(paths: Iterable[R2RPath], source: str = "r2r") -> list[Game]:
    """One game per R2R path: no target, the goal is the path's last viewpoint, the instructions kept."""
    return [
        Game(
            game_id=f"r2r:{p.scan}:{p.path_id}",
            scan=p.scan,
            target="",
            start=p.path[0],
            end_region="",
            end_panos=(p.path[-1],),
            start_heading=p.heading,
            human_path=p.path,
            instructions=p.instructions,
            source=source,
        )
        for p in paths
    ]


def asking_labels(game: Game) -> list[int]:
    """ "When to ask" labels: for each node of ``human_path`` but the last (a decision point),
    1 if the navigator asked a question there, else 0. Labels are indexed by the human
    navigator's own positions, the index that dialog ``nav_idx`` uses."""
    n = max(len(game.human_path) - 1, 0)
    labels = [0] * n
    for k in game.ask_nodes:
        if k < n:
            labels[k] = 1
    return labels
