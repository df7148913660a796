"""What one episode leaves behind: an :class:`EpisodeRecord` (trajectory, transcript, questions,
metrics), serialisable to one JSON line, plus the game-play metrics computed from it."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from gameplay import metrics as M
from scenarios.graph import NavGraph

__all__ = ["Utterance", "EpisodeRecord", "gameplay_metrics", "format_transcript"]


@dataclass(frozen=True)
class Utterance:
    """One line of dialog: said at navigation step ``step`` by ``speaker`` ("questioner" or "guide")."""

    step: int
    speaker: str
    text: str


@dataclass
class EpisodeRecord:
    """The outcome of one episode. ``metrics`` holds gp, spl, sr, osr, ndtw, sdtw, nav_error,
    path_length, questions, steps and reward."""

    game_id: str
    scan: str
    seed: int | None
    target: str
    trajectory: list[str]
    transcript: list[Utterance] = field(default_factory=list)
    ask_steps: list[int] = field(default_factory=list)
    metrics: dict[str, float] = field(default_factory=dict)
    terminated: bool = False
    truncated: bool = False
    lineup: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict) -> EpisodeRecord:
        d = dict(d)
        d["transcript"] = [Utterance(**u) for u in d.get("transcript", [])]
        return cls(**d)

    def transcript_text(self) -> str:
        return format_transcript(self)


def format_transcript(rec: EpisodeRecord) -> str:
    """A readable, stable text form of an episode (used for saved seeded playthroughs)."""
    lines = [f"game {rec.game_id} seed {rec.seed} target {rec.target}"]
    for step, vp in enumerate(rec.trajectory):
        lines.append(f"  pos {step:2d} {vp}")
    for u in rec.transcript:
        lines.append(f"  [step {u.step:2d}] {u.speaker}: {u.text}")
    end = "stopped" if rec.terminated else ("truncated" if rec.truncated else "running")
    m = " ".join(f"{k}={rec.metrics[k]:.3f}" for k in sorted(rec.metrics))
    lines.append(f"  {end}: {m}")
    return "\n".join(lines)


def gameplay_metrics(
    graph: NavGraph,
    trajectory: Sequence[str] | Sequence[int],
    end_panos: Sequence[str] | Sequence[int],
    radius: float = 3.0,
) -> dict[str, float]:
    """Game-play metrics against the goal region, as CVDN games define it.

    With start s = trajectory[0], final f = trajectory[-1], goal region E = end_panos, and g the goal
    viewpoint closest to s:

    - GP = min_{e in E} d(s, e) - min_{e in E} d(f, e)
    - NE = min_{e in E} d(f, e); SR = NE < radius; OSR = min over the trajectory of that distance < radius
    - PL = sum of edge lengths; SPL = SR * d(s, g) / max(PL, d(s, g))
    - nDTW = exp(-DTW(R, Q) / (3 m * |R|)), R = shortest path s -> g; SDTW = SR * nDTW

    (viewpoints may be given as ids or as graph indices)
    """
    ends = np.array([graph.idx(e) if isinstance(e, str) else int(e) for e in end_panos], dtype=np.int64)
    q = np.array([graph.idx(v) if isinstance(v, str) else int(v) for v in trajectory], dtype=np.int64)
    dist = graph.dist
    d_end = dist[q[:, None], ends]  # (T, E) distances of the visited viewpoints to the goal region
    near = d_end.min(axis=1)  # (T,)
    goal = int(ends[int(d_end[0].argmin())])
    ne = float(near[-1])
    sr = float(ne < radius)
    pl = float(dist[q[:-1], q[1:]].sum())
    sp = float(dist[q[0], goal])
    ref = np.array(graph.shortest_path_idx(int(q[0]), goal), dtype=np.int64)
    nd = M.ndtw_from_cost(dist[ref[:, None], q])
    return {
        "gp": float(near[0] - ne),
        "nav_error": ne,
        "sr": sr,
        "osr": float(near.min() < radius),
        "path_length": pl,
        "spl": sr * (sp / max(pl, sp) if sp > 0 else float(pl == 0)),
        "ndtw": nd,
        "sdtw": sr * nd,
    }
