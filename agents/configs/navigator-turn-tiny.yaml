# VISITRON navigator, tiny, turn-based (left, right, up, down, forward, stop): same data as
# navigator-tiny.yaml; episodes of up to 60 low-level actions.
#   gameplay train navigator --config agents/configs/navigator-turn-tiny.yaml --data ../shared/data --out runs/nav-turn-tiny
action_space: turn
init: random
hidden_size: 128
num_layers: 2
num_heads: 2
intermediate_size: 512
decoder_hidden: 256
max_text_tokens: 128
max_tag_tokens: 48
max_steps: 60
supervision: mixed
ndh_goal: goal  # STOP only at the goal, not at the end of each dialog segment (GP 0.9-2.3 -> 2.7-3.5 m)
r2r: r2r/R2R_train.json
r2r_weight: 0.3
cvdn_weight: 0.25
procedural_houses: 20
procedural_weight: 0.15
feedback: teacher
iters: 300
batch_size: 32
lr: 0.0005
val_every: 100
train_max_steps: 80
time_limit_min: 6
