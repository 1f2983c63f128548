//! QP assembly + solve per control tick for the 16-DOF four-finger hand (issue 4 figures),
//! on a fixture input: the held cube's estimates with every pad on the verge of slipping.
//! Prints the p99 of 2000 timed ticks after criterion's median.
//!
//! `cargo bench --bench refine`

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use std::hint::black_box;
use std::time::Instant;
use tactile_grasp::estimate::{ContactEstimate, EstimatorConfig, Perception};
use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::HandModel;
use tactile_grasp::refine::{ControlInput, Controller, ControllerConfig, GraspPlan, QpController};
use tactile_grasp::sim::{GroundTruth, WorldConfig};
use tactile_grasp::tactile::{SensorModel, TactileSystem};

fn fixture() -> (
    HandModel,
    Vec<f64>,
    Vec<ContactEstimate>,
    GraspPlan,
    Vec<f64>,
) {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let setup = GraspSetup::four_finger_cube(&hand).unwrap();
    let (mut world, _) = setup
        .held_world(&WorldConfig::default(), &hand, 0.3)
        .unwrap();
    let mut tactile = TactileSystem::new(&hand, &SensorModel::default(), 1).unwrap();
    let mut perception = Perception::new(&hand, &tactile.synth.pads, &EstimatorConfig::default());
    let mut truth = GroundTruth::default();
    let mut q = vec![0.0; hand.num_joints()];
    for _ in 0..20 {
        world.step();
        world.ground_truth_into(&mut truth);
        tactile.step(&world, &truth);
        world.read_joint_positions(&mut q);
        perception.update(&q, tactile.readings());
    }
    let plan = GraspPlan::from_estimates(perception.estimates());
    // On the verge of slipping: shear at 98% of the friction cone on every pad.
    let est: Vec<ContactEstimate> = perception
        .estimates()
        .iter()
        .map(|e| {
            let t = e.f_t.try_normalize(1e-12).unwrap_or(Vector3::z());
            let f_t = t * 0.98 * 0.8 * e.f_n;
            ContactEstimate {
                f_t,
                h: -0.02,
                gamma: 0.02 * 0.8 * e.f_n,
                ..*e
            }
        })
        .collect();
    let pitches = tactile.synth.pads.iter().map(|p| p.layout.pitch).collect();
    let targets = world.joint_targets().to_vec();
    (hand, pitches, est, plan, [q, targets].concat())
}

fn qp_tick(c: &mut Criterion) {
    let (hand, pitches, est, plan, qt) = fixture();
    let n = hand.num_joints();
    let (q, targets) = qt.split_at(n);
    let mut qp = QpController::new(&hand, &pitches, &ControllerConfig::default());
    let input = ControlInput {
        time: 0.0,
        q,
        targets,
        contacts: &est,
        plan: &plan,
    };
    let mut delta = vec![0.0; n];
    let out = qp.control(&input, &mut delta);
    assert!(
        matches!(out.status, tactile_grasp::refine::ControlStatus::Solved),
        "{:?}",
        out.status
    );
    c.bench_function("qp_control_tick/four_finger_16dof", |b| {
        b.iter(|| black_box(qp.control(&input, &mut delta).cost))
    });
    let mut times: Vec<f64> = (0..2000)
        .map(|_| {
            let t = Instant::now();
            black_box(qp.control(&input, &mut delta));
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    times.sort_by(|a, b| a.total_cmp(b));
    println!(
        "qp_control_tick/four_finger_16dof over 2000 ticks: median {:.1} us, p99 {:.1} us, {:?}",
        times[1000],
        times[1980],
        qp.statuses()
    );
    // The same without the balance band (6 rows coupling every joint).
    let cfg = ControllerConfig {
        balance: false,
        ..Default::default()
    };
    let mut free = QpController::new(&hand, &pitches, &cfg);
    c.bench_function("qp_control_tick/four_finger_16dof_no_balance", |b| {
        b.iter(|| black_box(free.control(&input, &mut delta).cost))
    });
}

criterion_group!(benches, qp_tick);
criterion_main!(benches);
