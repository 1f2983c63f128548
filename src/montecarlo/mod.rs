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
use crate::refine::ControllerKind;
use crate::scenario::{LoadedScenario, ParamSpec, Sampler, Scenario, ScenarioError};
use crate::validate::FieldError;
use serde::{Deserialize, Serialize};
use stats::{Spread, Z95, mcnemar_exact, wilson};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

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

/// A slice of a study: the trials `i` with `i % count == index` (0-based `index`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which slice, 0-based (a Slurm array index or a Kubernetes completion index).
    pub index: u64,
    /// How many slices.
    pub count: u64,
}

impl Shard {
    /// Whether trial `i` belongs to this slice.
    pub fn contains(&self, i: u64) -> bool {
        i % self.count == self.index
    }
}

/// A shard that is not `K/N` with 0 <= K < N.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("expected K/N with integers 0 <= K < N (e.g. 0/4), got '{0}'")]
pub struct BadShard(pub String);

impl std::str::FromStr for Shard {
    type Err = BadShard;
    /// Parses `K/N` with 0 <= K < N.
    fn from_str(s: &str) -> Result<Shard, BadShard> {
        let bad = || BadShard(s.to_string());
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (u64, u64) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if n == 0 || k >= n {
            return Err(bad());
        }
        Ok(Shard { index: k, count: n })
    }
}

/// What a study is: written to `study.json`; a resumed run or a merge must match it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StudyInfo {
    /// The scenario's file name.
    pub scenario: String,
    /// FNV-1a 64 of the scenario file's bytes, hex.
    pub scenario_hash: String,
    /// Study seed.
    pub seed: u64,
    /// Trials in the whole study.
    pub trials: u64,
    /// Controllers, in order.
    pub controllers: Vec<ControllerKind>,
    /// The sampled parameters.
    pub params: Vec<ParamSpec>,
    /// Bins per robustness curve.
    pub bins: usize,
    /// The slice this folder holds (`None`: the whole study).
    pub shard: Option<Shard>,
    /// tactile-grasp version.
    pub version: String,
}

impl StudyInfo {
    /// Trials in this folder's slice (all of them when not sharded).
    pub fn trials_in_slice(&self) -> u64 {
        match self.shard {
            None => self.trials,
            Some(s) => (0..self.trials).filter(|i| s.contains(*i)).count() as u64,
        }
    }
}

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    h
}

/// A loaded study: the scenario, its sampler and the hand.
#[derive(Debug, Clone)]
pub struct Study {
    /// The scenario file.
    pub path: PathBuf,
    /// The base scenario and its distributions.
    pub sampler: Sampler,
    /// The hand (sensor overrides of the base scenario applied).
    pub hand: HandModel,
    /// FNV-1a 64 of the file, hex.
    pub hash: String,
}

impl Study {
    /// Loads and validates a study file (a scenario with a `[montecarlo]` table).
    pub fn load(path: &Path) -> Result<Study, StudyError> {
        let sc = crate::scenario::load(path)?;
        let text = crate::validate::read_capped(path).map_err(|e| file_err(path, e))?;
        let text_s = String::from_utf8_lossy(&text);
        let sampler = Sampler::new(&sc.spec, &text_s, path)?;
        Ok(Study {
            path: path.to_path_buf(),
            sampler,
            hand: sc.hand,
            hash: format!("{:016x}", fnv1a(&text)),
        })
    }

    /// The study's identity for these options.
    pub fn info(&self, opts: &RunOptions) -> StudyInfo {
        StudyInfo {
            scenario: self
                .path
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            scenario_hash: self.hash.clone(),
            seed: opts.seed,
            trials: opts.trials,
            controllers: opts.controllers.clone(),
            params: self.sampler.spec.params.clone(),
            bins: self.sampler.spec.bins,
            shard: opts.shard,
            version: env!("CARGO_PKG_VERSION").into(),
        }
    }

    /// Runs trial `i` under every controller.
    pub fn run_trial(&self, seed: u64, i: u64, controllers: &[ControllerKind]) -> TrialRecord {
        let d = self.sampler.draw(seed, i);
        let params = self
            .sampler
            .spec
            .params
            .iter()
            .zip(&d.values)
            .filter(|(_, v)| v.is_finite())
            .map(|(p, v)| (p.label().to_string(), *v))
            .collect();
        let mut rec = TrialRecord {
            trial: i,
            seed: d.seed,
            params,
            invalid: None,
            results: Vec::new(),
        };
        let spec = match d.scenario {
            Ok(s) => s,
            Err(e) => {
                rec.invalid = Some(e);
                return rec;
            }
        };
        let hand = crate::scenario::hand_with_overrides(&self.hand, &spec);
        for c in controllers {
            let mut s = spec.clone();
            s.controller.name = *c;
            rec.results.push(run_controller(&self.path, s, &hand));
        }
        rec
    }
}

fn fin(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn run_controller(path: &Path, spec: Scenario, hand: &HandModel) -> ControllerResult {
    let name = spec.controller.name;
    let starts = spec.perturbation_times();
    let sc = LoadedScenario {
        path: path.to_path_buf(),
        spec,
        hand: hand.clone(),
    };
    let run = crate::scenario::execute_catching(&sc);
    match run {
        Err(e) => ControllerResult {
            controller: name,
            success: false,
            outcome: None,
            error: Some(crate::model::one_line(&e.to_string())),
        },
        Ok(run) => {
            let o = &run.outcome;
            let min_margin = o
                .ticks
                .iter()
                .map(|t| t.min_true_margin)
                .fold(f64::INFINITY, f64::min);
            let failed: Vec<String> = run
                .checks
                .iter()
                .filter(|c| !c.pass)
                .map(|c| c.name.clone())
                .collect();
            let success = if run.checks.is_empty() {
                o.held
            } else {
                failed.is_empty()
            };
            ControllerResult {
                controller: name,
                success,
                error: o.diverged.then(|| "the physics diverged".to_string()),
                outcome: Some(TrialMetrics {
                    result: o.outcome,
                    held: o.held,
                    dropped: o.dropped,
                    diverged: o.diverged,
                    max_slip: fin(o.max_slip),
                    contact_slip: fin(o.contact_slip),
                    final_slip: fin(o.final_slip),
                    min_margin: fin(min_margin),
                    recovered_after: o
                        .margin_recovered_at
                        .iter()
                        .zip(&starts)
                        // To the microsecond: the step times carry float noise.
                        .map(|(r, t)| r.map(|r| ((r - t) * 1e6).round() / 1e6))
                        .collect(),
                    failed_checks: failed,
                    statuses: o
                        .statuses
                        .iter()
                        .map(|(k, v)| (k.name().to_string(), *v))
                        .collect(),
                    slip_flag: SlipFlagCounts {
                        tp: o.slip_score.confusion.true_positive,
                        fp: o.slip_score.confusion.false_positive,
                        fn_: o.slip_score.confusion.false_negative,
                        episodes: o.slip_score.episodes,
                        detected: o.slip_score.detected,
                        // To the microsecond, like the recovery times.
                        median_delay: o.slip_score.median_delay.map(|d| (d * 1e6).round() / 1e6),
                    },
                    settled_margin_share: o.settling.margin_share,
                    force_ripple: o.settling.force_ripple.and_then(fin),
                }),
            }
        }
    }
}

/// One line of `trials.jsonl`: a trial's draw and its result under each controller.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TrialRecord {
    /// Trial index.
    pub trial: u64,
    /// The scenario seed the trial ran with.
    pub seed: u64,
    /// The drawn parameter values, by name.
    pub params: BTreeMap<String, f64>,
    /// Why the draw is not a valid scenario (the trial is left out of the statistics).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub invalid: Option<String>,
    /// Per controller, in the study's order.
    pub results: Vec<ControllerResult>,
}

/// One controller's result on a trial.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ControllerResult {
    /// The controller.
    pub controller: ControllerKind,
    /// Every `[expect]` check passed (held, when the scenario has none); false on error.
    pub success: bool,
    /// What happened (absent when the trial could not run).
    pub outcome: Option<TrialMetrics>,
    /// A panic, a failed setup or a diverged simulation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The figures of one controller's trial. Lengths in m, forces in N, times in s; `None`
/// for a value that was not finite.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TrialMetrics {
    /// What happened to the object (`held`, `lost`, `dropped`, `diverged`: see
    /// [`crate::outcome`]).
    pub result: crate::outcome::GraspOutcome,
    /// Held: enough pads in true contact at the end, within `held_within` of the plan.
    pub held: bool,
    /// Nothing of the hand touches the object at the end.
    pub dropped: bool,
    /// The physics diverged.
    pub diverged: bool,
    /// Largest displacement in the palm frame.
    pub max_slip: Option<f64>,
    /// Largest sliding distance at one pad.
    pub contact_slip: Option<f64>,
    /// Final displacement.
    pub final_slip: Option<f64>,
    /// Least true friction margin over the planned pads during the main phase.
    pub min_margin: Option<f64>,
    /// Per perturbation: how long after its start the true margin came back above
    /// `runner::RECOVERY_MARGIN` to stay (`None`: never).
    pub recovered_after: Vec<Option<f64>>,
    /// The `[expect]` checks that failed.
    pub failed_checks: Vec<String>,
    /// Controller statuses, counted.
    pub statuses: BTreeMap<String, u64>,
    /// The slip flag against true slip over the trial.
    #[serde(default)]
    pub slip_flag: SlipFlagCounts,
    /// Share of the settled ticks (from 0.3 s after each perturbation's end) whose true
    /// minimum margin is above 0.01 N: see [`crate::metrics::Settling`].
    #[serde(default)]
    pub settled_margin_share: Option<f64>,
    /// The normal forces' oscillation above 3 Hz in the settled window, as a share of
    /// their mean (the worst planned pad).
    #[serde(default)]
    pub force_ripple: Option<f64>,
}

/// One trial's slip flag against true slip (per pad per tick).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct SlipFlagCounts {
    /// Flagged and sliding.
    pub tp: u64,
    /// Flagged, not sliding.
    pub fp: u64,
    /// Not flagged, sliding.
    pub fn_: u64,
    /// Episodes of true slip.
    pub episodes: u64,
    /// Episodes flagged during them.
    pub detected: u64,
    /// Median detection delay over the detected episodes, s.
    pub median_delay: Option<f64>,
}

/// How to show progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    /// A bar with rate and ETA on a terminal, plain lines otherwise.
    Auto,
    /// Plain lines on stderr.
    Lines,
    /// Nothing.
    Quiet,
}

/// Options of a run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Trials in the study.
    pub trials: u64,
    /// Study seed.
    pub seed: u64,
    /// Worker threads (>= 1).
    pub jobs: usize,
    /// Controllers, in order.
    pub controllers: Vec<ControllerKind>,
    /// Output folder.
    pub out: PathBuf,
    /// Continue the run in `out`.
    pub resume: bool,
    /// Run only this slice.
    pub shard: Option<Shard>,
    /// Progress display.
    pub progress: Progress,
}

/// Most trials one study may hold.
pub const MAX_TRIALS: u64 = 10_000_000;
/// Most worker threads.
pub const MAX_JOBS: usize = 256;

impl RunOptions {
    /// Checks the options: 1..=[`MAX_TRIALS`] trials, 1..=[`MAX_JOBS`] jobs, at least one
    /// controller, each once.
    pub fn validate(&self) -> Result<(), FieldError> {
        crate::validate::count_within(self.trials, 1, MAX_TRIALS, "trials")?;
        crate::validate::count_within(self.jobs, 1, MAX_JOBS, "jobs")?;
        if self.controllers.is_empty() {
            return Err(FieldError::new("controllers", "expected at least one"));
        }
        for (i, c) in self.controllers.iter().enumerate() {
            if self.controllers[..i].contains(c) {
                return Err(FieldError::new(
                    "controllers",
                    format!("'{c}' is listed twice (each controller runs once per trial)"),
                ));
            }
        }
        Ok(())
    }
}

/// What a run did.
#[derive(Debug)]
pub struct RunReport {
    /// The statistics over every finished trial in the folder.
    pub summary: Summary,
    /// Trials run by this invocation.
    pub ran: u64,
    /// Trials found finished when resuming.
    pub resumed: u64,
    /// Stopped by the stop flag before every trial was run.
    pub interrupted: bool,
    /// Wall time of this invocation, s.
    pub wall: f64,
}

/// Reads `trials.jsonl`: the records and their lines (a torn last line, from a killed run,
/// is dropped).
fn read_trials(path: &Path) -> Result<BTreeMap<u64, (String, TrialRecord)>, StudyError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(file_err(path, e)),
    };
    let mut out = BTreeMap::new();
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    for (k, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<TrialRecord>(line) {
            Ok(r) => {
                if out.insert(r.trial, (line.to_string(), r)).is_some() {
                    return Err(file_err(
                        path,
                        format!("line {}: trial {} appears twice", k + 1, line_trial(line)),
                    ));
                }
            }
            Err(_) if k + 1 == lines.len() && !complete => {
                eprintln!(
                    "warning: {}: dropping the torn last line (an interrupted write)",
                    path.display()
                );
            }
            Err(e) => {
                return Err(file_err(
                    path,
                    format!("line {}: not a trial record: {e}", k + 1),
                ));
            }
        }
    }
    Ok(out)
}

fn line_trial(line: &str) -> String {
    serde_json::from_str::<serde_json::Value>(line)
        .ok()
        .and_then(|v| v.get("trial").map(|t| t.to_string()))
        .unwrap_or_else(|| "?".into())
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), StudyError> {
    crate::report::write_atomic(path, bytes).map_err(|e| file_err(&e.path, e.source))
}

fn json_pretty<T: Serialize>(v: &T) -> String {
    let mut s = serde_json::to_string_pretty(v).expect("plain data serializes");
    s.push('\n');
    s
}

/// The first field in which two study descriptions differ.
fn differs(a: &StudyInfo, b: &StudyInfo) -> Option<&'static str> {
    if a.scenario != b.scenario {
        Some("scenario")
    } else if a.scenario_hash != b.scenario_hash {
        Some("scenario_hash (the scenario file changed)")
    } else if a.seed != b.seed {
        Some("seed")
    } else if a.trials != b.trials {
        Some("trials")
    } else if a.controllers != b.controllers {
        Some("controllers")
    } else if a.params != b.params || a.bins != b.bins {
        Some("params")
    } else if a.shard != b.shard {
        Some("shard")
    } else if a.version != b.version {
        Some("version")
    } else {
        None
    }
}

/// Runs (or resumes) a study into `opts.out`. Trials are run on `opts.jobs` threads; each
/// finished trial is appended to `trials.jsonl` and flushed. When `stop` becomes true no
/// new trial starts; the ones running finish and are kept.
pub fn run(study: &Study, opts: &RunOptions, stop: &AtomicBool) -> Result<RunReport, StudyError> {
    let t0 = std::time::Instant::now();
    opts.validate()?;
    let info = study.info(opts);
    let dir = &opts.out;
    std::fs::create_dir_all(dir).map_err(|e| file_err(dir, e))?;
    let study_path = dir.join("study.json");
    let trials_path = dir.join("trials.jsonl");
    let mut lines = BTreeMap::new();
    if opts.resume {
        match std::fs::read_to_string(&study_path) {
            Ok(text) => {
                let old: StudyInfo = serde_json::from_str(&text)
                    .map_err(|e| file_err(&study_path, format!("not a study description: {e}")))?;
                if let Some(f) = differs(&old, &info) {
                    return Err(StudyError::Different {
                        path: study_path,
                        field: f,
                    });
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(file_err(&study_path, e)),
        }
        for (i, (line, rec)) in read_trials(&trials_path)? {
            if i >= info.trials || info.shard.is_some_and(|s| !s.contains(i)) {
                return Err(file_err(
                    &trials_path,
                    format!("trial {i} is not part of this study or slice"),
                ));
            }
            lines.insert(i, (line, rec));
        }
    } else if std::fs::metadata(&trials_path).is_ok_and(|m| m.len() > 0) {
        return Err(StudyError::Exists { path: trials_path });
    }
    write_atomic(&study_path, json_pretty(&info).as_bytes())?;
    // Start the append-only log from the records kept (drops a torn line).
    let mut kept = String::new();
    for (line, _) in lines.values() {
        kept.push_str(line);
        kept.push('\n');
    }
    write_atomic(&trials_path, kept.as_bytes())?;
    let resumed = lines.len() as u64;
    let todo: Vec<u64> = (0..info.trials)
        .filter(|i| info.shard.is_none_or(|s| s.contains(*i)))
        .filter(|i| !lines.contains_key(i))
        .collect();

    let mut log = std::fs::OpenOptions::new()
        .append(true)
        .open(&trials_path)
        .map_err(|e| file_err(&trials_path, e))?;
    let mut bar = ProgressShow::new(opts.progress, todo.len() as u64, resumed);
    let mut write_error = None;
    let mut ran = 0u64;
    crate::pool::run(
        &todo,
        opts.jobs,
        stop,
        |&i| study.run_trial(opts.seed, i, &opts.controllers),
        |_, rec| {
            let mut line = serde_json::to_string(&rec).expect("plain data serializes");
            line.push('\n');
            // One write per record: a kill can tear at most the line being written.
            if let Err(e) = log.write_all(line.as_bytes()).and_then(|_| log.flush()) {
                write_error.get_or_insert(file_err(&trials_path, e));
                return false;
            }
            line.pop();
            ran += 1;
            bar.tick(&rec);
            lines.insert(rec.trial, (line, rec));
            true
        },
    );
    bar.finish();
    if let Some(e) = write_error {
        return Err(e);
    }
    let interrupted = (lines.len() as u64) < info.trials_in_slice();
    let summary = write_outputs(dir, &info, &lines)?;
    let wall = t0.elapsed().as_secs_f64();
    let timing = serde_json::json!({
        "wall_s": wall,
        "trials_run": ran,
        "trials_per_min": if wall > 0.0 { ran as f64 / wall * 60.0 } else { 0.0 },
        "controller_runs_per_min": if wall > 0.0 { (ran as f64 * opts.controllers.len() as f64) / wall * 60.0 } else { 0.0 },
        "jobs": opts.jobs,
        "peak_rss_mib": peak_rss_mib(),
    });
    write_atomic(&dir.join("timing.json"), json_pretty(&timing).as_bytes())?;
    Ok(RunReport {
        summary,
        ran,
        resumed,
        interrupted,
        wall,
    })
}

/// Peak resident memory of this process, MiB (Linux `ru_maxrss`; `None` elsewhere).
pub fn peak_rss_mib() -> Option<f64> {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: getrusage writes into the zeroed struct we own.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } == 0 {
            return Some(u.ru_maxrss as f64 / 1024.0);
        }
    }
    None
}

/// Rewrites `trials.jsonl` sorted and writes the statistics.
fn write_outputs(
    dir: &Path,
    info: &StudyInfo,
    lines: &BTreeMap<u64, (String, TrialRecord)>,
) -> Result<Summary, StudyError> {
    let mut all = String::new();
    for (line, _) in lines.values() {
        all.push_str(line);
        all.push('\n');
    }
    write_atomic(&dir.join("trials.jsonl"), all.as_bytes())?;
    let records: Vec<&TrialRecord> = lines.values().map(|(_, r)| r).collect();
    let summary = summarize(info, &records);
    write_atomic(&dir.join("curves.csv"), curves_csv(&summary).as_bytes())?;
    for c in &summary.curves {
        let file = dir.join(format!("curve_{}.png", file_stem(&c.param)));
        let series: Vec<crate::plots::CurveSeries> = c
            .controllers
            .iter()
            .map(|(name, bins)| {
                (
                    name.to_string(),
                    c.bins
                        .iter()
                        .zip(bins)
                        .filter(|(_, b)| b.n > 0)
                        .map(|(e, b)| (e.centre, b.rate, b.ci95[0], b.ci95[1]))
                        .collect(),
                )
            })
            .collect();
        crate::plots::robustness_plot(
            &format!(
                "success against {} ({} trials)",
                c.param, summary.valid_trials
            ),
            &c.param,
            (
                c.bins.first().map_or(0.0, |b| b.lo),
                c.bins.last().map_or(1.0, |b| b.hi),
            ),
            &series,
            &file,
        )
        .map_err(|e| file_err(&file, e))?;
    }
    write_atomic(&dir.join("summary.json"), json_pretty(&summary).as_bytes())?;
    Ok(summary)
}

fn file_stem(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// Per-controller statistics.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ControllerStats {
    /// The controller.
    pub controller: ControllerKind,
    /// Valid trials.
    pub trials: u64,
    /// Trials that met every expectation.
    pub successes: u64,
    /// successes / trials.
    pub rate: f64,
    /// Wilson 95% interval of the rate.
    pub ci95: [f64; 2],
    /// Trials where the object was held.
    pub held: u64,
    /// Trials that errored (panic, failed setup, diverged); counted as failures.
    pub errors: u64,
    /// Largest displacement per trial, m.
    pub max_slip: Option<Spread>,
    /// Largest sliding at a pad per trial, m.
    pub contact_slip: Option<Spread>,
    /// Least true friction margin per trial, N.
    pub min_margin: Option<Spread>,
    /// Time for the true margin to come back after the first perturbation, s (trials where
    /// it came back).
    pub recovery_time: Option<Spread>,
    /// Trials where the margin never came back after the first perturbation.
    pub never_recovered: u64,
    /// Slip flag precision pooled over every pad-tick of every trial (`None`: nothing
    /// flagged).
    pub slip_precision: Option<f64>,
    /// Slip flag recall, pooled likewise (`None`: nothing slid).
    pub slip_recall: Option<f64>,
    /// Episodes of true slip, over all trials.
    pub slip_episodes: u64,
    /// Of those, detected.
    pub slip_detected: u64,
    /// Per-trial median detection delays, s.
    pub slip_delay: Option<Spread>,
}

/// A paired comparison of two controllers over the same trials.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PairStats {
    /// First controller.
    pub a: ControllerKind,
    /// Second controller.
    pub b: ControllerKind,
    /// Both succeeded.
    pub both: u64,
    /// Only `a` succeeded.
    pub only_a: u64,
    /// Only `b` succeeded.
    pub only_b: u64,
    /// Neither did.
    pub neither: u64,
    /// Success rate of `a` minus that of `b`.
    pub difference: f64,
    /// Exact two-sided McNemar p-value.
    pub p_value: f64,
}

/// One bin of a robustness curve.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct BinEdge {
    /// Lower edge.
    pub lo: f64,
    /// Upper edge.
    pub hi: f64,
    /// Where it is plotted (geometric centre for log-uniform).
    pub centre: f64,
}

/// One controller's count in one bin.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct BinCount {
    /// Trials in the bin.
    pub n: u64,
    /// Successes.
    pub successes: u64,
    /// successes / n (NaN-free: 0 for an empty bin).
    pub rate: f64,
    /// Wilson 95% interval.
    pub ci95: [f64; 2],
}

/// Success against one sampled parameter, binned.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Curve {
    /// The parameter.
    pub param: String,
    /// The bins.
    pub bins: Vec<BinEdge>,
    /// Per controller: counts per bin.
    pub controllers: Vec<(ControllerKind, Vec<BinCount>)>,
}

/// The statistics of a study (`summary.json`): a pure function of the study description
/// and the records.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary {
    /// The study (shard included).
    pub study: StudyInfo,
    /// Trials finished.
    pub trials_done: u64,
    /// Trials whose draw was not a valid scenario (left out).
    pub invalid_draws: u64,
    /// Trials in the statistics.
    pub valid_trials: u64,
    /// Per controller.
    pub controllers: Vec<ControllerStats>,
    /// Every pair of controllers.
    pub paired: Vec<PairStats>,
    /// Robustness curves, one per parameter.
    pub curves: Vec<Curve>,
}

fn bins_for(p: &ParamSpec, n: usize) -> Vec<BinEdge> {
    use crate::scenario::DistKind;
    if p.dist == DistKind::Choice {
        let mut v = p.values.clone().unwrap_or_default();
        v.sort_by(f64::total_cmp);
        v.dedup();
        return v
            .into_iter()
            .map(|x| BinEdge {
                lo: x,
                hi: x,
                centre: x,
            })
            .collect();
    }
    let (lo, hi) = p.range();
    let log = p.dist == DistKind::LogUniform;
    let at = |k: usize| {
        let f = k as f64 / n as f64;
        if log {
            (lo.ln() + f * (hi.ln() - lo.ln())).exp()
        } else {
            lo + f * (hi - lo)
        }
    };
    (0..n)
        .map(|k| {
            let (a, b) = (at(k), at(k + 1));
            BinEdge {
                lo: a,
                hi: b,
                centre: if log { (a * b).sqrt() } else { 0.5 * (a + b) },
            }
        })
        .collect()
}

fn bin_of(p: &ParamSpec, edges: &[BinEdge], x: f64) -> usize {
    use crate::scenario::DistKind;
    if p.dist == DistKind::Choice {
        return edges
            .iter()
            .position(|e| e.lo == x)
            .unwrap_or(edges.len() - 1);
    }
    // Values beyond the ends (an untruncated normal's tails) fall in the end bins.
    edges
        .iter()
        .position(|e| x < e.hi)
        .unwrap_or(edges.len() - 1)
}

/// The statistics of a set of records.
pub fn summarize(info: &StudyInfo, records: &[&TrialRecord]) -> Summary {
    let valid: Vec<&TrialRecord> = records
        .iter()
        .copied()
        .filter(|r| r.invalid.is_none() && r.results.len() == info.controllers.len())
        .collect();
    fn result(r: &TrialRecord, c: usize) -> &ControllerResult {
        &r.results[c]
    }
    let controllers = info
        .controllers
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let rs: Vec<&ControllerResult> = valid.iter().map(|r| result(r, c)).collect();
            let n = rs.len() as u64;
            let k = rs.iter().filter(|r| r.success).count() as u64;
            let outs: Vec<&TrialMetrics> = rs.iter().filter_map(|r| r.outcome.as_ref()).collect();
            let first_p = |m: &TrialMetrics| m.recovered_after.first().copied();
            ControllerStats {
                controller: *name,
                trials: n,
                successes: k,
                rate: if n > 0 { k as f64 / n as f64 } else { 0.0 },
                ci95: wilson(k, n, Z95).into(),
                held: outs.iter().filter(|m| m.held).count() as u64,
                errors: rs.iter().filter(|r| r.error.is_some()).count() as u64,
                max_slip: Spread::of(outs.iter().filter_map(|m| m.max_slip)),
                contact_slip: Spread::of(outs.iter().filter_map(|m| m.contact_slip)),
                min_margin: Spread::of(outs.iter().filter_map(|m| m.min_margin)),
                recovery_time: Spread::of(outs.iter().filter_map(|m| first_p(m).flatten())),
                never_recovered: outs
                    .iter()
                    .filter(|m| matches!(first_p(m), Some(None)))
                    .count() as u64,
                slip_precision: {
                    let (tp, fp) = outs
                        .iter()
                        .fold((0, 0), |(a, b), m| (a + m.slip_flag.tp, b + m.slip_flag.fp));
                    (tp + fp > 0).then(|| tp as f64 / (tp + fp) as f64)
                },
                slip_recall: {
                    let (tp, fn_) = outs.iter().fold((0, 0), |(a, b), m| {
                        (a + m.slip_flag.tp, b + m.slip_flag.fn_)
                    });
                    (tp + fn_ > 0).then(|| tp as f64 / (tp + fn_) as f64)
                },
                slip_episodes: outs.iter().map(|m| m.slip_flag.episodes).sum(),
                slip_detected: outs.iter().map(|m| m.slip_flag.detected).sum(),
                slip_delay: Spread::of(outs.iter().filter_map(|m| m.slip_flag.median_delay)),
            }
        })
        .collect();
    let mut paired = Vec::new();
    for a in 0..info.controllers.len() {
        for b in a + 1..info.controllers.len() {
            let (mut both, mut oa, mut ob, mut neither) = (0, 0, 0, 0);
            for r in &valid {
                match (result(r, a).success, result(r, b).success) {
                    (true, true) => both += 1,
                    (true, false) => oa += 1,
                    (false, true) => ob += 1,
                    (false, false) => neither += 1,
                }
            }
            let n = valid.len().max(1) as f64;
            paired.push(PairStats {
                a: info.controllers[a],
                b: info.controllers[b],
                both,
                only_a: oa,
                only_b: ob,
                neither,
                difference: (oa as f64 - ob as f64) / n,
                p_value: mcnemar_exact(oa, ob),
            });
        }
    }
    let curves = info
        .params
        .iter()
        .map(|p| {
            let edges = bins_for(p, info.bins);
            let controllers = info
                .controllers
                .iter()
                .enumerate()
                .map(|(c, name)| {
                    let mut n = vec![0u64; edges.len()];
                    let mut k = vec![0u64; edges.len()];
                    for r in &valid {
                        if let Some(&x) = r.params.get(p.label()) {
                            let b = bin_of(p, &edges, x);
                            n[b] += 1;
                            k[b] += result(r, c).success as u64;
                        }
                    }
                    let counts = n
                        .iter()
                        .zip(&k)
                        .map(|(&n, &k)| BinCount {
                            n,
                            successes: k,
                            rate: if n > 0 { k as f64 / n as f64 } else { 0.0 },
                            ci95: wilson(k, n, Z95).into(),
                        })
                        .collect();
                    (*name, counts)
                })
                .collect();
            Curve {
                param: p.label().to_string(),
                bins: edges,
                controllers,
            }
        })
        .collect();
    Summary {
        study: info.clone(),
        trials_done: records.len() as u64,
        invalid_draws: records.iter().filter(|r| r.invalid.is_some()).count() as u64,
        valid_trials: valid.len() as u64,
        controllers,
        paired,
        curves,
    }
}

/// `curves.csv`: one row per parameter, bin and controller.
pub fn curves_csv(s: &Summary) -> String {
    let mut out =
        String::from("param,bin,lo,hi,centre,controller,n,successes,rate,ci95_lo,ci95_hi\n");
    for c in &s.curves {
        for (name, counts) in &c.controllers {
            for (b, (e, k)) in c.bins.iter().zip(counts).enumerate() {
                out.push_str(&format!(
                    "{},{b},{},{},{},{name},{},{},{},{},{}\n",
                    c.param, e.lo, e.hi, e.centre, k.n, k.successes, k.rate, k.ci95[0], k.ci95[1]
                ));
            }
        }
    }
    out
}

/// The short table printed on stdout.
pub fn table(s: &Summary) -> String {
    let mm = |x: &Option<Spread>, f: fn(&Spread) -> f64| {
        x.as_ref()
            .map(|s| format!("{:.1}", f(s) * 1e3))
            .unwrap_or_else(|| "-".into())
    };

    let mut out = format!(
        "{} trials ({} invalid draws left out), seed {}\n",
        s.trials_done, s.invalid_draws, s.study.seed
    );
    out.push_str(&format!(
        "{:<10} {:>9} {:>15} {:>16} {:>16} {:>17} {:>6}\n",
        "controller",
        "success",
        "95% CI",
        "slip mm p50/p95",
        "pad mm p50/p95",
        "margin back, p50",
        "errors"
    ));
    for c in &s.controllers {
        out.push_str(&format!(
            "{:<10} {:>9} {:>15} {:>16} {:>16} {:>17} {:>6}\n",
            c.controller,
            format!("{}/{}", c.successes, c.trials),
            format!("[{:.2}, {:.2}]", c.ci95[0], c.ci95[1]),
            format!(
                "{}/{}",
                mm(&c.max_slip, |s| s.median),
                mm(&c.max_slip, |s| s.p95)
            ),
            format!(
                "{}/{}",
                mm(&c.contact_slip, |s| s.median),
                mm(&c.contact_slip, |s| s.p95)
            ),
            match &c.recovery_time {
                Some(r) => format!("{}/{} {:.2} s", r.n, c.trials, r.median),
                None => "-".into(),
            },
            c.errors
        ));
    }
    let pct = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.0}%", v * 100.0));
    for c in &s.controllers {
        out.push_str(&format!(
            "{:<10} slip flag: precision {}, recall {}, {}/{} episodes detected, delay p50 {}\n",
            c.controller,
            pct(c.slip_precision),
            pct(c.slip_recall),
            c.slip_detected,
            c.slip_episodes,
            c.slip_delay
                .as_ref()
                .map_or("-".to_string(), |d| format!("{:.0} ms", d.median * 1e3)),
        ));
    }
    for p in &s.paired {
        out.push_str(&format!(
            "{} vs {}: {:+.3} success (only {} {}, only {} {}), McNemar p = {:.3e}\n",
            p.a, p.b, p.difference, p.a, p.only_a, p.b, p.only_b, p.p_value
        ));
    }
    out
}

/// Combines the slices of a sharded study (folders written with `--shard K/N`) into `out`:
/// the same `study.json`, `trials.jsonl`, `summary.json` and curves as one unsharded run.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Summary, StudyError> {
    if dirs.is_empty() {
        return Err(StudyError::NoShards);
    }
    let mut infos = Vec::new();
    for d in dirs {
        let p = d.join("study.json");
        let text = std::fs::read_to_string(&p).map_err(|e| file_err(&p, e))?;
        let info: StudyInfo = serde_json::from_str(&text)
            .map_err(|e| file_err(&p, format!("not a study description: {e}")))?;
        infos.push((d, info));
    }
    let first = infos[0].1.clone();
    let Some(shard0) = first.shard else {
        return Err(file_err(
            &infos[0].0.join("study.json"),
            "not a shard (its study.json names no slice)",
        ));
    };
    let mut seen = vec![None; shard0.count as usize];
    let mut lines = BTreeMap::new();
    for (d, info) in &infos {
        let p = d.join("study.json");
        let Some(sh) = info.shard else {
            return Err(file_err(&p, "not a shard (its study.json names no slice)"));
        };
        let mut a = info.clone();
        a.shard = first.shard;
        if let Some(f) = differs(&a, &first) {
            return Err(file_err(
                &p,
                format!(
                    "a different study from {} ({f} differs)",
                    infos[0].0.display()
                ),
            ));
        }
        if sh.count != shard0.count {
            return Err(file_err(
                &p,
                format!(
                    "shard {}/{} does not go with {}/{}",
                    sh.index, sh.count, shard0.index, shard0.count
                ),
            ));
        }
        if let Some(other) = seen[sh.index as usize].replace(d.to_path_buf()) {
            return Err(file_err(
                &p,
                format!(
                    "shard {}/{} is also in {}",
                    sh.index,
                    sh.count,
                    other.display()
                ),
            ));
        }
        let recs = read_trials(&d.join("trials.jsonl"))?;
        let want = info.trials_in_slice();
        if (recs.len() as u64) < want {
            return Err(file_err(
                &d.join("trials.jsonl"),
                format!(
                    "shard {}/{} has {} of its {want} trials; finish it (resume it) before merging",
                    sh.index,
                    sh.count,
                    recs.len()
                ),
            ));
        }
        for (i, v) in recs {
            if !sh.contains(i) || i >= info.trials {
                return Err(file_err(
                    &d.join("trials.jsonl"),
                    format!("trial {i} is not part of shard {}/{}", sh.index, sh.count),
                ));
            }
            lines.insert(i, v);
        }
    }
    if let Some(k) = seen.iter().position(|s| s.is_none()) {
        return Err(StudyError::MissingShard {
            index: k as u64,
            count: shard0.count,
        });
    }
    let mut info = first;
    info.shard = None;
    std::fs::create_dir_all(out).map_err(|e| file_err(out, e))?;
    if out.join("trials.jsonl").exists() {
        return Err(file_err(
            &out.join("trials.jsonl"),
            "exists: merge into an empty folder",
        ));
    }
    write_atomic(&out.join("study.json"), json_pretty(&info).as_bytes())?;
    write_outputs(out, &info, &lines)
}

/// Progress on stderr: a bar on a terminal, plain lines otherwise.
struct ProgressShow {
    bar: Option<indicatif::ProgressBar>,
    lines: bool,
    total: u64,
    done: u64,
    resumed: u64,
    t0: std::time::Instant,
    last: std::time::Instant,
}

impl ProgressShow {
    fn new(mode: Progress, total: u64, resumed: u64) -> ProgressShow {
        use std::io::IsTerminal;
        let tty = std::io::stderr().is_terminal();
        let bar = (mode == Progress::Auto && tty).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:30} {pos}/{len} trials  {msg}  elapsed {elapsed}  ETA {eta}",
                )
                .expect("valid template"),
            );
            b
        });
        let lines = mode == Progress::Lines || (mode == Progress::Auto && !tty);
        if lines && resumed > 0 {
            eprintln!("montecarlo: resuming: {resumed} trials already done, {total} to run");
        }
        let now = std::time::Instant::now();
        ProgressShow {
            bar,
            lines,
            total,
            done: 0,
            resumed,
            t0: now,
            last: now,
        }
    }

    fn tick(&mut self, rec: &TrialRecord) {
        self.done += 1;
        let el = self.t0.elapsed().as_secs_f64();
        let rate = self.done as f64 / el.max(1e-9) * 60.0;
        if let Some(b) = &self.bar {
            b.set_message(format!("{rate:.1} trials/min"));
            b.inc(1);
        } else if self.lines {
            let now = std::time::Instant::now();
            let step = (self.total / 10).max(1);
            if self.done.is_multiple_of(step)
                || self.done == self.total
                || (now - self.last).as_secs() >= 30
            {
                self.last = now;
                let eta = (self.total - self.done) as f64 / rate.max(1e-9) * 60.0;
                eprintln!(
                    "montecarlo: {}/{} trials ({:.1} trials/min, ETA {:.0} s){}",
                    self.done + self.resumed,
                    self.total + self.resumed,
                    rate,
                    eta,
                    if rec.invalid.is_some() {
                        ", last draw invalid"
                    } else {
                        ""
                    }
                );
            }
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
