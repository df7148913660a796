"""What the learned localizer reads at a ``locate`` step, and how steps become a batch of tensors.

A blind guide's observation holds the house (``obs["house"]``, :func:`gameplay.observe.house_text`),
the start viewpoint and the question, which (from the template questioner) says where the navigator is
(:func:`agents.scripted.language.parse_whereabouts`). With the localizer's own state (its belief after
the last question and the path its last answer gave, :class:`Track`) that is a :class:`Step`: a
compact, picklable record (the said (direction, object) pairs, the moves, the prior belief after them,
a few indices), kept in the trainer's replay. :func:`collate` turns steps into the model's batch:

- ``match`` (B, V, 12, 3): per viewpoint and heading, the objects said that are there, said that are
  not, and there but not said (the filter's sufficient statistics; :meth:`House.log_likelihood`);
- ``room`` (B, V, 2): the said room is the viewpoint's / is another room of the house;
- ``house_cols`` (H, V, 12, T), ``house_tags`` (H, T), ``house_of`` (B,): for each of the batch's H
  distinct houses, which of its T objects each viewpoint sees at each absolute heading, and their
  hashed names (0 pads); the house of each step; ``said_tags``, ``said_dirs`` (B, K): the
  description's hashed objects and direction words;
- ``prior_logp`` (B, V): the log of the belief after the reported moves (as the filter moves it);
- ``feats`` (B, V, P): hop distances (one-hot) from the last belief, from where the last answer's path
  leads after the moves and from the start, whether the viewpoint is on that path, the step's flags
  (first question, moves said, moves), and whether the hops from the last belief are, or are at most,
  the moves;
- ``edges`` (2, E), ``edge_w`` (E,): the houses' graphs (both ways, self-loops) as (source, target)
  indices into the B * V viewpoints, weighted to a row-normalised adjacency; ``mask`` (B, V): real
  viewpoints.
"""

from __future__ import annotations

import hashlib
import json
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from agents.scripted.language import parse_whereabouts
from agents.scripted.localizer import FilterLocalizer, House
from gameplay.state import TAG_DIRECTIONS

__all__ = [
    "Step",
    "Track",
    "HouseArrays",
    "house_arrays",
    "make_step",
    "moved_prior",
    "collate",
    "N_FEATS",
    "MAX_HOPS",
    "LOG_FLOOR",
    "direction_matrix",
]

#: Hop distances are one-hot up to this many (the last bucket: this many or more).
MAX_HOPS = 7
#: log-probabilities are clipped here (a prior of 0 is a very unlikely place, not an impossible one).
LOG_FLOOR = -30.0
#: Per-viewpoint features: 3 one-hot hop distances, on-path, hops == moves, hops <= moves, 4 flags.
#: Nothing that tells one viewpoint or house from another (degree, room size...): with them the GCN
#: learns the training houses by heart and does worse on the others.
N_FEATS = 3 * (MAX_HOPS + 1) + 3 + 4
WORDS = tuple(TAG_DIRECTIONS)
_WORD_INDEX = {w: k for k, w in enumerate(WORDS)}
#: Arrays of the houses seen, by their text (bounded).
_ARRAYS: dict[str, HouseArrays] = {}
#: Filters that move a belief, by ``follow``.
_MOVERS: dict[float, FilterLocalizer] = {}


def bucket(name: str, buckets: int) -> int:
    """A stable hashed id in 1..buckets-1 for an object name (0 pads)."""
    return 1 + zlib.crc32(name.strip().lower().encode()) % (buckets - 1)


def direction_matrix() -> np.ndarray:
    """(W, 12, 12) ``A[w, h, k] = 1`` when absolute heading ``k`` is in direction word ``w`` of a
    navigator facing heading ``h`` (:data:`gameplay.state.TAG_DIRECTIONS`)."""
    a = np.zeros((len(WORDS), 12, 12), dtype=np.float32)
    for w, ks in enumerate(TAG_DIRECTIONS.values()):
        for h in range(12):
            for k in ks:
                a[w, h, (h + k) % 12] = 1.0
    return a


@dataclass
class HouseArrays:
    """One house as the model reads it (built once per house): the parsed :class:`House` and the
    hashed ids, adjacency and counts that :func:`collate` copies into a batch."""

    key: str
    text: str
    house: House
    columns: list[list[list[str]]]  # per viewpoint, per absolute heading: the tag names seen that way
    edges: np.ndarray  # (2, E) (source, target) of the graph's edges both ways and self-loops
    edge_w: np.ndarray  # (E,) 1 / the target's degree (self-loop counted): a row-normalised adjacency
    seen_total: np.ndarray  # (V, 12) objects in view facing each heading (all directions)
    _hashed: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    @property
    def n(self) -> int:
        """The number of viewpoints."""
        return len(self.house.ids)

    def hashed(self, tag_buckets: int) -> tuple[np.ndarray, np.ndarray]:
        """((V, 12, T) whether each viewpoint sees each of the house's T objects at each absolute
        heading; (T,) their hashed names)."""
        got = self._hashed.get(tag_buckets)
        if got is None:
            names = sorted(self.house.tags, key=self.house.tags.__getitem__)
            cols = np.zeros((self.n, 12, max(1, len(names))), dtype=np.float32)
            for i, row in enumerate(self.columns):
                for h, col in enumerate(row):
                    cols[i, h, [self.house.tags[t] for t in col]] = 1.0
            tags = np.array([bucket(t, tag_buckets) for t in names] or [0], dtype=np.int64)
            got = self._hashed[tag_buckets] = (cols, tags)
        return got


def house_key(text: str) -> str:
    """A house's key: its scan and a digest of its text (two houses never share one)."""
    scan = json.loads(text).get("scan", "house") if text[:1] == "{" else "house"
    return f"{scan}-{hashlib.blake2b(text.encode(), digest_size=6).hexdigest()}"


def house_arrays(text: str) -> HouseArrays:
    """The :class:`HouseArrays` of a house text (``obs["house"]``), built once."""
    got = _ARRAYS.get(text)
    if got is None:
        house = House.of({"house": text})
        d = json.loads(text)
        names = d["tags"]
        columns = [[[names[t] for t in col] for col in row] for row in d["views"]]
        n = len(house.ids)
        pairs = {(i, i) for i in range(n)}
        pairs |= {(i, int(j)) for i, nb in enumerate(d["neighbours"]) for j in nb}
        pairs |= {(j, i) for i, j in pairs}
        edges = np.array(sorted(pairs), dtype=np.int64).T.reshape(2, -1)  # (2, E) target, source
        degree = np.bincount(edges[0], minlength=n).astype(np.float32)
        seen_total = house.seen.sum(axis=(2, 3)).astype(np.float32)
        if len(_ARRAYS) > 256:
            _ARRAYS.clear()
        got = _ARRAYS[text] = HouseArrays(
            house_key(text), text, house, columns, edges[::-1].copy(),
            1.0 / degree[edges[0]], seen_total,
        )  # fmt: skip
    return got


@dataclass
class Track:
    """One episode's localizer state: its belief after the last question and the path it was told."""

    belief: np.ndarray | None = None
    path: list[int] = field(default_factory=list)


@dataclass(frozen=True)
class Step:
    """One ``locate`` step, as :func:`collate` reads it (``label`` = the true viewpoint's index, -1 when
    unknown)."""

    key: str  # house_key of the house text
    pairs: tuple[tuple[int, int], ...]  # (direction word, house tag index) said, unique
    said_tags: tuple[str, ...]  # the object names said, in order (for the embeddings)
    said_dirs: tuple[int, ...]  # their direction words
    room: str | None  # the room said
    described: bool  # the question describes anything (room or objects)
    moves: int  # moves said since the last answer (-1: not said)
    prior: np.ndarray  # (V,) float32, the belief after the moves
    prev: int  # the most likely viewpoint after the last question
    told: int  # where the last answer's path leads after the moves (-1: no path)
    path: tuple[int, ...]  # the last answer's path (viewpoint indices)
    start: int
    first: bool  # no answer yet
    label: int = -1


def moved_prior(house: House, track: Track, moves: int | None, follow: float) -> np.ndarray:
    """The belief after the moves a question reports, moved exactly as the Bayesian filter moves its
    own (:meth:`agents.scripted.localizer.FilterLocalizer.moved`: ``1 - follow`` spread over the
    viewpoints within ``moves`` hops, ``follow`` where the last answer's path leads)."""
    mover = _MOVERS.get(follow)
    if mover is None:
        mover = _MOVERS[follow] = FilterLocalizer(follow=follow)
    return mover.moved(house, track, moves)  # type: ignore[arg-type]  (a Track has belief and path)


def make_step(obs: Mapping[str, Any], track: Track, follow: float) -> Step:
    """The :class:`Step` of a ``locate`` observation given the episode's :class:`Track` (started on the
    start viewpoint when it has no belief for this house yet; the track is not otherwise changed)."""
    arrays = house_arrays(str(obs["house"]))
    house = arrays.house
    n = len(house.ids)
    start = house.index.get(str(obs.get("start", "")), 0)
    first = track.belief is None or len(track.belief) != n
    if first:
        track.belief = np.zeros(n)
        track.belief[start] = 1.0
        track.path = []
    said = parse_whereabouts(str(obs.get("question", "")))
    prior = moved_prior(house, track, said.moves, follow)
    told = -1
    if track.path and said.moves is not None:
        told = track.path[min(said.moves, len(track.path) - 1)]
    pairs, names, dirs = [], [], []
    for w, objs in said.seen.items():
        if w not in _WORD_INDEX:
            continue
        for t in objs:
            names.append(t)
            dirs.append(_WORD_INDEX[w])
            if t in house.tags:
                pairs.append((_WORD_INDEX[w], house.tags[t]))
    return Step(
        key=arrays.key,
        pairs=tuple(dict.fromkeys(pairs)),
        said_tags=tuple(names),
        said_dirs=tuple(dirs),
        room=said.room,
        described=said.room is not None or bool(said.seen),
        moves=-1 if said.moves is None else int(said.moves),
        prior=prior.astype(np.float32),
        prev=int(np.argmax(track.belief)),
        told=int(told),
        path=tuple(track.path),
        start=int(start),
        first=bool(not track.path),
    )


def _match(arrays: HouseArrays, step: Step) -> tuple[np.ndarray, np.ndarray]:
    """((V, 12, 3) hits, misses, extras; (V, 2) room is the viewpoint's / another room's)."""
    house = arrays.house
    n = arrays.n
    match = np.zeros((n, 12, 3), dtype=np.float32)
    room = np.zeros((n, 2), dtype=np.float32)
    if step.room is not None and step.room in house.room_names:
        same = house.rooms == step.room
        room[:, 0], room[:, 1] = same, ~same
    if not step.described:
        return match, room
    hits = np.zeros((n, 12), dtype=np.float32)
    if step.pairs:
        ws, ts = zip(*step.pairs)
        hits = house.seen[:, :, list(ws), list(ts)].sum(axis=2).astype(np.float32)  # (V, 12)
    match[..., 0] = hits
    match[..., 1] = len(step.pairs) - hits
    match[..., 2] = arrays.seen_total - hits
    return match, room


def _one_hot_hops(hops: np.ndarray | None, n: int) -> np.ndarray:
    """(n, MAX_HOPS + 1) one-hot hop distances (the last bucket: MAX_HOPS or more); zeros for None."""
    out = np.zeros((n, MAX_HOPS + 1), dtype=np.float32)
    if hops is not None:
        out[np.arange(n), np.minimum(hops, MAX_HOPS)] = 1.0
    return out


def _feats(arrays: HouseArrays, step: Step) -> np.ndarray:
    """(V, N_FEATS) the per-viewpoint features of a step (see the module docstring)."""
    hops = arrays.house.hops
    n = arrays.n
    prev_hops = hops[step.prev]
    on_path = np.zeros((n, 1), dtype=np.float32)
    on_path[list(step.path), 0] = 1.0
    moves = step.moves if step.moves >= 0 else MAX_HOPS
    flags = np.array(
        [
            float(step.first),
            float(step.moves >= 0),
            min(moves, 2 * MAX_HOPS) / MAX_HOPS,
            float(step.told >= 0),
        ],
        dtype=np.float32,
    )
    return np.concatenate(
        [
            _one_hot_hops(prev_hops, n),
            _one_hot_hops(hops[step.told] if step.told >= 0 else None, n),
            _one_hot_hops(hops[step.start], n),
            on_path,
            (prev_hops == moves)[:, None].astype(np.float32),
            (prev_hops <= moves)[:, None].astype(np.float32),
            np.broadcast_to(flags, (n, 4)),
        ],
        axis=1,
    )


def collate(
    steps: Sequence[Step], arrays: Mapping[str, HouseArrays], tag_buckets: int
) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
    """The model's batch of ``steps`` (their houses in ``arrays``, by key) and the targets (B,)."""
    houses = [arrays[s.key] for s in steps]
    distinct = list({h.key: h for h in houses}.values())
    b, v, nh = len(steps), max(h.n for h in houses), len(distinct)
    width = max(h.hashed(tag_buckets)[1].shape[0] for h in distinct)
    k = max(1, max(len(s.said_tags) for s in steps))
    out = {
        "mask": np.zeros((b, v), dtype=bool),
        "match": np.zeros((b, v, 12, 3), dtype=np.float32),
        "room": np.zeros((b, v, 2), dtype=np.float32),
        "house_cols": np.zeros((nh, v, 12, width), dtype=np.float32),
        "house_tags": np.zeros((nh, width), dtype=np.int64),
        "house_of": np.array([distinct.index(h) for h in houses], dtype=np.int64),
        "said_tags": np.zeros((b, k), dtype=np.int64),
        "said_dirs": np.zeros((b, k), dtype=np.int64),
        "prior_logp": np.full((b, v), LOG_FLOOR, dtype=np.float32),
        "feats": np.zeros((b, v, N_FEATS), dtype=np.float32),
    }
    for j, h in enumerate(distinct):
        cols, tags = h.hashed(tag_buckets)
        out["house_cols"][j, : h.n, :, : len(tags)] = cols
        out["house_tags"][j, : len(tags)] = tags
    edges, weights = [], []
    for i, (s, h) in enumerate(zip(steps, houses)):
        n = h.n
        out["mask"][i, :n] = True
        out["match"][i, :n], out["room"][i, :n] = _match(h, s)
        out["said_tags"][i, : len(s.said_tags)] = [bucket(t, tag_buckets) for t in s.said_tags]
        out["said_dirs"][i, : len(s.said_dirs)] = [d + 1 for d in s.said_dirs]
        with np.errstate(divide="ignore"):
            out["prior_logp"][i, :n] = np.maximum(np.log(s.prior), LOG_FLOOR)
        out["feats"][i, :n] = _feats(h, s)
        edges.append(h.edges + i * v)
        weights.append(h.edge_w)
    out["edges"] = np.concatenate(edges, axis=1)  # (2, E) into the B * V flattened viewpoints
    out["edge_w"] = np.concatenate(weights).astype(np.float32)  # (E,)
    targets = torch.tensor([s.label for s in steps], dtype=torch.long)
    return {name: torch.from_numpy(np.ascontiguousarray(a)) for name, a in out.items()}, targets
