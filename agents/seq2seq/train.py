"""``gameplay train guide|questioner --config FILE [--data DIR] --out DIR``: train a seq2seq Guide or Questioner.

Two phases, one straight loop: pre-training on scripted dialogs (FollowerNavigator, TemplateQuestioner
and TemplateGuide playing procedural houses and, with ``--data``, the real houses not held out) and,
for the guide, on R2R's human route descriptions (``r2r`` key: the speaker data of Speaker-Follower,
turned into the guide's own look-ahead input by :func:`agents.seq2seq.data.r2r_examples`), then
fine-tuning on the human question-answer pairs of the NDH/CVDN files (``ndh``, ``cvdn`` keys), mixed with
a share of the pre-training examples (``finetune_mix``; each source starts with its style word, so the
model keeps both ways of speaking apart).

Splits are by house and deterministic: the houses of the human files are split with
:func:`scenarios.sets.split_by_house` (``test_fraction``, ``split_seed``) into held-out test houses, never
trained on (``gameplay eval`` scores them), and the rest; the rest again (``val_fraction``,
``split_seed + 1``) into validation houses (model selection) and training houses. Scripted dialogs in real
houses, and R2R paths, use only ``train`` houses of ``splits.json`` outside test and validation (the
validation houses' R2R paths join the pre-training validation).

``--out DIR`` receives ``last/`` (model and trainer state, written at every validation: a rerun resumes
from it), ``best/`` (lowest validation loss of the last phase), ``pretrained/`` (end of pre-training),
``examples/`` (the split and the cached examples) and ``log.jsonl``. The trainer state holds the
optimizer and the random state (the dropout masks), so a run killed and resumed ends with the weights
of an uninterrupted one; the log rows a killed run wrote after its last checkpoint are dropped when it
resumes (and logged again).
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.checkpoints import append_line, trim_jsonl, write_file, writing_folder
from agents.config import (
    check_lr_schedule,
    claim_out,
    config_to_dict,
    describe_config,
    field_docs,
    load_config,
    lr_at,
)
from agents.rng import rng_state, set_rng_state
from agents.seq2seq.data import (
    GUIDE,
    QUESTIONER,
    Example,
    cvdn_examples,
    load_examples,
    ndh_examples,
    r2r_examples,
    save_examples,
    scripted_examples,
)
from agents.seq2seq.model import Seq2SeqConfig, Seq2SeqModel
from scenarios.errors import ScenarioError

__all__ = ["TrainConfig", "main_guide", "main_questioner", "train", "prepare_data", "resolve_data_file"]


@dataclass
class TrainConfig(Seq2SeqConfig):
    """Training of a seq2seq Guide or Questioner (the model fields are those of Seq2SeqConfig)."""

    ndh: list[str] = field(default_factory=lambda: ["ndh/val_seen.json"])
    "human NDH files (relative paths are looked up in the current directory, then under --data)"
    cvdn: list[str] = field(default_factory=list)
    "human CVDN dialog files (whole dialogs, the CVDN dataset format)"
    r2r: list[str] = field(default_factory=list)
    "guide only: R2R files whose human instructions pre-train the guide (paths in held-out houses dropped)"
    r2r_style: str = "human"
    "style word of the R2R examples: human (the same as the NDH answers) or r2r (their own, so that the guide can be asked to answer as the R2R speaker: seq2seq:DIR,style=r2r)"
    test_fraction: float = 0.2
    "share of the human files' houses held out for evaluation (never trained on)"
    val_fraction: float = 0.15
    "share of the human files' houses used for validation (model selection)"
    split_seed: int = 0
    "seed of the house splits"
    scripted_games: str = "procedural:40:1"
    "game set of the scripted pre-training dialogs in procedural houses"
    scripted_episodes: int = 1500
    "scripted episodes played in those houses"
    scripted_real_episodes: int = 600
    "scripted episodes in the real houses outside test and validation (needs --data; 0: none)"
    scripted_val_games: str = "procedural:6:2"
    "game set of the scripted validation dialogs (pre-training phase)"
    scripted_val_episodes: int = 48
    "scripted validation episodes"
    scripted_blind_share: float = 0.0
    "questioner only: share of the scripted episodes (train and validation) played with the blind guide (guide_blind, filter localizer), whose template questions say where the navigator is"
    human_blind: bool = False
    "questioner only: human questions that describe where the navigator is (they name its room or an object in view, or say 'I'm in' or 'I see') are also given the blind guide's room and moves, so they teach what to say to a blind guide"
    batch_size: int = 32
    "examples per optimiser step"
    lr: float = 1e-3
    "peak learning rate of pre-training (AdamW, linear warm-up then cosine decay)"
    finetune_lr: float = 3e-4
    "peak learning rate of fine-tuning"
    weight_decay: float = 0.01
    "AdamW weight decay"
    warmup_steps: int = 0
    "linear warm-up steps at the start of each phase"
    lr_schedule: str = "constant"
    "constant, or cosine (decay to 10% over each phase, after the warm-up); constant with no warm-up is the default because the guide's encoder collapsed (its output the same for every input) whenever the early learning rate was low: with 50 warm-up steps, and with cosine decay"
    pretrain_steps: int = 400
    "optimiser steps on scripted dialogs (and R2R instructions)"
    finetune_steps: int = 300
    "optimiser steps on human pairs (skipped when there are none)"
    finetune_mix: float = 0.25
    "share of scripted examples in fine-tuning batches"
    eval_every: int = 100
    "validate (and write last/) every this many steps, and at the end of each phase"
    seed: int = 0
    "seed of initialisation, batching and scripted play"
    threads: int = 2
    "torch CPU threads"
    time_limit_min: float = 0.0
    "wall-clock budget in minutes (0: none), shared by the phases in proportion to their steps; a phase out of time ends early"


#: Fields that may change between a run and its resumption (they do not change what is trained).
_RUNTIME_FIELDS = ("threads", "time_limit_min", "eval_every")


# ----------------------------------------------------------------------------- data
def resolve_data_file(name: str, data_dir: Path | None) -> Path:
    """A file given by the user: as given when it exists, else under the data directory."""
    p = Path(name).expanduser()
    if p.is_file():
        return p
    if data_dir is not None and (data_dir / p).is_file():
        return data_dir / p
    raise ScenarioError(
        f"file not found: {name}" + (f" (nor under {data_dir})" if data_dir else " (pass --data DIR?)")
    )


def _human_data(cfg: TrainConfig, data_dir: Path | None) -> tuple[dict[str, Any], list[Any], list[Any]]:
    """(scenes by scan, games for splitting, [(kind, records)]) of the human files."""
    from scenarios.datasets import cvdn_dialogs_to_games, read_cvdn, read_ndh, reconstruct_games
    from scenarios.scene import load_matterport_scene

    if data_dir is None:
        return {}, [], []
    sources, games = [], []
    for name in cfg.ndh:
        insts = read_ndh(resolve_data_file(name, data_dir))
        sources.append(("ndh", insts))
        games += reconstruct_games(insts)
    for name in cfg.cvdn:
        dialogs = read_cvdn(resolve_data_file(name, data_dir))
        sources.append(("cvdn", dialogs))
        games += cvdn_dialogs_to_games(dialogs)
    scenes = {s: load_matterport_scene(data_dir, s) for s in sorted({g.scan for g in games})}
    return scenes, games, sources


def house_split(games: list[Any], cfg: TrainConfig) -> dict[str, list[str]]:
    """{"train", "val", "test"}: sorted scans of the human data, split by house (see the module doc)."""
    from scenarios.sets import split_by_house

    if not games:
        return {"train": [], "val": [], "test": []}
    rest, test = split_by_house(games, cfg.test_fraction, cfg.split_seed)
    frac = cfg.val_fraction / max(1e-9, 1.0 - cfg.test_fraction)
    train, val = split_by_house(rest, min(1.0, frac), cfg.split_seed + 1) if rest else ([], [])
    return {k: sorted({g.scan for g in v}) for k, v in (("train", train), ("val", val), ("test", test))}


def prepare_data(cfg: TrainConfig, data_dir: Path | None, log: Any = print) -> dict[str, Any]:
    """All examples of the role, by part: scripted train/val, human train/val (test is left out), and the split."""
    from scenarios.sets import load_game_set

    role = cfg.role
    t0 = time.time()
    scenes, games, sources = _human_data(cfg, data_dir)
    split = house_split(games, cfg)
    human: list[Example] = []
    blind_human = cfg.human_blind and role == QUESTIONER
    for kind, records in sources:
        make = ndh_examples if kind == "ndh" else cvdn_examples
        human += make(records, scenes, role, cfg.lookahead)
        if blind_human:
            human += [
                e for e in make(records, scenes, role, cfg.lookahead, blind=True) if "room" in e.observation
            ]
    pick = lambda ex, part: [e for e in ex if e.scan in set(split[part])]  # noqa: E731

    def play(games: Any, episodes: int, seed: int) -> list[Example]:
        """The role's scripted examples of ``episodes`` games, a share of them with the blind guide."""
        blind = round(episodes * cfg.scripted_blind_share) if role == QUESTIONER else 0
        pair = scripted_examples(games, episodes - blind, seed, cfg.lookahead)
        out = pair[0] if role == GUIDE else pair[1]
        if blind:
            out += scripted_examples(games, blind, seed + 7_919, cfg.lookahead, guide_blind=True)[1]
        return out

    scripted = play(load_game_set(cfg.scripted_games), cfg.scripted_episodes, cfg.seed)
    if data_dir is not None and cfg.scripted_real_episodes > 0:
        from scenarios.scene import load_cvdn_tables
        from scenarios.sets import house_splits

        held = set(split["val"]) | set(split["test"])
        allowed = set(house_splits(data_dir)["train"])  # never the reserved val_unseen / test houses
        scans = [s for s in sorted(load_cvdn_tables(data_dir)[2]) if s not in held and s in allowed]
        real = load_game_set("cvdn:" + ",".join(scans), data_dir)
        scripted += play(real, cfg.scripted_real_episodes, cfg.seed + 1)
    r2r_parts = _r2r_parts(cfg, data_dir, split, scenes) if role == GUIDE else {}
    val_set = load_game_set(cfg.scripted_val_games)
    scripted_val = play(val_set, cfg.scripted_val_episodes, cfg.seed + 2)
    parts = {
        "scripted_train": scripted,
        "scripted_val": scripted_val,
        "human_train": pick(human, "train"),
        "human_val": pick(human, "val"),
        **r2r_parts,
    }
    log(
        f"data ({time.time() - t0:.0f} s): "
        + ", ".join(f"{k} {len(v)}" for k, v in parts.items())
        + f"; human houses train/val/test {len(split['train'])}/{len(split['val'])}/{len(split['test'])}"
    )
    return {"parts": parts, "split": split}


def _r2r_parts(
    cfg: TrainConfig, data_dir: Path | None, split: dict[str, list[str]], scenes: dict[str, Any]
) -> dict[str, list[Example]]:
    """``r2r_train`` (paths in ``train`` houses outside the held-out ones) and ``r2r_val`` (paths in the
    validation houses) guide examples of the ``r2r`` files."""
    from scenarios.datasets import read_r2r
    from scenarios.scene import load_matterport_scene
    from scenarios.sets import house_splits

    if not cfg.r2r:
        return {}
    if cfg.r2r_style not in ("human", "r2r"):
        raise ScenarioError(f"r2r_style: {cfg.r2r_style!r} is not one of human, r2r")
    if data_dir is None:
        raise ScenarioError("r2r: the R2R files need --data DIR (for the houses' graphs)")
    allowed = set(house_splits(data_dir)["train"]) - set(split["test"])
    paths = [p for name in cfg.r2r for p in read_r2r(resolve_data_file(name, data_dir)) if p.scan in allowed]
    scenes = dict(scenes)
    for scan in sorted({p.scan for p in paths} - set(scenes)):
        scenes[scan] = load_matterport_scene(data_dir, scan, with_games=False)
    val = set(split["val"])
    return {
        "r2r_train": r2r_examples(
            [p for p in paths if p.scan not in val], scenes, cfg.lookahead, cfg.r2r_style
        ),
        "r2r_val": r2r_examples([p for p in paths if p.scan in val], scenes, cfg.lookahead, cfg.r2r_style),
    }


# ----------------------------------------------------------------------------- training
def _batch_indices(n: int, batch_size: int, seed: int, phase: int, step: int) -> np.ndarray:
    """The example indices of one step: epochs of a seeded permutation, a pure function of the step."""
    per_epoch = max(1, n // batch_size)
    epoch, k = divmod(step, per_epoch)
    perm = np.random.default_rng([seed, phase, epoch]).permutation(n)
    return perm[k * batch_size : (k + 1) * batch_size] if n >= batch_size else perm


def _mixed_batch(
    main: list[Example], extra: list[Example], mix: float, cfg: TrainConfig, phase: int, step: int
) -> list[Example]:
    n_extra = int(round(mix * cfg.batch_size)) if extra else 0
    a = _batch_indices(len(main), cfg.batch_size - n_extra, cfg.seed, phase, step)
    b = _batch_indices(len(extra), n_extra, cfg.seed + 7, phase, step) if n_extra else []
    return [main[i] for i in a] + [extra[i] for i in b]


def _loss(model: Seq2SeqModel, batch: list[Example]) -> torch.Tensor:
    enc = model.encode_sources([e.source for e in batch], [e.features for e in batch])
    return model(enc, model.encode_targets([e.target for e in batch])).loss


@torch.no_grad()
def validation_loss(model: Seq2SeqModel, examples: list[Example], batch_size: int = 64) -> float:
    """Mean token cross-entropy over ``examples`` (dropout off)."""
    if not examples:
        return float("nan")
    was = model.training
    model.eval()
    total, count = 0.0, 0
    for i in range(0, len(examples), batch_size):
        chunk = examples[i : i + batch_size]
        total += float(_loss(model, chunk)) * len(chunk)
        count += len(chunk)
    model.train(was)
    return total / count


def _model_config(cfg: TrainConfig) -> Seq2SeqConfig:
    names = {f.name for f in dataclasses.fields(Seq2SeqConfig)}
    return Seq2SeqConfig(**{k: v for k, v in dataclasses.asdict(cfg).items() if k in names})


def _save(
    model: Seq2SeqModel,
    folder: Path,
    info: dict,
    state: dict | None = None,
    human: list[Example] | None = None,
    also: Callable[[Path], None] | None = None,
) -> None:
    """Write a checkpoint atomically (:func:`agents.checkpoints.writing_folder`): the model, the trainer
    ``state``, the retrieval pool of the ``human`` pairs and whatever ``also(tmp)`` adds go into a
    temporary folder that then replaces ``folder``, so a kill leaves the old checkpoint or the new one."""
    with writing_folder(folder) as tmp:
        model.save_pretrained(tmp, extra={"train_info": info})
        if state is not None:
            torch.save(state, tmp / "trainer_state.pt")
        if human is not None:
            _write_retrieval_pool(tmp, human)
        if also is not None:
            also(tmp)


def _write_retrieval_pool(folder: Path, examples: list[Example]) -> None:
    """The human training pairs beside the checkpoint: the retrieval baseline and the random-answer pool."""
    save_examples(folder / "train_pairs.jsonl", examples)
    (folder / "train_utterances.txt").write_text("".join(e.target + "\n" for e in examples))


@dataclass
class _Phase:
    """One phase of a run: its name, data, steps, peak learning rate and the share mixed in."""

    name: str
    train: list[Example]
    val: list[Example]
    steps: int
    peak: float
    extra: list[Example]
    mix: float


@dataclass
class _Run:
    """A seq2seq run in progress: the model, the trainer state (``OUT/last/trainer_state.pt``), where it logs."""

    cfg: TrainConfig
    out: Path
    model: Seq2SeqModel
    state: dict[str, Any]
    info: dict[str, Any]
    human: list[Example]
    total: int
    bar: Any
    log: Any


def _open_run(cfg: TrainConfig, out: Path) -> None:
    """Refuse an ``--out`` trained with another config (runtime fields aside); write this one."""
    out.mkdir(parents=True, exist_ok=True)
    saved_cfg = out / "train_config.json"
    if saved_cfg.is_file():
        old = json.loads(saved_cfg.read_text())
        diff = sorted(
            k for k, v in config_to_dict(cfg).items() if k in old and old[k] != v and k not in _RUNTIME_FIELDS
        )
        if diff:
            raise ScenarioError(
                f"{out} was trained with another config (fields {diff} differ): use a new --out, or delete {out}"
            )
    write_file(saved_cfg, json.dumps(config_to_dict(cfg), indent=2) + "\n")


def _cached_examples(cfg: TrainConfig, out: Path, data_dir: Path | None, log: Any) -> tuple[dict, dict]:
    """(split, example parts), cached in ``OUT/examples`` (written whole, :func:`writing_folder`) so that
    a resumed run trains on the same ones."""
    cache = out / "examples"
    if (cache / "split.json").is_file():
        split = json.loads((cache / "split.json").read_text())
        parts = {p.stem: load_examples(p) for p in sorted(cache.glob("*.jsonl"))}
        log("examples from " + str(cache))
        return split, parts
    data = prepare_data(cfg, data_dir, log)
    split, parts = data["split"], data["parts"]
    with writing_folder(cache) as tmp:
        for name, ex in parts.items():
            save_examples(tmp / f"{name}.jsonl", ex)
        (tmp / "split.json").write_text(json.dumps(split, indent=2) + "\n")
    return split, parts


def _model(cfg: TrainConfig, out: Path, texts: list[str], log: Any) -> tuple[Seq2SeqModel, dict[str, Any]]:
    """A fresh model (seeded, output vocabulary from ``texts``) or the one in ``OUT/last``, with its state."""
    torch.manual_seed(cfg.seed)
    last = out / "last"
    state: dict[str, Any] = {"step": 0, "best": float("inf"), "phase_best": float("inf")}
    if (last / "trainer_state.pt").is_file():
        model = Seq2SeqModel.from_pretrained(last, _model_config(cfg))
        state = torch.load(last / "trainer_state.pt", weights_only=False)
        log(f"resuming from {last} at step {state['step']}")
    else:
        model = Seq2SeqModel(_model_config(cfg))
        k = model.set_output_vocab(texts)
        log(
            f"model: {sum(p.numel() for p in model.parameters()) / 1e6:.2f} M parameters, output vocabulary {k} tokens"
        )
    model.train()
    return model, state


def _pretrain_examples(parts: dict[str, list[Example]]) -> list[Example]:
    """The pre-training examples: the scripted dialogs and (guide) the R2R instructions."""
    return parts["scripted_train"] + parts.get("r2r_train", [])


def _phases(cfg: TrainConfig, parts: dict[str, list[Example]]) -> list[_Phase]:
    """Pre-training on scripted dialogs and R2R instructions, then fine-tuning on the human pairs (with
    pre-training examples mixed in)."""
    scripted = _pretrain_examples(parts)
    human = parts["human_train"]
    pre_val = parts["scripted_val"] + parts.get("r2r_val", [])
    phases = [_Phase("pretrain", scripted, pre_val, cfg.pretrain_steps, cfg.lr, [], 0.0)]
    if human and cfg.finetune_steps > 0:
        phases.append(
            _Phase(
                "finetune",
                human,
                parts["human_val"],
                cfg.finetune_steps,
                cfg.finetune_lr,
                scripted,
                cfg.finetune_mix,
            )
        )
    phases = [p for p in phases if p.train and p.steps > 0]
    if not phases:
        raise ScenarioError("nothing to train: pretrain_steps and finetune_steps are 0 or their data empty")
    return phases


def _validate(run: _Run, phase: _Phase, done: int, losses: list[float], t0: float, final: bool) -> None:
    """Validation loss, logged; the best of the final phase to ``OUT/best``."""
    cfg, state = run.cfg, run.state
    val = validation_loss(run.model, phase.val)
    rec = {
        "step": done,
        "phase": phase.name,
        "train_loss": float(np.mean(losses[-cfg.eval_every :])),
        "val_loss": val,
        "seconds": round(time.time() - t0, 1),
    }
    append_line(run.out / "log.jsonl", json.dumps(rec))
    run.log(f"step {done}/{run.total} {phase.name}: train loss {rec['train_loss']:.3f}, val loss {val:.3f}")
    if math.isfinite(val) and val < state["phase_best"]:
        state["phase_best"] = val
        if final:
            state["best"] = val
            info = dict(run.info, step=done, val_loss=val, phase=phase.name)
            _save(run.model, run.out / "best", info, human=run.human)


def _train_phase(run: _Run, k_phase: int, phase: _Phase, start: int, final: bool) -> None:
    """Steps ``start + state["step"]`` .. ``start + steps`` of a phase, validating and saving ``OUT/last``
    every ``eval_every`` steps, at its end, and when its share of the time budget is spent."""
    cfg, state, model, last = run.cfg, run.state, run.model, run.out / "last"
    end = start + phase.steps
    opt = torch.optim.AdamW(model.parameters(), lr=phase.peak, weight_decay=cfg.weight_decay)
    if state.get("phase") == phase.name and "optimizer" in state:
        opt.load_state_dict(state["optimizer"])
    elif state.get("phase") != phase.name:
        state["phase_best"] = float("inf")
    t0, losses = time.time(), []
    share = (end - state["step"]) / run.total
    deadline = t0 + 60.0 * cfg.time_limit_min * share if cfg.time_limit_min > 0 else None
    for step in range(state["step"], end):
        k = step - start
        for g in opt.param_groups:
            g["lr"] = lr_at(k, phase.steps, cfg.warmup_steps, phase.peak, cfg.lr_schedule)
        loss = _loss(model, _mixed_batch(phase.train, phase.extra, phase.mix, cfg, k_phase, k))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        losses.append(float(loss.detach()))
        run.bar.update(1)
        run.bar.set_postfix(phase=phase.name, loss=f"{np.mean(losses[-20:]):.3f}")
        done = step + 1
        out_of_time = deadline is not None and time.time() > deadline and done < end
        if done % cfg.eval_every == 0 or done == end or out_of_time:
            _validate(run, phase, done, losses, t0, final)
            state.update(step=done, phase=phase.name, optimizer=opt.state_dict(), rng=rng_state())
            if out_of_time:
                run.log(f"{phase.name}: time budget spent after {done - start} of {phase.steps} steps")
                state["step"] = end
                run.bar.update(end - done)
            _save(model, last, dict(run.info, step=done, phase=phase.name), state, human=run.human)
            if out_of_time:
                break


def train(cfg: TrainConfig, out: Path, data_dir: Path | None = None, progress: bool = True) -> Path:
    """Train (or resume) into ``out``; returns the folder of the best checkpoint."""
    from tqdm import tqdm

    check_lr_schedule(cfg.lr_schedule)  # before minutes of example extraction
    torch.set_num_threads(max(1, cfg.threads))

    def log(msg: str) -> None:
        tqdm.write(f"[train {cfg.role}] {msg}", file=sys.stderr)

    _open_run(cfg, out)
    split, parts = _cached_examples(cfg, out, data_dir, log)
    info = {
        "role": cfg.role,
        "human_files": list(cfg.ndh) + list(cfg.cvdn),
        "split": split,
        "seen_scans": sorted(set(split["train"]) | set(split["val"])),
        "split_rule": f"split_by_house(test_fraction={cfg.test_fraction}, seed={cfg.split_seed}), then "
        f"val_fraction={cfg.val_fraction} of all houses with seed {cfg.split_seed + 1}",
    }
    scripted, human = _pretrain_examples(parts), parts["human_train"]
    if not scripted and not human:
        raise ScenarioError("no training examples: check scripted_games and the human files")
    model, state = _model(cfg, out, [e.target for e in scripted + human], log)
    phases = _phases(cfg, parts)
    total = sum(p.steps for p in phases)
    best_dir = out / "best"
    bar = tqdm(
        total=total, initial=state["step"], desc=f"train {cfg.role}", disable=not progress, dynamic_ncols=True
    )
    run = _Run(cfg, out, model, state, info, human, total, bar, log)
    if state["step"] > 0:
        trim_jsonl(out / "log.jsonl", "step", state["step"])  # rows after the checkpoint come again
    set_rng_state(state.get("rng"))  # the dropout masks go on as in the run that wrote OUT/last
    start = 0
    for k_phase, phase in enumerate(phases):
        end = start + phase.steps
        pretrained = phase.name == "pretrain" and state["step"] == end and not (out / "pretrained").is_dir()
        if state["step"] < end:
            _train_phase(run, k_phase, phase, start, final=k_phase == len(phases) - 1)
            pretrained = phase.name == "pretrain"
        if pretrained:  # (also when a kill came between the last checkpoint of pre-training and this)
            _save(model, out / "pretrained", dict(info, step=end, phase=phase.name), human=human)
        start += phase.steps
    bar.close()
    if not best_dir.exists():  # no finite validation loss: keep the last model
        _save(model, best_dir, dict(info, step=state["step"], phase=phases[-1].name), human=human)
    log(f"done: best checkpoint {best_dir} (val loss {state['best']:.3f})")
    return best_dir


# ----------------------------------------------------------------------------- CLI
def _main(args: Any, role: str) -> int:
    if getattr(args, "show_config", False):
        print(describe_train_config())
        return 0
    if not getattr(args, "out", None):
        raise ScenarioError(f"gameplay train {role}: --out DIR is required")
    cfg = load_config(TrainConfig, getattr(args, "config", None), getattr(args, "overrides", None))
    if cfg.role != role:
        if getattr(args, "config", None) and _yaml_has_role(args.config):
            raise ScenarioError(f"{args.config}: role {cfg.role!r}, but this is `gameplay train {role}`")
        cfg = dataclasses.replace(cfg, role=role)
    if not 0.0 <= cfg.scripted_blind_share <= 1.0:
        raise ScenarioError(f"scripted_blind_share: {cfg.scripted_blind_share!r} is not in [0, 1]")
    data = Path(args.data).expanduser() if getattr(args, "data", None) else None
    with claim_out(args.out, role):
        train(cfg, Path(args.out), data)
    return 0


def describe_train_config() -> str:
    """The ``--show-config`` listing: every field of :class:`TrainConfig` with its type, default and doc
    (the model fields documented in :class:`Seq2SeqConfig`)."""
    docs = {**field_docs(Seq2SeqConfig), **field_docs(TrainConfig)}
    lines = describe_config(TrainConfig).splitlines()
    out = [lines[0]]
    for line in lines[1:]:
        if line.startswith("      "):
            continue
        out.append(line)
        name = line.split()[0]
        if name in docs:
            out.append(f"      {docs[name]}")
    return "\n".join(out)


def _yaml_has_role(path: str) -> bool:
    import yaml

    loaded = yaml.safe_load(Path(path).read_text()) or {}
    return isinstance(loaded, dict) and "role" in loaded


def main_guide(args: Any) -> int:
    """``gameplay train guide``."""
    return _main(args, GUIDE)


def main_questioner(args: Any) -> int:
    """``gameplay train questioner``."""
    return _main(args, QUESTIONER)
