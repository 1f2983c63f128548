//! The hand model: URDF parsing, the hand description (`hand.toml`), the kinematic tree,
//! forward kinematics and Jacobians.
//!
//! Knows nothing of Rapier. Everything here is `f64` and expressed in the **palm frame**
//! (the frame of the URDF's root link) unless stated otherwise.
//!
//! Loading goes `hand.toml` → [`HandDescription`] → URDF → [`HandModel`]:
//!
//! ```no_run
//! let hand = tactile_grasp::model::HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
//! println!("{} joints, {} pads", hand.num_joints(), hand.pads.len());
//! ```

pub mod check;
mod error;
mod geometry;
mod hand;
mod inertia;
pub mod init;
pub mod kinematics;
mod mesh;
mod mjcf;
mod urdf;

pub use error::ModelError;
pub(crate) use error::one_line;
pub use geometry::{CollisionShape, Geometry};
pub use hand::{
    ActuatorConfig, ActuatorOverride, HandDescription, JointDefaults, MassFloor, PadDescription,
    PadShape, TaxelGrid,
};
pub use hand::{DEFAULT_DENSITY, Origin, SENSING_DEPTH, SENSING_EDGE, line_col, rpy_isometry};
pub use inertia::Inertial;
pub use kinematics::{Kinematics, LinkPoses};
pub use mesh::{MeshError, convex_hull, read_trimesh};

use nalgebra::{DVector, Isometry3, Unit, Vector3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What a joint of the reduced tree does. Fixed URDF joints never appear here: their child
/// links are merged into the parent body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis (URDF `revolute`, and `continuous` with infinite limits).
    Revolute,
    /// Translation along the axis (URDF `prismatic`).
    Prismatic,
}

/// One actuated joint of the hand. Joint `j` moves body `j + 1`.
#[derive(Clone, Debug)]
pub struct Joint {
    /// The URDF joint name.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// The body this joint hangs from.
    pub parent_body: usize,
    /// Pose of the joint frame in the parent body frame (the URDF `<origin>`, composed with
    /// any fixed joints merged into the parent).
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame (= child body frame).
    pub axis: Unit<Vector3<f64>>,
    /// Lower limit, rad or m (`-inf` for a continuous joint).
    pub lower: f64,
    /// Upper limit, rad or m (`+inf` for a continuous joint).
    pub upper: f64,
    /// Effort limit, N·m or N (the URDF value, or the hand's default when the URDF says 0).
    pub effort: f64,
    /// Velocity limit, rad/s or m/s (the URDF value, or the hand's default when it says 0).
    pub velocity: f64,
}

impl Joint {
    /// Clamps a joint value to the limits.
    pub fn clamp(&self, q: f64) -> f64 {
        q.clamp(self.lower, self.upper)
    }
}

/// A rigid body of the reduced tree: one moving URDF link and every link fixed to it.
#[derive(Clone, Debug)]
pub struct Body {
    /// The name of the URDF link that defines the body frame.
    pub name: String,
    /// Parent body (`None` for the palm, body 0).
    pub parent: Option<usize>,
    /// Collision shapes in the body frame.
    pub shapes: Vec<CollisionShape>,
    /// Visual geometry in the body frame (URDF `<visual>`; empty from MJCF): for replays
    /// only, never simulated.
    pub visuals: Vec<Visual>,
    /// Mass properties in the body frame.
    pub inertial: Inertial,
}

/// One piece of a body's visual geometry (a URDF `<visual>`).
#[derive(Clone, Debug)]
pub struct Visual {
    /// The URDF link it came from.
    pub link: String,
    /// Pose in the body frame.
    pub origin: Isometry3<f64>,
    /// Its shape.
    pub geometry: VisualGeometry,
    /// Its colour, RGBA in [0, 1] (`None`: none given).
    pub rgba: Option<[f32; 4]>,
}

/// The shape of a [`Visual`].
#[derive(Clone, Debug)]
pub enum VisualGeometry {
    /// A primitive (box, sphere, cylinder or capsule).
    Primitive(Geometry),
    /// A mesh file, read when a replay is written (not when the hand loads).
    Mesh {
        /// The resolved file.
        path: std::path::PathBuf,
        /// Scale along x, y, z.
        scale: Vector3<f64>,
    },
}

/// Where a URDF link sits in the reduced tree.
#[derive(Clone, Copy, Debug)]
pub struct LinkFrame {
    /// The body the link belongs to.
    pub body: usize,
    /// Pose of the link frame in the body frame (identity unless merged by a fixed joint).
    pub offset: Isometry3<f64>,
}

/// Per-joint actuator: a position servo `tau = stiffness (q_target − q) − damping q̇`,
/// saturated at `max_torque`.
#[derive(Clone, Copy, Debug)]
pub struct Actuator {
    /// Position gain, N·m/rad (N/m for prismatic joints).
    pub stiffness: f64,
    /// Velocity gain, N·m·s/rad.
    pub damping: f64,
    /// Torque cap, N·m (N).
    pub max_torque: f64,
}

/// The most pads a hand may carry (ground truth marks the pads that sense a contact in a
/// 64-bit set).
pub const MAX_PADS: usize = 64;

/// A tactile pad on a fingertip, resolved against the model.
#[derive(Clone, Debug)]
pub struct Pad {
    /// Pad name from `hand.toml` (e.g. `"index"`).
    pub name: String,
    /// The URDF link the pad is mounted on.
    pub link: String,
    /// The body that carries the link.
    pub body: usize,
    /// Pose of the pad frame in the body frame: the `hand.toml` placement composed with the
    /// link's offset in the body.
    pub pose_in_body: Isometry3<f64>,
    /// Pad surface shape, in the pad frame.
    pub shape: PadShape,
    /// Reserved taxel grid (consumed by the tactile layer).
    pub taxels: TaxelGrid,
    /// The index, into [`Body::shapes`], of the collision shapes that belong to the pad's
    /// link: contacts on these shapes are pad contacts.
    pub shape_indices: Vec<usize>,
}

/// The format of the robot file a hand was loaded from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelFormat {
    /// A URDF (`<robot>`).
    Urdf,
    /// An MJCF (`<mujoco>`): its position actuators give the joints' servo gains.
    Mjcf,
}

/// A hand ready for simulation: the reduced kinematic tree, actuators, pads and poses.
#[derive(Clone, Debug)]
pub struct HandModel {
    /// Robot name from the URDF.
    pub name: String,
    /// The robot file (URDF or MJCF) the model was built from.
    pub urdf_path: PathBuf,
    /// Whether that file is a URDF or an MJCF.
    pub format: ModelFormat,
    /// Bodies in depth-first order; body 0 is the palm, body `j + 1` is moved by joint `j`.
    pub bodies: Vec<Body>,
    /// Actuated joints, in the order of the joint vector `q`.
    pub joints: Vec<Joint>,
    /// One actuator per joint.
    pub actuators: Vec<Actuator>,
    /// Where each URDF link ended up.
    pub links: BTreeMap<String, LinkFrame>,
    /// Tactile pads.
    pub pads: Vec<Pad>,
    /// Named joint configurations; always contains `"open"`.
    pub poses: BTreeMap<String, DVector<f64>>,
    /// Everything the loader accepted but the user should know about (missing inertials,
    /// defaulted limits, missing visual meshes). Also printed to stderr by the CLI.
    pub warnings: Vec<String>,
}

impl HandModel {
    /// Loads a hand from its `hand.toml` (which names the URDF, relative to itself).
    pub fn load(hand_toml: impl AsRef<Path>) -> Result<Self, ModelError> {
        let desc = HandDescription::load(hand_toml.as_ref())?;
        Self::from_description(&desc)
    }

    /// Builds the model from a parsed description.
    pub fn from_description(desc: &HandDescription) -> Result<Self, ModelError> {
        urdf::build(desc)
    }

    /// Number of actuated joints `n` (the length of `q`).
    pub fn num_joints(&self) -> usize {
        self.joints.len()
    }

    /// Index of a joint by URDF name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The index of a pad by name, or what was expected: `no pad 'x' on this hand
    /// (expected one of: a, b)`.
    pub fn pad_index(&self, name: &str) -> Result<usize, String> {
        self.pads
            .iter()
            .position(|p| p.name == name)
            .ok_or_else(|| {
                let names: Vec<&str> = self.pads.iter().map(|p| p.name.as_str()).collect();
                format!(
                    "no pad '{name}' on this hand (expected one of: {})",
                    names.join(", ")
                )
            })
    }

    /// A named pose (`"open"` always exists).
    pub fn pose(&self, name: &str) -> Option<&DVector<f64>> {
        self.poses.get(name)
    }

    /// Lower limits of all joints.
    pub fn lower_limits(&self) -> DVector<f64> {
        DVector::from_iterator(self.joints.len(), self.joints.iter().map(|j| j.lower))
    }

    /// Upper limits of all joints.
    pub fn upper_limits(&self) -> DVector<f64> {
        DVector::from_iterator(self.joints.len(), self.joints.iter().map(|j| j.upper))
    }

    /// The joints on the chain from the palm to `body`, root first.
    pub fn chain(&self, body: usize) -> Vec<usize> {
        let mut out = Vec::new();
        let mut b = body;
        while b != 0 {
            out.push(b - 1);
            b = self.bodies[b].parent.expect("non-root body has a parent");
        }
        out.reverse();
        out
    }

    /// Total mass of the hand, kg.
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.inertial.mass).sum()
    }
}

/// Reads an STL mesh (binary or ASCII), scales it and returns the vertices of its convex
/// hull. Errors name what is wrong (missing file, not STL, no triangles, degenerate).
pub fn load_convex_mesh(
    path: &Path,
    scale: Vector3<f64>,
) -> Result<Vec<nalgebra::Point3<f64>>, MeshError> {
    let pts = mesh::read_points(path, scale)?;
    Ok(mesh::convex_hull(&pts)?.0)
}

/// Whether points bound a non-degenerate convex volume.
pub fn hull_volume_ok(points: &[nalgebra::Point3<f64>]) -> bool {
    mesh::convex_hull(points).is_ok()
}

/// Vertices (m) and triangles (indices into the vertices).
pub type TriangleMesh = (Vec<nalgebra::Point3<f64>>, Vec<[u32; 3]>);

/// Reads an STL mesh (binary or ASCII) as a triangle mesh: scaled vertices and triangles
/// (for objects simulated as trimeshes, not as hulls).
pub fn load_trimesh(path: &Path, scale: Vector3<f64>) -> Result<TriangleMesh, MeshError> {
    mesh::read_trimesh(path, scale)
}
