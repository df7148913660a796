# VISITRON navigator trained inside game-play by DAgger on procedural houses alone (no data directory).
# At most 8 minutes on 2 CPU cores.
#   gameplay train dagger --config agents/configs/dagger-procedural.yaml --out runs/nav-gameplay-proc
action_space: viewpoint
init: random
hidden_size: 128
num_layers: 2
num_heads: 2
intermediate_size: 512
decoder_hidden: 256
max_text_tokens: 96
max_tag_tokens: 48
procedural_games: procedural:100:1
real_houses: false
val_games: procedural:12:91
rounds: 120
episodes_per_round: 32
batch_envs: 32
updates_per_round: 4
batch_size: 32
beta_rounds: 30
val_every: 20
threads: 1
bf16: auto
lr: 0.0007
time_limit_min: 8
