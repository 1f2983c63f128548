//! Tactile synthesis + sensor model + estimation per tick, 4 pads × 64 / 256 / 1024 taxels,
//! on the four-finger hand holding the cube (issue 3 figures), with the physics step of the
//! same world measured in the same run for the ratio; estimation of a held reading against
//! a full one (issue 16).
//!
//! `cargo bench --bench tactile`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use tactile_grasp::estimate::{EstimatorConfig, Perception};
use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::HandModel;
use tactile_grasp::sim::{GroundTruth, WorldConfig};
use tactile_grasp::tactile::{SensorModel, TactileSystem};

fn tactile_tick(c: &mut Criterion) {
    let mut g = c.benchmark_group("tactile_tick");
    // A realistic, fully switched-on sensor.
    let model = tactile_grasp::bench::full_sensor();
    for side in [8usize, 16, 32] {
        let mut hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
        for p in &mut hand.pads {
            p.taxels.rows = side;
            p.taxels.cols = side;
        }
        let setup = GraspSetup::four_finger_cube(&hand).unwrap();
        let (mut world, _) = setup
            .held_world(&WorldConfig::default(), &hand, 0.3)
            .unwrap();
        world.step();
        let mut tactile = TactileSystem::new(&hand, &model, 7).unwrap();
        let mut perception =
            Perception::new(&hand, &tactile.synth.pads, &EstimatorConfig::default());
        let mut truth = GroundTruth::default();
        let mut q = vec![0.0; hand.num_joints()];
        let name = format!("4x{}", side * side);
        g.bench_function(
            format!("{name}/ground_truth+synthesis+sensor+estimation"),
            |b| {
                b.iter(|| {
                    world.ground_truth_into(&mut truth);
                    tactile.step(&world, &truth);
                    world.read_joint_positions(&mut q);
                    black_box(perception.update(&q, tactile.readings())[0].f_n)
                })
            },
        );
        g.bench_function(format!("{name}/synthesis+sensor+estimation"), |b| {
            world.ground_truth_into(&mut truth);
            b.iter(|| {
                tactile.step(&world, &truth);
                world.read_joint_positions(&mut q);
                black_box(perception.update(&q, tactile.readings())[0].f_n)
            })
        });
        if side == 8 {
            world.ground_truth_into(&mut truth);
            let mut maps = tactile.synth.empty_maps();
            let mut synth = tactile.synth.clone();
            g.bench_function("4x64/synthesis_only", |b| {
                b.iter(|| {
                    synth.synthesize(&world, &truth, &mut maps);
                    black_box(maps[0].pressure[0])
                })
            });
            g.bench_function("4x64/sensor_only", |b| {
                b.iter(|| black_box(tactile.step_with_maps(&maps, 0.001)))
            });
            g.bench_function("4x64/estimation_only", |b| {
                b.iter(|| black_box(perception.update(&q, tactile.readings())[0].f_n))
            });
            // The same readings again, as between two samples of a sensor slower than the
            // physics: the features are reused and only placed with the pad poses.
            let held = vec![false; tactile.readings().len()];
            g.bench_function("4x64/estimation_held_reading", |b| {
                b.iter(|| black_box(perception.update_kept(&q, tactile.readings(), &held)[0].f_n))
            });
            let mut ideal = TactileSystem::new(&hand, &SensorModel::default(), 7).unwrap();
            g.bench_function("4x64/ideal_sensor/synthesis+sensor+estimation", |b| {
                b.iter(|| {
                    ideal.step(&world, &truth);
                    black_box(perception.update(&q, ideal.readings())[0].f_n)
                })
            });
            g.bench_function("physics_step_same_world", |b| {
                b.iter(|| black_box(world.step()))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, tactile_tick);
criterion_main!(benches);
