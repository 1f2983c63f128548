"""pytest tests of the Python module (issue 17): run from the repository's root after
`pip install ./python`:  python -m pytest python/tests"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import tactile_grasp as tg

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SLIP = os.path.join(ROOT, "scenarios", "slip.toml")
BIN = os.environ.get("TG_BIN", os.path.join(ROOT, "target", "release", "tactile-grasp"))


def test_run_scenario_gives_the_outcome_series_and_taxels():
    r = tg.run_scenario(SLIP)
    assert r.passed and r.outcome["result"] == "held"
    ts = r.timeseries
    n = len(ts["time_s"])
    assert n == 200 and ts["time_s"].dtype == np.float64
    assert len(ts["status"]) == n and "hold" in ts["status"]
    # The four pads' 8 x 8 maps, every control tick, in Pa.
    assert r.taxels.shape == (n, 4, 8, 8) and r.taxels.dtype == np.float32
    # A pad's pressure map integrates to about its true normal force (taxel area
    # pitch^2 is not exposed here: compare the time courses instead).
    total = r.taxels[:, 0].sum(axis=(1, 2))
    fn = ts["pad0_fn_true_n"]
    assert np.corrcoef(total, fn)[0, 1] > 0.99
    assert [c["name"] for c in r.checks] == [c["name"] for c in r.summary["checks"]]
    # The four-finger hand's pads are 3-axis: their tangential tractions too, and the
    # tractions of a pad sum (times the taxel area, the same for every taxel of a pad) to
    # its shear estimate's direction's time course.
    assert r.shear.shape == (n, 4, 8, 8, 3) and r.shear.dtype == np.float32
    traction = np.linalg.norm(r.shear[:, 0].sum(axis=(1, 2)), axis=1)
    assert np.corrcoef(traction, ts["pad0_shear_est_n"])[0, 1] > 0.95


def test_run_scenario_equals_the_cli_bit_for_bit(tmp_path):
    out = tmp_path / "cli"
    subprocess.run([BIN, "scenario", SLIP, "--out", str(out)], check=True, capture_output=True)
    r = tg.run_scenario(SLIP, out=tmp_path / "py")
    for f in ["summary.json", "timeseries.csv"]:
        assert (out / f).read_bytes() == (tmp_path / "py" / f).read_bytes(), f
    assert json.loads((out / "summary.json").read_text()) == r.summary
    # The arrays are the CSV's columns.
    head = (out / "timeseries.csv").read_text().splitlines()
    col = head[0].split(",").index("slip_mm")
    csv_slip = np.array([float(l.split(",")[col]) for l in head[1:]])
    assert np.array_equal(csv_slip, r.timeseries["slip_mm"])


def test_controller_seed_and_quality_options():
    a = tg.run_scenario(SLIP, controller="open-loop", seed=3, quality=True)
    assert a.summary["controller"] == "open-loop" and a.summary["seed"] == 3
    eps = a.timeseries["epsilon_true"]
    assert eps.shape == a.timeseries["time_s"].shape and np.nanmax(eps) <= 1.0
    with pytest.raises(tg.ScenarioError, match="unknown controller 'pid'"):
        tg.run_scenario(SLIP, controller="pid")


def test_montecarlo_returns_the_summary_and_records(tmp_path):
    study = os.path.join(ROOT, "tests", "fixtures", "montecarlo", "tiny.toml")
    m = tg.montecarlo(study, trials=4, jobs=2, out=tmp_path / "mc")
    assert m["summary"]["trials_done"] == 4 and len(m["trials"]) == 4
    assert [t["trial"] for t in m["trials"]] == [0, 1, 2, 3]
    # Same seed, any thread count: the same records.
    m1 = tg.montecarlo(study, trials=4, jobs=1)
    assert m1["trials"] == m["trials"]
    cli = tmp_path / "cli"
    subprocess.run([BIN, "montecarlo", study, "--trials", "4", "--jobs", "2", "--out", str(cli)],
                   check=True, capture_output=True)
    assert (cli / "trials.jsonl").read_bytes() == (tmp_path / "mc" / "trials.jsonl").read_bytes()
    with pytest.raises(tg.StudyError, match="trials"):
        tg.montecarlo(study, trials=0)


def test_load_hand_and_validate():
    h = tg.load_hand(os.path.join(ROOT, "assets", "hands", "leap", "hand.toml"))
    assert h["format"] == "mjcf" and len(h["joints"]) == 16
    assert [p["name"] for p in h["pads"]] == ["index", "middle", "ring", "thumb"]
    assert all(j["stiffness"] == 3.0 for j in h["joints"])
    assert tg.validate(SLIP) == []


def test_bad_input_raises_the_cli_message(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(open(SLIP).read().replace("duration = 2.0", "duration = -1.0"))
    cli = subprocess.run([BIN, "validate", str(bad)], capture_output=True, text=True)
    assert cli.returncode == 2
    line = [l for l in cli.stderr.splitlines() if l.startswith("error")][0]
    with pytest.raises(tg.ScenarioError) as e:
        tg.validate(bad)
    assert str(e.value) in line and "duration" in str(e.value)
    with pytest.raises(tg.HandError, match="cannot read file"):
        tg.load_hand(tmp_path / "missing.toml")
    assert issubclass(tg.HandError, tg.TactileGraspError) and issubclass(tg.TactileGraspError, ValueError)


class PyGrip:
    """The built-in `grip` controller written in Python, from the observation alone."""

    def __init__(self):
        self.calls = 0

    def control(self, obs):
        self.calls += 1
        assert "truth" not in obs and "object_pose" not in obs
        c = obs["config"]
        n = len(obs["q"])
        if not any(a and h > -c["trigger"] for a, h in zip(obs["active"], obs["h"])):
            return np.zeros(n)
        dq = np.zeros(n)
        for p, active in enumerate(obs["active"]):
            if active:
                J = obs["jc"][p]
                v = np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), obs["normal"][p] * c["grip_step"])
                dq += J.T @ v
        return np.clip(dq, obs["lo"], obs["hi"])


def test_a_python_controller_reproduces_the_built_in_grip():
    ctl = PyGrip()
    py = tg.run_scenario(SLIP, controller=ctl)
    rust = tg.run_scenario(SLIP, controller="grip")
    assert ctl.calls == 200
    assert py.summary["controller"] == "python"
    for k in ["result", "max_slip_mm", "max_contact_slip_mm", "controller_statuses"]:
        assert py.outcome[k] == rust.outcome[k], k
    assert np.array_equal(py.timeseries["slip_mm"], rust.timeseries["slip_mm"])
    assert np.array_equal(py.taxels, rust.taxels)


def test_a_failing_python_controller_raises_after_the_run():
    class Boom:
        def control(self, obs):
            raise KeyError("no such thing")

    with pytest.raises(KeyError, match="no such thing"):
        tg.run_scenario(SLIP, controller=Boom())

    class Short:
        def control(self, obs):
            return [0.0, 0.0]

    with pytest.raises(tg.RunError, match="returned 2 values"):
        tg.run_scenario(SLIP, controller=Short())
    with pytest.raises(tg.ScenarioError, match="control"):
        tg.run_scenario(SLIP, controller=42)


def test_python_controllers_in_a_study_pair_with_the_built_in_ones():
    study = os.path.join(ROOT, "tests", "fixtures", "montecarlo", "tiny.toml")

    class NamedGrip(PyGrip):
        name = "grip-py"

    proto = PyGrip()
    ctls = ["grip", proto, NamedGrip]
    m = tg.montecarlo(study, trials=5, seed=5, jobs=2, controllers=ctls)
    assert proto.calls == 0  # every trial ran its own copy
    names = [c["controller"] for c in m["summary"]["controllers"]]
    assert names == ["grip", "PyGrip", "grip-py"]
    valid = [t for t in m["trials"] if "invalid" not in t]
    assert len(valid) >= 3
    for t in valid:
        g, a, b = t["results"]
        assert g["outcome"] is not None, g
        # The Python port scores exactly what the built-in grip scores, trial by trial.
        for r in (a, b):
            assert {k: v for k, v in r.items() if k != "controller"} == {
                k: v for k, v in g.items() if k != "controller"}
    # Any thread count: the same records.
    assert tg.montecarlo(study, trials=5, seed=5, jobs=1, controllers=ctls)["trials"] == m["trials"]

    class Boom:
        def control(self, obs):
            raise KeyError("no such thing")

    m = tg.montecarlo(study, trials=3, seed=5, jobs=2, controllers=["open-loop", Boom()])
    for t in m["trials"]:
        if "invalid" not in t:
            ol, boom = t["results"]
            assert ol["outcome"] is not None
            assert boom["success"] is False and boom["outcome"] is None
            assert "the controller failed: KeyError: 'no such thing'" in boom["error"]

    class Qp(PyGrip):
        name = "qp"

    with pytest.raises(tg.StudyError, match=r"controllers\.1: controller name 'qp'"):
        tg.montecarlo(study, trials=1, controllers=["grip", Qp()])
    with pytest.raises(tg.StudyError, match=r"controllers\.0: expected a controller name"):
        tg.montecarlo(study, trials=1, controllers=[42])
    with pytest.raises(tg.StudyError, match="listed twice"):
        tg.montecarlo(study, trials=1, controllers=[PyGrip(), PyGrip()])


def test_a_trial_stepped_from_python_equals_the_same_controller_run_by_run_scenario():
    t = tg.Trial(SLIP)
    ctl, ticks = PyGrip(), 0
    assert not t.done and t.summary is None
    assert not {"truth", "object_pose", "displacement", "true_margin"} & set(t.obs)
    while not t.done:
        t.step(ctl.control(t.obs))
        ticks += 1
    assert t.obs is None and ticks == 200
    ref = tg.run_scenario(SLIP, controller=PyGrip())
    for k in ["result", "max_slip_mm", "max_contact_slip_mm", "controller_statuses"]:
        assert t.summary["outcome"][k] == ref.outcome[k], k
    with pytest.raises(tg.RunError, match="ended"):
        t.step(np.zeros(12))


def test_a_diverging_world_is_an_outcome_without_a_backtrace(tmp_path):
    # Regression, the clamp-backtrace defect: with two substeps a diverging hand's NaN
    # reaches f32::clamp inside Rapier's step; the module reports the divergence and must
    # not print the caught panic (the module installs the CLI's quiet hook).
    text = open(os.path.join(ROOT, "scenarios", "three_finger.toml")).read()
    text = text.replace(
        "../assets/hands/three_finger/hand.toml",
        os.path.join(ROOT, "tests", "fixtures", "diverging_hand", "hand.toml"),
    ).replace("[hand]", "[world]\ndt = 0.002\nsolver_iterations = 2\n\n[hand]", 1)
    p = tmp_path / "d.toml"
    p.write_text(text)
    code = (
        "import tactile_grasp as tg, sys\n"
        f"r = tg.run_scenario({str(p)!r})\n"
        "print(r.outcome['result'], r.outcome['diverged'])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["diverged", "True"], out.stdout
    assert "panicked" not in out.stderr, out.stderr
