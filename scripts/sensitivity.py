#!/usr/bin/env python3
"""Sensitivity of a controller's outcome to a tiny change of the object pose.

For every scenario given (default: every scenarios/*.toml), run `draws` trials whose object
pose is moved by up to +-radius (uniform, x and y, palm-down world frame) from the
scenario's own pose error, with one controller, and report the spread (p95 - p5) of the
object's largest displacement. Near a slip threshold outcomes can be chaotic; a
controller whose result moves by centimetres for a 0.05 mm change cannot be judged on
single runs.

Uses only the standard library and the release binary (build it first; `CARGO_TARGET_DIR`
is honoured):

    cargo build --release
    python3 scripts/sensitivity.py                      # every shipped scenario, qp
    python3 scripts/sensitivity.py scenarios/slip.toml --controller gradient

Exit code 1 when some scenario's spread exceeds --max-spread (default 2 mm).
"""
import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import tomllib

ROOT = pathlib.Path(__file__).resolve().parent.parent
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
BIN = TARGET / "release" / ("tactile-grasp.exe" if os.name == "nt" else "tactile-grasp")


def quantile(v, q):
    v = sorted(v)
    if not v:
        return float("nan")
    k = (len(v) - 1) * q
    lo, hi = int(k), min(int(k) + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (k - lo)


def study_text(path, draws, radius, controller):
    text = path.read_text()
    spec = tomllib.loads(text)
    if "montecarlo" in spec:
        # Keep the scenario part only: the study table and its parameters follow it.
        text = text[: text.index("\n[montecarlo]") + 1]
    err = spec.get("object", {}).get("pose_error", {}).get("xyz", [0.0, 0.0, 0.0])
    lines = [text.rstrip(), "", "[montecarlo]", f"trials = {draws}", "seed = 4242",
             f'controllers = ["{controller}"]', "bins = 2"]
    for axis, name in ((0, "x"), (1, "y")):
        c = float(err[axis])
        lines += ["", "[[montecarlo.params]]", f'name = "pose {name} (m)"',
                  f'path = "object.pose_error.xyz[{axis}]"', 'dist = "uniform"',
                  f"min = {c - radius!r}", f"max = {c + radius!r}"]
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenarios", nargs="*", type=pathlib.Path)
    ap.add_argument("--controller", default="qp")
    ap.add_argument("--draws", type=int, default=30)
    ap.add_argument("--radius", type=float, default=5e-5, help="m (default 0.05 mm)")
    ap.add_argument("--max-spread", type=float, default=2e-3, help="m (default 2 mm)")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    if not BIN.exists():
        sys.exit(f"{BIN}: not found (run cargo build --release first)")
    files = a.scenarios or sorted((ROOT / "scenarios").glob("*.toml"))
    worst = 0.0
    print(f"{'scenario':28} {'p5 mm':>7} {'p50 mm':>7} {'p95 mm':>7} {'spread':>7} held")
    failed = False
    with tempfile.TemporaryDirectory() as tmp:
        for f in files:
            f = f.resolve()
            # Written beside the scenario so that its relative hand path still resolves.
            study = f.parent / f".sensitivity-{f.stem}.toml"
            study.write_text(study_text(f, a.draws, a.radius, a.controller))
            out = pathlib.Path(tmp) / f.stem
            try:
                r = subprocess.run([str(BIN), "montecarlo", str(study), "--jobs", str(a.jobs),
                                    "--out", str(out), "--plain"], capture_output=True, text=True)
            finally:
                study.unlink()
            if r.returncode == 2:
                print(f"{f.name:28} error: {r.stderr.strip().splitlines()[-1]}")
                failed = True
                continue
            slips, held = [], 0
            for line in (out / "trials.jsonl").read_text().splitlines():
                res = json.loads(line)["results"][0]
                slips.append(res["outcome"]["max_slip"])
                held += res["outcome"]["held"]
            p5, p50, p95 = (quantile(slips, q) for q in (0.05, 0.5, 0.95))
            spread = p95 - p5
            worst = max(worst, spread)
            bad = spread > a.max_spread
            failed |= bad
            print(f"{f.name:28} {p5*1e3:7.2f} {p50*1e3:7.2f} {p95*1e3:7.2f} {spread*1e3:7.2f}"
                  f" {held}/{len(slips)}{'  FAIL' if bad else ''}")
    print(f"worst spread {worst*1e3:.2f} mm (bound {a.max_spread*1e3:.2f} mm), "
          f"{a.draws} draws within +-{a.radius*1e3:.3f} mm, controller {a.controller}")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
