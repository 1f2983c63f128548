//! Issue 2, part 6: a first grasp that holds, for each hand.

use nalgebra::{Isometry3, Vector3};
use std::f64::consts::PI;
use tactile_grasp::grasp::{HoldReport, HoldTest};
use tactile_grasp::model::HandModel;
use tactile_grasp::sim::{HandPlacement, ObjectShape, ObjectSpec, WorldConfig};

fn check(name: &str, r: &HoldReport) {
    eprintln!("{name}: {r:?}");
    assert!(!r.diverged, "{name}: world diverged");
    assert!(
        r.max_drop <= 2e-3,
        "{name}: object dropped {:.3} mm after settling",
        r.max_drop * 1e3
    );
    assert!(
        r.max_limit_violation <= 0.02,
        "{name}: joint beyond its limit by {:.4} rad",
        r.max_limit_violation
    );
}

#[test]
fn four_finger_hand_holds_a_5cm_100g_cube_for_5s() {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let placement = HandPlacement {
        pose: Isometry3::new(Vector3::new(0.0, 0.0, 0.155), Vector3::new(PI, 0.0, 0.0)),
        ..Default::default()
    };
    let mut cube = ObjectSpec::cube(0.05, 0.1);
    cube.pose = Isometry3::translation(0.0, 0.0, 0.025);
    let r = HoldTest::default()
        .run(
            &WorldConfig::default(),
            &hand,
            &placement,
            &cube,
            &hand.poses["pinch_cube50"],
        )
        .unwrap();
    check("four_finger", &r);
    // The hand carries the cube's weight: |sum of hand forces| = m g within 2%.
    assert!(
        (r.final_hand_force - 0.1 * 9.81).abs() <= 0.02 * 0.981,
        "{r:?}"
    );
}

#[test]
fn three_finger_hand_holds_a_6cm_sphere_for_5s() {
    let hand = HandModel::load("assets/hands/three_finger/hand.toml").unwrap();
    let placement = HandPlacement {
        pose: Isometry3::new(Vector3::new(0.0, 0.0, 0.135), Vector3::new(PI, 0.0, 0.0)),
        ..Default::default()
    };
    let ball = ObjectSpec {
        shape: ObjectShape::Sphere { radius: 0.03 },
        mass: 0.08,
        friction: 0.8,
        restitution: 0.0,
        pose: Isometry3::translation(0.0, 0.0, 0.03),
    };
    let r = HoldTest::default()
        .run(
            &WorldConfig::default(),
            &hand,
            &placement,
            &ball,
            &hand.poses["pinch_sphere60"],
        )
        .unwrap();
    check("three_finger", &r);
    assert!(
        (r.final_hand_force - 0.08 * 9.81).abs() <= 0.02 * 0.08 * 9.81,
        "{r:?}"
    );
}

#[test]
fn allegro_hand_holds_a_6cm_sphere_in_a_three_finger_pinch_for_5s() {
    let hand = HandModel::load("tests/fixtures/allegro/hand.toml").unwrap();
    // Thumb against index and middle; contact configuration found offline by a search
    // on the kinematics (see the fixture), then squeezed 20 mm along the pad normals.
    let contact = hand.poses["pinch_sphere60"].clone();
    let grasp = tactile_grasp::grasp::squeeze_targets(&hand, &contact, &[0, 1, 3], 0.020);
    // Palm facing down: the hand's x axis points down, the pinch axis (hand z) is horizontal.
    let rot = Vector3::new(0.0, PI / 2.0, 0.0);
    let c_hand = Vector3::new(0.1162, 0.0440, -0.0240);
    let r_obj = 0.03;
    let iso = Isometry3::new(Vector3::zeros(), rot);
    let c_world_rel = iso.rotation * c_hand;
    let palm = Vector3::new(0.0, 0.0, r_obj - c_world_rel.z);
    let placement = HandPlacement {
        pose: Isometry3::new(palm, rot),
        ..Default::default()
    };
    let ball = ObjectSpec {
        shape: ObjectShape::Sphere { radius: r_obj },
        mass: 0.05,
        friction: 0.8,
        restitution: 0.0,
        pose: Isometry3::translation(palm.x + c_world_rel.x, palm.y + c_world_rel.y, r_obj),
    };
    let r = HoldTest {
        close_time: 0.6,
        ..Default::default()
    }
    .run(&WorldConfig::default(), &hand, &placement, &ball, &grasp)
    .unwrap();
    check("allegro", &r);
    assert!(
        (r.final_hand_force - 0.05 * 9.81).abs() <= 0.02 * 0.05 * 9.81,
        "{r:?}"
    );
}
