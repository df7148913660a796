#!/usr/bin/env bash
# The guide scorecard of docs/guide.md: train 3 guide seeds, their listener-tuned versions, a game-play
# navigator, its asking head and a questioner first (commands in docs/guide.md), then run this from the
# repository root. Tournaments resume when rerun.
#   bash examples/guide_scorecard.sh [DATA]
set -euo pipefail
DATA=${1:-../shared/data}
PY=${PY:-.venv/bin/python}
GP=${GP:-.venv/bin/gameplay}
export HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1
variants() {  # the seq2seq variants of guide seed $1
  local G=runs/guide-s$1
  echo "--guide s2s=seq2seq:$G --guide s2s-scripted=seq2seq:$G,style=scripted"
  echo "--guide s2s-scripted-rerank4=seq2seq:$G,style=scripted,rerank=4"
}
listener() {  # the listener-tuned guide of seed $1, alone and reranked
  echo "--guide s2s-listener=seq2seq:runs/guide-l-s$1 --guide s2s-listener-rerank4=seq2seq:runs/guide-l-s$1,rerank=4"
}
BASE="--guide template=template --guide random=random-answer:runs/guide-s0/best/train_utterances.txt --guide retrieval=retrieval:runs/guide-s0"
# game-play on the first 4 test houses: seeds 0 and 1 in one folder, seed 2 in another, listener-tuned in a third
$PY -m agents.seq2seq.scorecard spec $BASE $(variants 0) $(variants 1) --navigator runs/dg-s0 --data "$DATA" \
  --limit 4 --out runs/eval/test01.yaml
$GP tournament run runs/eval/test01.yaml --out runs/eval/test01 --data "$DATA" --threads 1 --no-progress
$PY -m agents.seq2seq.scorecard spec $(variants 2) --navigator runs/dg-s0 --data "$DATA" --limit 4 --first-seed 2 \
  --out runs/eval/test2.yaml
$GP tournament run runs/eval/test2.yaml --out runs/eval/test2 --data "$DATA" --threads 1 --no-progress
$PY -m agents.seq2seq.scorecard spec $(listener 0) $(listener 1) $(listener 2) --navigator runs/dg-s0 --data "$DATA" \
  --limit 4 --out runs/eval/test-l.yaml
$GP tournament run runs/eval/test-l.yaml --out runs/eval/test-l --data "$DATA" --threads 1 --no-progress
# BLEU on all 15 test houses
GUIDES="--guide template=template --guide random=random-answer:runs/guide-s0/best/train_utterances.txt"
for s in 0 1 2; do
  GUIDES="$GUIDES --guide retrieval=retrieval:runs/guide-s$s $(variants $s) --guide s2s-rerank4=seq2seq:runs/guide-s$s,rerank=4 $(listener $s)"
done
$PY -m agents.seq2seq.scorecard bleu $GUIDES --data "$DATA" --out runs/eval/test-bleu.json
$PY -m agents.seq2seq.scorecard table runs/eval/test01 runs/eval/test2 runs/eval/test-l --bleu runs/eval/test-bleu.json \
  --json runs/eval/test-table.json --plot docs/guide_scorecard.png
# the all-learned lineup beside the all-scripted one (general mode; the shipped asking head and questioner)
ALL=""
for s in 0 1 2; do ALL="$ALL --guide seq2seq:runs/guide-s$s,style=scripted,rerank=4"; done
$PY -m agents.seq2seq.scorecard all-learned --navigator runs/dg-s0 --asking learned:runs/asker-s0 \
  --questioner seq2seq:runs/questioner-s0 $ALL --data "$DATA" --limit 4 --out runs/eval/all-learned.yaml
$GP tournament run runs/eval/all-learned.yaml --out runs/eval/all-learned --data "$DATA" --threads 1 --no-progress
$PY -m agents.seq2seq.scorecard table runs/eval/all-learned
