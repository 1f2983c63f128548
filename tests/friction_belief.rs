//! Issue 12, part 5: the controller does not know the true friction.
//!
//! By type: a controller gets a `ControlInput` (time, joint angles, targets, the pads'
//! estimates, the plan) and nothing else; the compile-fail example on
//! `refine::ControlInput` shows ground truth is out of its reach. By behaviour, here: the
//! friction belief μ̂ starts at the prior, whatever the truth, and learns the truth only
//! from what the 3-axis pads report (the slipping annulus at the edge of each contact,
//! and force ratios as a lower bound), from above and from below.

use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::HandModel;
use tactile_grasp::refine::{ControllerConfig, ControllerKind};
use tactile_grasp::runner::{Perturbation, TrialConfig, TrialOutcome, run_trial};

/// The open-loop pinch of the cube under a vertical pull ramped in 0.05 N steps every
/// 0.1 s (the staircase), with prior `prior` and the object's true friction `mu`.
fn staircase(prior: f64, mu: f64) -> TrialOutcome {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let mut setup = GraspSetup::four_finger_cube(&hand).unwrap();
    setup.object.friction = mu;
    let pitches = tactile_grasp::tactile::pad_pitches(&hand);
    let mut cfg = TrialConfig {
        duration: 5.0,
        perturbations: (0..48)
            .map(|k| Perturbation::Force {
                start: 0.2 + 0.1 * k as f64,
                end: 5.0,
                force: Some([0.0, 0.0, -0.05]),
                magnitude: None,
                azimuth: None,
                elevation: None,
            })
            .collect(),
        ..Default::default()
    };
    cfg.estimator.mu = prior;
    let mut c = ControllerKind::OpenLoop.build(&hand, &pitches, &ControllerConfig::default());
    run_trial(&hand, &setup, &cfg, c.as_mut()).unwrap()
}

#[test]
fn the_belief_converges_to_the_true_friction_from_above_and_below() {
    for (prior, mu) in [(0.5, 0.8), (0.6, 1.0), (0.8, 0.6), (0.8, 0.8), (1.2, 0.5)] {
        let o = staircase(prior, mu);
        eprintln!("prior {prior}, truth {mu}: belief {:.4}", o.mu_belief);
        assert!(
            (o.mu_belief - mu).abs() <= 0.02 * mu,
            "prior {prior}, truth {mu}: the belief ended at {}",
            o.mu_belief
        );
        // With the belief right, the slip flag catches the slide (at μ = 1 the pull never
        // exceeds the pinch's capacity: nothing slides).
        if o.slip_score.episodes > 0 {
            assert!(o.slip_score.detected >= 1, "{:?}", o.slip_score);
        }
    }
}
