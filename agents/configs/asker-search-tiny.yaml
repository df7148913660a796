# Asking head by policy search (agents/asking/search.py): CEM over a linear score
#   ask <=> entropy + w . f > T   (f: top and STOP probabilities, the dialog clock; w = 0 is uncertainty:T)
# for the largest mean GP - 2.5 m x questions in the navigator's own general game-play on the CVDN games of
# its training houses; 14 iterations of 12 candidates x 150 games. About 25 minutes on one core.
#   gameplay train asker-search --config agents/configs/asker-search-tiny.yaml --navigator runs/dg2-s0 --data ../shared/data --out runs/asker-search-s0
navigator: ""
games: ""
val_games: ""
question_cost: 2.5
# The saved head's default threshold asks this many questions an episode on the search games (chosen on
# the validation houses: the smallest rate within 5% of the best validation GP; docs/asking.md).
target_questions: 8
calibration_games: 150
iterations: 14
population: 12
elite: 4
games_per_iteration: 150
init_threshold: 1.5
init_sd_threshold: 0.4
init_sd_scale: 1.0
min_sd: 0.05
smoothing: 0.5
scale: 2.0
max_steps: 40
max_turns: 20
rollout_batch: 64
seed: 0
threads: 1
