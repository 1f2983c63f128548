//! `tactile-grasp check PATHS...`: run every scenario in parallel, print a pass/fail table,
//! optionally write JUnit XML.

use crate::error::CliError;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use tactile_grasp::scenario::{CaseResult, JunitCase, LoadedScenario};

/// The flags of `check`.
#[derive(clap::Args)]
pub struct Args {
    /// Scenario files or folders.
    #[arg(required = true)]
    paths: Vec<PathBuf>,
    /// Write JUnit XML here.
    #[arg(long)]
    junit: Option<PathBuf>,
    /// Parallel workers (default: the number of cores).
    #[arg(long, value_parser = crate::flags::jobs)]
    jobs: Option<usize>,
    /// Folder for the run directories (default runs/check).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<bool, CliError> {
    use tactile_grasp::scenario::{collect, execute_catching, junit_xml, load};
    let files = collect(&a.paths)?;
    if files.is_empty() {
        return Err(CliError::flag("PATHS", "no scenario files found"));
    }
    // Validate everything first: bad input stops the run before any trial.
    let loaded: Vec<LoadedScenario> = files.iter().map(|f| load(f)).collect::<Result<_, _>>()?;
    let root = a.out.unwrap_or_else(|| PathBuf::from("runs").join("check"));
    tactile_grasp::report::prepare_dir(&root)?;
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let mut cases: Vec<Option<JunitCase>> = vec![None; loaded.len()];
    let run_one = |sc: &LoadedScenario| {
        let t = std::time::Instant::now();
        let stem = sc
            .path
            .file_stem()
            .and_then(|x| x.to_str())
            .unwrap_or("run")
            .to_string();
        let result = match execute_catching(sc) {
            Err(e) => CaseResult::Error(e.to_string()),
            Ok(run) => {
                let dir = root.join(&stem);
                let summary =
                    tactile_grasp::report::summary(&sc.path, &sc.spec, &run.outcome, &run.checks);
                let written = tactile_grasp::report::prepare_dir(&dir)
                    .and_then(|_| tactile_grasp::report::write_run(&dir, &summary, &run.outcome));
                let failed: Vec<String> = run
                    .checks
                    .iter()
                    .filter(|c| !c.pass)
                    .map(|c| format!("{}: expected {}, got {}", c.name, c.expected, c.actual))
                    .collect();
                match written {
                    Err(e) => CaseResult::Error(e.to_string()),
                    Ok(()) if run.passed() => CaseResult::Passed,
                    Ok(()) => CaseResult::Failed(failed.join("; ")),
                }
            }
        };
        JunitCase {
            name: sc
                .path
                .file_name()
                .and_then(|x| x.to_str())
                .unwrap_or("?")
                .to_string(),
            result,
            seconds: t.elapsed().as_secs_f64(),
        }
    };
    tactile_grasp::pool::run(
        &loaded,
        jobs,
        &AtomicBool::new(false),
        run_one,
        |i, case| {
            cases[i] = Some(case);
            true
        },
    );
    let cases: Vec<JunitCase> = cases
        .into_iter()
        .map(|c| c.expect("every scenario ran"))
        .collect();
    println!(
        "{:<28} {:<10} {:>6} {:>8}  details",
        "scenario", "controller", "result", "wall (s)"
    );
    for (sc, c) in loaded.iter().zip(&cases) {
        let (word, detail) = match &c.result {
            CaseResult::Passed => ("pass", ""),
            CaseResult::Failed(m) => ("FAIL", m.as_str()),
            CaseResult::Error(e) => ("ERROR", e.as_str()),
        };
        println!(
            "{:<28} {:<10} {:>6} {:>8.2}  {}",
            c.name, sc.spec.controller.name, word, c.seconds, detail
        );
    }
    let passed = cases
        .iter()
        .filter(|c| c.result == CaseResult::Passed)
        .count();
    println!("{passed} passed, {} failed", cases.len() - passed);
    if let Some(j) = a.junit {
        std::fs::write(&j, junit_xml("tactile-grasp check", &cases)).map_err(|source| {
            tactile_grasp::report::ReportError {
                path: j.clone(),
                source,
            }
        })?;
    }
    if cases
        .iter()
        .any(|c| matches!(c.result, CaseResult::Error(_)))
    {
        return Err(CliError::Failed(
            "check: some scenarios could not run (see the table)".into(),
        ));
    }
    Ok(passed == cases.len())
}
