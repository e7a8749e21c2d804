#!/usr/bin/env bash
# A campaign split over a Slurm job array: each array task runs the variants whose index is
# its task id modulo the array's size (dexplan reads SLURM_ARRAY_TASK_ID/COUNT/MIN itself),
# writing out/table2/variants-K-of-N.jsonl; resubmitting resumes each shard where it stopped.
# Submit:  sbatch --array=0-7 scripts/campaign-slurm.sh
# Report:  dexplan merge out/table2 --out out/table2   (after every task has finished)
#SBATCH --job-name=dexplan-campaign
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=out/slurm-%A_%a.log
set -euo pipefail
campaign=${CAMPAIGN:-scenarios/campaigns/table2.toml}
out=${OUT:-out/table2}
exec "${DEXPLAN:-target/release/dexplan}" campaign "$campaign" --out "$out" \
  --threads "${SLURM_CPUS_PER_TASK:-2}"
