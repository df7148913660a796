"""Build the static viewer site from a records folder (``play --out``) or a tournament directory.

Layout of the site (``OUT``)::

    index.html  episode.html  viewer.js  viewer.css   the pages (package data, copied as they are)
    data/index.js          VIEW.put("index", {...}): lineups, leaderboard, the episode table
    data/house/<h>.js      one house: viewpoints, edges, floors, rooms (loaded on demand)
    data/ep/<k>.js         one (scenario, game, seed) group: the episodes of every lineup on it
    plots/*.png            the tournament report's plots, when it has been written

Episode ``i`` of the site is row ``i`` of the index's table; ``episode.html#e=i`` shows it and
``episode.html#e=i&vs=j`` shows two episodes of the same group side by side. The episodes are read by
:mod:`gameplay.view.source`. Blind-guide episodes add ``beliefs`` to their episode data and the
localization metrics to the tables; tournaments add ``progress`` (episodes stored and planned).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from gameplay.record import EpisodeRecord
from gameplay.view.house import house_data
from gameplay.view.source import TABLE_METRICS, Episode, Source, ViewError, read_source
from scenarios.errors import DataFileError
from scenarios.graph import NavGraph
from scenarios.scene import Scene

__all__ = ["ViewError", "SiteSummary", "build_site", "house_data", "read_data", "ASSETS", "TABLE_METRICS"]

#: The page files copied from the package into every site.
ASSETS = ("index.html", "episode.html", "viewer.js", "viewer.css")
_END = {"running": 0, "stopped": 1, "truncated": 2}


@dataclass
class SiteSummary:
    """What :func:`build_site` wrote."""

    index: Path
    kind: str  # "tournament" or "records"
    episodes: int
    houses: int
    groups: int
    bytes: int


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
    src = read_source(Path(records), data_dir, games, lookahead)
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


# ----------------------------------------------------------------------------- houses
def _step_positions(rec: EpisodeRecord, steps: Sequence[int]) -> tuple[list[int], bool]:
    """The trajectory position at each of ``steps`` (navigation steps). Exact when the record has one
    position per navigation step (viewpoint selection); spread evenly over the path otherwise
    (turn-based records keep moves only)."""
    last = len(rec.trajectory) - 1
    n = int(rec.metrics.get("steps", last))
    exact = n == last
    return [min(s, last) if exact else min(round(s * last / max(n, 1)), last) for s in steps], exact


def _beliefs(rec: EpisodeRecord, graph: NavGraph) -> list[list[Any]]:
    """A blind guide's beliefs (none in sighted games), one ``[pos, believed, actual, error, k]`` each:
    the trajectory position of the answer, the believed and the true viewpoint (graph indices), the
    LE (metres) and the index in the transcript of the answer given from it (-1 for none). The k-th
    belief goes with the k-th answer, as in the record's transcript text."""
    answers = [k for k, u in enumerate(rec.transcript) if u.speaker == "guide"]
    pos = _step_positions(rec, [b.step for b in rec.beliefs])[0]
    return [
        [
            p,
            graph.idx(b.believed),
            graph.idx(b.actual),
            round(float(b.error), 3),
            answers[n] if n < len(answers) else -1,
        ]
        for n, (b, p) in enumerate(zip(rec.beliefs, pos))
    ]


def _episode_data(ep: Episode, scene: Scene, goal: np.ndarray, lineup: int) -> dict[str, Any]:
    g = scene.graph
    rec = ep.record
    traj = [g.idx(v) for v in rec.trajectory]
    pos, exact = _step_positions(rec, [u.step for u in rec.transcript])
    beliefs = _beliefs(rec, g)
    believed = {b[4]: b[1] for b in beliefs}  # answer -> where the guide believed the navigator was
    look: dict[str, list[int]] = {}
    for k, (u, p) in enumerate(zip(rec.transcript, pos)):
        if u.speaker == "guide":
            here = believed.get(k, traj[p])  # a blind guide answers from where it believes it is
            near = int(goal[int(g.dist[here, goal].argmin())])
            look[str(k)] = g.shortest_path_idx(here, near)[: ep.lookahead + 1]
    end = "stopped" if rec.terminated else ("truncated" if rec.truncated else "running")
    out = {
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
    if beliefs:
        out["beliefs"] = beliefs
    return out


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
    def of(cls, src: Source) -> _Tables:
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


def _write_data(src: Source, data: Path, plots: list[str]) -> int:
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
        "metrics": [[m, t, hb] for m, t, hb in src.metrics],
        "lineups": src.lineups,
        "scenarios": tables.scenarios,
        "games": game_rows,
        "houses": tables.houses,
        "columns": ["lineup", "scenario", "game", "seed", "group", *[m for m, _, _ in src.metrics], "end"],
        "rows": rows,
        "plots": plots,
    }
    if src.progress is not None:  # tournaments: episodes stored and planned
        index["progress"] = src.progress
    return written + _put(data / "index.js", "index", index)


def _game_rows(src: Source, tables: _Tables) -> tuple[list[list[Any]], dict[str, np.ndarray]]:
    """The index's game table (id, house index, target, goal region) and each game's goal viewpoints
    (graph indices)."""
    game_rows = []
    goals: dict[str, np.ndarray] = {}
    for gid in tables.game_ids:
        game, scene = src.games[gid]
        goals[gid] = np.array([scene.graph.idx(v) for v in game.end_panos], dtype=np.int64)
        game_rows.append([gid, tables.houses.index(scene.name), game.target, game.end_region])
    return game_rows, goals


def _write_houses(src: Source, data: Path, houses: Sequence[str]) -> int:
    """Write data/house/<h>.js for each house; returns the bytes written."""
    written = 0
    for h, name in enumerate(houses):
        scene = next(s for _, s in src.games.values() if s.name == name)
        written += _put(data / "house" / f"{h}.js", f"house/{h}", house_data(scene))
    return written


def _episode_rows(
    src: Source, tables: _Tables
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
                *[None if m.get(k) is None else round(float(m[k]), 3) for k, _, _ in src.metrics],
                _END[
                    "stopped" if ep.record.terminated else ("truncated" if ep.record.truncated else "running")
                ],
            ]
        )
    return rows, groups, members


def _write_groups(
    src: Source,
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
