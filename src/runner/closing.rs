//! The closing phase of a trial, open loop: ramp the joint targets from the open pose to
//! the grasp (or close each finger until its pad touches), squeeze on the table, tare the
//! pads, remove the table, settle.

use crate::estimate::Perception;
use crate::grasp::{GraspSetup, HoldTest};
use crate::model::HandModel;
use crate::sim::{GroundTruth, SimError, StepStatus, World};
use crate::tactile::TactileSystem;
use nalgebra::DVector;
use std::sync::atomic::{AtomicBool, Ordering};

/// How the closing phase ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Closed {
    /// The physics diverged (the phase stopped there).
    pub diverged: bool,
    /// Largest joint-limit violation seen, rad.
    pub max_limit_violation: f64,
    /// Stopped by the caller before its end.
    pub interrupted: bool,
}

/// Runs the closing phase on `world` (object added, ground present), keeping the sensors,
/// the estimators, the ground truth and the joint readings `q` current.
#[allow(clippy::too_many_arguments)]
pub(super) fn close(
    hand: &HandModel,
    setup: &GraspSetup,
    timing: &HoldTest,
    world: &mut World,
    tactile: &mut TactileSystem,
    perception: &mut Perception,
    truth: &mut GroundTruth,
    q: &mut [f64],
    stop: &AtomicBool,
) -> Result<Closed, SimError> {
    let n = hand.num_joints();
    let mut diverged = false;
    let mut max_limit_violation: f64 = 0.0;

    let dt = world.dt();
    let steps = |t: f64| (t / dt).round() as u64;
    let open = setup
        .placement
        .q0
        .clone()
        .unwrap_or_else(|| hand.poses["open"].clone());
    let n_close = steps(timing.close_time).max(1);
    let total_closing = n_close + steps(timing.squeeze_time) + steps(timing.settle_time);
    let tare_at = n_close + steps(timing.squeeze_time);
    // Close-until-contact: per pad, the fraction of the ramp at which it touched.
    let kin = crate::model::Kinematics::new(hand);
    let strategy = setup.close_until_contact.as_ref();
    let pad_joints: Vec<Vec<usize>> = hand
        .pads
        .iter()
        .map(|p| kin.chain(p.body).to_vec())
        .collect();
    let mut touched_at: Vec<Option<f64>> = vec![None; hand.pads.len()];
    let mut targets_now = open.clone();
    let mut interrupted = false;
    for i in 0..total_closing {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        if i < n_close {
            let s = (i + 1) as f64 / n_close as f64;
            match strategy {
                None => targets_now = &open * (1.0 - s) + &setup.grasp * s,
                Some(c) => {
                    let mut frac = DVector::from_element(n, s);
                    for &p in &c.pads {
                        if touched_at[p].is_none() && perception.estimates()[p].in_contact {
                            touched_at[p] = Some(s);
                        }
                        if let Some(sp) = touched_at[p] {
                            for &j in &pad_joints[p] {
                                frac[j] = frac[j].min(sp);
                            }
                        }
                    }
                    targets_now = open.zip_zip_map(&c.toward, &frac, |o, t, f| o + f * (t - o));
                }
            }
            world.set_joint_targets(targets_now.as_slice())?;
        }
        if i == n_close
            && let Some(c) = strategy
        {
            // Squeeze the pads that touched from where they touched.
            let pads: Vec<usize> = c
                .pads
                .iter()
                .copied()
                .filter(|p| touched_at[*p].is_some())
                .collect();
            let squeezed = crate::grasp::squeeze_targets(hand, &targets_now, &pads, c.squeeze);
            world.set_joint_targets(squeezed.as_slice())?;
        }
        if i == tare_at {
            perception.tare();
            world.remove_ground();
        }
        let status = world.step();
        max_limit_violation = max_limit_violation.max(world.max_limit_violation());
        if status == StepStatus::Diverged {
            diverged = true;
            break;
        }
        world.ground_truth_into(truth);
        tactile.step(world, truth);
        world.read_joint_positions(q);
        perception.update(q, tactile.readings());
    }
    Ok(Closed {
        diverged,
        max_limit_violation,
        interrupted,
    })
}
