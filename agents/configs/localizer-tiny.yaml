# The learned localizer of a blind guide (issue #29; docs/localization.md), trained in game-play by
# DAgger over its own beliefs: procedural houses and the CVDN games of the training part of
# agents.dagger.houses.house_split (train houses of splits.json); its validation part chooses the
# checkpoint (lowest LE), its test part is never played. The Bayesian filter locates the answers at
# first (beta), the learner more and more. About 1.5 minutes on 2 CPU cores (time_limit_min caps it).
#   gameplay train localizer --config agents/configs/localizer-tiny.yaml --data ../shared/data --out runs/localizer
dim: 32
hidden: 16
gcn_layers: 2
procedural_games: procedural:200:1
real_houses: true
real_share: 0.7
ask_every: [3, 4, 5]
val_ask_every: [3, 4, 5]
rounds: 20
episodes_per_round: 64
batch_envs: 16
updates_per_round: 15
batch_size: 32
beta_start: 1.0
beta_end: 0.0
beta_rounds: 10
lr: 0.002
lr_final: 0.1
val_every: 2
threads: 1
time_limit_min: 9
