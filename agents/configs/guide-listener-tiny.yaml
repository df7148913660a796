# The seq2seq guide fine-tuned from the listener's feedback (REINFORCE on its sampled answers, rewarded by
# how far the scripted follower gets along the look-ahead, with a KL penalty to the supervised guide).
#   gameplay train guide-listener --config agents/configs/guide-listener-tiny.yaml --guide runs/guide-tiny \
#       --out runs/guide-listener-tiny
listener: follower
style: human
samples: 4
batch_size: 16
steps: 200
lr: 0.00005
kl_coef: 0.05
eval_every: 25
val_inputs: 256
seed: 0
threads: 1
