#!/bin/bash
#SBATCH --job-name=tg-payload
#SBATCH --array=0-15
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
# One slice of a Monte Carlo study per array task (K of N: the task's index and the
# array's size). Re-submitting the array, or one task of it, resumes unfinished slices.
# Merge once every task has finished: tactile-grasp merge "$OUT"/shard* --out "$OUT/all".
# Defaults: TG=tactile-grasp, STUDY=the payload study, TRIALS=4000, OUT=results/payload,
# SHARDS=the array's size (set it when re-submitting only some of the tasks).
set -euo pipefail
TG="${TG:-tactile-grasp}"
STUDY="${STUDY:-scenarios/montecarlo/payload_slip.toml}"
OUT="${OUT:-results/payload}"
"$TG" montecarlo "$STUDY" --trials "${TRIALS:-4000}" \
  --jobs "$SLURM_CPUS_PER_TASK" \
  --shard "$SLURM_ARRAY_TASK_ID/${SHARDS:-$SLURM_ARRAY_TASK_COUNT}" \
  --out "$OUT/shard$SLURM_ARRAY_TASK_ID" --resume
