# Seq2seq Guide, tiny: pre-trained on R2R's human route descriptions and scripted dialogs, then
# fine-tuned on NDH's human answers. About 25 minutes on one CPU core (1,100 steps).
#   gameplay train guide --config agents/configs/guide-tiny.yaml --data ../shared/data --out runs/guide-tiny
# `gameplay train guide --show-config` lists every key with its doc and default.
# The held-out houses (test_fraction 0.33, val_fraction 0.15, split_seed 0) are the game-play
# navigator's (agents/dagger/houses.py), so the guide scorecard's test houses are unseen by both.
role: guide
d_model: 128
encoder_layers: 2
decoder_layers: 2
attention_heads: 4
ffn_dim: 512
dropout: 0.1
max_source_len: 256
max_target_len: 48
lookahead: 5
step_features: true
ndh: [ndh/val_seen.json]
r2r: [r2r/R2R_train.json]
test_fraction: 0.33
val_fraction: 0.15
split_seed: 0
scripted_games: procedural:40:1
scripted_episodes: 1500
scripted_real_episodes: 600
scripted_val_games: procedural:6:2
scripted_val_episodes: 48
batch_size: 32
lr: 0.001
finetune_lr: 0.0003
warmup_steps: 0
lr_schedule: constant
pretrain_steps: 800
finetune_steps: 300
finetune_mix: 0.25
eval_every: 100
seed: 0
threads: 1
time_limit_min: 0
