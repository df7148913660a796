"""``gameplay score``: score NDH trajectories in the leaderboard format with the CVDN metrics.

Predictions are the NDH leaderboard / CVDN ``eval.py`` format::

    [{"inst_idx": 108, "trajectory": [["b7eae2b5...", 3.14, 0.0], ["1a5c7ec8...", 2.9, 0.0], ...]}, ...]

Each trajectory step is ``[viewpoint, heading, elevation]`` (headings are ignored) or a plain
viewpoint id. Each instance is scored against its reference path (``--path-type``: ``planner_path``
(default), ``player_path`` or ``trusted_path``) with :func:`gameplay.metrics.navigation_metrics`,
and the means are printed as one JSON object.

Only the predicted instances are scored: NDH instances with no prediction are left out (not counted
as failures), and ``"instances"`` in the output says how many were scored. A bad prediction (an
unknown or repeated ``inst_idx``, an empty trajectory, a viewpoint not in the scan, a trajectory that
does not start at the reference start, two consecutive viewpoints that share no edge, a malformed
file) raises :class:`PredictionError` naming the instance and the viewpoint; the command then exits
with status 2 and writes nothing (everything is checked and scored before ``--per-instance`` is
written, through a temporary file renamed into place).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from gameplay.metrics import NAVIGATION_KEYS, TrajectoryError, mean_metrics, navigation_metrics
from scenarios.datasets import PATH_TYPES, NDHInstance, read_ndh
from scenarios.errors import DataFileError, ScenarioError, UnknownViewpointError
from scenarios.graph import NavGraph, load_connectivity

__all__ = ["PredictionError", "load_predictions", "score_predictions", "register", "run"]

#: Environment variable naming the data directory when ``--data`` is not given.
DATA_ENV = "CVDN_DATA"


class PredictionError(ScenarioError):
    """A prediction that cannot be scored; the message names the instance (and viewpoint) at fault."""

    def __init__(self, message: str, inst_idx: int | None = None, viewpoint: str | None = None):
        self.inst_idx = inst_idx
        self.viewpoint = viewpoint
        super().__init__(message)


def load_predictions(predictions: str | Path | Sequence[dict]) -> list[dict]:
    """The predictions as a list: read from a JSON file, or an already-loaded list passed through."""
    if isinstance(predictions, (str, Path)):
        path = Path(predictions)
        if not path.is_file():
            raise PredictionError(f"{path}: predictions file not found")
        try:
            data = json.loads(path.read_text())
        except UnicodeDecodeError:
            raise PredictionError(f"{path}: not a UTF-8 text file") from None
        except ValueError as exc:  # JSONDecodeError, or a number past Python's 4,300-digit limit
            raise PredictionError(f"{path}: not valid JSON ({exc})") from None
        where = str(path)
    else:
        data, where = predictions, "predictions"
    if not isinstance(data, list):
        raise PredictionError(
            f"{where}: expected a JSON list of {{inst_idx, trajectory}} objects, got {type(data).__name__}"
        )
    if not data:
        raise PredictionError(f"{where}: no predictions to score")
    return list(data)


def _viewpoints(k: int, item: object, inst_idx: int) -> list[str]:
    """The viewpoint ids of prediction ``k``'s trajectory (steps ``[vp, heading, elevation]`` or ``vp``)."""
    traj = item.get("trajectory") if isinstance(item, dict) else None
    where = f"prediction {k} (instance {inst_idx})"
    if not isinstance(traj, list):
        raise PredictionError(f"{where}: field 'trajectory' must be a list of steps", inst_idx)
    if not traj:
        raise PredictionError(f"{where}: empty trajectory", inst_idx)
    out = []
    for s, step in enumerate(traj):
        vp = step[0] if isinstance(step, (list, tuple)) and step else step
        if not isinstance(vp, str) or not vp:
            raise PredictionError(
                f"{where}: step {s} must be [viewpoint, heading, elevation] or a viewpoint id, got {step!r}",
                inst_idx,
            )
        out.append(vp)
    return out


def _inst_idx(k: int, item: object) -> int:
    if not isinstance(item, dict):
        raise PredictionError(f"prediction {k}: expected an object {{inst_idx, trajectory}}")
    v = item.get("inst_idx")
    if isinstance(v, str) and v.strip().isascii() and v.strip().isdigit() and len(v.strip()) < 19:
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int):
        raise PredictionError(f"prediction {k}: field 'inst_idx' must be an integer, got {v!r}")
    return v


def score_predictions(
    ndh_path: str | Path,
    predictions: str | Path | Sequence[dict],
    data_dir: str | Path,
    path_type: str = "planner_path",
) -> tuple[dict, list[dict]]:
    """Score leaderboard-format predictions against the NDH instances of ``ndh_path``.

    Returns ``(summary, rows)``: ``summary`` holds the mean of each metric of
    :data:`gameplay.metrics.NAVIGATION_KEYS` over the predicted instances plus ``"instances"`` (their
    count); ``rows`` holds one dict per prediction, in prediction order (``inst_idx``, ``game_idx``,
    ``scan``, then the metrics). Only predicted instances are scored. Graphs are read from
    ``<data_dir>/matterport/connectivity/<scan>_connectivity.json``, once per scan.
    Raises :class:`PredictionError` (or another :class:`ScenarioError` for bad data files).
    """
    if path_type not in PATH_TYPES:
        raise ScenarioError(f"unknown path type {path_type!r}: choose one of {', '.join(PATH_TYPES)}")
    preds = load_predictions(predictions)
    by_idx: dict[int, NDHInstance] = {inst.inst_idx: inst for inst in read_ndh(ndh_path)}
    try:
        rows = _score_rows(preds, by_idx, ndh_path, Path(data_dir), path_type)
    except PredictionError as exc:  # name the predictions file (two are scored with --against)
        if not isinstance(predictions, (str, Path)) or str(exc).startswith(f"{predictions}: "):
            raise
        raise PredictionError(f"{predictions}: {exc}", exc.inst_idx, exc.viewpoint) from None
    summary = mean_metrics(rows, NAVIGATION_KEYS)
    summary["instances"] = len(rows)
    return summary, rows


def _score_rows(
    preds: list, by_idx: dict[int, NDHInstance], ndh_path: str | Path, data_dir: Path, path_type: str
) -> list[dict]:
    """The per-instance rows of :func:`score_predictions`."""
    conn_dir = data_dir / "matterport" / "connectivity"
    graphs: dict[str, NavGraph] = {}
    seen: dict[int, int] = {}
    rows = []
    for k, item in enumerate(preds):
        inst_idx = _inst_idx(k, item)
        if inst_idx in seen:
            raise PredictionError(
                f"prediction {k}: instance {inst_idx} is predicted twice (first in prediction {seen[inst_idx]})",
                inst_idx,
            )
        seen[inst_idx] = k
        inst = by_idx.get(inst_idx)
        if inst is None:
            raise PredictionError(f"prediction {k}: instance {inst_idx} is not in {ndh_path}", inst_idx)
        traj = _viewpoints(k, item, inst_idx)
        where = f"prediction {k} (instance {inst_idx}, scan {inst.scan})"
        graph = graphs.get(inst.scan)
        if graph is None:
            try:
                graph = graphs[inst.scan] = load_connectivity(conn_dir / f"{inst.scan}_connectivity.json")[0]
            except DataFileError as exc:  # say which instance (of which file) needs the house
                raise DataFileError(
                    exc.path, f"{exc.detail} (needed by instance {inst_idx} of {ndh_path})"
                ) from None
        for s, vp in enumerate(traj):
            if vp not in graph.index:
                raise PredictionError(
                    f"{where}: step {s}: viewpoint {vp} is not in scan {inst.scan}", inst_idx, vp
                )
        reference = inst.reference_path(path_type)
        if traj[0] != reference[0]:
            raise PredictionError(
                f"{where}: trajectory starts at viewpoint {traj[0]}, not at the reference start "
                f"{reference[0]} ({path_type}[0])",
                inst_idx,
                traj[0],
            )
        try:
            metrics = navigation_metrics(graph, traj, reference, inst.end_panos)
        except TrajectoryError as exc:
            vp = exc.viewpoints[-1] if exc.viewpoints else None
            raise PredictionError(f"{where}: {exc}", inst_idx, vp) from None
        except UnknownViewpointError as exc:  # a reference or end pano missing from the graph
            raise ScenarioError(f"{ndh_path}: instance {inst_idx}: {exc}") from None
        rows.append({"inst_idx": inst_idx, "game_idx": inst.game_idx, "scan": inst.scan, **metrics})
    return rows


def _write_jsonl(path: Path, rows: list[dict]) -> None:
    """Write rows as JSON lines atomically: a temporary file in the same folder, then os.replace."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            for row in rows:
                f.write(json.dumps(row) + "\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


PAIRED_KEYS = ("gp", "spl", "sr", "ndtw")


def paired_comparison(rows: Sequence[dict], other: Sequence[dict], name: str = "other") -> dict:
    """Paired bootstrap of ``rows`` minus ``other`` (per-instance rows of :func:`score_predictions`)
    over the instances both predicted: for each of gp, spl, sr and ndtw the mean difference, its 95%
    percentile CI (2,000 resamples of the instances, seed 0) and the two-sided p-value of
    :func:`gameplay.tournament.stats.paired_bootstrap`. Raises ScenarioError when none is shared."""
    from gameplay.tournament.stats import paired_bootstrap

    a = {r["inst_idx"]: r for r in rows}
    b = {r["inst_idx"]: r for r in other}
    shared = sorted(set(a) & set(b))
    if not shared:
        raise ScenarioError(f"--against {name}: no instance is predicted in both files")
    out: dict = {"file": name, "instances": len(shared)}
    for key in PAIRED_KEYS:
        t = paired_bootstrap(
            {(i,): float(a[i][key]) for i in shared}, {(i,): float(b[i][key]) for i in shared}
        )
        out[key] = {"diff": t.diff.mean, "lo": t.diff.lo, "hi": t.diff.hi, "p_value": t.p_value}
    return out


def run(args: argparse.Namespace) -> int:
    """The ``gameplay score`` command: print the mean metrics as one JSON object."""
    data = args.data or os.environ.get(DATA_ENV)
    if not data:
        raise ScenarioError(
            f"--data is needed (the folder holding matterport/connectivity/), or set ${DATA_ENV}"
        )
    summary, rows = score_predictions(args.ndh, args.predictions, data, args.path_type)
    if getattr(args, "against", None):
        _, other = score_predictions(args.ndh, args.against, data, args.path_type)
        summary["against"] = paired_comparison(rows, other, str(args.against))
    if args.per_instance:
        _write_jsonl(Path(args.per_instance), rows)
    json.dump(summary, sys.stdout)
    sys.stdout.write("\n")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``score`` sub-command."""
    p = subparsers.add_parser(
        "score",
        help="score NDH leaderboard-format trajectories (GP, SPL, SR, OSR, nDTW, SDTW, CLS)",
        description=(
            "Score trajectories [{inst_idx, trajectory: [[viewpoint, heading, elevation], ...]}] against "
            "an NDH split with the CVDN metrics (3 m margin) and print the means as one JSON object. "
            "Only predicted instances are scored; 'instances' gives their count."
        ),
    )
    p.add_argument("--ndh", required=True, metavar="FILE", help="NDH split, e.g. ndh/val_seen.json")
    p.add_argument("--predictions", required=True, metavar="FILE", help="trajectories, leaderboard format")
    p.add_argument(
        "--data",
        metavar="DIR",
        default=None,
        help=f"data folder holding matterport/connectivity/ (default: ${DATA_ENV})",
    )
    p.add_argument(
        "--path-type",
        choices=PATH_TYPES,
        default="planner_path",
        help="reference path: start, goal and DTW reference (default planner_path)",
    )
    p.add_argument(
        "--against",
        metavar="FILE",
        default=None,
        help="other predictions on the same split: adds a paired bootstrap of the difference "
        "(this minus FILE; gp, spl, sr, ndtw; 95%% CI and p-value) under 'against'",
    )
    p.add_argument(
        "--per-instance", metavar="OUT.jsonl", default=None, help="also write one JSON line per instance"
    )
    p.set_defaults(func=run)
