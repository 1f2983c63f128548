//! The shipped studies' published figures (`docs/montecarlo/<study>/` and the README's
//! tables under "The shipped studies") are what the code gives today.
//!
//! Regression test for their going stale: the engine changes of issue 16 moved study trials
//! by rounding, while `docs/montecarlo/` and the README still showed the evaluation-seed
//! figures of a build a hundred commits older (qp 168 payloads where the code gave 165, and
//! a McNemar p against `gradient` of 0.006 where it gave 0.03). `scripts/eval_studies.sh`
//! re-runs the studies and writes what this test reads.

use crate::common::{crate_file, text_block_after, tg};
use serde_json::Value;
use std::path::Path;

const STUDIES: [&str; 5] = [
    "payload_slip",
    "push",
    "friction_drop",
    "pose_error",
    "wrist_shake",
];

/// The evaluation seed the README's tables come from.
const EVALUATION_SEED: u64 = 1001;

fn json(p: &Path) -> Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The `controller  successes/trials` rows of the README's text block for `study`.
fn readme_successes(readme: &str, study: &str) -> Vec<(String, u64, u64)> {
    text_block_after(readme, &format!("**`{study}.toml`**"))
        .lines()
        .skip(1)
        .map_while(|l| {
            let mut words = l.split_whitespace();
            let name = words.next()?;
            let (s, n) = words.next()?.split_once('/')?;
            Some((name.to_string(), s.parse().ok()?, n.parse().ok()?))
        })
        .collect()
}

#[test]
fn the_published_study_figures_are_what_the_code_gives_today() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = crate_file("README.md");
    let stale = "run scripts/eval_studies.sh and update the README's tables from its output";
    for study in STUDIES {
        let docs = root.join("docs/montecarlo").join(study);
        let published = json(&docs.join("study.json"));
        assert_eq!(
            published["seed"], EVALUATION_SEED,
            "{study}: study.json's seed"
        );

        // The first records, re-run now, byte for byte.
        let head = crate_file(&format!("docs/montecarlo/{study}/trials_head.jsonl"));
        let n = head.lines().count();
        assert!(n >= 3, "{study}: trials_head.jsonl holds {n} records");
        let out = crate::common::tmp_dir("published");
        let (code, stdout, stderr) = tg(&[
            "montecarlo",
            &format!("scenarios/montecarlo/{study}.toml"),
            "--trials",
            &n.to_string(),
            "--seed",
            &EVALUATION_SEED.to_string(),
            "--jobs",
            "2",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{study}: {stdout}{stderr}");
        let now = json(&out.join("study.json"));
        assert_eq!(
            now["scenario_hash"], published["scenario_hash"],
            "{study}: the study file changed since docs/montecarlo/{study} was written: {stale}"
        );
        let records = std::fs::read_to_string(out.join("trials.jsonl")).unwrap();
        for (i, (a, b)) in head.lines().zip(records.lines()).enumerate() {
            assert!(
                a == b,
                "{study}: trial {i} differs from docs/montecarlo/{study}/trials_head.jsonl \
                 (the code's results moved): {stale}"
            );
        }
        assert_eq!(records.lines().count(), n, "{study}: records run");

        // The README shows the published summary's counts.
        let summary = json(&docs.join("summary.json"));
        let rows = readme_successes(&readme, study);
        let controllers = summary["controllers"].as_array().unwrap();
        assert_eq!(
            rows.len(),
            controllers.len(),
            "{study}: README rows {rows:?}"
        );
        for (row, c) in rows.iter().zip(controllers) {
            let want = (
                c["controller"].as_str().unwrap().to_string(),
                c["successes"].as_u64().unwrap(),
                c["trials"].as_u64().unwrap(),
            );
            assert_eq!(
                *row, want,
                "{study}: the README's table differs from docs/montecarlo/{study}/summary.json"
            );
        }
        let _ = std::fs::remove_dir_all(&out);
    }
}
