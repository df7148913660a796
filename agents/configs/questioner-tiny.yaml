# Seq2seq Questioner, tiny: scripted dialogs (30% of them with the blind guide, where the template
# questioner says where the navigator is), then NDH's human questions (those that describe where the
# navigator is also as blind-guide examples); about 25 minutes on one CPU core
# (1,100 steps). Its held-out houses are the game-play navigator's (test 0.33 / val 0.15, split_seed 0), so
# the all-learned lineup plays houses none of its agents trained on.
#   gameplay train questioner --config agents/configs/questioner-tiny.yaml --data ../shared/data --out runs/questioner-tiny
# `gameplay train questioner --show-config` lists every key with its doc and default.
role: questioner
d_model: 128
encoder_layers: 2
decoder_layers: 2
attention_heads: 4
ffn_dim: 512
dropout: 0.1
max_source_len: 256
max_target_len: 64
lookahead: 5
step_features: false
ndh: [ndh/val_seen.json]
test_fraction: 0.33
val_fraction: 0.15
split_seed: 0
scripted_games: procedural:40:1
scripted_episodes: 1500
scripted_real_episodes: 600
scripted_val_games: procedural:6:2
scripted_val_episodes: 48
scripted_blind_share: 0.3
human_blind: true
batch_size: 32
lr: 0.001
finetune_lr: 0.0003
warmup_steps: 0
lr_schedule: constant
pretrain_steps: 800
finetune_steps: 300
finetune_mix: 0.25
eval_every: 50
seed: 0
threads: 1
time_limit_min: 0
