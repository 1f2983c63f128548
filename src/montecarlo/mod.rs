//! Monte Carlo robustness studies: a scenario with a `[montecarlo]` table, run for many
//! trials under several controllers (paired: each trial's draw is run under every
//! controller), with success rates, intervals, paired tests and robustness curves.
//!
//! A study's output folder holds:
//! - `study.json`: what the study is (scenario name and hash, seed, trials, controllers,
//!   parameters, shard); a resumed or merged run must match it.
//! - `trials.jsonl`: one line per finished trial, appended and flushed as each finishes,
//!   rewritten sorted by trial index when the run stops.
//! - `summary.json`, `curves.csv`, `curve_<param>.png`: the statistics, a pure function of
//!   `study.json` (without the shard) and `trials.jsonl`.
//! - `timing.json`: wall clock, throughput and memory (not deterministic).
//!
//! Trial `i`'s draw and seeds are a pure function of (study seed, i)
//! ([`crate::scenario::trial_seed`]), so the records do not depend on `--jobs`, on the order
//! trials finish in, on resuming, or on sharding.

pub mod stats;

use crate::model::HandModel;
use crate::refine::ControllerChoice;
use crate::scenario::{LoadedScenario, ParamSpec, Sampler, ScenarioError};
use crate::validate::FieldError;
use serde::{Deserialize, Serialize};
use stats::{Spread, Z95, mcnemar_exact, wilson};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

mod merge;
mod progress;
mod records;
mod run;
mod study;
mod summary;

pub use merge::*;
use progress::*;
pub use records::*;
pub use run::*;
pub use study::*;
pub use summary::*;

/// Why a study could not run, resume or merge. Display is one line.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The scenario or its `[montecarlo]` table is bad.
    #[error("{0}")]
    Scenario(#[from] ScenarioError),
    /// A file could not be read or written.
    #[error("{}: {msg}", path.display())]
    File {
        /// The file or folder.
        path: PathBuf,
        /// What went wrong.
        msg: String,
    },
    /// The output folder already holds a study's records (and the run does not resume).
    #[error("{}: exists: resume that study, or choose another output folder", path.display())]
    Exists {
        /// Its `trials.jsonl`.
        path: PathBuf,
    },
    /// A resumed folder holds another study.
    #[error("{}: holds a different study ({field} differs)", path.display())]
    Different {
        /// Its `study.json`.
        path: PathBuf,
        /// The first setting that differs.
        field: &'static str,
    },
    /// A merge was given no folders.
    #[error("merge: no folders given")]
    NoShards,
    /// A merge lacks a slice.
    #[error("merge: shard {index}/{count} is missing")]
    MissingShard {
        /// The missing slice.
        index: u64,
        /// Slices in the study.
        count: u64,
    },
    /// An option is out of range.
    #[error("{0}")]
    Options(#[from] FieldError),
}

fn file_err(path: &Path, msg: impl std::fmt::Display) -> StudyError {
    StudyError::File {
        path: path.to_path_buf(),
        msg: msg.to_string(),
    }
}
