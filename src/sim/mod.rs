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

/// Integration and contact settings of the world.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldConfig {
    /// Physics time step, s (default 0.001).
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
    /// Friction coefficient of the hand's surfaces (default 1.0). The effective friction
    /// of a hand–object contact is `min(hand_friction, object.friction)`.
    pub hand_friction: f64,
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
            hand_friction: 1.0,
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
    /// kinematic wrist that follows [`World::set_palm_target`]; when false (default) the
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

/// Why a world could not be built or a command was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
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

/// The simulated world.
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

impl WorldConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), SimError> {
        let positive = |v, k| crate::validate::positive(v, k).map_err(SimError::Config);
        positive(self.dt, "dt")?;
        positive(self.length_unit, "length_unit")?;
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

/// Rotation taking the x axis to `axis` (Rapier's joints act about their frame's x axis).
fn x_to(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), axis).unwrap_or_else(|| {
        // Antiparallel: half a turn about z.
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}

fn shape_collider(g: &Geometry) -> (ColliderBuilder, Isometry3<f64>) {
    match g {
        Geometry::Box { half_extents: h } => (
            ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32),
            Isometry3::identity(),
        ),
        Geometry::Sphere { radius } => {
            (ColliderBuilder::ball(*radius as f32), Isometry3::identity())
        }
        Geometry::Cylinder {
            radius,
            half_length,
        } => (
            ColliderBuilder::cylinder(*half_length as f32, *radius as f32),
            // Rapier's cylinder is along y; URDF's along z.
            Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2),
        ),
        Geometry::Capsule {
            radius,
            half_length,
        } => (
            ColliderBuilder::capsule_z(*half_length as f32, *radius as f32),
            Isometry3::identity(),
        ),
        Geometry::ConvexMesh { vertices, .. } => {
            let pts: Vec<_> = vertices.iter().map(point_to_glam).collect();
            (
                ColliderBuilder::convex_hull(&pts).expect("hull validated at load"),
                Isometry3::identity(),
            )
        }
    }
}

impl World {
    /// Builds the world with the hand in `placement` and no objects.
    pub fn new(
        config: &WorldConfig,
        model: &HandModel,
        placement: &HandPlacement,
    ) -> Result<Self, SimError> {
        config.validate()?;
        let mut pw = PhysicsWorld::new();
        pw.gravity = vec_to_glam(&Vector3::from(config.gravity));
        let ip = &mut pw.integration_parameters;
        ip.dt = config.dt as f32;
        ip.num_solver_iterations = config.solver_iterations;
        ip.num_internal_pgs_iterations = config.pgs_iterations;
        ip.friction_in_bias_pass = config.friction_in_bias_pass;
        ip.friction_model = if config.coulomb_friction {
            FrictionModel::Coulomb
        } else {
            FrictionModel::Simplified
        };
        ip.contact_recycling = config.contact_recycling;
        ip.length_unit = config.length_unit as f32;

        let n = model.num_joints();
        let q0 = placement
            .q0
            .clone()
            .unwrap_or_else(|| model.poses["open"].clone());
        if q0.len() != n {
            return Err(SimError::Length {
                what: "initial joint values",
                expected: n,
                got: q0.len(),
            });
        }
        if !q0.iter().all(|v| v.is_finite())
            || !placement
                .pose
                .translation
                .vector
                .iter()
                .all(|v| v.is_finite())
        {
            return Err(SimError::NonFinite {
                what: "hand placement",
            });
        }
        let kin = crate::model::Kinematics::new(model);
        let poses = kin.poses(q0.as_slice());

        let hand_groups = InteractionGroups::new(HAND, Group::ALL ^ HAND, InteractionTestMode::And);
        let mut bodies = Vec::with_capacity(model.bodies.len());
        let mut hand_colliders = HandColliders::default();
        for (bi, b) in model.bodies.iter().enumerate() {
            let world_pose = placement.pose * poses.bodies[bi];
            let builder = if bi == 0 && !placement.driven {
                RigidBodyBuilder::fixed()
            } else {
                RigidBodyBuilder::dynamic()
            };
            let i = &b.inertial;
            let mprops = MassProperties::with_inertia_matrix(
                vec_to_glam(&i.com),
                i.mass as f32,
                mat_to_glam(&i.inertia),
            );
            let rb = builder
                .pose(iso_to_glam(&world_pose))
                .additional_mass_properties(mprops)
                .can_sleep(false)
                .build();
            let h = pw.insert_body(rb);
            for (si, s) in b.shapes.iter().enumerate() {
                let (cb, pre) = shape_collider(&s.geometry);
                let c = cb
                    .position(iso_to_glam(&(s.origin * pre)))
                    .density(0.0)
                    .friction(config.hand_friction as f32)
                    .friction_combine_rule(CoefficientCombineRule::Min)
                    .collision_groups(hand_groups)
                    .build();
                let ch = pw.insert_collider(c, Some(h));
                hand_colliders.insert(
                    ch,
                    HandCollider {
                        body: bi,
                        shape: si,
                    },
                );
            }
            bodies.push(h);
        }
        let mut joints = Vec::with_capacity(n);
        let mut gains = Vec::with_capacity(n);
        for (j, mj) in model.joints.iter().enumerate() {
            let a = x_to(&mj.axis);
            let frame1 = iso_to_glam(&(mj.origin * Isometry3::from_parts(Default::default(), a)));
            let frame2 = iso_to_glam(&Isometry3::from_parts(Default::default(), a));
            let (mut data, axis): (GenericJoint, JointAxis) = match mj.kind {
                JointKind::Revolute => (
                    RevoluteJointBuilder::new(Vector::X).build().into(),
                    JointAxis::AngX,
                ),
                JointKind::Prismatic => (
                    PrismaticJointBuilder::new(Vector::X).build().into(),
                    JointAxis::LinX,
                ),
            };
            data.set_local_frame1(frame1);
            data.set_local_frame2(frame2);
            if mj.lower.is_finite() && mj.upper.is_finite() {
                data.set_limits(axis, [mj.lower as f32, mj.upper as f32]);
            }
            let act = model.actuators[j];
            data.set_motor_model(axis, MotorModel::ForceBased);
            data.set_motor_position(
                axis,
                mj.clamp(q0[j]) as f32,
                act.stiffness as f32,
                act.damping as f32,
            );
            data.set_motor_max_force(axis, act.max_torque as f32);
            data.set_contacts_enabled(false);
            // With a fixed palm, every chain hanging off the palm gets its own fixed base
            // body at the palm's pose and so becomes its own multibody. The chains are then
            // independent (their joint-space mass matrix is block diagonal anyway), and
            // Rapier factors four 4×4 systems per substep instead of one dense 16×16 one:
            // the same dynamics at a fraction of the cost.
            let parent = if mj.parent_body == 0 && !placement.driven {
                pw.insert_body(
                    RigidBodyBuilder::fixed()
                        .pose(iso_to_glam(&(placement.pose * poses.bodies[0])))
                        .build(),
                )
            } else {
                bodies[mj.parent_body]
            };
            let child = bodies[j + 1];
            let h = pw
                .multibody_joints
                .insert(parent, child, data, true)
                .expect("the model is a tree");
            joints.push(h);
            gains.push((act.stiffness, act.damping, act.max_torque));
        }
        for h in &joints {
            if let Some((mb, _)) = pw.multibody_joints.get_mut(*h) {
                mb.set_self_contacts_enabled(false);
            }
        }
        // Initial joint coordinates: the bodies were placed at q0; set the reduced
        // coordinates to match so that the first step does not snap them.
        for (j, h) in joints.iter().enumerate() {
            if let Some((mb, link)) = pw.multibody_joints.get_mut(*h) {
                let l = mb.link_mut(link).expect("link exists");
                let disp = [q0[j] as f32];
                l.joint.apply_displacement(&disp);
            }
        }
        for h in &joints {
            if let Some((mb, _)) = pw.multibody_joints.get_mut(*h) {
                mb.forward_kinematics(&pw.bodies, true);
                mb.update_rigid_bodies(&mut pw.bodies, true);
            }
        }
        let wrist = if placement.driven {
            let w = pw.insert_body(
                RigidBodyBuilder::kinematic_position_based()
                    .pose(iso_to_glam(&placement.pose))
                    .build(),
            );
            pw.insert_impulse_joint(w, bodies[0], FixedJointBuilder::new().build());
            Some(w)
        } else {
            None
        };

        let ground = config.ground.map(|g| {
            let c = ColliderBuilder::cuboid(5.0, 5.0, 0.05)
                .translation(Vector::new(0.0, 0.0, g.height as f32 - 0.05))
                .friction(g.friction as f32)
                .collision_groups(InteractionGroups::new(
                    GROUND,
                    Group::ALL,
                    InteractionTestMode::And,
                ))
                .build();
            pw.insert_collider(c, None)
        });

        let pads = model
            .pads
            .iter()
            .map(|p| PadSite {
                body: p.body,
                shapes: p.shape_indices.clone(),
                pose_in_body: p.pose_in_body,
                surface: p.shape.clone(),
            })
            .collect();
        Ok(World {
            pw,
            hand: HandHandles {
                bodies,
                joints,
                wrist,
            },
            joint_kinds: model.joints.iter().map(|j| j.kind).collect(),
            lower: model.joints.iter().map(|j| j.lower).collect(),
            upper: model.joints.iter().map(|j| j.upper).collect(),
            gains,
            targets: q0.iter().copied().collect(),
            hand_colliders,
            pads,
            objects: Vec::new(),
            wrenches: Vec::new(),
            ground,
            palm_target: placement.pose,
            time: 0.0,
            steps: 0,
            diverged: false,
        })
    }

    /// Adds an object; returns its index.
    pub fn add_object(&mut self, spec: &ObjectSpec) -> Result<usize, SimError> {
        spec.validate()?;
        let (cb, pre) = spec.shape.collider();
        let rb = RigidBodyBuilder::dynamic()
            .pose(iso_to_glam(&spec.pose))
            .can_sleep(false)
            .build();
        let h = self.pw.insert_body(rb);
        let volume = spec.shape.volume();
        let c = cb
            .position(iso_to_glam(&pre))
            .density((spec.mass / volume) as f32)
            .friction(spec.friction as f32)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .restitution(spec.restitution as f32)
            .collision_groups(InteractionGroups::new(
                OBJECT,
                Group::ALL,
                InteractionTestMode::And,
            ))
            .build();
        let ch = self.pw.insert_collider(c, Some(h));
        self.objects.push((h, ch));
        Ok(self.objects.len() - 1)
    }

    /// Removes the ground (e.g. after the grasp has closed). No-op without a ground.
    pub fn remove_ground(&mut self) {
        if let Some(g) = self.ground.take() {
            self.pw.remove_collider(g);
        }
    }

    /// Whether a ground is present.
    pub fn has_ground(&self) -> bool {
        self.ground.is_some()
    }

    /// Advances one step. Never panics on numerical trouble: a non-finite or quarantined
    /// body is reported as [`StepStatus::Diverged`].
    ///
    /// Divergence is sticky: once a body or a joint is non-finite (or the engine panicked on
    /// such a state), the world never steps again, so that no non-finite joint state reaches
    /// Rapier (its motor clamp panics on NaN).
    pub fn step(&mut self) -> StepStatus {
        if self.diverged {
            return StepStatus::Diverged;
        }
        if let Some(w) = self.hand.wrist {
            let pose = iso_to_glam(&self.palm_target);
            self.pw.bodies[w].set_next_kinematic_position(pose);
        }
        let stepped = {
            let _rapier = crate::probe::Dependency::enter();
            let pw = std::panic::AssertUnwindSafe(&mut self.pw);
            std::panic::catch_unwind(move || {
                let pw = pw;
                pw.0.step()
            })
        };
        self.time += self.pw.integration_parameters.dt as f64;
        self.steps += 1;
        self.diverged =
            stepped.is_err() || !self.pw.quarantine().is_empty() || !self.state_finite();
        if self.diverged {
            StepStatus::Diverged
        } else {
            StepStatus::Ok
        }
    }

    /// Whether every body's position and velocity and every joint's coordinate and rate
    /// are finite.
    fn state_finite(&self) -> bool {
        let finite = |h: RigidBodyHandle| {
            let rb = &self.pw.bodies[h];
            rb.translation().is_finite() && rb.linvel().is_finite() && rb.angvel().is_finite()
        };
        let joints_finite = self.hand.joints.iter().all(|h| {
            let (mb, link) = self.pw.multibody_joints.get(*h).expect("joint");
            let l = mb.link(link).expect("link");
            l.joint.coords().iter().all(|c| c.is_finite())
                && mb.joint_velocity(l).iter().all(|v| v.is_finite())
        });
        joints_finite
            && self.objects.iter().all(|(h, _)| finite(*h))
            && self.hand.bodies.iter().all(|h| finite(*h))
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The time step, s.
    pub fn dt(&self) -> f64 {
        self.pw.integration_parameters.dt as f64
    }

    /// Number of joints.
    pub fn num_joints(&self) -> usize {
        self.hand.joints.len()
    }

    /// Number of objects.
    pub fn num_objects(&self) -> usize {
        self.objects.len()
    }

    /// Sets every joint's servo target, clamped to the joint limits. Errors (and changes
    /// nothing) on a wrong length or a non-finite value.
    pub fn set_joint_targets(&mut self, q: &[f64]) -> Result<(), SimError> {
        if q.len() != self.targets.len() {
            return Err(SimError::Length {
                what: "joint targets",
                expected: self.targets.len(),
                got: q.len(),
            });
        }
        if !q.iter().all(|v| v.is_finite()) {
            return Err(SimError::NonFinite {
                what: "joint target",
            });
        }
        for (j, &v) in q.iter().enumerate() {
            self.targets[j] = v.clamp(self.lower[j], self.upper[j]);
        }
        self.push_targets();
        Ok(())
    }

    /// The current servo targets (after clamping).
    pub fn joint_targets(&self) -> &[f64] {
        &self.targets
    }

    /// Changes a joint's servo gains (N·m/rad, N·m·s/rad, N·m); all must be finite and ≥ 0.
    pub fn set_joint_gains(
        &mut self,
        j: usize,
        stiffness: f64,
        damping: f64,
        max_torque: f64,
    ) -> Result<(), SimError> {
        if ![stiffness, damping, max_torque]
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0)
        {
            return Err(SimError::NonFinite { what: "joint gain" });
        }
        self.gains[j] = (stiffness, damping, max_torque);
        self.push_targets();
        Ok(())
    }

    fn push_targets(&mut self) {
        for (j, h) in self.hand.joints.iter().enumerate() {
            let axis = match self.joint_kinds[j] {
                JointKind::Revolute => JointAxis::AngX,
                JointKind::Prismatic => JointAxis::LinX,
            };
            let (k, d, t) = self.gains[j];
            if let Some((mb, link)) = self.pw.multibody_joints.get_mut(*h) {
                let data = &mut mb.link_mut(link).expect("link").joint.data;
                data.set_motor_position(axis, self.targets[j] as f32, k as f32, d as f32);
                data.set_motor_max_force(axis, t as f32);
            }
        }
    }

    /// Joint values, rad or m.
    pub fn joint_positions(&self) -> DVector<f64> {
        let mut out = DVector::zeros(self.hand.joints.len());
        self.read_joint_positions(out.as_mut_slice());
        out
    }

    /// Joint values into a caller buffer (no allocation).
    pub fn read_joint_positions(&self, out: &mut [f64]) {
        for (j, h) in self.hand.joints.iter().enumerate() {
            let (mb, link) = self.pw.multibody_joints.get(*h).expect("joint");
            let c = mb.link(link).expect("link").joint.coords();
            out[j] = match self.joint_kinds[j] {
                JointKind::Revolute => c[3] as f64,
                JointKind::Prismatic => c[0] as f64,
            };
        }
    }

    /// Joint velocities, rad/s or m/s.
    pub fn joint_velocities(&self) -> DVector<f64> {
        let mut out = DVector::zeros(self.hand.joints.len());
        for (j, h) in self.hand.joints.iter().enumerate() {
            let (mb, link) = self.pw.multibody_joints.get(*h).expect("joint");
            let v = mb.joint_velocity(mb.link(link).expect("link"));
            out[j] = v[0] as f64;
        }
        out
    }

    /// Pose of a hand body in the world (as Rapier has it).
    pub fn body_pose(&self, body: usize) -> Isometry3<f64> {
        iso_from_glam(self.pw.bodies[self.hand.bodies[body]].position())
    }

    /// The palm pose in the world.
    pub fn palm_pose(&self) -> Isometry3<f64> {
        self.body_pose(0)
    }

    /// Whether the palm follows [`World::set_palm_target`] (a driven palm).
    pub fn is_palm_driven(&self) -> bool {
        self.hand.wrist.is_some()
    }

    /// Sets where the palm should be at the end of the next step (driven palms only; an
    /// error for a fixed palm).
    pub fn set_palm_target(&mut self, pose: Isometry3<f64>) -> Result<(), SimError> {
        if self.hand.wrist.is_none() {
            return Err(SimError::Config(crate::validate::FieldError::new(
                "palm",
                "the palm is fixed; build the world with HandPlacement::driven",
            )));
        }
        if !pose.translation.vector.iter().all(|v| v.is_finite())
            || !pose.rotation.coords.iter().all(|v| v.is_finite())
        {
            return Err(SimError::NonFinite { what: "palm pose" });
        }
        self.palm_target = pose;
        Ok(())
    }

    /// Object pose in the world (of the body frame, which is the shape's frame).
    pub fn object_pose(&self, object: usize) -> Isometry3<f64> {
        iso_from_glam(self.pw.bodies[self.objects[object].0].position())
    }

    /// Object linear velocity (of the centre of mass) and angular velocity, world frame.
    pub fn object_velocity(&self, object: usize) -> (Vector3<f64>, Vector3<f64>) {
        let rb = &self.pw.bodies[self.objects[object].0];
        (vec_from_glam(rb.linvel()), vec_from_glam(rb.angvel()))
    }

    /// The object's collision shape, in the object frame, with the object's pose in the
    /// world (for tactile synthesis).
    pub fn object_geometry(&self, object: usize) -> (&dyn parry3d::shape::Shape, Pose) {
        let c = &self.pw.colliders[self.objects[object].1];
        (c.shape(), *c.position())
    }

    /// Pose of a hand body in the world as Rapier has it, `f32` (for tactile synthesis).
    pub fn body_pose_f32(&self, body: usize) -> Pose {
        *self.pw.bodies[self.hand.bodies[body]].position()
    }

    /// Object mass, kg.
    pub fn object_mass(&self, object: usize) -> f64 {
        self.pw.bodies[self.objects[object].0].mass() as f64
    }

    /// Object centre of mass in the world.
    pub fn object_com(&self, object: usize) -> Point3<f64> {
        point_from_glam(self.pw.bodies[self.objects[object].0].center_of_mass())
    }

    /// Adds a mass to an object at its centre of mass (a payload), kg; may be negative down
    /// to the object's own mass.
    pub fn add_object_mass(&mut self, object: usize, extra: f64) -> Result<(), SimError> {
        if !extra.is_finite() {
            return Err(SimError::NonFinite { what: "payload" });
        }
        let _rapier = crate::probe::Dependency::enter();
        let rb = &mut self.pw.bodies[self.objects[object].0];
        let current = rb.mass() as f64;
        if current + extra <= 0.0 {
            return Err(SimError::Config(crate::validate::FieldError::new(
                "payload",
                format!("object mass would become {} kg", current + extra),
            )));
        }
        let scale = ((current + extra) / current) as f32;
        // Scale the collider density: keeps the inertia consistent with a uniform solid.
        let ch = self.objects[object].1;
        let density = self.pw.colliders[ch].density();
        self.pw.colliders[ch].set_density(density * scale);
        Ok(())
    }

    /// Constrains an object: `lock_translation[i]` forbids motion along world axis i,
    /// `lock_rotation` forbids rotation (for test rigs and guided objects).
    pub fn set_object_locks(
        &mut self,
        object: usize,
        lock_translation: [bool; 3],
        lock_rotation: bool,
    ) {
        let mut axes = LockedAxes::empty();
        for (i, flag) in [
            LockedAxes::TRANSLATION_LOCKED_X,
            LockedAxes::TRANSLATION_LOCKED_Y,
            LockedAxes::TRANSLATION_LOCKED_Z,
        ]
        .into_iter()
        .enumerate()
        {
            if lock_translation[i] {
                axes |= flag;
            }
        }
        if lock_rotation {
            axes |= LockedAxes::ROTATION_LOCKED;
        }
        self.pw.bodies[self.objects[object].0].set_locked_axes(axes, true);
    }

    /// Sets an object's friction coefficient.
    pub fn set_object_friction(&mut self, object: usize, mu: f64) -> Result<(), SimError> {
        if !(mu.is_finite() && mu >= 0.0) {
            return Err(SimError::Config(crate::validate::FieldError::new(
                "friction",
                format!("expected a finite value >= 0, got {mu}"),
            )));
        }
        let ch = self.objects[object].1;
        let _rapier = crate::probe::Dependency::enter();
        self.pw.colliders[ch].set_friction(mu as f32);
        Ok(())
    }

    /// Sets the external force (N) and torque (N·m), world frame, applied at the object's
    /// centre of mass on every step until changed (zero to remove).
    pub fn set_object_external_wrench(
        &mut self,
        object: usize,
        force: Vector3<f64>,
        torque: Vector3<f64>,
    ) {
        // Rapier keeps user forces from step to step: touch the body (which also books it
        // as modified, an allocation inside Rapier) only when the wrench changes.
        if self.wrenches.get(object) == Some(&(force, torque)) {
            return;
        }
        if self.wrenches.len() <= object {
            self.wrenches
                .resize(object + 1, (Vector3::zeros(), Vector3::zeros()));
        }
        self.wrenches[object] = (force, torque);
        let _rapier = crate::probe::Dependency::enter();
        let rb = &mut self.pw.bodies[self.objects[object].0];
        rb.reset_forces(false);
        rb.reset_torques(false);
        rb.add_force(vec_to_glam(&force), true);
        rb.add_torque(vec_to_glam(&torque), true);
    }

    /// Read-only access to the Rapier world (for tests and diagnostics).
    pub fn rapier(&self) -> &PhysicsWorld {
        &self.pw
    }

    /// The Rapier handle of a hand body.
    pub fn body_handle(&self, body: usize) -> RigidBodyHandle {
        self.hand.bodies[body]
    }

    /// The Rapier handle of an object body.
    pub fn object_handle(&self, object: usize) -> RigidBodyHandle {
        self.objects[object].0
    }

    /// Largest joint-limit violation, rad (0 when all joints are within limits).
    pub fn max_limit_violation(&self) -> f64 {
        let mut worst: f64 = 0.0;
        for (j, h) in self.hand.joints.iter().enumerate() {
            let (mb, link) = self.pw.multibody_joints.get(*h).expect("joint");
            let c = mb.link(link).expect("link").joint.coords();
            let v = match self.joint_kinds[j] {
                JointKind::Revolute => c[3] as f64,
                JointKind::Prismatic => c[0] as f64,
            };
            worst = worst.max((self.lower[j] - v).max(v - self.upper[j]).max(0.0));
        }
        worst
    }
}

fn mat_to_glam(m: &nalgebra::Matrix3<f64>) -> parry3d::math::Matrix {
    parry3d::math::Matrix::from_cols(
        Vector::new(m[(0, 0)] as f32, m[(1, 0)] as f32, m[(2, 0)] as f32),
        Vector::new(m[(0, 1)] as f32, m[(1, 1)] as f32, m[(2, 1)] as f32),
        Vector::new(m[(0, 2)] as f32, m[(1, 2)] as f32, m[(2, 2)] as f32),
    )
}
