"""``gameplay train asker-search``: an asking head fitted by policy search on game-play, with no labels.

The labels of ``gameplay train asker`` (teacher rules, the value of one question) only stand in for what
an asking policy is for. This trainer fits the policy to that directly. Its head is a linear score over
what the navigator knows at each decision (:data:`agents.asking.head.SCORE_FEATURES`: the entropy and
the top and STOP probabilities of its move distribution, and the dialog clock)::

    ask  <=>  entropy + w . f  >  T

The entropy's weight is fixed at 1, so ``uncertainty:T`` is the point w = 0, where the search starts.
The cross-entropy method (CEM) searches (w, T) for the largest mean GP minus ``question_cost`` metres per
question in the navigator's own general game-play (template questioner and guide) on its training
houses. Every candidate of an iteration plays the same games and seeds, in one batched run.

The head is saved as one ``Linear`` on the features with logit = ``scale`` * (score - T), so
``learned:DIR:P`` asks when score >= T + logit(P) / ``scale``: its threshold moves along the curve as T
does for ``uncertainty:T``. ``OUT/search.json`` keeps the search state after each iteration, so a rerun
resumes; the head goes to ``OUT/head`` (the run folder loads as it)::

    gameplay train asker-search --config agents/configs/asker-search-tiny.yaml --navigator runs/dg2-s0 \\
        --data ../shared/data --out runs/asker-search-s0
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

from agents.asking.head import (
    SCORE_FEATURES,
    AskerHead,
    HeadInputs,
    attended_states,
    navigator_fingerprint,
    save_asker_run,
)
from agents.checkpoints import write_file
from agents.config import config_to_dict, run_trainer
from scenarios.errors import ScenarioError

__all__ = ["AskerSearchConfig", "PopulationAsker", "play_population", "search", "main"]

STATE_FILE = "search.json"
#: initial spread of each weight of w (SCORE_FEATURES[1:]), in units of the entropy (nats)
INIT_SD = (0.5, 0.3, 0.3, 0.3, 0.5, 0.5, 1.0)


@dataclass
class AskerSearchConfig:
    """Policy search (CEM) of the linear asking score on a frozen navigator's game-play."""

    navigator: str = ""
    "navigator checkpoint directory (``--navigator`` overrides it)"
    games: str = ""
    "game set to search on; empty = the CVDN games of the navigator's training houses (split as gameplay train dagger)"
    val_games: str = ""
    "game set for the closing comparison with uncertainty:init_threshold; empty = the CVDN games of its validation houses"
    question_cost: float = 2.5
    "metres of GP one question costs in the objective (mean GP - cost x mean questions)"
    target_questions: float = 8.0
    "questions an episode the saved head's default threshold is calibrated to on the search games, \
whatever the navigator (0 = keep the searched threshold): a cost in metres suits one navigator, a rate holds"
    calibration_games: int = 150
    "games (drawn from the search games) the threshold calibration plays every grid point on"
    iterations: int = 14
    "CEM iterations"
    population: int = 12
    "candidates per iteration (the first is the current mean)"
    elite: int = 4
    "best candidates the mean and spread are refitted to"
    games_per_iteration: int = 150
    "games drawn (without replacement) for each iteration; every candidate plays all of them"
    init_threshold: float = 1.5
    "T of the starting point, uncertainty:T (nats)"
    init_sd_threshold: float = 0.4
    "initial spread of T"
    init_sd_scale: float = 1.0
    "multiplies the initial spread of every weight (INIT_SD)"
    min_sd: float = 0.05
    "floor of every spread"
    smoothing: float = 0.5
    "share of the old mean and spread kept at each refit"
    scale: float = 2.0
    "logit = scale x (score - T) in the saved head: learned:DIR:P asks when score >= T + logit(P) / scale"
    max_steps: int = 40
    "navigation steps per episode (general game-play)"
    max_turns: int = 20
    "question exchanges per episode"
    rollout_batch: int = 64
    "episodes in flight"
    guide_blind: bool = False
    "search (and validate) in games with the blind guide (guide_blind, filter localizer; docs/localization.md)"
    seed: int = 0
    "seed of the draws of games, episode seeds and candidates"
    threads: int = 1
    "torch threads (0 = torch's default)"


class PopulationAsker:
    """Asks as candidate c of a population: score = entropy + W[c] . f > T[c], f the rest of the search
    features. ``plan[j]`` is the candidate of the j-th episode the runner starts (it resets the policy
    once per episode, in order), so all candidates can play in one :class:`~gameplay.play.BatchRunner`."""

    def __init__(self, weights: np.ndarray, thresholds: np.ndarray, plan: Sequence[int]):
        self.w, self.t, self.plan = np.asarray(weights), np.asarray(thresholds), list(plan)
        self.inputs = HeadInputs(score=True, attended=False)
        self._started, self._cand = 0, {}

    def reset(self, seeds: Sequence[int], slots: Sequence[int] | None = None) -> None:
        if not len(seeds):
            return
        slots = list(range(len(seeds))) if slots is None else list(slots)
        for s in slots:
            self._cand[int(s)] = self.plan[self._started]
            self._started += 1
        self.inputs.reset(slots)

    def should_ask(
        self,
        observations: Sequence[Mapping[str, Any]],
        infos: Sequence[Mapping[str, Any]],
        slots: Sequence[int],
        navigator: Any,
    ) -> list[bool]:
        if not observations:
            return []
        att, probs = attended_states(navigator, observations, slots)
        x = self.inputs(att, probs, observations, slots).numpy().astype(np.float64)  # (B, F)
        c = np.array([self._cand[int(s)] for s in slots])
        score = x[:, 0] + (x[:, 1:] * self.w[c]).sum(axis=1)
        return [bool(v) for v in score >= self.t[c]]


@torch.no_grad()
def play_population(
    navigator: Any,
    games: Any,
    game_ids: Sequence[int],
    seeds: Sequence[int],
    weights: np.ndarray,
    thresholds: np.ndarray,
    cfg: AskerSearchConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """(GP (C, G), questions (C, G)) of each of the C candidates on the same G (game, seed) episodes."""
    from agents.asking.labels import asking_runner

    n_c, n_g = len(weights), len(game_ids)
    episodes = [(int(g), int(s)) for _ in range(n_c) for g, s in zip(game_ids, seeds)]
    asker = PopulationAsker(weights, thresholds, [c for c in range(n_c) for _ in range(n_g)])
    batch = max(1, min(cfg.rollout_batch, len(episodes)))
    runner = asking_runner(
        navigator, asker, games, None, cfg.max_steps, cfg.max_turns, batch, guide_blind=cfg.guide_blind
    )
    records = runner.run(episodes)
    gp = np.array([float(r.metrics["gp"]) for r in records]).reshape(n_c, n_g)
    questions = np.array([float(r.metrics["questions"]) for r in records]).reshape(n_c, n_g)
    return gp, questions


def _game_sets(cfg: AskerSearchConfig, nav_info: Mapping[str, Any], data_dir: Path) -> tuple[Any, Any]:
    """(search games, validation games): the config's specs, else the navigator's CVDN house split."""
    from agents.asking.train import _split_args
    from agents.dagger.houses import cvdn_spec, house_split
    from scenarios.sets import load_game_set

    split = None
    if not cfg.games or not cfg.val_games:
        ndh, fractions = _split_args("", nav_info)
        split = house_split(data_dir, ndh, *fractions)
    train = load_game_set(cfg.games or cvdn_spec(split.train), str(data_dir))
    val_spec = cfg.val_games or (cvdn_spec(split.val) if split.val else "")
    return train, (load_game_set(val_spec, str(data_dir)) if val_spec else None)


def _initial_state(cfg: AskerSearchConfig) -> dict[str, Any]:
    n_w = len(SCORE_FEATURES) - 1
    mean = [0.0] * n_w + [float(cfg.init_threshold)]
    sd = [x * cfg.init_sd_scale for x in INIT_SD[:n_w]] + [float(cfg.init_sd_threshold)]
    return {"iteration": 0, "mean": mean, "sd": sd, "history": []}


def _iterate(state: dict[str, Any], cfg: AskerSearchConfig, navigator: Any, games: Any) -> dict[str, Any]:
    """One CEM iteration: draw candidates around the mean (the mean itself first), play them on the
    same games, refit the mean and spread to the elite by the objective."""
    it = int(state["iteration"])
    rng = np.random.default_rng([cfg.seed, it, 7411])
    mean, sd = np.array(state["mean"]), np.array(state["sd"])
    pop = mean + sd * rng.standard_normal((cfg.population, len(mean)))  # (C, F)
    pop[0] = mean
    n_g = min(cfg.games_per_iteration, len(games))
    game_ids = rng.choice(len(games), size=n_g, replace=False)
    seeds = rng.integers(1 << 30, size=n_g)
    t0 = time.time()
    gp, q = play_population(navigator, games, game_ids, seeds, pop[:, :-1], pop[:, -1], cfg)
    objective = gp.mean(axis=1) - cfg.question_cost * q.mean(axis=1)  # (C,)
    elite = pop[np.argsort(-objective)[: cfg.elite]]
    keep = cfg.smoothing
    new_mean = keep * mean + (1 - keep) * elite.mean(axis=0)
    new_sd = np.maximum(keep * sd + (1 - keep) * elite.std(axis=0), cfg.min_sd)
    row = {
        "iteration": it + 1,
        "seconds": round(time.time() - t0, 1),
        "mean_objective": round(float(objective[0]), 3),
        "mean_gp": round(float(gp[0].mean()), 3),
        "mean_questions": round(float(q[0].mean()), 3),
        "best_objective": round(float(objective.max()), 3),
    }
    return {
        "iteration": it + 1,
        "mean": new_mean.tolist(),
        "sd": new_sd.tolist(),
        "history": [*state["history"], row],
    }


def _save_head(state: Mapping[str, Any], cfg: AskerSearchConfig, out: Path, info: Mapping[str, Any]) -> None:
    """The searched mean as a ``Linear`` head: logit = scale x (entropy + w . f - T)."""
    w, t = np.array(state["mean"][:-1]), float(state["mean"][-1])
    head = AskerHead(len(SCORE_FEATURES), hidden=0)
    with torch.no_grad():
        head.net[0].weight.copy_(torch.tensor([[1.0, *w]]) * cfg.scale)
        head.net[0].bias.fill_(-cfg.scale * t)
    save_asker_run(head, out, info)


def search(cfg: AskerSearchConfig, data_dir: Path, out: Path, quiet: bool = False) -> dict[str, Any]:
    """Run (or resume) the search, save the head to ``out`` and compare it with its start on the
    validation games."""
    from agents.asking.train import load_navigator
    from agents.checkpoints import resolve_checkpoint
    from agents.visitron.policy import VisitronNavigatorPolicy

    if not cfg.navigator:
        raise ScenarioError(
            "gameplay train asker-search: name the navigator checkpoint (--navigator DIR or 'navigator:' in the config)"
        )
    if cfg.elite < 1 or cfg.population < cfg.elite:
        raise ScenarioError(f"population ({cfg.population}) must be >= elite ({cfg.elite}) >= 1")
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    nav_dir = resolve_checkpoint(cfg.navigator, "navigator").resolve()
    model, tokenizer, _, nav_info = load_navigator(nav_dir)
    fingerprint = navigator_fingerprint(model)
    navigator = VisitronNavigatorPolicy(model=model, tokenizer=tokenizer)
    games, val_games = _game_sets(cfg, nav_info, data_dir)
    out.mkdir(parents=True, exist_ok=True)
    state = _load_state(out / STATE_FILE, cfg, fingerprint)
    t0 = time.time()
    while state["iteration"] < cfg.iterations:
        state = _iterate(state, cfg, navigator, games)
        write_file(out / STATE_FILE, json.dumps(state | {"key": _key(cfg, fingerprint)}, indent=2) + "\n")
        if not quiet:
            print(f"asker-search {json.dumps(state['history'][-1])}", file=sys.stderr)
    searched_t = float(state["mean"][-1])
    calibration = {}
    if cfg.target_questions > 0:
        calibration = calibrate_threshold(state, cfg, navigator, games)
        state = {**state, "mean": [*state["mean"][:-1], calibration["threshold"]]}
        if not quiet:
            print(f"asker-search calibration {json.dumps(calibration)}", file=sys.stderr)
    validation = _validate(state, cfg, navigator, val_games) if val_games is not None else {}
    weights = dict(zip(SCORE_FEATURES, [1.0, *state["mean"][:-1]]))
    info = {
        "navigator": str(nav_dir),
        "navigator_fingerprint": fingerprint,
        "threshold": 0.5,
        "score_features": True,
        "attended_features": False,
        "objective": "search",
        "score_weights": weights,
        "score_threshold": state["mean"][-1],
        "searched_threshold": searched_t,
        "calibration": calibration,
        "scale": cfg.scale,
        "train_config": config_to_dict(cfg),
        "games": games.spec,
        "history": state["history"],
        "validation": validation,
    }
    _save_head(state, cfg, out, info)
    summary = {
        "asker": str(out),
        "navigator": str(nav_dir),
        "score_weights": weights,
        "score_threshold": round(float(state["mean"][-1]), 4),
        "searched_threshold": round(searched_t, 4),
        "calibration": calibration,
        "last": state["history"][-1] if state["history"] else None,
        "validation": validation,
        "seconds": round(time.time() - t0, 1),
    }
    write_file(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


#: offsets from the searched threshold T that the calibration plays (nats of the score; mostly below T,
#: since a question cost puts T where few questions are asked)
CALIBRATION_GRID = np.linspace(-4.0, 2.0, 13)


def threshold_for_rate(thresholds: Sequence[float], questions: Sequence[float], target: float) -> float:
    """The threshold at which ``target`` questions an episode are asked, by linear interpolation of
    the measured (threshold, questions) points (questions fall as the threshold rises); the nearest
    end of the grid when the target lies outside what was measured."""
    t, q = np.asarray(thresholds, dtype=float), np.asarray(questions, dtype=float)
    order = np.argsort(t)
    t, q = t[order], np.minimum.accumulate(q[order])  # monotone: a higher threshold never asks more
    if target >= q[0]:
        return float(t[0])
    if target <= q[-1]:
        return float(t[-1])
    j = int(np.nonzero(q <= target)[0][0])  # first point at or below the target
    t0, t1, q0, q1 = t[j - 1], t[j], q[j - 1], q[j]
    return float(t0 + (t1 - t0) * (q0 - target) / max(q0 - q1, 1e-12))


def calibrate_threshold(
    state: Mapping[str, Any], cfg: AskerSearchConfig, navigator: Any, games: Any
) -> dict[str, Any]:
    """The searched weights with T moved over :data:`CALIBRATION_GRID`, played on the same
    ``calibration_games`` search games; the threshold giving ``target_questions`` questions an episode."""
    rng = np.random.default_rng([cfg.seed, 5101])
    n_g = min(cfg.calibration_games, len(games))
    ids = rng.choice(len(games), size=n_g, replace=False)
    t = float(state["mean"][-1]) + CALIBRATION_GRID
    w = np.tile(np.array(state["mean"][:-1]), (len(t), 1))
    gp, q = play_population(navigator, games, ids, rng.integers(1 << 30, size=n_g), w, t, cfg)
    chosen = threshold_for_rate(t, q.mean(axis=1), cfg.target_questions)
    return {
        "target_questions": cfg.target_questions,
        "threshold": round(chosen, 4),
        "games": int(n_g),
        "grid": [
            {"threshold": round(float(a), 4), "questions": round(float(b), 3), "gp": round(float(c), 3)}
            for a, b, c in zip(t, q.mean(axis=1), gp.mean(axis=1))
        ],
    }


def _key(cfg: AskerSearchConfig, fingerprint: str) -> dict[str, Any]:
    """What a saved search state must match to be resumed (all but the iteration count and threads)."""
    d = config_to_dict(cfg)
    if not d.get("guide_blind"):  # so that searches saved before the field existed still resume
        d.pop("guide_blind", None)
    return {"navigator_fingerprint": fingerprint} | {
        k: v
        for k, v in d.items()
        if k not in ("iterations", "threads", "navigator", "target_questions", "calibration_games")
    }


def _load_state(path: Path, cfg: AskerSearchConfig, fingerprint: str) -> dict[str, Any]:
    if not path.is_file():
        return _initial_state(cfg)
    saved = json.loads(path.read_text())
    if saved.get("key") != _key(cfg, fingerprint):
        raise ScenarioError(
            f"{path}: a search with another config or navigator; use a new --out or delete the file"
        )
    return {k: saved[k] for k in ("iteration", "mean", "sd", "history")}


def _validate(state: Mapping[str, Any], cfg: AskerSearchConfig, navigator: Any, games: Any) -> dict[str, Any]:
    """The searched policy and its start, uncertainty:init_threshold, on every validation game."""
    n_w = len(SCORE_FEATURES) - 1
    w = np.stack([np.array(state["mean"][:-1]), np.zeros(n_w)])
    t = np.array([state["mean"][-1], cfg.init_threshold])
    rng = np.random.default_rng([cfg.seed, 991])
    ids = np.arange(len(games))
    gp, q = play_population(navigator, games, ids, rng.integers(1 << 30, size=len(ids)), w, t, cfg)
    obj = gp.mean(axis=1) - cfg.question_cost * q.mean(axis=1)
    return {
        "games": len(ids),
        "searched": {"gp": round(float(gp[0].mean()), 3), "questions": round(float(q[0].mean()), 3)},
        "start": {"gp": round(float(gp[1].mean()), 3), "questions": round(float(q[1].mean()), 3)},
        "objective_gain": round(float(obj[0] - obj[1]), 3),
    }


def main(args: argparse.Namespace) -> int:
    """The ``gameplay train asker-search`` command."""
    return run_trainer(
        args, AskerSearchConfig, "asker-search", search, navigator=getattr(args, "navigator", None)
    )
