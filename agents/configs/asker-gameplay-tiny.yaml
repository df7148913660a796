# Question-asking head on the game-play navigator (gameplay train dagger), trained on counterfactual
# value-of-asking labels computed on the navigator's own game-play in the train-split houses (DAgger for
# the head): from a sampled state, play on with and without a question now (same seed, then never ask
# again); label 1 when the question gains > 0.5 m of GP. The head also reads the dialog clock (steps
# since the last exchange, questions so far, steps taken). Chosen on the validation houses over the
# teacher-rule labels and the mix (docs/asking.md). Teacher rules stay switchable here
# (oracle_weight > 0 with rule_*); the rule labels of the validation houses are always measured.
# About 5 minutes on one core.
# The shipped asking head is now asker-search-tiny.yaml (policy search, no labels), chosen over this one
# on the validation houses.
#   gameplay train asker --config agents/configs/asker-finetune-tiny.yaml --navigator runs/dg2-s0 --data ../shared/data --out runs/asker-dg2-s0
navigator: ""
human: true
human_weight: 0.0
oracle_procedural_houses: 20
oracle_procedural_seed: 2
oracle_ndh_train: false
oracle_cvdn_train: true
oracle_drivers: teacher,every:4,every:8,random:0.15
oracle_weight: 0.0
rule_wrong: true
rule_regress_k: 2
rule_revisit: true
rule_entropy: 0.0
counterfactual_states: 600
counterfactual_drivers: never,every:5,every:8
counterfactual_after: never
counterfactual_margin: 0.5
counterfactual_fork_max: 24
counterfactual_weight: 1.0
timing_features: true
max_steps: 40
pos_weight: 0.0
epochs: 60
batch_size: 256
lr: 0.001
threshold: 0.55
rollout_batch: 32
threads: 1
