"""Game sets: one spec syntax names the games that a command plays, trains or evaluates on.

Forms (several can be joined with ``+``, e.g. ``procedural:5+ndh:ndh/val_seen.json``):

``procedural:N[:SEED]``
    N generated houses (:func:`scenarios.procedural.generate_house`), SEED 0 by default. House k
    (k = 0..N-1) is generated with seed ``SEED * 100003 + k``, so a set is the same on every
    machine, ``procedural:N:S`` is a prefix of ``procedural:M:S`` for M > N, and sets with
    different SEEDs share no house (for N up to 100003).
``cvdn`` or ``cvdn:SCAN[,SCAN...]``
    The CVDN game definitions (``cvdn/house_target_tuple.json``) of the real houses, all 83 scans
    of that table when none are named.
``ndh:FILE``
    The whole games rebuilt from an NDH split (:func:`scenarios.datasets.reconstruct_games`),
    with the human trajectories and dialogs.
``r2r:FILE``
    One game per Room-to-Room path, with its instructions.

``+`` always separates specs, so a FILE name cannot contain it.

A relative FILE is looked up in the current directory first, then under the data directory, so
``ndh:ndh/val_seen.json`` works with ``--data ../shared/data``. Sets of real houses need the data
directory (``matterport/connectivity`` and ``cvdn/``). Every game is checked against its house:
its viewpoints must be in the graph and its human path must follow edges.
"""

from __future__ import annotations

import json
import random
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from scenarios.datasets import r2r_to_games, read_ndh, read_r2r, reconstruct_games
from scenarios.errors import DataFileError, ScenarioError
from scenarios.scene import CVDN_FILES, Game, Scene, load_cvdn_tables, load_matterport_scene

__all__ = [
    "SPEC_FORMS",
    "PROCEDURAL_SEED_STRIDE",
    "GameSet",
    "parse_game_set_spec",
    "load_game_set",
    "procedural_seed",
    "split_by_house",
]

#: The valid forms, shown in every spec error.
SPEC_FORMS = "procedural:N[:SEED], cvdn, cvdn:SCAN[,SCAN...], ndh:FILE, r2r:FILE (several joined with '+')"

#: House k of ``procedural:N:SEED`` uses seed ``SEED * PROCEDURAL_SEED_STRIDE + k``.
PROCEDURAL_SEED_STRIDE = 100003

_KINDS = ("procedural", "cvdn", "ndh", "r2r")


def procedural_seed(set_seed: int, k: int) -> int:
    """The generator seed of house k of ``procedural:N:set_seed``."""
    return set_seed * PROCEDURAL_SEED_STRIDE + k


@dataclass
class GameSet:
    """The games named by a spec and the houses they are played in (``scenes`` keyed by scan)."""

    spec: str
    scenes: dict[str, Scene]
    games: list[Game] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.games)

    def __iter__(self) -> Iterator[Game]:
        return iter(self.games)

    def scene(self, game: Game) -> Scene:
        """The house a game is played in."""
        try:
            return self.scenes[game.scan]
        except KeyError:
            raise ScenarioError(
                f"game {game.game_id}: scan {game.scan!r} is not in game set {self.spec!r}"
            ) from None

    @property
    def max_degree(self) -> int:
        """The largest number of neighbours of any viewpoint over all houses (action-space size)."""
        return max((s.graph.max_degree for s in self.scenes.values()), default=0)

    def __repr__(self) -> str:
        return f"GameSet({self.spec!r}, games={len(self.games)}, scenes={len(self.scenes)})"


# ----------------------------------------------------------------------------- parsing
def _malformed(spec: str, why: str, whole: str | None = None) -> ScenarioError:
    inside = f" in {whole!r}" if whole is not None and whole != spec else ""
    return ScenarioError(f"malformed game set {spec!r}{inside}: {why}; valid forms: {SPEC_FORMS}")


def parse_game_set_spec(spec: str) -> tuple[str, tuple]:
    """Check the syntax of one spec (no ``+``) and split it into its kind and arguments.

    Returns ``("procedural", (N, SEED))``, ``("cvdn", (SCAN, ...))`` (empty: all scans),
    ``("ndh", (FILE,))`` or ``("r2r", (FILE,))``. Bad syntax raises :class:`ScenarioError` quoting
    the spec and showing the valid forms.
    """
    return _parse_one(spec, None)


def _parse_one(spec: str, whole: str | None) -> tuple[str, tuple]:
    if not isinstance(spec, str) or not spec.strip():
        raise _malformed(str(spec), "empty part between '+' signs" if whole else "empty spec", whole)
    if whole is None and "+" in spec:
        raise _malformed(spec, "one spec at a time here; load_game_set joins specs with '+'")
    s = spec.strip()
    kind, sep, rest = s.partition(":")
    if kind not in _KINDS:
        raise _malformed(spec, f"unknown kind {kind!r} (expected one of {', '.join(_KINDS)})", whole)
    if kind == "procedural":
        fields = rest.split(":") if sep else []
        if not fields or len(fields) > 2:
            raise _malformed(spec, "expected procedural:N or procedural:N:SEED", whole)
        if not _is_uint(fields[0]) or int(fields[0]) < 1:
            raise _malformed(spec, f"N must be a positive integer, got {_cut(fields[0])}", whole)
        if len(fields) == 2 and not _is_uint(fields[1]):
            raise _malformed(spec, f"SEED must be a non-negative integer, got {_cut(fields[1])}", whole)
        return kind, (int(fields[0]), int(fields[1]) if len(fields) == 2 else 0)
    if kind == "cvdn":
        if not sep:
            return kind, ()
        scans = tuple(x.strip() for x in rest.split(","))
        if not all(scans):
            raise _malformed(spec, "expected cvdn:SCAN[,SCAN...] with no empty scan name", whole)
        return kind, tuple(dict.fromkeys(scans))
    if not rest.strip():
        raise _malformed(spec, f"{kind}: needs a file, e.g. {kind}:PATH.json", whole)
    return kind, (rest.strip(),)


def _is_uint(text: str) -> bool:
    """ASCII digits, at most 18 of them (Python refuses int() of 4,300 digits and more)."""
    return text.isascii() and text.isdigit() and len(text) <= 18


def _cut(text: str) -> str:
    return repr(text) if len(text) <= 40 else repr(text[:37] + "...")


def _split_specs(spec: str) -> list[tuple[str, tuple]]:
    if not isinstance(spec, str) or not spec.strip():
        raise _malformed(str(spec), "empty spec")
    return [_parse_one(part, spec) for part in spec.split("+")]


# ----------------------------------------------------------------------------- loading
def _resolve_file(name: str, data_dir: Path | None) -> Path:
    """A relative path is looked up in the current directory, then under the data directory."""
    p = Path(name).expanduser()
    try:
        if p.is_absolute():
            if not p.is_file():
                raise DataFileError(p, "file not found")
            return p
        candidates = [Path.cwd() / p] + ([data_dir / p] if data_dir is not None else [])
        for c in candidates:
            if c.is_file():
                return c
    except (OSError, ValueError) as exc:  # a name too long, or holding a NUL byte
        raise DataFileError(
            p, f"not a readable file name ({getattr(exc, 'strerror', None) or exc})"
        ) from None
    places = " or ".join(str(c.parent) for c in candidates)
    raise DataFileError(p, f"file not found (looked in {places})")


class _Loader:
    """Loads each house once for all the parts of one spec and checks games against it."""

    def __init__(self, data_dir: Path | None):
        self.data_dir = data_dir
        self.scenes: dict[str, Scene] = {}
        self.generated: dict[int, Scene] = {}  # procedural houses by seed

    def need_data(self, kind: str) -> Path:
        if self.data_dir is None:
            raise ScenarioError(f"'{kind}' needs a data directory: pass --data DIR")
        return self.data_dir

    def real_scene(self, scan: str, game: Game | None = None) -> Scene:
        if scan not in self.scenes:
            try:
                self.scenes[scan] = load_matterport_scene(self.need_data("cvdn"), scan)
            except DataFileError as exc:
                if game is None:
                    raise
                raise DataFileError(
                    exc.path, f"{exc.detail} (needed by game {game.game_id}, scan {scan})"
                ) from None
        return self.scenes[scan]

    def check(self, game: Game, scene: Scene) -> None:
        graph = scene.graph
        named = [("start", game.start)] + [("end_panos", v) for v in game.end_panos]
        named += [(f"human_path[{k}]", v) for k, v in enumerate(game.human_path)]
        for what, v in named:
            if v not in graph:
                raise ScenarioError(
                    f"game {game.game_id}: viewpoint {v} ({what}) is not in scan {scene.name}"
                )
        path = game.human_path
        for k in range(len(path) - 1):
            if path[k] != path[k + 1] and not graph.is_adjacent(path[k], path[k + 1]):
                raise ScenarioError(
                    f"game {game.game_id}: human_path[{k}] {path[k]} -> human_path[{k + 1}] {path[k + 1]} "
                    f"is not an edge of scan {scene.name}"
                )

    def real_games(self, games: Iterable[Game]) -> list[Game]:
        out = []
        for g in games:
            self.check(g, self.real_scene(g.scan, g))
            out.append(g)
        return out

    def load(self, kind: str, args: tuple) -> list[Game]:
        if kind == "procedural":
            return self.procedural(*args)
        data_dir = self.need_data(kind)
        if kind == "cvdn":
            return self.cvdn(args, data_dir)
        path = _resolve_file(args[0], data_dir)
        if kind == "ndh":
            return self.real_games(reconstruct_games(read_ndh(path), path=path))
        return self.real_games(r2r_to_games(read_r2r(path)))

    def cvdn(self, scans: tuple[str, ...], data_dir: Path) -> list[Game]:
        table = load_cvdn_tables(data_dir)[2]
        table_path = data_dir / "cvdn" / CVDN_FILES[2]
        for scan in scans:
            if scan not in table:
                raise ScenarioError(f"cvdn:{scan}: scan {scan!r} has no CVDN games (not in {table_path})")
        games = []
        for scan in scans or tuple(table):
            scene = self.real_scene(scan)
            for g in scene.games:
                self.check(g, scene)
            games.extend(scene.games)
        return games

    def procedural(self, n: int, seed: int) -> list[Game]:
        generate = _generate_house()
        games = []
        for k in range(n):
            house_seed = procedural_seed(seed, k)
            if house_seed not in self.generated:
                self.generated[house_seed] = generate(house_seed)
            scene = self.generated[house_seed]
            if self.scenes.setdefault(scene.name, scene) is not scene:
                raise ScenarioError(
                    f"procedural house of seed {house_seed} is named {scene.name!r} like another house"
                )
            for g in scene.games:
                if g.scan != scene.name:
                    raise ScenarioError(f"game {g.game_id}: scan {g.scan!r} is not its house {scene.name!r}")
                self.check(g, scene)
            games.extend(scene.games)
        return games


def _generate_house() -> Callable[..., Scene]:
    from scenarios.procedural import generate_house  # lazy: the generator is only needed here

    return generate_house


def load_game_set(spec: str, data_dir: str | Path | None = None) -> GameSet:
    """Load the games named by ``spec`` (see the module docstring) and their houses.

    Houses are loaded once per scan for the whole spec; a game named twice (``cvdn:X+cvdn:X``) is
    kept once. Bad syntax raises :class:`ScenarioError`, a missing or malformed file
    :class:`DataFileError` naming it, a game that does not fit its house a ScenarioError naming
    the game and the viewpoint.
    """
    parts = _split_specs(spec)
    loader = _Loader(Path(data_dir).expanduser() if data_dir is not None else None)
    games: dict[str, Game] = {}
    for kind, args in parts:
        for g in loader.load(kind, args):
            games.setdefault(g.game_id, g)
    used = {g.scan for g in games.values()}
    scenes = {name: s for name, s in loader.scenes.items() if name in used}
    return GameSet(spec=spec, scenes=scenes, games=list(games.values()))


def split_by_house(games: Iterable[Game], fraction: float, seed: int = 0) -> tuple[list[Game], list[Game]]:
    """Split games into (train, held_out) by house, so that held-out houses are never trained on.

    The scans are sorted and shuffled with ``random.Random(seed)``; the first
    ``round(fraction * n_scans)`` of them (at least one when ``fraction > 0``) are held out. Games
    keep their order within each part. The split depends only on the set of scans and the seed.
    """
    if not 0.0 <= fraction <= 1.0:
        raise ScenarioError(f"held-out fraction must be in [0, 1], got {fraction}")
    games = list(games)
    scans = sorted({g.scan for g in games})
    random.Random(seed).shuffle(scans)
    n_held = min(len(scans), max(1 if fraction > 0 else 0, round(fraction * len(scans))))
    held = set(scans[:n_held])
    return [g for g in games if g.scan not in held], [g for g in games if g.scan in held]


def house_splits(data_dir: str | Path) -> dict[str, list[str]]:
    """The standard house splits of ``DATA/splits.json``: ``train``, ``val_unseen`` and ``test`` scans.

    Only ``train`` houses may be trained, tuned or selected on; the others are reserved for evaluation.
    """
    path = Path(data_dir) / "splits.json"
    if not path.is_file():
        raise DataFileError(path, "house splits not found (expected the R2R/CVDN splits.json)")
    try:
        raw = json.loads(path.read_text())
        return {k: [str(s) for s in raw[k]] for k in ("train", "val_unseen", "test")}
    except (ValueError, KeyError, TypeError):
        raise DataFileError(
            path, "expected a JSON object with 'train', 'val_unseen' and 'test' lists of scans"
        ) from None
