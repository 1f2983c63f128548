//! Issue 4, the closed loop: a payload step that the open-loop grasp cannot carry.
//!
//! The cube (100 g) gets +250 g at t = 0.2 s: 3.4 N of weight against the ~3 N of friction
//! the planned pinch gives (2 µ F_thumb ≈ 2 × 0.8 × 1.9 N).

use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::HandModel;
use tactile_grasp::refine::{ControlStatus, ControllerConfig, by_name};
use tactile_grasp::runner::{Perturbation, TrialConfig, TrialOutcome, run_trial};
use tactile_grasp::tactile::TaxelLayout;

fn trial(name: &str) -> TrialOutcome {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let setup = GraspSetup::four_finger_cube(&hand).unwrap();
    let pitches: Vec<f64> = hand
        .pads
        .iter()
        .map(|p| TaxelLayout::new(&p.shape, &p.taxels).pitch)
        .collect();
    let cfg = TrialConfig {
        duration: 2.0,
        perturbations: vec![Perturbation::Payload {
            time: 0.2,
            mass: 0.25,
        }],
        ..Default::default()
    };
    let mut c = by_name(name, &hand, &pitches, &ControllerConfig::default()).unwrap();
    let o = run_trial(&hand, &setup, &cfg, c.as_mut()).unwrap();
    eprintln!(
        "{name}: held {} max slip {:.2} mm statuses {:?}",
        o.held,
        o.max_slip * 1e3,
        o.statuses
    );
    o
}

#[test]
fn open_loop_loses_the_object_after_the_payload_step() {
    let o = trial("open-loop");
    assert!(
        o.dropped || o.max_slip > 0.02,
        "open loop should lose it: {:.2} mm",
        o.max_slip * 1e3
    );
    assert!(o.statuses.keys().all(|s| *s == ControlStatus::Hold));
}

#[test]
fn the_lessons_gradient_step_and_the_grip_baseline_keep_the_object() {
    for name in ["gradient", "grip"] {
        let o = trial(name);
        assert!(o.held, "{name} dropped it");
        assert!(
            o.statuses.get(&ControlStatus::Step).copied().unwrap_or(0) > 0,
            "{name} acted"
        );
    }
}

#[test]
fn a_trial_is_deterministic() {
    let (a, b) = (trial("gradient"), trial("gradient"));
    assert_eq!(a.max_slip.to_bits(), b.max_slip.to_bits());
    assert_eq!(a.ticks.len(), b.ticks.len());
    for (x, y) in a.ticks.iter().zip(&b.ticks) {
        assert_eq!(x.dq_norm.to_bits(), y.dq_norm.to_bits());
        assert_eq!(x.min_true_margin.to_bits(), y.min_true_margin.to_bits());
    }
}
