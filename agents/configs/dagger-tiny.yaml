# VISITRON navigator, tiny, trained inside game-play by DAgger (a random-init H128 L2 encoder, viewpoint
# selection): procedural houses and the CVDN games of the train-split houses (validation and test houses
# are those of gameplay train navigator's NDH split), partners and asking schedules mixed per game.
# At most 20 minutes on 2 CPU cores (time_limit_min caps it).
#   gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data --out runs/nav-gameplay
action_space: viewpoint
init: random
hidden_size: 128
num_layers: 2
num_heads: 2
intermediate_size: 512
decoder_hidden: 256
max_text_tokens: 96
max_tag_tokens: 48
procedural_games: procedural:200:1
real_houses: true
real_share: 0.5
guides: template=0.9; random-answer=0.1
questioners: template
schedules: every:1; every:2; every:3; every:4=2; every:5; every:6; every:7; every:8; random:0.15; random:0.3; never=1.5
rounds: 400
episodes_per_round: 32
batch_envs: 32
updates_per_round: 8
batch_size: 48
beta_start: 1.0
beta_rounds: 40
replay_pieces: 40000
lr: 0.0007
lr_final: 0.1
val_every: 20
threads: 1
bf16: auto
tuned_round_s: 12
time_limit_min: 19
