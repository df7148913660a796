"""Per-view features: what an agent's encoder gets for each of the 36 views of a viewpoint.

Two sources behind one interface (:class:`FeatureStore`):

* :class:`SemanticFeatures`, computed from a scene's object tags (works for procedural houses and for
  real scans with CVDN annotations; nothing to download). For each view: a multi-hot over
  :data:`OBJECT_VOCAB` (the objects tagged in that view) followed by a one-hot of the view's elevation
  (-30, 0, +30 degrees). ``dim = len(vocab) + 3`` (84 with the default vocabulary).
* :class:`ImageFeatureTSV`, the precomputed image-feature TSV used by VLN work (R2R, CVDN, VISITRON):
  tab-separated rows ``scanId, viewpointId, image_w, image_h, vfov, features`` without a header, where
  ``features`` is base64 of float32 ``(36, D)`` (D = 2048 for ResNet-152). Those files cannot be
  downloaded here; users pass their own path, and :func:`write_feature_tsv` writes the same format.
"""

from __future__ import annotations

import base64
import binascii
import csv
import sys
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from scenarios.errors import DataFileError, ScenarioError, UnknownViewpointError
from scenarios.scene import N_VIEWS, Scene

__all__ = [
    "OBJECT_VOCAB",
    "TSV_FIELDNAMES",
    "FeatureStore",
    "SemanticFeatures",
    "ImageFeatureTSV",
    "write_feature_tsv",
]

#: The 81 object names of CVDN's ``house_obj_regions.json`` (sorted). From the CVDN repository
#: (Thomason et al. 2019, https://github.com/mmurray/cvdn), MIT licence (copyright the
#: Matterport3DSimulator authors, Peter Anderson et al. 2017); see ``shared/data/cvdn/LICENSE``.
OBJECT_VOCAB: tuple[str, ...] = (
    "airconditioner", "basin", "basket", "bed", "book", "bookcase", "bottle", "bowl", "box", "bucket",
    "candle", "chandelier", "chest", "chestofdrawer", "chimney", "clock", "clothesdryer", "coatrack",
    "computer", "cushion", "desk", "dishwasher", "displaycase", "doll", "dresser", "easel", "faucet",
    "firealarm", "fireextinguisher", "fireplace", "floorlamp", "fridge", "guitar", "hanger", "heater",
    "ladder", "lamp", "mat", "microwave", "nightstand", "ottoman", "painting", "papertowel", "phone",
    "photo", "piano", "picture", "pillow", "pipe", "plant", "plate", "pool", "pot", "rug", "scale",
    "sconce", "screen", "shampoo", "shoe", "sign", "sink", "skylight", "soap", "sofa", "statue", "stool",
    "stove", "teapot", "telephone", "tissue", "toilet", "toiletbrush", "toiletpaper", "towel", "toy",
    "trashcan", "tv", "vase", "wardrobe", "washingmachine", "watercooler",
)  # fmt: skip

#: Columns of the standard VLN image-feature TSV (no header row in the files).
TSV_FIELDNAMES = ("scanId", "viewpointId", "image_w", "image_h", "vfov", "features")


@runtime_checkable
class FeatureStore(Protocol):
    """Anything that gives the (36, dim) float32 features of a viewpoint's views."""

    dim: int

    def views(self, scan: str, viewpoint: str) -> np.ndarray:
        """Features of the 36 views (index = 12 * elevation + heading, as :func:`scenarios.scene.view_index`)."""
        ...


class SemanticFeatures:
    """Per-view features from object tags: multi-hot over ``vocab`` plus the elevation one-hot.

    ``dim = len(vocab) + 3``. Tags outside the vocabulary are ignored. Each scene's (N, 36, dim)
    array is built on first use and kept; :meth:`views` returns a read-only view into it (copy it
    to modify).
    """

    def __init__(self, scenes: Iterable[Scene] | Mapping[str, Scene], vocab: Sequence[str] | None = None):
        items = scenes.values() if isinstance(scenes, Mapping) else scenes
        self._scenes: dict[str, Scene] = {sc.name: sc for sc in items}
        self.vocab: tuple[str, ...] = tuple(OBJECT_VOCAB if vocab is None else vocab)
        if len(set(self.vocab)) != len(self.vocab):
            raise ScenarioError("feature vocabulary has duplicate names")
        self._slot = {name: k for k, name in enumerate(self.vocab)}
        self.dim: int = len(self.vocab) + 3
        self._cache: dict[str, np.ndarray] = {}
        elev = np.zeros((N_VIEWS, 3), dtype=np.float32)
        elev[np.arange(N_VIEWS), np.arange(N_VIEWS) // 12] = 1.0
        self._elevation = elev

    @property
    def scans(self) -> tuple[str, ...]:
        return tuple(self._scenes)

    def __contains__(self, scan: object) -> bool:
        return scan in self._scenes

    def scene_array(self, scan: str) -> np.ndarray:
        """The (N, 36, dim) float32 features of every viewpoint of a scene, in graph index order."""
        arr = self._cache.get(scan)
        if arr is None:
            sc = self._scenes.get(scan)
            if sc is None:
                raise ScenarioError(f"no scene {scan!r} in these features (have {len(self._scenes)} scenes)")
            arr = np.zeros((len(sc.graph), N_VIEWS, self.dim), dtype=np.float32)
            arr[:, :, len(self.vocab) :] = self._elevation
            rows, views, slots = [], [], []
            for i, per_view in enumerate(sc.view_tags):
                for v, tags in enumerate(per_view):
                    for t in tags:
                        k = self._slot.get(t)
                        if k is not None:
                            rows.append(i)
                            views.append(v)
                            slots.append(k)
            arr[rows, views, slots] = 1.0
            arr.flags.writeable = False
            self._cache[scan] = arr
        return arr

    def views(self, scan: str, viewpoint: str) -> np.ndarray:
        """(36, dim) float32 features of a viewpoint; unknown scan -> ScenarioError, viewpoint ->
        UnknownViewpointError."""
        arr = self.scene_array(scan)
        return arr[self._scenes[scan].graph.idx(viewpoint)]


def _set_field_limit() -> None:
    limit = sys.maxsize
    while True:  # a C long may be 32 bits (Windows)
        try:
            csv.field_size_limit(limit)
            return
        except OverflowError:
            limit //= 2


class ImageFeatureTSV:
    """Precomputed image features from a VLN TSV file, all loaded at construction into
    ``{(scan, viewpoint): (36, D) float32}``.

    ``dim`` is inferred from the first row (bytes / 4 / 36) unless given; every row must agree.
    A header row (``scanId`` in the first column) is skipped. Malformed rows raise
    :class:`DataFileError` naming the file and line.
    """

    def __init__(self, path: str | Path, dim: int | None = None):
        self.path = Path(path)
        if not self.path.is_file():
            raise DataFileError(self.path, "feature file not found")
        _set_field_limit()
        self.dim: int = int(dim) if dim is not None else 0
        self._feats: dict[tuple[str, str], np.ndarray] = {}
        line = 0
        try:
            with self.path.open(newline="") as fh:
                for line, row in enumerate(csv.reader(fh, delimiter="\t"), start=1):
                    if not row or (line == 1 and row[0] == "scanId"):
                        continue
                    self._add_row(row, line)
        except UnicodeDecodeError:
            raise DataFileError(self.path, f"not a UTF-8 text file (after line {line})") from None
        except csv.Error as exc:
            raise DataFileError(self.path, f"not a TSV file after line {line} ({exc})") from None
        if not self._feats:
            raise DataFileError(self.path, "no feature rows")

    def _add_row(self, row: list[str], line: int) -> None:
        where = f"line {line}"
        if len(row) != len(TSV_FIELDNAMES):
            raise DataFileError(
                self.path,
                f"{where}: expected {len(TSV_FIELDNAMES)} tab-separated columns {TSV_FIELDNAMES}, got {len(row)}",
            )
        scan, vp = row[0], row[1]
        try:
            raw = base64.b64decode(row[5], validate=True)
        except (binascii.Error, ValueError):
            raise DataFileError(self.path, f"{where}: column 'features' is not valid base64") from None
        n = len(raw) // 4
        if len(raw) % (4 * N_VIEWS) or n == 0:
            raise DataFileError(
                self.path, f"{where}: {len(raw)} feature bytes is not {N_VIEWS} views of float32 values"
            )
        d = n // N_VIEWS
        if self.dim == 0:
            self.dim = d
        elif d != self.dim:
            raise DataFileError(self.path, f"{where}: features of dimension {d}, expected {self.dim}")
        key = (scan, vp)
        if key in self._feats:
            raise DataFileError(self.path, f"{where}: viewpoint {vp} of scan {scan} appears twice")
        arr = np.frombuffer(raw, dtype="<f4").astype(np.float32, copy=False).reshape(N_VIEWS, d)
        arr.flags.writeable = False
        self._feats[key] = arr

    def __len__(self) -> int:
        return len(self._feats)

    def __contains__(self, key: object) -> bool:
        return key in self._feats

    def keys(self) -> Iterator[tuple[str, str]]:
        """The (scan, viewpoint) pairs in the file."""
        return iter(self._feats)

    def views(self, scan: str, viewpoint: str) -> np.ndarray:
        """(36, dim) float32 features (read-only); a pair not in the file -> UnknownViewpointError."""
        try:
            return self._feats[(scan, viewpoint)]
        except KeyError:
            raise UnknownViewpointError(scan, viewpoint) from None


def write_feature_tsv(
    path: str | Path,
    rows: Iterable[tuple[str, str, np.ndarray]],
    image_w: int = 640,
    image_h: int = 480,
    vfov: int = 60,
) -> int:
    """Write (scan, viewpoint, (36, D) features) rows in the VLN TSV format; returns the row count."""
    path = Path(path)
    n = 0
    with path.open("w", newline="") as fh:
        w = csv.writer(fh, delimiter="\t", lineterminator="\n")
        for scan, vp, feats in rows:
            a = np.ascontiguousarray(feats, dtype="<f4")
            if a.ndim != 2 or a.shape[0] != N_VIEWS:
                raise ScenarioError(f"features of {scan}/{vp}: expected shape (36, D), got {a.shape}")
            w.writerow([scan, vp, image_w, image_h, vfov, base64.b64encode(a.tobytes()).decode("ascii")])
            n += 1
    return n
