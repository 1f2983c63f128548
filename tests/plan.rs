//! Issue 12, part 7: a plan that is not the execution.

use nalgebra::{Isometry3, Vector3};
use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::HandModel;

/// The cube off by `dy` along y and turned `yaw` about z from where the grasp was planned.
fn setup_with_error(dy: f64, yaw: f64) -> (HandModel, GraspSetup) {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let mut s = GraspSetup::four_finger_cube(&hand).unwrap();
    s.planned_object = Some(s.object.clone());
    s.object.pose *= Isometry3::new(Vector3::new(0.0, dy, 0.0), Vector3::z() * yaw);
    s.plan_from_model = true;
    (hand, s)
}

#[test]
fn the_model_plan_lies_on_the_nominal_object_and_ignores_the_real_one() {
    let (hand, exact) = setup_with_error(0.0, 0.0);
    let (_, off) = setup_with_error(0.006, 0.15);
    let a = exact.model_plan(&hand).unwrap().unwrap();
    let b = off.model_plan(&hand).unwrap().unwrap();
    assert_eq!(a, b, "the plan depends on the nominal object only");
    // Every pad of the pinch is planned, on the surface of the 5 cm cube centred at
    // z = 0.025 m in the world (palm 0.155 m above the table, turned by π about x).
    let palm = exact.placement.pose;
    let centre = Vector3::new(0.0, 0.0, 0.025);
    for (p, c) in a.c_des.iter().enumerate() {
        let c = c.unwrap_or_else(|| panic!("pad {p} not planned"));
        let w = palm * c;
        let d = (w.coords - centre).abs();
        let on_face = d.max();
        assert!(
            (on_face - 0.025).abs() < 1e-4 && d.iter().all(|v| *v <= 0.025 + 1e-4),
            "pad {p}: planned contact {w:?} is not on the cube's surface"
        );
        // The planned normal points into the cube (against its outward face normal).
        let axis = d.imax();
        let outward = (w.coords - centre)[axis].signum();
        let n = palm.rotation * a.n_des[p];
        assert!(n[axis] * outward < -0.9, "pad {p}: normal {n:?}");
    }
}

#[test]
fn with_a_pose_error_the_execution_differs_from_the_model_plan() {
    use tactile_grasp::refine::{ControllerConfig, ControllerKind};
    use tactile_grasp::runner::{TrialConfig, run_trial};
    let (hand, off) = setup_with_error(0.006, 0.15);
    let pitches = tactile_grasp::tactile::pad_pitches(&hand);
    let cfg = TrialConfig {
        duration: 0.3,
        ..Default::default()
    };
    let mut c = ControllerKind::OpenLoop.build(&hand, &pitches, &ControllerConfig::default());
    let o = run_trial(&hand, &off, &cfg, c.as_mut()).unwrap();
    // The cube sits 6 mm off along y and turned 0.15 rad (pose_error.toml's error): the
    // contacts end up farther from the plan than in the exact grasp (whose own plan error
    // is the fingers' rolling and compliance under the squeeze).
    let e = o.plan_error.unwrap();
    let (_, exact) = setup_with_error(0.0, 0.0);
    let o0 = run_trial(&hand, &exact, &cfg, c.as_mut()).unwrap();
    let e0 = o0.plan_error.unwrap();
    eprintln!(
        "plan error: {:.2} mm with the error, {:.2} mm without",
        e * 1e3,
        e0 * 1e3
    );
    assert!(e > e0 + 2e-3, "{e} vs {e0}");
}
