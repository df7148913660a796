"""The configuration of ``gameplay train finetune`` (:class:`GameplayTrainConfig`) and its fixed
choices, apart from the trainer (:mod:`agents.finetune.train`), the collectors
(:mod:`agents.finetune.collect`) and the losses (:mod:`agents.finetune.losses`), which all read it: it
imports none of them. The trainer's module docstring says what the settings do.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["GameplayTrainConfig", "DEFAULT_GUIDE", "ALGORITHMS", "ROLLOUT_BACKENDS", "ROLES"]

#: the default partner: the seq2seq guide of ``gameplay train guide --config agents/configs/guide-tiny.yaml
#: --out runs/guide-tiny`` (trained on the human NDH answers of the training houses)
DEFAULT_GUIDE = "seq2seq:runs/guide-tiny"
_TRAIN_GUIDE = (
    "gameplay train guide --config agents/configs/guide-tiny.yaml --data DATA --out runs/guide-tiny"
)
ALGORITHMS = ("a2c", "ppo")
ROLLOUT_BACKENDS = ("local", "ray")
ROLES = ("guide", "questioner")


@dataclass
class GameplayTrainConfig:
    """Joint fine-tuning of the navigator in game-play (``gameplay train finetune``)."""

    train_games: str = "procedural:40:11"
    "game-set spec of the training games"
    eval_games: str = "procedural:16:12"
    "game-set spec of the held-out games (other houses) for the periodic evaluation"
    eval_seeds: int = 1
    "episodes per held-out game in the periodic evaluation (seed indices 0..eval_seeds-1)"
    mode: str = "regular"
    "game mode while training: 'regular' (asks every ask_every moves) or 'general' (needs learn_asking)"
    ask_every: int = 4
    "regular mode: moves between questions"
    max_steps: int = 20
    "navigation actions per episode"
    question_cost: float = 0.1
    "reward cost per question (the env's GameConfig.question_cost)"
    progress_weight: float = 1.0
    "reward per metre of reduction of the distance to the goal region at each move"
    success_reward: float = 3.0
    "reward on STOP with navigation error under 3 m (the SR test; the env's success_bonus)"
    no_stop_penalty: float = 0.0
    "reward cost when an episode ends without STOP (truncated at max_steps or max_turns)"
    learn_asking: bool = False
    "train a binary ask head jointly (general mode; asking is an action that costs question_cost)"
    ask_timing: bool = False
    "the ask logit also reads the dialog clock (steps since the last exchange, questions so far, steps \
taken), as a learned head with timing_features does: it can learn when an answer is used up"
    ask_uncertainty: bool = False
    "the ask logit also reads the entropy and top probability of the navigator's move distribution \
(what uncertainty:T thresholds), as a learned head with uncertainty_features does"
    ask_entropy_coef: float = -1.0
    "entropy bonus of the ask/navigate decisions (PPO; < 0 = entropy_coef): a larger one keeps the ask \
logit exploring when the question cost is close to what a question is worth"
    algorithm: str = "a2c"
    "'a2c' (one step per batch, backprop through the episode) or 'ppo' (clipped surrogate on GAE)"
    ppo_epochs: int = 4
    "ppo: passes over each batch of decisions"
    ppo_minibatches: int = 4
    "ppo: shuffled minibatches per pass (one optimizer step each)"
    ppo_clip: float = 0.2
    "ppo: clip range epsilon of the probability ratio"
    gae_lambda: float = 0.95
    "ppo: lambda of the GAE advantages (1 = discounted returns minus the value)"
    guide_blind: bool = False
    "play every training and evaluation game with the blind guide (guide_blind: the guide behind the scripted filter localizer, the template questioner describing; docs/localization.md); not with train_guide"
    train_guide: bool = False
    "fine-tune the seq2seq guide too (REINFORCE on its sampled utterances, the same reward)"
    train_questioner: bool = False
    "fine-tune the seq2seq questioner too (REINFORCE on its sampled utterances, the same reward)"
    partner_lr: float = 1e-5
    "AdamW learning rate of the co-trained guide / questioner"
    iters: int = 60
    "updates; each plays batch_size episodes"
    batch_size: int = 16
    "episodes per update (played in lockstep)"
    lr: float = 1e-4
    "AdamW learning rate of the decoder"
    heads_lr: float = 1e-3
    "AdamW learning rate of the value and ask heads (fresh, so faster than the decoder)"
    gamma: float = 0.95
    "discount of the returns"
    value_coef: float = 0.5
    "weight of the value-baseline loss"
    entropy_coef: float = 0.01
    "weight of the entropy bonus"
    imitation_weight: float = 0.5
    "initial weight of the cross-entropy to the oracle's action (DAgger-style); 0 = pure A2C"
    imitation_final: float = 0.1
    "imitation weight at the last update (linear decay)"
    grad_clip: float = 1.0
    "gradient-norm clip"
    eval_every: int = 20
    "updates between held-out evaluations (and best/ checkpoints)"
    seed: int = 0
    "seed of the episode draws and the action sampling"
    rollout_workers: int = 0
    "chunks each batch is played in (0 = the batch in lockstep in this process); see rollout_backend"
    rollout_backend: str = "local"
    "'local' (the chunks one after another here) or 'ray' (one Ray actor per chunk; needs ppo)"
    ray_address: str = ""
    "ray: the address of a running cluster ('' = a local instance with rollout_workers CPUs)"
    threads: int = 2
    "torch CPU threads"
    time_limit_min: float = 0.0
    "stop after this many minutes (0 = no limit); the final evaluation still runs"
    guide: str = DEFAULT_GUIDE
    "the pretrained guide when --guide is not given: the seq2seq guide trained on human NDH answers \
(agents/configs/guide-tiny.yaml); template is the other"
    questioner: str = "template"
    "the questioner when --questioner is not given"
