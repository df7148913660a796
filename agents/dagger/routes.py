"""Described-route episodes in DAgger's collection: follow a fixed description, then stop (issue #30).

In game-play the navigator is asked again every few moves, so it never learns to stop where the
dialog's route ends; NDH scores exactly that (success = ending within 3 m of the planner path's end).
These episodes teach it, from data of the training houses only:

- ``ndh``: the human NDH instances (``ndh`` file, e.g. val_seen) whose house is a training house --
  the dialog history as the fixed dialog, the goal the viewpoints within ``radius`` of the planner
  path's end (what NDH's success counts);
- ``r2r``: the R2R train instructions of the training houses -- the instruction as one answer
  (``A: ...``), the goal within ``radius`` of the path's end.

Each is played in the env like a static NDH evaluation (:class:`agents.visitron.eval.FixedDialogRunner`,
as :func:`agents.visitron.eval.rollout` plays it): general mode, no questions, the navigator's ``max_steps`` moves, and the DAgger navigator labels every move
with the oracle's (the next hop to the goal, STOP inside it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gameplay.metrics import MARGIN
from scenarios.errors import ScenarioError
from scenarios.scene import Scene
from scenarios.sets import GameSet

__all__ = ["RouteGames", "route_games", "add_routes", "near"]


@dataclass
class RouteGames:
    """The games of one source and the fixed dialog text of each (same order)."""

    games: GameSet
    dialogs: list[str]


def near(scene: Scene, viewpoint: str, radius: float = MARGIN) -> tuple[str, ...]:
    """The viewpoints within ``radius`` metres (shortest-path distance, strict: NDH's success margin by
    default) of ``viewpoint``."""
    g = scene.graph
    d = g.dist[g.idx(viewpoint)]
    return tuple(v for k, v in enumerate(g.ids) if d[k] < radius)


def _ndh(data_dir: Path, ndh: str, houses: set[str], scenes: dict[str, Scene], end: str) -> tuple[list, list]:
    from agents.visitron.data import dialog_text
    from agents.visitron.eval import instance_games
    from scenarios.datasets import read_ndh

    insts = [i for i in read_ndh(data_dir / ndh) if i.scan in houses]
    games = [  # as the NDH evaluation plays them, with the planner path's end as the goal
        dataclasses.replace(
            g,
            game_id=f"ndh-route:{i.inst_idx}",
            end_panos=near(scenes[i.scan], i.planner_path[-1]),
            source="ndh-route",
        )
        for g, i in zip(instance_games(insts), insts)
    ]
    return games, [dialog_text(i.dialog) + end for i in insts]


def _r2r(data_dir: Path, houses: set[str], scenes: dict[str, Scene], end: str) -> tuple[list, list]:
    from scenarios.datasets import r2r_to_games, read_r2r

    games, dialogs = [], []
    for g in r2r_to_games(p for p in read_r2r(data_dir / "r2r" / "R2R_train.json") if p.scan in houses):
        goal = near(scenes[g.scan], g.end_panos[0])  # within 3 m of the path's end
        for j, text in enumerate(g.instructions):
            games.append(
                dataclasses.replace(
                    g, game_id=f"r2r-route:{g.game_id}:{j}", end_panos=goal, source="r2r-route"
                )
            )
            dialogs.append(f"A: {' '.join(str(text).split())}\n{end}")
    return games, dialogs


def route_games(
    source: str,
    data_dir: Path,
    houses: Sequence[str],
    ndh: str = "ndh/val_seen.json",
    end: str = "",
    scene_cache: dict[str, Scene] | None = None,
) -> RouteGames:
    """The described-route games of ``source`` (``ndh`` or ``r2r``) in ``houses`` (training houses),
    ``end`` (the navigator's ``fixed_dialog_end``) appended to each dialog as the navigator's last turn;
    ``scene_cache`` shares the loaded houses between calls."""
    from agents.visitron.eval import end_line, load_scenes

    data_dir = Path(data_dir)
    allowed = set(houses)
    scenes = load_scenes(data_dir, sorted(allowed), scene_cache)
    if source == "ndh":
        games, dialogs = _ndh(data_dir, ndh, allowed, scenes, end_line(end))
    elif source == "r2r":
        games, dialogs = _r2r(data_dir, allowed, scenes, end_line(end))
    else:
        raise ScenarioError(f"config: unknown described-route source {source!r} (ndh or r2r)")
    if not games:
        raise ScenarioError(f"config: {source}_share > 0 but {source} has no route in the training houses")
    used = {g.scan for g in games}
    return RouteGames(GameSet(f"{source}-routes", {s: scenes[s] for s in used}, games), dialogs)


def add_routes(
    cfg: Any, data_dir: Path | None, split: Any, sets: list, shares: list[float]
) -> tuple[dict[int, RouteGames], list[float]]:
    """Append the route game sets of ``cfg.ndh_share`` and ``cfg.r2r_share`` to a trainer's ``sets``
    (the training houses of ``split``); the route kinds by index and the shares, the other kinds'
    scaled to leave those."""
    wanted = [(s, getattr(cfg, f"{s}_share")) for s in ("ndh", "r2r") if getattr(cfg, f"{s}_share") > 0]
    if not wanted:
        return {}, shares
    if split is None or data_dir is None:
        raise ScenarioError(f"config: {wanted[0][0]}_share > 0 needs the real houses (--data, real_houses)")
    rest = 1.0 - sum(x for _, x in wanted)
    shares = [x * rest for x in shares]
    # both sources share the loaded houses, starting from those the trainer's real game set has loaded
    cache = {s: scene for gs in sets for s, scene in getattr(gs, "scenes", {}).items()}
    routes = {}
    for source, share in wanted:
        routes[len(sets)] = route_games(
            source, data_dir, split.train, cfg.ndh, getattr(cfg, "fixed_dialog_end", ""), cache
        )
        sets.append(routes[len(sets)].games)
        shares.append(share)
    return routes, shares
