#!/usr/bin/env bash
# What --record costs a whole `scenario` command: N interleaved rounds of the same
# scenario without and with --record (extra flags in EXTRA, e.g. "--record-rate physics"),
# printing the median wall times and their ratio.
#   B=target/release/tactile-grasp N=9 scripts/replay_cost.sh   (a binary built with --features replay)
set -euo pipefail
B="${B:-target/release/tactile-grasp}"; S="${S:-scenarios/slip.toml}"; N="${N:-9}"
T="$(mktemp -d "${TMPDIR:-/tmp}/tg-cost.XXXXXX")"
wall() { local t0 t1; t0=$(date +%s.%N); "$@" > /dev/null; t1=$(date +%s.%N); echo "$t1 - $t0" | bc; }
for _ in $(seq "$N"); do
  a=$(wall "$B" scenario "$S" --out "$T/a")
  # shellcheck disable=SC2086
  b=$(wall "$B" scenario "$S" --out "$T/b" --record ${EXTRA:-})
  echo "$a $b"
done | python3 -c "
import sys, statistics as st
r = [tuple(map(float, l.split())) for l in sys.stdin]
a, b = st.median(x for x, _ in r), st.median(y for _, y in r)
print(f'plain {a:.3f} s, --record {b:.3f} s: {b / a:.3f}x (medians of {len(r)} interleaved rounds)')"
