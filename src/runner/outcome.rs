//! What a trial yields: one record per control tick, and the scored outcome.

use super::RECOVERY_HOLD;
use super::RECOVERY_MARGIN;
use crate::estimate::ContactEstimate;
use crate::metrics::{EstimationError, Settling, SlipConfusion, SlipScore};
use crate::outcome::GraspOutcome;
use crate::refine::ControlStatus;
use std::collections::BTreeMap;

/// One control tick's record.
#[derive(Clone, Debug)]
pub struct TickRecord {
    /// Time in the main phase, s.
    pub time: f64,
    /// Object displacement in the palm frame since t = 0, m.
    pub slip: f64,
    /// The grasped object's pose in the world (ground truth; `timeseries.csv`'s `obj_*`
    /// columns, m and a unit quaternion).
    pub object_pose: nalgebra::Isometry3<f64>,
    /// Minimum true friction margin over the planned pads in contact, N (NaN-free: 0
    /// when no pad touches).
    pub min_true_margin: f64,
    /// Cost J.
    pub cost: f64,
    /// |Δq| applied, rad.
    pub dq_norm: f64,
    /// What the controller did.
    pub status: ControlStatus,
    /// Wall time of the controller call, µs (not deterministic: never compared).
    pub control_us: f64,
    /// With [`super::Recording::quality`]: the Ferrari–Canny ε (N per N, 8-edge cones) of
    /// the tick's estimated contacts (centres of pressure and pad normals of the pads in
    /// contact, torques about their centroid, μ the friction belief); `None` without a
    /// contact or when not recorded.
    pub quality_estimated: Option<f64>,
    /// The same of the true pad contacts (torques about the object's centre of mass, their
    /// own μ).
    pub quality_true: Option<f64>,
}

/// What the `hold` command reports of a trial: the object's drop along gravity during the
/// main phase and the hand's forces on it at the end.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HoldFigures {
    /// Largest drop of the object's centre below its height at t = 0, along gravity, m.
    pub max_drop: f64,
    /// The drop at the end, m.
    pub final_drop: f64,
    /// Largest joint-limit violation over the closing and main phases, rad.
    pub max_limit_violation: f64,
    /// Sum of the hand's normal forces on the object at the end, N.
    pub hand_normal_force: f64,
    /// Magnitude of the hand's total force on the object at the end, N.
    pub hand_force: f64,
}

/// A squeeze to a force in the closing phase (`[grasp] squeeze_force`): its target and what
/// each squeezing pad's true normal force did during the squeeze phase.
#[derive(Clone, Debug, PartialEq)]
pub struct SqueezeFigures {
    /// The squeezing pads (by index) and their target normal forces, N.
    pub targets: Vec<(usize, f64)>,
    /// Each pad's true normal force at the end of the squeeze phase, N.
    pub final_true: Vec<f64>,
    /// Each pad's largest true normal force during the squeeze phase, N.
    pub max_true: Vec<f64>,
    /// Each pad's estimated normal force at the end of the squeeze phase, N.
    pub final_estimated: Vec<f64>,
}

/// The Ferrari–Canny ε of a trial's grasp ([`crate::quality`], 8-edge cones, N per N of
/// total normal force), from three sources. `None`: no contact to score, or not computed
/// (without [`super::Recording::grasp_quality`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct QualityFigures {
    /// The plan's contacts and pad normals; torques about their centroid (the plan knows
    /// no object centre); μ the estimator's prior.
    pub planned: Option<f64>,
    /// The last control tick's estimates of the pads in contact (centres of pressure, pad
    /// normals); torques about their centroid; μ the friction belief at the end.
    pub estimated: Option<f64>,
    /// The true pad contacts at the end (force-weighted points and normals); torques about
    /// the object's centre of mass; μ the contacts' own (the first pad's).
    pub truth: Option<f64>,
}

/// How a trial ended.
#[derive(Clone, Debug)]
pub struct TrialOutcome {
    /// The object's drop and the hand's forces (what `hold` reports).
    pub hold: HoldFigures,
    /// The run was stopped before the end of its main phase (the outcome covers what ran).
    pub interrupted: bool,
    /// With `[grasp] squeeze_force`: how the squeeze to a force went.
    pub squeeze: Option<SqueezeFigures>,
    /// The controller's name.
    pub controller: String,
    /// What happened to the object (see [`crate::outcome`]).
    pub outcome: GraspOutcome,
    /// `outcome == Held`: enough pads in true contact at the end and the object within
    /// `held_within` of where the plan had it.
    pub held: bool,
    /// `outcome == Dropped`: nothing of the hand touches the object at the end.
    pub dropped: bool,
    /// `outcome == Diverged`.
    pub diverged: bool,
    /// Pads in true contact with the object at the end.
    pub pads_in_contact: usize,
    /// Hand contacts on the object that no pad senses, at the end (solver points).
    pub unsensed_contacts: usize,
    /// Largest total normal force of unsensed hand contacts on the object during the main
    /// phase, N.
    pub max_unsensed_force: f64,
    /// Largest object displacement in the palm frame during the main phase, m: sliding at
    /// the pads plus the fingers' own compliance.
    pub max_slip: f64,
    /// Largest sliding distance of one pad during the main phase, m: its true relative
    /// tangential speed integrated over its sliding intervals only (slip proper).
    pub contact_slip: f64,
    /// Largest displacement of the fingertips in the palm frame during the main phase, m:
    /// the mean over the planned pads of each pad origin's distance from where it was at
    /// t = 0 (the fingers' compliance and the controller's moves, not sliding).
    pub finger_displacement: f64,
    /// Final displacement, m.
    pub final_slip: f64,
    /// Per perturbation: the earliest time at or after it from which the minimum true
    /// friction margin stays above [`RECOVERY_MARGIN`] for [`RECOVERY_HOLD`] s (or to the end
    /// of the trial); `None`: never.
    pub margin_recovered_at: Vec<Option<f64>>,
    /// How still the grasp is once the perturbations are over (true margins, force
    /// oscillation): see [`Settling`].
    pub settling: Settling,
    /// Controller statuses, counted.
    pub statuses: BTreeMap<ControlStatus, u64>,
    /// Slip-flag confusion over all ticks and pads.
    pub slip_confusion: SlipConfusion,
    /// The slip flag scored against true slip: precision, recall, detection delay.
    pub slip_score: SlipScore,
    /// The friction belief μ̂ at the end (the prior, raised online by the evidence).
    pub mu_belief: f64,
    /// At the end, the mean distance between each planned pad's true contact point and its
    /// planned contact, m (`None`: no planned pad in contact). With the plan from the model
    /// it measures how far the executed grasp is from the planned one.
    pub plan_error: Option<f64>,
    /// The Ferrari–Canny ε of the grasp as planned, as estimated and as it truly is at the
    /// end (see [`QualityFigures`]).
    pub quality: QualityFigures,
    /// Records, one per control tick.
    pub ticks: Vec<TickRecord>,
    /// The averaged estimates of every pad at every tick, ticks × pads (see
    /// [`TrialOutcome::estimates`]).
    pub tick_estimates: Vec<ContactEstimate>,
    /// The estimation errors of every pad at every tick, ticks × pads.
    pub tick_errors: Vec<EstimationError>,
    /// Pads per tick in `tick_estimates` and `tick_errors`.
    pub pads: usize,
    /// Physics steps of the main phase.
    pub steps: u64,
    /// Wall time of the main phase, s.
    pub wall_time: f64,
    /// Wall time spent in physics stepping, s.
    pub physics_time: f64,
    /// Wall time spent in the controller, s.
    pub control_time: f64,
    /// Wall time spent after physics in each step: ground truth, synthesis, sensors,
    /// estimation, s.
    pub sense_time: f64,
    /// With [`super::Recording::taxels`]: the pressure readings (Pa) of every pad at every
    /// control tick, ticks × pads × taxels, row-major (pads with fewer taxels padded with
    /// NaN).
    pub taxels: Vec<f32>,
    /// With [`super::Recording::taxels`] and a 3-axis pad: the tangential tractions (Pa,
    /// pad frame x, y, z) of every taxel, ticks × pads × taxels × 3 (NaN for pressure-only
    /// pads and padding); empty without a 3-axis pad.
    pub taxel_shear: Vec<f32>,
    /// (pads, taxels per pad) of `taxels`.
    pub taxel_shape: (usize, usize),
    /// Rows and columns of each pad's grid.
    pub taxel_grids: Vec<(usize, usize)>,
    /// With [`super::Recording::frames`]: the replay frames and the plan.
    pub replay: Option<super::Replay>,
}

impl TrialOutcome {
    /// The averaged estimates of every pad at tick `k`.
    pub fn estimates(&self, k: usize) -> &[ContactEstimate] {
        &self.tick_estimates[k * self.pads..(k + 1) * self.pads]
    }

    /// The estimation errors of every pad at tick `k`.
    pub fn errors(&self, k: usize) -> &[EstimationError] {
        &self.tick_errors[k * self.pads..(k + 1) * self.pads]
    }
}

/// The earliest tick time ≥ `tp` from which the minimum true margin stays > 0 for
/// [`RECOVERY_HOLD`] s or to the last tick.
pub(super) fn recovery_time(ticks: &[TickRecord], tp: f64) -> Option<f64> {
    let after: Vec<&TickRecord> = ticks.iter().filter(|t| t.time >= tp).collect();
    for (i, t) in after.iter().enumerate() {
        if t.min_true_margin <= RECOVERY_MARGIN {
            continue;
        }
        let ok = after[i..]
            .iter()
            .take_while(|u| u.time <= t.time + RECOVERY_HOLD)
            .all(|u| u.min_true_margin > RECOVERY_MARGIN);
        if ok {
            return Some(t.time);
        }
    }
    None
}
