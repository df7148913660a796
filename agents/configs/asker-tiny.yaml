# VISITRON question-asking head, tiny: a frozen navigator (name it here or with --navigator DIR), human
# labels from the NDH games of its training houses (the agent on the human trajectory, the dialog up to
# each step only) plus oracle-rule labels from general game-play on 30 procedural houses and the NDH
# training games. About 5 minutes on 2 CPU cores (mostly the rollouts; the head trains in seconds).
#   gameplay train asker --config agents/configs/asker-tiny.yaml --navigator runs/nav-tiny/best --data ../shared/data --out runs/asker-tiny
#   gameplay eval asker --checkpoint runs/asker-tiny --ndh runs/nav-tiny/splits/ndh_test.json --data ../shared/data
navigator: ""
human: true
human_weight: 1.0
oracle_procedural_houses: 30
oracle_procedural_seed: 2
oracle_ndh_train: true
oracle_drivers: oracle,random:0.25,every:4
oracle_weight: 1.0
max_steps: 40
pos_weight: 0.0
epochs: 60
batch_size: 256
lr: 0.001
threshold: 0.5
