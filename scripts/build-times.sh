#!/usr/bin/env bash
# Times the README's two commands from nothing: a fresh clone of COMMIT (default HEAD) with an
# empty cargo home and target folder, then `cargo run -- suite …` until its first result line and
# `bash scripts/test.sh` after it. Run it on an idle machine; give several commits to compare them
# one after the other on the same machine. Usage: bash scripts/build-times.sh [COMMIT…]
# Writes /tmp/dexplan-build-times/<commit>/{first.out,first.err,test.out,test.err,times.txt} and
# prints one line per commit: seconds to the first result, seconds of the test command.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
root=${BUILD_TIMES_DIR:-/tmp/dexplan-build-times}
stamp() { while IFS= read -r line; do printf '%s %s\n' "$(date +%s)" "$line"; done; }
for rev in "${@:-HEAD}"; do
  sha=$(git -C "$repo" rev-parse --short "$rev")
  dir=$root/$sha
  rm -rf "$dir" && mkdir -p "$dir"
  git clone -q "$repo" "$dir/clone" && git -C "$dir/clone" checkout -q "$sha"
  export CARGO_HOME=$dir/cargo-home CARGO_TARGET_DIR=$dir/clone/target
  unset MUJOCO_DYNAMIC_LINK_DIR DEXPLAN_RERUN
  cd "$dir/clone"
  start=$(date +%s)
  cargo run -- suite scenarios/primitives/suite.toml --out out/primitives \
    > >(stamp > "$dir/first.out") 2> >(stamp > "$dir/first.err")
  sleep 1
  first=$(( $(head -n1 "$dir/first.out" | cut -d' ' -f1) - start ))
  built=$(( $(grep -m1 ' Finished' "$dir/first.err" | cut -d' ' -f1) - start ))
  done_first=$(date +%s)
  bash scripts/test.sh > >(stamp > "$dir/test.out") 2> >(stamp > "$dir/test.err")
  tests=$(( $(date +%s) - done_first ))
  passed=$(grep -c '^[0-9]* test result: ok' "$dir/test.out" || true)
  cd "$repo"
  printf '%s first result %d s (build %d s), test command %d s (%d test binaries ok)\n' \
    "$sha" "$first" "$built" "$tests" "$passed" | tee "$dir/times.txt"
done
