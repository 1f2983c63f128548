"""A controller written in Python: the built-in `grip` in numpy, run on slip.toml and
compared with the Rust one (they agree bit for bit).
python examples/python/python_controller.py"""
import numpy as np
import tactile_grasp as tg


class Grip:
    """Squeeze every planned pad along its normal while a slip indicator is high."""

    def control(self, obs):
        c = obs["config"]
        n = len(obs["q"])
        if not any(a and h > -c["trigger"] for a, h in zip(obs["active"], obs["h"])):
            return np.zeros(n)
        dq = np.zeros(n)
        for p, active in enumerate(obs["active"]):
            if active:
                J = obs["jc"][p]  # 3 x n contact Jacobian at the centre of pressure
                v = np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), obs["normal"][p] * c["grip_step"])
                dq += J.T @ v
        return np.clip(dq, obs["lo"], obs["hi"])


py = tg.run_scenario("scenarios/slip.toml", controller=Grip())
rust = tg.run_scenario("scenarios/slip.toml", controller="grip")
for name, r in [("python", py), ("rust", rust)]:
    print(f"{name:6s} {r.outcome['result']} {r.outcome['max_slip_mm']:.4f} mm")
assert py.outcome["max_slip_mm"] == rust.outcome["max_slip_mm"]

# The same controller in a study, paired with the built-in ones on the same draws (a
# fresh copy of Grip() for every trial).
import time

study = "scenarios/montecarlo/payload_slip.toml"
t = time.perf_counter()
m = tg.montecarlo(study, trials=10, jobs=2, controllers=["grip", "qp", Grip()])
wall = time.perf_counter() - t
for c in m["summary"]["controllers"]:
    print(f"{c['controller']:6s} {c['successes']}/{c['trials']} successes")
same = all(t["results"][0]["outcome"] == t["results"][2]["outcome"]
           for t in m["trials"] if "invalid" not in t)
print(f"Grip() scores what grip scores on every trial: {same} ({wall:.1f} s)")
assert same
