//! The library in a page: a hand from its hand.toml, a world stepped by hand, then a whole
//! trial (close, lift off the table, a payload step) under the force-level QP, and a
//! scenario file run the way the `scenario` command runs it.
//!
//! Run from the repository root: `cargo run --release --example library`.

use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::{HandModel, Kinematics};
use tactile_grasp::refine::{ControllerConfig, ControllerKind};
use tactile_grasp::runner::{Perturbation, TrialConfig, run_trial};
use tactile_grasp::sim::{HandPlacement, World, WorldConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // A hand, its kinematics and a world: the physics alone.
    let hand = HandModel::load("assets/hands/four_finger/hand.toml")?;
    let kin = Kinematics::new(&hand); // FK, point and direction Jacobians (f64)
    let mut world = World::new(&WorldConfig::default(), &hand, &HandPlacement::default())?;
    world.set_joint_targets(hand.poses["pinch_cube50"].as_slice())?;
    for _ in 0..100 {
        world.step();
    }
    let truth = world.ground_truth(); // per contact, per hand link, per pad
    println!(
        "{} joints, {} bodies, {} pads; after 0.1 s the joints are up to {:.3} rad; {} contacts",
        kin.num_joints(),
        kin.num_bodies(),
        hand.pads.len(),
        world.joint_positions().amax(),
        truth.points.len()
    );

    // A whole trial: close on the cube, remove the table, add 0.2 kg at t = 0.2 s.
    let setup = GraspSetup::four_finger_cube(&hand).ok_or("the hand has no pinch_cube50 pose")?;
    let cfg = TrialConfig {
        duration: 1.0,
        perturbations: vec![Perturbation::Payload {
            time: 0.2,
            mass: 0.2,
        }],
        ..Default::default()
    };
    let pitches = tactile_grasp::tactile::pad_pitches(&hand);
    let mut controller = ControllerKind::Qp.build(&hand, &pitches, &ControllerConfig::default());
    let outcome = run_trial(&hand, &setup, &cfg, controller.as_mut())?;
    println!(
        "qp: {} with the payload, largest slip {:.2} mm",
        outcome.outcome.name(),
        outcome.max_slip * 1e3
    );

    // A scenario file: loaded, validated, compiled to a trial and run, with its checks.
    let sc = tactile_grasp::scenario::load(std::path::Path::new("scenarios/slip.toml"))?;
    let run = tactile_grasp::scenario::execute(&sc)?;
    println!(
        "scenarios/slip.toml: {}",
        if run.passed() { "PASS" } else { "FAIL" }
    );
    Ok(())
}
