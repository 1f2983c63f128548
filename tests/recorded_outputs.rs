//! Byte-identity of every shipped scenario against outputs recorded before a refactor.
//!
//! `tests/fixtures/recorded/<scenario>/` holds the `summary.json` and `timeseries.csv` that
//! `check scenarios/` wrote, and `taxels.fnv` the FNV-1a digest of its `taxels.npy`; `hold.txt`
//! and `compare.txt` hold the figures the built-in commands print (timing columns removed). A
//! change that is meant to alter results re-records them with `TG_BLESS=1 cargo test --release
//! --test recorded_outputs` and says so in its commit.

use crate::common::{tg, tmp_dir};
use std::path::{Path, PathBuf};

fn recorded() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/recorded")
}

fn bless() -> bool {
    std::env::var_os("TG_BLESS").is_some()
}

/// FNV-1a, 64 bit: an independent digest of a binary output.
fn fnv1a(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}\n")
}

/// Compares `actual` against the recorded file `name` (or records it), naming the first
/// differing line.
fn compare(name: &Path, actual: &str, failures: &mut Vec<String>) {
    let path = recorded().join(name);
    if bless() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, actual).unwrap();
        return;
    }
    let Ok(expected) = std::fs::read_to_string(&path) else {
        failures.push(format!("{}: no recorded file", name.display()));
        return;
    };
    if expected != actual {
        let line = expected
            .lines()
            .zip(actual.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(expected.lines().count().min(actual.lines().count()));
        failures.push(format!(
            "{}: differs from line {} on\n  recorded: {}\n  now:      {}",
            name.display(),
            line + 1,
            expected.lines().nth(line).unwrap_or("<end>"),
            actual.lines().nth(line).unwrap_or("<end>")
        ));
    }
}

#[test]
fn every_shipped_scenario_writes_the_recorded_summary_timeseries_and_taxels() {
    let out = tmp_dir("recorded");
    let (code, stdout, stderr) = tg(&["check", "scenarios/", "--out", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let mut scenarios: Vec<String> =
        std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios"))
            .unwrap()
            .filter_map(|e| {
                let p = e.unwrap().path();
                (p.extension()? == "toml")
                    .then(|| p.file_stem().unwrap().to_string_lossy().into_owned())
            })
            .collect();
    scenarios.sort();
    assert!(scenarios.len() >= 20, "{scenarios:?}");
    let mut failures = Vec::new();
    for s in &scenarios {
        let run = out.join(s);
        for f in ["summary.json", "timeseries.csv"] {
            let actual = std::fs::read_to_string(run.join(f)).unwrap();
            compare(&Path::new(s).join(f), &actual, &mut failures);
        }
        let taxels = std::fs::read(run.join("taxels.npy")).unwrap();
        compare(
            &Path::new(s).join("taxels.fnv"),
            &fnv1a(&taxels),
            &mut failures,
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn hold_and_compare_print_the_recorded_figures() {
    let mut text = String::new();
    for setup in ["four-finger-cube", "three-finger-sphere", "allegro-sphere"] {
        let (code, stdout, stderr) = tg(&["hold", "--setup", setup]);
        assert_eq!(code, 0, "{stdout}{stderr}");
        // The first line carries the figures; the second is wall time.
        text.push_str(stdout.lines().next().unwrap());
        text.push('\n');
    }
    let mut failures = Vec::new();
    compare(Path::new("hold.txt"), &text, &mut failures);

    // Exit 1: the open loop loses the payload (the command's own verdict).
    let (code, stdout, stderr) = tg(&["compare"]);
    assert_eq!(code, 1, "{stdout}{stderr}");
    // Keep controller, outcome, max slip and statuses; drop the two timing columns.
    let table: String = stdout
        .lines()
        .map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            if w.len() >= 6 && w[2].parse::<f64>().is_ok() {
                format!("{} {} {} {}\n", w[0], w[1], w[2], w[5..].join(" "))
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    compare(Path::new("compare.txt"), &table, &mut failures);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_monte_carlo_study_writes_the_recorded_records_summary_and_curves() {
    let out = tmp_dir("recorded-mc");
    let (code, stdout, stderr) = tg(&[
        "montecarlo",
        "tests/fixtures/montecarlo/tiny.toml",
        "--jobs",
        "2",
        "--plain",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let mut failures = Vec::new();
    for f in ["study.json", "trials.jsonl", "summary.json", "curves.csv"] {
        let actual = std::fs::read_to_string(out.join(f)).unwrap();
        compare(
            &Path::new("montecarlo_tiny").join(f),
            &actual,
            &mut failures,
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
