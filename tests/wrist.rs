//! Issue 2, part 4: a moving palm. A kinematic palm as the multibody root does not move in
//! Rapier (verified in the design), so a driven palm is a dynamic root welded to a
//! kinematic wrist. This checks that it tracks its trajectory and carries a held object.

use nalgebra::Isometry3;
use std::f64::consts::PI;
use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::HandModel;
use tactile_grasp::sim::{HandPlacement, StepStatus, World, WorldConfig};

#[test]
fn driven_palm_tracks_a_lift_and_carries_the_held_cube() {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let mut setup = GraspSetup::four_finger_cube(&hand).unwrap();
    setup.placement.driven = true;
    let start = setup.placement.pose;
    // Closed, ground removed, settled: held by the driven palm alone.
    let (mut world, o) = setup
        .held_world(&WorldConfig::default(), &hand, 0.3)
        .unwrap();
    let rel0 = world.palm_pose().inverse() * world.object_pose(o);
    // Lift 10 cm in 1 s (smooth cosine profile), then shake sideways at 2 Hz, 1 cm.
    let mut worst_track: f64 = 0.0;
    for i in 0..2000 {
        let t = (i + 1) as f64 * world.dt();
        let lift = if t < 1.0 {
            0.05 * (1.0 - (PI * t).cos())
        } else {
            0.1
        };
        let shake = if t > 1.0 {
            0.01 * (2.0 * PI * 2.0 * (t - 1.0)).sin()
        } else {
            0.0
        };
        let target = Isometry3::translation(shake, 0.0, lift) * start;
        world.set_palm_target(target).unwrap();
        assert_eq!(world.step(), StepStatus::Ok);
        let err = (world.palm_pose().translation.vector - target.translation.vector).norm();
        worst_track = worst_track.max(err);
    }
    let rel1 = world.palm_pose().inverse() * world.object_pose(o);
    let slip = (rel1.translation.vector - rel0.translation.vector).norm();
    eprintln!(
        "palm tracking error {:.4} mm, in-hand slip {:.3} mm",
        worst_track * 1e3,
        slip * 1e3
    );
    assert!(
        worst_track < 1e-3,
        "palm tracking error {:.3} mm",
        worst_track * 1e3
    );
    assert!(slip < 3e-3, "cube moved {:.2} mm in the hand", slip * 1e3);
    assert!(world.object_pose(o).translation.z > 0.1, "cube was lifted");
    // A fixed palm refuses a target.
    let mut fixed = World::new(&WorldConfig::default(), &hand, &HandPlacement::default()).unwrap();
    assert!(fixed.set_palm_target(start).is_err());
}
