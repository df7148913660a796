"""What the trainer of ``gameplay train finetune`` (:mod:`agents.finetune.train`) and its rollout
workers (:mod:`agents.finetune.collect`) both build from a
:class:`~agents.finetune.config.GameplayTrainConfig`: the shaped reward terms, the games, the partners
(the co-trained ones wrapped to learn) and the value/ask heads saved beside a fine-tuned navigator.
It imports neither of them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from agents.finetune.config import ROLES, GameplayTrainConfig
from agents.finetune.partners import LearnablePartner
from agents.finetune.rollout import GameplayHeads, RewardTerms
from scenarios.errors import ScenarioError

__all__ = ["HEADS_FILE", "reward_terms", "make_partners", "blind_partners", "load_heads", "read_heads"]

HEADS_FILE = "gameplay_heads.safetensors"


def _not_learnable(role: str, name: str) -> ScenarioError:
    return ScenarioError(
        f"train_{role}: the {role} {name!r} cannot learn; give a seq2seq one (--{role} seq2seq:DIR)"
    )


def reward_terms(cfg: GameplayTrainConfig) -> RewardTerms:
    """The shaped reward of the config (:mod:`agents.finetune.train`, **Reward**)."""
    return RewardTerms(cfg.progress_weight, cfg.success_reward, cfg.no_stop_penalty, cfg.question_cost)


def _make_games(spec: str, data_dir: Path | None, cfg: GameplayTrainConfig) -> tuple[Any, Any, Any]:
    """(GameSet, features, GameConfig) for a spec."""
    from gameplay.state import GameConfig
    from scenarios.features import SemanticFeatures
    from scenarios.sets import load_game_set

    games = load_game_set(spec, data_dir)
    rules = GameConfig(
        mode="general" if cfg.learn_asking else cfg.mode,
        ask_every=cfg.ask_every,
        max_steps=cfg.max_steps,
        max_degree=max(1, games.max_degree),
        guide_blind=bool(cfg.guide_blind),
        **reward_terms(cfg).rules(),
    )
    return games, SemanticFeatures(games.scenes), rules


def make_partners(guide: str, questioner: str) -> dict[str, Any]:
    """The guide and questioner, by name (``template``, ``seq2seq:DIR``, ``random-answer``...)."""
    from gameplay.policy import resolve

    return {"guide": resolve("guide", guide), "questioner": resolve("questioner", questioner)}


def blind_partners(cfg: GameplayTrainConfig, partners: dict[str, Any]) -> dict[str, Any]:
    """With ``guide_blind``, the guide behind the scripted filter localizer (in place); else as given."""
    if cfg.guide_blind:
        from agents.scripted.localizer import BlindGuide

        partners["guide"] = BlindGuide.behind_filter(partners["guide"])
    return partners


def _learners(
    cfg: GameplayTrainConfig, partners: dict[str, Any], names: dict[str, str], rng: torch.Generator
) -> dict[str, LearnablePartner]:
    """Wrap the partners that ``train_guide`` / ``train_questioner`` fine-tune (replacing them in
    ``partners``); a flag on a partner that is not a seq2seq model is a ScenarioError."""
    from agents.seq2seq.policy import Seq2SeqPolicy

    learners = {}
    for role in ROLES:
        if not getattr(cfg, f"train_{role}"):
            continue
        if not isinstance(partners[role], Seq2SeqPolicy):
            raise _not_learnable(role, names[role])
        learners[role] = partners[role] = LearnablePartner(partners[role], rng)
    return learners


def load_heads(path: str | Path, d: int, timing: bool = False, uncertainty: bool = False) -> GameplayHeads:
    """The value/ask heads saved beside a fine-tuned navigator (fresh ones when absent), with an ask
    logit on h~ plus the inputs asked for. A saved ask logit on other inputs is not taken: it starts
    fresh (the value head is still loaded)."""
    heads = GameplayHeads(d, timing, uncertainty)
    f = Path(path) / HEADS_FILE
    if f.is_file():
        saved, inputs = read_heads(f)
        if inputs != (timing, uncertainty):
            saved = {k: v for k, v in saved.items() if not k.startswith("ask.")}
            saved.update({f"ask.{k}": v for k, v in heads.ask.state_dict().items()})
        heads.load_state_dict(saved)
    return heads


def read_heads(path: str | Path) -> tuple[dict[str, torch.Tensor], tuple[bool, bool]]:
    """(the tensors, (timing, uncertainty): the extra inputs of its ask logit) of a heads file."""
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as f:
        meta = f.metadata() or {}
        state = {k: f.get_tensor(k) for k in f.keys()}
    return state, (meta.get("ask_timing") == "true", meta.get("ask_uncertainty") == "true")
