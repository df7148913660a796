# The blind guide's localizers on procedural houses (issue #29; docs/localization.md):
#
#   gameplay tournament run scenarios/tournaments/localization-procedural.yaml --out runs/loc-proc
#   gameplay tournament report runs/loc-proc
#
# Regular game-play (a question every 4 moves), the follower navigator, the template questioner and
# guide. The sighted guide is the ceiling and a navigator that never asks the floor; between them the
# blind guide with each localizer (guide_blind: true; the template questioner then describes where
# the navigator is).
name: localization-procedural
description: blind-guide localizers (oracle, filter, random) against the sighted guide, procedural houses
scenarios:
  - procedural:40:1
seeds: 3
mode: regular
ask_every: 4
lineups:
  - {name: sighted, navigator: follower}
  - {name: blind-oracle, navigator: follower, guide_blind: true, localizer: oracle}
  - {name: blind-filter, navigator: follower, guide_blind: true, localizer: filter}
  - name: blind-filter-nofollow          # the filter without its "did as told" prior
    navigator: follower
    guide_blind: true
    localizer: filter
    options: {localizer: {follow: 0}}
  - {name: blind-random, navigator: follower, guide_blind: true, localizer: random}
  - {name: never, navigator: follower, mode: general, asking: never}
