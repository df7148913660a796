# Joint fine-tuning in game-play, tiny, PPO with the success-oriented reward (issue 17), on real houses:
# the game-play navigator (dagger-tiny.yaml, runs/dg2-s0) plays regular every-4 game-play on
# the CVDN games of its 38 training houses with the seq2seq guide trained on human NDH answers (the
# default guide, guide-tiny.yaml: runs/guide-tiny); PPO (clipped surrogate on GAE(lambda) advantages, 4
# passes over 4 minibatches of each batch's decisions), the success reward only on STOP within 3 m, a
# penalty for ending without STOP, decaying imitation of the shortest-path oracle; the best checkpoint by
# GP on the navigator's 4 validation houses. lr 1e-5: at 1e-4 PPO wrecked this navigator within 40
# updates (docs/finetune.md). 8 minutes of updates plus the evaluations, under 12 minutes.
#   gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data --out runs/dg2-s0
#   gameplay train guide --config agents/configs/guide-tiny.yaml --data ../shared/data --out runs/guide-tiny
#   gameplay train finetune --config agents/configs/finetune-ppo-tiny.yaml --navigator runs/dg2-s0 \
#       --data ../shared/data --out runs/ppo-s2s-dg2-s0          # --guide template for the other partner
# Add --set train_guide=true (a seq2seq guide) and/or train_questioner=true (a seq2seq questioner) to
# fine-tune the partners too, by REINFORCE on the same reward.
train_games: cvdn:1pXnuDYAj8r,29hnd4uzFmX,2n8kARJN3HM,5LpN3gDmAk7,5q7pvUzZiYa,82sE5b5pLXE,B6ByNegPMKs,D7G3Y4RVNrH,D7N2EKCX4Sj,E9uDoFAP3SH,HxpKQynjfin,JeFG25nYj2p,JmbYfDe2QKZ,PX4nDJXEHrG,Uxmj2M2itWa,V2XKFyX4ASd,VFuaQ6m2Qom,VLzqgDo317F,VVfe2KiqLaN,VzqfbhrpDEA,XcA2TqTSSAj,ZMojNkEp431,ac26ZMwG7aT,b8cTxDM8gDG,cV4RVeZvu5T,e9zR4mvMWw7,gTV8FGcVJC9,jh4fc5c5qoQ,kEZ7cmS4wCh,mJXqzFtmKg4,p5wJjkQkbXX,pRbA3pwrgk9,r1Q1Z4BcV1o,r47D5H71a5s,s8pcmisQ38h,sT4fr6TAbpF,ur6pFq6Qu1A,vyrNrziPKCB
eval_games: cvdn:Pm6F8kyY3z2,S9hNv5qa7GM,Vvot9Ly1tCj,qoiz87JEwZ2
eval_seeds: 1
mode: regular
ask_every: 4
max_steps: 40
question_cost: 0.1
progress_weight: 1.0
success_reward: 3.0
no_stop_penalty: 1.0
learn_asking: false
algorithm: ppo
ppo_epochs: 4
ppo_minibatches: 4
ppo_clip: 0.2
gae_lambda: 0.95
train_guide: false
train_questioner: false
partner_lr: 0.00001
iters: 400
batch_size: 16
lr: 0.00001
heads_lr: 0.001
gamma: 0.95
value_coef: 0.5
entropy_coef: 0.01
imitation_weight: 0.5
imitation_final: 0.1
grad_clip: 1.0
eval_every: 10
seed: 0
threads: 1
time_limit_min: 8
