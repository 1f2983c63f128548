//! Replay frames: where every body is and what the contacts carry, at every physics step
//! or control tick of the main phase, and after every physics step or at 100 Hz in the
//! closing phase before it ([`super::Recording::frames`]), kept for a 3D replay.
//! Ground truth, for viewing and scoring: the controller never sees it.

use crate::refine::GraspPlan;
use nalgebra::{Isometry3, Point3, Vector3};

/// When a trial keeps a replay frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FrameRate {
    /// After every physics step (1 kHz at the default dt).
    Physics,
    /// At every control tick (default; 100 Hz by default), when the controller acts; at
    /// 100 Hz in the closing phase.
    #[default]
    Control,
}

impl FrameRate {
    /// The name used by flags and files (`physics`, `control`).
    pub fn name(self) -> &'static str {
        match self {
            FrameRate::Physics => "physics",
            FrameRate::Control => "control",
        }
    }
}

/// One solver contact on an object that carries force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameContact {
    /// The object (world order).
    pub object: usize,
    /// The hand body touching it (`None`: the ground or another object).
    pub hand_body: Option<usize>,
    /// Contact point, world frame, m.
    pub point: Point3<f64>,
    /// Force on the object, world frame, N.
    pub force: Vector3<f64>,
    /// The pads whose sensing surfaces hold the point (bit `i` for pad `i`; 0: unsensed).
    pub pads: u64,
}

/// A pad's true resultant on the object in one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FramePad {
    /// Whether the pad touches anything.
    pub in_contact: bool,
    /// Centre of the pad's contact points, world frame, m.
    pub point: Point3<f64>,
    /// Force on the object through the pad, world frame, N.
    pub force: Vector3<f64>,
}

/// The world's state after one physics step.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Time at the end of the step, s: in the main phase (> 0), or in the closing phase
    /// before it (≤ 0; the closing phase's last step ends at 0).
    pub time: f64,
    /// The step's index: 0 for the main phase's first, negative in the closing phase (−1
    /// for its last).
    pub step: i64,
    /// Whether a control tick followed this step.
    pub control_tick: bool,
    /// World pose of every hand body (model order).
    pub bodies: Vec<Isometry3<f64>>,
    /// World pose of every object (world order; the grasped one is [`Replay::object`]).
    pub objects: Vec<Isometry3<f64>>,
    /// Per pad, its true resultant.
    pub pads: Vec<FramePad>,
    /// Every solver contact on an object that carries force.
    pub contacts: Vec<FrameContact>,
}

/// What a trial kept for its replay.
#[derive(Clone, Debug, PartialEq)]
pub struct Replay {
    /// When frames were kept.
    pub rate: FrameRate,
    /// The frames, in time order.
    pub frames: Vec<Frame>,
    /// The plan (palm frame), recorded at the end of the closing phase.
    pub plan: GraspPlan,
    /// The grasped object's index in [`Frame::objects`].
    pub object: usize,
}

impl Frame {
    /// The frame of `world` now, with `truth` its ground truth.
    pub(crate) fn of(
        world: &crate::sim::World,
        truth: &crate::sim::GroundTruth,
        time: f64,
        step: i64,
        control_tick: bool,
        bodies: usize,
    ) -> Frame {
        use crate::sim::Other;
        Frame {
            time,
            step,
            control_tick,
            bodies: (0..bodies).map(|b| world.body_pose(b)).collect(),
            objects: (0..world.num_objects())
                .map(|o| world.object_pose(o))
                .collect(),
            pads: truth
                .pads
                .iter()
                .map(|p| FramePad {
                    in_contact: p.in_contact,
                    point: p.contact.point,
                    force: p.contact.force,
                })
                .collect(),
            contacts: truth
                .points
                .iter()
                .filter(|(_, c)| c.normal_force() > 0.0)
                .map(|(o, c)| FrameContact {
                    object: *o,
                    hand_body: match c.other {
                        Other::Hand { body, .. } => Some(body),
                        _ => None,
                    },
                    point: c.point,
                    force: c.force,
                    pads: c.pads,
                })
                .collect(),
        }
    }
}
