"""Described-route episodes in DAgger's collection: follow a fixed description, then stop (issue #30).

In game-play the navigator is asked again every few moves, so it never learns to stop where the
dialog's route ends; NDH scores exactly that (success = ending within 3 m of the planner path's end).
These episodes teach it, from data of the training houses only:

- ``ndh``: the human NDH instances (``ndh`` file, e.g. val_seen) whose house is a training house --
  the dialog history as the fixed dialog, the goal the viewpoints within ``radius`` of the planner
  path's end (what NDH's success counts);
- ``r2r``: the R2R train instructions of the training houses -- the instruction as one answer
  (``A: ...``), the goal within ``radius`` of the path's end.

Each is played in the env like a static NDH evaluation (:func:`agents.visitron.eval.rollout`): general
mode, no questions, the navigator's ``max_steps`` moves, and the DAgger navigator labels every move
with the oracle's (the next hop to the goal, STOP inside it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scenarios.errors import ScenarioError
from scenarios.scene import Scene
from scenarios.sets import GameSet

__all__ = ["RouteGames", "route_games", "add_routes", "RouteRunner", "near"]

#: NDH's success radius (metres): the goal of a described route is every viewpoint this close to its end.
RADIUS = 3.0


@dataclass
class RouteGames:
    """The games of one source and the fixed dialog text of each (same order)."""

    games: GameSet
    dialogs: list[str]


def near(scene: Scene, viewpoint: str, radius: float = RADIUS) -> tuple[str, ...]:
    """The viewpoints within ``radius`` metres (shortest-path distance, strict) of ``viewpoint``."""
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
    source: str, data_dir: Path, houses: Sequence[str], ndh: str = "ndh/val_seen.json", end: str = ""
) -> RouteGames:
    """The described-route games of ``source`` (``ndh`` or ``r2r``) in ``houses`` (training houses),
    ``end`` (the navigator's ``fixed_dialog_end``) appended to each dialog as the navigator's last turn."""
    from agents.visitron.eval import end_line

    end = end_line(end)
    from scenarios.scene import load_matterport_scene

    data_dir = Path(data_dir)
    allowed = set(houses)
    scans = sorted(allowed)
    scenes = {s: load_matterport_scene(data_dir, s, with_games=False) for s in scans}
    if source == "ndh":
        games, dialogs = _ndh(data_dir, ndh, allowed, scenes, end)
    elif source == "r2r":
        games, dialogs = _r2r(data_dir, allowed, scenes, end)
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
    routes = {}
    for source, share in wanted:
        routes[len(sets)] = route_games(
            source, data_dir, split.train, cfg.ndh, getattr(cfg, "fixed_dialog_end", "")
        )
        sets.append(routes[len(sets)].games)
        shares.append(share)
    return routes, shares


class _NoQuestions:
    """The questioner of a fixed-description episode: the navigator never asks there."""

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Nothing to reset."""

    def act(self, observations: Sequence[Any], infos: Sequence[Any], slots: Sequence[int]) -> list[str]:
        raise RuntimeError("a described-route episode has a fixed dialog: the navigator may not ask")


class RouteRunner:
    """A :class:`gameplay.play.BatchRunner` of route episodes: each starts with its fixed dialog."""

    def __init__(self, routes: RouteGames, navigator: Any, batch: int, action_space: str, max_steps: int):
        from gameplay.env import raw_env
        from gameplay.play import BatchRunner
        from scenarios.features import SemanticFeatures

        self.routes = routes
        feats = SemanticFeatures(routes.games.scenes)

        def make_env() -> Any:
            return raw_env(
                games=routes.games,
                features=feats,
                mode="general",
                action_space=action_space,
                max_steps=max_steps,
            )

        policies = {"navigator": navigator, "questioner": _NoQuestions()}
        self.runner = BatchRunner(make_env, policies, max(1, min(batch, len(routes.games))))

    def _start(self, env: Any, episode: tuple[int, int]) -> None:
        env.game.dialog_text = self.routes.dialogs[episode[0]]

    def run(self, episodes: Sequence[tuple[int, int]]) -> list:
        """Play (game index, seed) episodes; their records."""
        return self.runner.run(list(episodes), on_start=self._start)
