"""Reading what the viewer shows: a records folder (``gameplay play --out``) or a tournament directory
(``results.sqlite``), checked field by field, as a :class:`Source` of episodes with their games,
houses and lineups (:func:`read_source`). A tournament is read from one snapshot of its store, so a run
still writing it gives a site of the episodes it had committed, with the leaderboard of those.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gameplay.record import EpisodeRecord
from gameplay.tournament.report import LEADERBOARD_METRICS, LOCALIZATION_METRICS
from scenarios.errors import DataFileError, ScenarioError
from scenarios.scene import Game, Scene

__all__ = ["ViewError", "Episode", "Source", "read_source", "TABLE_METRICS", "LOCALIZATION_COLUMNS"]

#: (metric, title, higher is better) for the leaderboard and the episode table: the report's, and NE.
TABLE_METRICS: tuple[tuple[str, str, bool], ...] = (
    *LEADERBOARD_METRICS[:4],
    ("nav_error", "NE (m)", False),
    *LEADERBOARD_METRICS[4:],
)
#: The blind guide's localization metrics (docs/localization.md), as TABLE_METRICS: added to the
#: tables of a site that has a blind-guide episode, and to no other.
LOCALIZATION_COLUMNS: tuple[tuple[str, str, bool], ...] = tuple(
    (m, title, m.startswith("loc_acc"))
    for m, title in LOCALIZATION_METRICS
    if m not in {k for k, _, _ in TABLE_METRICS}
)


class ViewError(ScenarioError):
    """Input the viewer cannot use (not a records folder, a house it cannot find); names the path."""


@dataclass
class Episode:
    """One episode of the site: its lineup's name, scenario set, seed (index), record and the guide's
    look-ahead."""

    lineup: str
    scenario: str
    seed: int
    record: EpisodeRecord
    lookahead: int


@dataclass
class Source:
    """What the site shows: its episodes, lineups (rank order), games and houses, the report's plots and
    the notes under the leaderboard. ``metrics`` are the tables' columns; ``progress`` (tournaments) the
    episodes stored and planned (None before a run has recorded its plan)."""

    kind: str
    title: str
    path: Path
    episodes: list[Episode]
    lineups: list[dict[str, Any]]  # name, agents, and metrics {m: {mean, lo, hi}}, in rank order
    games: dict[str, tuple[Game, Scene]]
    plots: list[Path]
    notes: list[str]
    metrics: tuple[tuple[str, str, bool], ...] = TABLE_METRICS
    progress: dict[str, int | None] | None = None


def is_blind(rec: EpisodeRecord) -> bool:
    """A record of a blind-guide game (``guide_blind``): it has beliefs or the ``dtc`` metric."""
    return bool(rec.beliefs) or "dtc" in rec.metrics


def site_metrics(episodes: Iterable[Episode]) -> tuple[tuple[str, str, bool], ...]:
    """The tables' columns: TABLE_METRICS, and the localization metrics when an episode is blind."""
    blind = any(is_blind(e.record) for e in episodes)
    return TABLE_METRICS + LOCALIZATION_COLUMNS if blind else TABLE_METRICS


# ----------------------------------------------------------------------------- reading
def read_source(path: Path, data_dir: str | Path | None, games: str | None, lookahead: int) -> Source:
    """The episodes of ``path`` (a records folder, its ``records.jsonl``, or a tournament directory)."""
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
    "beliefs": (
        lambda v: (
            isinstance(v, list)
            and all(
                isinstance(b, dict)
                and set(b) == {"step", "believed", "actual", "error"}
                and _is_int(b["step"])
                and b["step"] >= 0
                and all(isinstance(b[k], str) and b[k] for k in ("believed", "actual"))
                and _is_number(b["error"])
                and b["error"] >= 0
                for b in v
            )
        ),
        "a list of {step, believed, actual, error} beliefs (step an integer >= 0, error metres >= 0)",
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
    """Every viewpoint of every episode (its trajectory and its guide's beliefs) is in its game's house
    (DataFileError naming the episode)."""
    for line, rec in episodes:
        graph = games[rec.game_id][1].graph
        for k, v in enumerate(rec.trajectory):
            if v not in graph:
                raise DataFileError(
                    where, f"{line}: field 'trajectory' step {k}: viewpoint {v} is not in house {graph.name}"
                )
        for k, b in enumerate(rec.beliefs):
            for v in (b.believed, b.actual):
                if v not in graph:
                    raise DataFileError(
                        where,
                        f"{line}: field 'beliefs' belief {k}: viewpoint {v} is not in house {graph.name}",
                    )


def _read_records(jsonl: Path, data_dir: str | Path | None, games: str | None, lookahead: int) -> Source:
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
    eps = [Episode(_lineup_label(r.lineup) or folder, scenario, int(r.seed or 0), r, lookahead) for r in recs]
    metrics = site_metrics(eps)
    lineups = [
        {"name": n, **_agents_of(eps, n), **_means(eps, n, metrics)}
        for n in dict.fromkeys(e.lineup for e in eps)
    ]
    found = _find_games(recs, jsonl, data_dir, games)
    _check_trajectories(numbered, found, jsonl)
    return Source(
        kind="records",
        title=f"records: {jsonl.parent}",
        path=jsonl,
        episodes=eps,
        lineups=lineups,
        games=found,
        plots=[],
        notes=["intervals: 95% bootstrap over episodes"],
        metrics=metrics,
    )


def _lineup_label(lineup: dict[str, str]) -> str:
    return " ".join(f"{k}={v}" for k, v in sorted(lineup.items()) if v) if lineup else ""


def _agents_of(eps: Sequence[Episode], name: str) -> dict[str, Any]:
    """The agents of lineup ``name`` as its records name them (``localizer`` only where they name one)."""
    lu = next((e.record.lineup for e in eps if e.lineup == name and e.record.lineup), {})
    agents = {k: lu.get(k) for k in ("navigator", "questioner", "guide", "asking")}
    return {**agents, "localizer": lu["localizer"]} if lu.get("localizer") else agents


def _means(
    eps: Sequence[Episode], name: str, columns: Sequence[tuple[str, str, bool]] = TABLE_METRICS
) -> dict[str, Any]:
    from gameplay.tournament.stats import bootstrap_ci

    mine = [e.record.metrics for e in eps if e.lineup == name]
    metrics = {}
    for m, _, _ in columns:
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


def _snapshot(path: Path) -> Any:
    """An open :class:`~gameplay.tournament.ResultStore` of ``path`` as of one moment: a copy in memory
    of its database, which names the folder's file in its errors. A run may be adding episodes to the
    folder meanwhile (it holds the folder's lock; readers take none); the site then shows the episodes
    of the copy, and its leaderboard is computed from exactly those."""
    import sqlite3

    from gameplay.tournament import ResultStore

    copy = sqlite3.connect(":memory:")
    try:
        with ResultStore.read(path) as live, live.reading():
            live.conn.backup(copy)  # in one step: a consistent read of the live database
        return ResultStore(live.path, copy)
    except BaseException:
        copy.close()
        raise


def _read_tournament(path: Path, data_dir: str | Path | None, games: str | None) -> Source:
    import gameplay.tournament

    db = path / "results.sqlite"
    with _snapshot(path) as store:
        spec = store.spec()
        plan = store.plan()
        rows = store.rows(["lineup", "scenario", "game_id", "seed", "record"])
        if not rows:
            raise ViewError(f"{db}: no episodes stored yet; run `gameplay tournament run` first")
        rep = _written_report(path / "report.json", len(rows), spec.hash)
        notes = []
        if rep is None:
            rep = gameplay.tournament.build_report(path, store=store)
            rep["plots"] = []
            notes.append("plots: run `gameplay tournament report` to add them")
    look = {lu.name: int(lu.rules.get("lookahead", 5)) for lu in spec.lineups}
    numbered = [
        (where, _parse_record(r["record"] or "", db, where))
        for r in rows
        for where in [f"episode {r['lineup']}/{r['game_id']}/seed {r['seed']}"]
    ]
    eps = [
        Episode(r["lineup"], r["scenario"], int(r["seed"]), rec, look.get(r["lineup"], 5))
        for r, (_, rec) in zip(rows, numbered)
    ]
    metrics = site_metrics(eps)
    data = data_dir if data_dir is not None else spec.data
    found: dict[str, tuple[Game, Scene]] = {}
    specs = [games] if games else list(spec.scenarios)
    for s in specs:
        found.update(_games_of_set(s, data))
    missing = sorted({e.record.game_id for e in eps} - set(found))
    if missing:
        raise ViewError(f"{db}: game {missing[0]} is in none of the scenarios {', '.join(specs)}")
    _check_trajectories(numbered, found, db)
    planned = sum(sum(v.values()) for v in plan.values()) if plan else None
    ci = rep.get("bootstrap", {})
    notes[:0] = [
        _progress_note(len(rows), planned),
        f"intervals: {int(ci.get('level', 0.95) * 100)}% bootstrap over games ({ci.get('resamples', '?')} resamples)",
    ]
    return Source(
        kind="tournament",
        title=f"tournament: {rep.get('name', spec.name)}",
        path=path,
        episodes=eps,
        lineups=_tournament_lineups(rep, eps, metrics, plan),
        games=found,
        plots=[path / p for p in rep.get("plots", []) if (path / p).is_file()],
        notes=notes,
        metrics=metrics,
        progress={"stored": len(rows), "planned": planned},
    )


def _progress_note(stored: int, planned: int | None) -> str:
    """ "412 / 960 episodes played", and what that means."""
    if planned is None:
        return f"{stored} episodes played (no run has recorded its plan yet)"
    if stored >= planned:
        return f"{stored} / {planned} episodes played"
    return (
        f"{stored} / {planned} episodes played: the run is still going or was stopped "
        "(`gameplay tournament run` resumes it); build the site again to show the rest"
    )


def _tournament_lineups(
    rep: dict[str, Any],
    eps: Sequence[Episode],
    metrics: Sequence[tuple[str, str, bool]],
    plan: dict[str, dict[str, int]],
) -> list[dict[str, Any]]:
    """The site's lineups, in the report's rank order, with its intervals, then any lineup that has
    episodes but is not in the report. ``planned`` (episodes of the plan) and ``localizer`` are there
    only where known."""
    by_name = {x["name"]: x for x in rep["lineups"]}
    lineups = []
    for name in [n for n in rep["order"] if n in by_name] + [n for n in by_name if n not in rep["order"]]:
        x = by_name[name]
        lu = {
            "name": name,
            **{k: x.get(k) for k in ("navigator", "questioner", "guide", "asking", "mode", "trained_with")},
            "games": x.get("games"),
            "episodes": x.get("episodes"),
            "metrics": {m: _interval(x["metrics"].get(m)) for m, _, _ in metrics},
        }
        if isinstance(x.get("localizer"), str):
            lu["localizer"] = x["localizer"]
        if name in plan:
            lu["planned"] = sum(plan[name].values())
        lineups.append(lu)
    for name in dict.fromkeys(e.lineup for e in eps):
        if name not in by_name:
            lineups.append({"name": name, **_agents_of(eps, name), **_means(eps, name, metrics)})
    return lineups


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
