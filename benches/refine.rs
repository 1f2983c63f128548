//! QP assembly + solve per control tick for the 16-DOF four-finger hand (issue 4 figures),
//! on a fixture input: the held cube's estimates with every pad on the verge of slipping.
//! Prints the p99 of 2000 timed ticks after criterion's median. Then the Clarabel solves
//! alone, on the QPs one run of `scenarios/slip.toml` really solves.
//!
//! `force_qp_control_tick`: the force-level `qp` (issue 13): FK, the grasp model, the
//! assembly and the Clarabel solve, each call from a reset controller so that every call
//! refines (a held controller would converge and hold); and, in the same run, the physics
//! step of the held world, so that the two medians compare on one machine state.
//!
//! `cargo bench --bench refine`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Instant;
use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::HandModel;
use tactile_grasp::refine::{Controller, ControllerConfig, ForceQpController, QpController};

/// Sorted wall times of 2000 calls of `f`, µs (`f` returns what it times: its setup, if
/// any, comes before `Instant::now` through `prepare`).
fn timed(mut prepare: impl FnMut(), mut f: impl FnMut()) -> Vec<f64> {
    let mut times: Vec<f64> = (0..2000)
        .map(|_| {
            prepare();
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    times.sort_by(|a, b| a.total_cmp(b));
    times
}

/// The fixture: the four-finger hand holding the cube, the QP input, and the world.
fn fixture() -> (
    HandModel,
    tactile_grasp::sim::World,
    tactile_grasp::bench::QpFixture,
) {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let setup = GraspSetup::four_finger_cube(&hand).unwrap();
    let mut world = tactile_grasp::bench::held(&hand, &setup).unwrap();
    let fx = tactile_grasp::bench::QpFixture::new(&hand, &mut world);
    (hand, world, fx)
}

fn qp_tick(c: &mut Criterion) {
    let (hand, _world, fx) = fixture();
    let (n, pitches) = (hand.num_joints(), &fx.pitches);
    let mut qp = QpController::new(&hand, pitches, &ControllerConfig::default());
    let input = fx.input();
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
    let times = timed(
        || {},
        || {
            black_box(qp.control(&input, &mut delta));
        },
    );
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
    let mut free = QpController::new(&hand, pitches, &cfg);
    c.bench_function("qp_control_tick/four_finger_16dof_no_balance", |b| {
        b.iter(|| black_box(free.control(&input, &mut delta).cost))
    });
    // The QPs the default scenario really solves (recorded from one run), replayed on one
    // solver as the controller uses it: one iteration is all of them.
    let tactile_grasp::bench::RecordedQps { qps, chains } =
        tactile_grasp::bench::scenario_qps(std::path::Path::new("scenarios/slip.toml")).unwrap();
    let mut solver = tactile_grasp::refine::LocalQp::new(n, chains.clone());
    println!("qp_solve/default_scenario: {} QPs per iteration", qps.len());
    c.bench_function("qp_solve/default_scenario_all_qps", |b| {
        b.iter(|| {
            for d in &qps {
                black_box(solver.solve(d).iterations);
            }
        })
    });
    let tactile_grasp::bench::ReplayTiming {
        solve_us: per_solve,
        iterations: [lo, mid, hi],
    } = tactile_grasp::bench::qp_replay_us(&qps, &chains, 5);
    println!(
        "qp_solve/default_scenario: median {per_solve:.1} us per solve, iterations {lo}-{hi} (median {mid})"
    );
}

fn force_qp_tick(c: &mut Criterion) {
    let (hand, mut world, fx) = fixture();
    let n = hand.num_joints();
    let mut qp = ForceQpController::new(&hand, &fx.pitches, &ControllerConfig::default());
    let input = fx.input();
    let mut delta = vec![0.0; n];
    let out = qp.control(&input, &mut delta);
    assert!(
        matches!(out.status, tactile_grasp::refine::ControlStatus::Solved),
        "{:?}",
        out.status
    );
    c.bench_function("force_qp_control_tick/four_finger_16dof", |b| {
        b.iter(|| {
            qp.reset();
            black_box(qp.control(&input, &mut delta).cost)
        })
    });
    let times = {
        let qp = std::cell::RefCell::new(&mut qp);
        timed(
            || qp.borrow_mut().reset(),
            || {
                black_box(qp.borrow_mut().control(&input, &mut delta));
            },
        )
    };
    let tick = times[1000];
    let steps = timed(
        || {},
        || {
            black_box(world.step());
        },
    );
    // The Clarabel solve alone, on the tick's data, on a solver of its own.
    let data = qp.last_data().clone();
    let mut solver = tactile_grasp::refine::ForceQp::new(n, qp.chains());
    let first = solver.solve(&data).status;
    assert!(first.is_usable(), "{first:?}");
    let solves = timed(
        || {},
        || {
            black_box(solver.solve(&data).iterations);
        },
    );
    println!(
        "force_qp_solve alone: median {:.1} us, {} iterations",
        solves[1000],
        solver.solve(&data).iterations
    );
    c.bench_function("force_qp_control_tick/physics_step_same_world", |b| {
        b.iter(|| black_box(world.step()))
    });
    println!(
        "force_qp_control_tick over 2000 ticks: median {tick:.1} us, p99 {:.1} us, {:?}; physics step median {:.1} us (ratio {:.2}; one control tick per 10 steps)",
        times[1980],
        qp.statuses(),
        steps[1000],
        tick / steps[1000]
    );
}

criterion_group!(benches, qp_tick, force_qp_tick);
criterion_main!(benches);
