#!/usr/bin/env bash
# Checks that the working tree plans, scores and executes exactly as commit REV does: builds
# both (feature mujoco), then for each Table II primitive compares the search outcome (every
# evaluated sequence, the plan), the plan file, its execution on Rapier and on MuJoCo, and one
# failing evaluation, as JSON with the wall-time fields removed. Prints one line per file that
# differs and a summary; exits 1 if any differs. Usage: bash scripts/same-behaviour.sh REV
set -euo pipefail
cd "$(dirname "$0")/.."
rev=${1:?usage: bash scripts/same-behaviour.sh REV}
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/dexplan/target}"
MUJOCO_DYNAMIC_LINK_DIR=$(bash scripts/setup-mujoco.sh)
export MUJOCO_DYNAMIC_LINK_DIR
work=$(mktemp -d)
trap 'git worktree remove --force "$work/tree" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
git worktree add --detach --quiet "$work/tree" "$rev"
(cd "$work/tree" && cargo build --quiet --features mujoco)
cp "$CARGO_TARGET_DIR/debug/dexplan" "$work/dexplan-$rev"
cargo build --quiet --features mujoco
cp "$CARGO_TARGET_DIR/debug/dexplan" "$work/dexplan-now"
outputs() { # BINARY DIR
  mkdir -p "$2"
  for x in S SC R L P; do
    "$1" plan "scenarios/primitives/$x.toml" --seed 0 --out "$2/$x.plan.json" --json > "$2/$x.outcome.json" || true
    for b in rapier mujoco; do
      "$1" execute "scenarios/primitives/$x.toml" --plan "$2/$x.plan.json" --backend $b --json > "$2/$x.$b.json"
    done
  done
  "$1" evaluate scenarios/primitives/R.toml --sequence "1,4 1,0 1,5 1,5 1,5 1,5" --json > "$2/R.failing.json"
}
outputs "$work/dexplan-$rev" "$work/old"
outputs "$work/dexplan-now" "$work/new"
python3 - "$work/old" "$work/new" <<'PY'
import json, os, sys
old, new = sys.argv[1:]
WALL = {"times", "wall_time_s", "admm_time_s", "realtime_factor", "time_s"}
def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if k not in WALL}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v
def evaluated(v):
    # Older outcomes list evaluated sequences as [sequence, reward] pairs.
    if isinstance(v, dict) and "evaluated" in v:
        v["evaluated"] = [[e["sequence"], e["reward"]] if isinstance(e, dict) else e
                          for e in v["evaluated"]]
    return v
names = sorted(os.listdir(old))
bad = 0
for n in names:
    a = evaluated(strip(json.load(open(os.path.join(old, n)))))
    b = evaluated(strip(json.load(open(os.path.join(new, n)))))
    if a != b:
        bad += 1
        print("differs:", n)
print(f"{len(names)} outputs compared, {bad} differ")
sys.exit(1 if bad else 0)
PY
