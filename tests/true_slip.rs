//! Issue 12, part 3: true slip per pad, against an imposed sliding speed.
//!
//! The pad rig (one fixed 12 mm fingertip cap facing up) is driven sideways under a cube
//! that is held in place along x and y (free to ride up and down on the pad): the pad
//! slides under the cube at exactly the palm's speed. The tracked sliding distance must be
//! that speed times the time, within 5%, and a cube resting on a still pad slides 0.

use nalgebra::{Isometry3, Vector3};
use tactile_grasp::model::HandModel;
use tactile_grasp::outcome::{OutcomeConfig, SlipTracker};
use tactile_grasp::sim::{HandPlacement, ObjectShape, ObjectSpec, StepStatus, World, WorldConfig};

/// Runs the rig with the palm moving along x at `speed` m/s for `time` s (after 0.3 s of
/// settling) and returns the tracked sliding distance of the pad, m.
fn imposed_slide(speed: f64, time: f64) -> (f64, f64) {
    let hand = HandModel::load("tests/fixtures/pad_rig/hand.toml").unwrap();
    let x0 = -0.5 * speed * time;
    let start = Isometry3::translation(x0, 0.0, 0.0);
    let placement = HandPlacement {
        pose: start,
        driven: true,
        ..Default::default()
    };
    let mut world = World::new(&WorldConfig::default(), &hand, &placement).unwrap();
    let o = world
        .add_object(&ObjectSpec {
            shape: ObjectShape::Box {
                half_extents: Vector3::repeat(0.01),
            },
            mass: 0.1,
            friction: 0.8,
            restitution: 0.0,
            pose: Isometry3::translation(0.0, 0.0, 0.032 + 0.01),
        })
        .unwrap();
    world.set_object_locks(o, [true, true, false], true);
    let cfg = OutcomeConfig::default();
    let mut tracker = SlipTracker::default();
    let dt = world.dt();
    let settle = (0.3 / dt) as usize;
    let moving = (time / dt).round() as usize;
    for i in 0..settle + moving + 100 {
        let t = i.saturating_sub(settle).min(moving) as f64 * dt;
        world
            .set_palm_target(Isometry3::translation(x0 + speed * t, 0.0, 0.0))
            .unwrap();
        assert_eq!(world.step(), StepStatus::Ok);
        let gt = world.ground_truth();
        let pc = &gt.pads[0];
        let touching = pc.in_contact && pc.contact.normal_force > 0.0;
        if i >= settle {
            tracker.step(&cfg, touching, &pc.contact.slip_velocity, dt);
        }
    }
    (tracker.distance, tracker.sliding_time)
}

#[test]
fn the_sliding_distance_matches_an_imposed_sliding_speed_within_5_percent() {
    for (speed, time) in [(0.005, 1.0), (0.02, 0.25)] {
        let (d, ts) = imposed_slide(speed, time);
        let expected = speed * time;
        eprintln!(
            "{} mm/s for {time} s: {:.4} mm in {ts:.3} s (expected {:.4} mm)",
            speed * 1e3,
            d * 1e3,
            expected * 1e3
        );
        assert!(
            (d - expected).abs() <= 0.05 * expected,
            "{} mm/s: slid {:.4} mm, expected {:.4} mm",
            speed * 1e3,
            d * 1e3,
            expected * 1e3
        );
    }
}

#[test]
fn a_cube_resting_on_a_still_pad_does_not_slide() {
    let (d, ts) = imposed_slide(0.0, 1.0);
    assert_eq!(d, 0.0, "slid {:.4} mm in {ts} s", d * 1e3);
}

/// Regression, solver compliance counted as slip: under a fast wrist shake Rapier lets a
/// sticking contact creep at a few mm/s (its impulses converge to a tolerance that grows
/// with the speeds involved), and the speed-only truth counted that as sliding at pads far
/// inside their friction cones. Sliding now needs the contact on its cone. The reference,
/// with the cone test switched off (tolerance 1), still shows the phantom sliding.
#[test]
fn solver_compliance_under_a_wrist_shake_is_not_counted_as_slip() {
    use tactile_grasp::grasp::GraspSetup;
    use tactile_grasp::refine::{ControllerConfig, ControllerKind};
    use tactile_grasp::runner::{Perturbation, TrialConfig, run_trial};
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let mut setup = GraspSetup::four_finger_cube(&hand).unwrap();
    setup.placement.driven = true;
    setup.object.friction = 1.0;
    let pitches = tactile_grasp::tactile::pad_pitches(&hand);
    let run = |cone_tolerance: f64| {
        let mut cfg = TrialConfig {
            duration: 1.2,
            perturbations: vec![Perturbation::Shake {
                start: 0.1,
                end: 1.1,
                axis: [0.0, 0.0, 1.0],
                amplitude: 0.008,
                frequency: 4.0,
            }],
            ..Default::default()
        };
        cfg.outcome.cone_tolerance = cone_tolerance;
        let mut c = ControllerKind::OpenLoop.build(&hand, &pitches, &ControllerConfig::default());
        run_trial(&hand, &setup, &cfg, c.as_mut()).unwrap()
    };
    let o = run(OutcomeConfig::default().cone_tolerance);
    let least = o
        .ticks
        .iter()
        .map(|t| t.min_true_margin)
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "shake: held {}, least true margin {least:.3} N, sliding {:.3} mm, displacement {:.3} mm",
        o.held,
        o.contact_slip * 1e3,
        o.max_slip * 1e3
    );
    let reference = run(1.0);
    eprintln!(
        "speed-only truth: sliding {:.3} mm",
        reference.contact_slip * 1e3
    );
    assert!(o.held);
    // No contact came near its cone at a control tick (an independent check on the
    // forces): the grasp held by static friction...
    assert!(least > 0.1, "least true margin {least} N");
    // ...and the sliding left is the steps where a contact touched its cone, a small part
    // of what the speed-only truth counted.
    assert!(
        o.contact_slip < 0.25 * reference.contact_slip,
        "sliding {:.3} mm against {:.3} mm",
        o.contact_slip * 1e3,
        reference.contact_slip * 1e3
    );
}
