#!/usr/bin/env bash
# The r2r-style guide of docs/guide.md (2026-12-22), on the game-play navigator's validation houses.
# Train it first:  gameplay train guide --config agents/configs/guide-tiny.yaml --data DATA \
#                    --out runs/guide-r2r-s0 --set r2r_style=r2r
#   bash examples/guide_r2r_style.sh [DATA]
set -euo pipefail
DATA=${1:-../shared/data}
PY=${PY:-.venv/bin/python}
GP=${GP:-.venv/bin/gameplay}
export HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1
G=runs/guide-r2r-s0
GUIDES="--guide template=template --guide s2s-r2r=seq2seq:$G,style=r2r --guide s2s-r2r-rerank4=seq2seq:$G,style=r2r,rerank=4 --guide s2s-r2r-human=seq2seq:$G"
$PY -m agents.seq2seq.scorecard bleu $GUIDES --data "$DATA" --houses val --out runs/eval/val-r2r-bleu.json
$PY -m agents.seq2seq.scorecard spec $GUIDES --navigator runs/dg-s0 --data "$DATA" --houses val --out runs/eval/val-r2r.yaml
$GP tournament run runs/eval/val-r2r.yaml --out runs/eval/val-r2r --data "$DATA" --threads 1 --no-progress
$PY -m agents.seq2seq.scorecard table runs/eval/val-r2r --bleu runs/eval/val-r2r-bleu.json --json runs/eval/val-r2r-table.json
