# VISITRON navigator, tiny: a random-init H128 L2 encoder, viewpoint selection, NDH (training houses of
# val_seen) + R2R multi-task + CVDN target-only games + scripted dialogs on 20 procedural houses.
# About 5 minutes on 2 free CPU cores (time_limit_min caps it).
#   gameplay train navigator --config agents/configs/navigator-tiny.yaml --data ../shared/data --out runs/nav-tiny
action_space: viewpoint
init: random
hidden_size: 128
num_layers: 2
num_heads: 2
intermediate_size: 512
decoder_hidden: 256
max_text_tokens: 128
max_tag_tokens: 48
max_steps: 20
supervision: mixed
ndh_goal: goal  # STOP only at the goal, not at the end of each dialog segment (GP 0.9-2.3 -> 2.7-3.5 m)
r2r: r2r/R2R_train.json
r2r_weight: 0.3
cvdn_weight: 0.25
procedural_houses: 20
procedural_weight: 0.15
feedback: teacher
iters: 500
batch_size: 32
lr: 0.0005
val_every: 100
train_max_steps: 40
time_limit_min: 6
