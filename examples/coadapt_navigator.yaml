# Co-adaptation (issue #27; docs/guide.md): the game-play navigator trained with the seq2seq guide
# (human style) in its partner mix, against the same recipe without it, with that guide and with the
# template guide, on the CVDN games of the navigator's 15 held-out test houses (306 games), regular
# every:4, template questioner. Both recipes play 30% of their training games with the blind guide
# (blind_share=0.3, the recipe of examples/blind_navigator_seeds.yaml), so the guide mix is the only
# difference. One seed: a diagnostic (the run's validation GP, 9.2 m against 20.3, stopped the other two):
#
#   gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data \
#       --out runs/dg-blind-s0 --set blind_share=0.3 --set seed=0
#   gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data \
#       --out runs/dg-coadapt-s0 --set blind_share=0.3 --set seed=0 \
#       --set "guides=template=0.6; random-answer=0.1; seq2seq:runs/guide-s0=0.3"
#   gameplay tournament run examples/coadapt_navigator.yaml --out runs/eval/coadapt --data ../shared/data --threads 1
#   gameplay tournament report runs/eval/coadapt
name: coadapt-navigator
description: the game-play navigator trained with and without the seq2seq guide in its mix, 15 held-out train-split houses
scenarios:
  - cvdn:17DRP5sb8fy,1LXtFkjw3qL,759xd9YjKW5,7y3sRwLe3Va,8WUmhLawc2A,EDJbREhghzL,GdvgFV5R1Z5,JF19kD82Mey,SN83YJsR3w2,ULsKaCPVFJR,aayBHfsNo7d,i5noydFURQK,rPc6DW4iMge,sKLMLpTHeUy,uNb9QFRL6hY
data: ../shared/data
seeds: 3
mode: regular
ask_every: 4
lineups:
  - {name: coadapt-s2s, navigator: "visitron:runs/dg-coadapt-s0", guide: "seq2seq:runs/guide-s0"}
  - {name: coadapt-template, navigator: "visitron:runs/dg-coadapt-s0"}
  - {name: coadapt-never, navigator: "visitron:runs/dg-coadapt-s0", mode: general, asking: never}
  - {name: base-s2s, navigator: "visitron:runs/dg-blind-s0", guide: "seq2seq:runs/guide-s0"}
  - {name: base-template, navigator: "visitron:runs/dg-blind-s0"}
  - {name: base-never, navigator: "visitron:runs/dg-blind-s0", mode: general, asking: never}
