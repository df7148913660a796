"""Navigation graphs: viewpoints, navigable edges, and everything precomputed at load.

A :class:`NavGraph` is built exactly as the published VLN/CVDN code builds it from a Matterport3D
``<scan>_connectivity.json``: an undirected edge i-j when both viewpoints are ``included`` and
``unobstructed[j]`` holds for i; the weight is the euclidean distance of the pose translations
(pose indices 3, 7, 11). Unlike that code (networkx, ~5 s for 90 scans) all-pairs shortest paths
are computed once with ``scipy.sparse.csgraph`` into dense arrays, so ``distance(a, b)`` is O(1) and
``shortest_path(a, b)`` is O(len).

Headings follow Matterport3DSimulator: heading 0 looks along +y and increases clockwise seen from
above (z up), so the heading from a to b is ``atan2(dx, dy)``; elevation is ``atan2(dz, horizontal)``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from functools import cached_property
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path as _cs_shortest_path

from scenarios.errors import DataFileError, UnknownViewpointError

__all__ = ["NavGraph", "load_connectivity", "wrap_angle"]


def wrap_angle(a: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle in radians to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


class NavGraph:
    """An undirected weighted navigation graph with all-pairs shortest paths precomputed.

    Attributes (all numpy arrays indexed by viewpoint index ``i = graph.index[viewpoint]``):
        positions: (N, 3) float64 metres, z up.
        dist: (N, N) float64 shortest-path metres (``inf`` when unreachable).
        next_hop: (N, N) int32, first viewpoint after ``i`` on a shortest path to ``j`` (``-1`` unreachable).
        heading, elevation: (N, N) float32 absolute heading/elevation from i to j, radians.
        adj: list of int arrays, the neighbour indices of each viewpoint, in index order.
        hops: (N, N) int16 edges on the shortest path (computed on first use).
    """

    def __init__(
        self,
        name: str,
        ids: Sequence[str],
        positions: np.ndarray,
        edges: Iterable[tuple[int, int]],
        source: str = "",
    ):
        self.name = name
        self.source = source or name
        self.ids: list[str] = list(ids)
        self.index: dict[str, int] = {v: i for i, v in enumerate(self.ids)}
        if len(self.index) != len(self.ids):
            raise DataFileError(self.source, "duplicate viewpoint ids")
        n = len(self.ids)
        self.positions = np.asarray(positions, dtype=np.float64).reshape(n, 3)
        pairs = {(min(i, j), max(i, j)) for i, j in edges if i != j}
        e = np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)
        self.edges = e
        w = (
            np.linalg.norm(self.positions[e[:, 0]] - self.positions[e[:, 1]], axis=1)
            if len(e)
            else np.zeros(0)
        )
        # csgraph treats explicit zeros as missing edges: keep coincident viewpoints connected.
        w = np.maximum(w, 1e-9)
        rows = np.concatenate([e[:, 0], e[:, 1]])
        cols = np.concatenate([e[:, 1], e[:, 0]])
        mat = csr_matrix((np.concatenate([w, w]), (rows, cols)), shape=(n, n))
        self.edge_weight = mat
        dist, pred = _cs_shortest_path(mat, method="D", directed=False, return_predecessors=True)
        self.dist: np.ndarray = dist
        # Undirected graph: the node after i on the path i -> j is the predecessor of i on j -> i.
        nh = pred.T.astype(np.int32)
        nh[nh < 0] = -1
        np.fill_diagonal(nh, np.arange(n, dtype=np.int32))
        self.next_hop: np.ndarray = nh
        mat.sort_indices()
        self.adj: list[np.ndarray] = np.split(mat.indices.astype(np.int32), mat.indptr[1:-1])
        d = self.positions[None, :, :] - self.positions[:, None, :]  # (N, N, 3): from i to j
        self.heading = np.arctan2(d[..., 0], d[..., 1]).astype(np.float32)
        self.elevation = np.arctan2(d[..., 2], np.hypot(d[..., 0], d[..., 1])).astype(np.float32)
        self.degree = np.array([len(a) for a in self.adj], dtype=np.int32)

    @cached_property
    def hops(self) -> np.ndarray:
        """Edges on the metric shortest path i -> j: hops[i, j] = 1 + hops[next_hop[i, j], j]."""
        n = len(self.ids)
        reach = self.next_hop >= 0
        nh = np.where(reach, self.next_hop, 0)
        cols = np.broadcast_to(np.arange(n), (n, n))
        hops = np.zeros((n, n), dtype=np.int32)
        for _ in range(n):  # pointer jumping; converges after the longest path's hop count
            new = np.where(reach, hops[nh, cols] + 1, -1)
            np.fill_diagonal(new, 0)
            if np.array_equal(new, hops):
                break
            hops = new
        return hops.astype(np.int16)

    # ------------------------------------------------------------------ lookups
    def __len__(self) -> int:
        return len(self.ids)

    def __contains__(self, viewpoint: object) -> bool:
        return viewpoint in self.index

    def idx(self, viewpoint: str) -> int:
        """Index of a viewpoint id; an unknown id raises :class:`UnknownViewpointError`."""
        try:
            return self.index[viewpoint]
        except KeyError:
            raise UnknownViewpointError(self.name, viewpoint) from None

    @property
    def max_degree(self) -> int:
        return int(self.degree.max()) if len(self.degree) else 0

    def neighbours(self, viewpoint: str) -> list[str]:
        """Navigable neighbours of a viewpoint, in index (file) order."""
        return [self.ids[k] for k in self.adj[self.idx(viewpoint)]]

    def is_adjacent(self, a: str, b: str) -> bool:
        return self.edge_weight[self.idx(a), self.idx(b)] > 0

    def distance(self, a: str, b: str) -> float:
        """Shortest-path distance in metres (``inf`` when b is unreachable from a)."""
        return float(self.dist[self.idx(a), self.idx(b)])

    def shortest_path(self, a: str, b: str) -> list[str]:
        """Viewpoints of a shortest path from a to b, both included; ``[]`` when unreachable."""
        return [self.ids[k] for k in self.shortest_path_idx(self.idx(a), self.idx(b))]

    def shortest_path_idx(self, i: int, j: int) -> list[int]:
        if self.next_hop[i, j] < 0:
            return []
        path = [i]
        while i != j:
            i = int(self.next_hop[i, j])
            path.append(i)
        return path

    def heading_elevation(self, a: str, b: str) -> tuple[float, float]:
        """Absolute (heading, elevation) in radians to look from a toward b (Matterport convention)."""
        i, j = self.idx(a), self.idx(b)
        return float(self.heading[i, j]), float(self.elevation[i, j])

    def closest(self, a: str, targets: Iterable[str]) -> tuple[str, float]:
        """The target nearest to a by shortest path, and its distance."""
        best, best_d = "", math.inf
        i = self.idx(a)
        for t in targets:
            d = float(self.dist[i, self.idx(t)])
            if d < best_d:
                best, best_d = t, d
        return best, best_d

    def path_length(self, path: Sequence[str]) -> float:
        """Sum of edge lengths along a path of adjacent viewpoints."""
        return float(sum(self.dist[self.idx(a), self.idx(b)] for a, b in zip(path[:-1], path[1:])))

    def stats(self) -> dict[str, float]:
        """Viewpoints, edges, degree and edge-length statistics (for README tables and demos)."""
        lengths = (
            np.linalg.norm(self.positions[self.edges[:, 0]] - self.positions[self.edges[:, 1]], axis=1)
            if len(self.edges)
            else np.zeros(1)
        )
        connected = int((self.degree > 0).sum())
        return {
            "viewpoints": len(self.ids),
            "connected_viewpoints": connected,
            "edges": int(len(self.edges)),
            "mean_degree": float(self.degree[self.degree > 0].mean()) if connected else 0.0,
            "max_degree": self.max_degree,
            "mean_edge_length": float(lengths.mean()),
        }

    def __repr__(self) -> str:
        return f"NavGraph({self.name!r}, viewpoints={len(self.ids)}, edges={len(self.edges)})"


def _parse_records(records: object, path: str) -> tuple[list[str], np.ndarray, list[tuple[int, int]], list]:
    if not isinstance(records, list) or not records:
        raise DataFileError(path, "expected a non-empty JSON list of viewpoint records")
    n = len(records)
    all_ids, included, poses, unob, visible = [], [], [], [], []
    for k, rec in enumerate(records):
        where = f"record {k}"
        if not isinstance(rec, dict):
            raise DataFileError(path, f"{where}: expected an object")
        vid = rec.get("image_id")
        if not isinstance(vid, str) or not vid:
            raise DataFileError(path, f"{where}: missing or invalid field 'image_id'")
        where = f"viewpoint {vid}"
        for field in ("pose", "included", "unobstructed"):
            if field not in rec:
                raise DataFileError(path, f"{where}: missing field {field!r}")
        pose = rec["pose"]
        if not isinstance(pose, list) or len(pose) != 16:
            raise DataFileError(path, f"{where}: field 'pose' must be a list of 16 numbers")
        try:
            xyz = (float(pose[3]), float(pose[7]), float(pose[11]))
        except (TypeError, ValueError, OverflowError):
            raise DataFileError(path, f"{where}: field 'pose' holds a non-number") from None
        if not all(math.isfinite(c) for c in xyz):
            raise DataFileError(path, f"{where}: field 'pose' holds a non-finite position {xyz}")
        poses.append(xyz)
        row = rec["unobstructed"]
        if not isinstance(row, list) or len(row) != n:
            raise DataFileError(path, f"{where}: field 'unobstructed' must be a list of {n} booleans")
        vis = rec.get("visible", [False] * n)
        if not isinstance(vis, list) or len(vis) != n:
            raise DataFileError(path, f"{where}: field 'visible' must be a list of {n} booleans")
        all_ids.append(vid)
        included.append(bool(rec["included"]))
        unob.append(row)
        visible.append(vis)
    keep = np.flatnonzero(np.array(included, dtype=bool))
    try:
        un = np.array(unob, dtype=bool)[np.ix_(keep, keep)]
        vis = np.array(visible, dtype=bool)[np.ix_(keep, keep)]
    except (TypeError, ValueError):
        raise DataFileError(path, "fields 'unobstructed'/'visible' must hold booleans") from None
    bad = np.argwhere(un != un.T)
    if len(bad):
        k, m = keep[bad[0, 0]], keep[bad[0, 1]]
        raise DataFileError(
            path,
            f"asymmetric 'unobstructed': viewpoint {all_ids[k]} -> {all_ids[m]} is {bool(unob[k][m])} "
            f"but {all_ids[m]} -> {all_ids[k]} is {bool(unob[m][k])}",
        )
    np.fill_diagonal(un, False)
    np.fill_diagonal(vis, False)
    edges = [tuple(e) for e in np.argwhere(np.triu(un)).tolist()]
    vis_lists = [np.flatnonzero(row).tolist() for row in vis]
    return (
        [all_ids[k] for k in keep],
        np.array(poses, dtype=np.float64).reshape(-1, 3)[keep],
        edges,
        vis_lists,
    )


def load_connectivity(path: str | Path, name: str | None = None) -> tuple[NavGraph, list[list[int]]]:
    """Load a Matterport3D ``<scan>_connectivity.json``.

    Returns the graph and, for each viewpoint index, the indices of the viewpoints marked
    ``visible`` from it (used for what each view sees in a real house).
    """
    path = Path(path)
    try:
        found = path.is_file()
    except OSError as exc:  # a name too long for the file system (a scan id from a damaged file)
        raise DataFileError(path, f"connectivity file not readable ({exc.strerror or exc})") from None
    if not found:
        raise DataFileError(path, "connectivity file not found")
    try:
        records = json.loads(path.read_text())
    except UnicodeDecodeError:
        raise DataFileError(path, "not a UTF-8 text file") from None
    except ValueError as exc:  # JSONDecodeError, or a number past Python's 4,300-digit limit
        raise DataFileError(path, f"not valid JSON ({exc})") from None
    scan = name or path.name.replace("_connectivity.json", "")
    ids, pos, edges, visible = _parse_records(records, str(path))
    return NavGraph(scan, ids, pos, edges, source=str(path)), visible
