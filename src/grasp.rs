//! A first grasp: close a hand on an object resting on the ground, remove the ground, and
//! check that the object stays in the hand. Used by the `first_grasp` example and tests.

use crate::model::HandModel;
use crate::sim::{GroundConfig, HandPlacement, ObjectSpec, StepStatus, World, WorldConfig};
use nalgebra::DVector;

/// Timing of a hold test.
#[derive(Clone, Debug)]
pub struct HoldTest {
    /// Time to ramp the joint targets from the open pose to the grasp pose, s (default 0.3).
    pub close_time: f64,
    /// Time to hold with the ground still present, s (default 0.2).
    pub squeeze_time: f64,
    /// Settling time after the ground is removed, s (default 0.5).
    pub settle_time: f64,
    /// Holding time measured after settling, s (default 5.0).
    pub hold_time: f64,
}

impl Default for HoldTest {
    fn default() -> Self {
        HoldTest {
            close_time: 0.3,
            squeeze_time: 0.2,
            settle_time: 0.5,
            hold_time: 5.0,
        }
    }
}

/// What a hold test measured.
#[derive(Clone, Debug)]
pub struct HoldReport {
    /// Largest drop of the object's centre below its height at the end of settling, m
    /// (along gravity).
    pub max_drop: f64,
    /// Drop at the end, m.
    pub final_drop: f64,
    /// Largest joint-limit violation seen, rad.
    pub max_limit_violation: f64,
    /// Whether the world diverged (NaN or quarantine).
    pub diverged: bool,
    /// Sum of the hand's normal forces on the object at the end, N.
    pub final_hand_normal_force: f64,
    /// Magnitude of the hand's total force on the object at the end, N.
    pub final_hand_force: f64,
    /// Steps simulated.
    pub steps: u64,
    /// Wall time of the stepping, s.
    pub wall_time: f64,
}

impl HoldTest {
    /// Runs the test. `object.pose` must place the object on the ground (height 0) inside
    /// the open hand.
    pub fn run(
        &self,
        config: &WorldConfig,
        hand: &HandModel,
        placement: &HandPlacement,
        object: &ObjectSpec,
        grasp: &DVector<f64>,
    ) -> Result<HoldReport, crate::sim::SimError> {
        let mut cfg = config.clone();
        cfg.ground.get_or_insert(GroundConfig::default());
        let mut world = World::new(&cfg, hand, placement)?;
        let obj = world.add_object(object)?;
        let open = placement
            .q0
            .clone()
            .unwrap_or_else(|| hand.poses["open"].clone());
        let dt = world.dt();
        let g = nalgebra::Vector3::from(cfg.gravity);
        let down = g.try_normalize(1e-12).unwrap_or(-nalgebra::Vector3::z());
        let steps = |t: f64| (t / dt).round() as u64;
        let mut diverged = false;
        let mut max_violation: f64 = 0.0;
        let start = std::time::Instant::now();
        let mut run =
            |world: &mut World, n: u64, mut each: Box<dyn FnMut(&mut World, u64) + '_>| {
                for i in 0..n {
                    each(world, i);
                    if world.step() == StepStatus::Diverged {
                        diverged = true;
                        return;
                    }
                    max_violation = max_violation.max(world.max_limit_violation());
                }
            };
        let n_close = steps(self.close_time).max(1);
        let mut target = open.clone();
        run(
            &mut world,
            n_close,
            Box::new(|w: &mut World, i| {
                let s = ((i + 1) as f64 / n_close as f64).min(1.0);
                target.copy_from(&(&open * (1.0 - s) + grasp * s));
                w.set_joint_targets(target.as_slice())
                    .expect("finite targets");
            }),
        );
        run(&mut world, steps(self.squeeze_time), Box::new(|_, _| {}));
        world.remove_ground();
        run(&mut world, steps(self.settle_time), Box::new(|_, _| {}));
        let z0 = world.object_com(obj).coords.dot(&down);
        let mut max_drop: f64 = 0.0;
        run(
            &mut world,
            steps(self.hold_time),
            Box::new(|w: &mut World, _| {
                let d = w.object_com(obj).coords.dot(&down) - z0;
                max_drop = max_drop.max(d);
            }),
        );
        let wall_time = start.elapsed().as_secs_f64();
        let final_drop = world.object_com(obj).coords.dot(&down) - z0;
        let gt = world.ground_truth();
        let final_hand_normal_force = gt.links.iter().map(|l| l.normal_force).sum();
        Ok(HoldReport {
            max_drop: max_drop.max(final_drop),
            final_drop,
            max_limit_violation: max_violation,
            diverged,
            final_hand_normal_force,
            final_hand_force: gt.hand_force_on(obj).norm(),
            steps: world.steps(),
            wall_time,
        })
    }
}

/// Joint targets that push each listed pad `depth` metres further along its outward normal
/// (into the object), from the contact configuration `q`: per pad, the damped least-squares
/// solution `Δq = J_cᵀ (J_c J_cᵀ + λ² I)⁻¹ (depth · n)` at the pad centre, summed over pads
/// (pads on different fingers touch disjoint joints). The result is clamped to the limits.
///
/// With position servos, commanding a target beyond contact is how a squeeze is made: the
/// servo's stiffness times the remaining joint error becomes the grip force.
pub fn squeeze_targets(
    hand: &HandModel,
    q: &DVector<f64>,
    pads: &[usize],
    depth: f64,
) -> DVector<f64> {
    use nalgebra::{Matrix3, Matrix3xX, Point3, Vector3};
    let kin = crate::model::Kinematics::new(hand);
    let poses = kin.poses(q.as_slice());
    let mut dq = DVector::zeros(q.len());
    let mut j = Matrix3xX::zeros(q.len());
    for &pi in pads {
        let pad = &hand.pads[pi];
        let pose = poses.bodies[pad.body] * pad.pose_in_body;
        let n = pose.rotation * Vector3::z();
        let p = Point3::from(pose.translation.vector);
        kin.point_jacobian(&poses, pad.body, &p, &mut j);
        let lambda2 = 1e-4;
        let a = &j * j.transpose() + Matrix3::identity() * lambda2;
        if let Some(inv) = a.try_inverse() {
            dq += j.transpose() * (inv * (n * depth));
        }
    }
    let mut out = q + dq;
    for (k, jn) in hand.joints.iter().enumerate() {
        out[k] = jn.clamp(out[k]);
    }
    out
}
