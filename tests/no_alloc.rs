//! Issue 7: after warm-up, the per-step hot path allocates nothing of ours.
//!
//! A counting global allocator counts, per thread, the heap allocations made outside the
//! third-party calls that `tactile_grasp::probe` marks (Rapier's step, Clarabel's solve),
//! and those inside them separately. Each test warms up, then runs many steps and expects
//! zero of ours.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static OURS: Cell<u64> = const { Cell::new(0) };
    static THEIRS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    // try_with: the thread-locals may be gone while a thread shuts down.
    if tactile_grasp::probe::in_dependency() {
        let _ = THEIRS.try_with(|c| c.set(c.get() + 1));
    } else {
        let _ = OURS.try_with(|c| c.set(c.get() + 1));
    }
}

// SAFETY: forwards to the system allocator; the counters are const-initialised
// thread-locals without destructors, which never allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// (ours, theirs) allocations made by `f` on this thread.
fn counted(f: impl FnOnce()) -> (u64, u64) {
    let (o, t) = (OURS.with(|c| c.get()), THEIRS.with(|c| c.get()));
    f();
    (OURS.with(|c| c.get()) - o, THEIRS.with(|c| c.get()) - t)
}

use tactile_grasp::estimate::{EstimatorConfig, Perception};
use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::HandModel;
use tactile_grasp::refine::{ControllerConfig, ControllerKind};
use tactile_grasp::runner::{Perturbation, Trial, TrialConfig};
use tactile_grasp::sim::{GroundTruth, WorldConfig};
use tactile_grasp::tactile::{SensorModel, TactileSystem};

/// Every part of the sensor model switched on (with two samples of latency, so the
/// latency ring is exercised too).
fn full_sensor() -> SensorModel {
    SensorModel {
        latency: 2,
        ..tactile_grasp::bench::full_sensor()
    }
}

/// The counter itself works: a Vec allocates, and is counted as ours.
#[test]
fn the_counter_sees_an_allocation() {
    let (ours, theirs) = counted(|| {
        std::hint::black_box(vec![1u8; 10]);
    });
    assert_eq!((ours, theirs), (1, 0));
}

/// Ground truth, synthesis, the full sensor model and the estimators, per physics step.
#[test]
fn sensing_and_estimation_allocate_nothing_per_step() {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let setup = GraspSetup::four_finger_cube(&hand).unwrap();
    let (mut world, _) = setup
        .held_world(&WorldConfig::default(), &hand, 0.3)
        .unwrap();
    let mut tactile = TactileSystem::new(&hand, &full_sensor(), 3).unwrap();
    let mut perception = Perception::new(&hand, &tactile.synth.pads, &EstimatorConfig::default());
    let mut truth = GroundTruth::default();
    let mut q = vec![0.0; hand.num_joints()];
    let mut step = |world: &mut tactile_grasp::sim::World| {
        world.step();
        world.ground_truth_into(&mut truth);
        tactile.step(world, &truth);
        world.read_joint_positions(&mut q);
        std::hint::black_box(perception.update(&q, tactile.readings())[0].f_n);
    };
    for _ in 0..200 {
        step(&mut world);
    }
    let (ours, theirs) = counted(|| {
        for _ in 0..1000 {
            step(&mut world);
        }
    });
    assert_eq!(
        ours, 0,
        "our allocations in 1000 steps (Rapier's: {theirs})"
    );
    assert!(truth.pads.iter().filter(|p| p.in_contact).count() >= 2);
}

/// Whole main-phase steps of a trial, control ticks included, under every controller,
/// with a payload step inside the counted window.
#[test]
fn trial_steps_allocate_nothing_of_ours_after_warm_up() {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let setup = GraspSetup::four_finger_cube(&hand).unwrap();
    let pitches = tactile_grasp::tactile::pad_pitches(&hand);
    for name in ControllerKind::ALL {
        // The force-level qp catches a 0.2 kg step in two ticks: give it a heavier one, so
        // that it refines for long inside the counted window.
        let cfg = TrialConfig {
            sensor: full_sensor(),
            duration: 2.0,
            perturbations: vec![Perturbation::Payload {
                time: 0.5,
                mass: if name == ControllerKind::Qp { 0.4 } else { 0.2 },
            }],
            ..Default::default()
        };
        let mut c = name.build(&hand, &pitches, &ControllerConfig::default());
        let mut trial = Trial::start(&hand, &setup, &cfg, c.as_mut()).unwrap();
        for _ in 0..300 {
            trial.step().unwrap();
        }
        let mut steps = 0;
        let (ours, theirs) = counted(|| {
            while steps < 1200 && trial.step().unwrap() {
                steps += 1;
            }
        });
        assert!(steps >= 1000, "{name}: the trial ended after {steps} steps");
        assert_eq!(
            ours, 0,
            "{name}: our allocations in {steps} steps (Rapier's and Clarabel's: {theirs})"
        );
        let o = trial.finish();
        assert!(o.ticks.len() >= 100, "{name}");
        // The refining controllers really refined inside the counted window (the payload
        // comes at 0.5 s, after the warm-up; before it they hold).
        use tactile_grasp::refine::ControlStatus;
        if name != ControllerKind::OpenLoop {
            let refined: u64 = o
                .statuses
                .iter()
                .filter(|(s, _)| matches!(s, ControlStatus::Solved | ControlStatus::Step))
                .map(|(_, n)| n)
                .sum();
            assert!(refined > 4, "{name}: {:?}", o.statuses);
        }
    }
}
