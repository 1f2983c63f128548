"""Run a scenario from Python and look at its friction margins (the README's example).
python examples/python/run_scenario.py  (from the repository's root)"""
import tactile_grasp as tg

r = tg.run_scenario("scenarios/slip.toml")
print(r.outcome["result"], f"{r.outcome['max_slip_mm']:.2f} mm", "passed" if r.passed else "failed")
ts = r.timeseries
print("taxels", r.taxels.shape, "peak pressure", float(r.taxels.max()), "Pa")
try:
    import matplotlib.pyplot as plt
    for p in range(4):
        plt.plot(ts["time_s"], ts[f"pad{p}_gamma_est_n"], label=f"pad {p}")
    plt.xlabel("time (s)"); plt.ylabel("estimated friction margin (N)"); plt.legend()
    plt.savefig("margins_from_python.png")
except ImportError:
    print("(matplotlib not installed: no plot)")
