# VISITRON navigation pre-training, tiny: the encoder of navigator-tiny.yaml (random-init H128 L2)
# pre-trained on tuples from NDH games (training houses of val_seen), R2R paths and scripted games on
# 20 procedural houses, with the three objectives. About 5 minutes on 2 CPU cores.
#   gameplay train pretrain --config agents/configs/pretrain-tiny.yaml --data ../shared/data --out runs/pretrain-tiny
#   gameplay train navigator --config agents/configs/navigator-tiny.yaml --set init=runs/pretrain-tiny/encoder --out runs/nav-pre
# Switch objectives off with --set mlm=false / tags=false / direction=false (Table 1 ablation).
init: random
hidden_size: 128
num_layers: 2
num_heads: 2
intermediate_size: 512
max_text_tokens: 128
max_tag_tokens: 48
mlm: true
tags: true
direction: true
mask_prob: 0.15
r2r: r2r/R2R_train.json
r2r_max_paths: 1500
procedural_houses: 20
iters: 400
batch_size: 32
lr: 0.0005
eval_every: 100
time_limit_min: 5
