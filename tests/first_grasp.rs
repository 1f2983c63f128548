//! Issue 2, part 6: a first grasp that holds, for each hand.

use tactile_grasp::grasp::{GraspSetup, HoldReport, HoldTest};
use tactile_grasp::model::HandModel;
use tactile_grasp::sim::WorldConfig;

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

fn hold(
    hand_toml: &str,
    setup: fn(&HandModel) -> Option<GraspSetup>,
    close_time: f64,
) -> (HoldReport, f64) {
    let hand = HandModel::load(hand_toml).unwrap();
    let s = setup(&hand).expect("the hand has the grasp pose");
    let r = HoldTest {
        close_time,
        ..Default::default()
    }
    .run(&WorldConfig::default(), &hand, &s)
    .unwrap();
    (r, s.object.mass * 9.81)
}

#[test]
fn four_finger_hand_holds_a_5cm_100g_cube_for_5s() {
    let (r, mg) = hold(
        "assets/hands/four_finger/hand.toml",
        GraspSetup::four_finger_cube,
        0.3,
    );
    check("four_finger", &r);
    // The hand carries the cube's weight: |sum of hand forces| = m g within 2%.
    assert!((r.final_hand_force - mg).abs() <= 0.02 * mg, "{r:?}");
}

#[test]
fn three_finger_hand_holds_a_6cm_sphere_for_5s() {
    let (r, mg) = hold(
        "assets/hands/three_finger/hand.toml",
        GraspSetup::three_finger_sphere,
        0.3,
    );
    check("three_finger", &r);
    assert!((r.final_hand_force - mg).abs() <= 0.02 * mg, "{r:?}");
}

#[test]
fn allegro_hand_holds_a_6cm_sphere_in_a_three_finger_pinch_for_5s() {
    // Thumb against index and middle; contact configuration found offline by a search on
    // the kinematics (see the fixture), then squeezed 20 mm along the pad normals.
    let (r, mg) = hold(
        "assets/hands/allegro/hand.toml",
        GraspSetup::allegro_sphere,
        0.6,
    );
    check("allegro", &r);
    assert!((r.final_hand_force - mg).abs() <= 0.02 * mg, "{r:?}");
}
