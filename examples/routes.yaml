# Learning to stop with described routes (issue #30; docs/dagger.md): the game-play navigator of the
# earlier recipe against the same recipe with 10% of each round's games NDH instances and 10% R2R
# instructions of the training houses, each followed with its fixed dialog to within 3 m of the route's
# end and stopped there (ndh_share=0.1, r2r_share=0.1; chosen on validation over ndh_share=0.2 alone),
# 3 DAgger seeds each, on the CVDN games of the navigator's 15 held-out test houses (306 games),
# regular every:4, template partners, one episode a game. The NDH test split is scored beside it.
#   for s in 0 1 2; do
#     gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data --out runs/dg-s$s \
#         --set seed=$s --set ndh_share=0 --set r2r_share=0
#     gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data --out runs/dg-rt-s$s \
#         --set seed=$s --set ndh_share=0.1 --set r2r_share=0.1
#   done
#   gameplay tournament run examples/routes.yaml --out runs/eval/routes --data ../shared/data --threads 1
#   python -m agents.localizer.compare runs/eval/routes --lineups rt-s0,rt-s1,rt-s2 --against dg-s0,dg-s1,dg-s2
name: routes
description: the game-play navigator with and without described-route episodes, 3 seeds, 15 held-out train-split houses
scenarios:
  - cvdn:17DRP5sb8fy,1LXtFkjw3qL,759xd9YjKW5,7y3sRwLe3Va,8WUmhLawc2A,EDJbREhghzL,GdvgFV5R1Z5,JF19kD82Mey,SN83YJsR3w2,ULsKaCPVFJR,aayBHfsNo7d,i5noydFURQK,rPc6DW4iMge,sKLMLpTHeUy,uNb9QFRL6hY
data: ../shared/data
seeds: 1
mode: regular
ask_every: 4
lineups:
  - {name: follower, navigator: follower}
  - {name: dg-s0, navigator: "visitron:runs/dg-s0"}
  - {name: dg-s1, navigator: "visitron:runs/dg-s1"}
  - {name: dg-s2, navigator: "visitron:runs/dg-s2"}
  - {name: rt-s0, navigator: "visitron:runs/dg-rt-s0"}
  - {name: rt-s1, navigator: "visitron:runs/dg-rt-s1"}
  - {name: rt-s2, navigator: "visitron:runs/dg-rt-s2"}
