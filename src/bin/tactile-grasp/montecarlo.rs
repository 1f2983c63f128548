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
