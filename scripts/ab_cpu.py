#!/usr/bin/env python3
"""Interleaved CPU-time comparison of tactile-grasp binaries on one command (issue 16).

The machine is shared and its speed moves 3-4x from hour to hour, so binaries are timed in
turn, round after round, and compared by the ratio within each round. `OUT` in the command
becomes a fresh temporary folder for every run (`montecarlo` resumes into an existing one).

    python3 scripts/ab_cpu.py ROUNDS BIN_A,BIN_B[,...] -- montecarlo \\
        scenarios/montecarlo/payload_slip.toml --trials 20 --jobs 1 --out OUT/mc

Prints each round's CPU seconds (user + system of the child), then per binary the median,
its range and the median of the per-round speed ratios against the first binary.
"""
import os, resource, shutil, statistics as st, subprocess, sys, tempfile

if len(sys.argv) < 4:
    sys.exit(__doc__)
rounds, bins = int(sys.argv[1]), sys.argv[2].split(",")
cmd = sys.argv[3:]
if cmd[:1] == ["--"]:
    cmd = cmd[1:]
times = {b: [] for b in bins}
for r in range(rounds):
    for b in bins:
        d = tempfile.mkdtemp(prefix="tg-ab-")
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([b] + [x.replace("OUT", d) for x in cmd], capture_output=True, check=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        times[b].append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        shutil.rmtree(d)
    print(r, " ".join(f"{os.path.basename(b)}={times[b][-1]:.2f}" for b in bins), flush=True)
base = times[bins[0]]
for b in bins:
    ratios = [x / y for x, y in zip(base, times[b])]
    print(f"{os.path.basename(b)}: median {st.median(times[b]):.3f} s "
          f"(min {min(times[b]):.3f}, max {max(times[b]):.3f}); speed vs "
          f"{os.path.basename(bins[0])}: median ratio {st.median(ratios):.3f} "
          f"(min {min(ratios):.3f}, max {max(ratios):.3f})")
