# The game-play navigator with the blind guide, 3 seeds (issue #29; docs/localization.md): the
# navigator trained with a share of blind-guide games and the seq2seq questioner trained to describe
# where it is, one run of each per seed k, with each localizer, on the CVDN games of the navigator's 15
# held-out test houses (train-split houses that no trainer here uses; 306 games), regular every:4.
# The sighted guide is the ceiling and never asking the floor; the template-questioner rows are the
# same navigators with the template partners.
#
#   for s in 0 1 2; do
#     gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data \
#         --out runs/dg-blind-s$s --set blind_share=0.3 --set seed=$s
#     gameplay train questioner --config agents/configs/questioner-tiny.yaml --data ../shared/data \
#         --out runs/questioner-blind-s$s --set seed=$s
#     gameplay train localizer --config agents/configs/localizer-tiny.yaml --data ../shared/data \
#         --out runs/localizer-s$s --set seed=$s
#   done
#   gameplay tournament run examples/blind_navigator_seeds.yaml --out runs/eval/blind-nav-seeds --data ../shared/data --threads 1
#   gameplay tournament report runs/eval/blind-nav-seeds
#   python -m agents.localizer.compare runs/eval/blind-nav-seeds --lineups s2sq-filter-s0,s2sq-filter-s1,s2sq-filter-s2 \
#       --against s2sq-sighted-s0,s2sq-sighted-s1,s2sq-sighted-s2
name: blind-navigator-seeds
description: game-play navigators (3 seeds) with the blind guide and each localizer, the seq2seq and template questioners, 15 held-out train-split houses
scenarios:
  - cvdn:17DRP5sb8fy,1LXtFkjw3qL,759xd9YjKW5,7y3sRwLe3Va,8WUmhLawc2A,EDJbREhghzL,GdvgFV5R1Z5,JF19kD82Mey,SN83YJsR3w2,ULsKaCPVFJR,aayBHfsNo7d,i5noydFURQK,rPc6DW4iMge,sKLMLpTHeUy,uNb9QFRL6hY
data: ../shared/data
seeds: 3
mode: regular
ask_every: 4
lineups:
  - {name: tq-sighted-s0, navigator: "visitron:runs/dg-blind-s0"}
  - {name: tq-filter-s0, navigator: "visitron:runs/dg-blind-s0", guide_blind: true, localizer: filter}
  - {name: s2sq-sighted-s0, navigator: "visitron:runs/dg-blind-s0", questioner: "seq2seq:runs/questioner-blind-s0"}
  - {name: s2sq-oracle-s0, navigator: "visitron:runs/dg-blind-s0", questioner: "seq2seq:runs/questioner-blind-s0", guide_blind: true, localizer: oracle}
  - {name: s2sq-filter-s0, navigator: "visitron:runs/dg-blind-s0", questioner: "seq2seq:runs/questioner-blind-s0", guide_blind: true, localizer: filter}
  - {name: s2sq-learned-s0, navigator: "visitron:runs/dg-blind-s0", questioner: "seq2seq:runs/questioner-blind-s0", guide_blind: true, localizer: "learned:runs/localizer-s0"}
  - {name: s2sq-random-s0, navigator: "visitron:runs/dg-blind-s0", questioner: "seq2seq:runs/questioner-blind-s0", guide_blind: true, localizer: random}
  - {name: never-s0, navigator: "visitron:runs/dg-blind-s0", mode: general, asking: never}
  - {name: tq-sighted-s1, navigator: "visitron:runs/dg-blind-s1"}
  - {name: tq-filter-s1, navigator: "visitron:runs/dg-blind-s1", guide_blind: true, localizer: filter}
  - {name: s2sq-sighted-s1, navigator: "visitron:runs/dg-blind-s1", questioner: "seq2seq:runs/questioner-blind-s1"}
  - {name: s2sq-oracle-s1, navigator: "visitron:runs/dg-blind-s1", questioner: "seq2seq:runs/questioner-blind-s1", guide_blind: true, localizer: oracle}
  - {name: s2sq-filter-s1, navigator: "visitron:runs/dg-blind-s1", questioner: "seq2seq:runs/questioner-blind-s1", guide_blind: true, localizer: filter}
  - {name: s2sq-learned-s1, navigator: "visitron:runs/dg-blind-s1", questioner: "seq2seq:runs/questioner-blind-s1", guide_blind: true, localizer: "learned:runs/localizer-s1"}
  - {name: s2sq-random-s1, navigator: "visitron:runs/dg-blind-s1", questioner: "seq2seq:runs/questioner-blind-s1", guide_blind: true, localizer: random}
  - {name: never-s1, navigator: "visitron:runs/dg-blind-s1", mode: general, asking: never}
  - {name: tq-sighted-s2, navigator: "visitron:runs/dg-blind-s2"}
  - {name: tq-filter-s2, navigator: "visitron:runs/dg-blind-s2", guide_blind: true, localizer: filter}
  - {name: s2sq-sighted-s2, navigator: "visitron:runs/dg-blind-s2", questioner: "seq2seq:runs/questioner-blind-s2"}
  - {name: s2sq-oracle-s2, navigator: "visitron:runs/dg-blind-s2", questioner: "seq2seq:runs/questioner-blind-s2", guide_blind: true, localizer: oracle}
  - {name: s2sq-filter-s2, navigator: "visitron:runs/dg-blind-s2", questioner: "seq2seq:runs/questioner-blind-s2", guide_blind: true, localizer: filter}
  - {name: s2sq-learned-s2, navigator: "visitron:runs/dg-blind-s2", questioner: "seq2seq:runs/questioner-blind-s2", guide_blind: true, localizer: "learned:runs/localizer-s2"}
  - {name: s2sq-random-s2, navigator: "visitron:runs/dg-blind-s2", questioner: "seq2seq:runs/questioner-blind-s2", guide_blind: true, localizer: random}
  - {name: never-s2, navigator: "visitron:runs/dg-blind-s2", mode: general, asking: never}
