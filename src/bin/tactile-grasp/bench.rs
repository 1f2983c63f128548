//! `tactile-grasp bench`: time every stage of the loop on the committed fixtures, in one
//! run, and print medians with the ratios taken within the run.

use crate::error::CliError;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::HandModel;
use tactile_grasp::refine::ControllerKind;

/// The flags of `bench`.
#[derive(clap::Args)]
pub struct Args {
    /// Fewer samples (a smoke run; noisier figures).
    #[arg(long)]
    quick: bool,
    /// Skip the scaling section.
    #[arg(long)]
    no_scaling: bool,
    /// The default scenario to time end to end.
    #[arg(long, default_value = "scenarios/slip.toml")]
    scenario: PathBuf,
}

pub fn run(a: Args) -> Result<bool, CliError> {
    use tactile_grasp::bench::*;
    let (quick, no_scaling, scenario) = (a.quick, a.no_scaling, a.scenario.as_path());
    let samples = if quick { 5 } else { 31 };
    let row = |name: &str, us: f64, note: String| {
        println!("{name:<58} {us:>10.1} µs  {note}");
    };
    let four = HandModel::load("assets/hands/four_finger/hand.toml")?;
    let three = HandModel::load("assets/hands/three_finger/hand.toml")?;
    let cube = GraspSetup::four_finger_cube(&four)
        .ok_or_else(|| CliError::flag("assets", "four_finger: pose pinch_cube50 missing"))?;
    let sphere = GraspSetup::three_finger_sphere(&three)
        .ok_or_else(|| CliError::flag("assets", "three_finger: pose pinch_sphere60 missing"))?;
    let usage = |e: tactile_grasp::sim::SimError| CliError::Sim(e);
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
        .ok_or_else(|| CliError::flag("assets", "allegro: pose pinch_sphere60 missing"))?;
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
    let (force_us, force_st) = tactile_grasp::bench::force_qp_tick_us(&four, &mut w4, samples);
    row(
        "qp tick (the default, force-level): FK + grasp model + solve",
        force_us,
        format!(
            "{}; {:.1} µs per physics step at 100 Hz",
            force_st.name(),
            force_us / 10.0
        ),
    );
    let QpTickTiming {
        tick_us: qp_us,
        solve_us,
        status: st,
    } = qp_tick_us(&four, &mut w4, true, samples);
    row(
        "qp-lesson tick: linearise + assemble + Clarabel solve (16 DOF)",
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
    let qp_nb = qp_tick_us(&four, &mut w4, false, samples).tick_us;
    row(
        "qp-lesson tick without the balance band",
        qp_nb,
        String::new(),
    );
    let RecordedQps { qps, chains } = scenario_qps(scenario)?;
    let ReplayTiming {
        solve_us: replay,
        iterations: [lo, mid, hi],
    } = qp_replay_us(&qps, &chains, if quick { 1 } else { 5 });
    row(
        &format!(
            "qp-lesson's Clarabel solve, its {} QPs of the default scenario",
            qps.len()
        ),
        replay,
        format!("iterations {lo}-{hi}, median {mid}"),
    );
    let cl_ideal = closed_loop_step_us(
        &four,
        &cube,
        ControllerKind::Qp,
        &Default::default(),
        samples,
    );
    row(
        "closed-loop step (qp, ideal sensor), after a payload step",
        cl_ideal,
        format!(
            "{:.2}x the physics step; {:.1}x real time",
            cl_ideal / phys4,
            1e3 / cl_ideal
        ),
    );
    let cl_full = closed_loop_step_us(&four, &cube, ControllerKind::Qp, &full, samples);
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
    let ScenarioTiming {
        wall,
        simulated: sim,
        main_phase: main_sim,
        parts: [mw, mp, ms, mc],
    } = default_scenario(scenario, if quick { 3 } else { 9 })?;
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
                    controllers: vec![ControllerKind::OpenLoop.into(), ControllerKind::Qp.into()],
                    out: out.clone(),
                    resume: false,
                    shard: None,
                    progress: tactile_grasp::montecarlo::Progress::Quiet,
                };
                let r = tactile_grasp::montecarlo::run(&st, &opts, &AtomicBool::new(false))?;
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
