#!/usr/bin/env python3
"""Where a `tactile-grasp` process spends its CPU, by stage of the pipeline (issue 16).

Records the command with `perf record` (sampling, no call graphs), groups the samples by
symbol into Rapier's stages, our own stages and the rest, and prints one share per stage
(percent of all samples). Needs Linux `perf`; the release binary keeps its symbols (Cargo
strips only the debug info), which is all a by-symbol grouping needs.

    python3 scripts/profile_stages.py [--bin target/release/tactile-grasp] [--runs 5] \\
        -- scenario scenarios/slip.toml --out /tmp/prof

With --runs N the command is recorded N times and the shares are the medians.
"""
import argparse, os, re, statistics, subprocess, sys, tempfile

# First match wins: the order puts the specific patterns before the general ones.
STAGES = [
    ("Rapier: multibody dynamics (mass matrix, LU, FK, Jacobians)",
     r"multibody|quadform|nalgebra::linalg::lu|MultibodyJoint"),
    ("Rapier: contact constraints (build and solve)", r"contact_constraint"),
    ("Rapier: joint constraints (motors, limits)", r"joint_constraint"),
    ("Rapier: CCD", r"[Cc]cd"),
    ("Rapier/Parry: narrow and broad phase, contact manifolds",
     r"narrow_phase|broad_phase|parry3d::query|support_map|gjk|contact_manifold|parry3d::shape"),
    ("Rapier: island solver, step driver, bodies", r"rapier3d::"),
    ("ours: tactile synthesis and sensor model", r"tactile_grasp::tactile::"),
    ("ours: estimation (with the pads' forward kinematics)",
     r"tactile_grasp::estimate::|tactile_grasp::model::kinematics"),
    ("ours: ground truth, slip truth", r"tactile_grasp::sim::|tactile_grasp::outcome|tactile_grasp::runner::"),
    ("ours: control (QP, Clarabel)", r"tactile_grasp::refine::|clarabel"),
    ("ours: grasp quality (epsilon)", r"tactile_grasp::quality"),
    ("ours: metrics", r"tactile_grasp::metrics"),
    ("plots (plotters, resvg, PNG)", r"plots|resvg|usvg|tiny_skia|fdeflate|png::|fontdb|ttf_parser|plotters|rustybuzz|svgtypes|roxmltree|kurbo|strict_num"),
    ("kernel (page faults, I/O)", r"\[k\]"),
    ("libc / libm (copies, allocation, sin/cos)", r"libc\.so|libm\.so|ld-linux"),
]

ap = argparse.ArgumentParser()
ap.add_argument("--bin", default="target/release/tactile-grasp")
ap.add_argument("--runs", type=int, default=1)
ap.add_argument("--freq", type=int, default=20000)
ap.add_argument("cmd", nargs=argparse.REMAINDER)
args = ap.parse_args()
cmd = args.cmd[1:] if args.cmd[:1] == ["--"] else args.cmd
line_re = re.compile(r"^\s*([0-9.]+)%\s+\S+\s+(\S+)\s+(\[.\])\s+(.*)$")


def record():
    data = os.path.join(tempfile.mkdtemp(prefix="tg-prof-"), "perf.data")
    subprocess.run(["perf", "record", "-q", "-F", str(args.freq), "-o", data, args.bin, *cmd],
                   check=True, capture_output=True)
    out = subprocess.run(["perf", "report", "-i", data, "--no-children", "--stdio", "-g", "none",
                          "--percent-limit", "0"], check=True, capture_output=True, text=True).stdout
    shares = {name: 0.0 for name, _ in STAGES}
    shares["the rest"] = 0.0
    for line in out.splitlines():
        m = line_re.match(line)
        if not m:
            continue
        pct, obj, kind, sym = float(m.group(1)), m.group(2), m.group(3), m.group(4)
        key = f"{obj} {kind} {sym}"
        for name, pat in STAGES:
            if re.search(pat, key):
                shares[name] += pct
                break
        else:
            shares["the rest"] += pct
    return shares


runs = [record() for _ in range(args.runs)]
print(f"{'stage':<62} share of the process's CPU (median of {args.runs})")
for name in runs[0]:
    print(f"{name:<62} {statistics.median(r[name] for r in runs):5.1f}%")
