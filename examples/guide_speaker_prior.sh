#!/usr/bin/env bash
# Speaker-prior reranking (docs/guide.md, 2026-12-22): the seq2seq guide samples candidates in both of
# its styles (pool=human+scripted) and says the one that maximises the follower's progress plus
# prior x its mean token log-probability in the human style (prior_norm=z: standardised over the
# answer's candidates). Chosen on the navigator's 4 validation houses, then scored once on the test
# houses with the 3 guide seeds. (This session ran the first validation block in two folders,
# val-prior and val-prior2, and stopped val-prior3/val-prior4 after their first 32 games; the games,
# seeds and guides are deterministic, so one folder gives the same figures.)
# Train the guides, the game-play navigator, its asking head and a questioner first (docs/guide.md).
#   bash examples/guide_speaker_prior.sh [DATA]
set -euo pipefail
DATA=${1:-../shared/data}
PY=${PY:-.venv/bin/python}
GP=${GP:-.venv/bin/gameplay}
export HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1
mix() { echo "seq2seq:runs/guide-s$1,rerank=$2,pool=human+scripted,prior=$3"; }
mixz() { echo "seq2seq:runs/guide-s$1,rerank=8,pool=human+scripted,prior=$2,prior_norm=z"; }
# all_learned NAME GUIDE...: the all-learned lineup (general mode: the game-play navigator, its asking
# head, the seq2seq questioner) with each guide, beside the all-scripted one, on the first 4 test houses
all_learned() {
  local name=$1 all="" g; shift
  for g in "$@"; do all="$all --guide $g"; done
  $PY -m agents.seq2seq.scorecard all-learned --navigator runs/dg-s0 --asking learned:runs/asker-s0 \
    --questioner seq2seq:runs/questioner-s0 $all --data "$DATA" --limit 4 --out "runs/eval/all-learned-$name.yaml"
  $GP tournament run "runs/eval/all-learned-$name.yaml" --out "runs/eval/all-learned-$name" --data "$DATA" --threads 1 --no-progress
  $PY -m agents.seq2seq.scorecard table "runs/eval/all-learned-$name"
}
# --- validation: the prior's weight and K (guide seed 0, the 66 games of the 4 validation houses)
VAL="--guide template=template --guide scr-rr4=seq2seq:runs/guide-s0,style=scripted,rerank=4 --guide hum-rr4=seq2seq:runs/guide-s0,rerank=4"
for w in 0 0.5 1 2 3 4; do VAL="$VAL --guide mix-p$(echo $w | tr -d .)=$(mix 0 4 $w)"; done
VAL="$VAL --guide mix8-p3=$(mix 0 8 3) --guide mix8-p4=$(mix 0 8 4)"
$PY -m agents.seq2seq.scorecard bleu $VAL --data "$DATA" --houses val --out runs/eval/val-prior-bleu.json
$PY -m agents.seq2seq.scorecard spec $VAL --navigator runs/dg-s0 --data "$DATA" --houses val --out runs/eval/val-prior.yaml
$GP tournament run runs/eval/val-prior.yaml --out runs/eval/val-prior --data "$DATA" --threads 1 --no-progress
$PY -m agents.seq2seq.scorecard table runs/eval/val-prior --bleu runs/eval/val-prior-bleu.json --json runs/eval/val-prior-table.json
# --- validation with all 3 guide seeds: the raw weight against standardised ones (prior_norm=z)
VAL3=""
for s in 0 1 2; do VAL3="$VAL3 --guide mix8-p3=$(mix $s 8 3) --guide mix8-z1=$(mixz $s 1) --guide mix8-z2=$(mixz $s 2)"; done
$PY -m agents.seq2seq.scorecard spec $VAL3 --navigator runs/dg-s0 --data "$DATA" --houses val --out runs/eval/val-prior3.yaml
$GP tournament run runs/eval/val-prior3.yaml --out runs/eval/val-prior3 --data "$DATA" --threads 1 --no-progress
$PY -m agents.seq2seq.scorecard bleu $VAL3 --data "$DATA" --houses val --out runs/eval/val-prior3-bleu.json
# --- test, once: mix8-p3 (chosen on seed 0 alone), 3 guide seeds, beside the template guide in the same run
TEST="--guide template=template"
BLEU="--guide template=template"
for s in 0 1 2; do
  TEST="$TEST --guide mix8-p3=$(mix $s 8 3)"
  BLEU="$BLEU --guide retrieval=retrieval:runs/guide-s$s --guide mix8-p3=$(mix $s 8 3)"
done
$PY -m agents.seq2seq.scorecard spec $TEST --navigator runs/dg-s0 --data "$DATA" --limit 4 --out runs/eval/test-prior.yaml
$GP tournament run runs/eval/test-prior.yaml --out runs/eval/test-prior --data "$DATA" --threads 1 --no-progress
$PY -m agents.seq2seq.scorecard bleu $BLEU --data "$DATA" --out runs/eval/test-prior-bleu.json
$PY -m agents.seq2seq.scorecard table runs/eval/test-prior --bleu runs/eval/test-prior-bleu.json --json runs/eval/test-prior-table.json
# the all-learned lineup with it (general mode; the shipped asking head and questioner)
all_learned prior "$(mix 0 8 3)" "$(mix 1 8 3)" "$(mix 2 8 3)"
# --- test, once: mix8-z1 (chosen on validation with all 3 seeds)
TEST="--guide template=template"; BLEU=""
for s in 0 1 2; do TEST="$TEST --guide mix8-z1=$(mixz $s 1)"; BLEU="$BLEU --guide mix8-z1=$(mixz $s 1)"; done
$PY -m agents.seq2seq.scorecard spec $TEST --navigator runs/dg-s0 --data "$DATA" --limit 4 --out runs/eval/test-prior-z.yaml
$GP tournament run runs/eval/test-prior-z.yaml --out runs/eval/test-prior-z --data "$DATA" --threads 1 --no-progress
$PY -m agents.seq2seq.scorecard bleu $BLEU --data "$DATA" --out runs/eval/test-prior-z-bleu.json
$PY -m agents.seq2seq.scorecard table runs/eval/test-prior-z --bleu runs/eval/test-prior-z-bleu.json --json runs/eval/test-prior-z-table.json
# the all-learned lineup with it (general mode; the asking head searched on runs/dg-s0 and the
# questioner, both retrained from their shipped configs: docs/guide.md, fifth session)
#   gameplay train questioner --config agents/configs/questioner-tiny.yaml --data "$DATA" --out runs/questioner-s0
#   gameplay train asker-search --config agents/configs/asker-search-tiny.yaml --navigator runs/dg-s0 --data "$DATA" --out runs/asker-s0
all_learned z "$(mixz 0 1)" "$(mixz 1 1)" "$(mixz 2 1)"
# --- joint fine-tuning with it (the shipped PPO recipe, 20-minute limit, 3 seeds; docs/finetune.md)
for s in 0 1 2; do
  $GP train finetune --config agents/configs/finetune-ppo-tiny.yaml --navigator runs/dg-s$s --data "$DATA" \
    --out runs/ppo-z-s$s --guide "$(mixz $s 1)" --set seed=$s --set time_limit_min=20
done
$GP tournament run examples/ppo_speaker_prior.yaml --out runs/eval/ppo-z --data "$DATA" --threads 1 --no-progress
$PY -m agents.localizer.compare runs/eval/ppo-z --lineups ft-s0,ft-s1,ft-s2 --against start-s0,start-s1,start-s2
