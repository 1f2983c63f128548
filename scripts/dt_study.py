#!/usr/bin/env python3
"""The time-step convergence study of issue 16 (Python standard library only).

Runs the pull-out staircase (open loop) and the default scenario at dt = 0.25, 0.5, 1 and
2 ms with 4 inner PGS iterations, at 2 ms also with two substeps of 1 ms, and the converged
reference at dt = 0.25 ms with 16 (the control and sensor rates are in Hz, so they stay at
100 Hz and at the preset's rate whatever the dt), then prints a table:
the staircase's slip onset (the first tick at which the cube has moved 0.5 mm, after the
pull starts), the load / friction capacity there (m g + pull against mu x the pads' true
normal forces on the tick before), and slip.toml's outcome and displacement under the
open loop and under qp, with the wall time of each run.

    cargo build --release && python3 scripts/dt_study.py [--bin target/release/tactile-grasp]
"""
import argparse, csv, json, os, re, subprocess, tempfile, time

ap = argparse.ArgumentParser()
ap.add_argument("--bin", default="target/release/tactile-grasp")
args = ap.parse_args()
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
tmp = tempfile.mkdtemp(prefix="tg-dt-")


def variant(name, dt, pgs, sub):
    text = open(os.path.join(root, "scenarios", name)).read()
    text = text.replace("../assets/", os.path.join(root, "assets") + "/")
    if "[world]" in text:
        text = re.sub(r"(?m)^dt = .*$", f"dt = {dt}", text)
        text = re.sub(r"(?m)^pgs_iterations = \d+", f"pgs_iterations = {pgs}", text)
        text = re.sub(r"(?m)^solver_iterations = \d+", f"solver_iterations = {sub}", text)
    else:
        text = text.replace(
            "[hand]", f"[world]\ndt = {dt}\nsolver_iterations = {sub}\npgs_iterations = {pgs}\n\n[hand]", 1)
    path = os.path.join(tmp, f"{name[:-5]}-{dt}-{pgs}-{sub}.toml")
    open(path, "w").write(text)
    return path


def run(path, controller=None):
    out = path[:-5] + (f"-{controller}" if controller else "")
    cmd = [args.bin, "scenario", path, "--out", out] + (["--controller", controller] if controller else [])
    t = time.monotonic()
    subprocess.run(cmd, capture_output=True, text=True)
    wall = time.monotonic() - t
    summary = json.load(open(os.path.join(out, "summary.json")))
    rows = list(csv.DictReader(open(os.path.join(out, "timeseries.csv"))))
    return summary, rows, wall


def onset(rows, mass=0.1, mu=0.8, g=9.81):
    pads = sorted({k.split("_")[0] for k in rows[0] if k.startswith("pad")})
    prev = None
    for r in rows:
        t = float(r["time_s"])
        if t > 0.2 and float(r["slip_mm"]) > 0.5 and prev is not None:
            pull = 0.05 * (int((float(prev["time_s"]) - 0.2) / 0.1 + 1e-9) + 1)
            cap = mu * sum(float(prev[f"{p}_fn_true_n"]) for p in pads)
            return t, (mass * g + pull) / cap
        prev = r
    return None, None


print(f"{'dt (ms)':>8} {'sub x PGS':>9} | {'onset (s)':>9} {'load/cap':>8} {'wall (s)':>8} | "
      f"{'slip open-loop':>22} {'slip qp':>22} {'qp wall (s)':>11}")
for dt, pgs, sub in [(0.00025, 16, 1), (0.00025, 4, 1), (0.0005, 4, 1), (0.001, 4, 1), (0.002, 4, 1),
                     (0.002, 4, 2)]:
    _, rows, wall = run(variant("pull_out_staircase.toml", dt, pgs, sub))
    t, ratio = onset(rows)
    slip = variant("slip.toml", dt, pgs, sub)
    ol, _, _ = run(slip, "open-loop")
    qp, _, qwall = run(slip, "qp")
    fmt = lambda s: f"{s['outcome']['result']} {s['outcome']['max_slip_mm']:.2f} mm"
    print(f"{dt * 1e3:>8} {f'{sub} x {pgs}':>9} | {t if t else float('nan'):>9.3f} {ratio if ratio else float('nan'):>8.4f} "
          f"{wall:>8.2f} | {fmt(ol):>22} {fmt(qp):>22} {qwall:>11.2f}", flush=True)
