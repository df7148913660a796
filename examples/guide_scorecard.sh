#!/usr/bin/env bash
# The guide scorecard of docs/guide.md: train 3 guide seeds and a game-play navigator
# first (commands there), then run this from the repository root. Tournaments resume when rerun.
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
BASE="--guide template=template --guide random=random-answer:runs/guide-s0/best/train_utterances.txt --guide retrieval=retrieval:runs/guide-s0"
# game-play on the first 4 test houses: seeds 0 and 1 in one folder, seed 2 in another
$PY -m agents.seq2seq.scorecard spec $BASE $(variants 0) $(variants 1) --navigator runs/dg-s0 --data "$DATA" \
  --limit 4 --out runs/eval/test01.yaml
$GP tournament run runs/eval/test01.yaml --out runs/eval/test01 --data "$DATA" --threads 1 --no-progress
$PY -m agents.seq2seq.scorecard spec $(variants 2) --navigator runs/dg-s0 --data "$DATA" --limit 4 --first-seed 2 \
  --out runs/eval/test2.yaml
$GP tournament run runs/eval/test2.yaml --out runs/eval/test2 --data "$DATA" --threads 1 --no-progress
# BLEU on all 15 test houses
GUIDES="--guide template=template --guide random=random-answer:runs/guide-s0/best/train_utterances.txt"
for s in 0 1 2; do
  GUIDES="$GUIDES --guide retrieval=retrieval:runs/guide-s$s $(variants $s) --guide s2s-rerank4=seq2seq:runs/guide-s$s,rerank=4"
  if [ -d runs/guide-l-s$s/best ]; then GUIDES="$GUIDES --guide s2s-listener=seq2seq:runs/guide-l-s$s"; fi
done
$PY -m agents.seq2seq.scorecard bleu $GUIDES --data "$DATA" --out runs/eval/test-bleu.json
$PY -m agents.seq2seq.scorecard table runs/eval/test01 runs/eval/test2 --bleu runs/eval/test-bleu.json \
  --json runs/eval/test-table.json --plot docs/guide_scorecard.png
