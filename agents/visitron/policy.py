"""The VISITRON navigator as a batched :class:`gameplay.policy.Policy` (``--navigator visitron:CHECKPOINT``).

Each slot keeps its decoder state and its encoder output; the encoder runs only for the slots whose
dialog (or target) changed since their last step, in one batch padded to the longest of them, and
then one decoder step runs for the whole batch. The encoder sees the panorama of the viewpoint where
the dialog last changed; the decoder sees the current one at every step. ``action_probs`` and
``peek`` are pure (they only fill the per-slot encoder cache, which depends on the observation alone).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.checkpoints import resolve_checkpoint
from agents.precision import autocast, resolve_bf16
from agents.scripted.common import ActionSpaceError
from agents.visitron.features import (
    StepBatch,
    VisitMemory,
    build_text,
    collate_text,
    featurize_steps,
    tags_of,
    visited_flags,
    visual_tokens,
)
from agents.visitron.model import DecoderState, VisitronNavigator
from gameplay.policy import reset_pairs, slot_ids

__all__ = [
    "VisitronNavigatorPolicy",
    "VisitronEnsemble",
    "visitron_navigator",
    "split_checkpoints",
    "pick_actions",
]


def _as_bool(v: bool | str) -> bool:
    return v.strip().lower() in ("1", "true", "yes", "on") if isinstance(v, str) else bool(v)


def pick_actions(probs: np.ndarray, rngs: Sequence[np.random.Generator] | None) -> list[int]:
    """One action per row of (B, A) ``probs``: the argmax, or a sample from each row's generator."""
    if rngs is None:
        return [int(np.argmax(p)) for p in probs]
    return [int(r.choice(len(p), p=p / p.sum())) for r, p in zip(rngs, probs)]


@dataclass
class _Slot:
    rng: np.random.Generator
    key: tuple[str, str] | None = None  # (target, dialog) of the cached encoding
    context: torch.Tensor | None = None  # (S, D) the decoder's projection of the encoder output
    ctx_mask: torch.Tensor | None = None  # (S,)
    h: torch.Tensor | None = None  # (D,)
    c: torch.Tensor | None = None  # (D,)
    prev: torch.Tensor | None = None  # (F+130,) or () previous action input
    memory: VisitMemory = field(default_factory=VisitMemory)  # places visited (visited_channel)


class VisitronNavigatorPolicy:
    """A trained VISITRON navigator playing in the env.

    Args:
        checkpoint: a checkpoint directory (``save_pretrained``) or the ``--out`` folder of a training run
            (:func:`agents.checkpoints.resolve_checkpoint`); ignored when ``model`` is given.
        sample: sample actions from the policy (seeded per slot) instead of the argmax.
        seed_offset: shifts the per-episode random streams (sampling only).
        bf16: run under bf16 autocast on CPU: true, false or auto (where the CPU computes bf16 natively).
        reencode_every_step: run the encoder at every step (the naive baseline of the benchmark).
        model, tokenizer: an in-memory model (training-time validation).
    """

    def __init__(
        self,
        checkpoint: str | Path = "",
        sample: bool | str = False,
        seed_offset: int | str = 0,
        bf16: bool | str = False,
        reencode_every_step: bool | str = False,
        model: VisitronNavigator | None = None,
        tokenizer: Any = None,
    ):
        from agents.text import load_tokenizer

        #: the checkpoint folder the model came from (None for an in-memory model)
        self.checkpoint_dir: Path | None = None
        if model is None:
            if not checkpoint:
                raise ValueError("visitron navigator: give a checkpoint directory, as visitron:DIR")
            checkpoint = self.checkpoint_dir = resolve_checkpoint(checkpoint, "navigator")
            model = VisitronNavigator.from_pretrained(checkpoint)
            tokenizer = load_tokenizer(str(checkpoint))
        elif tokenizer is None:
            tokenizer = load_tokenizer()
        self.model = model
        self.tokenizer = tokenizer
        self.cfg = model.config
        self.action_space = self.cfg.action_space
        self.sample = _as_bool(sample)
        self.seed_offset = int(seed_offset)
        self.bf16 = resolve_bf16(bf16, "visitron navigator: bf16")[0]
        self.reencode = _as_bool(reencode_every_step)
        self._slots: dict[int, _Slot] = {}

    # ------------------------------------------------------------------ Policy protocol
    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        fresh, pairs = reset_pairs(seeds, slots)
        if fresh:
            self._slots = {}
        for s, seed in pairs:
            self._slots[s] = self._new(seed)

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[int]:
        if not observations:
            return []
        sl = self._slot_ids(observations, slots)
        probs, step, out = self.decide(observations, sl)
        rngs = [self._slot(s).rng for s in sl] if self.sample else None
        actions = pick_actions(probs, rngs)
        self.advance(sl, observations, step, out, actions)
        return actions

    def action_probs(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> np.ndarray:
        """(B, A) probabilities over the env's navigator actions (ASK and illegal actions 0); pure."""
        if not observations:
            return np.zeros((0, 0))
        return self.decide(observations, self._slot_ids(observations, slots))[0]

    def attended(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> tuple[torch.Tensor, np.ndarray]:
        """The attended decoder state (B, D) of the step ``act`` would take next, and the action
        probabilities (B, A); pure (what a question-asking head reads)."""
        probs, _, out = self.decide(list(observations), self._slot_ids(observations, slots))
        return out.attended.detach().float(), probs

    def peek(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[int]:
        """The argmax actions, without advancing any state."""
        return [int(np.argmax(p)) for p in self.action_probs(observations, infos, slots)]

    # ------------------------------------------------------------------ internals
    def _new(self, seed: int) -> _Slot:
        return _Slot(rng=np.random.default_rng([7, self.seed_offset & 0xFFFFFFFF, seed & 0xFFFFFFFF]))

    def _slot(self, s: int) -> _Slot:
        st = self._slots.get(s)
        if st is None:
            st = self._slots[s] = self._new(0)
        return st

    _slot_ids = staticmethod(slot_ids)

    def advance(
        self,
        sl: list[int],
        observations: Sequence[Mapping[str, Any]],
        step: StepBatch,
        out: Any,
        actions: Sequence[int],
    ) -> None:
        """Advance the slots' decoder state (and visit memory) past the decoder step ``out`` that took
        ``actions`` at ``observations``."""
        prev = self.model.next_prev(step, torch.tensor(list(actions), dtype=torch.long))
        for i, s in enumerate(sl):
            st = self._slot(s)
            st.h, st.c, st.prev = out.state.h[i], out.state.c[i], prev[i]
            if self.cfg.visited_channel:
                st.memory.moved(observations[i], int(actions[i]))

    def _check(self, obs: Mapping[str, Any]) -> None:
        said = obs.get("action_space", self.action_space)  # the env says; hand-built observations may not
        if said != self.action_space:
            raise ActionSpaceError(
                f"visitron navigator: this checkpoint was trained for the {self.action_space!r} action space, "
                f"but the env plays {said!r}: play with --action-space {self.action_space}"
            )
        f = np.asarray(obs["observation"]).shape
        if f != (36, self.cfg.feature_dim):
            raise ValueError(
                f"visitron navigator: observation features of shape {f}, the checkpoint expects (36, {self.cfg.feature_dim})"
            )

    @torch.no_grad()
    def _encode(self, observations: Sequence[Mapping[str, Any]], sl: list[int]) -> None:
        """Encode the slots whose (target, dialog) changed; a new episode's decoder starts from [CLS]."""
        todo = []
        for i, s in enumerate(sl):
            o = observations[i]
            key = (str(o.get("target", "")), str(o.get("dialog", "")) if self.cfg.use_dialog else "")
            if self.reencode or self._slot(s).key != key:
                todo.append((i, s, key))
        if not todo:
            return
        cfg = self.cfg
        items, vis = [], []
        for i, _, key in todo:
            o = observations[i]
            tags = tags_of(str(o.get("tags", "")))
            items.append(
                build_text(self.tokenizer, key[0], key[1], tags, cfg.max_text_tokens, cfg.max_tag_tokens)
            )
            st = np.asarray(o["state"], dtype=np.float64)
            vis.append(
                visual_tokens(o["observation"], float(st[2]), float(st[3]), key[0], cfg.target_channel)
            )
        batch = collate_text(items, vis)
        with autocast(self.bf16):
            enc = self.model.encode(batch)
            init = self.model.init_state(enc)
        for j, (_, s, key) in enumerate(todo):
            st = self._slot(s)
            m = enc.mask[j]
            st.key, st.context, st.ctx_mask = key, enc.context[j][m].float(), m[m]
            if st.h is None or self.cfg.reset_on_dialog:
                st.h, st.c, st.prev = init.h[j].float(), init.c[j].float(), init.prev[j]

    @torch.no_grad()
    def decide(self, observations: Sequence[Mapping[str, Any]], sl: list[int]):
        """One batched decoder step for slots ``sl``, without advancing them: ``(probs (B, A), step,
        out)``; :meth:`advance` then moves the slots past the actions actually taken (the learner's, or
        another's, as the DAgger mixture does)."""
        self.model.eval()
        for o in observations:
            self._check(o)
        self._encode(observations, sl)
        slots = [self._slot(s) for s in sl]
        n_s = max(st.context.shape[0] for st in slots)
        b = len(slots)
        d = slots[0].context.shape[1]
        ctx = torch.zeros((b, n_s, d))
        cmask = torch.zeros((b, n_s), dtype=torch.bool)
        for i, st in enumerate(slots):
            n = st.context.shape[0]
            ctx[i, :n], cmask[i, :n] = st.context, True
        state = DecoderState(
            h=torch.stack([st.h for st in slots]),
            c=torch.stack([st.c for st in slots]),
            prev=torch.stack([st.prev for st in slots]),
        )
        mems = [st.memory for st in slots] if self.cfg.visited_channel else None
        step: StepBatch = featurize_steps(
            observations,
            self.action_space,
            use_target=self.cfg.target_channel,
            visited=visited_flags(mems, observations),
        ).to_torch()
        with autocast(self.bf16):
            out = self.model.decode_step(ctx, cmask, step, state)
        out.state.h, out.state.c = out.state.h.float(), out.state.c.float()
        probs = torch.softmax(out.logits.float(), dim=-1).numpy().astype(np.float64)
        probs[~step.mask.numpy()] = 0.0
        n_act = max(len(o["action_mask"]) for o in observations)
        full = np.zeros((b, n_act))
        w = min(n_act, probs.shape[1])
        full[:, :w] = probs[:, :w]
        full /= full.sum(axis=1, keepdims=True)
        return full, step, out


def split_checkpoints(spec: str | Path) -> list[str]:
    """The checkpoint directories of ``DIR`` or ``DIR1+DIR2+...`` (an ensemble)."""
    parts = [p.strip() for p in str(spec).split("+")]
    if any(not p for p in parts):
        raise ValueError(f"visitron navigator: empty checkpoint in {str(spec)!r} (write DIR or DIR1+DIR2)")
    return parts


class VisitronEnsemble:
    """Several trained VISITRON navigators acting as one (``--navigator visitron:DIR1+DIR2+...``).

    At each step every member scores the actions from its own encoder output and decoder state; the
    ensemble takes the mean of their probabilities, acts on it (argmax, or a seeded sample), and
    advances every member past that same action. Averaging seeds cuts the seed-to-seed variance of
    a model trained on a few hundred NDH instances. All members must share the action space, the
    observation features and the step limit.

    Args:
        checkpoints: ``"DIR1+DIR2+..."`` or a list of checkpoint directories (at least two).
        sample, seed_offset: as :class:`VisitronNavigatorPolicy`.
        options: passed to each member (``bf16``, ``reencode_every_step``).
    """

    def __init__(
        self,
        checkpoints: str | Sequence[str | Path],
        sample: bool | str = False,
        seed_offset: int | str = 0,
        **options: Any,
    ):
        paths = (
            split_checkpoints(checkpoints)
            if isinstance(checkpoints, (str, Path))
            else [str(c) for c in checkpoints]
        )
        if len(paths) < 2:
            raise ValueError("visitron ensemble: give at least two checkpoints, as visitron:DIR1+DIR2")
        self.checkpoints = paths
        self.members = [VisitronNavigatorPolicy(p, **options) for p in paths]
        first = self.members[0].cfg
        for path, m in zip(paths[1:], self.members[1:]):
            for name in ("action_space", "feature_dim", "max_steps"):
                if getattr(m.cfg, name) != getattr(first, name):
                    raise ValueError(
                        f"visitron ensemble: {path} has {name}={getattr(m.cfg, name)!r} but {paths[0]} has "
                        f"{getattr(first, name)!r}; ensemble members must agree on it"
                    )
        self.cfg = first
        self.action_space = first.action_space
        self.sample = _as_bool(sample)
        self.seed_offset = int(seed_offset)
        self._rngs: dict[int, np.random.Generator] = {}

    def _new_rng(self, seed: int) -> np.random.Generator:
        return np.random.default_rng([11, self.seed_offset & 0xFFFFFFFF, seed & 0xFFFFFFFF])

    def _rng(self, s: int) -> np.random.Generator:
        if s not in self._rngs:
            self._rngs[s] = self._new_rng(0)
        return self._rngs[s]

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        fresh, pairs = reset_pairs(seeds, slots)
        if fresh:
            self._rngs = {}
        for s, seed in pairs:
            self._rngs[s] = self._new_rng(seed)
        for m in self.members:
            m.reset(seeds, slots)

    def _steps(self, observations: Sequence[Mapping[str, Any]], sl: list[int]) -> tuple[np.ndarray, list]:
        outs = [m.decide(observations, sl) for m in self.members]
        probs = np.mean([o[0] for o in outs], axis=0)  # (B, A)
        return probs / probs.sum(axis=1, keepdims=True), outs

    def act(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[int]:
        if not observations:
            return []
        sl = slot_ids(observations, slots)
        probs, outs = self._steps(observations, sl)
        actions = pick_actions(probs, [self._rng(s) for s in sl] if self.sample else None)
        for m, (_, step, out) in zip(self.members, outs):
            m.advance(sl, observations, step, out, actions)
        return actions

    def action_probs(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> np.ndarray:
        """(B, A) mean of the members' action probabilities; pure."""
        if not observations:
            return np.zeros((0, 0))
        return self._steps(observations, slot_ids(observations, slots))[0]

    def peek(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]] | None = None,
        slots: Sequence[int] | None = None,
    ) -> list[int]:
        """The argmax actions of the mean, without advancing any state."""
        return [int(np.argmax(p)) for p in self.action_probs(observations, infos, slots)]


def visitron_navigator(
    checkpoint: str | Path = "", **options: Any
) -> VisitronNavigatorPolicy | VisitronEnsemble:
    """``visitron:DIR`` -> one navigator; ``visitron:DIR1+DIR2+...`` -> :class:`VisitronEnsemble`."""
    if "+" in str(checkpoint):
        return VisitronEnsemble(str(checkpoint), **options)
    return VisitronNavigatorPolicy(checkpoint, **options)
