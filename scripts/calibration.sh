#!/usr/bin/env bash
# Measures the value classifier of the shipped model (assets/models/sc_long.json; its classifier
# is round 1's, assets/models/sc96.json's) on tasks it was not trained on: self-play data (the
# training-mode search, budget 200, as in scripts/train-model.sh) on 14 random SC composites of
# 2 … 8 segments and on 16 random mixed composites (S, SC, R, L, P) of 1 … 8 segments, motion
# seeds from 7000 (training used 0 … and 8000 …), then `dexplan calibrate` on both files against
# the data's own labels and against completion labels (30 states drawn from each task, each the
# data did not settle searched to its completions with 50 evaluations), writing
# reports/calibration.md. About 6 minutes on a 2-core machine (collect 178 s, calibrate 151 s;
# 252 s and 263 s in a slower hour).
# Usage: bash scripts/calibration.sh [MODEL_FILE]
set -euo pipefail
cd "$(dirname "$0")/.."
model="${1:-assets/models/sc_long.json}"
cargo build --quiet
run() { cargo run --quiet -- "$@"; }
start=$(date +%s)
run collect --tasks 14 --budget 200 --segments 2 --max-segments 8 --seed 7000 --workers 2 --out data/held-sc.jsonl --fresh
run collect --primitives S,SC,R,L,P --tasks 16 --budget 200 --segments 1 --max-segments 8 --seed 7000 --workers 2 --out data/held-mixed.jsonl --fresh
collected=$(date +%s)
run calibrate --model "$model" --data data/held-sc.jsonl,data/held-mixed.jsonl \
    --complete-budget 50 --states-per-task 30 --seed 0 --workers 2 --out reports/calibration.md
done_at=$(date +%s)
echo "collect $(( collected - start )) s, calibrate $(( done_at - collected )) s"
