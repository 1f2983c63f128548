//! The closed loop (issue 7): the main phase of the default scenario's trial (2000 physics
//! steps with sensing and estimation, 200 QP control ticks, the payload step at 0.2 s)
//! against 2000 raw physics steps of the same held world, and the whole default scenario
//! end to end (closing phase, tare, plan, main phase).
//!
//! `cargo bench --bench closed_loop`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::HandModel;
use tactile_grasp::refine::{ControllerConfig, ControllerKind};
use tactile_grasp::runner::{Perturbation, Trial, TrialConfig};

fn closed_loop(c: &mut Criterion) {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let setup = GraspSetup::four_finger_cube(&hand).unwrap();
    let pitches = tactile_grasp::tactile::pad_pitches(&hand);
    let cfg = TrialConfig {
        duration: 2.0,
        perturbations: vec![Perturbation::Payload {
            time: 0.2,
            mass: 0.2,
        }],
        ..Default::default()
    };
    let mut g = c.benchmark_group("closed_loop");
    g.sample_size(10);
    for (name, sensor) in [
        ("ideal_sensor", Default::default()),
        ("full_sensor", tactile_grasp::bench::full_sensor()),
    ] {
        let cfg = TrialConfig {
            sensor,
            ..cfg.clone()
        };
        // One main phase per iteration: 2000 steps (200 control ticks, QP refining after
        // the payload); building the world and the closing phase are not timed.
        g.bench_function(format!("main_phase_2000_steps_qp/{name}"), |b| {
            b.iter_custom(|iters| {
                let mut total = std::time::Duration::ZERO;
                for _ in 0..iters {
                    let mut ctl =
                        ControllerKind::Qp.build(&hand, &pitches, &ControllerConfig::default());
                    let mut trial = Trial::start(&hand, &setup, &cfg, ctl.as_mut()).unwrap();
                    let t = std::time::Instant::now();
                    for _ in 0..2000 {
                        black_box(trial.step().unwrap());
                    }
                    total += t.elapsed();
                }
                total
            })
        });
    }
    let mut world = tactile_grasp::bench::held(&hand, &setup).unwrap();
    g.bench_function("raw_physics_2000_steps", |b| {
        b.iter(|| {
            for _ in 0..2000 {
                black_box(world.step());
            }
        })
    });
    g.finish();
    let sc = tactile_grasp::scenario::load(std::path::Path::new("scenarios/slip.toml")).unwrap();
    let mut g = c.benchmark_group("scenario");
    g.sample_size(10);
    g.bench_function("slip_toml_end_to_end_3s_simulated", |b| {
        b.iter(|| {
            black_box(
                tactile_grasp::scenario::execute(&sc)
                    .unwrap()
                    .outcome
                    .max_slip,
            )
        })
    });
    g.finish();
}

criterion_group!(benches, closed_loop);
criterion_main!(benches);
