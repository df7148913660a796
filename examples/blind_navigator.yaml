# The game-play navigator with the blind guide (issue #29; docs/localization.md): the navigator
# trained with a share of blind-guide games (`gameplay train dagger --config
# agents/configs/dagger-tiny.yaml --set blind_share=0.3 --out runs/dg-blind-s0`) beside the shipped
# recipe (runs/dg-s0), sighted and blind (filter localizer), on the CVDN games of the first 4 of the
# navigator's held-out test houses (train-split houses that no trainer here uses), template partners,
# regular every:4, 3 seeds.
#
#   gameplay tournament run examples/blind_navigator.yaml --out runs/eval/blind-nav --data ../shared/data --threads 1
#   gameplay tournament report runs/eval/blind-nav
name: blind-navigator
description: game-play navigators with the sighted and the blind guide, 4 held-out train-split houses
scenarios:
  - cvdn:17DRP5sb8fy,1LXtFkjw3qL,759xd9YjKW5,7y3sRwLe3Va
data: ../shared/data
seeds: 3
mode: regular
ask_every: 4
lineups:
  - {name: follower-sighted, navigator: follower}
  - {name: follower-blind, navigator: follower, guide_blind: true, localizer: filter}
  - {name: dg-sighted, navigator: "visitron:runs/dg-s0"}
  - {name: dg-blind, navigator: "visitron:runs/dg-s0", guide_blind: true, localizer: filter}
  - {name: dg-mix-sighted, navigator: "visitron:runs/dg-blind-s0"}
  - {name: dg-mix-blind, navigator: "visitron:runs/dg-blind-s0", guide_blind: true, localizer: filter}
  - {name: dg-mix-never, navigator: "visitron:runs/dg-blind-s0", mode: general, asking: never}
  - {name: dg-mix-sighted-s2sq, navigator: "visitron:runs/dg-blind-s0", questioner: "seq2seq:runs/questioner-s0"}
  - {name: dg-mix-blind-s2sq, navigator: "visitron:runs/dg-blind-s0", questioner: "seq2seq:runs/questioner-s0", guide_blind: true, localizer: filter}
