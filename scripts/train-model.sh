#!/usr/bin/env bash
# Reproduces the shipped model assets/models/sc96.json: self-play data on 240 random SC
# composites of T = 96 (budget 200, softmax(U/0.1) selection, two searches at a time), then both
# networks trained on it, reading the goal without its planar position and heading
# (--goal-encoding local), each stopped after 10 epochs without a better validation loss.
# Prints the time of each stage and of the whole pipeline.
# Usage: bash scripts/train-model.sh [DATA_FILE] [MODEL_FILE]
set -euo pipefail
cd "$(dirname "$0")/.."
data="${1:-data/sc96.jsonl}"
model="${2:-assets/models/sc96.json}"
cargo build --quiet
start=$(date +%s)
cargo run --quiet -- collect --tasks 240 --budget 200 --segments 2 --seed 0 --workers 2 --out "$data" --fresh
collected=$(date +%s)
cargo run --quiet -- train --data "$data" --out "$model" --seed 0 --goal-encoding local --patience 10
done_at=$(date +%s)
echo "collect $(( collected - start )) s, train $(( done_at - collected )) s, pipeline $(( done_at - start )) s"
