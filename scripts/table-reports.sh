#!/usr/bin/env bash
# Plans every committed Table I report again, one after another, each with the command on its
# own "Regenerate:" line (so the reports say how they were made and this list cannot drift from
# them): what a change to the search or to the shipped model needs. About 63 minutes of both
# cores on an AMD EPYC 2-core machine for the first ten (2026-12-25: 51 + 113 + 220 + 112 + 286 +
# 509 + 423 + 214 + 1498 + 248 s, reports/learning.md "Round 2 shipped"), and the mixed
# 8-segment ten-seed report about 20 minutes more (its 2218 s were measured beside other jobs). Each table's progress goes to
# ${TMPDIR:-/tmp}/table-reports-NAME.log; this prints each command and its time.
# Usage: bash scripts/table-reports.sh [--dry-run]   (--dry-run: print the commands only)
set -euo pipefail
cd "$(dirname "$0")/.."
reports=(table1 table1_staged table1_mixed table1_mixed_staged table1_seeds table1_mixed_seeds
    table1_mixed_held_seeds table1_mixed4_held40 table1_held_seeds table1_mixed4_budget1000
    table1_mixed8_seeds)
[ "${1:-}" = "--dry-run" ] || cargo build --quiet
for name in "${reports[@]}"; do
    report="reports/$name.md"
    line=$(grep -o 'Regenerate: `cargo run -- table1[^`]*`' "$report" || true)
    if [ -z "$line" ]; then
        echo "$report: no 'Regenerate: \`cargo run -- table1 …\`' line" >&2
        exit 1
    fi
    args=$(echo "$line" | sed 's/^Regenerate: `cargo run -- //; s/`$//')
    if [ "${1:-}" = "--dry-run" ]; then
        echo "dexplan $args"
        continue
    fi
    start=$(date +%s)
    # shellcheck disable=SC2086 # the arguments are words of the report's own command line
    cargo run --quiet -- $args > "${TMPDIR:-/tmp}/table-reports-$name.log" 2>&1
    echo "$(( $(date +%s) - start )) s: dexplan $args"
done
