//! `tactile-grasp scenario FILE`: run one scenario, write its run directory, print a summary.

use crate::error::CliError;
use crate::interrupt;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use tactile_grasp::refine::ControllerKind;
use tactile_grasp::scenario::{self as sc, LoadedScenario};

/// The flags of `scenario`.
#[derive(clap::Args)]
pub struct Args {
    /// The scenario file.
    file: PathBuf,
    /// Override the scenario's controller.
    #[arg(long, value_enum)]
    controller: Option<ControllerKind>,
    /// Run directory (default runs/<scenario>-<controller>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Override the scenario's seed.
    #[arg(long, allow_hyphen_values = true, value_parser = crate::flags::seed)]
    seed: Option<u64>,
    /// Also write the grasp quality of every control tick into timeseries.csv
    /// (`epsilon_est`, `epsilon_true`: the Ferrari-Canny epsilon of the estimated and of
    /// the true contacts). Each tick's two hulls cost 1-3 ms, so the run takes several
    /// times longer.
    #[arg(long)]
    quality: bool,
    /// Also write a 3D replay (a Rerun recording; default <run directory>/replay.rrd; open
    /// it with `rerun FILE`). Needs the `replay` feature (`cargo build --release --features
    /// replay`).
    #[arg(long, value_name = "PATH", num_args = 0..=1)]
    record: Option<Option<PathBuf>>,
    /// How often the replay keeps every body's pose: at every control tick (default) or
    /// after every physics step.
    #[arg(long, value_enum, default_value_t = crate::replay::FrameRateArg::Control, requires = "record")]
    record_rate: crate::replay::FrameRateArg,
}

pub fn run(a: Args) -> Result<bool, CliError> {
    let path = sc::resolve(&a.file);
    let mut loaded = sc::load(&path)?;
    if let Some(c) = a.controller {
        loaded.spec.controller.name = c;
    }
    if let Some(s) = a.seed {
        loaded.spec.seed = s;
    }
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("run")
        .to_string();
    let dir = a.out.unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{stem}-{}", loaded.spec.controller.name))
    });
    let replay = a
        .record
        .map(|p| p.unwrap_or_else(|| dir.join("replay.rrd")));
    crate::replay::available(replay.is_some())?;
    tactile_grasp::report::prepare_dir(&dir)?;
    for w in &loaded.hand.warnings {
        eprintln!("warning: {w}");
    }
    interrupt::install("scenario", "writing what has run");
    let mut record = if a.quality {
        tactile_grasp::runner::Recording::ALL
    } else {
        tactile_grasp::runner::Recording::SCENARIO
    };
    if replay.is_some() {
        record.frames = Some(a.record_rate.into());
    }
    let run = sc::execute_with(&loaded, &interrupt::STOP, record)?;
    let summary = tactile_grasp::report::summary(&path, &loaded.spec, &run.outcome, &run.checks);
    tactile_grasp::report::write_run(&dir, &summary, &run.outcome)?;
    let names: Vec<String> = loaded.hand.pads.iter().map(|p| p.name.clone()).collect();
    if let Err(e) = tactile_grasp::plots::write_plots(
        &dir,
        &run.outcome,
        &names,
        &loaded.spec.perturbation_times(),
    ) {
        eprintln!("warning: {}: plots not written: {e}", dir.display());
    }
    print_summary(&path, &loaded, &run, &dir);
    if let Some(file) = &replay {
        crate::replay::write(
            file,
            &loaded,
            &run.outcome,
            format!("{} with {}", path.display(), run.outcome.controller),
            Vec::new(),
        )?;
    }
    if run.outcome.interrupted || interrupt::STOP.load(Ordering::SeqCst) {
        eprintln!(
            "scenario: stopped at t = {:.3} s of {} s; the outputs in {} are marked incomplete",
            run.outcome.steps as f64 * loaded.spec.world.dt,
            loaded.spec.duration,
            dir.display()
        );
        return Err(CliError::Interrupted);
    }
    Ok(run.passed())
}

fn print_summary(
    path: &std::path::Path,
    sc: &LoadedScenario,
    run: &sc::ScenarioRun,
    dir: &std::path::Path,
) {
    let (outcome, checks) = (&run.outcome, &run.checks);
    let verdict = if outcome.diverged {
        "DIVERGED"
    } else if outcome.interrupted {
        "INCOMPLETE"
    } else if run.passed() {
        "PASS"
    } else {
        "FAIL"
    };
    println!(
        "{}: {} with {} ({} s, seed {}): {}",
        path.display(),
        verdict,
        outcome.controller,
        sc.spec.duration,
        sc.spec.seed,
        outcome.outcome.name()
    );
    println!(
        "  {} pads in contact at the end, {} unsensed contacts (at most {:.2} N on links or off the pads)",
        outcome.pads_in_contact, outcome.unsensed_contacts, outcome.max_unsensed_force
    );
    let q = &outcome.quality;
    let eps = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    println!(
        "  grasp quality (Ferrari-Canny epsilon, N/N): planned {}, estimated at the end {}, true at the end {}",
        eps(q.planned),
        eps(q.estimated),
        eps(q.truth)
    );
    let s = &outcome.slip_score;
    let pct = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.0}%", v * 100.0));
    println!(
        "  slip flag: precision {}, recall {}, {}/{} slip episodes detected, median delay {}; friction belief {:.3}",
        pct(s.precision),
        pct(s.recall),
        s.detected,
        s.episodes,
        s.median_delay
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
    for c in checks {
        println!(
            "  [{}] {}: expected {}, got {}",
            if c.pass { "ok" } else { "FAIL" },
            c.name,
            c.expected,
            c.actual
        );
    }
    // Real time from the main phase actually simulated (none when it diverged at once).
    let simulated = outcome.steps as f64 * sc.spec.world.dt;
    let speed = if outcome.wall_time > 0.0 && outcome.steps > 0 {
        format!("{:.1}x real time", simulated / outcome.wall_time)
    } else {
        "no main phase ran".to_string()
    };
    println!(
        "  {} control ticks in {:.2} s wall ({speed}); outputs in {}",
        outcome.ticks.len(),
        outcome.wall_time,
        dir.display()
    );
}
