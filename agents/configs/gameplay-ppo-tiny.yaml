# Joint fine-tuning in game-play, tiny, PPO with the success-oriented reward (issue 17): the games,
# partners and schedule of gameplay-tiny.yaml, but PPO (clipped surrogate on GAE(lambda) advantages,
# 4 passes over 4 minibatches of each batch's decisions) and a penalty for ending without STOP, so that
# walking to the step limit no longer pays as well as stopping; the success reward is paid only on
# STOP within 3 m. Not yet measured: no figure of this recipe is in the README.
#   gameplay train gameplay --config agents/configs/gameplay-ppo-tiny.yaml \
#       --navigator runs/table/vp-r2r/best --guide seq2seq:runs/guide-tiny/best --out runs/gameplay-ppo-tiny
# Add --set train_guide=true (a seq2seq guide) and/or train_questioner=true (a seq2seq questioner) to
# fine-tune the partners too, by REINFORCE on the same reward.
train_games: procedural:40:11
eval_games: procedural:16:12
eval_seeds: 1
mode: regular
ask_every: 4
max_steps: 20
question_cost: 0.1
progress_weight: 1.0
success_reward: 3.0
no_stop_penalty: 1.0
learn_asking: false
algorithm: ppo
ppo_epochs: 4
ppo_minibatches: 4
ppo_clip: 0.2
gae_lambda: 0.95
train_guide: false
train_questioner: false
partner_lr: 0.00001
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
