"""``gameplay train finetune``: fine-tune a VISITRON navigator by playing the game with pretrained partners.

Episodes are played in lockstep on bare :class:`gameplay.state.GameState` games (one per slot) with a
pretrained guide and questioner (called batched each round); the navigator samples its moves. The
encoder is frozen (its output is cached per dialog state); the decoder and a value head (linear on the
decoder's attended state ``h~``) are trained.

**Reward** (shared by the team, one value per navigator decision; :class:`~agents.finetune.rollout.RewardTerms`):

- ``progress_weight`` x the reduction of the shortest-path distance to the goal region at each move
  (the RMM/CVDN step reward). Alone its episode sum telescopes to GP, the metric, which is indifferent
  to stopping: that is how the earlier runs raised GP by walking to the step limit (SR 0.06).
- ``success_reward`` on STOP when the navigation error is under 3 m (:data:`gameplay.metrics.MARGIN`,
  the SR of the metrics; the env pays it as its ``success_bonus``), once, and never for an episode that
  is cut off there: the issue's "success only on STOP". Worth the success radius (3.0 by default):
  once inside the radius, stopping is worth at least as much as the progress still to be had.
- ``-no_stop_penalty`` when the episode ends without STOP (truncated at ``max_steps``, or by
  ``max_turns``). It makes walking to the limit the worst ending, so the navigator has a reason to
  stop at all; it is kept small against the progress term (1.0 in ``finetune-ppo-tiny.yaml``), else
  stopping at the start (no progress, no penalty) beats trying. Default 0, the earlier runs' reward.
- ``-question_cost`` per question (the env's ``GameConfig.question_cost``).

With the defaults (1, 3, 0, question_cost) the reward is the env's own.

**Algorithm** (``algorithm``; :mod:`agents.finetune.losses`): ``a2c`` takes one step per batch,
backpropagating through the decoder over the whole episode, with discounted returns and the value
baseline. ``ppo`` records each decision's inputs and log-probability at collection time (no graph),
computes GAE(``gae_lambda``) advantages, then makes ``ppo_epochs`` passes over ``ppo_minibatches``
shuffled minibatches of decisions, recomputing each decision's decoder step from its stored decoder
state (gradient through one step: truncated backprop) and taking the clipped surrogate
(``ppo_clip``). Both add an entropy bonus (``entropy_coef``) and a DAgger-style imitation term
(cross-entropy to the shortest-path oracle's move at the visited states) whose weight decays
linearly from ``imitation_weight`` to ``imitation_final``.

**Partners**: ``--guide`` and ``--questioner`` name them (``template``, ``seq2seq:DIR``, ...); without
``--guide`` the config's ``guide`` plays, by default ``seq2seq:runs/guide-tiny``, the seq2seq guide
trained on the human NDH answers (``agents/configs/guide-tiny.yaml``; a one-line error says how to
train it when it is missing). With ``train_guide`` / ``train_questioner`` a seq2seq partner learns too
(RMM's both sides learning): in
training episodes it samples its utterances (temperature 1) and takes a REINFORCE step per update on
the same shared reward (:mod:`agents.finetune.partners`, lr ``partner_lr``); in the held-out
evaluation it decodes as its name says (greedy by default). It is saved as ``best/guide`` /
``best/questioner`` (``--guide seq2seq:OUT/best/guide``). Either flag with a partner that is not a
seq2seq model is an error.

**Asking**: the game is played in ``regular`` mode by default (a question every ``ask_every`` moves, as
RMM), so the guide's answers shape the navigator's input. With ``learn_asking: true`` the game is in
``general`` mode and a binary ask head (a linear logit on ``h~``) is trained jointly: at each move
where ASK is legal the navigator first samples ask / navigate, asking costs ``question_cost``, and
the policy gradient trades goal progress against questions (sweep ``question_cost``). With
``ask_timing`` / ``ask_uncertainty`` the logit also reads the dialog clock / the navigator's move
entropy and top probability (:class:`agents.asking.head.HeadInputs`, as the learned head). The ask head is
stored beside the navigator as ``gameplay_heads.safetensors``; ``--navigator visitron:DIR`` loads the
navigator alone (it never asks by itself).

**Rollout workers** (``rollout_workers``, ``rollout_backend``; :mod:`agents.finetune.collect`): each
training episode samples from its own generator, seeded with a sample seed drawn beside its game and
env seed, so which process plays it cannot change it. With ``rollout_workers: N`` (>= 1) each batch is
cut into N contiguous chunks: ``local`` plays them one after another in this process, ``ray`` plays
each on a Ray actor that holds the partners, the games and a copy of the navigator and heads, and is
sent the trainable weights before each update's collection; the actors send back light records of
the finished episodes. The same N gives the same episodes bit for bit with either backend; another N
gives the same moves up to rare flips (the encoder's visual tokens follow the text padded to the
batch's longest, so log-probabilities move by ~1e-4 with the chunking). ``ray`` needs ``algorithm: ppo`` (A2C
backpropagates through the episode, so it plays in this process) and ray installed; it starts a local
instance with N CPUs unless ``ray_address`` names a cluster (or one is running). 0 workers (the
default) plays the batch in lockstep here, as before.

Outputs under ``--out``: ``last/`` (resumable: checkpoint + ``trainer_state.pt``, with the optimizers
and the run's own generators (its draws come from them, not from torch's global one), so a run killed
and resumed ends with the weights of an uninterrupted one), ``best/`` (best held-out GP),
``log.jsonl`` (the rows a killed run wrote after its last checkpoint are dropped when it resumes, and
logged again), ``train_config.json``, ``summary.json``.

The settings are :class:`~agents.finetune.config.GameplayTrainConfig` (importable from here too); what
the trainer and its rollout workers both build from them (reward terms, games, partners, heads) is in
:mod:`agents.finetune.builders`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from agents.checkpoints import append_line, resolve_checkpoint, trim_jsonl, write_file, writing_folder
from agents.config import claim_out, config_to_dict, describe_config, load_config
from agents.finetune.builders import (
    HEADS_FILE,
    _learners,
    _make_games,
    _not_learnable,
    blind_partners,
    load_heads,
    make_partners,
    read_heads,
    reward_terms,
)
from agents.finetune.collect import (
    Episode,
    LocalCollector,
    Player,
    RayCollector,
    WorkerSpec,
    import_ray,
)
from agents.finetune.config import (
    _TRAIN_GUIDE,
    ALGORITHMS,
    DEFAULT_GUIDE,
    ROLLOUT_BACKENDS,
    GameplayTrainConfig,
)
from agents.finetune.losses import a2c_loss, ppo_batch, ppo_loss, reinforce_loss
from agents.finetune.partners import LearnablePartner
from agents.finetune.rollout import (
    KEEP_GRAPH,
    KEEP_INPUTS,
    GameplayHeads,
    Played,
    RewardTerms,
    _metrics,
    evaluate_gp,
    play_batch,
)
from agents.visitron.model import VisitronNavigator
from scenarios.errors import ScenarioError

__all__ = [
    "GameplayTrainConfig",
    "GameplayHeads",
    "train",
    "evaluate_gp",
    "play_batch",
    "a2c_loss",
    "make_partners",
    "load_heads",
    "reward_terms",
    "read_heads",
    "HEADS_FILE",
    "main",
]


def _check(cfg: GameplayTrainConfig, partners: dict[str, str]) -> None:
    """Refuse a config value the trainer cannot run, or a partner to co-train that cannot learn (by its
    name, ``partners``: role -> name), in one line, before any work."""
    for role, name in partners.items():
        if getattr(cfg, f"train_{role}") and not str(name).startswith("seq2seq:"):
            raise _not_learnable(role, name)
    if cfg.guide_blind and cfg.train_guide:
        raise ScenarioError("guide_blind: a co-trained guide cannot play blind yet; set train_guide: false")
    if cfg.algorithm not in ALGORITHMS:
        raise ScenarioError(f"algorithm must be one of {', '.join(ALGORITHMS)}, not {cfg.algorithm!r}")
    if cfg.mode not in ("regular", "general"):
        raise ScenarioError(f"mode must be regular or general, not {cfg.mode!r}")
    for name in ("iters", "batch_size", "eval_every", "ppo_epochs", "ppo_minibatches", "eval_seeds"):
        if getattr(cfg, name) < 1:
            raise ScenarioError(f"{name} must be >= 1, not {getattr(cfg, name)!r}")
    for name in ("question_cost", "no_stop_penalty", "progress_weight", "success_reward", "partner_lr"):
        if getattr(cfg, name) < 0:
            raise ScenarioError(f"{name} must be >= 0, not {getattr(cfg, name)!r}")
    if cfg.ask_entropy_coef >= 0 and cfg.algorithm != "ppo":
        raise ScenarioError(
            f"ask_entropy_coef needs algorithm: ppo, not {cfg.algorithm!r} (a2c: entropy_coef)"
        )
    for name in ("ask_timing", "ask_uncertainty"):
        if getattr(cfg, name) and not cfg.learn_asking:
            raise ScenarioError(f"{name} is an input of the ask logit: it needs learn_asking: true")
    if not 0 < cfg.ppo_clip < 1:
        raise ScenarioError(f"ppo_clip must be in (0, 1), not {cfg.ppo_clip!r}")
    if not 0 <= cfg.gae_lambda <= 1:
        raise ScenarioError(f"gae_lambda must be in [0, 1], not {cfg.gae_lambda!r}")
    if not 0 < cfg.gamma <= 1:
        raise ScenarioError(f"gamma must be in (0, 1], not {cfg.gamma!r}")
    _check_rollouts(cfg)


def _check_rollouts(cfg: GameplayTrainConfig) -> None:
    """Refuse rollout settings that cannot run (module docstring, **Rollout workers**)."""
    if cfg.rollout_backend not in ROLLOUT_BACKENDS:
        choices = ", ".join(ROLLOUT_BACKENDS)
        raise ScenarioError(f"rollout_backend must be one of {choices}, not {cfg.rollout_backend!r}")
    if cfg.rollout_workers < 0:
        raise ScenarioError(f"rollout_workers must be >= 0, not {cfg.rollout_workers!r}")
    if cfg.rollout_backend != "ray":
        if cfg.ray_address:
            raise ScenarioError(f"ray_address {cfg.ray_address!r} needs rollout_backend: ray")
        return
    if cfg.algorithm != "ppo":
        raise ScenarioError(
            f"rollout_backend: ray needs algorithm: ppo, not {cfg.algorithm!r} (A2C backpropagates "
            "through each episode, so its batch is played in this process: use rollout_backend: local)"
        )
    if cfg.rollout_workers < 1:
        raise ScenarioError(f"rollout_backend: ray needs rollout_workers >= 1, not {cfg.rollout_workers!r}")
    import_ray()


def _check_default_guide(guide: str) -> None:
    """The default guide is a folder that ``guide-tiny.yaml`` writes: say how to make it when it is missing."""
    if guide == DEFAULT_GUIDE and not Path(guide.split(":", 1)[1]).exists():
        raise ScenarioError(
            f"the default guide {DEFAULT_GUIDE} is not trained yet: {_TRAIN_GUIDE}, or pass --guide template"
        )


# ----------------------------------------------------------------------------- the run
@dataclass
class _Run:
    """A fine-tuning run in progress: the model and heads, their optimizers, the partners and games."""

    cfg: GameplayTrainConfig
    out: Path
    model: VisitronNavigator
    tok: Any
    heads: GameplayHeads
    opt: torch.optim.Optimizer
    rng: torch.Generator
    partners: dict[str, Any]
    learners: dict[str, LearnablePartner]
    partner_opt: torch.optim.Optimizer | None
    train_set: tuple[Any, Any, Any]
    eval_set: tuple[Any, Any, Any]
    extra: dict[str, Any]
    terms: RewardTerms
    draw: np.random.Generator
    samples: np.random.Generator  # the episodes' sample seeds (apart, so the games drawn stay as before)
    source: Path  # the checkpoint the navigator was loaded from (rollout workers load it too)
    collector: LocalCollector | RayCollector | None = None
    log: Any = None
    history: list[dict[str, Any]] = field(default_factory=list)
    it: int = 0
    best_gp: float = -float("inf")

    @property
    def params(self) -> list[nn.Parameter]:
        """The navigator's trainable parameters and its heads'."""
        return [p for p in self.model.parameters() if p.requires_grad] + list(self.heads.parameters())


def _save(run: _Run, path: Path, extra: dict[str, Any], state: dict[str, Any] | None = None) -> None:
    """Write the navigator, its heads, the co-trained partners (``path/guide``...) and the trainer
    ``state`` to ``path``, atomically (:func:`agents.checkpoints.writing_folder`)."""
    from safetensors.torch import save_file

    with writing_folder(path) as tmp:
        run.model.save_pretrained(tmp, run.tok, extra=extra)
        heads = {k: v.detach().contiguous() for k, v in run.heads.state_dict().items()}
        meta = {
            "ask_timing": str(run.heads.timing).lower(),
            "ask_uncertainty": str(run.heads.uncertainty).lower(),
        }
        save_file(heads, str(tmp / HEADS_FILE), metadata=meta)
        for role, p in run.learners.items():
            info = {"gameplay": {"navigator": str(path), "iter": run.it}}
            p.model.save_pretrained(tmp / role, extra=info)
        if state is not None:
            torch.save(state, tmp / "trainer_state.pt")


def _trainable(
    cfg: GameplayTrainConfig, src: Path
) -> tuple[VisitronNavigator, Any, GameplayHeads, torch.optim.Optimizer]:
    """The navigator of ``src`` with its encoder side frozen, its heads, AdamW over decoder and heads."""
    from agents.text import load_tokenizer

    model = VisitronNavigator.from_pretrained(src)
    tok = load_tokenizer(str(src))
    with torch.random.fork_rng(devices=[]):  # fresh heads are drawn from the run's seed, not torch's state
        torch.manual_seed(cfg.seed)
        heads = load_heads(src, model.config.decoder_hidden, cfg.ask_timing, cfg.ask_uncertainty)
    for p in model.bert.parameters():
        p.requires_grad_(False)
    for mod in (model.vis_proj, model.ctx_proj, model.h0):
        for p in mod.parameters():
            p.requires_grad_(False)
    dec = [p for p in model.parameters() if p.requires_grad]
    groups = [{"params": dec, "lr": cfg.lr}, {"params": list(heads.parameters()), "lr": cfg.heads_lr}]
    return model, tok, heads, torch.optim.AdamW(groups, weight_decay=0.0)


def _open_run(
    cfg: GameplayTrainConfig,
    navigator: str | Path,
    guide: str,
    questioner: str,
    out: Path,
    data_dir: Path | None,
) -> _Run:
    """Check the config, load the partners, the navigator (from ``out/last`` when it resumes) and the
    games, and write ``train_config.json``."""
    names = {"guide": guide, "questioner": questioner}
    _check(cfg, names)
    torch.set_num_threads(max(1, cfg.threads))
    last = out / "last"
    resume = (last / "trainer_state.pt").is_file()
    source = Path(last if resume else resolve_checkpoint(navigator, "navigator")).resolve()
    _check_default_guide(guide)
    out.mkdir(parents=True, exist_ok=True)
    model, tok, heads, opt = _trainable(cfg, source)
    rng = torch.Generator().manual_seed(cfg.seed)
    partners = make_partners(
        guide, questioner
    )  # after the heads: a seq2seq model's init draws from torch's RNG
    learners = _learners(cfg, partners, names, rng)
    blind_partners(cfg, partners)
    partner_params = [q for p in learners.values() for q in p.model.parameters()]
    partner_opt = torch.optim.AdamW(partner_params, lr=cfg.partner_lr, weight_decay=0.0) if learners else None
    origin = {**names, "source": str(navigator)}
    extra = {"gameplay": {**origin, "algorithm": cfg.algorithm, "co_trained": sorted(learners)}}
    train_set = _make_games(cfg.train_games, data_dir, cfg)
    eval_set = _make_games(cfg.eval_games, data_dir, cfg)
    draw, samples = np.random.default_rng([cfg.seed, 17]), np.random.default_rng([cfg.seed, 19])
    run = _Run(cfg, out, model, tok, heads, opt, rng, partners, learners, partner_opt, train_set, eval_set,
               extra, reward_terms(cfg), draw, samples, source)  # fmt: skip
    if resume:
        _resume(run, last)
    run_cfg = {**config_to_dict(cfg), "navigator": str(navigator), "guide": guide, "questioner": questioner}
    write_file(out / "train_config.json", json.dumps(run_cfg, indent=2) + "\n")
    return run


def _resume(run: _Run, last: Path) -> None:
    """Restore the optimizers, counters, random state, episode draws, evaluations and co-trained
    partners of ``last``; the log rows written after it go (they come again)."""
    from safetensors.torch import load_model

    st = torch.load(last / "trainer_state.pt", weights_only=False)
    run.opt.load_state_dict(st["optimizer"])
    run.it, run.best_gp = int(st["iter"]), float(st["best_gp"])
    run.rng.set_state(st["rng"])
    run.history = list(st.get("history", []))
    trim_jsonl(run.out / "log.jsonl", "iter", run.it)
    for role, p in run.learners.items():  # (a partner that was not learning before starts from its name)
        if (last / role / "model.safetensors").is_file():
            load_model(p.model, str(last / role / "model.safetensors"))
    if run.partner_opt is not None and st.get("partner_optimizer"):
        run.partner_opt.load_state_dict(st["partner_optimizer"])
    for _ in range(run.it):  # the same episode draws after a resume
        _draw(run)


def _evaluate(run: _Run, tag: str) -> dict[str, float]:
    """Greedy play on the held-out games (co-trained partners decode as their names say), logged."""
    for p in run.learners.values():
        p.sampling = False
    try:
        m = evaluate_gp(
            run.model, run.tok, run.partners, run.eval_set, run.cfg.eval_seeds, run.heads,
            run.cfg.learn_asking, terms=run.terms,
        )  # fmt: skip
    finally:
        for p in run.learners.values():
            p.sampling = True
    m.update(iter=run.it, split=tag)
    run.log(m)
    run.history.append(m)
    return m


def _checkpoint(run: _Run) -> None:
    """Evaluate on held-out houses, keep the best by GP, and write the resumable ``last``."""
    ev = _evaluate(run, "eval")
    if ev["gp"] > run.best_gp:
        run.best_gp = ev["gp"]
        _save(run, run.out / "best", {**run.extra, "iter": run.it, "eval": ev})
    state = {
        "optimizer": run.opt.state_dict(),
        "iter": run.it,
        "best_gp": run.best_gp,
        "rng": run.rng.get_state(),
        "history": run.history,
    }
    if run.partner_opt is not None:
        state["partner_optimizer"] = run.partner_opt.state_dict()
    _save(run, run.out / "last", {**run.extra, "iter": run.it}, state)


# ----------------------------------------------------------------------------- updates
def _draw(run: _Run) -> list[Episode]:
    """The next batch of training episodes: (game index, env seed, sample seed) triples."""
    n_train, b = len(run.train_set[0].games), run.cfg.batch_size
    games_i = run.draw.integers(n_train, size=b)
    seeds = run.draw.integers(1 << 30, size=b)
    samples = run.samples.integers(1 << 62, size=b)
    return [(int(g), int(s), int(k)) for g, s, k in zip(games_i, seeds, samples)]


def _keep(cfg: GameplayTrainConfig) -> str:
    """What a training decision keeps: inputs for PPO, the autograd graph for A2C."""
    return KEEP_INPUTS if cfg.algorithm == "ppo" else KEEP_GRAPH


def _player(run: _Run) -> Player:
    """The run's own :class:`Player` (its navigator, heads, partners and training games)."""
    cfg = run.cfg
    return Player(run.model, run.tok, run.heads, run.partners, run.learners, run.train_set,
                  cfg.learn_asking, _keep(cfg), run.terms)  # fmt: skip


def _collector(
    run: _Run, guide: str, questioner: str, data_dir: Path | None
) -> LocalCollector | RayCollector:
    """The collector of ``rollout_backend`` (Ray actors build their players as this run did)."""
    cfg = run.cfg
    if cfg.rollout_backend != "ray":
        return LocalCollector(cfg.rollout_workers)
    data = str(Path(data_dir).resolve()) if data_dir else None
    spec = WorkerSpec(cfg, str(run.source), guide, questioner, data, _keep(cfg), str(Path.cwd()))
    return RayCollector(spec, cfg.rollout_workers, cfg.ray_address)


def _imitation_at(cfg: GameplayTrainConfig, it: int) -> float:
    """The imitation weight at update ``it`` (linear from imitation_weight to imitation_final)."""
    frac = it / max(1, cfg.iters - 1)
    return cfg.imitation_weight + (cfg.imitation_final - cfg.imitation_weight) * frac


def _step(opt: torch.optim.Optimizer, loss: torch.Tensor, params: list[nn.Parameter], clip: float) -> None:
    """One optimizer step on ``loss`` with the gradient norm clipped."""
    opt.zero_grad()
    loss.backward()
    nn.utils.clip_grad_norm_(params, clip)
    opt.step()


def _a2c_step(run: _Run, slots: list[Played], imitation: float) -> dict[str, float]:
    """One A2C step on the batch (played with keep='graph')."""
    loss, parts = a2c_loss(slots, run.cfg, imitation)
    _step(run.opt, loss, run.params, run.cfg.grad_clip)
    return {"loss": loss.item(), **parts}


def _ppo_step(run: _Run, slots: list[Played], imitation: float) -> dict[str, float]:
    """PPO on the batch (played with keep='inputs'): ppo_epochs passes over shuffled minibatches; the
    logged parts are means over the minibatch steps."""
    cfg = run.cfg
    batch = ppo_batch(slots, cfg.gamma, cfg.gae_lambda)
    if batch is None:
        return {}
    logs = []
    for _ in range(cfg.ppo_epochs):
        order = torch.randperm(len(batch), generator=run.rng)
        for idx in order.chunk(cfg.ppo_minibatches):
            loss, parts = ppo_loss(run.model, run.heads, batch, idx, cfg, imitation)
            _step(run.opt, loss, run.params, cfg.grad_clip)
            logs.append(parts)
    return {k: float(np.mean([p[k] for p in logs])) for k in logs[0]}


def _partner_step(run: _Run, slots: list[Played]) -> dict[str, Any]:
    """One REINFORCE step of the co-trained partners on the batch's utterances."""
    if not run.learners:
        return {}
    loss, parts = reinforce_loss(run.learners, slots, run.cfg.gamma)
    if loss is not None:
        params = [q for p in run.learners.values() for q in p.model.parameters()]
        _step(run.partner_opt, loss, params, run.cfg.grad_clip)
        parts["partner_loss"] = loss.item()
    return parts


def _update(run: _Run) -> dict[str, Any]:
    """One update: collect a batch of training episodes, take the algorithm's steps, then the partners'."""
    cfg = run.cfg
    eps = _draw(run)
    imitation = _imitation_at(cfg, run.it)
    slots = run.collector.collect(_player(run), eps)
    parts = _ppo_step(run, slots, imitation) if cfg.algorithm == "ppo" else _a2c_step(run, slots, imitation)
    parts.update(_partner_step(run, slots))
    run.it += 1
    return {"iter": run.it, "split": "train", **parts, **_metrics(slots)}


def _updates(run: _Run, progress: bool) -> None:
    """The updates still to do (up to ``iters`` or the time limit), logged, with the periodic checkpoints."""
    from tqdm import tqdm

    cfg = run.cfg
    t0 = time.time()
    bar = tqdm(total=cfg.iters, initial=run.it, desc="gameplay", disable=not progress, dynamic_ncols=True)
    while run.it < cfg.iters:
        if cfg.time_limit_min > 0 and time.time() - t0 > 60 * cfg.time_limit_min:
            break
        rec = _update(run)
        run.log(rec)
        bar.update(1)
        bar.set_postfix(reward=f"{rec['reward']:.2f}", gp=f"{rec['gp']:.2f}", q=f"{rec['questions']:.1f}")
        if run.it % cfg.eval_every == 0 or run.it == cfg.iters:
            _checkpoint(run)
    bar.close()


def train(
    cfg: GameplayTrainConfig,
    navigator: str | Path,
    guide: str,
    questioner: str,
    out: Path,
    data_dir: Path | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Fine-tune ``navigator`` (a checkpoint dir) with the partners; resumes from ``out/last``."""
    run = _open_run(cfg, navigator, guide, questioner, out, data_dir)
    run.log = lambda row: append_line(out / "log.jsonl", json.dumps(row))
    if run.it == 0:
        before = _evaluate(run, "before")
        run.best_gp = before["gp"]
        _save(run, out / "best", {**run.extra, "iter": 0, "eval": before})
    run.collector = _collector(run, guide, questioner, data_dir)
    try:
        _updates(run, progress)
    finally:
        run.collector.close()
    if not run.history or run.history[-1]["iter"] != run.it:
        _checkpoint(run)
    evals = [e for e in run.history if e["split"] != "train"]
    summary = {"iters": run.it, "best_gp": run.best_gp, "evals": evals, "out": str(out)}
    write_file(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def main(args: argparse.Namespace) -> int:
    """The ``gameplay train finetune`` command."""
    if getattr(args, "show_config", False):
        print(describe_config(GameplayTrainConfig))
        return 0
    if not getattr(args, "out", None) or not getattr(args, "navigator", None):
        print("gameplay train finetune: --navigator DIR and --out DIR are required", file=sys.stderr)
        return 2
    cfg = load_config(GameplayTrainConfig, args.config, getattr(args, "overrides", None))
    nav = str(args.navigator)
    nav = nav.split(":", 1)[1] if nav.startswith("visitron:") else nav
    data = getattr(args, "data", None)
    guide = getattr(args, "guide", None) or cfg.guide
    questioner = getattr(args, "questioner", None) or cfg.questioner
    with claim_out(args.out, "finetune"):
        summary = train(cfg, nav, guide, questioner, Path(args.out), Path(data) if data else None)
    print(
        json.dumps({k: v for k, v in summary.items() if k != "evals"} | {"last_eval": summary["evals"][-1]})
    )
    return 0
