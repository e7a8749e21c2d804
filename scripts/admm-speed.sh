#!/usr/bin/env bash
# The ADMM's speed and verdicts against commit REV, on the sequences REV's own searches
# evaluate. Builds both (feature mujoco); collects every sequence that REV evaluates in the
# Table III searches (the five primitives, both constraint settings, seeds 0..9) and, with
# --table1 N, in Table I's searches (learned and untrained, the first N test tasks of 2, 4, 6
# and 8 SC segments, budget 50); then evaluates every sequence with both binaries, one after
# the other, so the times are measured side by side. Writes reports/admm-speed-REV.md
# (medians, ratios, every verdict that changed) and reports/admm-speed-REV.jsonl (one line
# per sequence).
# Usage: bash scripts/admm-speed.sh REV [--table1 N]   (OLD_BINARY=path: REV's binary, built before)
set -euo pipefail
cd "$(dirname "$0")/.."
rev=${1:?usage: bash scripts/admm-speed.sh REV [--table1 N]}
table1=0
if [[ ${2:-} == --table1 ]]; then table1=${3:?--table1 needs a number of tasks}; fi
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/dexplan/target}"
MUJOCO_DYNAMIC_LINK_DIR=$(bash scripts/setup-mujoco.sh)
export MUJOCO_DYNAMIC_LINK_DIR
work=$(mktemp -d)
trap 'git worktree remove --force "$work/tree" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
# The working tree first: REV's build in the same target folder overwrites the library's
# artefacts (same names, newer files), after which cargo finds the working tree up to date
# and links REV's code. So its sources are touched before its build (an earlier run may have
# left REV's artefacts) and after REV's, for the next build.
touch src/lib.rs src/main.rs
cargo build --quiet --features mujoco
cp "$CARGO_TARGET_DIR/debug/dexplan" "$work/new"
if [[ -n ${OLD_BINARY:-} ]]; then # REV's binary, built before
  cp "$OLD_BINARY" "$work/old"
else
  git worktree add --detach --quiet "$work/tree" "$rev"
  (cd "$work/tree" && cargo build --quiet --features mujoco)
  cp "$CARGO_TARGET_DIR/debug/dexplan" "$work/old"
  touch src/lib.rs src/main.rs
fi
mkdir -p "$work/scen" "$work/searches"

# Scenarios: the primitives as they are and under the paper's constraints; Table I's tasks.
for x in S SC R L P; do
  cp "scenarios/primitives/$x.toml" "$work/scen/$x.scenario.toml"
  { cat "scenarios/primitives/$x.toml"
    printf '\n[planner.admm]\nfriction_margin = 0.0\nmin_ground_normal = 0.0\n'; } > "$work/scen/$x.paper.toml"
done
for seg in 2 4 6 8; do
  for ((i = 0; i < table1; i++)); do
    seed=$((1000000 + 1000 * seg + i))
    sed -e "s/^count = .*/count = $seg/" -e "s/^seed = .*/seed = $seed/" \
      -e "s/^name = .*/name = \"SCx$seg-$seed\"/" scenarios/learning/sc_composite.toml \
      > "$work/scen/SCx$seg-$seed.table1.toml"
  done
done

# The paper's problem also has its pinches anywhere: in the working tree's copies, and in
# REV's where REV knows the setting (a commit before it refuses the field).
mkdir -p "$work/scen-new"
cp "$work"/scen/*.toml "$work/scen-new/"
for x in S SC R L P; do printf 'pinch_height = 0.0\n' >> "$work/scen-new/$x.paper.toml"; done
pinch_for_rev=false
if "$work/old" evaluate "$work/scen-new/S.paper.toml" --sequence "3,0 3,0 3,0 3,0 3,0 3,0" \
  > /dev/null 2>&1; then
  pinch_for_rev=true
  for x in S SC R L P; do cp "$work/scen-new/$x.paper.toml" "$work/scen/$x.paper.toml"; done
fi

# REV's searches, every evaluated sequence kept.
for f in "$work"/scen/*.toml; do
  name=$(basename "$f" .toml)
  if [[ $name == *.table1 ]]; then
    "$work/old" plan "$f" --budget 50 --json > "$work/searches/$name.untrained.json" || true
    "$work/old" plan "$f" --budget 50 --model assets/models/sc96.json --json \
      > "$work/searches/$name.learned.json" || true
  else
    for seed in 0 1 2 3 4 5 6 7 8 9; do
      "$work/old" plan "$f" --seed $seed --json > "$work/searches/$name.$seed.json" || true
    done
  fi
done

# Every distinct (scenario, sequence) evaluated alone by both binaries, one after the other;
# then every search's evaluations replayed in order in one process per scenario by the working
# tree (`evaluate --sequences`), as its own searches would run them (Table III's seeds share
# one problem, as in `dexplan table3`).
python3 - "$work" "$rev" "$table1" "$pinch_for_rev" "$(nproc) cores, $(grep -m1 "model name" /proc/cpuinfo | cut -d: -f2 | xargs), $(date -u +%F)" <<'PY'
import glob, json, os, statistics, subprocess, sys
work, rev, table1, pinch, machine = sys.argv[1:]
searches = {}  # scenario -> every evaluated sequence, in search order
for path in sorted(glob.glob(f"{work}/searches/*.json")):
    scen = ".".join(os.path.basename(path).split(".")[:2])
    try:
        outcome = json.load(open(path))
    except json.JSONDecodeError:
        continue
    for e in outcome.get("evaluated", []):
        seq = e[0] if isinstance(e, list) else e["sequence"]  # older outcomes: [sequence, reward]
        modes = seq["modes"] if isinstance(seq, dict) else seq
        searches.setdefault(scen, []).append(" ".join(f"{a},{b}" for a, b in modes))

def record(e):
    return {"feasible": e["feasible"], "reward": e["reward"], "status": e["admm_status"],
            "iterations": e["admm_iterations"]}

def evaluate(binary, scen, text):
    folder = "scen" if binary == "old" else "scen-new"
    out = subprocess.run([f"{work}/{binary}", "evaluate", f"{work}/{folder}/{scen}.toml",
                          "--sequence", text, "--json"], capture_output=True, text=True)
    e = json.loads(out.stdout)["evaluation"]
    return dict(record(e), time_s=e["wall_time_s"], distance=e["distance"])

rows = {}
for scen, seqs in searches.items():
    for text in seqs:
        if (scen, text) not in rows:
            rows[(scen, text)] = {"scenario": scen, "sequence": text,
                                  "old": evaluate("old", scen, text),
                                  "new": evaluate("new", scen, text)}
def replay(binary, scen, path):
    """Every evaluation of one search in order in one process, or None if `binary` cannot."""
    folder = "scen" if binary == "old" else "scen-new"
    out = subprocess.run([f"{work}/{binary}", "evaluate", f"{work}/{folder}/{scen}.toml",
                          "--sequences", path, "--json"], capture_output=True, text=True)
    if out.returncode != 0:
        return None
    return [dict(record(e), time_s=e["time_s"]) for e in map(json.loads, out.stdout.splitlines())]

replayed = []  # (row, old in-order record, new in-order record)
old_replays = True  # REV replays its searches too (else its alone times stand for them)
for scen, seqs in searches.items():
    path = f"{work}/{scen}.sequences"
    open(path, "w").write("\n".join(seqs) + "\n")
    old = replay("old", scen, path)
    new = replay("new", scen, path)
    if new is None:
        sys.exit(f"the working tree could not replay {scen}")
    old_replays = old_replays and old is not None
    for i, text in enumerate(seqs):
        row = rows[(scen, text)]
        replayed.append((row, old[i] if old else row["old"], new[i]))

with open(f"reports/admm-speed-{rev}.jsonl", "w") as f:
    for r in rows.values():
        f.write(json.dumps(r) + "\n")

def med(v):
    return statistics.median(v) if v else float("nan")

def line(label, pairs):
    o = [a["time_s"] * 1e3 for a, _ in pairs]
    n = [b["time_s"] * 1e3 for _, b in pairs]
    ratios = [a / b for a, b in zip(o, n) if b > 0]
    return (f"| {label} | {len(pairs)} | {med(o):.2f} | {med(n):.3f} | {med(ratios):.1f} | "
            f"{sum(o) / max(sum(n), 1e-9):.1f} | {med([a['iterations'] for a, _ in pairs]):.0f} | "
            f"{med([b['iterations'] for _, b in pairs]):.0f} |")

def table(title, triples):
    """Rows per table and old verdict from (row, old record, new record) triples."""
    out = [title, "",
           "| sequences | count | old median [ms] | new median [ms] | median ratio | total ratio | old iterations (median) | new iterations (median) |",
           "|---|---|---|---|---|---|---|---|"]
    for name, test in [("Table III", lambda s: not s.endswith("table1")),
                       ("Table I", lambda s: s.endswith("table1"))]:
        sel = [(r, a, b) for r, a, b in triples if test(r["scenario"])]
        if not sel:
            continue
        for verdict, label in [(True, "feasible"), (False, "failing")]:
            out.append(line(f"{name}, {label}", [(a, b) for r, a, b in sel
                                                 if r["old"]["feasible"] == verdict]))
    return out + [""]

alone = [(r, r["old"], r["new"]) for r in rows.values()]
md = [f"# ADMM speed and verdicts against {rev}", "",
      f"Every sequence that the searches of commit `{rev}` evaluate (the Table III searches: five "
      "primitives, the paper's constraints and dexplan's defaults, seeds 0–9"
      + (f"; Table I's: the first {table1} tasks of 2, 4, 6 and 8 SC segments, learned and "
         "untrained, budget 50" if table1 != "0" else "")
      + f"), scored by `{rev}` and by the working tree. Times are each evaluation's own "
      "`wall_time_s` (ADMM, integration and scoring); feasible/failing is the old verdict. "
      + ("" if pinch == "true" else "The paper's problem differs in one setting: the working "
         f"tree's copies set `pinch_height = 0`, which `{rev}` cannot read."), "",
      f"Machine: {machine}  ", "Regenerate: `bash scripts/admm-speed.sh " + rev
      + (f" --table1 {table1}" if table1 != "0" else "") + "`", ""]
md += table("## In search order (" + ("both replay" if old_replays else "the working tree replays")
            + " every search's evaluations in one process per scenario, with duplicates, as "
            "its searches run them" + ("" if old_replays else f"; `{rev}` cannot, so its times "
                                      "are those alone, which is what its searches cost") + ")",
            replayed)
md += table("## Alone (each distinct sequence in its own process, nothing known before)", alone)
changed = [r for r in rows.values() if r["old"]["feasible"] != r["new"]["feasible"]]
changed += [r for r, a, b in replayed if a["feasible"] != b["feasible"] and r not in changed]
md += [f"Verdicts changed: {len(changed)} of {len(rows)} distinct sequences (alone and in "
       "search order).", ""]
if changed:
    md += ["| scenario | sequence | old (status, reward, D) | new (status, reward, D) |", "|---|---|---|---|"]
    for r in changed:
        o, n = r["old"], r["new"]
        md.append(f"| {r['scenario']} | `{r['sequence']}` | {o['status']}, {o['reward']:.4f}, "
                  f"{o['distance']:.4f} | {n['status']}, {n['reward']:.4f}, {n['distance']:.4f} |")
dr = max((abs(r["old"]["reward"] - r["new"]["reward"]) for r in rows.values()), default=0.0)
dr = max([dr] + [abs(a["reward"] - b["reward"]) for r, a, b in replayed])
md += ["", f"Largest change of a reward: {dr:.2e}.", ""]
open(f"reports/admm-speed-{rev}.md", "w").write("\n".join(md))
print("\n".join(md))
PY
