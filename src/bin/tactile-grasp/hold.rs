//! `tactile-grasp hold`: a built-in setup closes on its object, the table goes, and the
//! hand holds it open loop.

use crate::error::CliError;
use std::path::PathBuf;
use tactile_grasp::model::HandModel;
use tactile_grasp::scenario::{Builtin, BuiltinRun, LoadedScenario};

/// The flags of `hold`.
#[derive(clap::Args)]
pub struct Args {
    /// Which grasp.
    #[arg(long, value_enum, default_value = "four-finger-cube")]
    setup: Builtin,
    /// The hand description (default: the setup's own hand under assets/hands/).
    #[arg(long)]
    hand: Option<PathBuf>,
    /// Object mass, kg (default: the setup's).
    #[arg(long, value_parser = crate::flags::mass)]
    mass: Option<f64>,
    /// Object friction coefficient (default: the setup's, 0.8).
    #[arg(long, value_parser = crate::flags::friction)]
    friction: Option<f64>,
    /// Holding time after settling, s, in (0, 3600].
    #[arg(long, default_value_t = 5.0, value_parser = crate::flags::hold_time)]
    hold_time: f64,
    /// Physics time step, s, in [1e-5, 0.01].
    #[arg(long, default_value_t = 0.001, value_parser = crate::flags::dt)]
    dt: f64,
    /// Solver iterations (substeps) per step [default: the world's].
    #[arg(long, value_parser = crate::flags::iterations)]
    solver_iterations: Option<usize>,
    /// Inner PGS iterations per substep [default: the world's].
    #[arg(long, value_parser = crate::flags::iterations)]
    pgs_iterations: Option<usize>,
    /// Solve friction in the position-correction pass too.
    #[arg(long)]
    friction_in_bias_pass: bool,
}

/// Largest drop after the settle for a hold, m.
const MAX_DROP: f64 = 2e-3;
/// Largest joint-limit violation for a hold, rad.
const MAX_LIMIT_VIOLATION: f64 = 0.02;

pub fn run(a: Args) -> Result<bool, CliError> {
    let file = a.hand.unwrap_or_else(|| a.setup.hand_file());
    let hand = HandModel::load(&file)?;
    for w in &hand.warnings {
        eprintln!("warning: {w}");
    }
    if !hand.poses.contains_key(a.setup.pose()) {
        return Err(CliError::flag(
            "--hand",
            format!(
                "{}: poses.{}: the setup needs this pose",
                file.display(),
                a.setup.pose()
            ),
        ));
    }
    let run = BuiltinRun {
        duration: a.hold_time,
        mass: a.mass,
        friction: a.friction,
        dt: Some(a.dt),
        solver_iterations: a.solver_iterations,
        pgs_iterations: a.pgs_iterations,
        friction_in_bias_pass: a.friction_in_bias_pass,
        ..Default::default()
    };
    let spec = a.setup.scenario(&file, &hand, &run)?;
    let loaded = LoadedScenario {
        path: format!("{}.toml", a.setup.name()).into(),
        hand: tactile_grasp::scenario::hand_with_overrides(&hand, &spec),
        spec,
    };
    let t = std::time::Instant::now();
    let o = tactile_grasp::scenario::execute(&loaded)?.outcome;
    let wall = t.elapsed().as_secs_f64();
    let r = &o.hold;
    let held =
        !o.diverged && r.max_drop <= MAX_DROP && r.max_limit_violation <= MAX_LIMIT_VIOLATION;
    let obj = &loaded.spec.object;
    println!(
        "{}: {} ({} kg, mu {}): drop {:.3} mm (max {:.3} mm) over {} s, hand force {:.3} N (m g {:.3} N), grip {:.2} N, limit violation {:.4} rad{}",
        file.display(),
        if held { "HELD" } else { "NOT HELD" },
        obj.mass,
        obj.friction,
        r.final_drop * 1e3,
        r.max_drop * 1e3,
        a.hold_time,
        r.hand_force,
        obj.mass * loaded.spec.world.gravity[2].abs(),
        r.hand_normal_force + 0.0,
        r.max_limit_violation,
        if o.diverged { ", DIVERGED" } else { "" }
    );
    if o.diverged && o.steps == 0 {
        println!(
            "the physics diverged in the closing phase ({:.2} s wall)",
            wall
        );
        return Ok(false);
    }
    let g = &loaded.spec.grasp;
    let steps = ((g.close_time + g.squeeze_time + g.settle_time) / a.dt).round() as u64 + o.steps;
    println!(
        "{} steps in {:.2} s wall: {:.0} steps/s, {:.1}x real time",
        steps,
        wall,
        steps as f64 / wall,
        steps as f64 * a.dt / wall
    );
    Ok(held)
}
