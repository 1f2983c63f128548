#!/usr/bin/env bash
# Runs scripts/slurm/study.sh as a 2-task job array on a running Slurm (SLURM_CONF set,
# see single_node.sh) and checks it against one unsharded process:
#   1. the merged array equals the unsharded study byte for byte;
#   2. a task killed mid-slice (scancel), the array re-submitted, resumes its slice, and
#      the merge is again byte-identical.
# Prints the wall time of each. Usage: check.sh TG_BINARY OUT_DIR [TRIALS]
set -euo pipefail
TG="$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"
OUT="$(mkdir -p "$2" && cd "$2" && pwd)"
TRIALS="${3:-40}"
HERE="$(cd "$(dirname "$0")" && pwd)"
STUDY="scenarios/montecarlo/payload_slip.toml"
FILES="study.json trials.jsonl summary.json curves.csv"
now() { date +%s.%N; }
secs() { python3 -c "print(f'{$2 - $1:.1f}')"; }

t0=$(now)
"$TG" montecarlo "$STUDY" --trials "$TRIALS" --jobs 2 --out "$OUT/one" >"$OUT/one.log"
t1=$(now)
echo "slurm check: one process, --jobs 2: $TRIALS trials in $(secs "$t0" "$t1") s"

submit() { # submit ARRAY_OUT [extra sbatch flags...]: prints the job id
  local dir="$1"; shift
  mkdir -p "$dir"
  sbatch --parsable --array=0-1 --cpus-per-task=1 --output="$dir/task%a.log" \
    --export="ALL,TG=$TG,TRIALS=$TRIALS,OUT=$dir,STUDY=$STUDY" "$@" "$HERE/study.sh"
}
wait_job() { # until the job has left the queue (squeue every 0.2 s; sbatch --wait polls
  # at growing intervals of up to 32 s, which would be most of the measured time)
  while squeue -h -j "$1" 2>/dev/null | grep -q .; do sleep 0.2; done
}
same() {
  for f in $FILES; do cmp "$OUT/one/$f" "$1/$f"; done
}

t0=$(now)
wait_job "$(submit "$OUT/array")"
"$TG" merge "$OUT/array/shard0" "$OUT/array/shard1" --out "$OUT/array/all" >/dev/null
t1=$(now)
same "$OUT/array/all"
slowest=$(grep -h "trials run in" "$OUT"/array/task*.log | sed 's/.* in \([0-9.]*\) s.*/\1/' | sort -g | tail -1)
echo "slurm check: 2-task array (1 CPU each) + merge: $TRIALS trials in $(secs "$t0" "$t1") s (the slower task ran $slowest s); merge identical to one process"

# Kill task 1 once it has finished a trial, re-submit the array, merge.
job=$(submit "$OUT/killed")
for _ in $(seq 600); do
  n=$( (wc -l <"$OUT/killed/shard1/trials.jsonl") 2>/dev/null || echo 0)
  [ "$n" -ge 1 ] && break
  sleep 0.2
done
scancel "${job}_1"
wait_job "$job"
done_before=$(wc -l <"$OUT/killed/shard1/trials.jsonl")
if "$TG" merge "$OUT/killed/shard0" "$OUT/killed/shard1" --out "$OUT/killed/early" >/dev/null 2>&1; then
  echo "slurm check: the killed slice merged as if complete" >&2
  exit 1
fi
wait_job "$(submit "$OUT/killed")"
"$TG" merge "$OUT/killed/shard0" "$OUT/killed/shard1" --out "$OUT/killed/all" >/dev/null
same "$OUT/killed/all"
echo "slurm check: task 1 killed after $done_before of its $((TRIALS / 2)) trials, the array re-submitted: it resumed, merge identical"
