//! Closes the four-finger hand on a 5 cm, 100 g cube, removes the table and holds it 5 s.
//!
//! ```text
//! cargo run --release --example first_grasp
//! ```
use nalgebra::{Isometry3, Vector3};
use tactile_grasp::grasp::HoldTest;
use tactile_grasp::model::HandModel;
use tactile_grasp::sim::{HandPlacement, ObjectSpec, WorldConfig};

fn main() {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    // Palm facing down, 15.5 cm above the table; the cube sits on the table between the fingers.
    let placement = HandPlacement {
        pose: Isometry3::new(
            Vector3::new(0.0, 0.0, 0.155),
            Vector3::new(std::f64::consts::PI, 0.0, 0.0),
        ),
        ..Default::default()
    };
    let mut cube = ObjectSpec::cube(0.05, 0.1);
    cube.pose = Isometry3::translation(0.0, 0.0, 0.025);
    let grasp = hand.poses["pinch_cube50"].clone();
    let r = HoldTest::default()
        .run(&WorldConfig::default(), &hand, &placement, &cube, &grasp)
        .expect("valid world");
    println!(
        "held: drop {:.3} mm (max {:.3} mm), hand normal force {:.2} N, hand force {:.3} N (m g = {:.3} N), limit violation {:.4} rad, diverged {}",
        r.final_drop * 1e3,
        r.max_drop * 1e3,
        r.final_hand_normal_force,
        r.final_hand_force,
        0.1 * 9.81,
        r.max_limit_violation,
        r.diverged
    );
    println!(
        "{} steps in {:.2} s: {:.0} steps/s",
        r.steps,
        r.wall_time,
        r.steps as f64 / r.wall_time
    );
}
