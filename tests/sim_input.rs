//! Numerical trouble and bad values at the world's boundary: refused with an error, never a
//! panic inside Rapier (a NaN reaching a motor constraint panics there).

use tactile_grasp::model::HandModel;
use tactile_grasp::sim::{HandPlacement, ObjectSpec, SimError, StepStatus, World, WorldConfig};

fn world() -> World {
    let hand = HandModel::load("assets/hands/three_finger/hand.toml").unwrap();
    World::new(&WorldConfig::default(), &hand, &HandPlacement::default()).unwrap()
}

#[test]
fn non_finite_or_wrong_length_targets_are_refused_and_change_nothing() {
    let mut w = world();
    let before = w.joint_targets().to_vec();
    let mut bad = before.clone();
    bad[2] = f64::NAN;
    assert_eq!(
        w.set_joint_targets(&bad),
        Err(SimError::NonFinite {
            what: "joint target"
        })
    );
    bad[2] = f64::INFINITY;
    assert!(w.set_joint_targets(&bad).is_err());
    assert!(matches!(
        w.set_joint_targets(&before[..3]),
        Err(SimError::Length { .. })
    ));
    assert_eq!(w.joint_targets(), &before[..]);
    assert!(w.set_joint_gains(0, f64::NAN, 0.1, 1.0).is_err());
    assert_eq!(w.step(), StepStatus::Ok);
}

#[test]
fn targets_beyond_the_limits_are_clamped() {
    let mut w = world();
    let n = w.num_joints();
    w.set_joint_targets(&vec![100.0; n]).unwrap();
    let hand = HandModel::load("assets/hands/three_finger/hand.toml").unwrap();
    for (t, j) in w.joint_targets().iter().zip(&hand.joints) {
        assert_eq!(*t, j.upper);
    }
}

#[test]
fn bad_world_settings_and_objects_are_errors() {
    let hand = HandModel::load("assets/hands/three_finger/hand.toml").unwrap();
    for cfg in [
        WorldConfig {
            dt: 0.0,
            ..Default::default()
        },
        WorldConfig {
            dt: f64::NAN,
            ..Default::default()
        },
        WorldConfig {
            solver_iterations: 0,
            ..Default::default()
        },
        WorldConfig {
            gravity: [0.0, f64::INFINITY, 0.0],
            ..Default::default()
        },
        WorldConfig {
            hand_friction: -1.0,
            ..Default::default()
        },
    ] {
        assert!(
            World::new(&cfg, &hand, &HandPlacement::default()).is_err(),
            "{cfg:?}"
        );
    }
    let mut w = world();
    for spec in [
        ObjectSpec::cube(0.05, -0.1),
        ObjectSpec::cube(0.0, 0.1),
        ObjectSpec {
            friction: -0.5,
            ..ObjectSpec::cube(0.05, 0.1)
        },
        ObjectSpec {
            restitution: 2.0,
            ..ObjectSpec::cube(0.05, 0.1)
        },
        ObjectSpec::cube(f64::NAN, 0.1),
    ] {
        assert!(w.add_object(&spec).is_err(), "{spec:?}");
    }
    assert_eq!(w.num_objects(), 0);
}
