"""``gameplay train asker``: the question-asking head of VISITRON (evaluation: :mod:`agents.asking.eval`).

The navigator (a ``gameplay train navigator`` checkpoint) is frozen; the head (:class:`agents.asking.head.
AskerHead`) reads its attended decoder state at each step and is trained with class-weighted binary
cross-entropy to predict *ask* vs *navigate*. Two label sources:

* **human** (NDH games of the navigator's training houses, rebuilt whole): the navigator is walked
  along the trajectory the human navigator actually took (``Game.human_path``, the positions that
  dialog ``nav_idx`` indexes, not shortest-path hop counts), and at node t its encoder sees only the
  turns said before it decides at t (``nav_idx < t``): positive = a question was asked at node t.
  After a question at t the encoder is rerun with that exchange before the move, exactly as in play
  (:class:`agents.visitron.policy.VisitronNavigatorPolicy`). The released VISITRON code gets both
  wrong (hop-count indices; every step sees the whole dialog).
* **oracle** (any house, any navigator): the navigator plays general game-play with the template
  questioner and guide (dialogs driven by ``oracle_drivers``); at each step where it may ask, the label
  is the ``oracle`` rule: 1 when its next move would leave the shortest path to the goal.

The head is selected by the weighted loss on the validation houses of the navigator's split (human
and oracle labels there) and saved in ``OUT/head`` (the run folder loads as it); ``OUT/head/asker.json``
records the navigator checkpoint and its fingerprint.
"""

from __future__ import annotations

import argparse
import io
import json
import pickle
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from agents.asking.head import AskerHead, HeadInputs, navigator_fingerprint, save_asker_run
from agents.asking.labels import LabelledSteps, TeacherRules, counterfactual_rollouts, rule_rollouts
from agents.checkpoints import resolve_checkpoint, write_file
from agents.config import config_to_dict, run_trainer
from scenarios.errors import ScenarioError
from scenarios.scene import Game

__all__ = [
    "AskerTrainConfig",
    "LabelledSteps",
    "visible_dialog",
    "replay_human",
    "train",
    "main",
    "load_navigator",
    "navigator_info",
    "head_metrics",
]


@dataclass
class AskerTrainConfig:
    """Training run of the question-asking head on a frozen navigator."""

    navigator: str = ""
    "navigator checkpoint directory (``--navigator`` overrides it)"
    ndh: str = ""
    "NDH file (relative to the data directory); empty = the navigator's training file. Split by house as the navigator's"
    human: bool = True
    "use the human labels of the NDH training games"
    human_weight: float = 1.0
    "share of the loss for the human labels"
    oracle_procedural_houses: int = 30
    "procedural houses whose games give oracle-rule labels (0 = none)"
    oracle_procedural_seed: int = 2
    "SEED of procedural:N:SEED for the oracle labels"
    oracle_ndh_train: bool = True
    "also play the NDH training games (real training houses) for oracle-rule labels"
    oracle_cvdn_train: bool = False
    "also play the CVDN games of the navigator's training houses (the train-split houses outside its NDH \
validation and test houses, as gameplay train dagger splits them); then the CVDN games of its validation \
houses join the validation rollouts"
    oracle_drivers: str = "oracle,random:0.25,every:4"
    "asking policies that drive the dialog during the teacher-rule rollouts (each plays every game); \
'teacher' = the rules themselves"
    oracle_weight: float = 1.0
    "share of the loss for the teacher-rule labels"
    rule_wrong: bool = True
    "teacher rule: ask when the navigator's argmax move differs from the oracle's"
    rule_regress_k: int = 0
    "teacher rule: ask when it is farther from the goal than k navigation steps ago (0 = off)"
    rule_revisit: bool = False
    "teacher rule: ask when it stands on a node it stood on at an earlier step"
    rule_entropy: float = 0.0
    "teacher rule: ask when the entropy of its move distribution is above this, in nats (0 = off)"
    counterfactual_states: int = 0
    "sampled states per driver and game set whose label is the value of asking there (0 = none)"
    counterfactual_drivers: str = "never,every:4"
    "asking policies that lead to the sampled states"
    counterfactual_after: str = "never"
    "asking policy after the fork (never: the value of this one question)"
    counterfactual_margin: float = 0.5
    "label 1 when asking gains more than this many metres of GP"
    counterfactual_fork_max: int = 20
    "fork steps are drawn uniformly from 0 .. this - 1"
    counterfactual_weight: float = 1.0
    "share of the loss for the counterfactual labels"
    counterfactual_soft: float = 0.0
    "> 0: train on soft targets sigmoid((value - margin) / this many metres) instead of the hard labels, \
so the head regresses the value of asking through its BCE (the targets' side of 0.5 is the hard label)"
    max_steps: int = 40
    "navigation steps per rollout episode (general game-play)"
    max_turns: int = 20
    "question exchanges per rollout episode"
    timing_features: bool = False
    "the head also reads the dialog clock (steps since the last exchange, questions so far, steps taken: \
facts the navigator has), not only the navigator's attended state"
    uncertainty_features: bool = False
    "the head also reads the entropy and the top probability of the navigator's action distribution \
(what uncertainty:T thresholds)"
    pos_weight: float = 0.0
    "BCE weight of the positives; 0 = per source, negatives / positives (class-balanced)"
    epochs: int = 60
    "passes over the labelled steps"
    batch_size: int = 256
    "steps per optimizer step"
    lr: float = 1e-3
    "Adam learning rate"
    weight_decay: float = 1e-4
    "AdamW weight decay"
    threshold: float = 0.5
    "decision threshold stored with the head (LearnedAsker's default is 0.5; ``learned:DIR:T`` overrides)"
    rollout_batch: int = 16
    "episodes in flight during the oracle rollouts"
    guide_blind: bool = False
    "the rollouts' games with the blind guide (guide_blind, filter localizer; docs/localization.md), where the template questioner says where the navigator is"
    seed: int = 0
    "seed of the head init, the batches and the rollouts"
    threads: int = 0
    "torch threads (0 = torch's default)"


# ----------------------------------------------------------------------------- human labels
def visible_dialog(game: Game, t: int, after_asking: bool = False) -> str:
    """The dialog text the navigator has at node t of the human trajectory: the turns said at earlier
    nodes (``nav_idx < t``), or also those said at t (``after_asking``: the exchange at t is over)."""
    from agents.visitron.data import dialog_text

    return dialog_text(d for d in game.dialog if d.nav_idx < t or (after_asking and d.nav_idx == t))


@torch.no_grad()
def replay_human(
    model: Any, tokenizer: Any, sim: Any, games: Sequence[Game], inputs: Any = None
) -> LabelledSteps:
    """Walk the frozen navigator along each game's human trajectory; one labelled step per node but the
    last (label 1 = the human asked there, :func:`scenarios.datasets.asking_labels`).

    The games are played by :meth:`agents.visitron.data.Simulator.walk` (the env's observations),
    each on its own. The encoder is rerun when the visible dialog changes (with the panorama and tags
    of that node), the decoder state starts from the first encoding's [CLS] and advances with the
    human's moves, exactly as :class:`agents.visitron.policy.VisitronNavigatorPolicy` does in play.
    ``inputs`` (:class:`agents.asking.head.HeadInputs`) says what else each step gets: the dialog clock
    (:func:`agents.asking.head.timing_row`) of the human dialog before it, the navigator's uncertainty.
    """
    from agents.visitron.data import NavExample

    if model.config.action_space != "viewpoint":
        raise ScenarioError(
            "the asking head is trained for viewpoint-selection navigators (action_space 'viewpoint')"
        )
    model.eval()
    inputs = inputs or HeadInputs()
    replays = []
    for game in games:
        path = list(game.human_path)
        if len(path) < 2:
            continue
        if any(a == b for a, b in zip(path, path[1:])):
            raise ScenarioError(f"game {game.game_id}: the human trajectory repeats a viewpoint in a row")
        replays.append(_HumanReplay(model, tokenizer, inputs, game))
    examples = [
        NavExample("ndh", g.scan, g.target, "", tuple(g.human_path), g.start_heading, g.end_panos)
        for g in (r.game for r in replays)
    ]

    def decide(slots: list[int], states: list[Any], obs: list[dict], infos: list[dict]) -> list[int]:
        return [replays[k].step(st, o) for k, st, o in zip(slots, states, obs)]

    sim.walk(examples, "viewpoint", decide, goal="end_panos")
    xs = [x for r in replays for x in r.xs]
    if not xs:
        return LabelledSteps.empty(inputs.width(model.config.decoder_hidden))
    ys = [y for r in replays for y in r.ys]
    gids = [r.game.game_id for r in replays for _ in r.xs]
    return LabelledSteps(torch.stack(xs), torch.tensor(ys, dtype=torch.float32), gids)


class _HumanReplay:
    """One game of :func:`replay_human`: the human's moves, and a labelled step at each node but the last."""

    def __init__(self, model: Any, tokenizer: Any, inputs: Any, game: Game):
        from agents.visitron.features import new_memories
        from scenarios.datasets import asking_labels

        self.model, self.tokenizer, self.inputs, self.game = model, tokenizer, inputs, game
        self.labels = asking_labels(game)
        self.t = 0  # the node reached
        self.ctx = self.cmask = self.state = self.key = None
        self.mems = new_memories(model.config, 1)
        self.xs: list[torch.Tensor] = []
        self.ys: list[int] = []

    def step(self, st: Any, obs: dict) -> int:
        """The human's move at node ``t`` (STOP at the last node), after labelling the step."""
        from agents.visitron.data import teacher_toward
        from agents.visitron.features import featurize_steps, visited_flags
        from agents.visitron.model import DecoderState

        path, t, model = self.game.human_path, self.t, self.model
        if t == len(path) - 1:
            return teacher_toward(st, st.pos)  # STOP: the walk is over
        step = featurize_steps(
            [obs],
            "viewpoint",
            use_target=model.config.target_channel,
            visited=visited_flags(self.mems, [obs]),
        ).to_torch()
        out = self._decide(t, obs, step)
        a = teacher_toward(st, st.graph.idx(path[t + 1]))
        self.state = DecoderState(out.state.h, out.state.c, model.next_prev(step, torch.tensor([a])))
        if self.mems is not None:
            self.mems[0].moved(obs, a)
        self.t += 1
        return a

    def _decide(self, t: int, obs: dict, step: Any) -> Any:
        """The decoder step at node ``t`` before asking (labelled), and after the exchange said there
        (if any): the move is decided by the last of them."""
        from agents.asking.head import timing_row
        from agents.visitron.data import encoder_batch, encoder_inputs

        model, cfg, game = self.model, self.model.config, self.game
        for after in (False, True):
            dialog = visible_dialog(game, t, after)
            if after and dialog == self.key:
                break  # nothing was asked here: the move uses the same decoder step
            if dialog != self.key:
                item = encoder_inputs(self.tokenizer, cfg, game.target, dialog, obs["tags"], obs)
                enc = model.encode(encoder_batch(self.tokenizer, cfg, [item]))
                self.ctx, self.cmask, self.key = enc.context, enc.mask, dialog
                if self.state is None:
                    self.state = model.init_state(enc)
            out = model.decode_step(self.ctx, self.cmask, step, self.state)
            if not after:
                asked = [k for k in game.ask_nodes if k < t]
                clock = (
                    torch.tensor([timing_row(t, len(asked), max(asked, default=-1))])
                    if self.inputs.timer is not None
                    else None
                )
                probs = torch.softmax(out.logits.float(), dim=-1).masked_fill(~step.mask, 0.0).numpy()
                self.xs.append(self.inputs.assemble(out.attended.float(), probs, clock)[0])
                self.ys.append(self.labels[t])
        return out


# ----------------------------------------------------------------------------- training
def _weights(y: torch.Tensor, share: float, pos_weight: float) -> torch.Tensor:
    """Per-step loss weights of one source: positives weighted ``pos_weight`` (0 = negatives / positives),
    normalised to sum to ``share``."""
    pos = float((y > 0.5).sum())  # soft targets count by their side of 0.5
    neg = float(len(y)) - pos
    pw = pos_weight if pos_weight > 0 else (neg / pos if pos > 0 else 1.0)
    w = torch.where(y > 0.5, torch.full_like(y, pw), torch.ones_like(y))
    return w * (share / max(float(w.sum()), 1e-9))


def _weighted_loss(head: AskerHead, x: torch.Tensor, y: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    return (F.binary_cross_entropy_with_logits(head(x), y, reduction="none") * w).sum() / w.sum().clamp(
        min=1e-9
    )


def head_metrics(head: AskerHead, data: LabelledSteps, threshold: float) -> dict[str, float]:
    from gameplay.metrics import asking_metrics

    if not len(data):
        return {}
    with torch.no_grad():
        p = torch.sigmoid(head(data.x)).numpy()
    m = asking_metrics(p >= threshold, data.y.numpy() > 0.5)
    m["auc"] = _auc(p, data.y.numpy() > 0.5)
    m["positives"] = float(data.positives)
    return {k: round(float(v), 4) for k, v in m.items()}


def _auc(p: np.ndarray, y: np.ndarray) -> float:
    """Area under the ROC curve (rank statistic; 0.5 when one class is missing)."""
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if not n_pos or not n_neg:
        return 0.5
    order = np.argsort(p, kind="mergesort")
    ranks = np.empty(len(p))
    ranks[order] = np.arange(1, len(p) + 1)
    for v in np.unique(p):  # average ranks of ties
        m = p == v
        if m.sum() > 1:
            ranks[m] = ranks[m].mean()
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def navigator_info(nav_dir: Path) -> dict[str, Any]:
    """The ``config.json`` of a navigator checkpoint (or of the checkpoint of a training run)."""
    return json.loads((resolve_checkpoint(nav_dir, "navigator") / "config.json").read_text())


def load_navigator(nav_dir: Path) -> tuple[Any, Any, Any, dict]:
    """(model in eval mode, tokenizer, feature store or None, checkpoint info)."""
    from agents.text import load_tokenizer
    from agents.visitron.model import VisitronNavigator

    nav_dir = resolve_checkpoint(nav_dir, "navigator")
    info = navigator_info(nav_dir)
    model = VisitronNavigator.from_pretrained(nav_dir)
    model.eval()
    for p in model.parameters():
        p.requires_grad_(False)
    feats = None
    if info.get("features_tsv"):
        from scenarios.features import ImageFeatureTSV

        feats = ImageFeatureTSV(info["features_tsv"])
    return model, load_tokenizer(str(nav_dir)), feats, info


def _splits(cfg: AskerTrainConfig, nav_info: Mapping[str, Any], data_dir: Path):
    """(ndh path, train, val, test instances) split by house as the navigator's training run did."""
    from agents.visitron.train import split_ndh

    ndh, fractions = _split_args(cfg.ndh, nav_info)
    path = data_dir / ndh
    tr, va, te = split_ndh(path, *fractions)
    return path, tr, va, te


def _split_args(ndh: str, nav_info: Mapping[str, Any]) -> tuple[str, tuple[float, float, int]]:
    """(NDH file, (test_fraction, val_fraction, split_seed)) of the navigator's house split; ``ndh``
    (when not empty) replaces the navigator's NDH file."""
    tc = nav_info.get("train_config") or {}
    ndh = ndh or tc.get("ndh") or "ndh/val_seen.json"
    return ndh, (
        float(tc.get("test_fraction", 0.33)),
        float(tc.get("val_fraction", 0.15)),
        int(tc.get("split_seed", 0)),
    )


def _rollout_sets(
    cfg: AskerTrainConfig, nav_info: Mapping[str, Any], data_dir: Path, sim: Any, train_g: list, val_g: list
) -> tuple[list[tuple[Any, Any]], list[tuple[Any, Any]]]:
    """(training, validation) rollouts as (game set, features or None): procedural houses, the NDH games
    of the navigator's training houses, the CVDN games of its training houses; NDH (and CVDN) validation."""
    from agents.dagger.houses import cvdn_spec, house_split
    from scenarios.sets import GameSet, load_game_set

    def ndh(name: str, games: list) -> tuple[Any, Any]:
        return GameSet(name, {g.scan: sim.scenes[g.scan] for g in games}, games), sim.features

    train, val = [], [ndh("ndh-val", val_g)]
    if cfg.oracle_procedural_houses > 0:
        spec = f"procedural:{cfg.oracle_procedural_houses}:{cfg.oracle_procedural_seed}"
        train.append((load_game_set(spec), None))
    if cfg.oracle_ndh_train:
        train.append(ndh("ndh-train", train_g))
    if cfg.oracle_cvdn_train:
        ndh, fractions = _split_args(cfg.ndh, nav_info)
        split = house_split(data_dir, ndh, *fractions)
        train.append((load_game_set(cvdn_spec(split.train), str(data_dir)), None))
        if split.val:
            val.append((load_game_set(cvdn_spec(split.val), str(data_dir)), None))
    return train, val


def teacher_rules(cfg: AskerTrainConfig) -> TeacherRules:
    """The switchable teacher rules of the config."""
    return TeacherRules(cfg.rule_wrong, cfg.rule_regress_k, cfg.rule_revisit, cfg.rule_entropy)


def _extract(
    cfg: AskerTrainConfig, model: Any, tokenizer: Any, feats: Any, nav_info: Mapping[str, Any], data_dir: Path
) -> dict[str, LabelledSteps]:
    """The labelled steps of every source, for training and validation: human labels, teacher-rule
    labels ("oracle") and counterfactual labels, all three on the navigator's own states."""
    from agents.visitron.data import Simulator
    from agents.visitron.eval import load_scenes
    from agents.visitron.policy import VisitronNavigatorPolicy
    from scenarios.datasets import reconstruct_games

    ndh_path, tr, va, _ = _splits(cfg, nav_info, data_dir)
    train_g, val_g = reconstruct_games(tr, path=ndh_path), reconstruct_games(va, path=ndh_path)
    scenes = load_scenes(data_dir, [g.scan for g in train_g + val_g])
    sim = Simulator(scenes, feats)
    inputs = HeadInputs(cfg.timing_features, cfg.uncertainty_features)
    dim = int(model.config.decoder_hidden) + inputs.extra
    steps = {
        "human": replay_human(model, tokenizer, sim, train_g, inputs)
        if cfg.human
        else LabelledSteps.empty(dim),
        "human_val": replay_human(model, tokenizer, sim, val_g, inputs),
    }
    policy = VisitronNavigatorPolicy(model=model, tokenizer=tokenizer)
    train_sets, val_sets = _rollout_sets(cfg, nav_info, data_dir, sim, train_g, val_g)
    roll = dict(seed=cfg.seed, max_steps=cfg.max_steps, max_turns=cfg.max_turns, batch_size=cfg.rollout_batch)
    roll.update(timing=cfg.timing_features, uncertainty=cfg.uncertainty_features, guide_blind=cfg.guide_blind)
    drivers = [d.strip() for d in cfg.oracle_drivers.split(",") if d.strip()]
    for key, sets in (("oracle", train_sets), ("oracle_val", val_sets)):
        on = cfg.oracle_weight > 0 or key == "oracle_val"
        rules = teacher_rules(cfg)
        parts = [rule_rollouts(policy, gs, drivers, rules, features=f, **roll)[0] for gs, f in sets if on]
        steps[key] = LabelledSteps.cat(parts, dim)
    cf_drivers = [d.strip() for d in cfg.counterfactual_drivers.split(",") if d.strip()]
    cf = dict(
        states_per_driver=cfg.counterfactual_states,
        after=cfg.counterfactual_after,
        margin=cfg.counterfactual_margin,
        fork_max=cfg.counterfactual_fork_max,
    )
    for key, sets in (("counterfactual", train_sets), ("counterfactual_val", val_sets)):
        on = cfg.counterfactual_states > 0 and cfg.counterfactual_weight > 0
        parts = [
            counterfactual_rollouts(policy, gs, cf_drivers, **cf, features=f, **roll) for gs, f in sets if on
        ]
        steps[key] = LabelledSteps.cat(parts, dim)
    return steps


def _cached_steps(
    cfg: AskerTrainConfig, out: Path, fingerprint: str, extract: Any
) -> dict[str, LabelledSteps]:
    """``extract()``, cached in ``OUT/steps.pt`` under the navigator's fingerprint and the data fields."""
    cfg_dict = config_to_dict(cfg)
    prefixes = (
        "oracle_",
        "rule_",
        "counterfactual_",
        "ndh",
        "max_",
        "seed",
        "human",
        "timing_",
        "uncertainty_",
        "guide_blind",
    )
    data_keys = [k for k in cfg_dict if k.startswith(prefixes) and not k.endswith(("_weight", "_soft"))]
    cache_key = {"navigator_fingerprint": fingerprint, **{k: cfg_dict[k] for k in data_keys}}
    needed = [cfg.oracle_weight > 0, cfg.counterfactual_weight > 0]  # the weights only gate rollouts
    cache = out / "steps.pt"
    if cache.is_file():
        try:
            saved = torch.load(cache, weights_only=False)
        except (RuntimeError, EOFError, ValueError, pickle.UnpicklingError):  # torn: extract again
            saved = {}
        have = saved.get("rollouts_on", [True, True])
        if saved.get("key") == cache_key and all(h or not n for h, n in zip(have, needed)):
            return saved["steps"]
    steps = extract()
    buf = io.BytesIO()
    torch.save({"key": cache_key, "rollouts_on": needed, "steps": steps}, buf)
    write_file(cache, buf.getvalue())  # whole or not at all
    return steps


def soft_targets(cfg: AskerTrainConfig, steps: Mapping[str, LabelledSteps]) -> dict[str, LabelledSteps]:
    """The steps with the counterfactual targets softened by ``counterfactual_soft`` (unchanged at 0)."""
    out = dict(steps)
    for key in ("counterfactual", "counterfactual_val"):
        s = steps.get(key)
        if cfg.counterfactual_soft > 0 and s is not None and s.value is not None and len(s):
            y = torch.sigmoid((s.value - cfg.counterfactual_margin) / cfg.counterfactual_soft)
            out[key] = LabelledSteps(s.x, y, s.game, s.value)
    return out


def _weighted(
    cfg: AskerTrainConfig, parts: Sequence[tuple[LabelledSteps, float]]
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None:
    """(x, y, weights) of the sources with steps and a positive share; None when there are none."""
    parts = [(s, w) for s, w in parts if len(s) and w > 0]
    if not parts:
        return None
    x = torch.cat([s.x for s, _ in parts])  # (N, D)
    y = torch.cat([s.y for s, _ in parts])  # (N,)
    w = torch.cat([_weights(s.y, share, cfg.pos_weight) for s, share in parts])  # (N,)
    return x, y, w


def _fit(cfg: AskerTrainConfig, train_xyw: tuple, val_xyw: tuple) -> tuple[AskerHead, list[dict[str, Any]]]:
    """Train the head for ``epochs``; keep the epoch of lowest validation loss (training loss without
    validation steps). Returns (head in eval mode, per-epoch history)."""
    x, y, w = train_xyw
    vx, vy, vw = val_xyw
    torch.manual_seed(cfg.seed)
    head = AskerHead(x.shape[1])
    opt = torch.optim.AdamW(head.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    gen = torch.Generator().manual_seed(cfg.seed)
    history, best, best_state = [], float("inf"), None
    for epoch in range(cfg.epochs):
        head.train()
        perm = torch.randperm(len(y), generator=gen)
        for k in range(0, len(y), cfg.batch_size):
            idx = perm[k : k + cfg.batch_size]
            loss = _weighted_loss(head, x[idx], y[idx], w[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        head.eval()
        with torch.no_grad():
            train_loss = float(_weighted_loss(head, x, y, w))
            val_loss = float(_weighted_loss(head, vx, vy, vw)) if len(vy) else train_loss
        history.append(
            {"epoch": epoch + 1, "train_loss": round(train_loss, 4), "val_loss": round(val_loss, 4)}
        )
        if val_loss < best:
            best, best_state = val_loss, {k: v.clone() for k, v in head.state_dict().items()}
    if best_state is not None:
        head.load_state_dict(best_state)
    head.eval()
    return head, history


def train(cfg: AskerTrainConfig, data_dir: Path, out: Path, quiet: bool = False) -> dict:
    """Extract the labelled steps (cached in ``OUT/steps.pt``), train the head, save it to ``OUT``."""
    if not cfg.navigator:
        raise ScenarioError(
            "gameplay train asker: name the navigator checkpoint (--navigator DIR or 'navigator:' in the config)"
        )
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    nav_dir = resolve_checkpoint(cfg.navigator, "navigator").resolve()
    model, tokenizer, feats, nav_info = load_navigator(nav_dir)
    fingerprint = navigator_fingerprint(model)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    steps = _cached_steps(
        cfg, out, fingerprint, lambda: _extract(cfg, model, tokenizer, feats, nav_info, data_dir)
    )
    steps = soft_targets(cfg, steps)
    counts = {k: _count(v) for k, v in steps.items()}
    if not quiet:
        print(f"asker training on {nav_dir}: {counts} ({time.time() - t0:.0f} s to extract)", file=sys.stderr)
    human_share = cfg.human_weight if cfg.human else 0.0
    cf_share = cfg.counterfactual_weight if cfg.counterfactual_states > 0 else 0.0
    train_xyw = _weighted(
        cfg,
        [
            (steps["human"], human_share),
            (steps["oracle"], cfg.oracle_weight),
            (steps["counterfactual"], cf_share),
        ],
    )
    if train_xyw is None:
        raise ScenarioError("no labelled steps: enable human labels, teacher-rule or counterfactual rollouts")
    x, y, w = train_xyw
    val_xyw = _weighted(
        cfg,
        [
            (steps["human_val"], human_share),
            (steps["oracle_val"], cfg.oracle_weight),
            (steps["counterfactual_val"], cf_share),
        ],
    )
    head, history = _fit(cfg, train_xyw, val_xyw or (x[:0], y[:0], w[:0]))
    best_epoch = min(history, key=lambda r: r["val_loss"])["epoch"] if history else 0
    metrics = {k: head_metrics(head, v, cfg.threshold) for k, v in steps.items()}
    with torch.no_grad():
        torch.manual_seed(cfg.seed)
        first_loss = float(_weighted_loss(AskerHead(x.shape[1]), x, y, w))  # the head before training
    info = {
        "navigator": str(nav_dir),
        "navigator_fingerprint": fingerprint,
        "threshold": cfg.threshold,
        "timing_features": cfg.timing_features,
        "uncertainty_features": cfg.uncertainty_features,
        "train_config": config_to_dict(cfg),
        "steps": counts,
        "best_epoch": best_epoch,
        "initial_train_loss": round(first_loss, 4),
        "final_train_loss": history[best_epoch - 1]["train_loss"] if history else None,
        "metrics": metrics,
        "history": history,
    }
    save_asker_run(head, out, info)
    summary = {
        "asker": str(out),
        "navigator": str(nav_dir),
        "steps": counts,
        "best_epoch": best_epoch,
        "initial_train_loss": info["initial_train_loss"],
        "final_train_loss": info["final_train_loss"],
        "last_train_loss": history[-1]["train_loss"] if history else None,
        "val_human": metrics.get("human_val", {}),
        "val_oracle": metrics.get("oracle_val", {}),
        "val_counterfactual": metrics.get("counterfactual_val", {}),
        "seconds": round(time.time() - t0, 1),
    }
    write_file(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def _count(steps: LabelledSteps) -> dict[str, Any]:
    """Steps and positives of one source (and the mean value of asking, for counterfactual labels)."""
    out: dict[str, Any] = {"steps": len(steps), "positives": steps.positives}
    if steps.value is not None and len(steps):
        out["mean_value_m"] = round(float(steps.value.mean()), 3)
    return out


def main(args: argparse.Namespace) -> int:
    """The ``gameplay train asker`` command."""
    return run_trainer(args, AskerTrainConfig, "asker", train, navigator=getattr(args, "navigator", None))
