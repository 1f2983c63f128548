//! Physics step of the held-object worlds (issue 2 figures).
//!
//! `cargo bench --bench physics`: per-step time, and 5000-step runs (steps/s = 5000 / time);
//! `physics_solver/<world>/<substeps>x<pgs>` times the solver settings tried against creep
//! (issue 12) in one run, so their cost ratios come from the same machine state.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::{Duration, Instant};
use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::HandModel;
use tactile_grasp::sim::{World, WorldConfig};

type SetupFn = fn(&HandModel) -> Option<GraspSetup>;

const WORLDS: [(&str, &str, SetupFn, f64); 3] = [
    (
        "four_finger_cube",
        "assets/hands/four_finger/hand.toml",
        GraspSetup::four_finger_cube,
        0.3,
    ),
    (
        "three_finger_sphere",
        "assets/hands/three_finger/hand.toml",
        GraspSetup::three_finger_sphere,
        0.3,
    ),
    (
        "allegro_sphere",
        "assets/hands/allegro/hand.toml",
        GraspSetup::allegro_sphere,
        0.6,
    ),
];

fn held(path: &str, setup: SetupFn, close: f64) -> World {
    held_with(path, setup, close, &WorldConfig::default())
}

fn held_with(path: &str, setup: SetupFn, close: f64, cfg: &WorldConfig) -> World {
    let hand = HandModel::load(path).unwrap();
    let s = setup(&hand).unwrap();
    s.held_world(cfg, &hand, close).unwrap().0
}

/// (substeps, inner PGS iterations, friction in the bias pass): the old default first.
const SOLVER_SETTINGS: [(usize, usize, bool); 5] = [
    (4, 1, false),
    (4, 1, true),
    (4, 2, false),
    (2, 2, false),
    (1, 4, false),
];

fn solver_settings(c: &mut Criterion) {
    let mut g = c.benchmark_group("physics_solver");
    for (name, path, setup, close) in WORLDS {
        for (substeps, pgs, bias) in SOLVER_SETTINGS {
            let cfg = WorldConfig {
                solver_iterations: substeps,
                pgs_iterations: pgs,
                friction_in_bias_pass: bias,
                ..Default::default()
            };
            let mut world = held_with(path, setup, close, &cfg);
            let id = format!("{name}/{substeps}x{pgs}{}", if bias { "_bias" } else { "" });
            g.bench_function(id, |b| b.iter(|| black_box(world.step())));
        }
    }
    g.finish();
}

fn step(c: &mut Criterion) {
    let mut g = c.benchmark_group("physics_step");
    for (name, path, setup, close) in WORLDS {
        let mut world = held(path, setup, close);
        g.bench_function(name, |b| b.iter(|| black_box(world.step())));
    }
    g.finish();
}

fn run_5000(c: &mut Criterion) {
    let mut g = c.benchmark_group("held_world_5000_steps");
    g.sample_size(10).measurement_time(Duration::from_secs(12));
    for (name, path, setup, close) in WORLDS {
        let mut world = held(path, setup, close);
        g.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let t = Instant::now();
                for _ in 0..iters {
                    for _ in 0..5000 {
                        black_box(world.step());
                    }
                }
                t.elapsed()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, step, run_5000, solver_settings);
criterion_main!(benches);
