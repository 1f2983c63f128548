//! The `tactile-grasp` command line.
//!
//! Exit codes: 0 the run met its expectation, 1 it did not, 2 bad input.

use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;
use tactile_grasp::grasp::{GraspSetup, HoldTest};
use tactile_grasp::model::{HandModel, ModelError};
use tactile_grasp::sim::{SimError, WorldConfig};

#[derive(Parser)]
#[command(
    name = "tactile-grasp",
    version,
    about = "Headless testbed for tactile-aware grasp refinement of multi-finger hands"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Setup {
    /// The four-finger hand pinching a 5 cm, 100 g cube.
    FourFingerCube,
    /// The three-finger hand pinching a 6 cm, 80 g sphere.
    ThreeFingerSphere,
    /// The Allegro right hand (assets/hands/allegro) pinching a 6 cm, 50 g sphere (another
    /// Allegro hand.toml with a `pinch_sphere60` pose may be given with --hand).
    AllegroSphere,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario: print a summary, write the run directory, exit 0 when its
    /// expectations hold, 1 when they do not, 2 on bad input.
    ///
    /// A bare file name not found in the current directory is looked up in scenarios/.
    ///
    /// Examples:
    ///   tactile-grasp scenario slip.toml
    ///   tactile-grasp scenario scenarios/slip.toml --controller open-loop --out runs/ol
    #[command(verbatim_doc_comment)]
    Scenario {
        /// The scenario file.
        file: PathBuf,
        /// Override the scenario's controller (open-loop, grip, gradient, qp, qp-lesson).
        #[arg(long)]
        controller: Option<String>,
        /// Run directory (default runs/<scenario>-<controller>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Run every scenario (in parallel), print a pass/fail table, optionally write JUnit XML.
    ///
    /// Exit 0 when every scenario passes, 1 when one fails, 2 when one is bad input (all
    /// files are validated before anything runs).
    ///
    /// Examples:
    ///   tactile-grasp check scenarios/
    ///   tactile-grasp check scenarios/slip.toml scenarios/push.toml --junit check.xml
    #[command(verbatim_doc_comment)]
    Check {
        /// Scenario files or folders.
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// Write JUnit XML here.
        #[arg(long)]
        junit: Option<PathBuf>,
        /// Parallel workers (default: the number of cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Folder for the run directories (default runs/check).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run a Monte Carlo study: a scenario with a [montecarlo] table, N trials, each drawn
    /// once and run under every controller (paired). Writes study.json, trials.jsonl (one
    /// line per finished trial, flushed), summary.json, curves.csv, curve_<param>.png and
    /// timing.json into the output folder and prints a table.
    ///
    /// Trial i's draw is a pure function of (--seed, i): the records do not depend on
    /// --jobs, on resuming or on sharding. Ctrl-C stops cleanly (the running trials finish
    /// and are kept; a second Ctrl-C exits at once); --resume runs the rest. Exit 0 when
    /// every trial ran, 130 when interrupted, 2 on bad input.
    ///
    /// Examples:
    ///   tactile-grasp montecarlo scenarios/montecarlo/payload_slip.toml --trials 200
    ///   tactile-grasp montecarlo payload_slip.toml --trials 50 --controllers open-loop,qp --jobs 2
    ///   tactile-grasp montecarlo payload_slip.toml --trials 1000 --shard 3/8 --out runs/mc/shard3
    ///   tactile-grasp montecarlo payload_slip.toml --out runs/mc/payload_slip --resume
    #[command(verbatim_doc_comment)]
    Montecarlo {
        /// The study file (a bare name is looked up in scenarios/montecarlo/ and scenarios/).
        file: PathBuf,
        /// Trials in the study (default: [montecarlo] trials, else 100).
        #[arg(long)]
        trials: Option<u64>,
        /// Study seed (default: [montecarlo] seed, else 0).
        #[arg(long)]
        seed: Option<u64>,
        /// Worker threads (default: the number of cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Controllers, comma-separated (default: [montecarlo] controllers, else all five).
        #[arg(long, value_delimiter = ',')]
        controllers: Option<Vec<String>>,
        /// Output folder (default runs/montecarlo/<study>, or .../<study>-shard<K>of<N>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue the study in the output folder: skip finished trials, run the rest.
        #[arg(long)]
        resume: bool,
        /// Run only slice K of N (0 <= K < N: trials with i % N == K), e.g. a Slurm array
        /// index or a Kubernetes completion index; combine the slices with `merge`.
        #[arg(long)]
        shard: Option<String>,
        /// Progress as plain lines even on a terminal.
        #[arg(long)]
        plain: bool,
    },
    /// Combine the folders of a sharded study into one: the same trials.jsonl, statistics
    /// and curves as one unsharded run.
    ///
    /// Example:
    ///   tactile-grasp merge runs/mc/shard* --out runs/mc/all
    #[command(verbatim_doc_comment)]
    Merge {
        /// The shard folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder (must not hold a study yet).
        #[arg(long)]
        out: PathBuf,
    },
    /// Time every stage of the loop on the committed fixtures, in one run: physics steps of
    /// the three held-object worlds, sensing (synthesis + sensor model + estimation) at 64,
    /// 256 and 1024 taxels per pad, the QP tick, the closed-loop step, and the default
    /// scenario end to end; then how the cost scales with taxels, pads, mesh triangles and
    /// Monte Carlo threads. Prints medians and the ratios taken within the run.
    ///
    /// Single-threaded except the Monte Carlo line. The machine's load shows in the
    /// figures: compare ratios within one run. Criterion benches of the same stages:
    /// `cargo bench`.
    ///
    /// Examples:
    ///   tactile-grasp bench
    ///   tactile-grasp bench --quick --no-scaling
    #[command(verbatim_doc_comment)]
    Bench {
        /// Fewer samples (a smoke run; noisier figures).
        #[arg(long)]
        quick: bool,
        /// Skip the scaling section.
        #[arg(long)]
        no_scaling: bool,
        /// The default scenario to time end to end.
        #[arg(long, default_value = "scenarios/slip.toml")]
        scenario: PathBuf,
    },
    /// Check a scenario file and every asset it names, without running it.
    ///
    /// Example:
    ///   tactile-grasp validate scenarios/slip.toml
    #[command(verbatim_doc_comment)]
    Validate {
        /// The scenario file.
        file: PathBuf,
    },
    /// Close a hand on an object on the table, remove the table, and hold the object.
    ///
    /// Passes (exit 0) when the object drops at most 2 mm after a 0.5 s settle, no joint
    /// exceeds its limit by more than 0.02 rad and nothing diverges.
    ///
    /// Examples:
    ///   tactile-grasp hold
    ///   tactile-grasp hold --mass 0.3 --friction 0.5
    ///   tactile-grasp hold --setup allegro-sphere
    #[command(verbatim_doc_comment)]
    Hold {
        /// Which grasp.
        #[arg(long, value_enum, default_value = "four-finger-cube")]
        setup: Setup,
        /// The hand description (default: the setup's own hand under assets/hands/).
        #[arg(long)]
        hand: Option<PathBuf>,
        /// Object mass, kg (default: the setup's).
        #[arg(long)]
        mass: Option<f64>,
        /// Object friction coefficient (default: the setup's, 0.8).
        #[arg(long)]
        friction: Option<f64>,
        /// Holding time after settling, s.
        #[arg(long, default_value_t = 5.0)]
        hold_time: f64,
        /// Physics time step, s.
        #[arg(long, default_value_t = 0.001)]
        dt: f64,
        /// Solver iterations (substeps) per step [default: the world's].
        #[arg(long)]
        solver_iterations: Option<usize>,
        /// Inner PGS iterations per substep [default: the world's].
        #[arg(long)]
        pgs_iterations: Option<usize>,
        /// Solve friction in the position-correction pass too.
        #[arg(long)]
        friction_in_bias_pass: bool,
    },
    /// Compare controllers on one payload-step trial of the four-finger hand and the cube.
    ///
    /// The hand closes on the 100 g cube, the table goes, and at t = 0.2 s a payload is
    /// added. Prints, per controller: held or not, the largest slip of the cube in the
    /// palm frame, the controller's statuses and its time per control tick.
    ///
    /// Examples:
    ///   tactile-grasp compare
    ///   tactile-grasp compare --payload 0.15 --controllers open-loop,qp
    #[command(verbatim_doc_comment)]
    Compare {
        /// Added mass, kg (default 0.2: the cube's mass triples).
        #[arg(long, default_value_t = 0.2)]
        payload: f64,
        /// Main-phase duration, s.
        #[arg(long, default_value_t = 2.0)]
        duration: f64,
        /// Controllers, comma-separated (open-loop, grip, gradient, qp, qp-lesson).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "open-loop,grip,gradient,qp"
        )]
        controllers: Vec<String>,
    },
}

#[derive(Debug, thiserror::Error)]
enum CliError {
    #[error("{0}")]
    Model(#[from] ModelError),
    #[error("{0}")]
    Sim(#[from] SimError),
    #[error("{0}")]
    Usage(String),
    #[error("{0}")]
    Scenario(#[from] tactile_grasp::scenario::ScenarioError),
    #[error("{0}")]
    Report(#[from] tactile_grasp::report::ReportError),
    #[error("{0}")]
    Study(#[from] tactile_grasp::montecarlo::StudyError),
    /// Interrupted by the user (exit 130).
    #[error("interrupted")]
    Interrupted,
}

fn main() -> ExitCode {
    // Die quietly on a closed pipe (`... | head`), like other command-line tools, instead of
    // panicking inside println!.
    #[cfg(unix)]
    // SAFETY: resetting a signal disposition to its default at start-up, before any
    // threads exist.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    match run(cli) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(CliError::Interrupted) => ExitCode::from(130),
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn compare(payload: f64, duration: f64, controllers: &[String]) -> Result<bool, CliError> {
    use tactile_grasp::refine::{CONTROLLER_NAMES, ControllerConfig, by_name};
    use tactile_grasp::runner::{Perturbation, TrialConfig, run_trial};
    if !(0.0..=10.0).contains(&payload) {
        return Err(CliError::Usage(format!(
            "--payload: expected 0..=10 kg, got {payload}"
        )));
    }
    if !(duration.is_finite() && duration > 0.2 && duration <= 600.0) {
        return Err(CliError::Usage(format!(
            "--duration: expected (0.2, 600] s, got {duration}"
        )));
    }
    for c in controllers {
        if !CONTROLLER_NAMES.contains(&c.as_str()) {
            return Err(CliError::Usage(format!(
                "--controllers: unknown controller '{c}' (expected one of {})",
                CONTROLLER_NAMES.join(", ")
            )));
        }
    }
    let path = "assets/hands/four_finger/hand.toml";
    let hand = HandModel::load(path)?;
    let setup = GraspSetup::four_finger_cube(&hand)
        .ok_or_else(|| CliError::Usage(format!("{path}: poses.pinch_cube50: needed")))?;
    let pitches = tactile_grasp::tactile::pad_pitches(&hand);
    let cfg = TrialConfig {
        duration,
        perturbations: vec![Perturbation::Payload {
            time: 0.2,
            mass: payload,
        }],
        ..Default::default()
    };
    println!("payload +{payload} kg at 0.2 s on the 0.1 kg cube, {duration} s");
    println!(
        "{:<10} {:>8} {:>14} {:>17} {:>12}  statuses",
        "controller", "outcome", "max slip (mm)", "control (us/tick)", "ctl/physics"
    );
    let mut all = true;
    for name in controllers {
        let mut c = by_name(name, &hand, &pitches, &ControllerConfig::default()).expect("checked");
        let o = run_trial(&hand, &setup, &cfg, c.as_mut())?;
        all &= o.held;
        let st: Vec<String> = o
            .statuses
            .iter()
            .map(|(k, v)| format!("{}={v}", k.name()))
            .collect();
        println!(
            "{:<10} {:>8} {:>14.2} {:>17.1} {:>11.1}%  {}",
            name,
            o.outcome.name(),
            o.max_slip * 1e3,
            o.control_time / o.ticks.len().max(1) as f64 * 1e6,
            100.0 * o.control_time / o.physics_time.max(1e-12),
            st.join(" ")
        );
    }
    Ok(all)
}

fn scenario(
    file: &std::path::Path,
    controller: Option<String>,
    out: Option<PathBuf>,
    seed: Option<u64>,
) -> Result<bool, CliError> {
    use tactile_grasp::refine::CONTROLLER_NAMES;
    let path = tactile_grasp::scenario::resolve(file);
    let mut sc = tactile_grasp::scenario::load(&path)?;
    if let Some(c) = controller {
        if !CONTROLLER_NAMES.contains(&c.as_str()) {
            return Err(CliError::Usage(format!(
                "--controller: unknown controller '{c}' (expected one of {})",
                CONTROLLER_NAMES.join(", ")
            )));
        }
        sc.spec.controller.name = c;
    }
    if let Some(s) = seed {
        sc.spec.seed = s;
    }
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("run")
        .to_string();
    let dir = out.unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{stem}-{}", sc.spec.controller.name))
    });
    tactile_grasp::report::prepare_dir(&dir)?;
    for w in &sc.hand.warnings {
        eprintln!("warning: {w}");
    }
    let run = tactile_grasp::scenario::execute(&sc).map_err(CliError::Usage)?;
    let (outcome, checks) = (run.outcome, run.checks);
    let summary = tactile_grasp::report::summary(&path, &sc.spec, &outcome, &checks);
    tactile_grasp::report::write_run(&dir, &summary, &outcome)?;
    let names: Vec<String> = sc.hand.pads.iter().map(|p| p.name.clone()).collect();
    if let Err(e) =
        tactile_grasp::plots::write_plots(&dir, &outcome, &names, &sc.spec.perturbation_times())
    {
        eprintln!("warning: {}: plots not written: {e}", dir.display());
    }
    let passed = checks.iter().all(|c| c.pass);
    println!(
        "{}: {} with {} ({} s, seed {}): {}",
        path.display(),
        if passed { "PASS" } else { "FAIL" },
        outcome.controller,
        sc.spec.duration,
        sc.spec.seed,
        outcome.outcome.name()
    );
    println!(
        "  {} pads in contact at the end, {} unsensed contacts (at most {:.2} N on links or off the pads)",
        outcome.pads_in_contact, outcome.unsensed_contacts, outcome.max_unsensed_force
    );
    let sc_ = &outcome.slip_score;
    let pct = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.0}%", v * 100.0));
    println!(
        "  slip flag: precision {}, recall {}, {}/{} slip episodes detected, median delay {}; friction belief {:.3}",
        pct(sc_.precision),
        pct(sc_.recall),
        sc_.detected,
        sc_.episodes,
        sc_.median_delay
            .map_or("-".to_string(), |d| format!("{:.0} ms", d * 1e3)),
        outcome.mu_belief
    );
    println!(
        "  displacement {:.2} mm (final {:.2}): sliding at the pads {:.2} mm, fingertips moved {:.2} mm; true margin back above zero: {}",
        outcome.max_slip * 1e3,
        outcome.final_slip * 1e3,
        outcome.contact_slip * 1e3,
        outcome.finger_displacement * 1e3,
        if outcome.margin_recovered_at.is_empty() {
            "no perturbation".to_string()
        } else {
            outcome
                .margin_recovered_at
                .iter()
                .map(|r| r.map_or("never".to_string(), |t| format!("at {t:.2} s")))
                .collect::<Vec<_>>()
                .join(", ")
        }
    );
    let st: Vec<String> = outcome
        .statuses
        .iter()
        .map(|(k, v)| format!("{}={v}", k.name()))
        .collect();
    println!("  controller: {}", st.join(" "));
    println!(
        "  settled (from {:.1} s after each perturbation): true margin > 0.01 N in {} of {} ticks, normal-force ripple above 3 Hz {}",
        tactile_grasp::metrics::SETTLE_AFTER,
        outcome
            .settling
            .margin_share
            .map_or("-".to_string(), |s| format!("{:.1}%", s * 100.0)),
        outcome.settling.ticks,
        outcome
            .settling
            .force_ripple
            .map_or("-".to_string(), |r| format!(
                "{:.1}% of the mean",
                r * 100.0
            )),
    );
    for c in &checks {
        println!(
            "  [{}] {}: expected {}, got {}",
            if c.pass { "ok" } else { "FAIL" },
            c.name,
            c.expected,
            c.actual
        );
    }
    println!(
        "  {} control ticks in {:.2} s wall ({:.1}x real time); outputs in {}",
        outcome.ticks.len(),
        outcome.wall_time,
        sc.spec.duration / outcome.wall_time.max(1e-9),
        dir.display()
    );
    Ok(passed)
}

/// One scenario's result in `check`: pass/fail (or the error), failed checks, wall time.
type CheckRow = (Result<bool, String>, String, f64);

fn check(
    paths: &[PathBuf],
    junit: Option<PathBuf>,
    jobs: Option<usize>,
    out: Option<PathBuf>,
) -> Result<bool, CliError> {
    use std::sync::Mutex;
    use tactile_grasp::scenario::{LoadedScenario, collect, execute_catching, junit_xml, load};
    let files = collect(paths)?;
    if files.is_empty() {
        return Err(CliError::Usage("check: no scenario files found".into()));
    }
    // Validate everything first: bad input stops the run before any trial.
    let loaded: Vec<LoadedScenario> = files.iter().map(|f| load(f)).collect::<Result<_, _>>()?;
    let root = out.unwrap_or_else(|| PathBuf::from("runs").join("check"));
    tactile_grasp::report::prepare_dir(&root)?;
    let jobs = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, 64);
    let next = Mutex::new(0usize);
    let results: Mutex<Vec<Option<CheckRow>>> = Mutex::new(vec![None; loaded.len()]);
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    let i = {
                        let mut n = next.lock().expect("lock");
                        let i = *n;
                        *n += 1;
                        i
                    };
                    let Some(sc) = loaded.get(i) else { break };
                    let t = std::time::Instant::now();
                    let stem = sc
                        .path
                        .file_stem()
                        .and_then(|x| x.to_str())
                        .unwrap_or("run")
                        .to_string();
                    let r = execute_catching(sc);
                    let row = match r {
                        Ok(run) => {
                            let dir = root.join(&stem);
                            let summary = tactile_grasp::report::summary(
                                &sc.path,
                                &sc.spec,
                                &run.outcome,
                                &run.checks,
                            );
                            let written = tactile_grasp::report::prepare_dir(&dir).and_then(|_| {
                                tactile_grasp::report::write_run(&dir, &summary, &run.outcome)
                            });
                            let failed: Vec<String> = run
                                .checks
                                .iter()
                                .filter(|c| !c.pass)
                                .map(|c| {
                                    format!("{}: expected {}, got {}", c.name, c.expected, c.actual)
                                })
                                .collect();
                            match written {
                                Err(e) => (Err(e.to_string()), String::new()),
                                Ok(()) => (Ok(run.passed()), failed.join("; ")),
                            }
                        }
                        Err(e) => (Err(e), String::new()),
                    };
                    results.lock().expect("lock")[i] =
                        Some((row.0, row.1, t.elapsed().as_secs_f64()));
                }
            });
        }
    });
    let results = results.into_inner().expect("lock");
    println!(
        "{:<28} {:<10} {:>6} {:>8}  details",
        "scenario", "controller", "result", "wall (s)"
    );
    let mut cases = Vec::new();
    let (mut all_pass, mut any_error) = (true, false);
    for (sc, r) in loaded.iter().zip(results) {
        let (res, msg, secs) = r.expect("every scenario ran");
        let name = sc
            .path
            .file_name()
            .and_then(|x| x.to_str())
            .unwrap_or("?")
            .to_string();
        let word = match &res {
            Ok(true) => "pass",
            Ok(false) => "FAIL",
            Err(_) => "ERROR",
        };
        let detail = match &res {
            Err(e) => e.clone(),
            _ => msg.clone(),
        };
        println!(
            "{:<28} {:<10} {:>6} {:>8.2}  {}",
            name, sc.spec.controller.name, word, secs, detail
        );
        all_pass &= matches!(res, Ok(true));
        any_error |= res.is_err();
        cases.push((name, res, msg, secs));
    }
    let passed = cases.iter().filter(|c| matches!(c.1, Ok(true))).count();
    println!("{passed} passed, {} failed", cases.len() - passed);
    if let Some(j) = junit {
        std::fs::write(&j, junit_xml("tactile-grasp check", &cases)).map_err(|source| {
            tactile_grasp::report::ReportError {
                path: j.clone(),
                source,
            }
        })?;
    }
    if any_error {
        return Err(CliError::Usage(
            "check: some scenarios could not run (see the table)".into(),
        ));
    }
    Ok(all_pass)
}

/// Set by the first Ctrl-C: no new trial starts.
static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

#[allow(clippy::too_many_arguments)]
fn montecarlo(
    file: &std::path::Path,
    trials: Option<u64>,
    seed: Option<u64>,
    jobs: Option<usize>,
    controllers: Option<Vec<String>>,
    out: Option<PathBuf>,
    resume: bool,
    shard: Option<String>,
    plain: bool,
) -> Result<bool, CliError> {
    use std::sync::atomic::Ordering;
    use tactile_grasp::montecarlo::{Progress, RunOptions, Shard, Study, run, table};
    let path = if file.exists() || file.components().count() > 1 {
        file.to_path_buf()
    } else {
        let mc = std::path::Path::new("scenarios/montecarlo").join(file);
        if mc.exists() {
            mc
        } else {
            tactile_grasp::scenario::resolve(file)
        }
    };
    let shard = shard
        .map(|s| Shard::parse(&s))
        .transpose()
        .map_err(CliError::Usage)?;
    let study = Study::load(&path)?;
    let mc = &study.sampler.spec;
    let controllers = controllers.unwrap_or_else(|| mc.controllers.clone());
    for c in &controllers {
        if !tactile_grasp::refine::CONTROLLER_NAMES.contains(&c.as_str()) {
            return Err(CliError::Usage(format!(
                "--controllers: unknown controller '{c}' (expected one of {})",
                tactile_grasp::refine::CONTROLLER_NAMES.join(", ")
            )));
        }
    }
    if controllers.is_empty() {
        return Err(CliError::Usage(
            "--controllers: expected at least one".into(),
        ));
    }
    let trials = trials.unwrap_or(mc.trials as u64);
    if trials == 0 || trials > 10_000_000 {
        return Err(CliError::Usage(format!(
            "--trials: expected 1..=10000000, got {trials}"
        )));
    }
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if !(1..=256).contains(&jobs) {
        return Err(CliError::Usage(format!(
            "--jobs: expected 1..=256, got {jobs}"
        )));
    }
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("study")
        .to_string();
    let out = out.unwrap_or_else(|| {
        let name = match shard {
            Some(s) => format!("{stem}-shard{}of{}", s.index, s.count),
            None => stem.clone(),
        };
        PathBuf::from("runs").join("montecarlo").join(name)
    });
    let opts = RunOptions {
        trials,
        seed: seed.unwrap_or(mc.seed),
        jobs,
        controllers,
        out: out.clone(),
        resume,
        shard,
        progress: if plain {
            Progress::Lines
        } else {
            Progress::Auto
        },
    };
    // First Ctrl-C: finish the running trials and stop; second: exit at once (every
    // finished trial is already on disk).
    let _ = ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            eprintln!("\nmontecarlo: second interrupt, exiting now");
            std::process::exit(130);
        }
        eprintln!(
            "\nmontecarlo: interrupted; finishing the running trials (Ctrl-C again to quit now)"
        );
    });
    eprintln!(
        "montecarlo: {} ({} trials{}, {} controllers, {} jobs) -> {}",
        path.display(),
        opts.trials,
        shard.map_or(String::new(), |s| format!(
            ", shard {}/{}",
            s.index, s.count
        )),
        opts.controllers.len(),
        opts.jobs,
        out.display()
    );
    let r = run(&study, &opts, &STOP)?;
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

fn bench(quick: bool, no_scaling: bool, scenario: &std::path::Path) -> Result<bool, CliError> {
    use tactile_grasp::bench::*;
    let samples = if quick { 5 } else { 31 };
    let row = |name: &str, us: f64, note: String| {
        println!("{name:<58} {us:>10.1} µs  {note}");
    };
    let four = HandModel::load("assets/hands/four_finger/hand.toml")?;
    let three = HandModel::load("assets/hands/three_finger/hand.toml")?;
    let cube = GraspSetup::four_finger_cube(&four)
        .ok_or_else(|| CliError::Usage("four_finger: pose pinch_cube50 missing".into()))?;
    let sphere = GraspSetup::three_finger_sphere(&three)
        .ok_or_else(|| CliError::Usage("three_finger: pose pinch_sphere60 missing".into()))?;
    let usage = CliError::Usage;
    println!("== physics step (held object, dt 1 ms, the default solver settings)");
    let mut w4 = held(&four, &cube).map_err(usage)?;
    let phys4 = physics_step_us(&mut w4, samples);
    row(
        "four-finger hand (16 DOF), 5 cm cube",
        phys4,
        format!("{:.0} steps/s", 1e6 / phys4),
    );
    let allegro = HandModel::load("assets/hands/allegro/hand.toml")?;
    let s = GraspSetup::allegro_sphere(&allegro)
        .ok_or_else(|| CliError::Usage("allegro: pose pinch_sphere60 missing".into()))?;
    let mut w = held(&allegro, &s).map_err(usage)?;
    let us = physics_step_us(&mut w, samples);
    row(
        "Allegro (16 DOF), 6 cm sphere",
        us,
        format!("{:.0} steps/s", 1e6 / us),
    );
    let mut w3 = held(&three, &sphere).map_err(usage)?;
    let us = physics_step_us(&mut w3, samples);
    row(
        "three-finger hand (9 DOF), 6 cm sphere",
        us,
        format!("{:.0} steps/s", 1e6 / us),
    );

    println!("== sensing per step: ground truth + synthesis + sensor model + estimation, 4 pads");
    let full = full_sensor();
    let mut per_side = Vec::new();
    for side in [8usize, 16, 32] {
        let mut h = four.clone();
        for p in &mut h.pads {
            p.taxels.rows = side;
            p.taxels.cols = side;
        }
        let us = sensing_us(&w4, &h, &full, samples);
        per_side.push(us);
        row(
            &format!("4 x {} taxels, full sensor model", side * side),
            us,
            format!("{:.1}% of the physics step", 100.0 * us / phys4),
        );
    }
    let ideal = sensing_us(&w4, &four, &Default::default(), samples);
    row(
        "4 x 64 taxels, ideal sensor (the default scenario's)",
        ideal,
        format!("{:.1}% of the physics step", 100.0 * ideal / phys4),
    );

    println!("== control");
    let (qp_us, solve_us, st) = qp_tick_us(&four, &mut w4, true, samples);
    row(
        "QP tick: linearise + assemble + Clarabel solve (16 DOF)",
        qp_us,
        format!(
            "{}; {:.1} µs per physics step at 100 Hz",
            st.name(),
            qp_us / 10.0
        ),
    );
    row(
        "  of which the Clarabel solve (update + solve)",
        solve_us,
        format!("{:.0}% of the tick", 100.0 * solve_us / qp_us),
    );
    let (qp_nb, _, _) = qp_tick_us(&four, &mut w4, false, samples);
    row("QP tick without the balance band", qp_nb, String::new());
    let (qps, chains) = scenario_qps(scenario).map_err(usage)?;
    let (replay, [lo, mid, hi]) = qp_replay_us(&qps, &chains, if quick { 1 } else { 5 });
    row(
        &format!(
            "Clarabel solve, the {} QPs of the default scenario",
            qps.len()
        ),
        replay,
        format!("iterations {lo}-{hi}, median {mid}"),
    );
    let cl_ideal = closed_loop_step_us(&four, &cube, "qp", &Default::default(), samples);
    row(
        "closed-loop step (qp, ideal sensor), after a payload step",
        cl_ideal,
        format!(
            "{:.2}x the physics step; {:.1}x real time",
            cl_ideal / phys4,
            1e3 / cl_ideal
        ),
    );
    let cl_full = closed_loop_step_us(&four, &cube, "qp", &full, samples);
    row(
        "closed-loop step (qp, full sensor model)",
        cl_full,
        format!(
            "{:.2}x the physics step; {:.1}x real time",
            cl_full / phys4,
            1e3 / cl_full
        ),
    );

    println!(
        "== the default scenario, end to end ({})",
        scenario.display()
    );
    let (wall, sim, main_sim, [mw, mp, ms, mc]) =
        default_scenario(scenario, if quick { 3 } else { 9 }).map_err(CliError::Usage)?;
    row(
        "whole run: closing phase + main phase",
        wall * 1e6,
        format!("{sim:.1} s simulated: {:.1}x real time", sim / wall),
    );
    let other = (mw - mp - ms - mc).max(0.0);
    row(
        "main phase",
        mw * 1e6,
        format!(
            "{:.1}x real time; physics {:.1}%, sensing {:.1}%, control {:.1}%, rest {:.1}%; beyond physics {:.1}%",
            main_sim / mw,
            100.0 * mp / mw,
            100.0 * ms / mw,
            100.0 * mc / mw,
            100.0 * other / mw,
            100.0 * (mw - mp) / mw
        ),
    );
    if no_scaling {
        return Ok(true);
    }
    println!("== scaling");
    for (side, us) in [8, 16, 32].iter().zip(&per_side) {
        row(
            &format!("sensing, 4 pads x {} taxels", side * side),
            *us,
            format!(
                "{:.2} µs per pad per 64 taxels",
                us / 4.0 / (side * side / 64) as f64
            ),
        );
    }
    for k in 1..=four.pads.len() {
        let mut h = four.clone();
        h.pads.truncate(k);
        let us = sensing_us(&w4, &h, &full, samples);
        row(
            &format!("sensing, {k} pad(s) x 64 taxels, full sensor model"),
            us,
            format!("{:.1} µs per pad", us / k as f64),
        );
    }
    for n in [1usize, 4, 8, 20] {
        let mut s = cube.clone();
        s.object.shape = subdivided_cube(0.05, n);
        let mut w = held(&four, &s).map_err(usage)?;
        let p = physics_step_us(&mut w, samples);
        let t = sensing_us(&w, &four, &Default::default(), samples);
        row(
            &format!("5 cm cube as a {}-triangle mesh: physics step", 12 * n * n),
            p,
            format!(
                "sensing {t:.1} µs; {:.2}x the box primitive's step",
                p / phys4
            ),
        );
    }
    let study = std::path::Path::new("tests/fixtures/montecarlo/tiny.toml");
    match tactile_grasp::montecarlo::Study::load(study) {
        Ok(st) => {
            let trials = if quick { 4 } else { 16 };
            let mut rates = Vec::new();
            for jobs in [1usize, 2] {
                let out =
                    std::env::temp_dir().join(format!("tg-bench-mc-{}-{jobs}", std::process::id()));
                let _ = std::fs::remove_dir_all(&out);
                let opts = tactile_grasp::montecarlo::RunOptions {
                    trials,
                    seed: 1,
                    jobs,
                    controllers: vec!["open-loop".into(), "qp".into()],
                    out: out.clone(),
                    resume: false,
                    shard: None,
                    progress: tactile_grasp::montecarlo::Progress::Quiet,
                };
                let r = tactile_grasp::montecarlo::run(&st, &opts, &STOP)?;
                let _ = std::fs::remove_dir_all(&out);
                let rate = r.ran as f64 / r.wall * 60.0;
                rates.push(rate);
                row(
                    &format!("Monte Carlo, {trials} trials x 2 controllers, --jobs {jobs}"),
                    r.wall * 1e6 / r.ran as f64,
                    format!("per trial; {rate:.0} trials/min"),
                );
            }
            println!(
                "   parallel efficiency at 2 jobs: {:.0}% (available cores: {})",
                100.0 * rates[1] / (2.0 * rates[0]),
                std::thread::available_parallelism().map_or(1, |n| n.get())
            );
        }
        Err(e) => println!("Monte Carlo skipped: {e}"),
    }
    Ok(true)
}

fn run(cli: Cli) -> Result<bool, CliError> {
    match cli.command {
        Command::Bench {
            quick,
            no_scaling,
            scenario,
        } => bench(quick, no_scaling, &scenario),
        Command::Montecarlo {
            file,
            trials,
            seed,
            jobs,
            controllers,
            out,
            resume,
            shard,
            plain,
        } => montecarlo(
            &file,
            trials,
            seed,
            jobs,
            controllers,
            out,
            resume,
            shard,
            plain,
        ),
        Command::Merge { dirs, out } => {
            let s = tactile_grasp::montecarlo::merge(&dirs, &out)?;
            print!("{}", tactile_grasp::montecarlo::table(&s));
            println!("merged {} folders into {}", dirs.len(), out.display());
            Ok(true)
        }
        Command::Scenario {
            file,
            controller,
            out,
            seed,
        } => scenario(&file, controller, out, seed),
        Command::Check {
            paths,
            junit,
            jobs,
            out,
        } => check(&paths, junit, jobs, out),
        Command::Validate { file } => {
            let path = tactile_grasp::scenario::resolve(&file);
            let sc = tactile_grasp::scenario::load(&path)?;
            sc.spec
                .setup(&sc.hand)
                .map_err(|e| CliError::Usage(format!("{}: {e}", path.display())))?;
            sc.spec
                .trial(&sc.hand)
                .map_err(|e| CliError::Usage(format!("{}: {e}", path.display())))?;
            println!("{}: ok", path.display());
            Ok(true)
        }
        Command::Compare {
            payload,
            duration,
            controllers,
        } => compare(payload, duration, &controllers),
        Command::Hold {
            setup,
            hand,
            mass,
            friction,
            hold_time,
            dt,
            solver_iterations,
            pgs_iterations,
            friction_in_bias_pass,
        } => {
            let path = match (hand, setup) {
                (Some(p), _) => p,
                (None, Setup::FourFingerCube) => "assets/hands/four_finger/hand.toml".into(),
                (None, Setup::ThreeFingerSphere) => "assets/hands/three_finger/hand.toml".into(),
                (None, Setup::AllegroSphere) => "assets/hands/allegro/hand.toml".into(),
            };
            let model = HandModel::load(&path)?;
            for w in &model.warnings {
                eprintln!("warning: {w}");
            }
            let make = match setup {
                Setup::FourFingerCube => GraspSetup::four_finger_cube,
                Setup::ThreeFingerSphere => GraspSetup::three_finger_sphere,
                Setup::AllegroSphere => GraspSetup::allegro_sphere,
            };
            let pose = match setup {
                Setup::FourFingerCube => "pinch_cube50",
                _ => "pinch_sphere60",
            };
            let mut s = make(&model).ok_or_else(|| {
                CliError::Usage(format!(
                    "{}: poses.{pose}: the setup needs this pose",
                    path.display()
                ))
            })?;
            if let Some(m) = mass {
                s.object.mass = m;
            }
            if let Some(mu) = friction {
                s.object.friction = mu;
            }
            if !(hold_time.is_finite() && hold_time > 0.0 && hold_time <= 3600.0) {
                return Err(CliError::Usage(format!(
                    "--hold-time: expected a time in (0, 3600] s, got {hold_time}"
                )));
            }
            let d = WorldConfig::default();
            let config = WorldConfig {
                dt,
                solver_iterations: solver_iterations.unwrap_or(d.solver_iterations),
                pgs_iterations: pgs_iterations.unwrap_or(d.pgs_iterations),
                friction_in_bias_pass,
                ..d
            };
            let test = HoldTest {
                hold_time,
                ..Default::default()
            };
            let r = test.run(&config, &model, &s)?;
            let held = !r.diverged && r.max_drop <= 2e-3 && r.max_limit_violation <= 0.02;
            println!(
                "{}: {} ({} kg, mu {}): drop {:.3} mm (max {:.3} mm) over {} s, hand force {:.3} N (m g {:.3} N), grip {:.2} N, limit violation {:.4} rad{}",
                path.display(),
                if held { "HELD" } else { "NOT HELD" },
                s.object.mass,
                s.object.friction,
                r.final_drop * 1e3,
                r.max_drop * 1e3,
                hold_time,
                r.final_hand_force,
                s.object.mass * config.gravity[2].abs(),
                r.final_hand_normal_force + 0.0,
                r.max_limit_violation,
                if r.diverged { ", DIVERGED" } else { "" }
            );
            println!(
                "{} steps in {:.2} s wall: {:.0} steps/s, {:.1}x real time",
                r.steps,
                r.wall_time,
                r.steps as f64 / r.wall_time,
                r.steps as f64 * dt / r.wall_time
            );
            Ok(held)
        }
    }
}
