//! Refinement controllers behind one interface: `qp`, force-level refinement on the
//! lesson's complete model (grasp map, balance, friction cones; Clarabel), the lesson's QP
//! as first built (`qp-lesson`), its projected gradient step, and two baselines.
//!
//! A controller sees a [`ControlInput`]: time, the control period, measured joint angles,
//! current joint targets, contact estimates and the plan. Nothing else: no world, no ground truth. It
//! returns a change of the joint targets and what it did.

mod choice;
mod controllers;
mod cost;
mod force;
mod force_qp;
mod grasp_map;
mod kind;
mod qp;

pub use choice::{BadControllerName, BuildController, ControllerChoice};
pub use controllers::{
    CONTROL_RATE_HZ, ControllerConfig, Decision, GradientController, GripController, OpenLoop,
    QpController, dq_bounds, projected_gradient_step,
};
pub use cost::{CostConfig, GraspPlan, LocalModel};
pub use force::{ForceConfig, ForceDecision, ForceQpController};
pub use force_qp::{ForceQp, ForceQpData, ForceQpSolution, PadRows, tangent_basis};
pub use grasp_map::{GraspModel, GraspModelConfig};
pub use kind::{ControllerKind, UnknownController};
pub use qp::{LocalQp, QpData, QpSolution, QpStatus};

use crate::estimate::ContactEstimate;

/// What a controller is given at a control tick: what a real robot has, nothing more.
/// The only friction it carries is the belief μ̂ inside the estimates' γ and h; the
/// object's true friction, the world and its ground truth are out of reach:
///
/// ```compile_fail
/// fn peek(input: &tactile_grasp::refine::ControlInput) -> f64 {
///     input.truth.pads[0].contact.friction // no such field: a controller cannot see truth
/// }
/// ```
#[derive(Clone, Copy, Debug)]
pub struct ControlInput<'a> {
    /// Time since the start of the trial's main phase, s.
    pub time: f64,
    /// Measured joint angles.
    pub q: &'a [f64],
    /// Current joint targets.
    pub targets: &'a [f64],
    /// The control period, s (the physics step times the rate divisor).
    pub period: f64,
    /// Contact estimates per pad (palm frame), averaged over the control period.
    pub contacts: &'a [ContactEstimate],
    /// The planned grasp.
    pub plan: &'a GraspPlan,
    /// Each pad's taxel reading of the last physics step, as the sensor gave it (empty
    /// where a caller has none).
    pub readings: &'a [crate::tactile::Reading],
}

/// What a controller did at a tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ControlStatus {
    /// Held the targets (nothing called for refinement, or converged).
    Hold,
    /// Applied a step (gradient, grip).
    Step,
    /// QP solved.
    Solved,
    /// QP almost solved (accepted).
    AlmostSolved,
    /// The solve failed or the inputs were not finite: held the targets (the safe action).
    Fallback(QpStatus),
}

impl ControlStatus {
    /// Short name for tables and CSV.
    pub fn name(&self) -> &'static str {
        match self {
            ControlStatus::Hold => "hold",
            ControlStatus::Step => "step",
            ControlStatus::Solved => "solved",
            ControlStatus::AlmostSolved => "almost_solved",
            ControlStatus::Fallback(QpStatus::Infeasible) => "fallback_infeasible",
            ControlStatus::Fallback(QpStatus::NumericalError) => "fallback_numerical",
            ControlStatus::Fallback(QpStatus::MaxIterations) => "fallback_max_iterations",
            ControlStatus::Fallback(QpStatus::NonFiniteInput) => "fallback_non_finite",
            ControlStatus::Fallback(QpStatus::SetupFailed) => "fallback_setup",
            ControlStatus::Fallback(_) => "fallback",
        }
    }
}

/// A controller's answer (the change of the joint targets is written into the caller's
/// buffer: see [`Controller::control`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOutput {
    /// What happened.
    pub status: ControlStatus,
    /// Cost J at this tick (before the step).
    pub cost: f64,
}

/// The interface of every controller.
pub trait Controller: Send {
    /// Its name: the [`ControllerKind`]'s (`open-loop`, `grip`, `gradient`, `qp`,
    /// `qp-lesson`), or another for a controller from outside the crate (the Python
    /// module's is `python`).
    fn name(&self) -> &'static str;
    /// Control rate as a divisor of the physics rate.
    fn rate_divisor(&self) -> usize;
    /// One control tick: writes the change of the joint targets into `delta` (one entry
    /// per joint, every entry written: finite, zero on hold or fallback). Allocates nothing
    /// after the first ticks (the QP solver's own bookkeeping aside).
    fn control(&mut self, input: &ControlInput, delta: &mut [f64]) -> ControlOutput;
    /// Forgets all state (a new trial).
    fn reset(&mut self);
    /// Why the controller stopped working, if it did (default: never). A controller from
    /// outside the crate whose code failed (a Python exception) holds from then on and says
    /// so here; the run then reports an error instead of an outcome.
    fn failure(&self) -> Option<String> {
        None
    }
}
