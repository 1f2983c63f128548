//! Physics step of the held-object worlds (issue 2 figures).
//!
//! `cargo bench --bench physics`: per-step time, and 5000-step runs (steps/s = 5000 / time).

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
    let hand = HandModel::load(path).unwrap();
    let s = setup(&hand).unwrap();
    s.held_world(&WorldConfig::default(), &hand, close)
        .unwrap()
        .0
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

criterion_group!(benches, step, run_5000);
criterion_main!(benches);
