#!/usr/bin/env bash
# Reproduces the shipped models from nothing, in two self-play rounds (reports/learning.md):
# 1. assets/models/sc96.json: self-play data on 240 random SC composites of T = 96 (budget 200,
#    softmax(U/0.1) selection, two searches at a time), then both networks trained on it,
#    reading the goal without its planar position and heading (--goal-encoding local), each
#    stopped after 10 epochs without a better validation loss.
# 2. assets/models/sc_long.json, the model `table1` plans with by default: self-play guided by
#    round 1's model where its search is hard, 24 SC composites of 4-8 segments (T = 192-384,
#    budget 200, motion seeds from 8000), also sampling the states on their feasible sequences
#    that the trees did not expand (--paths); then the policy-value network trained on from
#    round 1's weights on both rounds' data (step size 3e-4, batches of similar length, 3 epochs
#    of patience), round 1's classifier and gate kept (--keep-classifier).
# Prints the time of each stage and of the whole pipeline.
# Usage: bash scripts/train-model.sh [DATA_DIR] [MODEL_DIR]   (default: data assets/models)
set -euo pipefail
cd "$(dirname "$0")/.."
data="${1:-data}"
models="${2:-assets/models}"
mkdir -p "$data" "$models"
cargo build --quiet
run() { cargo run --quiet -- "$@"; }
start=$(date +%s)
run collect --tasks 240 --budget 200 --segments 2 --seed 0 --workers 2 --out "$data/sc96.jsonl" --fresh
collected=$(date +%s)
run train --data "$data/sc96.jsonl" --out "$models/sc96.json" --seed 0 --goal-encoding local --patience 10
round1=$(date +%s)
run collect --tasks 24 --budget 200 --segments 4 --max-segments 8 --seed 8000 --workers 2 \
    --model "$models/sc96.json" --out "$data/long_r2.jsonl" --fresh --paths
collected2=$(date +%s)
run train --data "$data/sc96.jsonl,$data/long_r2.jsonl" --start "$models/sc96.json" \
    --keep-classifier --out "$models/sc_long.json" --learning-rate 3e-4 --patience 3 --length-batches
done_at=$(date +%s)
echo "round 1: collect $(( collected - start )) s, train $(( round1 - collected )) s"
echo "round 2: collect $(( collected2 - round1 )) s, train $(( done_at - collected2 )) s"
echo "pipeline $(( done_at - start )) s"
