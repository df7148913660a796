"""``gameplay train asker`` and ``gameplay eval asker``: the question-asking head of VISITRON.

The navigator (a ``gameplay train navigator`` checkpoint) is frozen; the head (:class:`agents.asker.
AskerHead`) reads its attended decoder state at each step and is trained with class-weighted binary
cross-entropy to predict *ask* vs *navigate*. Two label sources:

* **human** (NDH games of the navigator's training houses, rebuilt whole): the navigator is walked
  along the trajectory the human navigator actually took (``Game.human_path``, the positions that
  dialog ``nav_idx`` indexes, not shortest-path hop counts), and at node t its encoder sees only the
  turns said before it decides at t (``nav_idx < t``): positive = a question was asked at node t.
  After a question at t the encoder is rerun with that exchange before the move, exactly as in play
  (:class:`agents.visitron_policy.VisitronNavigatorPolicy`). The released VISITRON code gets both
  wrong (hop-count indices; every step sees the whole dialog).
* **oracle** (any house, any navigator): the navigator plays general game-play with the template
  questioner and guide (dialogs driven by ``oracle_drivers``); at each step where it may ask, the label
  is the ``oracle`` rule: 1 when its next move would leave the shortest path to the goal.

The head is selected by the weighted loss on the validation houses of the navigator's split (human
and oracle labels there); ``OUT/asker.json`` records the navigator checkpoint and its fingerprint.
``gameplay eval asker --checkpoint DIR[:THRESHOLD] --ndh FILE`` prints accuracy, balanced accuracy,
asks and steps on the human labels of the games of FILE (the paper: 67.87 % / 61.09 % on val unseen).

``python -m agents.train_asker compare ...`` plays the asking policies side by side (same navigator,
guide, questioner and seeds) and plots GP against questions asked.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from agents.asker import AskerHead, attended_states, load_asker, navigator_fingerprint, save_asker
from agents.config import config_to_dict, describe_config, load_config
from scenarios.errors import ScenarioError
from scenarios.scene import Game

__all__ = [
    "AskerTrainConfig",
    "LabelledSteps",
    "visible_dialog",
    "replay_human",
    "oracle_rollouts",
    "train",
    "main",
    "evaluate",
    "evaluate_main",
    "compare_policies",
    "plot_comparison",
    "plot_panels",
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
    oracle_drivers: str = "oracle,random:0.25,every:4"
    "asking policies that drive the dialog during the oracle-label rollouts (each plays every game)"
    oracle_weight: float = 1.0
    "share of the loss for the oracle-rule labels"
    max_steps: int = 40
    "navigation steps per rollout episode (general game-play)"
    max_turns: int = 20
    "question exchanges per rollout episode"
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
    seed: int = 0
    "seed of the head init, the batches and the rollouts"
    threads: int = 0
    "torch threads (0 = torch's default)"


@dataclass
class LabelledSteps:
    """Decision steps: the frozen navigator's attended state (N, D) and the ask label (N,)."""

    x: torch.Tensor
    y: torch.Tensor
    game: list[str]

    @staticmethod
    def empty(dim: int) -> LabelledSteps:
        return LabelledSteps(torch.zeros((0, dim)), torch.zeros(0), [])

    def __len__(self) -> int:
        return len(self.y)

    @property
    def positives(self) -> int:
        return int(self.y.sum())


# ----------------------------------------------------------------------------- human labels
def visible_dialog(game: Game, t: int, after_asking: bool = False) -> str:
    """The dialog text the navigator has at node t of the human trajectory: the turns said at earlier
    nodes (``nav_idx < t``), or also those said at t (``after_asking``: the exchange at t is over)."""
    from agents.visitron_data import dialog_text

    return dialog_text(d for d in game.dialog if d.nav_idx < t or (after_asking and d.nav_idx == t))


@torch.no_grad()
def replay_human(model: Any, tokenizer: Any, sim: Any, games: Sequence[Game]) -> LabelledSteps:
    """Walk the frozen navigator along each game's human trajectory; one labelled step per node but the
    last (label 1 = the human asked there, :func:`scenarios.datasets.asking_labels`).

    The encoder is rerun when the visible dialog changes (with the panorama and tags of that node), the
    decoder state starts from the first encoding's [CLS] and advances with the human's moves, exactly as
    :class:`agents.visitron_policy.VisitronNavigatorPolicy` does in play.
    """
    from agents.visitron import DecoderState, featurize_steps, new_memories, visited_flags
    from agents.visitron_data import NavExample, encoder_batch, encoder_inputs, teacher_toward
    from scenarios.datasets import asking_labels

    cfg = model.config
    if cfg.action_space != "viewpoint":
        raise ScenarioError(
            "the asking head is trained for viewpoint-selection navigators (action_space 'viewpoint')"
        )
    model.eval()
    xs: list[torch.Tensor] = []
    ys: list[int] = []
    gids: list[str] = []
    for game in games:
        path = list(game.human_path)
        if len(path) < 2:
            continue
        if any(a == b for a, b in zip(path, path[1:])):
            raise ScenarioError(f"game {game.game_id}: the human trajectory repeats a viewpoint in a row")
        labels = asking_labels(game)
        ex = NavExample("ndh", game.scan, game.target, "", tuple(path), game.start_heading, game.end_panos)
        st = sim.state(ex, "viewpoint", goal="end_panos")
        g = st.graph
        ctx = cmask = state = None
        key = None

        mems = new_memories(cfg, 1)
        for t in range(len(path) - 1):
            obs = sim.observe(st)
            tags = st.tags_by_direction()
            step = featurize_steps(
                [obs], "viewpoint", use_target=cfg.target_channel, visited=visited_flags(mems, [obs])
            ).to_torch()
            for after in (False, True):
                dialog = visible_dialog(game, t, after)
                if after and dialog == key:
                    break  # nothing was asked here: the move uses the same decoder step
                if dialog != key:
                    item = encoder_inputs(tokenizer, cfg, game.target, dialog, tags, obs)
                    enc = model.encode(encoder_batch(tokenizer, cfg, [item]))
                    ctx, cmask, key = enc.context, enc.mask, dialog
                    if state is None:
                        state = model.init_state(enc)
                out = model.decode_step(ctx, cmask, step, state)
                if not after:
                    xs.append(out.attended[0].float())
                    ys.append(labels[t])
                    gids.append(game.game_id)
            a = teacher_toward(st, g.idx(path[t + 1]))
            state = DecoderState(out.state.h, out.state.c, model.next_prev(step, torch.tensor([a])))
            if mems is not None:
                mems[0].moved(obs, a)
            st.apply(a)
    if not xs:
        return LabelledSteps.empty(cfg.decoder_hidden)
    return LabelledSteps(torch.stack(xs), torch.tensor(ys, dtype=torch.float32), gids)


# ----------------------------------------------------------------------------- oracle labels
class _OracleLabelRecorder:
    """An asking policy that records, at each step where the navigator may ask, its attended decoder
    state and the oracle-rule label (its next move differs from the shortest path's), then lets
    ``driver`` decide whether to ask."""

    def __init__(self, driver: Any):
        self.driver = driver
        self.x: list[torch.Tensor] = []
        self.y: list[int] = []

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        self.driver.reset(seeds, slots)

    def should_ask(self, observations, infos, slots, navigator) -> list[bool]:  # noqa: ANN001
        att, probs = attended_states(navigator, observations, slots)
        intended = probs.argmax(axis=1)
        for i, info in enumerate(infos):
            self.x.append(att[i])
            self.y.append(int(int(intended[i]) != int(info["oracle_action"])))
        return list(self.driver.should_ask(observations, infos, slots, navigator))


@torch.no_grad()
def oracle_rollouts(
    navigator: Any,
    games: Any,
    drivers: Sequence[str],
    seed: int = 0,
    max_steps: int = 40,
    max_turns: int = 20,
    batch_size: int = 16,
    features: Any = None,
) -> LabelledSteps:
    """Oracle-rule labels from general game-play of ``navigator`` (a VisitronNavigatorPolicy) on every game
    of the :class:`~scenarios.sets.GameSet` ``games``, once per driver, with the template questioner and guide."""
    from agents.asking import AskingNavigator
    from agents.baselines import TemplateGuide, TemplateQuestioner
    from gameplay.env import raw_env
    from gameplay.play import BatchRunner
    from gameplay.policy import resolve

    dim = int(navigator.model.config.decoder_hidden)
    out = LabelledSteps.empty(dim)
    xs, ys, gids = [out.x], [out.y], []
    for d, spec in enumerate(drivers):
        rec = _OracleLabelRecorder(resolve("asking", spec))
        lineup = {
            "navigator": AskingNavigator(navigator, rec),
            "questioner": TemplateQuestioner(),
            "guide": TemplateGuide(),
        }
        episodes = [(g, (seed + 7919 * d) * 1_000_003 + g) for g in range(len(games))]

        def make_env() -> Any:
            return raw_env(
                games=games,
                features=features,
                mode="general",
                action_space="viewpoint",
                max_steps=max_steps,
                max_turns=max_turns,
            )

        BatchRunner(make_env, lineup, batch_size=max(1, min(batch_size, len(episodes)))).run(episodes)
        if rec.x:
            xs.append(torch.stack(rec.x))
            ys.append(torch.tensor(rec.y, dtype=torch.float32))
            gids += [f"{games.spec}/{spec}"] * len(rec.y)
    return LabelledSteps(torch.cat(xs), torch.cat(ys), gids)


# ----------------------------------------------------------------------------- training
def _weights(y: torch.Tensor, share: float, pos_weight: float) -> torch.Tensor:
    """Per-step loss weights of one source: positives weighted ``pos_weight`` (0 = negatives / positives),
    normalised to sum to ``share``."""
    pos = float(y.sum())
    neg = float(len(y)) - pos
    pw = pos_weight if pos_weight > 0 else (neg / pos if pos > 0 else 1.0)
    w = torch.where(y > 0.5, torch.full_like(y, pw), torch.ones_like(y))
    return w * (share / max(float(w.sum()), 1e-9))


def _weighted_loss(head: AskerHead, x: torch.Tensor, y: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    return (F.binary_cross_entropy_with_logits(head(x), y, reduction="none") * w).sum() / w.sum().clamp(
        min=1e-9
    )


def _metrics(head: AskerHead, data: LabelledSteps, threshold: float) -> dict[str, float]:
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


def _navigator_info(nav_dir: Path) -> dict[str, Any]:
    p = nav_dir / "config.json"
    if not p.is_file():
        raise ScenarioError(f"{nav_dir}: not a VISITRON navigator checkpoint (no config.json)")
    return json.loads(p.read_text())


def _load_navigator(nav_dir: Path) -> tuple[Any, Any, Any, dict]:
    """(model in eval mode, tokenizer, feature store or None, checkpoint info)."""
    from agents.text import load_tokenizer
    from agents.visitron import VisitronNavigator

    info = _navigator_info(nav_dir)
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
    from agents.train_navigator import split_ndh

    tc = nav_info.get("train_config") or {}
    ndh = cfg.ndh or tc.get("ndh") or "ndh/val_seen.json"
    path = data_dir / ndh
    tr, va, te = split_ndh(
        path,
        float(tc.get("test_fraction", 0.33)),
        float(tc.get("val_fraction", 0.15)),
        int(tc.get("split_seed", 0)),
    )
    return path, tr, va, te


def train(cfg: AskerTrainConfig, data_dir: Path, out: Path, quiet: bool = False) -> dict:
    """Extract the labelled steps (cached in ``OUT/steps.pt``), train the head, save it to ``OUT``."""
    from agents.eval_navigator import load_scenes
    from agents.visitron_data import Simulator
    from agents.visitron_policy import VisitronNavigatorPolicy
    from scenarios.datasets import reconstruct_games
    from scenarios.sets import GameSet, load_game_set

    if not cfg.navigator:
        raise ScenarioError(
            "gameplay train asker: name the navigator checkpoint (--navigator DIR or 'navigator:' in the config)"
        )
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    nav_dir = Path(cfg.navigator).expanduser().resolve()
    model, tokenizer, feats, nav_info = _load_navigator(nav_dir)
    fingerprint = navigator_fingerprint(model)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    cfg_dict = config_to_dict(cfg)
    data_keys = [k for k in cfg_dict if k.startswith(("oracle_", "ndh", "max_", "seed", "human"))]
    cache_key = {"navigator_fingerprint": fingerprint, **{k: cfg_dict[k] for k in data_keys}}
    cache = out / "steps.pt"
    steps: dict[str, LabelledSteps] | None = None
    if cache.is_file():
        saved = torch.load(cache, weights_only=False)
        if saved.get("key") == cache_key:
            steps = saved["steps"]
    if steps is None:
        ndh_path, tr, va, _ = _splits(cfg, nav_info, data_dir)
        train_g, val_g = reconstruct_games(tr, path=ndh_path), reconstruct_games(va, path=ndh_path)
        scenes = load_scenes(data_dir, [g.scan for g in train_g + val_g])
        sim = Simulator(scenes, feats)
        dim = int(model.config.decoder_hidden)
        steps = {
            "human": replay_human(model, tokenizer, sim, train_g) if cfg.human else LabelledSteps.empty(dim),
            "human_val": replay_human(model, tokenizer, sim, val_g),
        }
        policy = VisitronNavigatorPolicy(model=model, tokenizer=tokenizer)
        drivers = [d.strip() for d in cfg.oracle_drivers.split(",") if d.strip()]
        roll = dict(
            drivers=drivers,
            seed=cfg.seed,
            max_steps=cfg.max_steps,
            max_turns=cfg.max_turns,
            batch_size=cfg.rollout_batch,
        )
        parts = []
        if cfg.oracle_procedural_houses > 0 and cfg.oracle_weight > 0:
            gs = load_game_set(f"procedural:{cfg.oracle_procedural_houses}:{cfg.oracle_procedural_seed}")
            parts.append(oracle_rollouts(policy, gs, **roll))
        if cfg.oracle_ndh_train and cfg.oracle_weight > 0:
            gs = GameSet("ndh-train", {g.scan: scenes[g.scan] for g in train_g}, train_g)
            parts.append(oracle_rollouts(policy, gs, features=sim.features, **roll))
        steps["oracle"] = _cat(parts, dim)
        gs = GameSet("ndh-val", {g.scan: scenes[g.scan] for g in val_g}, val_g)
        steps["oracle_val"] = oracle_rollouts(policy, gs, features=sim.features, **roll)
        torch.save({"key": cache_key, "steps": steps}, cache)
    counts = {k: {"steps": len(v), "positives": v.positives} for k, v in steps.items()}
    if not quiet:
        print(f"asker training on {nav_dir}: {counts} ({time.time() - t0:.0f} s to extract)", file=sys.stderr)

    # ---------------------------------------------------------------- the head
    sources = [(steps["human"], cfg.human_weight if cfg.human else 0.0), (steps["oracle"], cfg.oracle_weight)]
    sources = [(s, w) for s, w in sources if len(s) and w > 0]
    if not sources:
        raise ScenarioError("no labelled steps: enable human labels or oracle rollouts")
    x = torch.cat([s.x for s, _ in sources])  # (N, D)
    y = torch.cat([s.y for s, _ in sources])  # (N,)
    w = torch.cat([_weights(s.y, share, cfg.pos_weight) for s, share in sources])  # (N,)
    vals = [
        (steps["human_val"], cfg.human_weight if cfg.human else 0.0),
        (steps["oracle_val"], cfg.oracle_weight),
    ]
    vals = [(s, wt) for s, wt in vals if len(s) and wt > 0]
    vx = torch.cat([s.x for s, _ in vals]) if vals else x[:0]
    vy = torch.cat([s.y for s, _ in vals]) if vals else y[:0]
    vw = torch.cat([_weights(s.y, share, cfg.pos_weight) for s, share in vals]) if vals else w[:0]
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
    best_epoch = min(history, key=lambda r: r["val_loss"])["epoch"] if history else 0
    metrics = {k: _metrics(head, v, cfg.threshold) for k, v in steps.items()}
    with torch.no_grad():
        torch.manual_seed(cfg.seed)
        first_loss = float(_weighted_loss(AskerHead(x.shape[1]), x, y, w))  # the head before training
    info = {
        "navigator": str(nav_dir),
        "navigator_fingerprint": fingerprint,
        "threshold": cfg.threshold,
        "train_config": cfg_dict,
        "steps": counts,
        "best_epoch": best_epoch,
        "initial_train_loss": round(first_loss, 4),
        "final_train_loss": history[best_epoch - 1]["train_loss"] if history else None,
        "metrics": metrics,
        "history": history,
    }
    save_asker(head, out, info)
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
        "seconds": round(time.time() - t0, 1),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _cat(parts: Sequence[LabelledSteps], dim: int) -> LabelledSteps:
    if not parts:
        return LabelledSteps.empty(dim)
    return LabelledSteps(
        torch.cat([p.x for p in parts]), torch.cat([p.y for p in parts]), [g for p in parts for g in p.game]
    )


def main(args: argparse.Namespace) -> int:
    """The ``gameplay train asker`` command."""
    from agents.eval_navigator import default_data_dir

    if getattr(args, "show_config", False):
        print(describe_config(AskerTrainConfig))
        return 0
    if not getattr(args, "out", None):
        print("gameplay train asker: --out DIR is required", file=sys.stderr)
        return 2
    cfg = load_config(
        AskerTrainConfig,
        args.config,
        getattr(args, "overrides", None),
        navigator=getattr(args, "navigator", None),
    )
    summary = train(cfg, default_data_dir(getattr(args, "data", None)), Path(args.out))
    print(json.dumps(summary))
    return 0


# ----------------------------------------------------------------------------- evaluation
def _split_spec(spec: str) -> tuple[str, float | None]:
    """``DIR[:THRESHOLD]`` -> (DIR, threshold or None)."""
    head, sep, tail = str(spec).rpartition(":")
    if sep and head:
        try:
            return head, float(tail)
        except ValueError:
            pass
    return str(spec), None


def evaluate(
    asker_dir: str | Path, ndh: str | Path, data_dir: Path, threshold: float | None = None
) -> dict[str, Any]:
    """Accuracy, balanced accuracy, asks, steps (and precision, recall, AUC) of the head on the human labels of
    the whole games of the NDH file ``ndh``, the navigator walked along the human trajectories."""
    from agents.eval_navigator import load_scenes
    from agents.visitron_data import Simulator
    from scenarios.datasets import read_ndh, reconstruct_games

    head, info = load_asker(asker_dir)
    model, tokenizer, feats, _ = _load_navigator(Path(info["navigator"]))
    if navigator_fingerprint(model) != info["navigator_fingerprint"]:
        raise ScenarioError(
            f"{asker_dir}: the navigator at {info['navigator']} has changed since the head was trained on it"
        )
    path = Path(ndh)
    if not path.is_file() and (data_dir / ndh).is_file():
        path = data_dir / ndh
    games = reconstruct_games(read_ndh(path), path=path)
    sim = Simulator(load_scenes(data_dir, [g.scan for g in games]), feats)
    steps = replay_human(model, tokenizer, sim, games)
    thr = float(info.get("threshold", 0.5)) if threshold is None else float(threshold)
    m = _metrics(head, steps, thr)
    return {
        "accuracy": m["accuracy"],
        "balanced_accuracy": m["balanced_accuracy"],
        "asks": int(m["asks"]),
        "steps": int(m["steps"]),
        "precision": m["precision"],
        "recall": m["recall"],
        "auc": m["auc"],
        "questions": int(m["positives"]),
        "games": len(games),
        "threshold": thr,
    }


def evaluate_main(args: argparse.Namespace) -> int:
    """The ``gameplay eval asker --checkpoint DIR[:THRESHOLD] --ndh FILE`` command: one JSON object."""
    from agents.eval_navigator import default_data_dir

    ckpt, thr = _split_spec(args.checkpoint)
    result = evaluate(ckpt, args.ndh, default_data_dir(getattr(args, "data", None)), thr)
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")
    return 0


# ----------------------------------------------------------------------------- policy comparison
def compare_policies(
    navigator: str,
    policies: Sequence[str],
    games: str,
    data_dir: str | None = None,
    seed: int = 0,
    batch_size: int = 16,
    max_steps: int = 40,
    max_turns: int = 20,
    guide: str = "template",
    questioner: str = "template",
) -> list[dict[str, Any]]:
    """Play every game of ``games`` once per asking policy in general game-play, with the same navigator,
    guide, questioner and episode seeds; one row of mean metrics per policy."""
    from agents.asking import AskingNavigator
    from agents.visitron_policy import VisitronNavigatorPolicy
    from gameplay.commands.play import episode_list, summarise
    from gameplay.env import raw_env
    from gameplay.play import BatchRunner
    from gameplay.policy import resolve
    from scenarios.sets import load_game_set

    gs = load_game_set(games, data_dir)
    nav = VisitronNavigatorPolicy(navigator)
    feats = None
    info = _navigator_info(Path(navigator))
    if info.get("features_tsv"):
        from scenarios.features import ImageFeatureTSV

        feats = ImageFeatureTSV(info["features_tsv"])
    episodes = episode_list(len(gs), None, seed)
    rows = []
    for spec in policies:
        t0 = time.time()
        lineup = {
            "navigator": AskingNavigator(nav, resolve("asking", spec)),
            "questioner": resolve("questioner", questioner),
            "guide": resolve("guide", guide),
        }

        def make_env() -> Any:
            return raw_env(
                games=gs,
                features=feats,
                mode="general",
                action_space="viewpoint",
                max_steps=max_steps,
                max_turns=max_turns,
            )

        records = BatchRunner(make_env, lineup, batch_size=max(1, min(batch_size, len(episodes)))).run(
            episodes
        )
        row = {"policy": spec, **{k: round(v, 4) for k, v in summarise(records).items()}}
        row["seconds"] = round(time.time() - t0, 1)
        rows.append(row)
        print(json.dumps(row), file=sys.stderr)
    return rows


def _label(spec: str) -> str:
    head, _, arg = spec.partition(":")
    if head == "learned":
        _, thr = _split_spec(arg)
        return f"learned {thr if thr is not None else 0.5:g}"
    return spec


def plot_comparison(rows: Sequence[Mapping[str, Any]], path: str | Path, title: str = "") -> Path:
    """GP against questions asked, one point per policy (and threshold); thresholds joined by a line."""
    return plot_panels([(title, rows)], path)


def plot_panels(panels: Sequence[tuple[str, Sequence[Mapping[str, Any]]]], path: str | Path) -> Path:
    """One :func:`plot_comparison` panel per (title, rows), side by side, in one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(6.0 * len(panels), 4.4), dpi=120, squeeze=False)
    markers = {
        "never": "s",
        "every": "D",
        "uncertainty": "^",
        "oracle": "*",
        "learned": "o",
        "always": "X",
        "random": "v",
    }
    for ax, (title, rows) in zip(axes[0], panels):
        groups: dict[str, list[Mapping[str, Any]]] = {}
        for r in rows:
            groups.setdefault(str(r["policy"]).split(":")[0], []).append(r)
        for name, rs in groups.items():
            rs = sorted(rs, key=lambda r: r["questions"])
            xs, ys = [r["questions"] for r in rs], [r["gp"] for r in rs]
            line = "-" if len(rs) > 1 else ""
            ax.plot(
                xs,
                ys,
                marker=markers.get(name, "o"),
                linestyle=line,
                label=name,
                markersize=12 if name == "oracle" else 7,
            )
            for r in rs:
                ax.annotate(
                    _label(str(r["policy"])),
                    (r["questions"], r["gp"]),
                    textcoords="offset points",
                    xytext=(4, 4),
                    fontsize=7,
                )
        ax.set_xlabel("questions asked per episode")
        ax.set_ylabel("goal progress (m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        if title:
            ax.set_title(title, fontsize=9)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def _plot_cli(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(
        prog="python -m agents.train_asker plot", description="plot compare JSON files side by side"
    )
    p.add_argument("files", nargs="+", help="JSON files written by `compare --out`")
    p.add_argument("--out", required=True, help="PNG")
    a = p.parse_args(list(argv))
    panels = []
    for f in a.files:
        d = json.loads(Path(f).read_text())
        panels.append((f"{d['games']} ({d['rows'][0]['episodes']} episodes)", d["rows"]))
    plot_panels(panels, a.out)
    return 0


def _compare_cli(argv: Sequence[str]) -> int:
    p = argparse.ArgumentParser(
        prog="python -m agents.train_asker compare", description=compare_policies.__doc__
    )
    p.add_argument("--navigator", required=True, help="VISITRON navigator checkpoint DIR")
    p.add_argument("--asker", required=True, help="asking-head checkpoint DIR (trained on that navigator)")
    p.add_argument(
        "--games", required=True, help="game set, e.g. ndh:runs/nav/splits/ndh_test.json or procedural:40:9"
    )
    p.add_argument("--data", default=None)
    p.add_argument("--thresholds", default="0.3,0.5,0.7,0.85", help="learned-head thresholds")
    p.add_argument(
        "--uncertainty", default="0.5,1.0", help="entropy thresholds (nats) of the uncertainty policy"
    )
    p.add_argument(
        "--extra", default="", help="more asking policies, comma-separated (e.g. random:0.1,always)"
    )
    p.add_argument("--only-extra", action="store_true", help="play only the --extra policies")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch-size", type=int, default=16)
    p.add_argument("--max-steps", type=int, default=40)
    p.add_argument("--out", required=True, help="JSON file of the rows")
    p.add_argument("--plot", default=None, help="PNG of GP against questions")
    a = p.parse_args(list(argv))
    from agents.eval_navigator import default_data_dir

    data = str(default_data_dir(a.data))
    pols = ["never", "every:4"] + [f"uncertainty:{t}" for t in a.uncertainty.split(",") if t] + ["oracle"]
    pols += [f"learned:{a.asker}:{t}" for t in a.thresholds.split(",") if t]
    extra = [x for x in a.extra.split(",") if x]
    pols = extra if a.only_extra else pols + extra
    rows = compare_policies(a.navigator, pols, a.games, data, a.seed, a.batch_size, a.max_steps)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(
        json.dumps({"games": a.games, "navigator": a.navigator, "asker": a.asker, "rows": rows}, indent=2)
        + "\n"
    )
    if a.plot:
        plot_comparison(rows, a.plot, f"{a.games} ({rows[0]['episodes']} episodes)")
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] in ("compare", "plot"):
        raise SystemExit((_compare_cli if sys.argv[1] == "compare" else _plot_cli)(sys.argv[2:]))
    print(
        "usage: python -m agents.train_asker compare --navigator DIR --asker DIR --games SPEC --out FILE [--plot PNG]",
        file=sys.stderr,
    )
    raise SystemExit(2)
