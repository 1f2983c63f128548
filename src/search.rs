//! Grasp search: joint configurations where chosen pads touch an object with their normals
//! opposed to its surface, within the joint limits, without the hand entering the object,
//! ranked by the Ferrari–Canny ε of the contacts ([`crate::quality`]).
//!
//! For each of `starts` seeded joint configurations (the open pose, the middle of the
//! ranges, then uniform draws), a Levenberg–Marquardt least-squares solve drives, for
//! every chosen pad, the signed distance of its centre to the object's surface and the sum
//! of its outward normal and the surface's outward normal to zero (`n_pad = −n_surface`),
//! over the joints of the pads' chains (the others stay at the open pose), clamped to the
//! limits after each step, with a finite-difference Jacobian. With `free_object` the
//! object's position in the palm frame is solved for too (from the pads' mean at the
//! start), for a hand whose user does not yet know where an object fits. Solutions within
//! [`GAP_TOLERANCE`] and [`NORMAL_TOLERANCE`] whose collision shapes enter the object by
//! less than [`PENETRATION_TOLERANCE`] are kept, deduplicated and ranked by force closure,
//! then ε, then the residual.

use crate::model::{HandModel, Kinematics};
use crate::quality::{self, Contact, GraspQuality};
use crate::sim::ObjectShape;
use nalgebra::{DMatrix, DVector, Isometry3, Point3, Vector3};
use rand::{RngExt, SeedableRng};

/// How far a pad centre may be from the object's surface in an accepted grasp, m (0.5 mm).
pub const GAP_TOLERANCE: f64 = 5e-4;

/// How far a pad normal may be from the surface's inward normal, rad (0.05).
pub const NORMAL_TOLERANCE: f64 = 0.05;

/// How deep any collision shape of the hand may enter the object, m (1 mm: a pad's skin).
pub const PENETRATION_TOLERANCE: f64 = 1e-3;

/// Weight of the normal residual against the distance residual, m per unit of normal
/// error (0.01: 0.05 rad weighs as 0.5 mm).
const NORMAL_WEIGHT: f64 = 0.01;

/// Weight of the centring and opposition rows in the early stages of a solve (0.1).
const CENTRING: f64 = 0.1;

/// The largest joint step of the local improvement, rad (0.1).
const REFINE_STEP: f64 = 0.1;

/// Candidates closer than this in every joint are one, rad (0.02).
const SAME: f64 = 0.02;

/// What to search for.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchConfig {
    /// The pads that must touch, by index into `hand.pads` (at least one).
    pub pads: Vec<usize>,
    /// Friction coefficient for the quality metric (default [`crate::sim::DEFAULT_FRICTION`]).
    pub mu: f64,
    /// Seeded starting configurations (default 200).
    pub starts: usize,
    /// Seed of the starting configurations (default 1).
    pub seed: u64,
    /// Solve for the object's pose in the palm frame too, from the given orientation
    /// (default false).
    pub free_object: bool,
    /// Levenberg–Marquardt iterations per start (default 150).
    pub iterations: usize,
    /// How many of the best grasps are improved locally (default 3) ...
    pub refine_top: usize,
    /// ... by this many random joint steps of up to 0.1 rad each, solved back onto the
    /// surface and kept when still a grasp with a larger ε (default 16).
    pub refine_trials: usize,
    /// Stop once this many distinct force-closure grasps are found (default 10): the
    /// ranking is over the grasps found by then.
    pub enough: usize,
    /// The table the object stands on, if any (in the object's frame: it turns with a free
    /// object): no part of the hand may go below it (default none).
    pub table: Option<Table>,
}

/// A table under the object, in the object's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Table {
    /// Unit normal pointing up, object frame.
    pub up: Vector3<f64>,
    /// Height of the object's origin above the table, m.
    pub height: f64,
}

impl SearchConfig {
    /// Checks the settings against `hand`: at least one pad, each one of its pads, μ ≥ 0,
    /// 1 to 100000 starts.
    pub fn check(&self, hand: &HandModel) -> Result<(), SearchError> {
        use crate::validate::FieldError;
        if self.pads.is_empty() {
            return Err(FieldError::new("pads", "expected at least one pad").into());
        }
        if let Some(p) = self.pads.iter().find(|&&p| p >= hand.pads.len()) {
            return Err(FieldError::new("pads", format!("no pad {p}")).into());
        }
        if !(self.mu.is_finite() && self.mu >= 0.0) {
            return Err(
                FieldError::new("mu", format!("expected a value >= 0, got {}", self.mu)).into(),
            );
        }
        if self.starts == 0 || self.starts > 100_000 {
            return Err(FieldError::new(
                "starts",
                format!("expected 1..=100000, got {}", self.starts),
            )
            .into());
        }
        Ok(())
    }
}

/// Every collision shape of the hand as a Parry shape, with its body and its pose in the
/// body frame: built once per search, not per candidate.
fn hand_colliders(hand: &HandModel) -> Vec<(usize, Isometry3<f64>, rapier3d::prelude::Collider)> {
    hand.bodies
        .iter()
        .enumerate()
        .flat_map(|(b, body)| {
            body.shapes.iter().map(move |s| {
                let (builder, offset) = crate::sim::shape_collider(&s.geometry);
                (b, s.origin * offset, builder.build())
            })
        })
        .collect()
}

/// What a candidate is scored against: the object's surface and the hand's colliders.
struct Scene {
    surface: Surface,
    colliders: Vec<(usize, Isometry3<f64>, rapier3d::prelude::Collider)>,
}

impl Default for SearchConfig {
    fn default() -> Self {
        SearchConfig {
            pads: Vec::new(),
            mu: crate::sim::DEFAULT_FRICTION,
            starts: 200,
            seed: 1,
            free_object: false,
            iterations: 150,
            enough: 10,
            refine_top: 3,
            refine_trials: 16,
            table: None,
        }
    }
}

/// One grasp found.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// The joint configuration (every joint; those off the pads' chains at the open pose).
    pub q: DVector<f64>,
    /// The object's pose in the palm frame (the given one, or the solved one).
    pub object_in_palm: Isometry3<f64>,
    /// The contacts (each pad's centre projected onto the surface, and the inward surface
    /// normal), palm frame, in the order of `SearchConfig::pads`.
    pub contacts: Vec<(Point3<f64>, Vector3<f64>)>,
    /// ε and the wrench-space volume of the contacts (torques about the object's origin).
    pub quality: GraspQuality,
    /// The largest pad-centre distance from the surface, m.
    pub gap: f64,
    /// The largest angle between a pad normal and the inward surface normal, rad.
    pub normal_error: f64,
    /// The deepest any collision shape of the hand enters the object, m.
    pub penetration: f64,
}

/// What a search did.
#[derive(Clone, Debug)]
pub struct SearchReport {
    /// The grasps found, best first.
    pub candidates: Vec<Candidate>,
    /// Starts tried (fewer than asked when enough grasps were found).
    pub starts: usize,
    /// Starts that converged onto the surface.
    pub converged: usize,
    /// Converged starts refused because the hand entered the object (or the table).
    pub penetrating: usize,
}

/// Why a search could not run.
#[derive(Debug, thiserror::Error)]
pub enum SearchError {
    /// A bad setting (the field and what was expected).
    #[error(transparent)]
    Config(#[from] crate::validate::FieldError),
}

/// The object's surface in its own frame: signed distance (negative inside) and outward
/// normal of the nearest surface point, in `f64` for the primitives, through Parry for
/// meshes.
struct Surface {
    shape: ObjectShape,
    collider: rapier3d::prelude::Collider,
    /// The collider's pose in the object frame (Rapier's cylinders lie along y).
    offset: Isometry3<f64>,
}

impl Surface {
    fn new(shape: &ObjectShape) -> Self {
        let (builder, offset) = shape.collider();
        Surface {
            shape: shape.clone(),
            collider: builder.build(),
            offset,
        }
    }

    /// The largest edge rounding the continuation starts from, m: the smallest half extent
    /// of a box, the smaller of a cylinder's radius and half height, 0 for the others.
    fn max_rounding(&self) -> f64 {
        match &self.shape {
            ObjectShape::Box { half_extents: h } => h.min(),
            ObjectShape::Cylinder {
                radius,
                half_height,
            } => radius.min(*half_height),
            _ => 0.0,
        }
    }

    /// (signed distance, outward unit normal) at the surface point nearest `p`, for the
    /// shape with its edges rounded by `round` m (a box or cylinder shrunk by `round` and
    /// swept by a sphere of that radius: smooth normals for the continuation; 0 is the
    /// shape itself).
    fn query_rounded(&self, p: &Point3<f64>, round: f64) -> (f64, Vector3<f64>) {
        if round <= 0.0 {
            return self.query(p);
        }
        let inner = match &self.shape {
            ObjectShape::Box { half_extents: h } => ObjectShape::Box {
                half_extents: h.map(|v| (v - round).max(1e-9)),
            },
            ObjectShape::Cylinder {
                radius,
                half_height,
            } => ObjectShape::Cylinder {
                radius: (radius - round).max(1e-9),
                half_height: (half_height - round).max(1e-9),
            },
            _ => return self.query(p),
        };
        let (d, n) = Surface::primitive(&inner, p);
        (d - round, n)
    }

    /// (signed distance, outward unit normal) at the surface point nearest `p`.
    fn query(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        match &self.shape {
            ObjectShape::ConvexMesh { .. } | ObjectShape::TriMesh { .. } => {
                let d = |x: &Point3<f64>| self.parry_signed(x);
                let (s, v) = self.parry(p);
                if v.norm() > 1e-7 {
                    (
                        s,
                        if s < 0.0 {
                            -v.normalize()
                        } else {
                            v.normalize()
                        },
                    )
                } else {
                    let h = 1e-5;
                    let g = Vector3::from_fn(|k, _| {
                        let e = Vector3::ith(k, h);
                        d(&(p + e)) - d(&(p - e))
                    });
                    (
                        s,
                        if g.norm() > 1e-12 {
                            g.normalize()
                        } else {
                            Vector3::z()
                        },
                    )
                }
            }
            shape => Surface::primitive(shape, p),
        }
    }

    /// The analytic query of a primitive (meshes: `query`).
    fn primitive(shape: &ObjectShape, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        let unit = |v: Vector3<f64>, fallback: Vector3<f64>| {
            if v.norm() > 1e-12 {
                v.normalize()
            } else {
                fallback
            }
        };
        match shape {
            ObjectShape::Sphere { radius } => {
                (p.coords.norm() - radius, unit(p.coords, Vector3::z()))
            }
            ObjectShape::Capsule {
                radius,
                half_height,
            } => {
                let v = p.coords - Vector3::new(0.0, 0.0, p.z.clamp(-half_height, *half_height));
                (v.norm() - radius, unit(v, Vector3::x()))
            }
            ObjectShape::Box { half_extents: h } => {
                let q = p.coords.zip_map(h, |v, e| v.clamp(-e, e));
                let out = p.coords - q;
                if out.norm() > 0.0 {
                    (out.norm(), out.normalize())
                } else {
                    let k = (0..3)
                        .min_by(|&a, &b| (h[a] - p[a].abs()).total_cmp(&(h[b] - p[b].abs())))
                        .expect("three axes");
                    let s = if p[k] >= 0.0 { 1.0 } else { -1.0 };
                    (-(h[k] - p[k].abs()), Vector3::ith(k, s))
                }
            }
            ObjectShape::Cylinder {
                radius,
                half_height,
            } => {
                let r = p.x.hypot(p.y);
                let radial = if r > 1e-12 {
                    Vector3::new(p.x / r, p.y / r, 0.0)
                } else {
                    Vector3::x()
                };
                let axial = Vector3::z() * if p.z >= 0.0 { 1.0 } else { -1.0 };
                let (dr, dz) = (r - radius, p.z.abs() - half_height);
                match (dr > 0.0, dz > 0.0) {
                    (true, true) => {
                        let v = radial * dr + axial * dz;
                        (v.norm(), v.normalize())
                    }
                    (true, false) => (dr, radial),
                    (false, true) => (dz, axial),
                    (false, false) if dr > dz => (dr, radial),
                    (false, false) => (dz, axial),
                }
            }
            ObjectShape::ConvexMesh { .. } | ObjectShape::TriMesh { .. } => {
                unreachable!("meshes are queried through Parry")
            }
        }
    }

    fn parry(&self, p: &Point3<f64>) -> (f64, Vector3<f64>) {
        let proj = self
            .collider
            .shape()
            .project_local_point(crate::convert::point_to_glam(p), false);
        let v = p - crate::convert::point_from_glam(proj.point);
        (if proj.is_inside { -v.norm() } else { v.norm() }, v)
    }

    fn parry_signed(&self, p: &Point3<f64>) -> f64 {
        self.parry(p).0
    }
}

/// Searches `hand` for grasps of `object` at `object_in_palm` (its pose in the palm frame;
/// with `free_object`, the starting pose, whose position is solved for).
pub fn search(
    hand: &HandModel,
    object: &ObjectShape,
    object_in_palm: &Isometry3<f64>,
    cfg: &SearchConfig,
) -> Result<SearchReport, SearchError> {
    cfg.check(hand)?;
    let scene = Scene {
        surface: Surface::new(object),
        colliders: hand_colliders(hand),
    };
    let surface = &scene.surface;
    let kin = Kinematics::new(hand);
    let open = hand.poses["open"].clone();
    let mut vars: Vec<usize> = cfg
        .pads
        .iter()
        .flat_map(|&p| hand.chain(hand.pads[p].body))
        .collect();
    vars.sort_unstable();
    vars.dedup();
    let nq = vars.len();
    let lower: Vec<f64> = vars
        .iter()
        .map(|&j| hand.joints[j].lower.max(-std::f64::consts::PI))
        .collect();
    let upper: Vec<f64> = vars
        .iter()
        .map(|&j| hand.joints[j].upper.min(std::f64::consts::PI))
        .collect();
    let rot0 = object_in_palm.rotation;

    // x → (full q, object pose in the palm frame). A free object's pose is its position
    // and a rotation vector after the starting orientation (a table under it turns with
    // it: the hand's approach is what turns).
    let unpack = |x: &[f64]| -> (DVector<f64>, Isometry3<f64>) {
        let mut q = open.clone();
        for (k, &j) in vars.iter().enumerate() {
            q[j] = x[k];
        }
        let pose = if cfg.free_object {
            Isometry3::from_parts(
                Vector3::new(x[nq], x[nq + 1], x[nq + 2]).into(),
                rot0 * nalgebra::UnitQuaternion::from_scaled_axis(Vector3::new(
                    x[nq + 3],
                    x[nq + 4],
                    x[nq + 5],
                )),
            )
        } else {
            *object_in_palm
        };
        (q, pose)
    };
    // Pad centre, pad normal, signed distance, outward surface normal (palm frame).
    let pads_at = |q: &DVector<f64>, object: &Isometry3<f64>, round: f64| {
        let poses = kin.poses(q.as_slice());
        let to_object = object.inverse();
        let rot = object.rotation;
        cfg.pads
            .iter()
            .map(|&p| {
                let pad = &hand.pads[p];
                let pose = poses.bodies[pad.body] * pad.pose_in_body;
                let c = pose * pad.shape.centre();
                let n = pose.rotation * Vector3::z();
                let (s, m) = surface.query_rounded(&(to_object * c), round);
                (c, n, s, rot * m)
            })
            .collect::<Vec<_>>()
    };
    // The hand as spheres (body, centre in the body frame, radius) inside its collision
    // shapes, kept out of the object and above the table by penalty rows.
    let mut cores = cores(hand);
    if !cfg.free_object {
        // Bodies off the pads' chains do not move against a fixed object: their rows are
        // constant (the final check still sees them).
        let moving: Vec<usize> = vars.iter().map(|j| j + 1).collect();
        cores.retain(|(b, _, _)| moving.contains(b));
    }
    let residual = |x: &[f64], round: f64, centring: f64| -> DVector<f64> {
        let (q, object) = unpack(x);
        let poses = kin.poses(q.as_slice());
        let at = pads_at(&q, &object, round);
        let np = 4 * at.len();
        let mut r = DVector::zeros(np + 2 * cores.len() + 6);
        // Centring (the early stages only): the pads' mean toward the object's origin, so
        // that the contacts balance (a thumb opposite the fingers' middle, not beside it).
        let mean = at.iter().map(|a| a.0.coords).sum::<Vector3<f64>>() / at.len() as f64;
        let off = (mean - object.translation.vector) * centring;
        r[np + 2 * cores.len()] = off.x;
        r[np + 2 * cores.len() + 1] = off.y;
        r[np + 2 * cores.len() + 2] = off.z;
        // Opposition (the early stages only): the surface normals at the pads must balance
        // with positive forces, i.e. their convex hull must hold the origin.
        let normals: Vec<Vector3<f64>> = at.iter().map(|a| a.3).collect();
        let gap = min_norm_in_hull(&normals) * centring;
        r[np + 2 * cores.len() + 3] = gap.x;
        r[np + 2 * cores.len() + 4] = gap.y;
        r[np + 2 * cores.len() + 5] = gap.z;
        for (i, (_, n, s, m)) in at.iter().enumerate() {
            r[4 * i] = *s;
            let e = (n + m) * NORMAL_WEIGHT;
            r[4 * i + 1] = e.x;
            r[4 * i + 2] = e.y;
            r[4 * i + 3] = e.z;
        }
        let to_object = object.inverse();
        let floor = cfg.table.map(|t| {
            let up = t.up.normalize();
            (object.rotation * up, object * Point3::from(-up * t.height))
        });
        for (k, (b, c, radius)) in cores.iter().enumerate() {
            let p = poses.bodies[*b] * c;
            let (d, _) = surface.query_rounded(&(to_object * p), round);
            // Within the accepted penetration, a touch is free.
            let slack = 0.5 * PENETRATION_TOLERANCE;
            r[np + 2 * k] = (radius - d - slack).max(0.0);
            if let Some((up, on)) = &floor {
                r[np + 2 * k + 1] = (radius - up.dot(&(p - on)) - slack).max(0.0);
            }
        }
        r
    };
    let clamp = |x: &mut [f64]| {
        for k in 0..nq {
            x[k] = x[k].clamp(lower[k], upper[k]);
        }
    };

    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(cfg.seed);
    let mut found: Vec<Candidate> = Vec::new();
    let (mut converged, mut penetrating) = (0, 0);
    let mut tried = cfg.starts;
    for start in 0..cfg.starts {
        let mut x: Vec<f64> = match start {
            0 => vars.iter().map(|&j| open[j]).collect(),
            1 => (0..nq).map(|k| 0.5 * (lower[k] + upper[k])).collect(),
            _ => (0..nq)
                .map(|k| lower[k] + (upper[k] - lower[k]) * rng.random::<f64>())
                .collect(),
        };
        if cfg.free_object {
            let (q, _) = unpack(&[x.clone(), vec![0.0; 6]].concat());
            let poses = kin.poses(q.as_slice());
            let mean = cfg
                .pads
                .iter()
                .map(|&p| {
                    let pad = &hand.pads[p];
                    (poses.bodies[pad.body] * pad.pose_in_body * pad.shape.centre()).coords
                })
                .sum::<Vector3<f64>>()
                / cfg.pads.len() as f64;
            x.extend_from_slice(mean.as_slice());
            x.extend_from_slice(&[0.0; 3]);
        }
        // Continuation over the edge rounding of a box or cylinder: a round shape first
        // (smooth normals, an easy pinch), then sharper, then the shape itself.
        let stages: &[f64] = if surface.max_rounding() > 0.0 {
            &[1.0, 0.5, 0.25, 0.1, 0.0]
        } else {
            &[0.0, 0.0]
        };
        for (si, frac) in stages.iter().enumerate() {
            let round = frac * surface.max_rounding();
            let iterations = if si + 1 == stages.len() {
                cfg.iterations
            } else {
                cfg.iterations / 3
            };
            let centring = if si + 1 == stages.len() {
                0.0
            } else {
                CENTRING
            };
            least_squares(&mut x, iterations, |x| residual(x, round, centring), &clamp);
        }
        let (q, object_pose) = unpack(&x);
        let c = evaluate_with(hand, &kin, &scene, &object_pose, cfg, &q);
        if c.gap > GAP_TOLERANCE || c.normal_error > NORMAL_TOLERANCE {
            continue;
        }
        converged += 1;
        if c.penetration > PENETRATION_TOLERANCE {
            penetrating += 1;
            continue;
        }
        if found.iter().any(|f| {
            f.q.iter()
                .zip(c.q.iter())
                .all(|(a, b)| (a - b).abs() < SAME)
        }) {
            continue;
        }
        found.push(c);
        if found.iter().filter(|c| c.quality.force_closure).count() >= cfg.enough {
            tried = start + 1;
            break;
        }
    }
    let ranking = |a: &Candidate, b: &Candidate| {
        b.quality
            .force_closure
            .cmp(&a.quality.force_closure)
            .then(b.quality.epsilon.total_cmp(&a.quality.epsilon))
            .then(a.gap.total_cmp(&b.gap))
    };
    found.sort_by(ranking);
    // Local improvement of the best few: a random joint step, back onto the surface, kept
    // when it is still a grasp and its ε is larger (the solve finds contacts, not ε).
    let valid = |c: &Candidate| {
        c.gap <= GAP_TOLERANCE
            && c.normal_error <= NORMAL_TOLERANCE
            && c.penetration <= PENETRATION_TOLERANCE
    };
    for i in 0..found.len().min(cfg.refine_top) {
        for _ in 0..cfg.refine_trials {
            let mut x: Vec<f64> = vars.iter().map(|&j| found[i].q[j]).collect();
            if cfg.free_object {
                let pose = found[i].object_in_palm;
                x.extend_from_slice(pose.translation.vector.as_slice());
                x.extend_from_slice((rot0.inverse() * pose.rotation).scaled_axis().as_slice());
            }
            for v in x.iter_mut().take(nq) {
                *v += REFINE_STEP * (2.0 * rng.random::<f64>() - 1.0);
            }
            clamp(&mut x);
            least_squares(
                &mut x,
                cfg.iterations / 2,
                |x| residual(x, 0.0, 0.0),
                &clamp,
            );
            let (q, object_pose) = unpack(&x);
            let c = evaluate_with(hand, &kin, &scene, &object_pose, cfg, &q);
            if valid(&c) && c.quality.epsilon > found[i].quality.epsilon {
                found[i] = c;
            }
        }
    }
    found.sort_by(ranking);
    let mut distinct: Vec<Candidate> = Vec::with_capacity(found.len());
    for c in found {
        if !distinct.iter().any(|f| {
            f.q.iter()
                .zip(c.q.iter())
                .all(|(a, b)| (a - b).abs() < SAME)
        }) {
            distinct.push(c);
        }
    }
    let found = distinct;
    Ok(SearchReport {
        candidates: found,
        starts: tried,
        converged,
        penetrating,
    })
}

/// A given joint configuration as a grasp of `object` at `object_in_palm`: the contacts of
/// `cfg.pads` (each pad centre projected onto the surface), its gap, normal error,
/// penetration (into the object and `cfg.table`) and quality, as [`search`] scores its
/// candidates. For comparing a pose found elsewhere with what the search finds.
pub fn evaluate(
    hand: &HandModel,
    object: &ObjectShape,
    object_in_palm: &Isometry3<f64>,
    cfg: &SearchConfig,
    q: &DVector<f64>,
) -> Result<Candidate, SearchError> {
    cfg.check(hand)?;
    let kin = Kinematics::new(hand);
    let scene = Scene {
        surface: Surface::new(object),
        colliders: hand_colliders(hand),
    };
    Ok(evaluate_with(hand, &kin, &scene, object_in_palm, cfg, q))
}

fn evaluate_with(
    hand: &HandModel,
    kin: &Kinematics,
    scene: &Scene,
    object_pose: &Isometry3<f64>,
    cfg: &SearchConfig,
    q: &DVector<f64>,
) -> Candidate {
    let surface = &scene.surface;
    let poses = kin.poses(q.as_slice());
    let inv = object_pose.inverse();
    let mut contacts = Vec::new();
    let (mut gap, mut normal_error): (f64, f64) = (0.0, 0.0);
    for &p in &cfg.pads {
        let pad = &hand.pads[p];
        let pose = poses.bodies[pad.body] * pad.pose_in_body;
        let c = pose * pad.shape.centre();
        let n = pose.rotation * Vector3::z();
        let (s, m) = surface.query(&(inv * c));
        let m = object_pose.rotation * m;
        gap = gap.max(s.abs());
        normal_error = normal_error.max((-n.dot(&m)).clamp(-1.0, 1.0).acos());
        contacts.push((c - m * s, -m));
    }
    let local: Vec<Contact> = contacts
        .iter()
        .map(|(p, n)| Contact {
            point: inv * p,
            normal: inv.rotation * n,
        })
        .collect();
    let quality = quality::grasp_quality(&local, cfg.mu, quality::CONE_EDGES, None);
    let penetration = penetration(&poses, scene, object_pose, cfg.table.as_ref());
    Candidate {
        q: q.clone(),
        object_in_palm: *object_pose,
        contacts,
        quality,
        gap,
        normal_error,
        penetration,
    }
}

/// The point of the convex hull of `v` (at most a few vectors) nearest the origin: the
/// least-norm affine combination over every subset, kept where its weights are all ≥ 0.
fn min_norm_in_hull(v: &[Vector3<f64>]) -> Vector3<f64> {
    let n = v.len().min(10);
    let mut best = v[0];
    for mask in 1u32..(1 << n) {
        let idx: Vec<usize> = (0..n).filter(|i| mask >> i & 1 == 1).collect();
        let k = idx.len();
        // min |Σ w_i v_i|² s.t. Σ w_i = 1: the KKT system [G 1; 1ᵀ 0].
        let mut a = DMatrix::zeros(k + 1, k + 1);
        let mut b = DVector::zeros(k + 1);
        for (r, &i) in idx.iter().enumerate() {
            for (c, &j) in idx.iter().enumerate() {
                a[(r, c)] = v[i].dot(&v[j]);
            }
            a[(r, k)] = 1.0;
            a[(k, r)] = 1.0;
        }
        b[k] = 1.0;
        let Some(w) = a.lu().solve(&b) else { continue };
        if (0..k).any(|r| w[r].is_nan() || w[r] < -1e-12) {
            continue;
        }
        let p: Vector3<f64> = idx.iter().enumerate().map(|(r, &i)| v[i] * w[r]).sum();
        if p.norm() < best.norm() {
            best = p;
        }
    }
    best
}

/// Spheres inside every collision shape of the hand: (body, centre in the body frame,
/// radius): a sphere's own; five along a capsule's or cylinder's axis; a box's corners
/// shrunk by its smallest half extent, and its centre, at that radius; up to 24 vertices
/// of a mesh hull and its vertex mean, at radius 0.
fn cores(hand: &HandModel) -> Vec<(usize, Point3<f64>, f64)> {
    use crate::model::Geometry;
    let mut out = Vec::new();
    for (b, body) in hand.bodies.iter().enumerate() {
        for s in &body.shapes {
            let mut push = |p: Point3<f64>, r: f64| out.push((b, s.origin * p, r));
            match &s.geometry {
                Geometry::Sphere { radius } => push(Point3::origin(), *radius),
                Geometry::Capsule {
                    radius,
                    half_length,
                } => {
                    for k in -2..=2 {
                        push(Point3::new(0.0, 0.0, half_length * k as f64 / 2.0), *radius);
                    }
                }
                Geometry::Cylinder {
                    radius,
                    half_length,
                } => {
                    let r = radius.min(*half_length);
                    let l = half_length - r;
                    for k in -2..=2 {
                        push(Point3::new(0.0, 0.0, l * k as f64 / 2.0), r);
                    }
                }
                Geometry::Box { half_extents: h } => {
                    let m = h.min();
                    push(Point3::origin(), m);
                    for i in 0..8 {
                        let sgn = |bit: usize, v: f64| if i & bit != 0 { v - m } else { m - v };
                        push(Point3::new(sgn(1, h.x), sgn(2, h.y), sgn(4, h.z)), m);
                    }
                }
                Geometry::ConvexMesh { vertices, .. } => {
                    let stride = vertices.len().div_ceil(24).max(1);
                    for v in vertices.iter().step_by(stride) {
                        push(*v, 0.0);
                    }
                    let mean = vertices.iter().map(|v| v.coords).sum::<Vector3<f64>>()
                        / vertices.len() as f64;
                    push(Point3::from(mean), 0.0);
                }
            }
        }
    }
    out
}

/// Levenberg–Marquardt on `residual` from `x` (updated in place), each step clamped by
/// `clamp`, with a forward-difference Jacobian; returns the final cost `|r|²`.
fn least_squares(
    x: &mut Vec<f64>,
    iterations: usize,
    residual: impl Fn(&[f64]) -> DVector<f64>,
    clamp: &impl Fn(&mut [f64]),
) -> f64 {
    let nx = x.len();
    let mut r = residual(x);
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    let mut stalled = 0;
    for _ in 0..iterations {
        if cost < 1e-14 || stalled >= 4 {
            break;
        }
        let h = 1e-6;
        let mut jac = DMatrix::zeros(r.len(), nx);
        for k in 0..nx {
            let mut xp = x.clone();
            xp[k] += h;
            jac.set_column(k, &((residual(&xp) - &r) / h));
        }
        let jtj = jac.transpose() * &jac;
        let g = jac.transpose() * &r;
        let mut improved = false;
        for _ in 0..8 {
            let mut a = jtj.clone();
            for k in 0..nx {
                a[(k, k)] += lambda * (jtj[(k, k)] + 1e-9);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&(-&g))) else {
                lambda *= 10.0;
                continue;
            };
            let mut xn: Vec<f64> = x.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
            clamp(&mut xn);
            let rn = residual(&xn);
            let cn = rn.norm_squared();
            if cn < cost {
                // Steps that gain less than a millionth are a stall (a local minimum).
                stalled = if cost - cn < 1e-6 * cost {
                    stalled + 1
                } else {
                    0
                };
                *x = xn;
                r = rn;
                cost = cn;
                lambda = (lambda / 3.0).max(1e-9);
                improved = true;
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    cost
}

/// The deepest any collision shape of the hand enters the object (or the table) at the body
/// poses `poses`, m (0 when none touches it).
fn penetration(
    poses: &crate::model::LinkPoses,
    scene: &Scene,
    object_pose: &Isometry3<f64>,
    table: Option<&Table>,
) -> f64 {
    use crate::convert::iso_to_glam;
    let surface = &scene.surface;
    let obj = iso_to_glam(&(object_pose * surface.offset));
    let mut deepest: f64 = 0.0;
    let floor = table.map(|t| {
        let up = t.up.normalize();
        let n = object_pose.rotation * up;
        let at = object_pose * Point3::from(-up * t.height);
        (
            parry3d::shape::HalfSpace::new(crate::convert::vec_to_glam(&n)),
            iso_to_glam(&Isometry3::translation(at.x, at.y, at.z)),
        )
    });
    for (b, in_body, collider) in &scene.colliders {
        let pose = iso_to_glam(&(poses.bodies[*b] * in_body));
        // Into the table (the half-space below it).
        if let Some((half, at)) = &floor
            && let Ok(Some(c)) = parry3d::query::contact(at, half, &pose, collider.shape(), 0.0)
        {
            deepest = deepest.max(-c.dist as f64);
        }
        match parry3d::query::contact(&pose, collider.shape(), &obj, surface.collider.shape(), 0.0)
        {
            Ok(Some(c)) => deepest = deepest.max(-c.dist as f64),
            Ok(None) => {}
            Err(_) => {
                if parry3d::query::intersection_test(
                    &pose,
                    collider.shape(),
                    &obj,
                    surface.collider.shape(),
                )
                .is_ok_and(|i| i.intersecting)
                {
                    // A shape pair without a contact query (a trimesh against a mesh
                    // hull): intersecting counts as entering.
                    deepest = deepest.max(PENETRATION_TOLERANCE * 2.0);
                }
            }
        }
    }
    deepest
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_point_of_a_hull_of_normals_is_the_origin_only_when_they_oppose() {
        let (x, y) = (Vector3::x(), Vector3::y());
        assert!(min_norm_in_hull(&[x, -x]).norm() < 1e-12);
        // Two fingers and a thumb on adjacent faces do not oppose: (0.5, 0.5, 0) is nearest.
        let p = min_norm_in_hull(&[x, x, y]);
        assert!((p - Vector3::new(0.5, 0.5, 0.0)).norm() < 1e-12, "{p}");
        // Three normals 120° apart hold the origin.
        let t = |a: f64| Vector3::new(a.cos(), a.sin(), 0.0);
        assert!(min_norm_in_hull(&[t(0.0), t(2.1), t(4.2)]).norm() < 1e-2);
    }

    #[test]
    fn the_primitive_surfaces_have_the_analytic_distances_and_normals() {
        let check = |shape: ObjectShape, p: Point3<f64>, d: f64, n: Vector3<f64>| {
            let (s, m) = Surface::new(&shape).query(&p);
            assert!(
                (s - d).abs() < 1e-12 && (m - n).norm() < 1e-12,
                "{shape:?} {p}: {s} {m}"
            );
        };
        let bx = ObjectShape::Box {
            half_extents: Vector3::new(0.01, 0.02, 0.03),
        };
        check(bx.clone(), Point3::new(0.0, 0.0, 0.04), 0.01, Vector3::z());
        check(
            bx.clone(),
            Point3::new(0.008, 0.0, 0.0),
            -0.002,
            Vector3::x(),
        );
        check(bx, Point3::new(0.0, -0.019, 0.0), -0.001, -Vector3::y());
        check(
            ObjectShape::Sphere { radius: 0.03 },
            Point3::new(0.0, 0.04, 0.0),
            0.01,
            Vector3::y(),
        );
        let cyl = ObjectShape::Cylinder {
            radius: 0.02,
            half_height: 0.05,
        };
        check(
            cyl.clone(),
            Point3::new(0.03, 0.0, 0.01),
            0.01,
            Vector3::x(),
        );
        check(
            cyl.clone(),
            Point3::new(0.0, 0.0, -0.06),
            0.01,
            -Vector3::z(),
        );
        check(cyl, Point3::new(0.0, 0.015, 0.0), -0.005, Vector3::y());
        check(
            ObjectShape::Capsule {
                radius: 0.01,
                half_height: 0.02,
            },
            Point3::new(0.0, 0.0, 0.04),
            0.01,
            Vector3::z(),
        );
        // A mesh cube through Parry agrees with the box (f32: to 1e-6).
        let pts: Vec<Point3<f64>> = (0..8)
            .map(|i| {
                let s = |b| if i & b != 0 { 0.02 } else { -0.02 };
                Point3::new(s(1), s(2), s(4))
            })
            .collect();
        let mesh = Surface::new(&ObjectShape::ConvexMesh { points: pts });
        for (p, d, n) in [
            (Point3::new(0.0, 0.0, 0.03), 0.01, Vector3::z()),
            (Point3::new(0.015, 0.0, 0.0), -0.005, Vector3::x()),
        ] {
            let (s, m) = mesh.query(&p);
            assert!(
                (s - d).abs() < 1e-6 && (m - n).norm() < 1e-5,
                "{p}: {s} {m}"
            );
        }
    }
}
