#!/usr/bin/env bash
# Measures the value classifier of round 1's model (assets/models/sc96.json; the shipped sc_long.json
# keeps it) on tasks it was not trained on: self-play data
# (the training-mode search, budget 200, as in scripts/train-model.sh) on 14 random SC composites
# of 2 … 8 segments and on 16 random mixed composites (S, SC, R, L, P) of 1 … 8 segments, motion
# seeds from 7000 (training used 0 …), then `dexplan calibrate` on both files, writing
# reports/calibration.md. About 6 minutes on a 2-core machine.
# Usage: bash scripts/calibration.sh [MODEL_FILE]
set -euo pipefail
cd "$(dirname "$0")/.."
model="${1:-assets/models/sc96.json}"
cargo build --quiet
cargo run --quiet -- collect --tasks 14 --budget 200 --segments 2 --max-segments 8 --seed 7000 --workers 2 --out data/held-sc.jsonl --fresh
cargo run --quiet -- collect --primitives S,SC,R,L,P --tasks 16 --budget 200 --segments 1 --max-segments 8 --seed 7000 --workers 2 --out data/held-mixed.jsonl --fresh
cargo run --quiet -- calibrate --model "$model" --data data/held-sc.jsonl,data/held-mixed.jsonl --out reports/calibration.md
