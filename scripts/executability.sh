#!/usr/bin/env bash
# Measures what makes plans executable: the primitive suite planned and executed on Rapier
# under several optimiser and harness settings (each a TOML snippet appended to every
# primitive scenario), one suite run per setting. Writes reports/executability.md.
# Run: bash scripts/executability.sh   (about a minute after the build)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --quiet
work=$(mktemp -d)
report=reports/executability.md
declare -a names=(
  "no margins (pinches anywhere), first feasible plan only"
  "friction margin 0.3, first feasible plan only"
  "friction margin 0.3, ground floor 1 N, first feasible plan only"
  "friction margin 0.3, ground floor 1 N, pinches from above the centre of mass, first feasible plan only"
  "friction margin 0.3, ground floor 1 N, pinches from above, up to 8 plans tried (the defaults before 2026-12-17)"
  "as above, with internal grip forces to half the cone and plans proved at ±20 % finger friction (the defaults before rolling tips)"
  "the defaults: as above, with the tips rolling over the faces"
  "the defaults with SPEC §6's impedance (P = 100 N/m, D = 5 N·s/m)"
  "the defaults with stiffer impedance (P = 500 N/m, D = 10 N·s/m)"
  "the defaults with the finger cones narrowed by 50 % (ground still 30 %)"
)
declare -a snippets=(
  '[planner.admm]\nfriction_margin = 0.0\nground_friction_margin = 0.0\nmin_ground_normal = 0.0\npinch_height = 0.0\ngrip_utilisation = 1.0\nroll_tips = false\n[sim]\nmax_plans = 1\n'
  '[planner.admm]\nfriction_margin = 0.3\nmin_ground_normal = 0.0\npinch_height = 0.0\ngrip_utilisation = 1.0\nroll_tips = false\n[sim]\nmax_plans = 1\n'
  '[planner.admm]\nfriction_margin = 0.3\nmin_ground_normal = 1.0\npinch_height = 0.0\ngrip_utilisation = 1.0\nroll_tips = false\n[sim]\nmax_plans = 1\n'
  '[planner.admm]\ngrip_utilisation = 1.0\nroll_tips = false\n[sim]\nmax_plans = 1\n'
  '[planner.admm]\ngrip_utilisation = 1.0\nroll_tips = false\n[sim]\nrobust_mu = 0.0\n'
  '[planner.admm]\nroll_tips = false\n'
  ''
  '[sim.impedance]\nstiffness = 100.0\ndamping = 5.0\n'
  '[sim.impedance]\nstiffness = 500.0\ndamping = 10.0\n'
  '[planner.admm]\nfriction_margin = 0.5\n'
)
{
  echo "# What makes a plan executable (Rapier, open loop)"
  echo
  echo "Each row: the five Table II primitives planned (seed 0, untrained search) and executed"
  echo "open-loop on Rapier; simulated final error [cm, °] per task, and how many of the five end"
  echo "within 2 cm and 10° and within 1 cm and 5°. Regenerate: \`bash scripts/executability.sh\`."
  echo
  echo "Machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) cores, $(date -u +%F)"
  echo
  echo "| setting | S | SC | R | L | P | within 2 cm, 10° | within 1 cm, 5° |"
  echo "|---|---|---|---|---|---|---|---|"
} > "$report"
for i in "${!names[@]}"; do
  dir="$work/$i"
  mkdir -p "$dir"
  for t in S SC R L P; do
    cp "scenarios/primitives/$t.toml" "$dir/$t.toml"
    printf "${snippets[$i]}" >> "$dir/$t.toml"
  done
  printf 'scenarios = ["S.toml", "SC.toml", "R.toml", "L.toml", "P.toml"]\n' > "$dir/suite.toml"
  "${CARGO_TARGET_DIR:-target}/debug/dexplan" suite "$dir/suite.toml" --out "$dir/out" --fresh > "$dir/log.txt"
  python3 - "$dir/out/results.jsonl" "${names[$i]}" >> "$report" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
by = {r["task"]: r for r in rows}
cells, ok, tight = [], 0, 0
for t in ["S", "SC", "R", "L", "P"]:
    cm, deg = by[t]["sim_error"]
    good = cm <= 2.0 and deg <= 10.0
    ok += good
    tight += cm <= 1.0 and deg <= 5.0
    tried = by[t]["plans_executed"]
    cells.append(f"{cm:.2f}, {deg:.1f}" + (f" ({tried} tried)" if tried > 1 else ""))
print(f"| {sys.argv[2]} | " + " | ".join(cells) + f" | {ok}/5 | {tight}/5 |")
PY
done
rm -rf "$work"
echo "written $report"
