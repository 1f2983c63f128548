"""Issue 18: a replay of slip.toml read back with Rerun's own reader (rerun-sdk): the
expected entities, one frame per control tick (or per physics step), and the object's
poses equal to timeseries.csv at the same ticks.

Needs a tactile-grasp binary built with the `replay` feature (TG_REPLAY_BIN, as .ci/run
sets it) and the rerun-sdk package; without them the tests are skipped."""
import csv
import json
import os
import subprocess

import numpy as np
import pytest

rr_exp = pytest.importorskip("rerun.experimental")

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SLIP = os.path.join(ROOT, "scenarios", "slip.toml")
BIN = os.environ.get("TG_REPLAY_BIN")
pytestmark = pytest.mark.skipif(not BIN, reason="TG_REPLAY_BIN (a binary built with --features replay) not set")

PADS = ["index", "middle", "ring", "thumb"]
BODIES = ["palm", "index_proximal", "index_distal", "thumb_distal"]  # bodies: moving links


def rotate(q, v):
    """v rotated by the unit quaternion q = (x, y, z, w)."""
    u, w = np.asarray(q[:3], float), float(q[3])
    v = np.asarray(v, float)
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def closing_s(run):
    """The closing phase's length, s, from the scenario as summary.json echoes it."""
    g = json.load(open(run / "summary.json"))["scenario_echo"]["grasp"]
    return g["close_time"] + g["squeeze_time"] + g["settle_time"]


def record(tmp_path, *extra):
    out = tmp_path / "run"
    subprocess.run([BIN, "scenario", SLIP, "--out", str(out), "--record", *extra],
                   check=True, capture_output=True, cwd=ROOT)
    return out


def columns(path):
    """entity path -> (time in s, {component: list of rows}) of its temporal data, and the
    static entities."""
    temporal, static = {}, set()
    for c in rr_exp.RrdReader(path).store().stream():
        e = str(c.entity_path)
        if c.is_static:
            static.add(e)
            continue
        rb = c.to_record_batch()
        t, comps = temporal.setdefault(e, ([], {}))
        t.extend(v.value / 1e9 for v in rb.column(rb.schema.names.index("time")))
        for n in rb.schema.names:
            if ":" in n:
                comps.setdefault(n, []).extend(rb.column(rb.schema.names.index(n)).to_pylist())
    return temporal, static


def test_the_replay_holds_the_trial_at_control_ticks_with_the_csv_poses(tmp_path):
    out = record(tmp_path)
    temporal, static = columns(out / "replay.rrd")
    rows = list(csv.DictReader(open(out / "timeseries.csv")))
    assert len(rows) == 200
    for b in BODIES:
        assert f"/world/hand/{b}" in temporal, b
        assert any(s.startswith(f"/world/hand/{b}/") for s in static), f"{b} has no geometry"
    assert "/world/objects/0/shape" in static and "/trial" in static
    for p in PADS:
        for e in [f"/world/contacts/true/{p}", f"/world/hand/palm/estimated/{p}", f"/taxels/{p}",
                  f"/plots/gamma_est_n/{p}", f"/plots/h_est/{p}", f"/plots/fn_est_n/{p}",
                  f"/plots/slip_detected/{p}", f"/plots/slip_true/{p}"]:
            assert e in temporal, e
        assert f"/world/hand/palm/plan/{p}" in static
    for e in ["/plots/displacement_mm", "/controller/status", "/events", "/world/contacts/points"]:
        assert e in temporal, e
    # The closing phase at 100 Hz up to t = 0, then one frame per control tick, at the
    # CSV's times, with the CSV's pose.
    t_all, comps_all = temporal["/world/objects/0"]
    t_all = np.array(t_all)
    closing = t_all <= 1e-12
    assert closing.sum() == round(closing_s(out) / 0.01)
    assert np.allclose(np.diff(t_all[closing]), 0.01)
    assert abs(t_all[closing][-1]) < 1e-9
    t = t_all[~closing]
    comps = {k: [v for v, c in zip(vs, closing) if not c] for k, vs in comps_all.items()}
    assert len(t) == 200
    assert np.allclose(t, [float(r["time_s"]) for r in rows], atol=1e-9)
    xyz = np.array([v[0] for v in comps["Transform3D:translation"]])
    quat = np.array([v[0] for v in comps["Transform3D:quaternion"]])  # x, y, z, w
    csv_xyz = np.array([[float(r[k]) for k in ("obj_x_m", "obj_y_m", "obj_z_m")] for r in rows])
    csv_q = np.array([[float(r[k]) for k in ("obj_qx", "obj_qy", "obj_qz", "obj_qw")] for r in rows])
    assert np.abs(xyz - csv_xyz).max() < 1e-6  # f32 in the recording, 7 decimals in the CSV
    assert np.abs(quat - csv_q).max() < 1e-6
    # The displacement plot is the CSV's, the payload an event at 0.2 s.
    disp = np.array([v[0] for v in temporal["/plots/displacement_mm"][1]["Scalars:scalars"]])
    assert np.allclose(disp, [float(r["slip_mm"]) for r in rows], atol=1e-6)
    assert temporal["/events"][0] == [pytest.approx(0.2)]
    # The estimated centres of pressure (palm frame) land where the CSV's CoP error says:
    # their distance from the true contact points, in the world, is pad{p}_cop_err_mm.
    palm_t, palm = temporal["/world/hand/palm"]
    assert np.allclose(np.array(palm_t)[~closing], t)
    p_xyz = np.array([v[0] for v, c in zip(palm["Transform3D:translation"], closing) if not c])
    p_q = np.array([v[0] for v, c in zip(palm["Transform3D:quaternion"], closing) if not c])
    for p, pad in enumerate(PADS):
        est = np.array([v[0] for v in temporal[f"/world/hand/palm/estimated/{pad}"][1]["Arrows3D:origins"]])
        true_at_ticks = np.array([v[0] for v, c in zip(
            temporal[f"/world/contacts/true/{pad}"][1]["Arrows3D:origins"], closing) if not c])
        world_est = np.array([rotate(q, e) for q, e in zip(p_q, est)]) + p_xyz
        dist_mm = np.linalg.norm(world_est - true_at_ticks, axis=1) * 1e3
        touching = np.array([r[f"pad{p}_contact_est"] == "1" and float(r[f"pad{p}_fn_true_n"]) > 0 for r in rows])
        assert touching.sum() > 150, pad
        err = np.array([float(r[f"pad{p}_cop_err_mm"]) for r in rows])
        assert np.abs(dist_mm[touching] - err[touching]).max() < 2e-3, pad  # f32 positions
    # Each taxel image is 8 x 8 RGB.
    assert len(temporal["/taxels/thumb"][1]["Image:buffer"]) == 200
    assert all(len(b[0]) == 8 * 8 * 3 for b in temporal["/taxels/thumb"][1]["Image:buffer"])


def test_physics_rate_keeps_a_frame_per_step(tmp_path):
    out = record(tmp_path, "--record-rate", "physics")
    temporal, _ = columns(out / "replay.rrd")
    t = np.array(temporal["/world/hand/index_distal"][0])
    assert len(t) == round(closing_s(out) / 0.001) + 2000 and np.allclose(np.diff(t), 0.001)
    assert (t > 1e-12).sum() == 2000
    assert len(temporal["/plots/displacement_mm"][0]) == 200
