//! What a command can fail with, and the exit code of each.

use tactile_grasp::bench::BenchError;
use tactile_grasp::model::ModelError;
use tactile_grasp::montecarlo::StudyError;
use tactile_grasp::report::ReportError;
use tactile_grasp::scenario::{RunError, ScenarioError};
use tactile_grasp::sim::SimError;

/// A command's failure. Display is one line.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// A hand, URDF or mesh is bad (exit 2).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A scenario is bad (exit 2).
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A study, its folder or its options are bad (exit 2).
    #[error(transparent)]
    Study(#[from] StudyError),
    /// An output folder cannot be written (exit 2: choose another).
    #[error(transparent)]
    Report(#[from] ReportError),
    /// A flag's value is out of range, or flags conflict (exit 2).
    #[error("{flag}: {message}")]
    Flag {
        /// The flag (`--payload`).
        flag: &'static str,
        /// What was expected.
        message: String,
    },
    /// A file the command writes exists and may not be replaced, or cannot be written
    /// (exit 2).
    #[error("{}: {message}", path.display())]
    Output {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A trial failed while it ran (exit 3).
    #[error(transparent)]
    Run(#[from] RunError),
    /// The simulator refused a run (exit 3).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A benchmark failed (exit 2 for its scenario, 3 for its run).
    #[error(transparent)]
    Bench(#[from] BenchError),
    /// Some runs of a batch failed (exit 3; the table says which).
    #[error("{0}")]
    Failed(String),
    /// Interrupted by the user (exit 130; what ran is written).
    #[error("interrupted")]
    Interrupted,
}

impl CliError {
    /// A flag error.
    pub fn flag(flag: &'static str, message: impl Into<String>) -> Self {
        CliError::Flag {
            flag,
            message: message.into(),
        }
    }

    /// 2 for bad input, 3 for a failure inside a run, 130 when interrupted.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Run(_) | CliError::Sim(_) | CliError::Failed(_) => 3,
            CliError::Bench(BenchError::Run(_) | BenchError::Sim(_)) => 3,
            CliError::Interrupted => 130,
            _ => 2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_input_exits_2_a_failed_run_3_an_interrupt_130() {
        let input = CliError::flag("--payload", "expected a value in [0, 10] kg, got 11");
        assert_eq!(input.exit_code(), 2);
        assert_eq!(
            input.to_string(),
            "--payload: expected a value in [0, 10] kg, got 11"
        );
        let run = CliError::Run(RunError::Panicked {
            path: "s.toml".into(),
            message: "boom".into(),
        });
        assert_eq!(run.exit_code(), 3);
        assert_eq!(
            CliError::Sim(SimError::NonFinite { what: "palm pose" }).exit_code(),
            3
        );
        assert_eq!(CliError::Failed("some could not run".into()).exit_code(), 3);
        assert_eq!(CliError::Interrupted.exit_code(), 130);
    }
}
