# Learning to stop (issue #30; docs/dagger.md): the game-play navigator of the shipped recipe against the
# same recipe with each STOP label counted 3 times in the imitation loss (stop_weight=3), one seed each
# (a diagnostic), on the CVDN games of the navigator's 15 held-out test houses (306 games), regular
# every:4, template partners; SR beside OSR says whether it stops where it should.
#
#   gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data --out runs/dg-ctrl-s0 --set seed=0
#   gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data --out runs/dg-stop3-s0 --set seed=0 --set stop_weight=3
#   gameplay tournament run examples/stop_weight.yaml --out runs/eval/stop-weight --data ../shared/data --threads 1
#   gameplay tournament report runs/eval/stop-weight
name: stop-weight
description: the game-play navigator with and without the STOP labels weighted, 15 held-out train-split houses
scenarios:
  - cvdn:17DRP5sb8fy,1LXtFkjw3qL,759xd9YjKW5,7y3sRwLe3Va,8WUmhLawc2A,EDJbREhghzL,GdvgFV5R1Z5,JF19kD82Mey,SN83YJsR3w2,ULsKaCPVFJR,aayBHfsNo7d,i5noydFURQK,rPc6DW4iMge,sKLMLpTHeUy,uNb9QFRL6hY
data: ../shared/data
seeds: 3
mode: regular
ask_every: 4
lineups:
  - {name: shipped-recipe, navigator: "visitron:runs/dg-ctrl-s0"}
  - {name: stop-weight-3, navigator: "visitron:runs/dg-stop3-s0"}
