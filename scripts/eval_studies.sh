#!/usr/bin/env bash
# Re-runs the five shipped studies at the evaluation seed (1001, 200 trials, --jobs 2) into
# docs/montecarlo/<study>/ and prints each study's summary for the README's tables.
# Each folder keeps the study's summary, curves and CSV, and trials_head.jsonl: its first
# HEAD records, which tests/published_studies.rs re-runs and compares byte for byte (so a
# change that moves any result makes that test fail until this script is run again and
# the README's tables are updated from its output).
#   scripts/eval_studies.sh                    (builds the release binary first)
#   STUDIES="push" scripts/eval_studies.sh     (some of them)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
B=target/release/tactile-grasp
HEAD="${HEAD:-5}"
STUDIES="${STUDIES:-payload_slip push friction_drop pose_error wrist_shake}"
T="$(mktemp -d "${TMPDIR:-/tmp}/tg-eval.XXXXXX")"
for s in $STUDIES; do
  "$B" montecarlo "scenarios/montecarlo/$s.toml" --trials 200 --seed 1001 --jobs 2 \
    --out "$T/$s" > "$T/$s.txt" 2>&1
  d="docs/montecarlo/$s"
  rm -rf "$d" && mkdir -p "$d"
  cp "$T/$s"/{study.json,summary.json,curves.csv} "$d/"
  cp "$T/$s"/curve_*.png "$d/"
  head -n "$HEAD" "$T/$s/trials.jsonl" > "$d/trials_head.jsonl"
  echo "== $s ($(python3 -c "import json; print(round(json.load(open('$T/$s/timing.json'))['wall_s'], 1))") s)"
  sed -n '/^controller /,$p' "$T/$s.txt"
done
rm -rf "$T"
