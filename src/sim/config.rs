//! The world's settings: integration and contact settings, the ground, the hand's placement.

use super::SimError;
use nalgebra::{DVector, Isometry3};

/// Integration and contact settings of the world.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldConfig {
    /// Physics time step, s (default 0.001; see the README's time-step study).
    pub dt: f64,
    /// Gravity in the world frame, m/s² (default `[0, 0, -9.81]`).
    pub gravity: [f64; 3],
    /// Solver iterations (substeps) per step (Rapier's `num_solver_iterations`, default 1).
    pub solver_iterations: usize,
    /// Projected Gauss-Seidel iterations inside each substep (Rapier's
    /// `num_internal_pgs_iterations`, default 4). More inner iterations converge the
    /// contact and joint impulses further, which stops a held object creeping under a
    /// constant load.
    pub pgs_iterations: usize,
    /// Solve friction in the position-correction (bias) pass too (Rapier's
    /// `friction_in_bias_pass`, default false).
    pub friction_in_bias_pass: bool,
    /// Coulomb friction (one friction constraint per contact point) instead of Rapier's
    /// simplified model (default true; the simplified model leaves per-point tangent
    /// impulses at zero, so tangential ground truth would be lost).
    pub coulomb_friction: bool,
    /// Rapier's contact recycling (default false: recycled contacts freeze contact
    /// geometry over centimetres, which tactile synthesis cannot afford).
    pub contact_recycling: bool,
    /// Rapier's length unit, m (default 1.0; smaller values tighten internal tolerances).
    pub length_unit: f64,
    /// Distance within which Rapier keeps speculative contacts between shapes that do not
    /// touch yet, m (Rapier's `normalized_prediction_distance` × `length_unit`; default
    /// 0.002). It must exceed how far two surfaces close in one step (2 mm: 2 m/s at
    /// dt = 1 ms, beyond any finger or perturbation speed of the shipped scenarios).
    /// Rapier's own default, 0.02, kept 25 speculative contacts at 1–7 mm on the
    /// four-finger cube grasp against 5 carrying load, each one three constraint rows for
    /// the solver; at 2 mm every shipped scenario keeps its result and the physics is
    /// 1.28× faster (one study count moved: the README's Round 3).
    pub prediction_distance: f64,
    /// Friction coefficient of the hand's surfaces (default 1.0). The effective friction
    /// of a hand–object contact is `min(hand_friction, object.friction)`.
    pub hand_friction: f64,
    /// How far a finger's state may move before Rapier reassembles its mass matrices
    /// (Rapier's `multibody_mass_tolerance`, tactile-grasp patch 11; default 0.001): the
    /// matrices and their factors are kept while every joint coordinate stays within this
    /// of its value at the last assembly (rad, or m) and every joint velocity within this
    /// over `dt` (rad/s or m/s), so they differ from fresh ones by about the tolerance,
    /// relative (0.1% at the default). 0 reassembles them at every step.
    pub mass_matrix_tolerance: f64,
    /// An optional ground plane.
    pub ground: Option<GroundConfig>,
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            dt: 0.001,
            gravity: [0.0, 0.0, -9.81],
            solver_iterations: 1,
            pgs_iterations: 4,
            friction_in_bias_pass: false,
            coulomb_friction: true,
            contact_recycling: false,
            length_unit: 1.0,
            prediction_distance: 0.002,
            hand_friction: 1.0,
            mass_matrix_tolerance: 0.001,
            ground: None,
        }
    }
}

/// A horizontal ground (a large thin box whose top face is at `height`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundConfig {
    /// Height of the top face, m (default 0).
    pub height: f64,
    /// Friction coefficient (default 0.8).
    pub friction: f64,
}

impl Default for GroundConfig {
    fn default() -> Self {
        GroundConfig {
            height: 0.0,
            friction: 0.8,
        }
    }
}

/// Where the hand is and whether its palm can move.
#[derive(Clone, Debug)]
pub struct HandPlacement {
    /// Palm pose in the world at t = 0 (default identity).
    pub pose: Isometry3<f64>,
    /// Initial joint values (default: the hand's `open` pose).
    pub q0: Option<DVector<f64>>,
    /// When true the palm is a dynamic multibody root welded by a stiff fixed joint to a
    /// kinematic wrist that follows [`World::set_palm_target`](super::World::set_palm_target); when false (default) the
    /// palm is fixed.
    pub driven: bool,
}

impl Default for HandPlacement {
    fn default() -> Self {
        HandPlacement {
            pose: Isometry3::identity(),
            q0: None,
            driven: false,
        }
    }
}

impl WorldConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), SimError> {
        let positive = |v, k| crate::validate::positive(v, k).map_err(SimError::Config);
        positive(self.dt, "dt")?;
        positive(self.length_unit, "length_unit")?;
        let (lo, hi) = crate::validate::limits::PREDICTION_DISTANCE;
        crate::validate::within(
            self.prediction_distance,
            lo,
            hi,
            "prediction_distance",
            "a distance",
            "m",
        )
        .map_err(SimError::Config)?;
        crate::validate::within(
            self.mass_matrix_tolerance,
            0.0,
            crate::validate::limits::MASS_MATRIX_TOLERANCE,
            "mass_matrix_tolerance",
            "a tolerance",
            "",
        )
        .map_err(SimError::Config)?;
        if !(self.hand_friction.is_finite() && self.hand_friction >= 0.0) {
            return Err(SimError::Config(crate::validate::FieldError::new(
                "hand_friction",
                format!("expected a finite value >= 0, got {}", self.hand_friction),
            )));
        }
        if !self.gravity.iter().all(|g| g.is_finite()) {
            return Err(SimError::NonFinite { what: "gravity" });
        }
        if self.solver_iterations == 0 || self.solver_iterations > 1000 {
            return Err(SimError::Config(crate::validate::FieldError::new(
                "solver_iterations",
                format!("expected 1..=1000, got {}", self.solver_iterations),
            )));
        }
        if self.pgs_iterations == 0 || self.pgs_iterations > 1000 {
            return Err(SimError::Config(crate::validate::FieldError::new(
                "pgs_iterations",
                format!("expected 1..=1000, got {}", self.pgs_iterations),
            )));
        }
        if let Some(g) = &self.ground
            && !(g.height.is_finite() && g.friction.is_finite() && g.friction >= 0.0)
        {
            return Err(SimError::Config(crate::validate::FieldError::new(
                "ground",
                "expected a finite height and friction >= 0",
            )));
        }
        Ok(())
    }
}
