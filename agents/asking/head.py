"""The question-asking head of VISITRON: when should the navigator ask instead of moving?

A randomly initialised two-layer feed-forward head, ``Linear(D, 256) - Tanh - Linear(256, 1)``, on the
attended decoder state ``h~`` (:attr:`agents.visitron.model.StepOutput.attended`, D = ``decoder_hidden``) of a
frozen, trained navigator; its sigmoid is the probability of asking at this step. It is trained by
:mod:`agents.asking.train` (``gameplay train asker``) and plays as the ``learned`` asking policy::

    gameplay play --navigator visitron:NAV_DIR --asking learned:ASKER_DIR[:THRESHOLD] --mode general ...

A checkpoint directory holds ``asker.safetensors`` (the head; its metadata has the sizes) and
``asker.json`` (the navigator checkpoint it was trained on, that navigator's weight fingerprint, the
training config and metrics), written together atomically (:func:`save_asker`); a training run keeps
it in ``OUT/head`` and loads as it (``learned:OUT``). The head reads the navigator's own decoder
state, so it refuses any other navigator (:class:`AskerNavigatorMismatch`).

The policy-search head of :mod:`agents.asking.search` (``gameplay train asker-search``) has the same
format: one ``Linear`` (``hidden`` 0) on :func:`score_rows` only (``score_features``, no
``attended_features``).
"""

from __future__ import annotations

import hashlib
import json
import weakref
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from agents.asking.policies import entropy
from agents.checkpoints import resolve_checkpoint, writing_folder
from scenarios.errors import ScenarioError, one_line

__all__ = [
    "AskerHead",
    "AskerNavigatorMismatch",
    "LearnedAsker",
    "navigator_fingerprint",
    "attended_states",
    "AskTimer",
    "TIMING_DIM",
    "UNCERTAINTY_DIM",
    "uncertainty_rows",
    "SCORE_DIM",
    "SCORE_FEATURES",
    "score_rows",
    "HeadInputs",
    "save_asker",
    "save_asker_run",
    "load_asker",
    "ASKER_FORMAT",
]

ASKER_FORMAT = "visitron-asker-1"
HEAD_HIDDEN = 256


class AskerNavigatorMismatch(ScenarioError):
    """The asking head was trained on another navigator (or the navigator is not a VISITRON one)."""


class AskerHead(nn.Module):
    """``Linear(D, 256) - Tanh - Linear(256, 1)``: head inputs (B, D) -> ask logit (B,); with
    ``hidden=0`` one ``Linear(D, 1)`` (the policy-search head of :mod:`agents.asking.search`)."""

    def __init__(self, in_dim: int, hidden: int = HEAD_HIDDEN):
        super().__init__()
        self.in_dim, self.hidden = int(in_dim), int(hidden)
        if self.hidden > 0:
            self.net = nn.Sequential(
                nn.Linear(self.in_dim, self.hidden), nn.Tanh(), nn.Linear(self.hidden, 1)
            )
        else:
            self.net = nn.Sequential(nn.Linear(self.in_dim, 1))

    def forward(self, attended: torch.Tensor) -> torch.Tensor:
        return self.net(attended).squeeze(-1)


# ----------------------------------------------------------------------------- navigator identity
_FINGERPRINTS: weakref.WeakKeyDictionary[nn.Module, str] = weakref.WeakKeyDictionary()


def navigator_fingerprint(model: nn.Module) -> str:
    """sha256 of a model's weights (names, shapes and float32 values, in name order); cached per model."""
    fp = _FINGERPRINTS.get(model)
    if fp is None:
        h = hashlib.sha256()
        for name, t in sorted(model.state_dict().items()):
            a = t.detach().cpu().contiguous()
            if a.is_floating_point():
                a = a.float()
            h.update(name.encode())
            h.update(str(tuple(a.shape)).encode())
            h.update(a.numpy().tobytes())
        fp = _FINGERPRINTS[model] = h.hexdigest()
    return fp


def attended_states(
    navigator: Any, observations: Sequence[Mapping[str, Any]], slots: Sequence[int]
) -> tuple[torch.Tensor, np.ndarray]:
    """The navigator's attended decoder state (B, D) at this step and its action probabilities (B, A),
    without advancing its state (the decoder step ``act`` would take next).

    Needs :class:`agents.visitron.policy.VisitronNavigatorPolicy` (its per-slot encoder cache and
    decoder state), through its pure ``attended`` method.
    """
    attended = getattr(navigator, "attended", None)
    if attended is None or not hasattr(navigator, "model"):
        raise AskerNavigatorMismatch(
            f"the learned asking head reads a VISITRON navigator's decoder state; {type(navigator).__name__} "
            "has none: play with --navigator visitron:DIR (the navigator the head was trained on)"
        )
    return attended(list(observations), None, [int(s) for s in slots])


TIMING_DIM = 3


def timing_row(step: int, questions: int, last_exchange: int) -> list[float]:
    """The head's optional dialog-clock inputs: steps since the last exchange (the start counts as one
    at step -1), questions so far and steps taken, each capped and scaled to about [0, 2]."""
    return [min(step - last_exchange, 20) / 10.0, min(questions, 20) / 10.0, min(step, 80) / 40.0]


class AskTimer:
    """The dialog clock of each slot, for heads trained with ``timing_features``: what the navigator
    itself knows (no privileged fact). It must see every decision where ASK is legal: it infers that an
    exchange happened at the previous decision from the game's question count (``obs["state"][1]``)."""

    def __init__(self) -> None:
        self._slots: dict[int, tuple[int, int, int]] = {}  # slot -> (step, questions, last exchange step)

    def reset(self, slots: Sequence[int] | None = None) -> None:
        if slots is None:
            self._slots.clear()
        for s in slots or ():
            self._slots.pop(int(s), None)

    def features(self, observations: Sequence[Mapping[str, Any]], slots: Sequence[int]) -> torch.Tensor:
        """(B, TIMING_DIM) clock inputs at this decision (and the clocks advanced to it)."""
        rows = []
        for obs, slot in zip(observations, slots):
            step, questions = int(obs["state"][0]), int(obs["state"][1])
            prev = self._slots.get(int(slot))
            last = -1 if prev is None else (prev[0] if questions > prev[1] else prev[2])
            self._slots[int(slot)] = (step, questions, last)
            rows.append(timing_row(step, questions, last))
        return torch.tensor(rows, dtype=torch.float32).reshape(len(rows), TIMING_DIM)


UNCERTAINTY_DIM = 2


def uncertainty_rows(probs: np.ndarray | torch.Tensor) -> torch.Tensor:
    """(B, UNCERTAINTY_DIM) the head's optional uncertainty inputs from the navigator's action
    probabilities (B, A): the entropy in nats (halved, about [0, 2]), what ``uncertainty:T`` thresholds,
    and the top probability."""
    p = np.asarray(probs, dtype=np.float64).reshape(len(probs), -1)
    return torch.from_numpy(np.stack([entropy(p) / 2.0, p.max(axis=1)], axis=1)).float()


SCORE_FEATURES = ("entropy", "top_p", "since", "questions", "step", "stop_p", "fresh", "start")
SCORE_DIM = len(SCORE_FEATURES)


def score_rows(probs: np.ndarray | torch.Tensor, clock: torch.Tensor) -> torch.Tensor:
    """(B, SCORE_DIM) the inputs of the policy-search head (:mod:`agents.asking.search`), from the
    navigator's action probabilities (B, A; STOP is action 0) and the clock rows (B, TIMING_DIM) of
    :func:`timing_row`: the entropy in nats (unscaled, what ``uncertainty:T`` thresholds), the top
    probability, steps since the last exchange (capped at 10, / 5), questions so far (capped at 10, /
    5), steps taken (/ 20), the STOP probability, whether the last exchange was at most 2 steps ago,
    and whether this is the first step."""
    p = np.asarray(probs, dtype=np.float64).reshape(len(probs), -1)
    c = np.asarray(clock, dtype=np.float64).reshape(len(p), TIMING_DIM)
    since, questions, step = np.rint(c[:, 0] * 10), np.rint(c[:, 1] * 10), np.rint(c[:, 2] * 40)
    rows = [
        entropy(p),
        p.max(axis=1),
        np.minimum(since, 10) / 5.0,
        np.minimum(questions, 10) / 5.0,
        step / 20.0,
        p[:, 0],
        (since <= 2).astype(np.float64),
        (step == 0).astype(np.float64),
    ]
    return torch.from_numpy(np.stack(rows, axis=1)).float()


class HeadInputs:
    """What the head reads: the attended state h~ (D; ``attended``), the dialog clock (``timing``, kept
    per slot by an :class:`AskTimer`), the navigator's uncertainty (``uncertainty``,
    :func:`uncertainty_rows`) and the policy-search features (``score``, :func:`score_rows`).
    ``clock`` must see every decision where ASK is legal; ``assemble`` joins the parts, in that order."""

    def __init__(
        self, timing: bool = False, uncertainty: bool = False, score: bool = False, attended: bool = True
    ):
        self.timing, self.uncertainty = bool(timing), bool(uncertainty)
        self.score, self.attended = bool(score), bool(attended)
        self.timer = AskTimer() if self.timing or self.score else None

    @classmethod
    def of(cls, info: Mapping[str, Any]) -> HeadInputs:
        """The inputs of a head from its ``asker.json`` (or a config dict with the same keys)."""
        return cls(
            bool(info.get("timing_features")),
            bool(info.get("uncertainty_features")),
            bool(info.get("score_features")),
            bool(info.get("attended_features", True)),
        )

    @property
    def extra(self) -> int:
        """Input width beside h~."""
        return (
            (TIMING_DIM if self.timing else 0)
            + (UNCERTAINTY_DIM if self.uncertainty else 0)
            + (SCORE_DIM if self.score else 0)
        )

    def width(self, decoder_hidden: int) -> int:
        """The head's input width on a navigator with this decoder size."""
        return (int(decoder_hidden) if self.attended else 0) + self.extra

    def reset(self, slots: Sequence[int]) -> None:
        """Restart the clocks of these slots."""
        if self.timer is not None:
            self.timer.reset(slots)

    def clock(self, observations: Sequence[Mapping[str, Any]], slots: Sequence[int]) -> torch.Tensor | None:
        """(B, TIMING_DIM) the clocks at this decision (advanced to it), or None when no part reads them."""
        return None if self.timer is None else self.timer.features(observations, slots)

    def assemble(self, att: torch.Tensor, probs: np.ndarray, clock: torch.Tensor | None) -> torch.Tensor:
        """(B, width) the head's input rows from h~ (B, D), the action probabilities (B, A) and the
        clock rows of the same decisions."""
        parts = [att] if self.attended else [att.new_zeros((att.shape[0], 0))]
        if self.timing and clock is not None:
            parts.append(clock)
        if self.uncertainty:
            parts.append(uncertainty_rows(probs))
        if self.score:
            if clock is None:
                raise ValueError("the policy-search features need the dialog clock")
            parts.append(score_rows(probs, clock))
        return torch.cat(parts, dim=1) if len(parts) > 1 else parts[0]

    def __call__(
        self,
        att: torch.Tensor,
        probs: np.ndarray,
        observations: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
    ) -> torch.Tensor:
        """``assemble`` with the clocks advanced to this decision."""
        return self.assemble(att, probs, self.clock(observations, slots))


# ----------------------------------------------------------------------------- checkpoints
def save_asker(head: AskerHead, path: str | Path, info: Mapping[str, Any]) -> Path:
    """Write checkpoint folder ``path``: ``asker.safetensors`` and ``asker.json`` (``info`` must name the
    navigator and its fingerprint), both at once (:func:`agents.checkpoints.writing_folder`: the folder
    is replaced whole, so a kill leaves the previous head or the new one, never one file of each)."""
    from safetensors.torch import save_file

    for key in ("navigator", "navigator_fingerprint"):
        if key not in info:
            raise ValueError(f"save_asker: info needs {key!r}")
    meta = {
        "format": "pt",
        "checkpoint_format": ASKER_FORMAT,
        "in_dim": str(head.in_dim),
        "hidden": str(head.hidden),
        "navigator_fingerprint": str(info["navigator_fingerprint"]),
    }
    state = {k: v.detach().contiguous().cpu() for k, v in head.state_dict().items()}
    full = {"checkpoint_format": ASKER_FORMAT, "in_dim": head.in_dim, "hidden": head.hidden, **dict(info)}
    with writing_folder(path) as tmp:
        save_file(state, str(tmp / "asker.safetensors"), metadata=meta)
        (tmp / "asker.json").write_text(json.dumps(full, indent=2) + "\n")
    return Path(path)


def save_asker_run(head: AskerHead, out: str | Path, info: Mapping[str, Any]) -> Path:
    """Save the head of a training run into ``OUT/head`` (:func:`save_asker`); the files of an earlier
    release's run, which kept them in ``OUT`` itself (and would be loaded first), go."""
    out = Path(out)
    path = save_asker(head, out / "head", info)
    for name in ("asker.safetensors", "asker.json"):
        (out / name).unlink(missing_ok=True)
    return path


def load_asker(path: str | Path) -> tuple[AskerHead, dict[str, Any]]:
    """(head in eval mode, info) of a checkpoint written by :func:`save_asker`."""
    from safetensors import safe_open
    from safetensors.torch import load_file

    p = resolve_checkpoint(path, "asker")
    wfile, jfile = p / "asker.safetensors", p / "asker.json"
    try:
        info = json.loads(jfile.read_text())
    except (OSError, ValueError) as exc:  # unreadable, not UTF-8, not JSON
        raise ScenarioError(f"{jfile}: not an asking head's asker.json ({one_line(exc)})") from None
    if not isinstance(info, dict):
        raise ScenarioError(f"{jfile}: not an asking head's asker.json (expected a JSON object)")
    try:
        with safe_open(str(wfile), framework="pt") as f:
            meta = f.metadata() or {}
        weights = load_file(str(wfile))
    except Exception as exc:  # safetensors' own error: a truncated or damaged file
        if not (type(exc).__module__.startswith("safetensors") or isinstance(exc, OSError)):
            raise
        raise ScenarioError(f"{wfile}: damaged ({one_line(exc)[:300]})") from None
    if meta.get("navigator_fingerprint") != info.get("navigator_fingerprint"):
        raise ScenarioError(f"{p}: asker.json and asker.safetensors name different navigators")
    try:
        head = AskerHead(int(meta.get("in_dim", info["in_dim"])), int(meta.get("hidden", info["hidden"])))
        head.load_state_dict(weights)
    except KeyError as exc:
        raise ScenarioError(f"{jfile}: missing field {exc}") from None
    except (TypeError, ValueError, OverflowError, RuntimeError) as exc:  # sizes, or weights of another head
        raise ScenarioError(
            f"{p}: asker.json and asker.safetensors do not fit ({one_line(exc)[:300]})"
        ) from None
    head.eval()
    return head, info


# ----------------------------------------------------------------------------- the asking policy
class LearnedAsker:
    """The learned asking policy: ask when the head's probability is at least ``threshold``.

    Implements :class:`gameplay.policy.AskingPolicy`; the navigator passed to :meth:`should_ask` must be
    the VISITRON navigator the head was trained on (same weights), else :class:`AskerNavigatorMismatch`.
    """

    #: how messages name it, and whether it asks only strictly above the threshold
    what, strict = "learned asker", False

    def __init__(self, checkpoint: str | Path, threshold: float = 0.5):
        self.checkpoint = str(checkpoint)
        self.head, self.info = load_asker(checkpoint)
        self.threshold = float(threshold)
        if not 0.0 <= self.threshold <= 1.0:
            raise ScenarioError(f"learned asker: threshold must be in [0, 1], got {self.threshold}")
        self._checked: weakref.WeakSet[nn.Module] = weakref.WeakSet()
        self.inputs = HeadInputs.of(self.info)

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        """Restart the dialog clocks of these slots (the rest of the per-episode state is the navigator's)."""
        self.inputs.reset(list(range(len(seeds))) if slots is None else slots)

    def check_navigator(self, navigator: Any) -> None:
        """Raise :class:`AskerNavigatorMismatch` unless ``navigator`` is the one the head was trained on."""
        model = getattr(navigator, "model", None)
        if not isinstance(model, nn.Module) or not hasattr(navigator, "attended"):
            raise AskerNavigatorMismatch(
                f"{self.what} {self.checkpoint}: needs the VISITRON navigator it was trained on "
                f"({self.info['navigator']}), got {type(navigator).__name__}"
            )
        if model in self._checked:
            return
        if navigator_fingerprint(model) != self.info["navigator_fingerprint"]:
            raise AskerNavigatorMismatch(
                f"{self.what} {self.checkpoint} was trained on the navigator {self.info['navigator']} and "
                "reads its decoder state; this navigator has other weights: play with "
                f"--navigator visitron:{self.info['navigator']}"
            )
        hidden = getattr(model.config, "decoder_hidden", None)
        if hidden is not None and self.inputs.width(hidden) != self.head.in_dim:
            raise AskerNavigatorMismatch(
                f"{self.what} {self.checkpoint}: decoder size differs from the head's"
            )
        self._checked.add(model)

    @torch.no_grad()
    def probabilities(
        self, observations: Sequence[Mapping[str, Any]], slots: Sequence[int], navigator: Any
    ) -> np.ndarray:
        """(B,) the head's probability of asking at this step."""
        if not observations:
            return np.zeros(0)
        self.check_navigator(navigator)
        att, probs = attended_states(navigator, observations, slots)
        return (
            torch.sigmoid(self.head(self.inputs(att, probs, observations, slots))).numpy().astype(np.float64)
        )

    def should_ask(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
        navigator: Any,
    ) -> list[bool]:
        probs = self.probabilities(observations, slots, navigator)
        return [bool(p > self.threshold if self.strict else p >= self.threshold) for p in probs]
