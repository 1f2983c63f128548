//! The Rapier world: the hand as a multibody with position servos, objects, an optional
//! ground, stepping, and ground-truth contact wrenches.
//!
//! Frames: the world frame is z-up. The hand's palm frame is placed by
//! [`HandPlacement::pose`]; [`World::palm_pose`] gives it at any time.
//!
//! ```no_run
//! use tactile_grasp::model::HandModel;
//! use tactile_grasp::sim::{HandPlacement, World, WorldConfig};
//! let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
//! let mut world = World::new(&WorldConfig::default(), &hand, &HandPlacement::default()).unwrap();
//! world.step();
//! ```

mod contacts;
mod object;

pub use contacts::{ContactPoint, GroundTruth, LinkContact, Other, PadContact, Unsensed};
pub use object::{DEFAULT_FRICTION, ObjectShape, ObjectSpec};

use crate::convert::*;
use crate::model::{Geometry, HandModel, JointKind};
use nalgebra::{DVector, Isometry3, Point3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

mod build;
mod config;
mod world;

pub(crate) use build::shape_collider;
pub use config::{GroundConfig, HandPlacement, WorldConfig};

/// Why a world could not be built or a command was refused.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum SimError {
    /// A configuration value is out of range.
    #[error("invalid setting {0}")]
    Config(crate::validate::FieldError),
    /// A command carried NaN or infinity.
    #[error("non-finite {what}")]
    NonFinite {
        /// What it was.
        what: &'static str,
    },
    /// A vector had the wrong length.
    #[error("{what}: expected {expected} values, got {got}")]
    Length {
        /// What it was.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
}

/// What a step did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepStatus {
    /// All bodies finite.
    Ok,
    /// A body became non-finite or was quarantined by Rapier; the trial should stop.
    Diverged,
}

/// Collision groups: the hand never collides with itself.
const HAND: Group = Group::GROUP_1;
const OBJECT: Group = Group::GROUP_2;
const GROUND: Group = Group::GROUP_3;

/// A joint's free axis in Rapier's joint frame (its x axis) and that axis's index in the
/// joint's coordinates ([`MultibodyJoint::coords`]).
fn free_axis(kind: JointKind) -> (JointAxis, usize) {
    match kind {
        JointKind::Revolute => (JointAxis::AngX, 3),
        JointKind::Prismatic => (JointAxis::LinX, 0),
    }
}

/// Distance within which a joint's limit row is armed in Rapier whatever the joint's rate,
/// rad or m (see `World::arm_limits`): 0.01.
pub const LIMIT_ARM_MARGIN: f32 = 0.01;

/// Handles of the hand in the Rapier world.
#[derive(Clone, Debug)]
struct HandHandles {
    /// Body handle per model body (0 = palm).
    bodies: Vec<RigidBodyHandle>,
    /// Multibody joint handle per model joint.
    joints: Vec<MultibodyJointHandle>,
    /// The kinematic wrist when the palm is driven.
    wrist: Option<RigidBodyHandle>,
}

/// Which hand shape a collider is.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HandCollider {
    pub body: usize,
    pub shape: usize,
}

/// Hand colliders by handle: a slot per arena index, checked against the full handle
/// (looked up for every contact point of every step; a SipHash map cost more than the rest
/// of the lookup).
#[derive(Clone, Debug, Default)]
pub(crate) struct HandColliders {
    slots: Vec<Option<(ColliderHandle, HandCollider)>>,
}

impl HandColliders {
    fn insert(&mut self, handle: ColliderHandle, c: HandCollider) {
        let i = handle.into_raw_parts().0 as usize;
        if self.slots.len() <= i {
            self.slots.resize(i + 1, None);
        }
        self.slots[i] = Some((handle, c));
    }

    /// The hand collider behind `handle`, if it is one.
    pub(crate) fn get(&self, handle: &ColliderHandle) -> Option<&HandCollider> {
        match self.slots.get(handle.into_raw_parts().0 as usize) {
            Some(Some((h, c))) if h == handle => Some(c),
            _ => None,
        }
    }
}

/// A pad as the world sees it: which collision shapes carry it, and where its sensing
/// surface lies on its body (contacts elsewhere on the link are not sensed).
#[derive(Clone, Debug)]
pub(crate) struct PadSite {
    /// Body index in the model.
    pub body: usize,
    /// Indices of the body's collision shapes that belong to the pad's link.
    pub shapes: Vec<usize>,
    /// Pad frame in the body frame.
    pub pose_in_body: Isometry3<f64>,
    /// The sensing surface, in the pad frame.
    pub surface: crate::model::PadShape,
}

/// The simulated world. A clone continues exactly as the original would: every set, the
/// broad and narrow phases (with their contact caches) and the islands are copied; only
/// Rapier's pipelines, which hold workspace data alone, start afresh.
pub struct World {
    pw: PhysicsWorld,
    hand: HandHandles,
    joint_kinds: Vec<JointKind>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    gains: Vec<(f64, f64, f64)>,
    targets: Vec<f64>,
    pub(crate) hand_colliders: HandColliders,
    /// Pad index → where its sensing surface is.
    pub(crate) pads: Vec<PadSite>,
    pub(crate) objects: Vec<(RigidBodyHandle, ColliderHandle)>,
    /// The external wrench last set on each object (force, torque), world frame.
    wrenches: Vec<(Vector3<f64>, Vector3<f64>)>,
    ground: Option<ColliderHandle>,
    palm_target: Isometry3<f64>,
    time: f64,
    steps: u64,
    /// Set at the first non-finite state (or an engine panic): the world never steps again.
    diverged: bool,
}

fn mat_to_glam(m: &nalgebra::Matrix3<f64>) -> parry3d::math::Matrix {
    parry3d::math::Matrix::from_cols(
        Vector::new(m[(0, 0)] as f32, m[(1, 0)] as f32, m[(2, 0)] as f32),
        Vector::new(m[(0, 1)] as f32, m[(1, 1)] as f32, m[(2, 1)] as f32),
        Vector::new(m[(0, 2)] as f32, m[(1, 2)] as f32, m[(2, 2)] as f32),
    )
}

impl Clone for World {
    fn clone(&self) -> Self {
        let pw = &self.pw;
        World {
            pw: PhysicsWorld {
                gravity: pw.gravity,
                integration_parameters: pw.integration_parameters,
                physics_pipeline: PhysicsPipeline::new(),
                collision_pipeline: CollisionPipeline::new(),
                islands: pw.islands.clone(),
                broad_phase: pw.broad_phase.clone(),
                narrow_phase: pw.narrow_phase.clone(),
                bodies: pw.bodies.clone(),
                colliders: pw.colliders.clone(),
                impulse_joints: pw.impulse_joints.clone(),
                multibody_joints: pw.multibody_joints.clone(),
                soft_bodies: pw.soft_bodies.clone(),
                ccd_solver: pw.ccd_solver.clone(),
            },
            hand: self.hand.clone(),
            joint_kinds: self.joint_kinds.clone(),
            lower: self.lower.clone(),
            upper: self.upper.clone(),
            gains: self.gains.clone(),
            targets: self.targets.clone(),
            hand_colliders: self.hand_colliders.clone(),
            pads: self.pads.clone(),
            objects: self.objects.clone(),
            wrenches: self.wrenches.clone(),
            ground: self.ground,
            palm_target: self.palm_target,
            time: self.time,
            steps: self.steps,
            diverged: self.diverged,
        }
    }
}
