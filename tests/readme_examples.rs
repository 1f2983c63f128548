//! The README's example outputs are what the commands print today.
//!
//! Regression tests for their going stale: the README showed `hold` dropping the cube
//! 1.151 mm where it printed 0.000 mm, `scenario scenarios/slip.toml` and `compare` as they
//! printed before the engine patches of issue 16 (`hold=194 solved=6` where the code printed
//! `hold=193 solved=7`), and `check scenarios/` passing 20 scenarios of 23, while the
//! recorded outputs had been re-recorded.

use crate::common::{crate_file, text_block_after, tg, tmp_dir};
use std::path::Path;

fn readme() -> String {
    crate_file("README.md")
}

/// The lines of the README's `text` block that starts with the line `$ {command}`, the
/// command line itself left out.
fn example(readme: &str, command: &str) -> Vec<String> {
    text_block_after(readme, &format!("```text\n$ {command}\n"))
        .lines()
        .skip(1)
        .map(str::to_string)
        .collect()
}

#[test]
fn the_readmes_scenario_example_is_what_slip_toml_prints() {
    let out = tmp_dir("readme-scenario");
    let (code, stdout, stderr) = tg(&[
        "scenario",
        "scenarios/slip.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let shown = example(
        &readme(),
        "cargo run --release -- scenario scenarios/slip.toml",
    );
    let printed: Vec<&str> = stdout.lines().collect();
    // The last line is the wall time and the run directory: the machine's, not the code's.
    let (shown_last, shown) = shown.split_last().expect("README: empty example");
    let (printed_last, printed) = printed.split_last().expect("no output");
    assert!(
        shown_last.starts_with("  200 control ticks in ")
            && printed_last.starts_with("  200 control ticks in ")
    );
    assert_eq!(
        shown, printed,
        "the README's `scenario scenarios/slip.toml` example differs from what it prints"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_readmes_compare_example_is_the_recorded_table() {
    let recorded = crate_file("tests/fixtures/recorded/compare.txt");
    let shown = example(&readme(), "cargo run --release -- compare");
    // compare.txt keeps the two header lines and, per controller, every column but the two
    // timing ones (control µs per tick, control / physics).
    let mut rows = shown.iter();
    let mut table: Vec<String> = rows.by_ref().take(2).cloned().collect();
    for row in rows {
        let words: Vec<&str> = row.split_whitespace().collect();
        assert!(words.len() >= 6, "README compare row {row:?}");
        let kept: Vec<&str> = words[..3].iter().chain(&words[5..]).copied().collect();
        table.push(kept.join(" "));
    }
    let recorded: Vec<&str> = recorded.lines().collect();
    assert_eq!(
        table, recorded,
        "the README's `compare` example differs from tests/fixtures/recorded/compare.txt"
    );
}

#[test]
fn the_readmes_hold_example_is_the_recorded_figure() {
    let recorded = crate_file("tests/fixtures/recorded/hold.txt");
    let shown = example(&readme(), "cargo run --release -- hold");
    // `hold` runs the four-finger setup; hold.txt records it first. The second line is the
    // wall time.
    assert_eq!(
        shown.first().map(String::as_str),
        recorded.lines().next(),
        "the README's `hold` example differs from tests/fixtures/recorded/hold.txt"
    );
}

#[test]
fn the_readmes_check_example_counts_every_shipped_scenario() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let n = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| {
            let p = e.as_ref().unwrap().path();
            p.is_file() && p.extension().is_some_and(|x| x == "toml")
        })
        .count();
    let shown = example(&readme(), "cargo run --release -- check scenarios/");
    // `check scenarios/` runs every file of the folder (not its subfolders), and CI needs
    // them all to pass.
    assert_eq!(
        shown.last().map(String::as_str),
        Some(format!("{n} passed, 0 failed").as_str()),
        "the README's `check scenarios/` example"
    );
}
