"""Houses: a navigation graph plus what is where (rooms, objects, what each view sees) and its games.

A :class:`Scene` is the same for real Matterport3D houses (CVDN regions and objects) and for the
procedural houses of :mod:`scenarios.procedural`. A :class:`Game` is one CVDN game definition:
target object, start viewpoint, goal region and its viewpoints, plus the human data when a game
was reconstructed from NDH/CVDN dialogs.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from scenarios.errors import DataFileError, ScenarioError
from scenarios.graph import NavGraph, load_connectivity

__all__ = [
    "N_VIEWS",
    "VIEW_HEADINGS",
    "VIEW_ELEVATIONS",
    "DialogTurn",
    "Game",
    "Scene",
    "view_index",
    "view_angles",
    "load_cvdn_tables",
    "load_matterport_scene",
    "ROOM_EVIDENCE",
    "room_type",
]

#: The 36 discretised views of a panorama: 12 headings x 3 elevations, VLN convention
#: (index = 12 * elevation_index + heading_index; elevations -30, 0, +30 degrees; headings 0, 30, ... 330).
N_VIEWS = 36
VIEW_HEADINGS = np.deg2rad(np.arange(12) * 30.0)
VIEW_ELEVATIONS = np.deg2rad(np.array([-30.0, 0.0, 30.0]))


def view_index(heading: float, elevation: float) -> int:
    """The view (0..35) whose centre is nearest the absolute (heading, elevation) in radians."""
    h = int(round((heading % (2 * math.pi)) / (math.pi / 6))) % 12
    e = 0 if elevation < -math.pi / 12 else (2 if elevation > math.pi / 12 else 1)
    return 12 * e + h


def view_angles() -> tuple[np.ndarray, np.ndarray]:
    """(heading, elevation) of each of the 36 view centres, radians, arrays of shape (36,)."""
    return np.tile(VIEW_HEADINGS, 3), np.repeat(VIEW_ELEVATIONS, 12)


@dataclass(frozen=True)
class DialogTurn:
    """One utterance. ``speaker`` is ``"navigator"`` (a question) or ``"guide"`` (an answer);
    ``nav_idx`` is the index, in the game's navigator trajectory, of the viewpoint where it was said."""

    nav_idx: int
    speaker: str
    text: str


@dataclass(frozen=True)
class Game:
    """One CVDN-style game: find the goal region that contains ``target``, starting at ``start``.

    ``human_path`` and ``dialog`` hold the human navigator's trajectory and the dialog when the game
    was reconstructed from NDH/CVDN data (empty otherwise); ``instructions`` holds R2R instructions.
    """

    game_id: str
    scan: str
    target: str
    start: str
    end_region: str
    end_panos: tuple[str, ...]
    start_heading: float = 0.0
    human_path: tuple[str, ...] = ()
    dialog: tuple[DialogTurn, ...] = ()
    instructions: tuple[str, ...] = ()
    source: str = ""

    @property
    def ask_nodes(self) -> tuple[int, ...]:
        """Indices into ``human_path`` where the navigator asked a question (sorted, unique)."""
        return tuple(sorted({t.nav_idx for t in self.dialog if t.speaker == "navigator"}))

    @property
    def hint(self) -> str:
        """The initial hint both players get, as in CVDN."""
        return f"The goal room contains a {self.target}."


@dataclass
class Scene:
    """A house: the graph, the regions (rooms), the objects, what each of the 36 views of each
    viewpoint sees, and the games defined in it.

    Attributes:
        name: scan id (real) or ``proc-<seed>`` (procedural).
        graph: the navigation graph.
        region_of: viewpoint id -> region id (viewpoints outside every region are absent).
        region_label: region id -> room name shown to agents ("kitchen"; in real houses the type that
            :func:`room_type` infers from the region's objects, else "room 7").
        region_objects: region id -> object names in it.
        view_tags: per viewpoint index, 36 tuples of object names seen in that view.
        games: the game definitions of this house.
        kind: ``"matterport"`` or ``"procedural"``.
        layout: procedural houses keep their floor plan (room rectangles) for rendering.
    """

    name: str
    graph: NavGraph
    region_of: dict[str, str]
    region_label: dict[str, str]
    region_objects: dict[str, tuple[str, ...]]
    view_tags: list[list[tuple[str, ...]]]
    games: list[Game] = field(default_factory=list)
    kind: str = "matterport"
    layout: dict | None = None

    def __post_init__(self) -> None:
        if len(self.view_tags) != len(self.graph):
            raise ScenarioError(
                f"scene {self.name}: view_tags has {len(self.view_tags)} rows, graph {len(self.graph)}"
            )

    # ---------------------------------------------------------------- rooms
    def region(self, viewpoint: str) -> str | None:
        return self.region_of.get(viewpoint)

    def room_name(self, viewpoint: str) -> str:
        """Human-readable room of a viewpoint ("kitchen", "room 7", or "hallway" when unknown)."""
        r = self.region_of.get(viewpoint)
        return self.region_label.get(r, f"room {r}") if r is not None else "unlabelled area"

    @cached_property
    def region_viewpoints(self) -> dict[str, tuple[str, ...]]:
        out: dict[str, list[str]] = {}
        for v, r in self.region_of.items():
            out.setdefault(r, []).append(v)
        return {r: tuple(vs) for r, vs in out.items()}

    # ---------------------------------------------------------------- objects
    def viewpoint_tags(self, viewpoint: str) -> tuple[str, ...]:
        """All object names seen from a viewpoint (union over its 36 views, sorted)."""
        views = self.view_tags[self.graph.idx(viewpoint)]
        return tuple(sorted({t for v in views for t in v}))

    def views_of(self, viewpoint: str) -> list[tuple[str, ...]]:
        """The 36 tuples of object names seen in each view of a viewpoint."""
        return self.view_tags[self.graph.idx(viewpoint)]

    def room_objects(self, viewpoint: str) -> tuple[str, ...]:
        r = self.region_of.get(viewpoint)
        return self.region_objects.get(r, ()) if r is not None else ()

    @cached_property
    def object_vocab(self) -> tuple[str, ...]:
        return tuple(sorted({o for objs in self.region_objects.values() for o in objs}))

    def summary(self) -> dict[str, object]:
        """A short description for demos: graph statistics, rooms, objects and games."""
        s: dict[str, object] = {"name": self.name, "kind": self.kind}
        s.update(self.graph.stats())
        s["regions"] = len(self.region_label)
        s["objects"] = len(self.object_vocab)
        s["games"] = len(self.games)
        return s


# ----------------------------------------------------------------------------- real houses
#: Objects that name a room's type on their own (CVDN's object names). A region whose objects point to
#: exactly one of these types gets its name ("through the door into the kitchen"); two types at once
#: (a bed and a stove) are no clear evidence.
ROOM_EVIDENCE: dict[str, frozenset[str]] = {
    "bathroom": frozenset({"toilet", "toiletpaper", "toiletbrush", "shampoo"}),
    "kitchen": frozenset({"stove", "fridge", "microwave", "dishwasher"}),
    "bedroom": frozenset({"bed", "nightstand"}),
    "laundry room": frozenset({"washingmachine", "clothesdryer"}),
}
#: Weaker evidence, used only when no type above is named: a sofa or a fireplace makes a living room.
_WEAK_EVIDENCE: dict[str, frozenset[str]] = {"living room": frozenset({"sofa", "fireplace"})}


def room_type(objects: tuple[str, ...] | list[str] | set[str]) -> str | None:
    """The room type that a region's objects make clear (``"bedroom"`` for a bed, ``"bathroom"`` for a
    toilet, ``"kitchen"`` for a stove...), or None when they name none or several (see
    :data:`ROOM_EVIDENCE`). CVDN knows real houses' regions only by id; people say "the kitchen"."""
    have = set(objects)
    for table in (ROOM_EVIDENCE, _WEAK_EVIDENCE):
        found = [kind for kind, evidence in table.items() if have & evidence]
        if found:
            return found[0] if len(found) == 1 else None
    return None


CVDN_FILES = ("house_region_to_panorama.json", "house_obj_regions.json", "house_target_tuple.json")


def _read_json(path: Path) -> object:
    if not path.is_file():
        raise DataFileError(path, "file not found")
    try:
        return json.loads(path.read_text())
    except UnicodeDecodeError:
        raise DataFileError(path, "not a UTF-8 text file") from None
    except ValueError as exc:  # JSONDecodeError, or a number past Python's 4,300-digit limit
        raise DataFileError(path, f"not valid JSON ({exc})") from None


_TABLE_CACHE: dict[str, tuple[dict, dict, dict]] = {}


def load_cvdn_tables(data_dir: str | Path) -> tuple[dict, dict, dict]:
    """CVDN's region->panoramas, object->regions and game-definition tables (cached per directory)."""
    cvdn = Path(data_dir) / "cvdn"
    key = str(cvdn.resolve())
    if key not in _TABLE_CACHE:
        tables = tuple(_read_json(cvdn / f) for f in CVDN_FILES)
        for f, t in zip(CVDN_FILES, tables):
            if not isinstance(t, dict):
                raise DataFileError(cvdn / f, "expected a JSON object keyed by scan")
        _TABLE_CACHE[key] = tables  # type: ignore[assignment]
    return _TABLE_CACHE[key]


def _real_view_tags(
    graph: NavGraph,
    visible: list[list[int]],
    region_of: dict[str, str],
    region_objects: dict[str, tuple[str, ...]],
) -> list[list[tuple[str, ...]]]:
    """What each view sees in a real house: its own region's objects in every horizon view, plus the
    objects of the regions of the viewpoints marked ``visible`` in the view's direction."""
    out = []
    for i, vid in enumerate(graph.ids):
        views: list[set[str]] = [set() for _ in range(N_VIEWS)]
        own = region_objects.get(region_of.get(vid, ""), ())
        for h in range(12):
            views[12 + h].update(own)
        for j in visible[i]:
            r = region_of.get(graph.ids[j])
            if r is None:
                continue
            views[view_index(float(graph.heading[i, j]), float(graph.elevation[i, j]))].update(
                region_objects.get(r, ())
            )
        out.append([tuple(sorted(v)) for v in views])
    return out


def load_matterport_scene(data_dir: str | Path, scan: str, with_games: bool = True) -> Scene:
    """A real house: ``matterport/connectivity/<scan>_connectivity.json`` plus CVDN's regions, objects
    and game definitions from ``cvdn/`` under ``data_dir``."""
    data_dir = Path(data_dir)
    graph, visible = load_connectivity(
        data_dir / "matterport" / "connectivity" / f"{scan}_connectivity.json", scan
    )
    reg2pano, obj2reg, targets = load_cvdn_tables(data_dir)
    cvdn = data_dir / "cvdn"
    region_of: dict[str, str] = {}
    for r, panos in _scan_entry(reg2pano, scan, cvdn / CVDN_FILES[0], dict).items():
        if not isinstance(panos, list) or not all(isinstance(p, str) for p in panos):
            raise DataFileError(
                cvdn / CVDN_FILES[0], f"scan {scan}, region {r}: expected a list of panoramas"
            )
        for p in panos:
            if p in graph:
                region_of[p] = str(r)
    objs: dict[str, set[str]] = {}
    for obj, regions in _scan_entry(obj2reg, scan, cvdn / CVDN_FILES[1], dict).items():
        if not isinstance(regions, list):
            raise DataFileError(
                cvdn / CVDN_FILES[1], f"scan {scan}, object {obj}: expected a list of region ids"
            )
        for r in regions:
            objs.setdefault(str(r), set()).add(obj)
    region_objects = {r: tuple(sorted(o)) for r, o in objs.items()}
    labels = {
        r: room_type(region_objects.get(r, ())) or f"room {r}"
        for r in sorted(set(region_of.values()) | set(region_objects), key=_num_key)
    }
    rows = _scan_entry(targets, scan, cvdn / CVDN_FILES[2], list)
    games = _cvdn_games(scan, rows, graph, cvdn / CVDN_FILES[2]) if with_games else []
    return Scene(
        name=scan,
        graph=graph,
        region_of=region_of,
        region_label=labels,
        region_objects=region_objects,
        view_tags=_real_view_tags(graph, visible, region_of, region_objects),
        games=games,
        kind="matterport",
    )


def _scan_entry(table: dict, scan: str, path: Path, kind: type) -> dict | list:
    """``table[scan]`` (empty when absent), which must be a JSON object (``dict``) or list."""
    entry = table.get(scan)
    if entry is None:
        return kind()
    if not isinstance(entry, kind):
        what = "an object keyed by id" if kind is dict else "a list of games"
        raise DataFileError(path, f"scan {scan}: expected {what}, got {type(entry).__name__}")
    return entry


def _num_key(r: str) -> tuple[int, str]:
    # ASCII digits only ("²".isdigit() is true, int("²") fails), and short of Python's int-to-str limit
    return (int(r), r) if r.isascii() and r.isdigit() and len(r) < 19 else (10**18, r)


def _cvdn_games(scan: str, rows: list, graph: NavGraph, path: Path) -> list[Game]:
    games = []
    for k, row in enumerate(rows):
        where = f"scan {scan}, game {k}"
        if not (isinstance(row, list) and len(row) >= 4 and isinstance(row[3], list)):
            raise DataFileError(
                path, f"{where}: expected [target, start_pano, end_region, end_panos, hop_counts]"
            )
        target, start, region, ends = str(row[0]), str(row[1]), str(row[2]), tuple(map(str, row[3]))
        for v in (start, *ends):
            if v not in graph:
                raise DataFileError(path, f"{where}: viewpoint {v} is not in the scan")
        games.append(Game(f"cvdn:{scan}:{k}", scan, target, start, region, ends, source="cvdn"))
    return games
