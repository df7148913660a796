# The learned localizer against the scripted ones on held-out procedural houses (issue #29;
# docs/localization.md): procedural:40:5, 40 houses of another generator seed than the training
# houses (procedural:200:1) and the validation ones (procedural:12:91), 320 games.
# The learned lineups read the runs of agents/configs/localizer-tiny.yaml, seeds 0, 1 and 2:
#
#   for s in 0 1 2; do gameplay train localizer --config agents/configs/localizer-tiny.yaml \
#       --data ../shared/data --out runs/localizer-s$s --set seed=$s; done
#   gameplay tournament run scenarios/tournaments/localization-learned-procedural.yaml --out runs/loc-learned-proc
#   gameplay tournament report runs/loc-learned-proc
#   python -m agents.localizer.compare runs/loc-learned-proc --lineups blind-learned-s0,blind-learned-s1,blind-learned-s2 --against blind-filter
#
# Regular game-play (a question every 4 moves), the follower navigator, the template questioner and
# guide; the sighted guide is the ceiling and a navigator that never asks the floor.
name: localization-learned-procedural
description: learned vs scripted localizers of a blind guide, held-out procedural houses
scenarios:
  - procedural:40:5
seeds: 3
mode: regular
ask_every: 4
lineups:
  - {name: sighted, navigator: follower}
  - {name: blind-oracle, navigator: follower, guide_blind: true, localizer: oracle}
  - {name: blind-filter, navigator: follower, guide_blind: true, localizer: filter}
  - {name: blind-random, navigator: follower, guide_blind: true, localizer: random}
  - {name: blind-learned-s0, navigator: follower, guide_blind: true, localizer: "learned:runs/localizer-s0"}
  - {name: blind-learned-s1, navigator: follower, guide_blind: true, localizer: "learned:runs/localizer-s1"}
  - {name: blind-learned-s2, navigator: follower, guide_blind: true, localizer: "learned:runs/localizer-s2"}
  - {name: never, navigator: follower, mode: general, asking: never}
