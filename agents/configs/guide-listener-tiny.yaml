# About 10 minutes on one core. The seq2seq guide fine-tuned from the listener's feedback (REINFORCE on its sampled answers, rewarded by
# how far the scripted follower gets along the look-ahead, with a KL penalty to the supervised guide).
#   gameplay train guide-listener --config agents/configs/guide-listener-tiny.yaml --guide runs/guide-tiny \
#       --out runs/guide-listener-tiny
listener: follower
style: human
samples: 4
batch_size: 8
steps: 80
lr: 0.0001
kl_coef: 0.05
eval_every: 20
val_inputs: 128
seed: 0
threads: 1
