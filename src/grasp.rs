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
    /// Runs the test on `setup` (whose object must rest on the table inside the open hand).
    pub fn run(
        &self,
        config: &WorldConfig,
        hand: &HandModel,
        setup: &GraspSetup,
    ) -> Result<HoldReport, crate::sim::SimError> {
        let g = nalgebra::Vector3::from(config.gravity);
        let down = g.try_normalize(1e-12).unwrap_or(-nalgebra::Vector3::z());
        let start = std::time::Instant::now();
        let mut run = Runner::default();
        let (mut world, obj) = setup.close(config, hand, self, &mut run)?;
        let z0 = world.object_com(obj).coords.dot(&down);
        let mut max_drop: f64 = 0.0;
        let n = (self.hold_time / world.dt()).round() as u64;
        run.steps(&mut world, n, |w, _| {
            let d = w.object_com(obj).coords.dot(&down) - z0;
            max_drop = max_drop.max(d);
        });
        let wall_time = start.elapsed().as_secs_f64();
        let final_drop = world.object_com(obj).coords.dot(&down) - z0;
        let gt = world.ground_truth();
        Ok(HoldReport {
            max_drop: max_drop.max(final_drop),
            final_drop,
            max_limit_violation: run.max_violation,
            diverged: run.diverged,
            final_hand_normal_force: gt.links.iter().map(|l| l.normal_force).sum(),
            final_hand_force: gt.hand_force_on(obj).norm(),
            steps: world.steps(),
            wall_time,
        })
    }
}

/// Steps a world, stopping at divergence and tracking joint-limit violations.
#[derive(Default)]
struct Runner {
    diverged: bool,
    max_violation: f64,
}

impl Runner {
    fn steps(&mut self, world: &mut World, n: u64, mut each: impl FnMut(&mut World, u64)) {
        for i in 0..n {
            if self.diverged {
                return;
            }
            each(world, i);
            if world.step() == StepStatus::Diverged {
                self.diverged = true;
            }
            self.max_violation = self.max_violation.max(world.max_limit_violation());
        }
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

/// A ready-made grasp: hand placement, object on the table and grasp targets. The shipped
/// setups are the ones the tests, benches and the `hold` command use.
#[derive(Clone, Debug)]
pub struct GraspSetup {
    /// Where the hand is (palm facing down above a table at height 0).
    pub placement: HandPlacement,
    /// The object resting on the table between the open fingers.
    pub object: ObjectSpec,
    /// Joint targets of the grasp (ignored when `close_until_contact` is set).
    pub grasp: DVector<f64>,
    /// Close each finger until its pad touches, then squeeze (instead of `grasp`).
    pub close_until_contact: Option<CloseUntilContact>,
    /// The object as the grasp was planned for (nominal pose and size), when the real one
    /// differs (`None`: as planned).
    pub planned_object: Option<ObjectSpec>,
    /// Plan from the model ([`GraspSetup::model_plan`]) instead of recording the settled
    /// grasp (default false).
    pub plan_from_model: bool,
    /// Squeeze to a normal force instead of by a distance: during the squeeze phase each
    /// listed pad's joint targets move along its normal until its estimated normal force
    /// reaches the target (default none).
    pub squeeze_force: Option<SqueezeForce>,
}

/// A squeeze to a force: the target normal force of each listed pad, reached by a
/// proportional loop on the tactile estimate during the squeeze phase.
#[derive(Clone, Debug, PartialEq)]
pub struct SqueezeForce {
    /// The pads that squeeze (by index) and each one's target normal force, N.
    pub targets: Vec<(usize, f64)>,
}

/// How far a pad is pushed along its normal per newton of force error, per update (every
/// 10 ms of the squeeze phase), m/N: a fifth of the compliance of a 300 N/m fingertip, so
/// the loop closes in about 0.15 s without overshoot on the project's hands.
pub const SQUEEZE_GAIN: f64 = 0.2 / 300.0;

/// The closing strategy "close each finger until its pad touches, then squeeze": each
/// finger's joints ramp from the open pose towards `toward`; a finger stops where its pad's
/// *estimated* contact flag comes on (tactile sensing only, no ground truth); then every
/// touching pad is pushed `squeeze` metres along its normal (see [`squeeze_targets`]).
/// A new object needs no hand-tuned grasp angles.
#[derive(Clone, Debug, PartialEq)]
pub struct CloseUntilContact {
    /// The pose the fingers close towards (reached only by fingers that touch nothing).
    pub toward: DVector<f64>,
    /// Push past first contact, m.
    pub squeeze: f64,
    /// The pads that take part (by index).
    pub pads: Vec<usize>,
}

/// How far the planned pad may be from the nominal object at the end of the closing path
/// and still be part of the plan, m (5 mm).
pub const PLAN_GAP: f64 = 0.005;

impl GraspSetup {
    /// The grasp as planned, from the model (a kinematic planner's view, no physics): the
    /// fingers close along the straight joint-space path from the open pose to the grasp
    /// targets towards the object at its nominal pose and size (`planned_object`, else
    /// `object`). A pad's planned contact is where its sensing surface first touches the
    /// object along that path (its taxel nearest the object, projected onto the surface),
    /// and its planned normal the pad's outward normal there. A pad whose surface stays
    /// farther than [`PLAN_GAP`] from the object is not part of the plan. `None` for a
    /// close-until-contact grasp, which has no planned targets: its plan is recorded from
    /// the estimates once it has closed.
    pub fn model_plan(
        &self,
        hand: &HandModel,
    ) -> Result<Option<crate::refine::GraspPlan>, crate::sim::SimError> {
        use crate::convert::{point_from_glam, point_to_glam};
        use nalgebra::{Point3, Vector3};
        if self.close_until_contact.is_some() {
            return Ok(None);
        }
        let nominal = self.planned_object.as_ref().unwrap_or(&self.object);
        let placement = HandPlacement {
            pose: self.placement.pose,
            ..Default::default()
        };
        let mut world = World::new(&WorldConfig::default(), hand, &placement)?;
        let o = world.add_object(nominal)?;
        let (shape, obj_pose) = world.object_geometry(o);
        let palm = self.placement.pose;
        let palm_inv = palm.inverse();
        let kin = crate::model::Kinematics::new(hand);
        let open = self
            .placement
            .q0
            .clone()
            .unwrap_or_else(|| hand.poses["open"].clone());
        // The nearest taxel of pad `p` at path fraction `s`: (signed distance, object
        // surface point, pad outward normal), palm frame.
        let layouts: Vec<_> = hand
            .pads
            .iter()
            .map(|p| crate::tactile::TaxelLayout::new(&p.shape, &p.taxels))
            .collect();
        let nearest = |p: usize, s: f64| -> (f64, Point3<f64>, Vector3<f64>) {
            let q = &open + (&self.grasp - &open) * s;
            let poses = kin.poses(q.as_slice());
            let pad = &hand.pads[p];
            let pad_pose = poses.bodies[pad.body] * pad.pose_in_body;
            let mut best = (f64::INFINITY, Point3::origin(), Vector3::z());
            for t in &layouts[p].taxels {
                let x = palm * (pad_pose * t.position);
                let proj = shape.project_point(&obj_pose, point_to_glam(&x), false);
                let surf = point_from_glam(proj.point);
                let d = (x - surf).norm();
                let signed = if proj.is_inside { -d } else { d };
                if signed < best.0 {
                    best = (signed, palm_inv * surf, pad_pose.rotation * t.normal);
                }
            }
            best
        };
        let mut c_des = Vec::with_capacity(hand.pads.len());
        let mut n_des = Vec::with_capacity(hand.pads.len());
        for p in 0..hand.pads.len() {
            let end = nearest(p, 1.0);
            if end.0 > PLAN_GAP {
                c_des.push(None);
                n_des.push(end.2);
                continue;
            }
            // First touch along the path: march, then bisect.
            let steps = 100;
            let mut hit = None;
            for k in 0..=steps {
                let s = k as f64 / steps as f64;
                if nearest(p, s).0 <= 0.0 {
                    hit = Some(s);
                    break;
                }
            }
            let at = match hit {
                None => end,
                Some(s1) => {
                    let (mut lo, mut hi) = ((s1 - 1.0 / steps as f64).max(0.0), s1);
                    for _ in 0..30 {
                        let mid = 0.5 * (lo + hi);
                        if nearest(p, mid).0 <= 0.0 {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    nearest(p, hi)
                }
            };
            c_des.push(Some(at.1));
            n_des.push(at.2);
        }
        Ok(Some(crate::refine::GraspPlan { c_des, n_des }))
    }

    /// The four-finger hand (`assets/hands/four_finger`) pinching a 5 cm, 100 g cube:
    /// palm 15.5 cm above the table, pose `pinch_cube50`.
    pub fn four_finger_cube(hand: &HandModel) -> Option<Self> {
        use nalgebra::{Isometry3, Vector3};
        let mut cube = ObjectSpec::cube(0.05, 0.1);
        cube.pose = Isometry3::translation(0.0, 0.0, 0.025);
        Some(GraspSetup {
            placement: HandPlacement {
                pose: Isometry3::new(
                    Vector3::new(0.0, 0.0, 0.155),
                    Vector3::new(std::f64::consts::PI, 0.0, 0.0),
                ),
                ..Default::default()
            },
            object: cube,
            grasp: hand.poses.get("pinch_cube50")?.clone(),
            close_until_contact: None,
            planned_object: None,
            plan_from_model: false,
            squeeze_force: None,
        })
    }

    /// The three-finger hand (`assets/hands/three_finger`) pinching a 6 cm, 80 g sphere:
    /// palm 13.5 cm above the table, pose `pinch_sphere60`.
    pub fn three_finger_sphere(hand: &HandModel) -> Option<Self> {
        use crate::sim::ObjectShape;
        use nalgebra::{Isometry3, Vector3};
        Some(GraspSetup {
            placement: HandPlacement {
                pose: Isometry3::new(
                    Vector3::new(0.0, 0.0, 0.135),
                    Vector3::new(std::f64::consts::PI, 0.0, 0.0),
                ),
                ..Default::default()
            },
            object: ObjectSpec {
                shape: ObjectShape::Sphere { radius: 0.03 },
                mass: 0.08,
                friction: crate::sim::DEFAULT_FRICTION,
                restitution: 0.0,
                pose: Isometry3::translation(0.0, 0.0, 0.03),
            },
            grasp: hand.poses.get("pinch_sphere60")?.clone(),
            close_until_contact: None,
            planned_object: None,
            plan_from_model: false,
            squeeze_force: None,
        })
    }

    /// The Allegro right hand pinching a 6 cm, 50 g sphere between thumb, index and middle:
    /// palm facing down (hand x down), contact pose `pinch_sphere60` of `assets/hands/allegro/hand.toml`
    /// squeezed 20 mm along the pad normals of pads 0, 1 and 3.
    pub fn allegro_sphere(hand: &HandModel) -> Option<Self> {
        use crate::sim::ObjectShape;
        use nalgebra::{Isometry3, Vector3};
        let contact = hand.poses.get("pinch_sphere60")?.clone();
        let grasp = squeeze_targets(hand, &contact, &[0, 1, 3], 0.020);
        let rot = Vector3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0);
        // Sphere centre in the palm frame at first contact (from the search that found
        // the pose).
        let c_hand = Vector3::new(0.1162, 0.0440, -0.0240);
        let r = 0.03;
        let c_rel = Isometry3::new(Vector3::zeros(), rot).rotation * c_hand;
        let palm = Vector3::new(0.0, 0.0, r - c_rel.z);
        Some(GraspSetup {
            placement: HandPlacement {
                pose: Isometry3::new(palm, rot),
                ..Default::default()
            },
            object: ObjectSpec {
                shape: ObjectShape::Sphere { radius: r },
                mass: 0.05,
                friction: crate::sim::DEFAULT_FRICTION,
                restitution: 0.0,
                pose: Isometry3::translation(palm.x + c_rel.x, palm.y + c_rel.y, r),
            },
            grasp,
            close_until_contact: None,
            planned_object: None,
            plan_from_model: false,
            squeeze_force: None,
        })
    }

    /// Builds the world, closes the hand over `close_time` seconds, squeezes for 0.2 s,
    /// removes the ground and settles for 0.5 s: a world holding the object, ready to
    /// step. Returns the world and the object index.
    pub fn held_world(
        &self,
        config: &WorldConfig,
        hand: &HandModel,
        close_time: f64,
    ) -> Result<(World, usize), crate::sim::SimError> {
        let timing = HoldTest {
            close_time,
            ..Default::default()
        };
        self.close(config, hand, &timing, &mut Runner::default())
    }

    fn close(
        &self,
        config: &WorldConfig,
        hand: &HandModel,
        timing: &HoldTest,
        run: &mut Runner,
    ) -> Result<(World, usize), crate::sim::SimError> {
        let mut cfg = config.clone();
        cfg.ground.get_or_insert(GroundConfig::default());
        let mut world = World::new(&cfg, hand, &self.placement)?;
        let obj = world.add_object(&self.object)?;
        let open = self
            .placement
            .q0
            .clone()
            .unwrap_or_else(|| hand.poses["open"].clone());
        let dt = world.dt();
        let steps = |t: f64| (t / dt).round() as u64;
        let n_close = steps(timing.close_time).max(1);
        run.steps(&mut world, n_close, |w, i| {
            let s = ((i + 1) as f64 / n_close as f64).min(1.0);
            let target = &open * (1.0 - s) + &self.grasp * s;
            w.set_joint_targets(target.as_slice())
                .expect("finite targets");
        });
        run.steps(&mut world, steps(timing.squeeze_time), |_, _| {});
        world.remove_ground();
        run.steps(&mut world, steps(timing.settle_time), |_, _| {});
        Ok((world, obj))
    }
}
