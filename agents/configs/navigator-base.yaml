# VISITRON navigator at BERT-base sizes (H768 L12 A12, 3072) for real runs on a GPU-less cluster node or
# with a user's OSCAR/BERT checkpoint: set init to its local directory (the sizes then come from it).
# Use image features when available: features_tsv: /path/to/ResNet-152-imagenet.tsv (feature_dim 2048).
action_space: viewpoint
init: random
hidden_size: 768
num_layers: 12
num_heads: 12
intermediate_size: 3072
decoder_hidden: 512
max_text_tokens: 256
max_tag_tokens: 64
max_steps: 20
supervision: mixed
ndh_goal: goal  # STOP only at the goal, not at the end of each dialog segment (GP 0.9-2.3 -> 2.7-3.5 m)
r2r: r2r/R2R_train.json
r2r_weight: 0.3
cvdn_weight: 0.25
procedural_houses: 200
procedural_weight: 0.15
feedback: sample
student_after: 2000
iters: 20000
batch_size: 32
lr: 0.0001
encoder_lr: 0.00005
weight_decay: 0.05
val_every: 500
train_max_steps: 40
bf16: auto
