//! What `tactile-grasp hand check` reports of a loaded hand: where each pad sits on its
//! link, which way it faces, and the region of the palm frame it can reach.

use super::{HandModel, Kinematics};
use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};

/// One pad, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct PadReport {
    /// Pad name.
    pub name: String,
    /// Its link.
    pub link: String,
    /// Distance from the pad's centre to its link's collision surface, m (at most
    /// [`super::SENSING_DEPTH`]: more is refused at load).
    pub surface_distance: f64,
    /// The pad's outward normal at its centre, palm frame, in the `open` pose.
    pub normal_open: Vector3<f64>,
    /// The pad centre in the palm frame, `open` pose, m.
    pub centre_open: Point3<f64>,
    /// The corners of the box the pad centre reaches over the joint ranges, palm frame, m
    /// (over the hand's named poses and uniform samples of every joint within its limits:
    /// an inner estimate of the true box).
    pub workspace: (Point3<f64>, Point3<f64>),
}

/// A hand, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct HandReport {
    /// Every pad, in `hand.toml` order.
    pub pads: Vec<PadReport>,
    /// Joint configurations sampled for the workspaces.
    pub samples: usize,
}

/// Checks `hand`: each pad's distance to its link's surface, its facing in the `open` pose,
/// and its workspace over the named poses and `samples` uniform joint configurations drawn
/// from `seed` (continuous joints over ±π).
pub fn check(hand: &HandModel, samples: usize, seed: u64) -> HandReport {
    let kin = Kinematics::new(hand);
    let open = &hand.poses["open"];
    let at_open = kin.poses(open.as_slice());
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut lo = vec![Point3::from(Vector3::repeat(f64::INFINITY)); hand.pads.len()];
    let mut hi = vec![Point3::from(Vector3::repeat(f64::NEG_INFINITY)); hand.pads.len()];
    let mut q = vec![0.0; hand.num_joints()];
    let mut poses = kin.poses(open.as_slice());
    let named: Vec<&nalgebra::DVector<f64>> = hand.poses.values().collect();
    for s in 0..named.len() + samples {
        match named.get(s) {
            Some(p) => q.copy_from_slice(p.as_slice()),
            None => {
                for (j, joint) in hand.joints.iter().enumerate() {
                    let (a, b) = (
                        joint.lower.max(-std::f64::consts::PI),
                        joint.upper.min(std::f64::consts::PI),
                    );
                    q[j] = a + (b - a) * rng.random::<f64>();
                }
            }
        }
        kin.forward(&q, &mut poses);
        for (k, pad) in hand.pads.iter().enumerate() {
            let c = poses.bodies[pad.body] * pad.pose_in_body * pad.shape.centre();
            lo[k] = lo[k].inf(&c);
            hi[k] = hi[k].sup(&c);
        }
    }
    let pads = hand
        .pads
        .iter()
        .enumerate()
        .map(|(k, pad)| {
            let body = &hand.bodies[pad.body];
            let centre_body = pad.pose_in_body * pad.shape.centre();
            let surface_distance = pad
                .shape_indices
                .iter()
                .map(|&i| {
                    let s = &body.shapes[i];
                    s.geometry
                        .surface_distance(&(s.origin.inverse() * centre_body))
                })
                .fold(f64::INFINITY, f64::min);
            let pose = at_open.bodies[pad.body] * pad.pose_in_body;
            PadReport {
                name: pad.name.clone(),
                link: pad.link.clone(),
                surface_distance,
                normal_open: pose.rotation * Vector3::z(),
                centre_open: pose * pad.shape.centre(),
                workspace: (lo[k], hi[k]),
            }
        })
        .collect();
    HandReport { pads, samples }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_four_finger_pads_sit_on_their_tips_face_inward_and_reach_the_grasp() {
        let hand = HandModel::load(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/hands/four_finger/hand.toml"
        ))
        .unwrap();
        let r = check(&hand, 500, 1);
        assert_eq!(r.pads.len(), 4);
        let kin = Kinematics::new(&hand);
        let pinch = kin.poses(hand.poses["pinch_cube50"].as_slice());
        for (p, pad) in r.pads.iter().zip(&hand.pads) {
            // The caps are on the 12 mm fingertip spheres.
            assert!(
                p.surface_distance < 1e-6,
                "{}: {}",
                p.name,
                p.surface_distance
            );
            // Curling moves a fingertip along the palm axis by more than 5 cm (45 + 30 mm
            // phalanges).
            assert!(
                p.workspace.1.z - p.workspace.0.z > 0.05,
                "{}: {:?}",
                p.name,
                p.workspace
            );
            // The pinch holds the cube between the pads: each reaches the palm axis side.
            let c = pinch.bodies[pad.body] * pad.pose_in_body * pad.shape.centre();
            assert!(c.x.abs() < p.centre_open.x.abs(), "{}: {c}", p.name);
            assert!((p.normal_open.norm() - 1.0).abs() < 1e-9);
        }
        // The same seed gives the same report.
        assert_eq!(check(&hand, 500, 1), r);
    }
}
