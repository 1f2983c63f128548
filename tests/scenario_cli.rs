//! Issue 5 (first part): the scenario file, `scenario` and `validate` through the binary.

use crate::common::tg;
use std::path::{Path, PathBuf};

fn tmp() -> PathBuf {
    crate::common::tmp_dir("sc")
}

/// The default scenario with one edit, written where its relative paths still resolve.
fn variant(edit: impl Fn(&str) -> String) -> PathBuf {
    let text = std::fs::read_to_string("scenarios/slip.toml").unwrap();
    let dir = tmp();
    let hand = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/four_finger/hand.toml");
    let text = text.replace(
        "../assets/hands/four_finger/hand.toml",
        &hand.display().to_string(),
    );
    let p = dir.join("s.toml");
    std::fs::write(&p, edit(&text)).unwrap();
    p
}

fn bad(p: &Path) -> String {
    let (code, out, err) = tg(&["validate", p.to_str().unwrap()]);
    assert_eq!(code, 2, "{out}{err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    lines[0].to_string()
}

#[test]
fn the_default_scenario_passes_and_a_bare_name_is_found_in_scenarios() {
    let out_dir = tmp().join("run");
    let (code, out, err) = tg(&["scenario", "slip.toml", "--out", out_dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("PASS"), "{out}");
    for f in ["summary.json", "timing.json", "timeseries.csv"] {
        assert!(out_dir.join(f).is_file(), "{f}");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["passed"], true);
    assert_eq!(s["controller"], "qp");
    assert!(s["outcome"]["max_slip_mm"].as_f64().unwrap() <= 5.0);
    let csv = std::fs::read_to_string(out_dir.join("timeseries.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 201, "header + one row per control tick");
    assert_eq!(rows[0].split(',').count(), rows[1].split(',').count());
    // taxels.npy: ticks x pads x taxels, float32 pressures, readable by an npy reader.
    let bytes = std::fs::read(out_dir.join("taxels.npy")).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    assert_eq!(npy.shape(), &[200, 4, 64]);
    let data: Vec<f32> = npy.into_vec().unwrap();
    assert!(data.iter().all(|v| v.is_finite() && *v >= 0.0));
    // Every pad is pressed at the last tick (the cube is held).
    let last = &data[199 * 256..];
    for p in 0..4 {
        assert!(
            last[p * 64..(p + 1) * 64].iter().any(|v| *v > 0.0),
            "pad {p} reads nothing"
        );
    }
}

#[test]
fn expectations_that_fail_exit_1() {
    let (code, out, err) = tg(&[
        "scenario",
        "slip.toml",
        "--controller",
        "open-loop",
        "--out",
        tmp().to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(out.contains("FAIL"), "{out}");
}

#[test]
fn the_same_scenario_twice_gives_byte_identical_outputs() {
    let (a, b) = (tmp(), tmp());
    for d in [&a, &b] {
        let (code, out, err) = tg(&[
            "scenario",
            "slip.toml",
            "--controller",
            "gradient",
            "--out",
            d.to_str().unwrap(),
        ]);
        assert!(code == 0 || code == 1, "{out}{err}");
    }
    for f in ["summary.json", "timeseries.csv"] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs between runs");
    }
}

#[test]
fn malformed_toml_points_at_line_and_column() {
    let p = variant(|t| t.replace("duration = 2.0", "duration = = 2.0"));
    let e = bad(&p);
    // The line is found independently: where the shipped file has the key.
    let src = std::fs::read_to_string("scenarios/slip.toml").unwrap();
    let line = 1 + src
        .lines()
        .position(|l| l.starts_with("duration = 2.0"))
        .unwrap();
    assert!(e.contains(&format!("s.toml:{line}:12:")), "{e}");
}

#[test]
fn an_unknown_key_suggests_the_nearest_valid_one() {
    let p = variant(|t| t.replace("solver_iterations = 1", "solver_iteratons = 1"));
    let e = bad(&p);
    assert!(
        e.contains("solver_iteratons") && e.contains("did you mean `solver_iterations`"),
        "{e}"
    );
}

#[test]
fn wrong_types_and_out_of_range_values_are_named_with_their_place() {
    for (from, to, needle) in [
        ("mass = 0.1", "mass = \"heavy\"", "s.toml:"),
        ("dt = 0.001", "dt = 0.0", "world.dt"),
        ("dt = 0.001", "dt = -0.001", "world.dt"),
        ("mass = 0.1", "mass = -0.1", "object.mass"),
        ("friction = 0.8", "friction = -0.2", "object.friction"),
        ("time = 0.2", "time = 5.0", "perturbations.0.time"),
    ] {
        let p = variant(|t| t.replacen(from, to, 1));
        let e = bad(&p);
        assert!(e.contains(needle), "{to}: {e}");
        if needle != "s.toml:" {
            // The place is a line:col of the file.
            let after = e.split("s.toml:").nth(1).unwrap();
            assert!(
                after.split(':').next().unwrap().parse::<usize>().is_ok(),
                "{e}"
            );
        }
    }
}

#[test]
fn missing_assets_and_unknown_names_exit_2() {
    let p = variant(|t| t.replace("file = \"", "file = \"/no/such/"));
    let e = bad(&p);
    assert!(e.contains("/no/such/"), "{e}");
    let p = variant(|t| t.replace("name = \"qp\"", "name = \"pid\""));
    let e = bad(&p);
    let line = std::fs::read_to_string(&p)
        .unwrap()
        .lines()
        .position(|l| l.contains("name = \"pid\""))
        .unwrap()
        + 1;
    assert!(
        e.contains(&format!(":{line}:")) && e.contains("unknown controller 'pid'"),
        "{e}"
    );
    let p = variant(|t| t.replace("pose = \"pinch_cube50\"", "pose = \"fist\""));
    let e = bad(&p);
    assert!(e.contains("grasp.pose") && e.contains("'fist'"), "{e}");
    let (code, _, err) = tg(&["scenario", "no_such_scenario.toml"]);
    assert_eq!(code, 2, "{err}");
    let (code, _, err) = tg(&["scenario", "slip.toml", "--controller", "pid"]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn an_unwritable_output_directory_exits_2_before_running() {
    let blocker = tmp().join("file");
    std::fs::write(&blocker, b"x").unwrap();
    let out = blocker.join("run");
    let (code, _, err) = tg(&["scenario", "slip.toml", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("cannot write"), "{err}");
    assert!(!out.join("summary.json").exists());
}

#[test]
fn check_runs_scenarios_in_parallel_and_writes_junit() {
    let out = tmp();
    let junit = out.join("check.xml");
    let (code, stdout, err) = tg(&[
        "check",
        "scenarios/three_finger.toml",
        "scenarios/pull_out.toml",
        "--junit",
        junit.to_str().unwrap(),
        "--out",
        out.join("runs").to_str().unwrap(),
        "--jobs",
        "2",
    ]);
    assert_eq!(code, 0, "{stdout}{err}");
    assert!(stdout.contains("2 passed, 0 failed"), "{stdout}");
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(
        xml.contains("tests=\"2\" failures=\"0\" errors=\"0\"") && xml.contains("pull_out.toml"),
        "{xml}"
    );
    assert!(out.join("runs/three_finger/summary.json").is_file());
}

#[test]
fn check_refuses_to_run_when_one_file_is_bad() {
    let dir = tmp();
    std::fs::copy("scenarios/three_finger.toml", dir.join("a.toml")).unwrap();
    let text = std::fs::read_to_string(dir.join("a.toml"))
        .unwrap()
        .replace(
            "../assets",
            &format!("{}/assets", env!("CARGO_MANIFEST_DIR")),
        );
    std::fs::write(dir.join("a.toml"), &text).unwrap();
    std::fs::write(
        dir.join("b.toml"),
        text.replace("duration = 1.5", "duration = -1.0"),
    )
    .unwrap();
    let (code, stdout, err) = tg(&[
        "check",
        dir.to_str().unwrap(),
        "--out",
        tmp().to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stdout}{err}");
    assert!(err.contains("b.toml") && err.contains("duration"), "{err}");
    assert!(!stdout.contains("passed"), "nothing ran: {stdout}");
}

#[test]
fn convergence_and_late_margin_expectations_can_pass_and_fail() {
    let only = |ctrl: &str, expect: &str| {
        variant(|t| {
            let head = t
                .split("[expect]")
                .next()
                .unwrap()
                .replace("name = \"qp\"", &format!("name = \"{ctrl}\""));
            format!("{head}[expect]\n{expect}\n")
        })
    };
    let run = |p: &Path| {
        tg(&[
            "scenario",
            p.to_str().unwrap(),
            "--out",
            tmp().to_str().unwrap(),
        ])
        .0
    };
    // The open loop never refines: converged at once (here with a zero payload, so that it
    // also keeps the cube). The lesson's QP keeps refining after the payload: not
    // converged; the force-level qp catches it and converges within 0.5 s.
    let no_payload = variant(|t| {
        let head = t
            .split("[expect]")
            .next()
            .unwrap()
            .replace("name = \"qp\"", "name = \"open-loop\"");
        format!(
            "{}[expect]\nconverged_within = 0.5\n",
            head.replace("mass = 0.2", "mass = 0.0")
        )
    });
    assert_eq!(run(&no_payload), 0);
    assert_eq!(run(&only("qp-lesson", "converged_within = 0.5")), 1);
    assert_eq!(run(&only("qp", "converged_within = 0.5")), 0);
    // Before the payload the pinch has about 0.15 N of margin; after it, the lesson's QP
    // grasp sits on the cone at times.
    assert_eq!(
        run(&only(
            "qp-lesson",
            "min_margin_after = { time = 0.0, margin = 0.1 }"
        )),
        1
    );
    assert_eq!(run(&only("open-loop", "held = false")), 0);
}

#[test]
fn the_run_directory_has_readable_png_plots() {
    let out = tmp();
    let (code, _, err) = tg(&["scenario", "slip.toml", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("plots not written"), "{err}");
    for f in ["margins.png", "forces.png", "taxels.png"] {
        let bytes = std::fs::read(out.join(f)).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{f} is a PNG");
        assert!(bytes.len() > 10_000, "{f} has content");
    }
}

#[test]
fn slip_detection_expectations_must_be_fractions_and_finite() {
    for (bad_value, key) in [
        ("{ recall = 1.5 }", "recall"),
        ("{ precision = -0.1 }", "precision"),
        ("{ median_delay = nan }", "median_delay"),
        ("{ recal = 0.9 }", "recal"),
    ] {
        let p = variant(|t| {
            t.replacen(
                "held = true",
                &format!("held = true\nslip_detection = {bad_value}"),
                1,
            )
        });
        let e = bad(&p);
        assert!(e.contains(key), "{e}");
        // The line after `held = true` in slip.toml's [expect].
        let src = std::fs::read_to_string("scenarios/slip.toml").unwrap();
        let line = 2 + src.lines().position(|l| l == "held = true").unwrap();
        assert!(e.contains(&format!("s.toml:{line}:")), "{e}");
    }
}

#[test]
fn a_sensor_preset_loads_its_figures_and_given_fields_override_them() {
    use tactile_grasp::tactile::SensorPreset;
    let load = |sensor: &str| {
        let p = variant(|t| t.replacen("[grasp]", &format!("[sensor]\n{sensor}\n\n[grasp]"), 1));
        tactile_grasp::scenario::load(&p).unwrap()
    };
    let s = load("preset = \"magnetic_3axis\"");
    let dt = s.spec.world.dt;
    assert_eq!(dt, 0.001);
    assert_eq!(
        s.spec.sensor_model().unwrap(),
        SensorPreset::Magnetic3axis.model(dt).unwrap()
    );
    assert_eq!(s.spec.sensor.three_axis(), Some(true));
    let s = load("preset = \"capacitive_fingertip\"\nnoise_std = 0.0\nadc_bits = 0");
    let m = s.spec.sensor_model().unwrap();
    assert_eq!(m.noise_std, 0.0);
    assert_eq!(m.adc_bits, None);
    assert_eq!(m.rate_divisor, 20, "the preset's 50 Hz at dt = 1 ms");
    assert_eq!(s.spec.sensor.three_axis(), Some(false));
    // A rate in Hz replaces the preset's; a rate off the step grid, or two rates, are errors.
    let s = load("preset = \"capacitive_fingertip\"\nrate_hz = 25.0");
    assert_eq!(s.spec.sensor_model().unwrap().rate_divisor, 40);
    let p = variant(|t| t.replacen("[grasp]", "[sensor]\nrate_hz = 300.0\n\n[grasp]", 1));
    // (300 Hz is 3.33 steps of 1 ms.)
    let e = bad(&p);
    assert!(
        e.contains("sensor.rate_hz") && e.contains("whole number of physics steps"),
        "{e}"
    );
    let p = variant(|t| {
        t.replacen(
            "[grasp]",
            "[sensor]\nrate_hz = 100.0\nrate_divisor = 5\n\n[grasp]",
            1,
        )
    });
    let e = bad(&p);
    assert!(
        e.contains("sensor.rate_hz") && e.contains("not both"),
        "{e}"
    );
    // The control rate, likewise: 100 Hz whatever the dt, unless given.
    let s = load("");
    assert_eq!(s.spec.controller_config().unwrap().rate_divisor, 10);
    let at_2ms = variant(|t| t.replace("dt = 0.001", "dt = 0.002"));
    let s = tactile_grasp::scenario::load(&at_2ms).unwrap();
    assert_eq!(s.spec.controller_config().unwrap().rate_divisor, 5);
    assert_eq!(
        s.spec.sensor_model().unwrap().rate_divisor,
        1,
        "the ideal sensor samples every step"
    );
    let p = variant(|t| t.replace("name = \"qp\"", "name = \"qp\"\nrate_hz = 30.0"));
    let e = bad(&p);
    assert!(
        e.contains("controller.rate_hz") && e.contains("got 30 Hz"),
        "{e}"
    );
    let p = variant(|t| t.replacen("[grasp]", "[sensor]\npreset = \"biotac\"\n\n[grasp]", 1));
    let e = bad(&p);
    assert!(e.contains("biotac") && e.contains("magnetic_3axis"), "{e}");
}

/// Regression, the misspelt-pad defect: a `sensor_fault` naming a pad the hand does not
/// have applied the fault to every pad (the name resolved to "none", which meant all). It
/// is now bad input: exit 2, one line naming the key and the hand's pads, for `validate`
/// and for `scenario` before anything runs.
#[test]
fn a_sensor_fault_on_a_pad_the_hand_does_not_have_is_bad_input() {
    let p = variant(|t| {
        t.replace(
            "[expect]",
            "[[perturbations]]\ntype = \"sensor_fault\"\ntime = 0.3\npad = \"thumbb\"\nnoise_std = 3000.0\n\n[expect]",
        )
    });
    let line = bad(&p);
    assert!(
        line.contains("perturbations.1.pad")
            && line.contains("'thumbb'")
            && line.contains("index, middle, ring, thumb"),
        "{line}"
    );
    let (code, out, err) = tg(&[
        "scenario",
        p.to_str().unwrap(),
        "--out",
        tmp().to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{out}{err}");
    assert!(
        !out.contains("PASS") && !out.contains("FAIL"),
        "nothing ran: {out}"
    );
    // The pad spelt right runs.
    let good = variant(|t| {
        t.replace(
            "[expect]",
            "[[perturbations]]\ntype = \"sensor_fault\"\ntime = 0.3\npad = \"thumb\"\nnoise_std = 3000.0\n\n[expect]",
        )
    });
    let (code, _, err) = tg(&["validate", good.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
}

// Issue 14, part 7: bounds on every input, so that what validates also runs.

#[test]
fn absurd_magnitudes_and_run_lengths_are_bad_input_at_their_key() {
    for (edit, key) in [
        (
            ("size = [0.05, 0.05, 0.05]", "size = [1e30, 0.05, 0.05]"),
            "object.shape.size",
        ),
        (("mass = 0.1\n", "mass = 1e30\n"), "object.mass"),
        (("mass = 0.2\n", "mass = 1e30\n"), "perturbations.0.mass"),
        (("dt = 0.001", "dt = 1e-9"), "world.dt"),
        (
            ("solver_iterations = 1 ", "solver_iterations = 1000 "),
            "world.solver_iterations",
        ),
        (
            ("pgs_iterations = 4 ", "pgs_iterations = 1000 "),
            "world.pgs_iterations",
        ),
        (
            ("[world]\n", "[world]\ngravity = [0.0, 0.0, -1e30]\n"),
            "world.gravity",
        ),
        (
            ("[world]\n", "[world]\nmass_matrix_tolerance = 0.5\n"),
            "world.mass_matrix_tolerance",
        ),
        (
            ("[world]\n", "[world]\nmass_matrix_tolerance = -1e-3\n"),
            "world.mass_matrix_tolerance",
        ),
    ] {
        let p = variant(|t| t.replacen(edit.0, edit.1, 1));
        let e = bad(&p);
        assert!(e.contains(key), "{edit:?}: {e}");
    }
    // A long trial at a small step exceeds the budget of physics steps.
    let p = variant(|t| {
        t.replace("duration = 2.0", "duration = 3600.0")
            .replace("dt = 0.001", "dt = 0.0001")
    });
    let e = bad(&p);
    assert!(e.contains("world.dt") && e.contains("budget"), "{e}");
    // Forces, torques and impulses.
    for (kind, body, key) in [
        (
            "force",
            "start = 0.1\nend = 0.2\nforce = [1e30, 0.0, 0.0]",
            "force",
        ),
        (
            "impulse",
            "time = 0.1\nimpulse = [0.0, 1e30, 0.0]",
            "impulse",
        ),
        (
            "torque",
            "start = 0.1\nend = 0.2\ntorque = [0.0, 0.0, 1e30]",
            "torque",
        ),
    ] {
        let p = variant(|t| format!("{t}\n[[perturbations]]\ntype = \"{kind}\"\n{body}\n"));
        let e = bad(&p);
        assert!(
            e.contains(&format!("perturbations.1.{key}")) && e.contains("1e30"),
            "{e}"
        );
    }
}

#[test]
fn grasp_joints_beyond_their_limits_are_bad_input() {
    let p = variant(|t| t.replace("pose = \"pinch_cube50\"", "joints = { index_mcp = 40.0 }"));
    let e = bad(&p);
    assert!(
        e.contains("grasp.joints.index_mcp") && e.contains("outside the joint limits"),
        "{e}"
    );
}

#[test]
fn a_negative_seed_is_a_range_error_not_a_flag() {
    let (code, _, err) = tg(&["scenario", "slip.toml", "--seed", "-1"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--seed") && err.contains("0..=18446744073709551615"),
        "{err}"
    );
}

/// Also the regression of the clamp-backtrace defect: with two substeps the NaN state of
/// the first reached `f32::clamp` in Rapier's motor constraint within the same step. The
/// panic, located in `core`, was caught as a divergence, but the CLI's panic hook, which
/// recognised engine panics by their file, printed its message and backtrace.
#[test]
fn a_diverging_hand_is_reported_diverged_and_never_passes() {
    for world in ["", "[world]\ndt = 0.002\nsolver_iterations = 2\n\n"] {
        diverging_hand_run(world);
    }
}

fn diverging_hand_run(world: &str) {
    let text = std::fs::read_to_string("scenarios/three_finger.toml")
        .unwrap()
        .replace(
            "../assets/hands/three_finger/hand.toml",
            &Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/fixtures/diverging_hand/hand.toml")
                .display()
                .to_string(),
        )
        .replace("held = true", "held = false")
        .replacen("[hand]", &format!("{world}[hand]"), 1);
    let dir = tmp();
    let p = dir.join("d.toml");
    std::fs::write(&p, text).unwrap();
    let out = dir.join("run");
    let (code, stdout, err) = tg(&[
        "scenario",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stdout}{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        stdout.contains("DIVERGED") && stdout.contains("[FAIL] physics"),
        "{stdout}"
    );
    assert!(!stdout.contains("x real time"), "{stdout}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["passed"], false);
    assert_eq!(s["outcome"]["diverged"], true);
}

/// Runs `p` and interrupts it after `ms`: (exit code, stderr, summary.json, rows of
/// timeseries.csv).
fn interrupted_run(p: &Path, ms: u64) -> (Option<i32>, String, serde_json::Value, u64) {
    let out = tmp().join("run");
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_tactile-grasp"))
        .args([
            "scenario",
            p.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(ms));
    // SAFETY: signalling our own child process.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    (o.status.code(), err, s, csv.lines().count() as u64 - 1)
}

#[test]
fn ctrl_c_writes_what_ran_marked_incomplete() {
    // In the main phase (a 600 s trial).
    let p = variant(|t| t.replace("duration = 2.0", "duration = 600.0"));
    let (code, err, s, rows) = interrupted_run(&p, 1500);
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("marked incomplete"), "{err}");
    assert_eq!(s["incomplete"], true);
    let ticks = s["outcome"]["control_ticks"].as_u64().unwrap();
    // Stopped early (a loaded machine may still have been closing the hand: 0 ticks).
    assert!(ticks < 60_000, "{ticks}");
    assert_eq!(rows, ticks);
    // In the closing phase (two minutes of closing at 1 ms: never over in 1.5 s).
    let p = variant(|t| {
        t.replace(
            "pose = \"pinch_cube50\"",
            "pose = \"pinch_cube50\"\nclose_time = 60.0\nsqueeze_time = 60.0",
        )
    });
    let (code, err, s, rows) = interrupted_run(&p, 1500);
    assert_eq!(code, Some(130), "{err}");
    assert_eq!(s["incomplete"], true);
    assert_eq!(s["outcome"]["control_ticks"], 0);
    assert_eq!(rows, 0);
}

#[test]
fn validate_prints_the_loaders_warnings() {
    let (code, out, err) = tg(&["validate", "scenarios/allegro.toml"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(
        err.lines()
            .any(|l| l.starts_with("warning:") && l.contains("no <inertial>")),
        "{err}"
    );
    assert!(out.contains("ok"), "{out}");
}

#[test]
fn a_device_named_as_the_object_mesh_is_refused_at_once() {
    let p = variant(|t| {
        t.replace(
            "shape = { type = \"box\", size = [0.05, 0.05, 0.05] }",
            "shape = { type = \"mesh\", file = \"/dev/zero\" }",
        )
    });
    let e = bad(&p);
    assert!(
        e.contains("object.shape.file") && e.contains("not a regular file"),
        "{e}"
    );
}

#[test]
fn a_squeeze_force_is_a_force_in_range_on_pads_the_hand_has() {
    let p = variant(|t| {
        t.replace(
            "pose = \"pinch_cube50\"",
            "pose = \"pinch_cube50\"\nsqueeze_force = 80.0",
        )
    });
    let e = bad(&p);
    assert!(
        e.contains("grasp.squeeze_force") && e.contains("(0, 50] N"),
        "{e}"
    );
    let p = variant(|t| {
        t.replace(
            "pose = \"pinch_cube50\"",
            "pose = \"pinch_cube50\"\nsqueeze_force = { pinky = 1.0 }",
        )
    });
    let e = bad(&p);
    assert!(
        e.contains("grasp.squeeze_force.pinky") && e.contains("thumb"),
        "{e}"
    );
    let p = variant(|t| {
        t.replace(
            "pose = \"pinch_cube50\"",
            "pose = \"pinch_cube50\"\nsqueeze = 0.002\nsqueeze_force = 1.0",
        )
    });
    let e = bad(&p);
    assert!(e.contains("not both"), "{e}");
}

/// Issue 15 part 6: `scenario --quality` adds each tick's ε (estimated and true contacts)
/// to timeseries.csv; its last row is the end-of-trial figure summary.json reports, and
/// every other column is the run without the flag, byte for byte.
#[test]
fn quality_per_tick_ends_at_the_trial_figure_and_changes_nothing_else() {
    let dir = tmp();
    let (plain, with) = (dir.join("plain"), dir.join("quality"));
    for (out, extra) in [(&plain, None), (&with, Some("--quality"))] {
        let mut args = vec!["scenario", "slip.toml", "--out", out.to_str().unwrap()];
        args.extend(extra);
        let (code, o, e) = tg(&args);
        assert_eq!(code, 0, "{o}{e}");
    }
    let a = std::fs::read_to_string(plain.join("timeseries.csv")).unwrap();
    let b = std::fs::read_to_string(with.join("timeseries.csv")).unwrap();
    assert!(!a.lines().next().unwrap().contains("epsilon"));
    assert!(
        b.lines()
            .next()
            .unwrap()
            .ends_with(",epsilon_est,epsilon_true")
    );
    assert_eq!(a.lines().count(), b.lines().count());
    let mut last = (f64::NAN, f64::NAN);
    for (la, lb) in a.lines().zip(b.lines()).skip(1) {
        let (head, tail) = lb.rsplit_once(',').unwrap();
        let (head, est) = head.rsplit_once(',').unwrap();
        assert_eq!(la, head, "a recorded column changed");
        let (est, tru): (f64, f64) = (est.parse().unwrap(), tail.parse().unwrap());
        assert!(
            (0.0..=1.0).contains(&est) && (0.0..=1.0).contains(&tru),
            "{lb}"
        );
        last = (est, tru);
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(with.join("summary.json")).unwrap()).unwrap();
    let q = &summary["outcome"]["grasp_quality"];
    // The CSV keeps 6 decimals.
    assert!(
        (q["epsilon_estimated"].as_f64().unwrap() - last.0).abs() < 1e-6,
        "{q} vs {last:?}"
    );
    assert!(
        (q["epsilon_true"].as_f64().unwrap() - last.1).abs() < 1e-6,
        "{q} vs {last:?}"
    );
}
