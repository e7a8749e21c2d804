#!/usr/bin/env bash
# A second self-play round on from the shipped model (a candidate, not shipped: see
# reports/learning.md, "A second self-play round" and "States deep in long motions"). Self-play
# guided by assets/models/sc96.json where its search is hard: 24 SC composites of 4-8 segments
# (T = 192-384, budget 200, motion seeds from 8000), also sampling the states on their feasible
# sequences that the trees did not expand (--paths); then the policy-value network trained on
# from the shipped model's weights on this file and the shipped model's own data (step size
# 3e-4, batches of similar length, 3 epochs of patience; its validation motions kept out), its
# classifier and gate kept (--keep-classifier). Needs the shipped model's data,
# DATA_DIR/sc96.jsonl, as scripts/train-model.sh writes it. Prints the time of each stage.
# Variant (e) of the report adds 96 mixed composites (S, SC, R, L, P) of 2-4 segments (`collect
# --primitives S,SC,R,L,P --tasks 96 --budget 100 --segments 2 --max-segments 4 --seed 20000
# --paths`, with --model as here) to the training files; (d) is (e) without --paths and
# --keep-classifier.
# Usage: bash scripts/train-round2.sh [DATA_DIR] [MODEL_FILE]
set -euo pipefail
cd "$(dirname "$0")/.."
data="${1:-data}"
model="${2:-data/round2.json}"
if [[ ! -f "$data/sc96.jsonl" ]]; then
    echo "$data/sc96.jsonl is missing: run bash scripts/train-model.sh first" >&2
    exit 2
fi
cargo build --quiet
run() { cargo run --quiet -- "$@"; }
start=$(date +%s)
run collect --tasks 24 --budget 200 --segments 4 --max-segments 8 --seed 8000 --workers 2 \
    --model assets/models/sc96.json --out "$data/long_r2.jsonl" --fresh --paths
collected=$(date +%s)
run train --data "$data/sc96.jsonl,$data/long_r2.jsonl" \
    --start assets/models/sc96.json --keep-classifier --out "$model" --learning-rate 3e-4 \
    --patience 3 --length-batches
done_at=$(date +%s)
echo "collect $(( collected - start )) s, train $(( done_at - collected )) s, round $(( done_at - start )) s"
