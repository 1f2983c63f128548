//! Issue 6: Monte Carlo studies through the binary: determinism across --jobs, sharding
//! and merge, kill and resume, interrupt, invalid draws, bad input.

use crate::common::tg;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const TINY: &str = "tests/fixtures/montecarlo/tiny.toml";
fn tmp() -> PathBuf {
    crate::common::tmp_dir("mc")
}

fn mc(out: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec!["montecarlo", TINY, "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    tg(&args)
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The files that must not depend on how the study was run.
const DETERMINISTIC: [&str; 4] = ["study.json", "trials.jsonl", "summary.json", "curves.csv"];

fn same_outputs(a: &Path, b: &Path) {
    for f in DETERMINISTIC {
        assert!(
            read(&a.join(f)) == read(&b.join(f)),
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

fn lines(p: &Path) -> usize {
    std::fs::read_to_string(p.join("trials.jsonl"))
        .map(|t| t.lines().count())
        .unwrap_or(0)
}

/// One reference run shared by the tests (the first caller makes it).
fn reference() -> PathBuf {
    static REF: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    REF.get_or_init(|| {
        let d = tmp();
        let (code, out, err) = mc(&d, &["--trials", "12", "--jobs", "2"]);
        assert_eq!(code, 0, "{out}{err}");
        d
    })
    .clone()
}

#[test]
fn jobs_1_and_2_give_identical_records_and_statistics() {
    let r = reference();
    let d = tmp();
    let (code, out, err) = mc(&d, &["--trials", "12", "--jobs", "1"]);
    assert_eq!(code, 0, "{out}{err}");
    same_outputs(&r, &d);
    // Sorted by trial index, one per trial, every controller in order.
    let text = std::fs::read_to_string(d.join("trials.jsonl")).unwrap();
    let recs: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(recs.len(), 12);
    for (i, r) in recs.iter().enumerate() {
        assert_eq!(r["trial"], i as u64);
        if r.get("invalid").is_none() {
            let names: Vec<&str> = r["results"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x["controller"].as_str().unwrap())
                .collect();
            assert_eq!(names, ["open-loop", "qp"]);
        }
    }
    // The paired draw: both controllers of a trial ran on the same parameters, and the
    // parameters differ between trials.
    let p0 = &recs[0]["params"]["payload"];
    assert!(recs.iter().skip(1).all(|r| &r["params"]["payload"] != p0));
}

#[test]
fn invalid_draws_are_recorded_and_left_out() {
    let r = reference();
    let text = std::fs::read_to_string(r.join("trials.jsonl")).unwrap();
    let mut invalid = 0;
    for l in text.lines() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        let start = v["params"]["perturbations[1].start"].as_f64().unwrap();
        let end = v["params"]["perturbations.1.end"].as_f64().unwrap();
        // The draw is invalid exactly when the push would end before it starts.
        assert_eq!(v.get("invalid").is_some(), end <= start, "{l}");
        invalid += v.get("invalid").is_some() as u64;
    }
    let s: serde_json::Value = serde_json::from_slice(&read(&r.join("summary.json"))).unwrap();
    assert_eq!(s["invalid_draws"], invalid);
    assert_eq!(s["valid_trials"], 12 - invalid);
    assert_eq!(s["controllers"][0]["trials"], 12 - invalid);
    assert!(invalid > 0 && invalid < 12, "{invalid}");
}

/// The statistics in summary.json, recomputed here from trials.jsonl by a second,
/// independent implementation (success counts, paired counts, Wilson bounds).
#[test]
fn summary_agrees_with_the_records() {
    let r = reference();
    let text = std::fs::read_to_string(r.join("trials.jsonl")).unwrap();
    let s: serde_json::Value = serde_json::from_slice(&read(&r.join("summary.json"))).unwrap();
    let valid: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|v| v.get("invalid").is_none())
        .collect();
    let succ = |v: &serde_json::Value, c: usize| v["results"][c]["success"].as_bool().unwrap();
    for c in 0..2 {
        let k = valid.iter().filter(|v| succ(v, c)).count() as f64;
        let n = valid.len() as f64;
        let st = &s["controllers"][c];
        assert_eq!(st["successes"].as_f64().unwrap(), k);
        // Wilson by the closed form, solved as the roots of the quadratic
        // (n + z²) p² − (2k + z²) p + k²/n = 0.
        let z2 = 1.959963984540054f64.powi(2);
        let (a, b, cc) = (n + z2, -(2.0 * k + z2), k * k / n);
        let disc = (b * b - 4.0 * a * cc).sqrt();
        let (lo, hi) = ((-b - disc) / (2.0 * a), (-b + disc) / (2.0 * a));
        assert!((st["ci95"][0].as_f64().unwrap() - lo).abs() < 1e-9);
        assert!((st["ci95"][1].as_f64().unwrap() - hi).abs() < 1e-9);
    }
    let p = &s["paired"][0];
    let only_a = valid.iter().filter(|v| succ(v, 0) && !succ(v, 1)).count();
    let only_b = valid.iter().filter(|v| !succ(v, 0) && succ(v, 1)).count();
    assert_eq!(p["only_a"], only_a as u64);
    assert_eq!(p["only_b"], only_b as u64);
    // Curves: every valid trial lands in exactly one bin per parameter.
    for curve in s["curves"].as_array().unwrap() {
        let n: u64 = curve["controllers"][0][1]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b["n"].as_u64().unwrap())
            .sum();
        assert_eq!(n, valid.len() as u64, "{}", curve["param"]);
    }
    let csv = std::fs::read_to_string(r.join("curves.csv")).unwrap();
    // 3 parameters: 3 + 3 bins + 2 choice values, 2 controllers each, plus the header.
    assert_eq!(csv.lines().count(), 1 + (3 + 3 + 2) * 2, "{csv}");
    for f in ["curve_payload.png", "curve_perturbations_1__start.png"] {
        let png = read(&r.join(f));
        assert_eq!(&png[1..4], b"PNG", "{f}");
    }
}

#[test]
fn shards_merge_into_the_unsharded_run_byte_for_byte() {
    let r = reference();
    let root = tmp();
    let mut dirs = Vec::new();
    for k in 0..3 {
        let d = root.join(format!("s{k}"));
        let sh = format!("{k}/3");
        let (code, out, err) = mc(&d, &["--trials", "12", "--jobs", "1", "--shard", &sh]);
        assert_eq!(code, 0, "{out}{err}");
        assert_eq!(lines(&d), 4);
        dirs.push(d);
    }
    let merged = root.join("all");
    let mut args = vec!["merge"];
    args.extend(dirs.iter().map(|d| d.to_str().unwrap()));
    args.extend(["--out", merged.to_str().unwrap()]);
    // A missing shard is refused, naming it.
    let (code, _, err) = tg(&args[..3]
        .iter()
        .copied()
        .chain(["--out", root.join("x").to_str().unwrap()])
        .collect::<Vec<_>>());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("shard 2/3 is missing"), "{err}");
    let (code, out, err) = tg(&args);
    assert_eq!(code, 0, "{out}{err}");
    same_outputs(&r, &merged);
    // Merging twice into the same folder would overwrite a study: refused.
    let (code, _, err) = tg(&args);
    assert_eq!(code, 2, "{err}");
}

/// Kill -9 midway, resume: the same records as the uninterrupted run.
#[test]
fn killed_run_resumes_to_the_same_records() {
    let d = tmp();
    let full = tmp();
    let (code, out, err) = mc(&full, &["--trials", "40", "--jobs", "2"]);
    assert_eq!(code, 0, "{out}{err}");
    let mut child = Command::new(env!("CARGO_BIN_EXE_tactile-grasp"))
        .args(["montecarlo", TINY, "--trials", "40", "--jobs", "1", "--out"])
        .arg(&d)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while lines(&d) < 5 && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let kept = lines(&d);
    assert!((5..40).contains(&kept), "{kept} lines when killed");
    // Without --resume the folder is protected.
    let (code, _, err) = mc(&d, &["--trials", "40"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--resume"), "{err}");
    let (code, out, err) = mc(&d, &["--trials", "40", "--jobs", "2", "--resume"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains(&format!("{kept} resumed")), "{out}");
    same_outputs(&full, &d);
    // Resuming a finished study runs nothing and changes nothing.
    let (code, out, err) = mc(&d, &["--trials", "40", "--resume"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("0 trials run"), "{out}");
    same_outputs(&full, &d);
}

/// Ctrl-C: the run stops cleanly (exit 130) with every finished trial kept and its
/// statistics written; --resume completes it.
#[cfg(unix)]
#[test]
fn interrupt_stops_cleanly_and_resume_completes() {
    let d = tmp();
    let child = Command::new(env!("CARGO_BIN_EXE_tactile-grasp"))
        .args(["montecarlo", TINY, "--trials", "40", "--jobs", "2", "--out"])
        .arg(&d)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while lines(&d) < 3 && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // SAFETY: sending SIGINT to our own child process.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("--resume"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let kept = lines(&d);
    let s: serde_json::Value = serde_json::from_slice(&read(&d.join("summary.json"))).unwrap();
    assert_eq!(s["trials_done"], kept as u64);
    assert!(kept < 40, "{kept}");
    let (code, out, err) = mc(&d, &["--trials", "40", "--resume"]);
    assert_eq!(code, 0, "{out}{err}");
    assert_eq!(lines(&d), 40);
}

fn one_error(code: i32, err: &str) -> String {
    assert_eq!(code, 2, "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let l: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(l.len(), 1, "{err}");
    l[0].to_string()
}

/// A copy of the tiny study with one edit, in a folder where its hand path resolves.
fn study_variant(edit: impl Fn(&str) -> String) -> PathBuf {
    let text = std::fs::read_to_string(TINY).unwrap();
    let hand = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/four_finger/hand.toml");
    let text = text.replace(
        "../../../assets/hands/four_finger/hand.toml",
        &hand.display().to_string(),
    );
    let p = tmp().join("study.toml");
    std::fs::write(&p, edit(&text)).unwrap();
    p
}

fn bad_study(edit: impl Fn(&str) -> String) -> String {
    let p = study_variant(edit);
    let out = tmp();
    let (code, _, err) = tg(&[
        "montecarlo",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = one_error(code, &err);
    assert!(e.contains("study.toml:"), "{e}");
    assert!(!out.join("trials.jsonl").exists());
    e
}

#[test]
fn bad_studies_get_one_located_line() {
    let e = bad_study(|t| {
        t.replace(
            "path = \"perturbations[0].mass\"",
            "path = \"perturbations[0].mas\"",
        )
    });
    assert!(
        e.contains("montecarlo.params.0.path") && e.contains(":48:"),
        "{e}"
    );
    let e = bad_study(|t| {
        t.replace(
            "path = \"perturbations[0].mass\"",
            "path = \"perturbations[5].mass\"",
        )
    });
    assert!(e.contains("has 2 entries, no [5]"), "{e}");
    let e = bad_study(|t| t.replace("path = \"perturbations[0].mass\"", "path = \"hand.file\""));
    assert!(e.contains("not a numeric field"), "{e}");
    let e = bad_study(|t| t.replace("max = 0.4", "max = -0.4"));
    assert!(e.contains("montecarlo.params.0.max"), "{e}");
    // Valid as a distribution, but the object's mass would go negative at the low end.
    let e = bad_study(|t| t.replace("min = 0.0\nmax = 0.4", "min = -0.3\nmax = 0.4"));
    assert!(
        e.contains("at payload = -0.3 the scenario is invalid"),
        "{e}"
    );
    let e = bad_study(|t| {
        t.replace(
            "dist = \"uniform\"\nmin = 0.0",
            "dist = \"gaussian\"\nmin = 0.0",
        )
    });
    assert!(
        e.contains(":49:") && e.contains("unknown variant `gaussian`"),
        "{e}"
    );
    let e = bad_study(|t| {
        t.replace(
            "controllers = [\"open-loop\", \"qp\"]",
            "controllers = [\"open-loop\", \"pq\"]",
        )
    });
    assert!(
        e.contains(":43:") && e.contains("unknown controller 'pq'"),
        "{e}"
    );
    let e = bad_study(|t| t.replace("bins = 3", "bins = 3\nbinz = 4"));
    assert!(e.contains("did you mean `bins`"), "{e}");
    let e = bad_study(|t| t.replace("path = \"perturbations[0].mass\"", "path = \"seed\""));
    assert!(e.contains("cannot be sampled"), "{e}");
}

#[test]
fn bad_flags_and_folders_get_one_line() {
    let out = tmp();
    for (args, want) in [
        (vec!["--shard", "3/3"], "--shard"),
        (vec!["--shard", "a/b"], "--shard"),
        (vec!["--trials", "0"], "--trials"),
        (vec!["--jobs", "0"], "--jobs"),
        (
            vec!["--controllers", "qp,nope"],
            "invalid value 'nope' for '--controllers",
        ),
    ] {
        let (code, _, err) = mc(&out, &args);
        let e = one_error(code, &err);
        assert!(e.contains(want), "{args:?}: {e}");
    }
    // A plain scenario is not a study.
    let (code, _, err) = tg(&[
        "montecarlo",
        "scenarios/slip.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        one_error(code, &err).contains("no [montecarlo] table"),
        "{err}"
    );
    // Resuming with a different seed is refused: the folder holds another study.
    let d = tmp();
    let (code, o, err) = mc(&d, &["--trials", "2", "--jobs", "1"]);
    assert_eq!(code, 0, "{o}{err}");
    let (code, _, err) = mc(&d, &["--trials", "2", "--seed", "99", "--resume"]);
    assert!(one_error(code, &err).contains("seed differs"), "{err}");
    // A corrupt record (not the torn last line) is reported with its line.
    let mut t = std::fs::read_to_string(d.join("trials.jsonl")).unwrap();
    t.insert_str(0, "{not json}\n");
    std::fs::write(d.join("trials.jsonl"), t).unwrap();
    let (code, _, err) = mc(&d, &["--trials", "2", "--resume"]);
    assert!(
        one_error(code, &err).contains("trials.jsonl: line 1"),
        "{err}"
    );
}

#[test]
fn a_field_sampled_twice_or_a_controller_listed_twice_is_bad_input() {
    // perturbations[1].end and perturbations.1.end are the same field.
    let e = bad_study(|t| {
        t.replace(
            "path = \"perturbations[1].start\"",
            "path = \"perturbations[1].end\"",
        )
    });
    assert!(
        e.contains("montecarlo.params") && e.contains("sampled twice"),
        "{e}"
    );
    let e = bad_study(|t| {
        t.replace(
            "controllers = [\"open-loop\", \"qp\"]",
            "controllers = [\"qp\", \"qp\"]",
        )
    });
    assert!(e.contains("listed twice"), "{e}");
    let out = tmp();
    let (code, _, err) = mc(&out, &["--controllers", "qp,qp"]);
    let e = one_error(code, &err);
    assert!(
        e.contains("--controllers") && e.contains("listed twice"),
        "{e}"
    );
}

/// Issue 16: a Monte Carlo trial simulates its closing phase once and starts every
/// controller's main phase from a copy of the closed grasp. Each controller's outcome is
/// the one its own full run gives, bit for bit: the same summary.json and timeseries.csv,
/// with the taxels and the per-tick ε recorded (so the copied tactile streams and contact
/// caches are checked too).
#[test]
fn controllers_sharing_one_closing_phase_match_their_own_runs_bit_for_bit() {
    use tactile_grasp::refine::ControllerKind;
    use tactile_grasp::runner::Recording;
    use tactile_grasp::scenario::{execute_catching_with, execute_controllers, load};
    let path = Path::new("scenarios/montecarlo/payload_slip.toml");
    let sc = load(path).unwrap();
    let controllers = [
        ControllerKind::OpenLoop,
        ControllerKind::Grip,
        ControllerKind::Gradient,
        ControllerKind::Qp,
        ControllerKind::QpLesson,
    ];
    let choices = controllers.map(Into::into);
    let shared = execute_controllers(&sc, &choices, Recording::ALL);
    assert_eq!(shared.len(), controllers.len());
    for (c, run) in controllers.iter().zip(shared) {
        let run = run.unwrap();
        let mut own = load(path).unwrap();
        own.spec.controller.name = *c;
        let alone = execute_catching_with(&own, Recording::ALL).unwrap();
        let text = |r: &tactile_grasp::scenario::ScenarioRun| {
            let s = tactile_grasp::report::summary(path, &own.spec, &r.outcome, &r.checks);
            (
                s.to_string(),
                tactile_grasp::report::timeseries_csv(&r.outcome),
                r.outcome.taxels.clone(),
            )
        };
        let (a, b) = (text(&run), text(&alone));
        assert!(a.0 == b.0, "{c}: summary differs");
        assert!(a.1 == b.1, "{c}: timeseries differs");
        assert!(
            a.2.iter()
                .map(|v| v.to_bits())
                .eq(b.2.iter().map(|v| v.to_bits())),
            "{c}: taxels differ"
        );
        assert!(!a.2.is_empty());
    }
}

/// The Slurm script the README shows is the one CI submits (`scripts/slurm/study.sh`).
#[test]
fn the_readme_shows_the_slurm_script_ci_runs() {
    let readme = std::fs::read_to_string("README.md").unwrap();
    let script = std::fs::read_to_string("scripts/slurm/study.sh").unwrap();
    assert!(
        readme.contains(&format!("```sh\n{script}```")),
        "README's Slurm block differs from scripts/slurm/study.sh"
    );
}

/// Issue 17: a study runs controllers built outside the crate (the Python module's) next to
/// the built-in ones, a fresh one per trial. A copy of `grip` under another name scores
/// exactly what the built-in `grip` scores on every trial, for any thread count; a
/// controller that fails mid-trial is recorded as an error for that trial and controller,
/// and the others' results do not change.
#[test]
fn custom_controllers_pair_with_the_builtins_and_a_failing_one_is_an_error() {
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;
    use tactile_grasp::model::HandModel;
    use tactile_grasp::montecarlo::{Progress, RunOptions, Study, TrialRecord};
    use tactile_grasp::refine::{
        ControlInput, ControlOutput, Controller, ControllerChoice, ControllerConfig, ControllerKind,
    };

    /// `grip` that gives up at its third tick.
    struct FailsAtThirdTick {
        inner: Box<dyn Controller>,
        ticks: usize,
    }
    impl Controller for FailsAtThirdTick {
        fn name(&self) -> &'static str {
            "fails"
        }
        fn rate_divisor(&self) -> usize {
            self.inner.rate_divisor()
        }
        fn control(&mut self, input: &ControlInput, delta: &mut [f64]) -> ControlOutput {
            self.ticks += 1;
            self.inner.control(input, delta)
        }
        fn reset(&mut self) {
            self.inner.reset()
        }
        fn failure(&self) -> Option<String> {
            (self.ticks >= 3).then(|| "gave up\nat tick 3".to_string())
        }
    }
    let grip = |h: &HandModel, c: &ControllerConfig, _mu: f64| {
        ControllerKind::Grip.build(h, &tactile_grasp::tactile::pad_pitches(h), c)
    };
    let copy = ControllerChoice::custom("grip-copy", Arc::new(grip)).unwrap();
    let fails = ControllerChoice::custom(
        "fails",
        Arc::new(move |h: &HandModel, c: &ControllerConfig, mu: f64| {
            Box::new(FailsAtThirdTick {
                inner: grip(h, c, mu),
                ticks: 0,
            }) as Box<dyn Controller>
        }),
    )
    .unwrap();
    let study = Study::load(Path::new(TINY)).unwrap();
    let run = |controllers: Vec<ControllerChoice>, jobs: usize| {
        let out = tmp();
        let opts = RunOptions {
            trials: 6,
            seed: 5,
            jobs,
            controllers,
            out: out.clone(),
            resume: false,
            shard: None,
            progress: Progress::Quiet,
        };
        tactile_grasp::montecarlo::run(&study, &opts, &AtomicBool::new(false)).unwrap();
        let text = std::fs::read_to_string(out.join("trials.jsonl")).unwrap();
        let recs: Vec<TrialRecord> = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        (
            text,
            recs,
            std::fs::read_to_string(out.join("summary.json")).unwrap(),
        )
    };
    let all = vec![ControllerKind::Grip.into(), copy.clone(), fails.clone()];
    let (text1, recs, summary) = run(all.clone(), 1);
    let (text2, _, _) = run(all, 2);
    assert!(text1 == text2, "records depend on the thread count");
    let (_, alone, _) = run(vec![ControllerKind::Grip.into()], 2);
    let mut valid = 0;
    for (r, a) in recs.iter().zip(&alone) {
        if r.invalid.is_some() {
            continue;
        }
        valid += 1;
        let names: Vec<&str> = r.results.iter().map(|x| x.controller.as_str()).collect();
        assert_eq!(names, ["grip", "grip-copy", "fails"]);
        let (g, c, f) = (&r.results[0], &r.results[1], &r.results[2]);
        assert!(g.outcome.is_some(), "trial {}: {:?}", r.trial, g.error);
        assert_eq!(g, &a.results[0], "trial {}: grip changed", r.trial);
        assert_eq!(c.outcome, g.outcome, "trial {}: the copy differs", r.trial);
        assert_eq!(c.success, g.success);
        assert!(!f.success && f.outcome.is_none());
        let e = f.error.as_deref().unwrap();
        assert!(
            e.contains("the controller failed: gave up at tick 3") && !e.contains('\n'),
            "{e}"
        );
    }
    assert!(valid >= 3, "only {valid} valid trials");
    let s: serde_json::Value = serde_json::from_str(&summary).unwrap();
    let names: Vec<&str> = s["controllers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["controller"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["grip", "grip-copy", "fails"]);
}
