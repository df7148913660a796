# The learned localizer against the scripted ones on held-out real houses (issue #29;
# docs/localization.md): the CVDN games of the test part of agents.dagger.houses.house_split (15
# train-split houses of splits.json, 306 games) that no localizer run trained on or was chosen on.
# The learned lineups read the runs of agents/configs/localizer-tiny.yaml, seeds 0, 1 and 2:
#
#   for s in 0 1 2; do gameplay train localizer --config agents/configs/localizer-tiny.yaml \
#       --data ../shared/data --out runs/localizer-s$s --set seed=$s; done
#   gameplay tournament run scenarios/tournaments/localization-learned-cvdn.yaml --out runs/loc-learned-cvdn
#   gameplay tournament report runs/loc-learned-cvdn
#   python -m agents.localizer.compare runs/loc-learned-cvdn --lineups blind-learned-s0,blind-learned-s1,blind-learned-s2 --against blind-filter
#
# Regular game-play (a question every 4 moves), the follower navigator, the template questioner and
# guide; the sighted guide is the ceiling and a navigator that never asks the floor.
name: localization-learned-cvdn
description: learned vs scripted localizers of a blind guide, CVDN games of the held-out test houses of house_split
scenarios:
  - cvdn:17DRP5sb8fy,1LXtFkjw3qL,759xd9YjKW5,7y3sRwLe3Va,8WUmhLawc2A,EDJbREhghzL,GdvgFV5R1Z5,JF19kD82Mey,SN83YJsR3w2,ULsKaCPVFJR,aayBHfsNo7d,i5noydFURQK,rPc6DW4iMge,sKLMLpTHeUy,uNb9QFRL6hY
data: ../shared/data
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
