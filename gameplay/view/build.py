"""Build the static viewer site from a records folder (``play --out``) or a tournament directory.

Layout of the site (``OUT``)::

    index.html  episode.html  viewer.js  viewer.css   the pages (package data, copied as they are)
    data/index.js          VIEW.put("index", {...}): lineups, leaderboard, the episode table
    data/house/<h>.js      one house: viewpoints, edges, floors, rooms (loaded on demand)
    data/ep/<k>.js         one (scenario, game, seed) group: the episodes of every lineup on it
    plots/*.png            the tournament report's plots, when it has been written

Episode ``i`` of the site is row ``i`` of the index's table; ``episode.html#e=i`` shows it and
``episode.html#e=i&vs=j`` shows two episodes of the same group side by side.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from gameplay.record import EpisodeRecord
from gameplay.tournament.report import LEADERBOARD_METRICS
from gameplay.view.house import house_data
from scenarios.errors import DataFileError, ScenarioError
from scenarios.scene import Game, Scene

__all__ = ["ViewError", "SiteSummary", "build_site", "house_data", "read_data", "ASSETS", "TABLE_METRICS"]

#: The page files copied from the package into every site.
ASSETS = ("index.html", "episode.html", "viewer.js", "viewer.css")
#: (metric, title, higher is better) for the leaderboard and the episode table: the report's, and NE.
TABLE_METRICS: tuple[tuple[str, str, bool], ...] = (
    *LEADERBOARD_METRICS[:4],
    ("nav_error", "NE (m)", False),
    *LEADERBOARD_METRICS[4:],
)
_END = {"running": 0, "stopped": 1, "truncated": 2}


class ViewError(ScenarioError):
    """Input the viewer cannot use (not a records folder, a house it cannot find); names the path."""


@dataclass
class SiteSummary:
    """What :func:`build_site` wrote."""

    index: Path
    kind: str  # "tournament" or "records"
    episodes: int
    houses: int
    groups: int
    bytes: int


@dataclass
class _Episode:
    lineup: str
    scenario: str
    seed: int
    record: EpisodeRecord
    lookahead: int


@dataclass
class _Source:
    kind: str
    title: str
    path: Path
    episodes: list[_Episode]
    lineups: list[dict[str, Any]]  # name, agents, and metrics {m: {mean, lo, hi}}, in rank order
    games: dict[str, tuple[Game, Scene]]
    plots: list[Path]
    notes: list[str]


# ----------------------------------------------------------------------------- entry point
def build_site(
    records: str | Path,
    out: str | Path,
    data_dir: str | Path | None = None,
    games: str | None = None,
    lookahead: int = 5,
) -> SiteSummary:
    """Write the viewer for ``records`` (a ``play --out`` folder, its ``records.jsonl``, or a tournament
    directory) into ``out``; returns where its index is.

    ``data_dir`` is needed for real houses; ``games`` (a game-set spec) names the games when they cannot
    be found from the records alone (NDH/R2R games); ``lookahead`` is the guide's look-ahead of records
    folders (tournaments know theirs).
    """
    src = _read_source(Path(records), data_dir, games, lookahead)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ViewError(f"{out}: --out must be a directory")
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("data", "plots"):
        if (out / stale).is_dir() and (out / "data" / "index.js").is_file():
            shutil.rmtree(out / stale)
    static = resources.files("gameplay.view") / "static"
    for name in ASSETS:
        (out / name).write_bytes((static / name).read_bytes())
    plots = []
    if src.plots:
        (out / "plots").mkdir(exist_ok=True)
        for p in src.plots:
            shutil.copyfile(p, out / "plots" / p.name)
            plots.append(p.name)
    written = _write_data(src, out / "data", plots)
    total = written + sum(f.stat().st_size for f in out.glob("*") if f.is_file())
    total += sum(f.stat().st_size for f in (out / "plots").glob("*")) if plots else 0
    return SiteSummary(
        index=out / "index.html",
        kind=src.kind,
        episodes=len(src.episodes),
        houses=len({s.name for _, s in src.games.values()}),
        groups=len({(e.scenario, e.record.game_id, e.seed) for e in src.episodes}),
        bytes=total,
    )


# ----------------------------------------------------------------------------- reading
def _read_source(path: Path, data_dir: str | Path | None, games: str | None, lookahead: int) -> _Source:
    if not path.exists():
        raise ViewError(f"{path}: no such file or directory")
    if path.is_dir() and (path / "results.sqlite").is_file():
        return _read_tournament(path, data_dir, games)
    jsonl = path / "records.jsonl" if path.is_dir() else path
    if not jsonl.is_file():
        raise ViewError(
            f"{path}: not a records folder (no records.jsonl, as `gameplay play --out` writes) "
            "nor a tournament directory (no results.sqlite)"
        )
    return _read_records(jsonl, data_dir, games, lookahead)


def _parse_record(text: str, where: Path, line: str) -> EpisodeRecord:
    try:
        d = json.loads(text)
    except ValueError as exc:  # JSONDecodeError, or a number past Python's 4,300-digit limit
        raise DataFileError(where, f"{line}: not valid JSON ({exc})") from None
    if not isinstance(d, dict) or not isinstance(d.get("trajectory"), list) or not d["trajectory"]:
        raise DataFileError(where, f"{line}: not an episode record (no trajectory)")
    _check_fields(d, where, line)
    try:
        return EpisodeRecord.from_dict(d)
    except TypeError as exc:
        raise DataFileError(where, f"{line}: not an episode record ({exc})") from None


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    """A finite number (an integer too large for a float is not)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


#: field -> (check, what it must be) of the fields of an episode record that the viewer reads
_RECORD_CHECKS: dict[str, tuple[Any, str]] = {
    "game_id": (lambda v: isinstance(v, str) and v, "a non-empty string"),
    "scan": (lambda v: isinstance(v, str) and v, "a non-empty string"),
    "target": (lambda v: isinstance(v, str), "a string"),
    "seed": (lambda v: v is None or (_is_int(v) and abs(v) < 2**63), "an integer or null"),
    "trajectory": (lambda v: all(isinstance(x, str) and x for x in v), "a list of viewpoint ids"),
    "transcript": (
        lambda v: (
            isinstance(v, list)
            and all(
                isinstance(u, dict)
                and set(u) == {"step", "speaker", "text"}
                and _is_int(u["step"])
                and u["step"] >= 0
                and isinstance(u["speaker"], str)
                and isinstance(u["text"], str)
                for u in v
            )
        ),
        "a list of {step, speaker, text} utterances (step an integer >= 0)",
    ),
    "ask_steps": (
        lambda v: isinstance(v, list) and all(_is_int(x) and x >= 0 for x in v),
        "a list of integers >= 0",
    ),
    "metrics": (
        lambda v: isinstance(v, dict) and all(isinstance(k, str) and _is_number(x) for k, x in v.items()),
        "an object of finite numbers",
    ),
    "terminated": (lambda v: isinstance(v, bool), "true or false"),
    "truncated": (lambda v: isinstance(v, bool), "true or false"),
    "lineup": (
        lambda v: isinstance(v, dict) and all(x is None or isinstance(x, str) for x in v.values()),
        "an object of agent names",
    ),
}


def _check_fields(d: dict, where: Path, line: str) -> None:
    """Each field of a record present in ``d`` has the type the viewer reads (DataFileError naming it)."""
    for name, (check, what) in _RECORD_CHECKS.items():
        if name in d and not check(d[name]):
            raise DataFileError(where, f"{line}: field {name!r} must be {what}")


def _check_trajectories(
    episodes: Sequence[tuple[str, EpisodeRecord]], games: dict[str, tuple[Game, Scene]], where: Path
) -> None:
    """Every viewpoint of every episode is in its game's house (DataFileError naming the episode)."""
    for line, rec in episodes:
        graph = games[rec.game_id][1].graph
        for k, v in enumerate(rec.trajectory):
            if v not in graph:
                raise DataFileError(
                    where, f"{line}: field 'trajectory' step {k}: viewpoint {v} is not in house {graph.name}"
                )


def _read_records(jsonl: Path, data_dir: str | Path | None, games: str | None, lookahead: int) -> _Source:
    try:
        lines = jsonl.read_text().splitlines()
    except UnicodeDecodeError:
        raise DataFileError(jsonl, "not a UTF-8 text file") from None
    numbered = [
        (f"line {n}", _parse_record(text, jsonl, f"line {n}"))
        for n, text in enumerate(lines, 1)
        if text.strip()
    ]
    recs = [r for _, r in numbered]
    if not recs:
        raise DataFileError(jsonl, "no episode records")
    folder = jsonl.parent.name or "records"
    scenario = games or "records"
    eps = [
        _Episode(_lineup_label(r.lineup) or folder, scenario, int(r.seed or 0), r, lookahead) for r in recs
    ]
    lineups = [
        {"name": n, **_agents_of(eps, n), **_means(eps, n)} for n in dict.fromkeys(e.lineup for e in eps)
    ]
    found = _find_games(recs, jsonl, data_dir, games)
    _check_trajectories(numbered, found, jsonl)
    return _Source(
        kind="records",
        title=f"records: {jsonl.parent}",
        path=jsonl,
        episodes=eps,
        lineups=lineups,
        games=found,
        plots=[],
        notes=["intervals: 95% bootstrap over episodes"],
    )


def _lineup_label(lineup: dict[str, str]) -> str:
    return " ".join(f"{k}={v}" for k, v in sorted(lineup.items()) if v) if lineup else ""


def _agents_of(eps: Sequence[_Episode], name: str) -> dict[str, Any]:
    lu = next((e.record.lineup for e in eps if e.lineup == name and e.record.lineup), {})
    return {k: lu.get(k) for k in ("navigator", "questioner", "guide", "asking")}


def _means(eps: Sequence[_Episode], name: str) -> dict[str, Any]:
    from gameplay.tournament.stats import bootstrap_ci

    mine = [e.record.metrics for e in eps if e.lineup == name]
    metrics = {}
    for m, _, _ in TABLE_METRICS:
        vals = [float(x[m]) for x in mine if m in x]
        iv = bootstrap_ci(vals, n_resamples=1000, seed=0) if vals else None
        metrics[m] = _interval(iv.to_dict() if iv else None)
    return {
        "games": len({e.record.game_id for e in eps if e.lineup == name}),
        "episodes": len(mine),
        "metrics": metrics,
    }


def _interval(d: dict[str, Any] | None) -> dict[str, float | None]:
    def num(v: Any) -> float | None:
        return None if v is None or (isinstance(v, float) and math.isnan(v)) else round(float(v), 4)

    d = d or {}
    return {"mean": num(d.get("mean")), "lo": num(d.get("lo")), "hi": num(d.get("hi"))}


def _read_tournament(path: Path, data_dir: str | Path | None, games: str | None) -> _Source:
    from gameplay.tournament import ResultStore, build_report

    with ResultStore.read(path) as store:
        spec = store.spec()
        rows = store.rows(["lineup", "scenario", "game_id", "seed", "record"])
    db = path / "results.sqlite"
    if not rows:
        raise ViewError(f"{db}: no episodes stored yet; run `gameplay tournament run` first")
    rep = _written_report(path / "report.json", len(rows), spec.hash)
    notes = []
    if rep is None:
        rep = build_report(path)
        rep["plots"] = []
        notes.append("plots: run `gameplay tournament report` to add them")
    look = {lu.name: int(lu.rules.get("lookahead", 5)) for lu in spec.lineups}
    numbered = [
        (where, _parse_record(r["record"] or "", db, where))
        for r in rows
        for where in [f"episode {r['lineup']}/{r['game_id']}/seed {r['seed']}"]
    ]
    eps = [
        _Episode(r["lineup"], r["scenario"], int(r["seed"]), rec, look.get(r["lineup"], 5))
        for r, (_, rec) in zip(rows, numbered)
    ]
    by_name = {x["name"]: x for x in rep["lineups"]}
    lineups = []
    for name in [n for n in rep["order"] if n in by_name] + [n for n in by_name if n not in rep["order"]]:
        x = by_name[name]
        lineups.append(
            {
                "name": name,
                **{
                    k: x.get(k)
                    for k in ("navigator", "questioner", "guide", "asking", "mode", "trained_with")
                },
                "games": x.get("games"),
                "episodes": x.get("episodes"),
                "metrics": {m: _interval(x["metrics"].get(m)) for m, _, _ in TABLE_METRICS},
            }
        )
    for name in dict.fromkeys(e.lineup for e in eps):
        if name not in by_name:
            lineups.append({"name": name, **_agents_of(eps, name), **_means(eps, name)})
    data = data_dir if data_dir is not None else spec.data
    found: dict[str, tuple[Game, Scene]] = {}
    specs = [games] if games else list(spec.scenarios)
    for s in specs:
        found.update(_games_of_set(s, data))
    missing = sorted({e.record.game_id for e in eps} - set(found))
    if missing:
        raise ViewError(f"{db}: game {missing[0]} is in none of the scenarios {', '.join(specs)}")
    _check_trajectories(numbered, found, db)
    ci = rep.get("bootstrap", {})
    notes.insert(
        0,
        f"intervals: {int(ci.get('level', 0.95) * 100)}% bootstrap over games ({ci.get('resamples', '?')} resamples)",
    )
    return _Source(
        kind="tournament",
        title=f"tournament: {rep.get('name', spec.name)}",
        path=path,
        episodes=eps,
        lineups=lineups,
        games=found,
        plots=[path / p for p in rep.get("plots", []) if (path / p).is_file()],
        notes=notes,
    )


def _written_report(path: Path, stored: int, spec_hash: str) -> dict[str, Any] | None:
    """``report.json`` as `gameplay tournament report` wrote it, when it is of these results (the same
    spec and episode count) and whole; None otherwise (the report is then built again)."""
    try:
        rep = json.loads(path.read_text())
    except (OSError, ValueError):  # missing, not UTF-8, not JSON
        return None
    if not isinstance(rep, dict) or rep.get("spec_hash") != spec_hash:
        return None
    episodes, lineups, order = rep.get("episodes"), rep.get("lineups"), rep.get("order")
    if not isinstance(episodes, dict) or episodes.get("stored") != stored or not isinstance(order, list):
        return None
    if not isinstance(rep.get("bootstrap", {}), dict) or not isinstance(rep.get("plots", []), list):
        return None
    ok = isinstance(lineups, list) and all(
        isinstance(x, dict) and isinstance(x.get("name"), str) and isinstance(x.get("metrics"), dict)
        for x in lineups
    )
    return rep if ok else None


def _games_of_set(spec: str, data_dir: str | Path | None) -> dict[str, tuple[Game, Scene]]:
    from scenarios.sets import load_game_set

    gs = load_game_set(spec, data_dir)
    return {g.game_id: (g, gs.scene(g)) for g in gs.games}


def _find_games(
    recs: Iterable[EpisodeRecord], where: Path, data_dir: str | Path | None, games: str | None
) -> dict[str, tuple[Game, Scene]]:
    """The game and house of every record: from ``games`` when given, else from the scan names
    (``proc-<seed>`` houses are generated again; real houses are read from ``data_dir``)."""
    recs = list(recs)
    if games:
        found = _games_of_set(games, data_dir)
    else:
        found, scenes = {}, {}
        for r in recs:
            if r.game_id in found:
                continue
            if r.scan not in scenes:
                scenes[r.scan] = _scene_of_scan(r.scan, where, data_dir)
            for g in scenes[r.scan].games:
                found[g.game_id] = (g, scenes[r.scan])
    for r in recs:
        if r.game_id not in found:
            raise ViewError(
                f"{where}: game {r.game_id} (house {r.scan}) is not a game of its house; "
                "name its game set with --games SPEC (e.g. ndh:FILE)"
            )
    return found


def _scene_of_scan(scan: str, where: Path, data_dir: str | Path | None) -> Scene:
    if scan.startswith("proc-") and scan[5:].isascii() and scan[5:].isdigit() and len(scan) < 24:
        from scenarios.procedural import generate_house

        return generate_house(int(scan[5:]))
    if data_dir is None:
        raise ViewError(f"{where}: house {scan} is a real house: pass --data DIR")
    from scenarios.scene import load_matterport_scene

    return load_matterport_scene(data_dir, scan)


# ----------------------------------------------------------------------------- houses
def _step_positions(rec: EpisodeRecord, steps: Sequence[int]) -> tuple[list[int], bool]:
    """The trajectory position at each of ``steps`` (navigation steps). Exact when the record has one
    position per navigation step (viewpoint selection); spread evenly over the path otherwise
    (turn-based records keep moves only)."""
    last = len(rec.trajectory) - 1
    n = int(rec.metrics.get("steps", last))
    exact = n == last
    return [min(s, last) if exact else min(round(s * last / max(n, 1)), last) for s in steps], exact


def _episode_data(ep: _Episode, scene: Scene, goal: np.ndarray, lineup: int) -> dict[str, Any]:
    g = scene.graph
    rec = ep.record
    traj = [g.idx(v) for v in rec.trajectory]
    pos, exact = _step_positions(rec, [u.step for u in rec.transcript])
    look: dict[str, list[int]] = {}
    for k, (u, p) in enumerate(zip(rec.transcript, pos)):
        if u.speaker == "guide":
            here = traj[p]
            near = int(goal[int(g.dist[here, goal].argmin())])
            look[str(k)] = g.shortest_path_idx(here, near)[: ep.lookahead + 1]
    end = "stopped" if rec.terminated else ("truncated" if rec.truncated else "running")
    return {
        "lineup": lineup,
        "traj": traj,
        "ut": [[u.step, u.speaker, u.text, p] for u, p in zip(rec.transcript, pos)],
        "ask": _step_positions(rec, rec.ask_steps)[0],
        "look": look,
        "lookahead": ep.lookahead,
        "exact": exact,
        "end": end,
        "env_seed": rec.seed,
        "metrics": {k: round(float(v), 4) for k, v in sorted(rec.metrics.items())},
    }


def _js(key: str, obj: Any) -> str:
    return f"VIEW.put({json.dumps(key)},{json.dumps(obj, separators=(',', ':'))});\n"


def read_data(site: str | Path, key: str) -> Any:
    """The object that ``site/data/<key>.js`` puts (``"index"``, ``"house/0"``, ``"ep/3"``)."""
    path = Path(site) / "data" / f"{key}.js"
    text = path.read_text()
    head = f"VIEW.put({json.dumps(key)},"
    if not (text.startswith(head) and text.endswith(");\n")):
        raise DataFileError(path, "not a viewer data file")
    return json.loads(text[len(head) : -3])


@dataclass
class _Tables:
    """The site's lookup lists, which rows and episode groups refer to by index: lineups (rank order),
    and scenarios, games and houses in order of first appearance."""

    lineup_idx: dict[str, int]
    scenarios: list[str]
    game_ids: list[str]
    houses: list[str]

    @classmethod
    def of(cls, src: _Source) -> _Tables:
        """The lookup lists of ``src``."""
        game_ids = list(dict.fromkeys(e.record.game_id for e in src.episodes))
        return cls(
            lineup_idx={x["name"]: k for k, x in enumerate(src.lineups)},
            scenarios=list(dict.fromkeys(e.scenario for e in src.episodes)),
            game_ids=game_ids,
            houses=list(dict.fromkeys(src.games[gid][1].name for gid in game_ids)),
        )


def _put(path: Path, key: str, obj: Any) -> int:
    """Write ``obj`` as the data file ``key`` at ``path``; returns its size in characters."""
    text = _js(key, obj)
    path.write_text(text)
    return len(text)


def _write_data(src: _Source, data: Path, plots: list[str]) -> int:
    """Write data/index.js, the houses and the episode groups; returns the bytes written."""
    (data / "house").mkdir(parents=True, exist_ok=True)
    (data / "ep").mkdir(exist_ok=True)
    tables = _Tables.of(src)
    game_rows, goals = _game_rows(src, tables)
    written = _write_houses(src, data, tables.houses)
    rows, groups, members = _episode_rows(src, tables)
    written += _write_groups(src, data, tables, groups, members, goals)
    index = {
        "kind": src.kind,
        "title": src.title,
        "source": str(src.path),
        "notes": src.notes,
        "metrics": [[m, t, hb] for m, t, hb in TABLE_METRICS],
        "lineups": src.lineups,
        "scenarios": tables.scenarios,
        "games": game_rows,
        "houses": tables.houses,
        "columns": ["lineup", "scenario", "game", "seed", "group", *[m for m, _, _ in TABLE_METRICS], "end"],
        "rows": rows,
        "plots": plots,
    }
    return written + _put(data / "index.js", "index", index)


def _game_rows(src: _Source, tables: _Tables) -> tuple[list[list[Any]], dict[str, np.ndarray]]:
    """The index's game table (id, house index, target, goal region) and each game's goal viewpoints
    (graph indices)."""
    game_rows = []
    goals: dict[str, np.ndarray] = {}
    for gid in tables.game_ids:
        game, scene = src.games[gid]
        goals[gid] = np.array([scene.graph.idx(v) for v in game.end_panos], dtype=np.int64)
        game_rows.append([gid, tables.houses.index(scene.name), game.target, game.end_region])
    return game_rows, goals


def _write_houses(src: _Source, data: Path, houses: Sequence[str]) -> int:
    """Write data/house/<h>.js for each house; returns the bytes written."""
    written = 0
    for h, name in enumerate(houses):
        scene = next(s for _, s in src.games.values() if s.name == name)
        written += _put(data / "house" / f"{h}.js", f"house/{h}", house_data(scene))
    return written


def _episode_rows(
    src: _Source, tables: _Tables
) -> tuple[list[list[Any]], dict[tuple[str, str, int], int], list[list[int]]]:
    """The index's episode table (one row per episode: lookup indices, group, metrics, how it ended) and
    the episode groups: (scenario, game id, seed) -> group number (in order of first appearance), and
    each group's episodes."""
    groups: dict[tuple[str, str, int], int] = {}
    members: list[list[int]] = []
    rows = []
    for i, ep in enumerate(src.episodes):
        key = (ep.scenario, ep.record.game_id, ep.seed)
        if key not in groups:
            groups[key] = len(members)
            members.append([])
        members[groups[key]].append(i)
        m = ep.record.metrics
        rows.append(
            [
                tables.lineup_idx[ep.lineup],
                tables.scenarios.index(ep.scenario),
                tables.game_ids.index(ep.record.game_id),
                ep.seed,
                groups[key],
                *[None if m.get(k) is None else round(float(m[k]), 3) for k, _, _ in TABLE_METRICS],
                _END[
                    "stopped" if ep.record.terminated else ("truncated" if ep.record.truncated else "running")
                ],
            ]
        )
    return rows, groups, members


def _write_groups(
    src: _Source,
    data: Path,
    tables: _Tables,
    groups: dict[tuple[str, str, int], int],
    members: Sequence[Sequence[int]],
    goals: dict[str, np.ndarray],
) -> int:
    """Write data/ep/<k>.js for each episode group: the game's start and goal, and every episode on it;
    returns the bytes written."""
    written = 0
    for (scenario, gid, seed), k in groups.items():
        game, scene = src.games[gid]
        goal = goals[gid]
        written += _put(
            data / "ep" / f"{k}.js",
            f"ep/{k}",
            {
                "scenario": scenario,
                "game": tables.game_ids.index(gid),
                "seed": seed,
                "house": tables.houses.index(scene.name),
                "start": scene.graph.idx(game.start),
                "goal": goal.tolist(),
                "goal_region": game.end_region,
                "episodes": {
                    str(i): _episode_data(
                        src.episodes[i], scene, goal, tables.lineup_idx[src.episodes[i].lineup]
                    )
                    for i in members[k]
                },
            },
        )
    return written
