"""Playing a tournament: every lineup on every (game, seed) of every scenario, results into the store.

Episodes are cut into tasks (one lineup, one scenario, a chunk of episodes). An :class:`EpisodeWorker`
builds each lineup's policies and the environments once and plays tasks with the batched runner
(:class:`gameplay.play.BatchRunner`); the parent process alone writes the rows, one transaction per
task. Backends:

``local``, ``workers=1``
    in this process;
``local``, ``workers=N``
    N processes (``spawn`` context), each with its own worker;
``ray``
    an ``ActorPool`` of N actors, each keeping its lineups (and any models) loaded; a local Ray
    instance (``ray.init(num_cpus=N)``) unless ``address`` names a cluster.

Results do not depend on the backend, the worker count or the batch size: each episode's seed comes
from (scenario, game id, seed index) and policies are reset per episode with it.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from gameplay.lock import folder_lock
from gameplay.tournament.spec import Lineup, TournamentSpec, episode_seed
from gameplay.tournament.store import EpisodeKey, ResultStore
from scenarios.errors import ScenarioError

__all__ = [
    "Task",
    "TaskResult",
    "RunSummary",
    "EpisodeWorker",
    "plan_episodes",
    "make_tasks",
    "run_tournament",
    "BackendError",
    "TaskError",
    "start_ray",
]

BACKENDS = ("local", "ray")


class BackendError(ScenarioError):
    """A backend that cannot be used here (ray missing, a bad worker count...)."""


class TaskError(RuntimeError):
    """An episode failed in a worker; the message names the lineup and scenario (the cause is chained)."""


@dataclass(frozen=True)
class Task:
    """A chunk of episodes of one lineup on one scenario: (game index, game id, seed index, env seed)."""

    lineup: str
    scenario: str
    episodes: tuple[tuple[int, str, int, int], ...]


@dataclass
class TaskResult:
    """The rows of a played task and the time its worker spent playing it."""

    rows: list[dict[str, Any]]
    play_seconds: float


@dataclass
class RunSummary:
    """What one ``run_tournament`` call did (times in seconds)."""

    total: int
    already_done: int
    played: int
    wall_seconds: float = 0.0
    play_seconds: float = 0.0  # summed over workers, inside BatchRunner.run
    store_seconds: float = 0.0  # the parent's SQLite writes
    backend: str = "local"
    workers: int = 1

    @property
    def episodes_per_second(self) -> float:
        return self.played / self.wall_seconds if self.wall_seconds > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["episodes_per_second"] = round(self.episodes_per_second, 2)
        return d


# ----------------------------------------------------------------------------- planning
def plan_episodes(
    spec: TournamentSpec, game_sets: dict[str, Any]
) -> dict[str, list[tuple[int, str, int, int]]]:
    """scenario -> every (game index, game id, seed index, env seed) of it; the same for every lineup."""
    out = {}
    for scenario in spec.scenarios:
        games = game_sets[scenario].games
        out[scenario] = [
            (i, g.game_id, k, episode_seed(scenario, g.game_id, k))
            for i, g in enumerate(games)
            for k in range(spec.seeds)
        ]
    return out


def make_tasks(
    spec: TournamentSpec, plan: dict[str, list[tuple[int, str, int, int]]], done: set[EpisodeKey], chunk: int
) -> list[Task]:
    """The episodes not yet done, in chunks; chunks of different lineups interleave (so that a progress
    bar's rate, and a partial result, cover every lineup)."""
    per_group: list[list[Task]] = []
    for lu in spec.lineups:
        for scenario, episodes in plan.items():
            todo = [e for e in episodes if (lu.name, scenario, e[1], e[2]) not in done]
            per_group.append(
                [Task(lu.name, scenario, tuple(todo[i : i + chunk])) for i in range(0, len(todo), chunk)]
            )
    tasks: list[Task] = []
    for r in range(max((len(g) for g in per_group), default=0)):
        tasks.extend(g[r] for g in per_group if r < len(g))
    return tasks


# ----------------------------------------------------------------------------- workers
class EpisodeWorker:
    """Plays tasks; keeps game sets, each lineup's policies and batched runners between tasks.

    Args:
        spec: the canonical spec dict (:meth:`TournamentSpec.to_dict`).
        data_dir: the data directory for real houses.
        batch_size: episodes in flight per runner.
        game_sets: already loaded game sets by scenario (in-process use), else loaded on demand.
        cwd: change to this directory first (Ray actors, so relative FILE specs resolve as in the parent).
    """

    def __init__(
        self,
        spec: dict[str, Any],
        data_dir: str | None = None,
        batch_size: int = 16,
        game_sets: dict[str, Any] | None = None,
        cwd: str | None = None,
    ):
        if cwd and os.path.isdir(cwd):
            os.chdir(cwd)
        self.spec = TournamentSpec.from_dict(spec)
        self.data_dir = data_dir
        self.batch_size = int(batch_size)
        self._sets: dict[str, tuple[Any, Any]] = {}
        self._given = dict(game_sets or {})
        self._policies: dict[str, dict[str, Any]] = {}
        self._runners: dict[tuple[str, str], Any] = {}

    def _game_set(self, scenario: str) -> tuple[Any, Any]:
        if scenario not in self._sets:
            from scenarios.features import SemanticFeatures
            from scenarios.sets import load_game_set

            games = self._given.get(scenario)
            if games is None:
                games = load_game_set(scenario, self.data_dir)
            self._sets[scenario] = (games, SemanticFeatures(games.scenes))  # one feature cache for all envs
        return self._sets[scenario]

    def _runner(self, lu: Lineup, scenario: str) -> Any:
        key = (lu.name, scenario)
        if key not in self._runners:
            from gameplay.env import raw_env
            from gameplay.play import BatchRunner

            if lu.name not in self._policies:
                self._policies[lu.name] = lu.build()
            games, features = self._game_set(scenario)
            rules = dict(lu.rules)
            self._runners[key] = BatchRunner(
                lambda: raw_env(games=games, features=features, **rules),
                self._policies[lu.name],
                self.batch_size,
            )
        return self._runners[key]

    def play(self, task: Task) -> TaskResult:
        """Play one task; the rows are ready for :meth:`ResultStore.add`."""
        from gameplay.record import format_transcript

        lu = self.spec.lineup(task.lineup)
        runner = self._runner(lu, task.scenario)
        games = self._game_set(task.scenario)[0].games
        for gi, gid, _, _ in task.episodes:
            if gi >= len(games) or games[gi].game_id != gid:
                raise ScenarioError(
                    f"{task.scenario}: game {gi} is not {gid!r} here: the game set differs from the parent's"
                )
        t = time.perf_counter()
        try:
            records = runner.run([(gi, seed) for gi, _, _, seed in task.episodes])
        except Exception as exc:
            raise TaskError(f"lineup {lu.name!r} on {task.scenario!r}: {type(exc).__name__}: {exc}") from exc
        play_seconds = time.perf_counter() - t
        labels = lu.labels()
        rows = []
        for (gi, gid, k, seed), rec in zip(task.episodes, records):
            rec.lineup = dict(labels)
            rows.append(
                {
                    "lineup": lu.name,
                    "scenario": task.scenario,
                    "game_id": gid,
                    "seed": k,
                    "env_seed": seed,
                    "game_index": gi,
                    "scan": rec.scan,
                    "navigator": lu.navigator,
                    "questioner": lu.questioner,
                    "guide": lu.guide,
                    "asking": lu.asking,
                    "mode": lu.mode,
                    "terminated": int(rec.terminated),
                    "truncated": int(rec.truncated),
                    "metrics": {k2: float(v) for k2, v in rec.metrics.items()},
                    "transcript": format_transcript(rec),
                    "record": rec.to_json(),
                }
            )
        return TaskResult(rows, play_seconds)


_WORKER: EpisodeWorker | None = None


def _init_process(spec: dict[str, Any], data_dir: str | None, batch_size: int) -> None:
    global _WORKER
    _WORKER = EpisodeWorker(spec, data_dir, batch_size)


def _play_in_process(task: Task) -> TaskResult:
    assert _WORKER is not None, "worker process not initialised"
    return _WORKER.play(task)


# ----------------------------------------------------------------------------- backends
def _local_results(
    spec: dict, data_dir: str | None, batch_size: int, tasks: Sequence[Task], workers: int, game_sets: dict
) -> Generator[TaskResult, None, None]:
    if workers == 1:
        worker = EpisodeWorker(spec, data_dir, batch_size, game_sets=game_sets)
        for task in tasks:
            yield worker.play(task)
        return
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    pool = ctx.Pool(
        processes=min(workers, len(tasks)), initializer=_init_process, initargs=(spec, data_dir, batch_size)
    )
    try:
        yield from pool.imap_unordered(_play_in_process, tasks)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()


def start_ray(ray: Any, num_cpus: int, address: str | None) -> bool:
    """Connect to the cluster at ``address``, or start a local instance with ``num_cpus`` CPUs, unless
    Ray is already running; no dashboard, no worker logs on the driver. True when it was started here
    (so the caller shuts it down)."""
    if ray.is_initialized():
        return False
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    if address:
        ray.init(address=address, **kwargs)
    else:
        ray.init(num_cpus=num_cpus, **kwargs)
    return True


def _ray_results(
    spec: dict,
    data_dir: str | None,
    batch_size: int,
    tasks: Sequence[Task],
    workers: int | None,
    address: str | None,
) -> Generator[TaskResult, None, None]:
    try:
        import ray
        from ray.util import ActorPool
    except ImportError as exc:
        raise BackendError(
            f"--backend ray needs ray ({exc}): pip install 'cvdn-gameplay[ray]' (or pip install ray), or use --backend local"
        ) from None
    started = start_ray(ray, workers or os.cpu_count() or 1, address)
    try:
        n = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        actor_cls = ray.remote(num_cpus=1)(EpisodeWorker)
        actors = [
            actor_cls.remote(spec, data_dir, batch_size, None, os.getcwd()) for _ in range(min(n, len(tasks)))
        ]
        pool = ActorPool(actors)
        yield from pool.map_unordered(lambda actor, task: actor.play.remote(task), list(tasks))
    finally:
        if started:
            ray.shutdown()


# ----------------------------------------------------------------------------- the run
def run_tournament(
    spec: TournamentSpec,
    out_dir: str | Path,
    data_dir: str | None = None,
    workers: int | None = 1,
    backend: str = "local",
    address: str | None = None,
    batch_size: int = 16,
    chunk_size: int | None = None,
    progress: bool = True,
    log: TextIO | None = None,
    on_task: Callable[[TaskResult], None] | None = None,
) -> RunSummary:
    """Play every episode of ``spec`` not yet in ``out_dir``'s store; returns what was done.

    ``data_dir`` overrides the spec's ``data``. ``workers`` is the number of processes (``local``;
    1 plays in this process) or actors (``ray``; None: one per CPU of the cluster). Rows are committed
    one task (``chunk_size`` episodes, default ``2 * batch_size``) at a time. The run holds
    ``out_dir``'s lock (:func:`gameplay.lock.folder_lock`): while another live process holds it, this
    raises :class:`gameplay.lock.FolderInUse` before anything is played.
    """
    log = sys.stderr if log is None else log
    workers = _check_backend(backend, workers, batch_size)
    data = _resolve_data(data_dir if data_dir is not None else spec.data)
    t0 = time.perf_counter()
    with folder_lock(out_dir, "gameplay tournament run"), ResultStore.open(out_dir, spec) as store:
        game_sets = _load_game_sets(spec, data)
        tasks, total = _plan_tasks(spec, store, game_sets, chunk_size or max(1, 2 * batch_size))
        todo = sum(len(t.episodes) for t in tasks)
        summary = RunSummary(
            total=total, already_done=total - todo, played=0, backend=backend, workers=workers or 0
        )
        where = Path(out_dir) / "results.sqlite"
        if not tasks:
            print(f"tournament {spec.name}: all {total} episodes already done ({where})", file=log)
            summary.wall_seconds = time.perf_counter() - t0
            return summary
        if summary.already_done:
            print(
                f"tournament {spec.name}: resuming, {summary.already_done} of {total} episodes done", file=log
            )
        results = _backend_results(backend, spec, data, batch_size, tasks, workers, address, game_sets)
        bar = _progress(
            total, summary.already_done, f"{spec.name} ({backend} x{workers or 'auto'})", progress, log
        )
        _store_results(results, store, spec, summary, bar, on_task, log)
        summary.wall_seconds = time.perf_counter() - t0
        rate = summary.episodes_per_second
        print(
            f"tournament {spec.name}: played {summary.played} episodes in {summary.wall_seconds:.1f} s "
            f"({rate:.0f}/s); {store.count()} of {total} stored in {where}",
            file=log,
        )
        return summary


def _check_backend(backend: str, workers: int | None, batch_size: int) -> int | None:
    """Check the backend, worker count and batch size; returns the worker count (``local``: 1 for None)."""
    if backend not in BACKENDS:
        raise BackendError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if workers is not None and workers < 1:
        raise BackendError(f"--workers must be >= 1, got {workers}")
    if batch_size < 1:
        raise BackendError(f"--batch-size must be >= 1, got {batch_size}")
    if backend == "local" and workers is None:
        workers = 1
    return workers


def _resolve_data(data: str | None) -> str | None:
    """The data directory as an absolute path (``~`` expanded), or None when there is none."""
    return str(Path(data).expanduser().resolve()) if data else None


def _load_game_sets(spec: TournamentSpec, data: str | None) -> dict[str, Any]:
    """Every scenario's game set, by scenario; an error names the spec and the scenario's index."""
    from scenarios.sets import load_game_set

    game_sets = {}
    for i, s in enumerate(spec.scenarios):
        try:
            game_sets[s] = load_game_set(s, data)
        except ScenarioError as exc:
            raise ScenarioError(f"{spec.source}: scenarios[{i}] {s!r}: {exc}") from None
    return game_sets


def _plan_tasks(
    spec: TournamentSpec, store: ResultStore, game_sets: dict[str, Any], chunk: int
) -> tuple[list[Task], int]:
    """Record the plan (episodes per lineup and scenario) in the store's meta; returns the tasks of the
    episodes not stored yet and the number of episodes of the whole tournament."""
    plan = plan_episodes(spec, game_sets)
    counts = {lu.name: {s: len(plan[s]) for s in spec.scenarios} for lu in spec.lineups}
    store.set_meta("plan", json.dumps(counts, sort_keys=True))
    total = sum(len(v) for v in plan.values()) * len(spec.lineups)
    tasks = make_tasks(spec, plan, store.done_keys(), chunk)
    return tasks, total


def _backend_results(
    backend: str,
    spec: TournamentSpec,
    data: str | None,
    batch_size: int,
    tasks: Sequence[Task],
    workers: int | None,
    address: str | None,
    game_sets: dict[str, Any],
) -> Generator[TaskResult, None, None]:
    """The task results of ``backend``, as they come (nothing is played before the first is asked for)."""
    canonical = spec.to_dict()
    if backend == "local":
        return _local_results(canonical, data, batch_size, tasks, int(workers or 1), game_sets)
    return _ray_results(canonical, data, batch_size, tasks, workers, address)


def _store_results(
    results: Generator[TaskResult, None, None],
    store: ResultStore,
    spec: TournamentSpec,
    summary: RunSummary,
    bar: Any,
    on_task: Callable[[TaskResult], None] | None,
    log: TextIO,
) -> None:
    """Write each task's rows as it comes (one transaction each) and count them into ``summary``; the
    workers are stopped when this ends, whether done, failed or interrupted."""
    try:
        for result in results:
            t = time.perf_counter()
            store.add(result.rows, spec.hash)
            summary.store_seconds += time.perf_counter() - t
            summary.play_seconds += result.play_seconds
            summary.played += len(result.rows)
            if on_task is not None:
                on_task(result)
            if bar is not None:
                bar.update(len(result.rows))
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: {store.count()} of {summary.total} episodes are stored; run again to continue",
            file=log,
        )
        raise
    finally:
        results.close()  # stops the workers (pool or Ray) at once on an error
        if bar is not None:
            bar.close()


def _progress(total: int, initial: int, desc: str, enabled: bool, log: TextIO) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total, initial=initial, desc=desc, unit="ep", file=log, dynamic_ncols=True, smoothing=0.1
    )
