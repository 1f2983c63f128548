//! Issue 18: 3D replays through the binary. With the `replay` feature (`cargo test
//! --release --features replay --test integration`, as CI runs it): recording changes no result, and a study
//! writes the replays of the trials it was asked for. Without it: `--record` is bad input
//! that says how to build it in. The recording's content is read back with Rerun's own
//! reader in `python/tests/test_replay.py`.

use crate::common::tg;
#[cfg(feature = "replay")]
use std::path::Path;

#[cfg(feature = "replay")]
fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[cfg(not(feature = "replay"))]
#[test]
fn record_without_the_feature_is_one_line_saying_how_to_build_it() {
    let d = crate::common::tmp_dir("replay");
    let run = d.join("run");
    for args in [
        vec![
            "scenario",
            "slip.toml",
            "--record",
            "--out",
            run.to_str().unwrap(),
        ],
        vec![
            "montecarlo",
            "tests/fixtures/montecarlo/tiny.toml",
            "--trials",
            "2",
            "--record-failures",
            "1",
            "--out",
            run.to_str().unwrap(),
        ],
    ] {
        let (code, out, err) = tg(&args);
        assert_eq!(code, 2, "{out}{err}");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 1, "{err}");
        assert!(
            lines[0].starts_with("error: --record: ") && lines[0].contains("--features replay"),
            "{err}"
        );
        assert!(!run.exists(), "nothing is run or written");
    }
}

/// The run directory's deterministic files, with and without `--record`.
#[cfg(feature = "replay")]
const SAME: [&str; 3] = ["summary.json", "timeseries.csv", "taxels.npy"];

#[cfg(feature = "replay")]
#[test]
fn recording_a_replay_changes_no_result() {
    let d = crate::common::tmp_dir("replay");
    let plain = d.join("plain");
    let (code, out, err) = tg(&["scenario", "slip.toml", "--out", plain.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    for rate in ["control", "physics"] {
        let with = d.join(rate);
        let file = d.join(format!("{rate}.rrd"));
        let (code, out, err) = tg(&[
            "scenario",
            "slip.toml",
            "--out",
            with.to_str().unwrap(),
            "--record",
            file.to_str().unwrap(),
            "--record-rate",
            rate,
        ]);
        assert_eq!(code, 0, "{out}{err}");
        assert!(out.contains("replay: "), "{out}");
        for f in SAME {
            assert!(
                read(&plain.join(f)) == read(&with.join(f)),
                "{rate}: {f} differs"
            );
        }
        // A Rerun recording: the RRD magic, and far more than the static geometry.
        let rrd = read(&file);
        assert_eq!(&rrd[..4], b"RRF2", "{rate}");
        assert!(rrd.len() > 200_000, "{rate}: {} bytes", rrd.len());
    }
    // --record without a path writes replay.rrd in the run directory.
    let def = d.join("default");
    let (code, out, err) = tg(&[
        "scenario",
        "slip.toml",
        "--out",
        def.to_str().unwrap(),
        "--record",
    ]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(def.join("replay.rrd").is_file());
}

#[cfg(feature = "replay")]
#[test]
fn a_study_writes_the_replays_of_its_first_failures_and_of_the_trials_asked_for() {
    let d = crate::common::tmp_dir("replay");
    let study = "tests/fixtures/montecarlo/tiny.toml";
    let (a, b) = (d.join("plain"), d.join("record"));
    let (code, out, err) = tg(&[
        "montecarlo",
        study,
        "--trials",
        "6",
        "--out",
        a.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let (code, out, err) = tg(&[
        "montecarlo",
        study,
        "--trials",
        "6",
        "--out",
        b.to_str().unwrap(),
        "--record-failures",
        "1",
        "--record-trial",
        "4",
    ]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(!err.contains("differs"), "{err}");
    for f in ["trials.jsonl", "summary.json", "curves.csv"] {
        assert!(read(&a.join(f)) == read(&b.join(f)), "{f} differs");
    }
    // The expected files, from the records: trial 4 under each controller, and each
    // controller's first failing trial.
    let text = std::fs::read_to_string(b.join("trials.jsonl")).unwrap();
    let recs: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let names: Vec<String> = recs[0]["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["controller"].as_str().unwrap().to_string())
        .collect();
    let mut expected: Vec<String> = names.iter().map(|c| format!("trial-4-{c}.rrd")).collect();
    for (c, name) in names.iter().enumerate() {
        if let Some(r) = recs
            .iter()
            .find(|r| r.get("invalid").is_none() && r["results"][c]["success"] == false)
        {
            expected.push(format!("trial-{}-{name}.rrd", r["trial"]));
        }
    }
    expected.sort();
    expected.dedup();
    let mut got: Vec<String> = std::fs::read_dir(b.join("replays"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    got.sort();
    assert_eq!(got, expected);
    assert!(
        expected.len() > names.len(),
        "no failure among the trials: {expected:?}"
    );
    // A trial the study does not have is bad input.
    let (code, _, err) = tg(&[
        "montecarlo",
        study,
        "--trials",
        "6",
        "--out",
        d.join("bad").to_str().unwrap(),
        "--record-trial",
        "6",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("--record-trial: expected a trial index below 6, got 6"),
        "{err}"
    );
    assert!(!d.join("bad").exists(), "refused before running");
}
