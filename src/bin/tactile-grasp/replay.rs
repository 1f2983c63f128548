//! The replay flags shared by `scenario --record` and `montecarlo --record-failures`: the
//! frame rate, the check that the binary was built with replays, and writing one.

use crate::error::CliError;
use std::path::Path;
use tactile_grasp::runner::{FrameRate, TrialOutcome};
use tactile_grasp::scenario::LoadedScenario;

/// `--record-rate`: when a replay keeps every body's pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FrameRateArg {
    /// At every control tick.
    Control,
    /// After every physics step.
    Physics,
}

impl From<FrameRateArg> for FrameRate {
    fn from(a: FrameRateArg) -> Self {
        match a {
            FrameRateArg::Control => FrameRate::Control,
            FrameRateArg::Physics => FrameRate::Physics,
        }
    }
}

/// Whether replays can be written: an error naming the feature when one is asked for and
/// the binary was built without it.
pub fn available(asked: bool) -> Result<(), CliError> {
    if asked && !cfg!(feature = "replay") {
        return Err(CliError::flag(
            "--record",
            "this binary was built without replays: build it with `cargo build --release --features replay` (or `cargo run --release --features replay -- ...`)",
        ));
    }
    Ok(())
}

/// Writes the replay of a trial of `sc` to `file`, and says where.
#[cfg(feature = "replay")]
pub fn write(
    file: &Path,
    sc: &LoadedScenario,
    outcome: &TrialOutcome,
    title: String,
    params: Vec<(String, f64)>,
) -> Result<(), CliError> {
    let bad = |e: tactile_grasp::validate::FieldError| CliError::Output {
        path: file.to_path_buf(),
        message: e.to_string(),
    };
    let setup = sc.spec.setup(&sc.hand).map_err(bad)?;
    let trial = sc.spec.trial(&sc.hand).map_err(bad)?;
    let mut objects = vec![setup.object];
    objects.extend(trial.extra_objects);
    let ctx = tactile_grasp::replay::ReplayContext {
        title,
        objects: &objects,
        perturbations: &sc.spec.perturbations,
        params,
    };
    let t0 = std::time::Instant::now();
    let unread = tactile_grasp::replay::write(file, &sc.hand, outcome, &ctx).map_err(|e| {
        CliError::Output {
            path: file.to_path_buf(),
            message: e.to_string(),
        }
    })?;
    if unread > 0 {
        eprintln!(
            "warning: {}: {unread} visual mesh(es) could not be read; their bodies are drawn with their collision shapes",
            file.display()
        );
    }
    println!(
        "  replay: {} (written in {:.3} s; open it with `rerun {}`)",
        file.display(),
        t0.elapsed().as_secs_f64(),
        file.display()
    );
    Ok(())
}

/// Without the `replay` feature [`available`] refuses first; nothing is written.
#[cfg(not(feature = "replay"))]
pub fn write(
    _file: &Path,
    _sc: &LoadedScenario,
    _outcome: &TrialOutcome,
    _title: String,
    _params: Vec<(String, f64)>,
) -> Result<(), CliError> {
    available(true)
}
