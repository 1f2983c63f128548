//! Issue 4, the closed loop: a payload step that the open-loop grasp cannot carry.
//!
//! The cube's mass triples at t = 0.2 s (100 g + 200 g, as in the design's MuJoCo lesson):
//! 2.9 N of weight against the ~3 N of friction the planned pinch gives (2 µ F_thumb ≈
//! 2 × 0.8 × 1.9 N), so the open-loop grasp slides out.

use tactile_grasp::grasp::GraspSetup;
use tactile_grasp::model::HandModel;
use tactile_grasp::outcome::GraspOutcome;
use tactile_grasp::refine::{ControlStatus, ControllerConfig, ControllerKind};
use tactile_grasp::runner::{Perturbation, TrialConfig, TrialOutcome, run_trial};
use tactile_grasp::sim::WorldConfig;

fn trial(name: &str) -> TrialOutcome {
    trial_with(
        name,
        2.0,
        &ControllerConfig::default(),
        WorldConfig::default(),
    )
}

/// The payload-step trial under controller `name` with settings `ctl`, `duration` s long,
/// in a world integrated with `world`.
fn trial_with(
    name: &str,
    duration: f64,
    ctl: &ControllerConfig,
    world: WorldConfig,
) -> TrialOutcome {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let setup = GraspSetup::four_finger_cube(&hand).unwrap();
    let pitches = tactile_grasp::tactile::pad_pitches(&hand);
    let cfg = TrialConfig {
        world,
        duration,
        perturbations: vec![Perturbation::Payload {
            time: 0.2,
            mass: 0.2,
        }],
        ..Default::default()
    };
    let kind: ControllerKind = name.parse().unwrap();
    let mut c = kind.build(&hand, &pitches, ctl);
    let o = run_trial(&hand, &setup, &cfg, c.as_mut()).unwrap();
    eprintln!(
        "{name}: held {} displacement {:.2} mm contact slip {:.2} mm margin recovered at {:?} statuses {:?}",
        o.held,
        o.max_slip * 1e3,
        o.contact_slip * 1e3,
        o.margin_recovered_at,
        o.statuses
    );
    o
}

#[test]
fn open_loop_loses_the_object_after_the_payload_step() {
    let o = trial("open-loop");
    assert!(
        matches!(o.outcome, GraspOutcome::Lost | GraspOutcome::Dropped) && o.max_slip > 0.01,
        "open loop should lose it: {:?}, {:.2} mm",
        o.outcome,
        o.max_slip * 1e3
    );
    assert!(o.statuses.keys().all(|s| *s == ControlStatus::Hold));
}

#[test]
fn qp_holds_with_under_5_mm_of_slip_and_restores_the_margin_within_half_a_second() {
    let o = trial("qp");
    assert!(o.held, "qp dropped it");
    // Slip proper (sliding at the pads) and the cube's whole displacement in the palm frame.
    assert!(
        o.contact_slip <= 5e-3,
        "contact slip {:.2} mm",
        o.contact_slip * 1e3
    );
    assert!(
        o.max_slip <= 5e-3,
        "displacement {:.2} mm",
        o.max_slip * 1e3
    );
    let t = o.margin_recovered_at[0].expect("the true margin came back above zero");
    assert!(
        t - 0.2 <= 0.5,
        "margin recovered {:.2} s after the payload",
        t - 0.2
    );
    assert!(o.statuses.get(&ControlStatus::Solved).copied().unwrap_or(0) > 0);
    // The open loop, same trial: no recovery.
    assert_eq!(trial("open-loop").margin_recovered_at[0], None);
}

/// The baselines with their former defaults (gradient step 0.005, grip push 0.5 mm per
/// tick) act but lose this payload under the strict outcome (two pads in contact, within
/// 10 mm); with the defaults tuned on the studies' training seeds (0.00025 and 0.25 mm)
/// both hold it. A baseline worth beating is a tuned one.
#[test]
fn the_baselines_lose_the_payload_with_their_former_defaults_and_hold_it_tuned() {
    let former = ControllerConfig {
        step_size: 0.005,
        grip_step: 0.0005,
        ..Default::default()
    };
    for name in ["gradient", "grip"] {
        let o = trial_with(name, 2.0, &former, WorldConfig::default());
        assert!(
            o.statuses.get(&ControlStatus::Step).copied().unwrap_or(0) > 0,
            "{name} acted"
        );
        assert_eq!(o.outcome, GraspOutcome::Lost, "{name}");
        let tuned = trial(name);
        assert!(tuned.held, "{name} tuned: {:?}", tuned.outcome);
        assert!(
            tuned.max_slip <= 10e-3,
            "{name}: {:.2} mm",
            tuned.max_slip * 1e3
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

/// Regression, the long-hold defect: the lesson's QP (then `qp`, now `qp-lesson`) kept squeezing a grasp its pushes
/// no longer improved (two pads stuck at h ≈ −0.19 against the required −0.2) until the
/// cube was ejected, 3.5 s after a +0.2 kg payload. The decision flow now stops refining
/// when 0.3 s of refinement has not lowered the worst slip indicator by 0.01, and restarts
/// only when it has risen by 0.05 or a contact is lost. The defect showed in the world
/// integrated as it was then (4 substeps of 1 PGS iteration, whose creep kept the slip
/// indicator near the trigger): there, the same trial with the stall detection off is the
/// reference and still loses the cube. Today's default world (1 substep of 4 PGS
/// iterations) does not creep; the payload hold must last there too.
#[test]
fn qp_lesson_holds_a_payload_for_six_seconds_instead_of_squeezing_it_out() {
    let creeping = WorldConfig {
        solver_iterations: 4,
        pgs_iterations: 1,
        ..Default::default()
    };
    let run = |stall_ticks: u32, world: WorldConfig| {
        let ctl = ControllerConfig {
            stall_ticks,
            ..Default::default()
        };
        trial_with("qp-lesson", 6.0, &ctl, world)
    };
    let stall = ControllerConfig::default().stall_ticks;
    for world in [creeping.clone(), WorldConfig::default()] {
        let with = run(stall, world);
        assert!(
            with.held,
            "dropped with stall detection: {:?}",
            with.outcome
        );
        assert!(
            with.max_slip <= 10e-3,
            "displacement {:.2} mm",
            with.max_slip * 1e3
        );
        // Refinement really stopped for long stretches: most ticks hold.
        let holds = with
            .statuses
            .get(&ControlStatus::Hold)
            .copied()
            .unwrap_or(0);
        assert!(holds > 300, "hold ticks {holds} of 600");
    }
    // The reference squeezes the cube out of the grasp or out of place (it was ejected
    // before the pads' sensing surfaces were told apart from the rest of the fingertip
    // links; since, it is lost or pushed beyond held_within).
    let without = run(0, creeping);
    assert!(
        !without.held || without.max_slip > 10e-3,
        "the reference (no stall detection) held, within {:.2} mm",
        without.max_slip * 1e3
    );
}

/// The force-level `qp` on the payload step, held for 6 s: the goals of the controller
/// issue as assertions. From 0.3 s after the payload the true minimum margin stays above
/// 0.01 N in at least 95% of the ticks, the normal forces oscillate above 3 Hz by less
/// than 5% of their mean, and the cube moves at most 2 mm; the decision flow converges and
/// then holds still (most ticks hold, no stall).
#[test]
fn force_qp_catches_a_payload_and_then_holds_still() {
    let o = trial_with(
        "qp",
        6.0,
        &ControllerConfig::default(),
        WorldConfig::default(),
    );
    assert!(o.held, "{:?}", o.outcome);
    assert!(
        o.max_slip <= 2e-3,
        "displacement {:.2} mm",
        o.max_slip * 1e3
    );
    let share = o.settling.margin_share.expect("settled ticks");
    assert!(
        share >= 0.95,
        "true margin above 0.01 N in {:.1}%",
        share * 100.0
    );
    let ripple = o.settling.force_ripple.expect("ripple");
    assert!(ripple < 0.05, "ripple {:.1}%", ripple * 100.0);
    let holds = o.statuses.get(&ControlStatus::Hold).copied().unwrap_or(0);
    assert!(holds > 500, "hold ticks {holds} of 600");
}

/// A 30 s plain hold (no perturbation) with the realistic magnetic skin's noise: `qp`
/// must not act on noise. The cube moves at most 2 mm and every planned pad's true normal
/// force stays within ±25% of its value at the start.
#[test]
fn force_qp_leaves_a_plain_hold_alone_for_thirty_seconds() {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let setup = GraspSetup::four_finger_cube(&hand).unwrap();
    let pitches = tactile_grasp::tactile::pad_pitches(&hand);
    let sensor = tactile_grasp::tactile::SensorPreset::Magnetic3axis
        .model(tactile_grasp::sim::WorldConfig::default().dt)
        .unwrap();
    let cfg = TrialConfig {
        duration: 30.0,
        sensor,
        ..Default::default()
    };
    let mut c = ControllerKind::Qp.build(&hand, &pitches, &ControllerConfig::default());
    let o = run_trial(&hand, &setup, &cfg, c.as_mut()).unwrap();
    assert!(o.held, "{:?}", o.outcome);
    assert!(
        o.max_slip <= 2e-3,
        "displacement {:.2} mm",
        o.max_slip * 1e3
    );
    let first = o.tick_errors[..o.pads].to_vec();
    let last = o.tick_errors[o.tick_errors.len() - o.pads..].to_vec();
    for (p, (a, b)) in first.iter().zip(&last).enumerate() {
        if a.true_f_n > 0.0 {
            let change = b.true_f_n / a.true_f_n - 1.0;
            assert!(change.abs() <= 0.25, "pad {p}: {:+.1}%", change * 100.0);
        }
    }
}
