# Question-asking head on the game-play navigator (gameplay train dagger): labels computed on the
# navigator's own game-play in the train-split houses (DAgger for the head). Teacher rules (VNLA/HANNA:
# wrong move, farther from the goal than 2 steps ago, revisit) with the rules driving the dialog, plus
# counterfactual labels (play on with and without a question now, same seed; 1 when the question gains
# > 0.5 m of GP), plus the human labels of the NDH games of the navigator's training houses.
#   gameplay train asker --config agents/configs/asker-gameplay-tiny.yaml --navigator runs/dg-s0 --data ../shared/data --out runs/asker-dg-s0
navigator: ""
human: true
human_weight: 0.5
oracle_procedural_houses: 20
oracle_procedural_seed: 2
oracle_ndh_train: false
oracle_cvdn_train: true
oracle_drivers: teacher,every:4,every:8,random:0.15
oracle_weight: 1.0
rule_wrong: true
rule_regress_k: 2
rule_revisit: true
rule_entropy: 0.0
counterfactual_states: 400
counterfactual_drivers: never,every:5,every:8
counterfactual_after: never
counterfactual_margin: 0.5
counterfactual_fork_max: 24
counterfactual_weight: 1.0
max_steps: 40
pos_weight: 0.0
epochs: 60
batch_size: 256
lr: 0.001
threshold: 0.5
rollout_batch: 32
threads: 1
