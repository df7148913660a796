# The demo tournament (`make demo`): scripted agents on procedural houses, nothing to download.
#
#   gameplay tournament run scenarios/tournaments/demo.yaml --out runs/demo
#   gameplay tournament report runs/demo
#
# Every lineup plays the same (game, seed) episodes, so results are paired. Rules set here apply to
# every lineup unless a lineup sets its own (see follower-regular). Changing anything that affects
# results (a lineup, a rule, the scenarios, seeds) changes the spec hash: use a fresh --out directory.
#
# Trained agents join by name once their checkpoints exist (checkpoint directories written by
# `gameplay train navigator|guide|asker --out DIR`); the spec check loads them once, so a missing
# checkpoint fails before any game is played. For instance:
#
#   - name: visitron-uncertainty
#     navigator: visitron:runs/navigator-tiny
#     asking: uncertainty:1.0
#     trained_with: template            # the guide it was trained with (self-play vs cross-play)
#   - name: visitron-seq2seq-guide
#     navigator: visitron:runs/navigator-tiny
#     asking: uncertainty:1.0
#     guide: seq2seq:runs/guide-tiny/best
#     trained_with: template            # cross-play: a guide it was not trained with
#
# (`module:Class` works too, with keyword arguments under `options: {navigator: {...}}`.)
name: demo
description: scripted navigators, asking policies and guides on 30 procedural houses
scenarios:
  - procedural:30
seeds: 2
mode: general
lookahead: 5
ask_every: 4
max_turns: 20
max_steps: 40
question_cost: 0.0
action_space: viewpoint
lineups:
  - name: oracle
    navigator: oracle            # the shortest path: an upper bound, never asks
  - name: follower-every4
    navigator: follower          # follows the guide's directions, explores without them
    asking: every:4
  - name: follower-never
    navigator: follower
    asking: never
  - name: follower-regular
    navigator: follower
    mode: regular                # RMM-style: the game asks every ask_every steps
  - name: follower-oracle-ask
    navigator: follower
    asking: oracle               # asks when its next move would leave the shortest path
  - name: follower-every4-random-guide
    navigator: follower
    asking: every:4
    guide: random-answer         # answers that say nothing about the path
  - name: random
    navigator: random
