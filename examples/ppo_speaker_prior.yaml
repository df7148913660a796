# Joint fine-tuning with the shipped seq2seq guide (issue #27; docs/finetune.md): the shipped PPO recipe
# (finetune-ppo-tiny.yaml, with a 20-minute limit: the reranking guide makes an update take 30-45 s)
# from each game-play navigator runs/dg-sK with the speaker-prior guide of seed K, then the start and
# the fine-tuned navigator beside each other with that guide, regular every:4, on the CVDN games of the
# first 4 of the navigator's 15 test houses (95 games; the commands: examples/guide_speaker_prior.sh).
#   gameplay train finetune --config agents/configs/finetune-ppo-tiny.yaml --navigator runs/dg-s$s --data ../shared/data \
#       --out runs/ppo-z-s$s --guide "seq2seq:runs/guide-s$s,rerank=8,pool=human+scripted,prior=1,prior_norm=z" \
#       --set seed=$s --set time_limit_min=20
#   gameplay tournament run examples/ppo_speaker_prior.yaml --out runs/eval/ppo-z --data ../shared/data --threads 1
#   python -m agents.localizer.compare runs/eval/ppo-z --lineups ft-s0,ft-s1,ft-s2 --against start-s0,start-s1,start-s2
name: ppo-z
description: PPO joint fine-tuning with the shipped speaker-prior guide, start vs fine-tuned, regular every:4, CVDN games of the first 4 test houses
scenarios:
- cvdn:17DRP5sb8fy,1LXtFkjw3qL,759xd9YjKW5,7y3sRwLe3Va
seeds: 1
mode: regular
ask_every: 4
lookahead: 5
max_steps: 40
action_space: viewpoint
lineups:
- {name: start-s0, navigator: "visitron:runs/dg-s0", guide: "seq2seq:runs/guide-s0,rerank=8,pool=human+scripted,prior=1,prior_norm=z"}
- {name: ft-s0, navigator: "visitron:runs/ppo-z-s0", guide: "seq2seq:runs/guide-s0,rerank=8,pool=human+scripted,prior=1,prior_norm=z"}
- {name: start-s1, navigator: "visitron:runs/dg-s1", guide: "seq2seq:runs/guide-s1,rerank=8,pool=human+scripted,prior=1,prior_norm=z"}
- {name: ft-s1, navigator: "visitron:runs/ppo-z-s1", guide: "seq2seq:runs/guide-s1,rerank=8,pool=human+scripted,prior=1,prior_norm=z"}
- {name: start-s2, navigator: "visitron:runs/dg-s2", guide: "seq2seq:runs/guide-s2,rerank=8,pool=human+scripted,prior=1,prior_norm=z"}
- {name: ft-s2, navigator: "visitron:runs/ppo-z-s2", guide: "seq2seq:runs/guide-s2,rerank=8,pool=human+scripted,prior=1,prior_norm=z"}
