//! The closing phase of a trial, open loop: ramp the joint targets from the open pose to
//! the grasp (or close each finger until its pad touches), squeeze on the table, tare the
//! pads, remove the table, settle.

use super::outcome::SqueezeFigures;
use crate::estimate::Perception;
use crate::grasp::{GraspSetup, HoldTest};
use crate::model::HandModel;
use crate::sim::{GroundTruth, SimError, StepStatus, World};
use crate::tactile::TactileSystem;
use nalgebra::DVector;
use std::sync::atomic::{AtomicBool, Ordering};

/// How the closing phase ended.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Closed {
    /// The physics diverged (the phase stopped there).
    pub diverged: bool,
    /// Largest joint-limit violation seen, rad.
    pub max_limit_violation: f64,
    /// Stopped by the caller before its end.
    pub interrupted: bool,
    /// With a squeeze to a force: how close the pads came.
    pub squeeze: Option<SqueezeFigures>,
    /// Replay frames of the closing phase (times up to 0, the main phase's start).
    pub frames: Vec<super::Frame>,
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
    frames: Option<super::FrameRate>,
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
    let mut squeeze = setup.squeeze_force.as_ref().map(|sf| SqueezeFigures {
        targets: sf.targets.clone(),
        final_true: vec![0.0; sf.targets.len()],
        max_true: vec![0.0; sf.targets.len()],
        final_estimated: vec![0.0; sf.targets.len()],
    });
    let mut kept = Vec::new();
    // At control rate the closing phase, which has no control ticks, is kept at 100 Hz.
    let every = match frames {
        Some(super::FrameRate::Physics) => 1,
        _ => steps(0.01).max(1),
    };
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
        // Squeeze to a force: a proportional loop on each pad's estimated normal force,
        // every 10 steps of the squeeze phase.
        let squeezing = i >= n_close && i < tare_at;
        if let Some(sf) = &setup.squeeze_force
            && squeezing
            && (i - n_close) % 10 == 0
        {
            for &(p, target) in &sf.targets {
                let e = &perception.estimates()[p];
                let f = if e.in_contact { e.f_n } else { 0.0 };
                let depth = crate::grasp::SQUEEZE_GAIN * (target - f);
                targets_now = crate::grasp::squeeze_targets(hand, &targets_now, &[p], depth);
            }
            world.set_joint_targets(targets_now.as_slice())?;
        }
        if i == tare_at {
            perception.tare();
            world.remove_ground();
        }
        let status = world.step();
        if status == StepStatus::Diverged {
            diverged = true;
            break;
        }
        world.ground_truth_into(truth);
        tactile.step(world, truth);
        world.read_joint_positions(q);
        max_limit_violation = max_limit_violation.max(world.limit_violation(q));
        perception.update_kept(q, tactile.readings(), tactile.written());
        if frames.is_some() && (i + 1) % every == 0 {
            // Step i ends at (i + 1 - total) dt: the last closing step ends at 0.
            let k = i as i64 - total_closing as i64;
            kept.push(super::Frame::of(
                world,
                truth,
                (k + 1) as f64 * dt,
                k,
                false,
                hand.bodies.len(),
            ));
        }
        if let (Some(sf), Some(fig)) = (&setup.squeeze_force, squeeze.as_mut())
            && squeezing
        {
            for (k, &(p, _)) in sf.targets.iter().enumerate() {
                let t = &truth.pads[p];
                let f = if t.in_contact {
                    t.contact.normal_force
                } else {
                    0.0
                };
                fig.max_true[k] = fig.max_true[k].max(f);
                fig.final_true[k] = f;
                let e = &perception.estimates()[p];
                fig.final_estimated[k] = if e.in_contact { e.f_n } else { 0.0 };
            }
        }
    }
    Ok(Closed {
        diverged,
        max_limit_violation,
        interrupted,
        squeeze,
        frames: kept,
    })
}
