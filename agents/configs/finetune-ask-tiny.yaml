# Learning when to ask inside game-play, tiny (issues: joint fine-tuning, learning when to ask): PPO on the
# game-play navigator (runs/dg2-s0) with the template guide in general mode, where the navigator samples
# ask / navigate from an RL ask logit that reads its attended state h~, the dialog clock (steps since the
# last exchange, questions so far, steps taken) and the entropy and top probability of its moves; each
# question costs question_cost. The measured sweep (docs/finetune.md) varies question_cost on
# this config; at 2.0 it asked 4.8 questions per test episode for GP 27.3 against every:4's 26.8 with 6.1.
# About 8 minutes (6 of updates plus the evaluations).
#   gameplay train finetune --config agents/configs/finetune-ask-tiny.yaml --navigator runs/dg2-s0 \
#       --data ../shared/data --out runs/askt2-dg2-s0               # --set question_cost=C for the sweep
#   gameplay play --navigator visitron:runs/askt2-dg2-s0/last --asking rl:runs/askt2-dg2-s0/last --mode general ...
train_games: cvdn:1pXnuDYAj8r,29hnd4uzFmX,2n8kARJN3HM,5LpN3gDmAk7,5q7pvUzZiYa,82sE5b5pLXE,B6ByNegPMKs,D7G3Y4RVNrH,D7N2EKCX4Sj,E9uDoFAP3SH,HxpKQynjfin,JeFG25nYj2p,JmbYfDe2QKZ,PX4nDJXEHrG,Uxmj2M2itWa,V2XKFyX4ASd,VFuaQ6m2Qom,VLzqgDo317F,VVfe2KiqLaN,VzqfbhrpDEA,XcA2TqTSSAj,ZMojNkEp431,ac26ZMwG7aT,b8cTxDM8gDG,cV4RVeZvu5T,e9zR4mvMWw7,gTV8FGcVJC9,jh4fc5c5qoQ,kEZ7cmS4wCh,mJXqzFtmKg4,p5wJjkQkbXX,pRbA3pwrgk9,r1Q1Z4BcV1o,r47D5H71a5s,s8pcmisQ38h,sT4fr6TAbpF,ur6pFq6Qu1A,vyrNrziPKCB
eval_games: cvdn:Pm6F8kyY3z2,S9hNv5qa7GM,Vvot9Ly1tCj,qoiz87JEwZ2
guide: template
eval_seeds: 1
mode: general
ask_every: 4
max_steps: 40
question_cost: 2.0
progress_weight: 1.0
success_reward: 3.0
no_stop_penalty: 1.0
learn_asking: true
ask_timing: true
ask_uncertainty: true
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
heads_lr: 0.01
gamma: 0.95
value_coef: 0.5
entropy_coef: 0.01
imitation_weight: 0.5
imitation_final: 0.1
grad_clip: 1.0
eval_every: 10
seed: 0
threads: 1
time_limit_min: 6
