//! `tactile-grasp montecarlo FILE`: run a Monte Carlo study.

use crate::error::CliError;
use crate::interrupt;
use std::path::{Path, PathBuf};
use tactile_grasp::montecarlo::{
    Progress, RunOptions, Shard, Study, StudyError, run as run_study, table,
};
use tactile_grasp::refine::ControllerKind;

/// The flags of `montecarlo`.
#[derive(clap::Args)]
pub struct Args {
    /// The study file (a bare name is looked up in scenarios/montecarlo/ and scenarios/).
    file: PathBuf,
    /// Trials in the study (default: [montecarlo] trials, else 100).
    #[arg(long, value_parser = crate::flags::trials)]
    trials: Option<u64>,
    /// Study seed (default: [montecarlo] seed, else 0).
    #[arg(long, allow_hyphen_values = true, value_parser = crate::flags::seed)]
    seed: Option<u64>,
    /// Worker threads (default: the number of cores).
    #[arg(long, value_parser = crate::flags::jobs)]
    jobs: Option<usize>,
    /// Controllers, comma-separated, each once (default: [montecarlo] controllers, else all
    /// five).
    #[arg(long, value_enum, value_delimiter = ',')]
    controllers: Option<Vec<ControllerKind>>,
    /// Output folder (default runs/montecarlo/<study>, or .../<study>-shard<K>of<N>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the study in the output folder: skip finished trials, run the rest.
    #[arg(long)]
    resume: bool,
    /// Run only slice K of N (0 <= K < N: trials with i % N == K), e.g. a Slurm array
    /// index or a Kubernetes completion index; combine the slices with `merge`.
    #[arg(long)]
    shard: Option<Shard>,
    /// Progress as plain lines even on a terminal.
    #[arg(long)]
    plain: bool,
    /// After the study, write 3D replays (Rerun recordings) of the first N failing trials
    /// of each controller into <out>/replays/ (each trial run again alone, with its drawn
    /// parameters in the recording). Needs the `replay` feature.
    #[arg(long, value_name = "N")]
    record_failures: Option<u64>,
    /// After the study, write replays of trial I under every controller (repeatable).
    #[arg(long, value_name = "I")]
    record_trial: Vec<u64>,
    /// How often a replay keeps every body's pose.
    #[arg(long, value_enum, default_value_t = crate::replay::FrameRateArg::Control)]
    record_rate: crate::replay::FrameRateArg,
}

/// A study argument: as given, else under scenarios/montecarlo/, else under scenarios/.
fn resolve(file: &Path) -> PathBuf {
    if file.exists() || file.components().count() > 1 {
        return file.to_path_buf();
    }
    let mc = Path::new("scenarios/montecarlo").join(file);
    if mc.exists() {
        mc
    } else {
        tactile_grasp::scenario::resolve(file)
    }
}

pub fn run(a: Args) -> Result<bool, CliError> {
    let path = resolve(&a.file);
    let study = Study::load(&path)?;
    let mc = &study.sampler.spec;
    crate::replay::available(a.record_failures.is_some() || !a.record_trial.is_empty())?;
    let controllers = a.controllers.unwrap_or_else(|| mc.controllers.clone());
    tactile_grasp::validate::distinct(&controllers, "controllers")
        .map_err(|e| CliError::flag("--controllers", e.message))?;
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("study")
        .to_string();
    let out = a.out.unwrap_or_else(|| {
        let name = match a.shard {
            Some(s) => format!("{stem}-shard{}of{}", s.index, s.count),
            None => stem.clone(),
        };
        PathBuf::from("runs").join("montecarlo").join(name)
    });
    let opts = RunOptions {
        trials: a.trials.unwrap_or(mc.trials as u64),
        seed: a.seed.unwrap_or(mc.seed),
        jobs: a
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        controllers: controllers.into_iter().map(Into::into).collect(),
        out: out.clone(),
        resume: a.resume,
        shard: a.shard,
        progress: if a.plain {
            Progress::Lines
        } else {
            Progress::Auto
        },
    };
    if let Some(&i) = a.record_trial.iter().find(|&&i| i >= opts.trials) {
        return Err(CliError::flag(
            "--record-trial",
            format!("expected a trial index below {}, got {i}", opts.trials),
        ));
    }
    // First Ctrl-C: finish the running trials and stop; second: exit at once (every
    // finished trial is already on disk).
    interrupt::install("montecarlo", "finishing the running trials");
    eprintln!(
        "montecarlo: {} ({} trials{}, {} controllers, {} jobs) -> {}",
        path.display(),
        opts.trials,
        a.shard.map_or(String::new(), |s| format!(
            ", shard {}/{}",
            s.index, s.count
        )),
        opts.controllers.len(),
        opts.jobs,
        out.display()
    );
    let r = run_study(&study, &opts, &interrupt::STOP).map_err(|e| match e {
        StudyError::Exists { path } => CliError::flag(
            "--out",
            format!(
                "{}: exists: pass --resume to continue that study, or choose another --out",
                path.display()
            ),
        ),
        StudyError::Different { path, field } => CliError::flag(
            "--resume",
            format!(
                "{}: this folder holds a different study ({field} differs); use another --out",
                path.display()
            ),
        ),
        e => e.into(),
    })?;
    print!("{}", table(&r.summary));
    println!(
        "{} trials run in {:.1} s ({:.1} trials/min){}; results in {}",
        r.ran,
        r.wall,
        r.ran as f64 / r.wall.max(1e-9) * 60.0,
        if r.resumed > 0 {
            format!(", {} resumed", r.resumed)
        } else {
            String::new()
        },
        out.display()
    );
    if !r.interrupted {
        replays(
            &study,
            &opts,
            &a.record_trial,
            a.record_failures,
            a.record_rate,
        )?;
    }
    if r.interrupted {
        eprintln!(
            "montecarlo: stopped with {} of {} trials done; continue with --resume --out {}",
            r.summary.trials_done,
            r.summary.study.trials_in_slice(),
            out.display()
        );
        return Err(CliError::Interrupted);
    }
    Ok(true)
}

/// Replays of the chosen trials of a finished study: trial `trials` under every
/// controller, and the first `failures` failing trials of each controller (by index), into
/// `<out>/replays/trial-<i>-<controller>.rrd`. Each is its trial run again alone with
/// replay frames; its result must equal the study's record.
fn replays(
    study: &Study,
    opts: &RunOptions,
    trials: &[u64],
    failures: Option<u64>,
    rate: crate::replay::FrameRateArg,
) -> Result<(), CliError> {
    if trials.is_empty() && failures.is_none() {
        return Ok(());
    }
    let file = opts.out.join("trials.jsonl");
    let text = std::fs::read_to_string(&file).map_err(|e| CliError::Output {
        path: file.clone(),
        message: e.to_string(),
    })?;
    let records: Vec<tactile_grasp::montecarlo::TrialRecord> = text
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let mut chosen: Vec<(u64, usize)> = Vec::new();
    for r in &records {
        if trials.contains(&r.trial) {
            chosen.extend((0..opts.controllers.len()).map(|c| (r.trial, c)));
        }
    }
    if let Some(n) = failures {
        for c in 0..opts.controllers.len() {
            chosen.extend(
                records
                    .iter()
                    .filter(|r| r.invalid.is_none() && r.results.get(c).is_some_and(|x| !x.success))
                    .take(n as usize)
                    .map(|r| (r.trial, c)),
            );
        }
    }
    chosen.sort_unstable();
    chosen.dedup();
    let dir = opts.out.join("replays");
    std::fs::create_dir_all(&dir).map_err(|e| CliError::Output {
        path: dir.clone(),
        message: e.to_string(),
    })?;
    let record = tactile_grasp::runner::Recording {
        frames: Some(rate.into()),
        ..tactile_grasp::runner::Recording::SCENARIO
    };
    for (i, c) in chosen {
        let choice = &opts.controllers[c];
        let Some(rec) = records.iter().find(|r| r.trial == i) else {
            continue;
        };
        let again = match study.rerun_trial(opts.seed, i, choice, record) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("warning: trial {i}: no replay: {e}");
                continue;
            }
        };
        if rec.results.get(c) != Some(&again.result) {
            eprintln!(
                "warning: trial {i} with {choice}: the run again differs from the study's record"
            );
        }
        let run = match &again.run {
            Ok(run) => run,
            Err(e) => {
                eprintln!("warning: trial {i} with {choice}: no replay: {e}");
                continue;
            }
        };
        let verdict = if again.result.success {
            "success"
        } else {
            "failure"
        };
        let failed = again
            .result
            .outcome
            .as_ref()
            .map(|m| m.failed_checks.join(", "))
            .unwrap_or_default();
        crate::replay::write(
            &dir.join(format!("trial-{i}-{choice}.rrd")),
            &again.scenario,
            &run.outcome,
            format!(
                "{} trial {i} (seed {}) with {choice}: {verdict}{}",
                study.path.display(),
                rec.seed,
                if failed.is_empty() {
                    String::new()
                } else {
                    format!(" ({failed})")
                }
            ),
            again.params.clone(),
        )?;
    }
    Ok(())
}
