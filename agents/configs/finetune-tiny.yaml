# Joint fine-tuning in game-play, tiny: A2C (+ decaying oracle imitation) of a VISITRON navigator
# trained with navigator-tiny.yaml, playing regular-mode games (a question every 4 moves) with a frozen
# guide and questioner on 40 procedural houses; held-out evaluation (GP) on 16 other houses.
# About 5 minutes on 2 CPU cores (threads: 1 is fastest on a loaded machine):
#   gameplay train finetune --config agents/configs/finetune-tiny.yaml \
#       --navigator runs/table/vp-r2r/best --guide template --out runs/gameplay-tiny
# Set learn_asking: true (general mode) to train the ask head jointly; sweep question_cost.
# The reward and algorithm fields below are at their defaults (the env's own reward, A2C), which is
# the configuration of docs/finetune.md; finetune-ppo-tiny.yaml is the PPO recipe.
train_games: procedural:40:11
eval_games: procedural:16:12
eval_seeds: 1
mode: regular
ask_every: 4
max_steps: 20
question_cost: 0.1
progress_weight: 1.0
success_reward: 3.0
no_stop_penalty: 0.0
learn_asking: false
algorithm: a2c
train_guide: false
train_questioner: false
iters: 80
batch_size: 16
lr: 0.0001
heads_lr: 0.001
gamma: 0.95
value_coef: 0.5
entropy_coef: 0.01
imitation_weight: 0.5
imitation_final: 0.1
grad_clip: 1.0
eval_every: 20
seed: 0
threads: 1
time_limit_min: 6
