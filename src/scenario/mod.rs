//! Scenario files: one trial per TOML file — world, hand, object, planned grasp, sensor,
//! controller, a timeline of perturbations, expectations, duration and seed.
//!
//! Every table rejects unknown keys; relative paths resolve against the scenario file.
//! Errors name the file, the line and column, and what was expected (with the nearest
//! valid key for a misspelt one).

mod builtin;
mod checks;
mod compile;
mod expect;
mod montecarlo;
mod spec;

pub use builtin::{Builtin, BuiltinRun};
pub use compile::to_object;
pub use expect::{Check, ExpectSpec, MarginAfter, SlipDetectionExpect};
pub use montecarlo::{DistKind, Draw, InvalidDraw, MonteCarloSpec, ParamSpec, Sampler, trial_seed};
pub use spec::*;

use crate::model::{HandModel, ModelError};
use crate::validate::FieldError;
use std::path::{Path, PathBuf};

/// Why a scenario could not be used. Display is one line.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{}: cannot read file: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Syntax, type or schema error, or a value out of range, at a place in the file.
    #[error("{}:{line}:{col}: {msg}", path.display())]
    At {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        col: usize,
        /// What was wrong.
        msg: String,
    },
    /// A value out of range, located in the file.
    #[error("{}:{line}:{col}: {source}", path.display())]
    Field {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        col: usize,
        /// The key and what was expected.
        source: FieldError,
    },
    /// An asset the scenario names is bad (hand, URDF, mesh).
    #[error("{0}")]
    Asset(#[from] ModelError),
}

impl ScenarioError {
    /// A field error of the scenario `text` read from `path`, located at its key path.
    pub fn field(path: &Path, text: &str, source: FieldError) -> Self {
        let (line, col) = locate(text, &source.keys());
        ScenarioError::Field {
            path: path.to_path_buf(),
            line,
            col,
            source,
        }
    }
}

/// A scenario with its assets loaded.
#[derive(Debug, Clone)]
pub struct LoadedScenario {
    /// The file.
    pub path: PathBuf,
    /// The parsed and validated contents.
    pub spec: Scenario,
    /// The hand.
    pub hand: HandModel,
}

/// Resolves a scenario argument: a path as given, or a bare file name looked up in
/// `scenarios/` when it does not exist in the current directory.
pub fn resolve(arg: &Path) -> PathBuf {
    if arg.exists() || arg.components().count() > 1 {
        return arg.to_path_buf();
    }
    let alt = Path::new("scenarios").join(arg);
    if alt.exists() { alt } else { arg.to_path_buf() }
}

/// Reads, parses and validates a scenario and loads the assets it names.
pub fn load(path: &Path) -> Result<LoadedScenario, ScenarioError> {
    let text = crate::validate::read_text_capped(path).map_err(|source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let spec = parse(&text, path)?;
    let hand = hand_with_overrides(&HandModel::load(&spec.hand.file)?, &spec);
    spec.check_against_hand(&hand, &text, path)?;
    Ok(LoadedScenario {
        path: path.to_path_buf(),
        spec,
        hand,
    })
}

/// The hand with the scenario's sensor layout overrides (`[sensor]` rows, cols,
/// three_axis) applied to every pad.
pub fn hand_with_overrides(hand: &HandModel, spec: &Scenario) -> HandModel {
    let mut hand = hand.clone();
    for p in &mut hand.pads {
        if let Some(r) = spec.sensor.rows {
            p.taxels.rows = r;
        }
        if let Some(c) = spec.sensor.cols {
            p.taxels.cols = c;
        }
        if let Some(t) = spec.sensor.three_axis() {
            p.taxels.three_axis = t;
        }
    }
    hand
}

/// Parses and validates scenario text as if read from `path` (no assets are loaded).
pub fn parse(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
    let mut spec: Scenario = toml::from_str(text).map_err(|e| {
        let (line, col) = e
            .span()
            .map(|s| crate::model::line_col(text, s.start))
            .unwrap_or((1, 1));
        ScenarioError::At {
            path: path.to_path_buf(),
            line,
            col,
            msg: with_suggestion(e.message()),
        }
    })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    spec.resolve_paths(dir);
    spec.validate()
        .map_err(|e| ScenarioError::field(path, text, e))?;
    if spec.montecarlo.is_some() {
        Sampler::new(&spec, text, path)?;
    }
    Ok(spec)
}

/// Appends "did you mean `x`?" to serde's unknown-field message.
fn with_suggestion(msg: &str) -> String {
    let msg = crate::model::one_line(msg);
    let Some(rest) = msg.strip_prefix("unknown field `") else {
        return msg;
    };
    let Some((bad, expected)) = rest.split_once('`') else {
        return msg;
    };
    let candidates: Vec<&str> = expected.split('`').skip(1).step_by(2).collect();
    let best = candidates
        .iter()
        .map(|c| (strsim::jaro_winkler(bad, c), *c))
        .max_by(|a, b| a.0.total_cmp(&b.0));
    match best {
        Some((score, c)) if score > 0.7 => format!("{msg}; did you mean `{c}`?"),
        _ => msg,
    }
}

/// The (line, column) of the value at a key path (`["world", "dt"]`, `["perturbations",
/// "2", "time"]`), or of the deepest part of it that exists.
pub fn locate(text: &str, keys: &[&str]) -> (usize, usize) {
    use toml::de::{DeTable, DeValue};
    let Ok(doc) = DeTable::parse(text) else {
        return (1, 1);
    };
    let mut span = doc.span();
    let mut table = Some(doc.get_ref());
    let mut value: Option<&DeValue> = None;
    for k in keys {
        let next = match (table, value) {
            (Some(t), _) => t.get(*k),
            (None, Some(DeValue::Array(a))) => k.parse::<usize>().ok().and_then(|i| a.get(i)),
            (None, Some(DeValue::Table(t))) => t.get(*k),
            _ => None,
        };
        let Some(v) = next else { break };
        span = v.span();
        table = None;
        value = Some(v.get_ref());
    }
    crate::model::line_col(text, span.start)
}

/// A run of a loaded scenario: the outcome and each expectation checked.
#[derive(Debug)]
pub struct ScenarioRun {
    /// How the trial ended.
    pub outcome: crate::runner::TrialOutcome,
    /// The expectations, checked.
    pub checks: Vec<Check>,
}

impl ScenarioRun {
    /// Whether every expectation held.
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.pass)
    }
}

/// Why a loaded scenario could not be run to its end. Display is one line naming the file.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario could not be compiled into a trial (a mesh that cannot be read, a name
    /// the hand does not have).
    #[error("{}: {source}", path.display())]
    Setup {
        /// The scenario file.
        path: PathBuf,
        /// The key and what was wrong.
        source: FieldError,
    },
    /// The simulator refused the trial.
    #[error("{}: {source}", path.display())]
    Sim {
        /// The scenario file.
        path: PathBuf,
        /// What it refused.
        source: crate::sim::SimError,
    },
    /// The controller failed (an outside controller's code raised); the trial held from
    /// then on and its outcome is not reported.
    #[error("{}: the controller failed: {message}", path.display())]
    Controller {
        /// The scenario file.
        path: PathBuf,
        /// Why, on one line.
        message: String,
    },
    /// The trial panicked (a bug, or an engine failure not caught earlier).
    #[error("{}: the trial panicked: {message}", path.display())]
    Panicked {
        /// The scenario file.
        path: PathBuf,
        /// The panic's message, on one line.
        message: String,
    },
}

/// Runs a loaded scenario with its controller.
pub fn execute(sc: &LoadedScenario) -> Result<ScenarioRun, RunError> {
    execute_until(sc, &std::sync::atomic::AtomicBool::new(false))
}

/// [`execute`], stopping early when `stop` is raised (the outcome is then marked
/// interrupted and covers what ran).
pub fn execute_until(
    sc: &LoadedScenario,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<ScenarioRun, RunError> {
    execute_with(sc, stop, crate::runner::Recording::SCENARIO)
}

/// Runs a loaded scenario with a controller from outside the crate (the scenario's own
/// controller name is ignored; its controller settings are the caller's to apply).
pub fn execute_controller(
    sc: &LoadedScenario,
    controller: &mut dyn crate::refine::Controller,
    record: crate::runner::Recording,
) -> Result<ScenarioRun, RunError> {
    run_with(
        sc,
        controller,
        &std::sync::atomic::AtomicBool::new(false),
        record,
    )
}

/// [`execute_until`], keeping of every tick only what `record` asks for (a Monte Carlo
/// trial keeps none of it).
pub fn execute_with(
    sc: &LoadedScenario,
    stop: &std::sync::atomic::AtomicBool,
    record: crate::runner::Recording,
) -> Result<ScenarioRun, RunError> {
    let pitches = crate::tactile::pad_pitches(&sc.hand);
    let cfg = sc
        .spec
        .controller_config()
        .map_err(|source| RunError::Setup {
            path: sc.path.clone(),
            source,
        })?;
    let mut ctl = sc.spec.controller.name.build(&sc.hand, &pitches, &cfg);
    run_with(sc, ctl.as_mut(), stop, record)
}

/// The scenario's trial under `controller`, its expectations checked.
fn run_with(
    sc: &LoadedScenario,
    controller: &mut dyn crate::refine::Controller,
    stop: &std::sync::atomic::AtomicBool,
    record: crate::runner::Recording,
) -> Result<ScenarioRun, RunError> {
    let hand = &sc.hand;
    let setup_err = |source| RunError::Setup {
        path: sc.path.clone(),
        source,
    };
    let setup = sc.spec.setup(hand).map_err(setup_err)?;
    let mut trial = sc.spec.trial(hand).map_err(setup_err)?;
    trial.record = record;
    let outcome = crate::runner::run_trial_until(hand, &setup, &trial, controller, stop).map_err(
        |source| RunError::Sim {
            path: sc.path.clone(),
            source,
        },
    )?;
    scored(sc, controller, outcome)
}

/// A finished trial's run: its expectations checked, or the controller's failure.
fn scored(
    sc: &LoadedScenario,
    controller: &dyn crate::refine::Controller,
    outcome: crate::runner::TrialOutcome,
) -> Result<ScenarioRun, RunError> {
    if let Some(message) = controller.failure() {
        return Err(RunError::Controller {
            path: sc.path.clone(),
            message: crate::model::one_line(&message),
        });
    }
    let checks = sc
        .spec
        .expect
        .check(&outcome, &sc.spec.perturbation_times());
    Ok(ScenarioRun { outcome, checks })
}

/// A caught panic of a trial of the scenario at `path`, as an error with its message.
fn panicked(path: &std::path::Path, p: Box<dyn std::any::Any + Send>) -> RunError {
    panic_error(path, &crate::runner::panic_message(p.as_ref()))
}

/// A panic's message as the error of a trial of the scenario at `path`.
fn panic_error(path: &std::path::Path, message: &str) -> RunError {
    RunError::Panicked {
        path: path.to_path_buf(),
        message: crate::model::one_line(message),
    }
}

/// [`execute`], with a panic inside the trial turned into an error carrying its message,
/// so that one bad trial cannot take a batch down.
pub fn execute_catching(sc: &LoadedScenario) -> Result<ScenarioRun, RunError> {
    execute_catching_with(sc, crate::runner::Recording::SCENARIO)
}

/// [`execute_catching`], keeping of every tick only what `record` asks for.
pub fn execute_catching_with(
    sc: &LoadedScenario,
    record: crate::runner::Recording,
) -> Result<ScenarioRun, RunError> {
    let stop = std::sync::atomic::AtomicBool::new(false);
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        execute_with(sc, &stop, record)
    }))
    .unwrap_or_else(|p| Err(panicked(&sc.path, p)))
}

/// Runs a loaded scenario once per controller, all from one closing phase: the closing
/// phase does not involve the controller, so it is simulated once and each controller's
/// main phase starts from a copy of its end state. The main phases then share their
/// trajectory while the controllers agree ([`crate::runner::run_shared`]). Each result is
/// what [`execute_catching_with`] gives for the scenario with that controller, bit for bit
/// (`tests/montecarlo.rs`, `tests/lockstep.rs`); a panic is caught per controller. When the
/// closing phase fails, each controller is run on its own, to report it as that would.
pub fn execute_controllers(
    sc: &LoadedScenario,
    controllers: &[crate::refine::ControllerChoice],
    record: crate::runner::Recording,
) -> Vec<Result<ScenarioRun, RunError>> {
    let hand = &sc.hand;
    let setup_err = |source| RunError::Setup {
        path: sc.path.clone(),
        source,
    };
    let sim_err = |source| RunError::Sim {
        path: sc.path.clone(),
        source,
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    let pitches = crate::tactile::pad_pitches(hand);
    let cfg = match sc.spec.controller_config() {
        Ok(c) => c,
        Err(e) => {
            return controllers
                .iter()
                .map(|_| Err(setup_err(e.clone())))
                .collect();
        }
    };
    let mu = sc.spec.controller.prior_mu();
    let prepared = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let setup = sc.spec.setup(hand).map_err(setup_err)?;
        let mut trial = sc.spec.trial(hand).map_err(setup_err)?;
        trial.record = record;
        let closed = crate::runner::Trial::close(hand, &setup, &trial, &stop).map_err(sim_err)?;
        Ok((trial, closed))
    }))
    .unwrap_or_else(|p| Err(panicked(&sc.path, p)));
    let Ok((trial, closed)) = prepared else {
        // The closing failed: each controller's own run reports it as it always has.
        return controllers
            .iter()
            .map(|c| {
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    let mut ctl = c.build(hand, &pitches, &cfg, mu);
                    run_with(sc, ctl.as_mut(), &stop, record)
                }))
                .unwrap_or_else(|p| Err(panicked(&sc.path, p)))
            })
            .collect();
    };
    // The controllers' main phases, sharing the trajectory while they agree (see
    // `runner::run_shared`); a controller that cannot be built reports its panic.
    let mut built: Vec<Result<Box<dyn crate::refine::Controller>, RunError>> = controllers
        .iter()
        .map(|c| {
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                c.build(hand, &pitches, &cfg, mu)
            }))
            .map_err(|p| panicked(&sc.path, p))
        })
        .collect();
    let ctls: Vec<&mut dyn crate::refine::Controller> = built
        .iter_mut()
        .filter_map(|b| b.as_mut().ok())
        .map(|c| &mut **c as &mut dyn crate::refine::Controller)
        .collect();
    let mut runs = crate::runner::run_shared(hand, &trial, ctls, &closed).into_iter();
    built
        .into_iter()
        .map(|b| {
            let ctl = b?;
            match runs.next().expect("one run per built controller") {
                Ok(outcome) => scored(sc, ctl.as_ref(), outcome),
                Err(crate::runner::MemberFailure::Sim(e)) => Err(sim_err(e)),
                Err(crate::runner::MemberFailure::Panicked(m)) => Err(panic_error(&sc.path, &m)),
            }
        })
        .collect()
}

/// The scenario files of a folder (`*.toml`, sorted), or the files given.
pub fn collect(args: &[PathBuf]) -> Result<Vec<PathBuf>, ScenarioError> {
    let mut out = Vec::new();
    for a in args {
        let a = resolve(a);
        if a.is_dir() {
            let rd = std::fs::read_dir(&a).map_err(|source| ScenarioError::Io {
                path: a.clone(),
                source,
            })?;
            let mut files: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("toml"))
                .collect();
            files.sort();
            out.extend(files);
        } else {
            out.push(a);
        }
    }
    Ok(out)
}

/// How one case of a JUnit report ended.
#[derive(Clone, Debug, PartialEq)]
pub enum CaseResult {
    /// Every expectation held.
    Passed,
    /// An expectation failed: which, and by how much.
    Failed(String),
    /// The case could not run: why.
    Error(String),
}

/// One case of a JUnit report.
#[derive(Clone, Debug, PartialEq)]
pub struct JunitCase {
    /// The scenario's file name.
    pub name: String,
    /// How it ended.
    pub result: CaseResult,
    /// Wall time, s.
    pub seconds: f64,
}

/// JUnit XML for a set of results.
pub fn junit_xml(suite: &str, cases: &[JunitCase]) -> String {
    let esc = |s: &str| {
        s.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
            .replace('"', "&quot;")
    };
    let failures = cases
        .iter()
        .filter(|c| matches!(c.result, CaseResult::Failed(_)))
        .count();
    let errors = cases
        .iter()
        .filter(|c| matches!(c.result, CaseResult::Error(_)))
        .count();
    let mut s = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuite name=\"{}\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\">\n",
        esc(suite),
        cases.len()
    );
    for c in cases {
        s.push_str(&format!(
            "  <testcase name=\"{}\" classname=\"{}\" time=\"{:.3}\"",
            esc(&c.name),
            esc(suite),
            c.seconds
        ));
        match &c.result {
            CaseResult::Passed => s.push_str("/>\n"),
            CaseResult::Failed(msg) => s.push_str(&format!(
                ">\n    <failure message=\"{}\"/>\n  </testcase>\n",
                esc(msg)
            )),
            CaseResult::Error(e) => s.push_str(&format!(
                ">\n    <error message=\"{}\"/>\n  </testcase>\n",
                esc(e)
            )),
        }
    }
    s.push_str("</testsuite>\n");
    s
}
