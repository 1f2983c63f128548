//! Forward kinematics and Jacobians of the reduced tree, in the palm frame, `f64`.
//!
//! For a point `p` fixed on body `b`, the position Jacobian column of joint `j` on the
//! chain of `b` is `a_j × (p − o_j)` (revolute) or `a_j` (prismatic); for a direction `n`
//! fixed on `b`, it is `a_j × n` (revolute) or `0` (prismatic), where `a_j` and `o_j` are
//! the joint's axis and origin in the palm frame. Columns of joints off the chain are 0.

use super::{HandModel, JointKind};
use nalgebra::{Isometry3, Matrix3xX, Point3, Translation3, Unit, UnitQuaternion, Vector3};

/// Poses of every body in the palm frame (index = body index).
#[derive(Clone, Debug, Default)]
pub struct LinkPoses {
    /// `bodies[b]` maps body-`b` coordinates to palm coordinates.
    pub bodies: Vec<Isometry3<f64>>,
}

#[derive(Clone, Debug)]
struct KJoint {
    parent: usize,
    origin: Isometry3<f64>,
    axis: Unit<Vector3<f64>>,
    kind: JointKind,
}

/// Precomputed kinematic structure of a hand: cheap to query, allocation-free after the
/// output buffers exist.
#[derive(Clone, Debug)]
pub struct Kinematics {
    joints: Vec<KJoint>,
    /// Joints on each body's chain, root first.
    chains: Vec<Vec<usize>>,
}

impl Kinematics {
    /// Extracts the kinematic structure of `model`.
    pub fn new(model: &HandModel) -> Self {
        let joints = model
            .joints
            .iter()
            .map(|j| KJoint {
                parent: j.parent_body,
                origin: j.origin,
                axis: j.axis,
                kind: j.kind,
            })
            .collect();
        let chains = (0..model.bodies.len()).map(|b| model.chain(b)).collect();
        Kinematics { joints, chains }
    }

    /// Number of joints.
    pub fn num_joints(&self) -> usize {
        self.joints.len()
    }

    /// Number of bodies.
    pub fn num_bodies(&self) -> usize {
        self.joints.len() + 1
    }

    /// The joints that move `body`, root first.
    pub fn chain(&self, body: usize) -> &[usize] {
        &self.chains[body]
    }

    /// Forward kinematics: fills `out` with every body pose in the palm frame.
    ///
    /// # Panics
    /// If `q.len()` differs from the number of joints.
    pub fn forward(&self, q: &[f64], out: &mut LinkPoses) {
        assert_eq!(q.len(), self.joints.len(), "joint vector length");
        out.bodies
            .resize(self.joints.len() + 1, Isometry3::identity());
        out.bodies[0] = Isometry3::identity();
        for (j, kj) in self.joints.iter().enumerate() {
            let motion = match kj.kind {
                JointKind::Revolute => Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_axis_angle(&kj.axis, q[j]),
                ),
                JointKind::Prismatic => Isometry3::from_parts(
                    Translation3::from(kj.axis.into_inner() * q[j]),
                    UnitQuaternion::identity(),
                ),
            };
            // Bodies are in depth-first order, so the parent is already computed.
            out.bodies[j + 1] = out.bodies[kj.parent] * kj.origin * motion;
        }
    }

    /// Convenience: forward kinematics into a new buffer.
    pub fn poses(&self, q: &[f64]) -> LinkPoses {
        let mut p = LinkPoses::default();
        self.forward(q, &mut p);
        p
    }

    /// Axis and origin of joint `j` in the palm frame, from body poses.
    #[inline]
    pub fn joint_axis_origin(&self, poses: &LinkPoses, j: usize) -> (Vector3<f64>, Point3<f64>) {
        let child = &poses.bodies[j + 1];
        let a = child.rotation * self.joints[j].axis.into_inner();
        (a, Point3::from(child.translation.vector))
    }

    /// The 3×n position Jacobian `J_c` of the palm-frame point `p` fixed on `body`.
    /// `out` is resized to 3×n and fully overwritten.
    pub fn point_jacobian(
        &self,
        poses: &LinkPoses,
        body: usize,
        p: &Point3<f64>,
        out: &mut Matrix3xX<f64>,
    ) {
        let n = self.joints.len();
        if out.ncols() != n {
            *out = Matrix3xX::zeros(n);
        } else {
            out.fill(0.0);
        }
        for &j in &self.chains[body] {
            let (a, o) = self.joint_axis_origin(poses, j);
            let col = match self.joints[j].kind {
                JointKind::Revolute => a.cross(&(p - o)),
                JointKind::Prismatic => a,
            };
            out.set_column(j, &col);
        }
    }

    /// The 3×n Jacobian `J_n` of the palm-frame direction `d` fixed on `body` (`ω × d`).
    /// `out` is resized to 3×n and fully overwritten.
    pub fn direction_jacobian(
        &self,
        poses: &LinkPoses,
        body: usize,
        d: &Vector3<f64>,
        out: &mut Matrix3xX<f64>,
    ) {
        let n = self.joints.len();
        if out.ncols() != n {
            *out = Matrix3xX::zeros(n);
        } else {
            out.fill(0.0);
        }
        for &j in &self.chains[body] {
            if self.joints[j].kind == JointKind::Revolute {
                let (a, _) = self.joint_axis_origin(poses, j);
                out.set_column(j, &a.cross(d));
            }
        }
    }
}
