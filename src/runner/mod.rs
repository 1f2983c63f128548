//! The closed loop of one trial: close the hand on the object, settle, record the plan,
//! then run the perturbation timeline with a controller in the loop, and score it.
//!
//! Per physics step: physics → ground truth → taxel synthesis → sensors → estimates
//! (averaged over the control period). Per control tick: decide → solve → move the joint
//! targets. Ground truth feeds the synthesis and the metrics, never the controller.

mod accum;
mod closing;
mod frame;
mod lockstep;
mod outcome;
mod trial;

pub use crate::timeline::Perturbation;
pub use frame::{Frame, FrameContact, FramePad, FrameRate, Replay};
pub(crate) use lockstep::panic_message;
pub use lockstep::{MemberFailure, run_shared};
pub use outcome::{HoldFigures, QualityFigures, SqueezeFigures, TickRecord, TrialOutcome};
pub use trial::{ClosedGrasp, TickObserver, TickTruth, Trial};

use crate::estimate::{EstimatorConfig, SlipDetectorConfig};
use crate::grasp::{GraspSetup, HoldTest};
use crate::model::HandModel;
use crate::outcome::OutcomeConfig;
use crate::refine::Controller;
use crate::sim::{SimError, WorldConfig};
use crate::tactile::SensorModel;
use std::sync::atomic::{AtomicBool, Ordering};

/// How long the minimum true margin must stay positive to count as recovered, s.
pub const RECOVERY_HOLD: f64 = 0.2;

/// The margin that counts as positive, N: a sliding contact sits exactly on the cone, where
/// Rapier's friction clamp leaves a margin of rounding error.
pub const RECOVERY_MARGIN: f64 = 0.01;

/// What a trial keeps of every control tick besides its scores. A scenario run keeps the
/// taxels ([`Recording::SCENARIO`]; `scenario --quality` adds the per-tick ε); a Monte
/// Carlo trial keeps nothing (it reports scores only: not even the end-of-trial ε).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Recording {
    /// The pressure readings, in [`TrialOutcome::taxels`] (`taxels.npy`).
    pub taxels: bool,
    /// The Ferrari–Canny ε of the estimated and of the true contacts, in
    /// [`TickRecord::quality_estimated`] and [`TickRecord::quality_true`]
    /// (`timeseries.csv`). Costs 1–3 ms a tick, 20–45 times the tick's own work.
    pub quality: bool,
    /// The three end-of-trial ε (planned, estimated, true: [`TrialOutcome::quality`],
    /// summary.json's `grasp_quality`). Each is a 6-D convex hull, 2–4 ms a trial: a Monte
    /// Carlo trial, whose records do not report them, skips them.
    pub grasp_quality: bool,
    /// Replay frames ([`TrialOutcome::replay`]): every body's pose and the true contacts,
    /// after every physics step or at every control tick (`None`: none, the default).
    pub frames: Option<FrameRate>,
}

impl Recording {
    /// What a scenario run keeps by default: the taxels.
    pub const SCENARIO: Recording = Recording {
        taxels: true,
        quality: false,
        grasp_quality: true,
        frames: None,
    };
    /// The taxels and the per-tick ε (`scenario --quality`); no replay frames.
    pub const ALL: Recording = Recording {
        taxels: true,
        quality: true,
        grasp_quality: true,
        frames: None,
    };
}

/// Everything about a trial except the controller.
#[derive(Clone, Debug)]
pub struct TrialConfig {
    /// Integration settings (the ground is added for the closing phase).
    pub world: WorldConfig,
    /// The sensor model of every pad.
    pub sensor: SensorModel,
    /// Estimator settings (`mu` is the prior of the friction belief).
    pub estimator: EstimatorConfig,
    /// The slip flag's settings.
    pub slip_detector: SlipDetectorConfig,
    /// Seed of the trial's random streams.
    pub seed: u64,
    /// Closing-phase timing (close, squeeze on the table, settle after the table goes).
    pub closing: HoldTest,
    /// Length of the main phase, s, > 0 (default 2).
    pub duration: f64,
    /// The timeline of the main phase (default none; see [`crate::timeline`]).
    pub perturbations: Vec<Perturbation>,
    /// How the outcome is judged (held, lost, dropped; true slip).
    pub outcome: OutcomeConfig,
    /// What to keep of every control tick besides the scores (default nothing).
    pub record: Recording,
    /// More objects in the world besides the grasped one (obstacles, a second object
    /// touching a pad); they are not scored (default none).
    pub extra_objects: Vec<crate::sim::ObjectSpec>,
}

impl Default for TrialConfig {
    fn default() -> Self {
        TrialConfig {
            world: WorldConfig::default(),
            sensor: SensorModel::default(),
            estimator: EstimatorConfig::default(),
            slip_detector: SlipDetectorConfig::default(),
            seed: 0,
            closing: HoldTest::default(),
            duration: 2.0,
            perturbations: Vec::new(),
            outcome: OutcomeConfig::default(),
            record: Recording::default(),
            extra_objects: Vec::new(),
        }
    }
}

/// Runs one trial: [`Trial::start`], [`Trial::step`] to the end, [`Trial::finish`].
pub fn run_trial(
    hand: &HandModel,
    setup: &GraspSetup,
    cfg: &TrialConfig,
    controller: &mut dyn Controller,
) -> Result<TrialOutcome, SimError> {
    run_trial_until(hand, setup, cfg, controller, &AtomicBool::new(false))
}

/// [`run_trial`], stopping early when `stop` is raised (checked before every physics
/// step): the outcome then covers the main phase up to that step and is marked
/// [`TrialOutcome::interrupted`].
pub fn run_trial_until(
    hand: &HandModel,
    setup: &GraspSetup,
    cfg: &TrialConfig,
    controller: &mut dyn Controller,
    stop: &AtomicBool,
) -> Result<TrialOutcome, SimError> {
    let mut trial = Trial::start_until(hand, setup, cfg, controller, stop)?;
    let mut interrupted = false;
    loop {
        if stop.load(Ordering::Relaxed) {
            interrupted = !trial.is_over();
            break;
        }
        if !trial.step()? {
            break;
        }
    }
    let mut outcome = trial.finish();
    outcome.interrupted |= interrupted;
    Ok(outcome)
}
