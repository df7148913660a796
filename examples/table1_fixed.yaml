# Table 1 with `visual_positions: fixed` (issue #30; docs/pretraining.md): the game-play navigator with no
# pre-training (row 1), MLM (row 2), MLM + tags (row 3) and all three objectives (row 4), every row with
# the visual tokens at fixed position ids, 3 DAgger seeds each, on the CVDN games of the navigator's 15
# held-out test houses. Rows 2-4 fine-tune with the encoder frozen for the first 10 rounds
# (`encoder_freeze_rounds=10`), the variant chosen on validation (seed 0, row 4) over `encoder_lr=0.1` and
# over no freezing.
#   gameplay train pretrain --config agents/configs/pretrain-tiny.yaml --data ../shared/data \
#       --out runs/t1f-pre-all --set visual_positions=fixed
#   gameplay train pretrain ... --out runs/t1f-pre-mlm --set visual_positions=fixed --set tags=false --set direction=false
#   gameplay train pretrain ... --out runs/t1f-pre-mlmtags --set visual_positions=fixed --set direction=false
#   for s in 0 1 2; do
#     gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data \
#         --out runs/t1f-fz-s$s --set seed=$s --set init=runs/t1f-pre-all --set visual_positions=fixed \
#         --set encoder_freeze_rounds=10
#     # likewise runs/t1f-mlm-s$s (init=runs/t1f-pre-mlm) and runs/t1f-mlmtags-s$s (init=runs/t1f-pre-mlmtags)
#     gameplay train dagger --config agents/configs/dagger-tiny.yaml --data ../shared/data \
#         --out runs/t1f-none-s$s --set seed=$s --set visual_positions=fixed
#   done
#   gameplay tournament run examples/table1_fixed.yaml --out runs/eval/table1-fixed4 --data ../shared/data --threads 1
#   python -m agents.localizer.compare runs/eval/table1-fixed4 --lineups all-s0,all-s1,all-s2 --against none-s0,none-s1,none-s2
#   (rows 2 and 3: --lineups mlm-s0,mlm-s1,mlm-s2 and tags-s0,tags-s1,tags-s2)
name: table1-fixed
description: Table 1 rows 1-4 (none; MLM; MLM + tags; MLM + tags + direction; rows 2-4 with the encoder frozen 10 rounds), visual_positions fixed, 3 seeds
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
  - {name: mlm-s0, navigator: "visitron:runs/t1f-mlm-s0"}
  - {name: mlm-s1, navigator: "visitron:runs/t1f-mlm-s1"}
  - {name: mlm-s2, navigator: "visitron:runs/t1f-mlm-s2"}
  - {name: tags-s0, navigator: "visitron:runs/t1f-mlmtags-s0"}
  - {name: tags-s1, navigator: "visitron:runs/t1f-mlmtags-s1"}
  - {name: tags-s2, navigator: "visitron:runs/t1f-mlmtags-s2"}
  - {name: none-never-s0, navigator: "visitron:runs/t1f-none-s0", mode: general, asking: never}
  - {name: none-never-s1, navigator: "visitron:runs/t1f-none-s1", mode: general, asking: never}
  - {name: none-never-s2, navigator: "visitron:runs/t1f-none-s2", mode: general, asking: never}
  - {name: all-never-s0, navigator: "visitron:runs/t1f-fz-s0", mode: general, asking: never}
  - {name: all-never-s1, navigator: "visitron:runs/t1f-fz-s1", mode: general, asking: never}
  - {name: all-never-s2, navigator: "visitron:runs/t1f-fz-s2", mode: general, asking: never}
  - {name: mlm-never-s0, navigator: "visitron:runs/t1f-mlm-s0", mode: general, asking: never}
  - {name: mlm-never-s1, navigator: "visitron:runs/t1f-mlm-s1", mode: general, asking: never}
  - {name: mlm-never-s2, navigator: "visitron:runs/t1f-mlm-s2", mode: general, asking: never}
  - {name: tags-never-s0, navigator: "visitron:runs/t1f-mlmtags-s0", mode: general, asking: never}
  - {name: tags-never-s1, navigator: "visitron:runs/t1f-mlmtags-s1", mode: general, asking: never}
  - {name: tags-never-s2, navigator: "visitron:runs/t1f-mlmtags-s2", mode: general, asking: never}
