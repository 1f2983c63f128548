//! Running a study: options, the worker pool, the append-only record log, resuming, and the
//! outputs written at the end.

use super::*;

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
    pub controllers: Vec<ControllerChoice>,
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
        crate::validate::distinct(&self.controllers, "controllers")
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
pub(super) fn read_trials(path: &Path) -> Result<BTreeMap<u64, (String, TrialRecord)>, StudyError> {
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

pub(super) fn line_trial(line: &str) -> String {
    serde_json::from_str::<serde_json::Value>(line)
        .ok()
        .and_then(|v| v.get("trial").map(|t| t.to_string()))
        .unwrap_or_else(|| "?".into())
}

pub(super) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), StudyError> {
    crate::report::write_atomic(path, bytes).map_err(|e| file_err(&e.path, e.source))
}

pub(super) fn json_pretty<T: Serialize>(v: &T) -> String {
    let mut s = serde_json::to_string_pretty(v).expect("plain data serializes");
    s.push('\n');
    s
}

/// The first field in which two study descriptions differ.
pub(super) fn differs(a: &StudyInfo, b: &StudyInfo) -> Option<&'static str> {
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
pub(super) fn write_outputs(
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

pub(super) fn file_stem(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}
