//! `tactile-grasp compare`: one payload-step trial of the built-in four-finger cube under
//! each controller.

use crate::error::CliError;
use tactile_grasp::model::HandModel;
use tactile_grasp::refine::ControllerKind;
use tactile_grasp::scenario::{Builtin, BuiltinRun, LoadedScenario};

/// The flags of `compare`.
#[derive(clap::Args)]
pub struct Args {
    /// Added mass at 0.2 s, kg, in [0, 10] (the cube's mass triples at 0.2).
    #[arg(long, default_value_t = 0.2, value_parser = crate::flags::payload)]
    payload: f64,
    /// Main-phase duration, s, in (0.2, 600].
    #[arg(long, default_value_t = 2.0, value_parser = crate::flags::compare_duration)]
    duration: f64,
    /// Controllers, comma-separated, each once.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "open-loop,grip,gradient,qp"
    )]
    controllers: Vec<ControllerKind>,
}

pub fn run(a: Args) -> Result<bool, CliError> {
    tactile_grasp::validate::distinct(&a.controllers, "controllers")
        .map_err(|e| CliError::flag("--controllers", e.message))?;
    let setup = Builtin::FourFingerCube;
    let file = setup.hand_file();
    let hand = HandModel::load(&file)?;
    println!(
        "payload +{} kg at 0.2 s on the 0.1 kg cube, {} s",
        a.payload, a.duration
    );
    println!(
        "{:<10} {:>8} {:>14} {:>17} {:>12}  statuses",
        "controller", "outcome", "max slip (mm)", "control (us/tick)", "ctl/physics"
    );
    let mut all = true;
    for &controller in &a.controllers {
        let run = BuiltinRun {
            controller,
            duration: a.duration,
            payload: Some(a.payload),
            ..Default::default()
        };
        let spec = setup.scenario(&file, &hand, &run)?;
        let loaded = LoadedScenario {
            path: format!("{}.toml", setup.name()).into(),
            hand: tactile_grasp::scenario::hand_with_overrides(&hand, &spec),
            spec,
        };
        let o = tactile_grasp::scenario::execute(&loaded)?.outcome;
        all &= o.held;
        let st: Vec<String> = o
            .statuses
            .iter()
            .map(|(k, v)| format!("{}={v}", k.name()))
            .collect();
        println!(
            "{:<10} {:>8} {:>14.2} {:>17.1} {:>11.1}%  {}",
            controller.name(),
            o.outcome.name(),
            o.max_slip * 1e3,
            o.control_time / o.ticks.len().max(1) as f64 * 1e6,
            100.0 * o.control_time / o.physics_time.max(1e-12),
            st.join(" ")
        );
    }
    Ok(all)
}
