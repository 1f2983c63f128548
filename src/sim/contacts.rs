//! Ground-truth contact wrenches read from Rapier's solver manifolds.
//!
//! Conventions (verified by the tests in `tests/sim_contacts.rs`): a manifold's `normal`
//! points from collider 1 to collider 2; the solver applies the normal impulse along
//! `-normal` to body 1 and the friction impulse in the basis `t1 = (-n).orthonormal_vector()`,
//! `t2 = (-n) × t1`. Impulses cover the whole step: force = impulse / dt.

use super::World;
use crate::convert::*;
use nalgebra::{Point3, Vector3};
use rapier3d::prelude::*;
use rapier3d::utils::OrthonormalBasis;

/// What touches the object at a contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Other {
    /// A hand body and the index of its collision shape.
    Hand {
        /// Body index in the model.
        body: usize,
        /// Shape index in the body.
        shape: usize,
    },
    /// The ground.
    Ground,
    /// Another object.
    Object(usize),
}

/// One solver contact on an object.
#[derive(Clone, Copy, Debug)]
pub struct ContactPoint {
    /// What the object touches.
    pub other: Other,
    /// Contact point (midpoint of the two surface points), world frame, m.
    pub point: Point3<f64>,
    /// Unit normal pointing from the other body into the object (the direction in which a
    /// compressive normal force pushes the object), world frame.
    pub normal: Vector3<f64>,
    /// Force exerted on the object by the other body, N, world frame.
    pub force: Vector3<f64>,
    /// Separation along the normal at the last contact update, m (negative = penetration).
    pub dist: f64,
    /// Velocity of the object's material point relative to the other body's, m/s.
    pub relative_velocity: Vector3<f64>,
    /// The effective friction coefficient of the contact.
    pub friction: f64,
    /// The pads whose sensing surfaces the point lies on, bit `i` for pad `i` (0: on no
    /// pad's surface, an unsensed contact, or not a hand contact). Pads may overlap.
    pub pads: u64,
}

impl ContactPoint {
    /// Whether pad `pad` senses this contact.
    pub fn sensed_by(&self, pad: usize) -> bool {
        self.pads & (1 << pad) != 0
    }
}

impl ContactPoint {
    /// Normal component of the force, N (≥ 0 for compression).
    pub fn normal_force(&self) -> f64 {
        self.force.dot(&self.normal)
    }

    /// Tangential component of the force, N.
    pub fn tangential_force(&self) -> Vector3<f64> {
        self.force - self.normal * self.normal_force()
    }
}

/// The resultant of the contacts between one hand body and one object.
#[derive(Clone, Debug, Default)]
pub struct LinkContact {
    /// Hand body index.
    pub body: usize,
    /// Object index.
    pub object: usize,
    /// Total force on the object, N, world frame.
    pub force: Vector3<f64>,
    /// Total torque on the object about its centre of mass, N·m, world frame.
    pub torque: Vector3<f64>,
    /// Sum of the normal force magnitudes, N.
    pub normal_force: f64,
    /// Sum of the tangential forces, N, world frame.
    pub tangential_force: Vector3<f64>,
    /// Force-weighted contact point, world frame (the first point's when forces are 0).
    pub point: Point3<f64>,
    /// Force-weighted unit normal (into the object), world frame.
    pub normal: Vector3<f64>,
    /// Force-weighted tangential slip velocity of the object relative to the link, m/s.
    pub slip_velocity: Vector3<f64>,
    /// Number of solver contacts.
    pub num_points: usize,
    /// Effective friction coefficient (of the first contact; all contacts of a pair share it).
    pub friction: f64,
}

/// The resultant on one pad: the contacts whose points lie on its sensing surface (see
/// [`crate::model::PadShape::senses`]); other contacts on the pad's link are unsensed.
#[derive(Clone, Debug, Default)]
pub struct PadContact {
    /// Pad index in the model.
    pub pad: usize,
    /// The resultant, with `body` the pad's body.
    pub contact: LinkContact,
    /// Whether the pad touches anything.
    pub in_contact: bool,
}

/// Everything the physics knows about the contacts of one step: for metrics and for tactile
/// synthesis, never for a controller.
#[derive(Clone, Debug, Default)]
pub struct GroundTruth {
    /// Every solver contact on every object.
    pub points: Vec<(usize, ContactPoint)>,
    /// Per (hand body, object) pair with contact.
    pub links: Vec<LinkContact>,
    /// One entry per pad, in model order (zero when the pad touches nothing).
    pub pads: Vec<PadContact>,
}

/// Hand contacts that no pad senses (on a link without a pad, or off a pad's surface).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Unsensed {
    /// Solver contact points carrying force (speculative ones, not yet touching, left out).
    pub count: usize,
    /// Sum of their normal forces, N.
    pub normal_force: f64,
}

impl GroundTruth {
    /// The hand's contacts on `object` that no pad senses.
    pub fn unsensed_on(&self, object: usize) -> Unsensed {
        let mut u = Unsensed::default();
        for (o, c) in &self.points {
            if *o == object
                && c.pads == 0
                && matches!(c.other, Other::Hand { .. })
                && c.normal_force() > 0.0
            {
                u.count += 1;
                u.normal_force += c.normal_force();
            }
        }
        u
    }

    /// Sum of the forces on `object` from every contact, N.
    pub fn total_force_on(&self, object: usize) -> Vector3<f64> {
        self.points
            .iter()
            .filter(|(o, _)| *o == object)
            .map(|(_, c)| c.force)
            .sum()
    }

    /// Sum of the forces on `object` from the hand, N.
    pub fn hand_force_on(&self, object: usize) -> Vector3<f64> {
        self.points
            .iter()
            .filter(|(o, c)| *o == object && matches!(c.other, Other::Hand { .. }))
            .map(|(_, c)| c.force)
            .sum()
    }
}

impl World {
    /// Reads the contact forces of the last step into `out` (buffers are reused).
    pub fn ground_truth_into(&self, out: &mut GroundTruth) {
        out.points.clear();
        out.links.clear();
        let inv_dt = 1.0 / self.dt();
        let pw = &self.pw;
        for (oi, &(obh, och)) in self.objects.iter().enumerate() {
            for pair in pw.narrow_phase.contact_pairs_with(och) {
                let object_is_1 = pair.collider1 == och;
                let other_c = if object_is_1 {
                    pair.collider2
                } else {
                    pair.collider1
                };
                let other = if let Some(hc) = self.hand_colliders.get(&other_c) {
                    Other::Hand {
                        body: hc.body,
                        shape: hc.shape,
                    }
                } else if let Some(k) = self.objects.iter().position(|(_, c)| *c == other_c) {
                    Other::Object(k)
                } else {
                    Other::Ground
                };
                let other_body = pw.colliders[other_c].parent();
                let rb_obj = &pw.bodies[obh];
                for m in pair.solver_manifolds() {
                    let n = m.data.normal;
                    let dir1 = -n;
                    let t1 = dir1.orthonormal_vector();
                    let t2 = dir1.cross(t1);
                    for sc in &m.data.solver_contacts {
                        let id = (sc.contact_id[0] & !NEW_CONTACT_BIT) as usize;
                        let Some(pt) = m.points.get(id) else { continue };
                        let d = &pt.data;
                        // Force on body 1.
                        let f1 =
                            dir1 * d.impulse + t1 * d.tangent_impulse.x + t2 * d.tangent_impulse.y;
                        let (f_obj, n_obj) = if object_is_1 { (f1, -n) } else { (-f1, n) };
                        let (p1, p2) = m.data.solver_contact_world_points(sc, &pw.bodies);
                        let p = (p1 + p2) * 0.5;
                        let v_obj = rb_obj.velocity_at_point(p);
                        let v_other = other_body
                            .map(|h| pw.bodies[h].velocity_at_point(p))
                            .unwrap_or(Vector::ZERO);
                        out.points.push((
                            oi,
                            ContactPoint {
                                other,
                                point: point_from_glam(p),
                                normal: vec_from_glam(n_obj),
                                force: vec_from_glam(f_obj) * inv_dt,
                                dist: sc.dist as f64,
                                relative_velocity: vec_from_glam(v_obj - v_other),
                                friction: m.data.friction as f64,
                                pads: 0,
                            },
                        ));
                    }
                }
            }
        }
        // Which pad senses each hand contact: the pad of the contact's shape whose sensing
        // surface the point lies on.
        for (_, c) in out.points.iter_mut() {
            let Other::Hand { body, shape } = c.other else {
                continue;
            };
            c.pads = 0;
            for (pi, site) in self.pads.iter().enumerate() {
                if site.body == body && site.shapes.contains(&shape) {
                    let pad_pose = self.body_pose(body) * site.pose_in_body;
                    if site
                        .surface
                        .senses(&pad_pose.inverse_transform_point(&c.point))
                    {
                        c.pads |= 1 << pi;
                    }
                }
            }
        }
        // Aggregate per (body, object).
        for (oi, c) in &out.points {
            let Other::Hand { body, .. } = c.other else {
                continue;
            };
            let idx = match out
                .links
                .iter()
                .position(|l| l.body == body && l.object == *oi)
            {
                Some(i) => i,
                None => {
                    out.links.push(LinkContact {
                        body,
                        object: *oi,
                        ..Default::default()
                    });
                    out.links.len() - 1
                }
            };
            let com = point_from_glam(pw.bodies[self.objects[*oi].0].center_of_mass());
            accumulate(&mut out.links[idx], c, &com);
        }
        for l in &mut out.links {
            finish(l);
        }
        // Per pad.
        out.pads.clear();
        for (pi, site) in self.pads.iter().enumerate() {
            let mut lc = LinkContact {
                body: site.body,
                ..Default::default()
            };
            for (oi, c) in &out.points {
                if c.sensed_by(pi) {
                    if lc.num_points == 0 {
                        lc.object = *oi;
                    }
                    let com = point_from_glam(pw.bodies[self.objects[*oi].0].center_of_mass());
                    accumulate(&mut lc, c, &com);
                }
            }
            finish(&mut lc);
            out.pads.push(PadContact {
                pad: pi,
                in_contact: lc.num_points > 0,
                contact: lc,
            });
        }
    }

    /// Reads the contact forces of the last step.
    pub fn ground_truth(&self) -> GroundTruth {
        let mut g = GroundTruth::default();
        self.ground_truth_into(&mut g);
        g
    }
}

fn accumulate(l: &mut LinkContact, c: &ContactPoint, com: &Point3<f64>) {
    let fn_ = c.normal_force().max(0.0);
    let vt = c.relative_velocity - c.normal * c.relative_velocity.dot(&c.normal);
    if l.num_points == 0 {
        l.friction = c.friction;
        // Fallbacks for contacts that carry no force yet.
        l.point = c.point;
        l.normal = c.normal;
        l.slip_velocity = vt;
    }
    if fn_ > 0.0 {
        if l.normal_force == 0.0 {
            l.point = Point3::origin();
            l.normal = Vector3::zeros();
            l.slip_velocity = Vector3::zeros();
        }
        // Weighted sums, normalised in `finish`.
        l.point += c.point.coords * fn_;
        l.normal += c.normal * fn_;
        l.slip_velocity += vt * fn_;
    }
    l.force += c.force;
    l.torque += (c.point - com).cross(&c.force);
    l.normal_force += fn_;
    l.tangential_force += c.tangential_force();
    l.num_points += 1;
}

fn finish(l: &mut LinkContact) {
    if l.normal_force > 0.0 {
        l.point = Point3::from(l.point.coords / l.normal_force);
        l.slip_velocity /= l.normal_force;
        if let Some(n) = l.normal.try_normalize(1e-12) {
            l.normal = n;
        }
    }
}
