"""The RL ask logit as an asking policy: ``--asking rl:DIR[:THRESHOLD]``.

``gameplay train finetune`` with ``learn_asking: true`` (:mod:`agents.finetune`) trains, jointly with
the navigator, a linear ask logit on the navigator's attended decoder state ``h~`` (and, with
``ask_timing`` / ``ask_uncertainty``, the dialog clock / the navigator's move entropy, as
:class:`agents.asking.head.HeadInputs` assembles them) and saves it beside the navigator as
``gameplay_heads.safetensors``. :class:`RLAsker` plays that logit deterministically:
it asks when ``sigmoid(logit) > threshold`` (default 0.5; training samples from the same probability).

The logit reads the decoder state of the navigator it was trained with, so, like
:class:`agents.asking.head.LearnedAsker`, it refuses any other navigator (compared by weight
fingerprint, :func:`agents.asking.head.navigator_fingerprint`, against the navigator saved in DIR)::

    gameplay play --navigator visitron:RUN --asking rl:RUN --mode general
"""

from __future__ import annotations

import weakref
from pathlib import Path

import torch
from torch import nn

from agents.asking.head import HeadInputs, LearnedAsker, navigator_fingerprint
from agents.checkpoints import resolve_checkpoint
from agents.finetune.train import HEADS_FILE, read_heads
from scenarios.errors import ScenarioError

__all__ = ["RLAsker", "RLAskerError", "HEADS_FILE"]

_TRAIN = "train one with `gameplay train finetune --navigator DIR --out RUN --set learn_asking=true`"


class RLAskerError(ScenarioError):
    """A folder without a trained RL ask logit, or a bad threshold."""


class _Logit(nn.Linear):
    """The saved ask logit as a head: attended state (B, D) -> logit (B,)."""

    def __init__(self, weight: torch.Tensor, bias: torch.Tensor):
        super().__init__(weight.numel(), 1)
        self.in_dim = weight.numel()
        with torch.no_grad():
            self.weight.copy_(weight.reshape(1, -1))
            self.bias.copy_(bias.reshape(1))
        self.eval()

    def forward(self, attended: torch.Tensor) -> torch.Tensor:
        return super().forward(attended.float()).squeeze(-1)


def _load_logit(folder: Path, spec: str) -> tuple[_Logit, HeadInputs]:
    """The ask logit saved in ``folder`` and its extra inputs; refuses a missing or an untrained
    (initial) one."""
    f = folder / HEADS_FILE
    if not f.is_file():
        raise RLAskerError(f"rl:{spec}: {folder} holds no {HEADS_FILE} (no RL ask logit); {_TRAIN}")
    state, inputs = read_heads(f)
    if "ask.weight" not in state or "ask.bias" not in state:
        raise RLAskerError(f"rl:{spec}: {f} has no ask logit (ask.weight, ask.bias)")
    w, b = state["ask.weight"].float(), state["ask.bias"].float()
    if not torch.any(w != 0) and float(b.reshape(-1)[0]) == -1.0:  # GameplayHeads' initial logit
        raise RLAskerError(
            f"rl:{spec}: the ask logit in {f} is untrained (the run had learn_asking off); {_TRAIN}"
        )
    return _Logit(w, b), HeadInputs(*inputs)


class RLAsker(LearnedAsker):
    """Asks when the RL ask logit's probability is strictly above ``threshold``.

    Implements :class:`gameplay.policy.AskingPolicy`; ``checkpoint`` is a ``gameplay train finetune``
    run (its ``best/``, else ``last/``) or one of its checkpoint folders. The navigator check and the
    probabilities are :class:`LearnedAsker`'s, against the navigator saved beside the logit.
    """

    what, strict = "rl ask logit", True

    def __init__(self, checkpoint: str | Path, threshold: float = 0.5):
        from agents.visitron.model import VisitronNavigator

        self.checkpoint = str(checkpoint)
        self.threshold = float(threshold)
        if not 0.0 <= self.threshold <= 1.0:
            raise RLAskerError(f"rl:{checkpoint}: threshold must be in [0, 1], got {self.threshold}")
        folder = resolve_checkpoint(checkpoint, "navigator")
        self.head, self.inputs = _load_logit(folder, self.checkpoint)
        own = VisitronNavigator.from_pretrained(folder)
        if int(own.config.decoder_hidden) + self.inputs.extra != self.head.in_dim:
            raise RLAskerError(
                f"rl:{checkpoint}: the ask logit has {self.head.in_dim} inputs, the navigator's "
                f"decoder {own.config.decoder_hidden} (+ {self.inputs.extra} extra)"
            )
        self.info = {"navigator": self.checkpoint, "navigator_fingerprint": navigator_fingerprint(own)}
        self._checked: weakref.WeakSet[nn.Module] = weakref.WeakSet()
