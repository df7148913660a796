# Table 1, rows 1 and 4, with `visual_positions: fixed` (issue #30; docs/pretraining.md): the game-play
# navigator with no pre-training and with all three objectives, both with the visual tokens at fixed
# position ids, 3 DAgger seeds each, on the CVDN games of the navigator's 15 held-out test houses.
# Row 4 fine-tunes with the encoder frozen for the first 10 rounds (`encoder_freeze_rounds=10`), the
# variant chosen on validation (seed 0) over `encoder_lr=0.1` and over no freezing.
#   gameplay train pretrain --config agents/configs/pretrain-tiny.yaml --data ../shared/data \
#       --out runs/t1f-pre-all --set visual_positions=fixed
#   for s in 0 1 2; do
#     gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data \
#         --out runs/t1f-fz-s$s --set seed=$s --set init=runs/t1f-pre-all --set visual_positions=fixed \
#         --set encoder_freeze_rounds=10
#     gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data \
#         --out runs/t1f-none-s$s --set seed=$s --set visual_positions=fixed
#   done
#   gameplay tournament run examples/table1_fixed.yaml --out runs/eval/table1-fixed --data ../shared/data --threads 1
#   python -m agents.localizer.compare runs/eval/table1-fixed --lineups all-s0,all-s1,all-s2 --against none-s0,none-s1,none-s2
name: table1-fixed
description: Table 1 rows 1 (no pre-training) and 4 (MLM + tags + direction, encoder frozen 10 rounds), visual_positions fixed, 3 seeds
scenarios:
  - cvdn:17DRP5sb8fy,1LXtFkjw3qL,759xd9YjKW5,7y3sRwLe3Va,8WUmhLawc2A,EDJbREhghzL,GdvgFV5R1Z5,JF19kD82Mey,SN83YJsR3w2,ULsKaCPVFJR,aayBHfsNo7d,i5noydFURQK,rPc6DW4iMge,sKLMLpTHeUy,uNb9QFRL6hY
data: ../shared/data
seeds: 1
mode: regular
ask_every: 4
lineups:
  - {name: follower, navigator: follower}
  - {name: none-s0, navigator: "visitron:runs/t1f-none-s0"}
  - {name: none-s1, navigator: "visitron:runs/t1f-none-s1"}
  - {name: none-s2, navigator: "visitron:runs/t1f-none-s2"}
  - {name: all-s0, navigator: "visitron:runs/t1f-fz-s0"}
  - {name: all-s1, navigator: "visitron:runs/t1f-fz-s1"}
  - {name: all-s2, navigator: "visitron:runs/t1f-fz-s2"}
  - {name: none-never-s0, navigator: "visitron:runs/t1f-none-s0", mode: general, asking: never}
  - {name: none-never-s1, navigator: "visitron:runs/t1f-none-s1", mode: general, asking: never}
  - {name: none-never-s2, navigator: "visitron:runs/t1f-none-s2", mode: general, asking: never}
  - {name: all-never-s0, navigator: "visitron:runs/t1f-fz-s0", mode: general, asking: never}
  - {name: all-never-s1, navigator: "visitron:runs/t1f-fz-s1", mode: general, asking: never}
  - {name: all-never-s2, navigator: "visitron:runs/t1f-fz-s2", mode: general, asking: never}
