#!/usr/bin/env bash
# The goal-only tasks of scenarios/goals/ (dexplan searches the object motion as well as the
# contacts) run as suites on Rapier and MuJoCo, with the untrained search and with the shipped
# learned guide (assets/models/sc_long.json). Each run's summary (search, evaluations, plan and
# simulated errors, the motion found, the motion search's time) goes to reports/goals/<run>/,
# all four into reports/goals.md.
# Run: bash scripts/goals-report.sh   (about 4 minutes after the build on a 2-core machine)
set -euo pipefail
cd "$(dirname "$0")/.."
MUJOCO_DYNAMIC_LINK_DIR=$(bash scripts/setup-mujoco.sh)
export MUJOCO_DYNAMIC_LINK_DIR
cargo build --quiet --features mujoco
report=reports/goals.md
runs=()
for backend in rapier mujoco; do
  for guide in untrained guided; do
    run="${backend}_${guide}"
    model=()
    if [ "$guide" = guided ]; then model=(--model assets/models/sc_long.json); fi
    cargo run --quiet --features mujoco -- suite scenarios/goals/suite.toml --backend "$backend" \
      --out "reports/goals/$run" --fresh "${model[@]}" > /dev/null
    runs+=("$run")
  done
done
{
  echo "# Goal-only tasks: motions found and executed"
  echo
  echo "Every task of \`scenarios/goals/\` gives only the goal pose; dexplan composes the motion"
  echo "from primitive segments (fewest first), plans each candidate motion's contacts with"
  echo "PVMCTS and proves its plans in simulation until one ends within 2 cm and 10°."
  echo "Regenerate: \`bash scripts/goals-report.sh\`. Each section is the summary of one suite run"
  echo "(\`reports/goals/<run>/\` also holds the raw results, the motions found as scenario files"
  echo "and plots). \"search time\" is the whole motion search: every motion tried, planned and"
  echo "simulated, on one core."
  for run in "${runs[@]}"; do
    echo
    sed -e '1s/^# Suite `goals`/## `'"$run"'`/' -e 's/^Plots: .*/Plots and raw results: `reports\/goals\/'"$run"'\/`./' \
      "reports/goals/$run/summary.md"
  done
} > "$report"
echo "wrote $report"
