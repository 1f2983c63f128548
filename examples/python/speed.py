"""Issue 17's figures in one run: environment steps per second against the CLI's closed
loop, a Python controller's overhead per control tick, and a study's trials per minute
with a Python controller against the built-in one it equals.
python examples/python/speed.py [--rounds 3]"""
import argparse, json, os, statistics, subprocess, tempfile, time
import numpy as np
import tactile_grasp as tg
from tactile_grasp.gym import TactileGraspEnv, TactileGraspVecEnv

ap = argparse.ArgumentParser()
ap.add_argument("--rounds", type=int, default=3)
ap.add_argument("--bin", default="target/release/tactile-grasp")
a = ap.parse_args()
S = "scenarios/slip.toml"


class Hold:
    def control(self, obs):
        return np.zeros(len(obs["q"]))


rows = []
for _ in range(a.rounds):
    env = TactileGraspEnv(S)
    env.reset(seed=1)
    t, n = time.perf_counter(), 0
    while True:
        *_, term, trunc, _ = env.step(np.zeros(env.n_joints))
        n += 1
        if term or trunc:
            break
    env_sps = n / (time.perf_counter() - t)
    d = tempfile.mkdtemp()
    subprocess.run([a.bin, "scenario", S, "--controller", "open-loop", "--out", d],
                   capture_output=True)
    timing = json.load(open(os.path.join(d, "timing.json")))
    cli_sps = timing["simulated_to_wall"] / env.period  # control ticks per wall second
    r = tg.run_scenario(S, controller=Hold())
    row = dict(env_steps_per_s=env_sps, cli_ticks_per_s=cli_sps, env_vs_cli=env_sps / cli_sps,
               python_controller_us_per_tick=r.python_seconds / r.python_ticks * 1e6)
    # The vector form: 150 steps of each of its environments (within their 200-tick
    # episodes: no reset, no closing phase in the figure).
    for k in (1, 2, 8):
        v = TactileGraspVecEnv(S, k)
        v.reset(seed=0)
        steps = 150
        t = time.perf_counter()
        for _ in range(steps):
            v.step(np.zeros((k, env.n_joints)))
        row[f"vec{k}_env_steps_per_s"] = steps * k / (time.perf_counter() - t)
        v.close()
    # A study with a Python controller against the built-in one it equals (holding the
    # targets, as open-loop does), 10 trials of payload_slip.toml on 2 threads each.
    for name, ctl in (("study_builtin", "open-loop"), ("study_python", Hold())):
        t = time.perf_counter()
        tg.montecarlo("scenarios/montecarlo/payload_slip.toml", trials=10, jobs=2,
                      controllers=[ctl])
        row[f"{name}_trials_per_min"] = 10 / (time.perf_counter() - t) * 60
    row["study_python_vs_builtin"] = row["study_python_trials_per_min"] / row["study_builtin_trials_per_min"]
    rows.append(row)
    print(json.dumps({k: round(v, 2) for k, v in rows[-1].items()}), flush=True)
print("median", json.dumps({k: round(statistics.median(r[k] for r in rows), 2) for k in rows[0]}))
