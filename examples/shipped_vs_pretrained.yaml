# The shipped game-play recipe (dagger-tiny.yaml as it is: no pre-training, after_text positions) beside
# the pre-training recipe of Table 1 row 4 (all three objectives, visual_positions fixed, the encoder
# frozen for the first 10 DAgger rounds), 3 seeds each, on the CVDN games of the navigator's 15
# held-out test houses (issue #30; docs/pretraining.md, 1d). The runs:
#   gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data --out runs/dg-s$s --set seed=$s
#   runs/t1f-fz-s$s: examples/table1_fixed.yaml
#   gameplay tournament run examples/shipped_vs_pretrained.yaml --out runs/eval/shipped-vs-pre --data ../shared/data --threads 1
#   python -m agents.localizer.compare runs/eval/shipped-vs-pre --lineups pre-s0,pre-s1,pre-s2 --against shipped-s0,shipped-s1,shipped-s2
name: shipped-vs-pretrained
description: the shipped game-play recipe against Table 1 row 4 (pre-training, fixed positions, frozen start), 3 seeds each
scenarios:
  - cvdn:17DRP5sb8fy,1LXtFkjw3qL,759xd9YjKW5,7y3sRwLe3Va,8WUmhLawc2A,EDJbREhghzL,GdvgFV5R1Z5,JF19kD82Mey,SN83YJsR3w2,ULsKaCPVFJR,aayBHfsNo7d,i5noydFURQK,rPc6DW4iMge,sKLMLpTHeUy,uNb9QFRL6hY
data: ../shared/data
seeds: 1
mode: regular
ask_every: 4
lineups:
  - {name: follower, navigator: follower}
  - {name: shipped-s0, navigator: "visitron:runs/dg-s0"}
  - {name: shipped-s1, navigator: "visitron:runs/dg-s1"}
  - {name: shipped-s2, navigator: "visitron:runs/dg-s2"}
  - {name: pre-s0, navigator: "visitron:runs/t1f-fz-s0"}
  - {name: pre-s1, navigator: "visitron:runs/t1f-fz-s1"}
  - {name: pre-s2, navigator: "visitron:runs/t1f-fz-s2"}
