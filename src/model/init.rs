//! What `tactile-grasp hand init URDF` proposes for a hand it has never seen: the chains,
//! a pad on each fingertip's collision surface facing the way the finger closes, actuator
//! gains and torque caps from the URDF's limits, and an `open` pose, written as a commented
//! `hand.toml` that loads as it is.
//!
//! The fingertip of a chain is the collision shape of a leaf body (a body no joint hangs
//! from) farthest from the body's joint. Its pad faces the direction in which the nearest
//! revolute joint that moves it sideways moves it when closing (toward its limit of larger
//! magnitude, the flexion side of a finger), and is fitted to the shape: a cap on a sphere
//! or a capsule end, a cylinder patch on a capsule or cylinder side, a flat patch on a box
//! face, a sphere cap fitted to a mesh's hull where the hull is round there (a flat patch
//! where it is not). A pad is named after the finger its link's name says (`thumb`,
//! `index`, `middle`, `ring`, `little`, `pinky`, or as a word of it `th`, `ff`/`if`, `mf`,
//! `rf`, `lf`) when that is unique, else after the link.

use super::{
    ActuatorConfig, ActuatorOverride, Geometry, HandDescription, HandModel, JointKind, Kinematics,
    ModelError, Origin, PadDescription, PadShape, TaxelGrid,
};
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The joint error at which a revolute servo reaches its torque cap, rad: gains are
/// `stiffness = effort / 0.35` (the Allegro's 0.7 N·m over 2 N·m/rad).
pub const SERVO_SPAN: f64 = 0.35;

/// The same for a prismatic joint, m (`stiffness = effort / 0.01`).
pub const SERVO_SPAN_PRISMATIC: f64 = 0.01;

/// Velocity gain over position gain, s (`damping = 0.025 stiffness`).
pub const DAMPING_RATIO: f64 = 0.025;

/// Half opening angle of a proposed sphere cap or cylinder patch, rad (0.6).
pub const PAD_HALF_ANGLE: f64 = 0.6;

/// One chain of the hand, palm to fingertip.
#[derive(Clone, Debug)]
pub struct ChainProposal {
    /// The actuated joints from the palm, root first.
    pub joints: Vec<String>,
    /// The URDF link of the fingertip shape (`None`: the chain has no collision geometry).
    pub tip_link: Option<String>,
    /// The pad proposed on it, if one could be placed.
    pub pad: Option<PadDescription>,
    /// How the pad was placed, or why none was (one line, for a comment).
    pub note: String,
}

/// A `hand.toml` proposed for a URDF.
#[derive(Clone, Debug)]
pub struct HandProposal {
    /// The robot name in the URDF.
    pub robot: String,
    /// The URDF.
    pub urdf: PathBuf,
    /// ROS package folders the URDF's meshes were found with.
    pub packages: BTreeMap<String, PathBuf>,
    /// Chains, in the order of their leaf bodies.
    pub chains: Vec<ChainProposal>,
    /// Actuator gains (global, and per joint where the effort differs).
    pub actuator: ActuatorConfig,
    /// Effort limit of each joint as loaded (N·m or N), by name, in joint order.
    pub efforts: Vec<(String, f64)>,
    /// `open`: joints whose 0 lies outside their limits, at the nearest limit.
    pub open: BTreeMap<String, f64>,
    /// The loader's warnings.
    pub warnings: Vec<String>,
    /// The robot file's format (an MJCF's actuators set their joints' gains).
    pub format: super::ModelFormat,
}

/// Proposes a hand description for `urdf`: loads it without pads, picks the fingertips and
/// fits a pad to each, checks that the proposal loads (each pad within
/// [`super::SENSING_DEPTH`] of its link's surface) and returns it.
pub fn propose(
    urdf: &Path,
    packages: &BTreeMap<String, PathBuf>,
) -> Result<HandProposal, ModelError> {
    let mut desc = HandDescription::for_urdf(urdf, packages.clone(), Vec::new());
    let model = HandModel::from_description(&desc)?;
    if model.joints.is_empty() {
        return Err(ModelError::invalid(
            urdf,
            "<robot>",
            "expected at least one actuated (revolute, continuous or prismatic) joint",
        ));
    }
    let open = &model.poses["open"];
    let kin = Kinematics::new(&model);
    let at_open = kin.poses(open.as_slice());

    let mut chains = Vec::new();
    for leaf in
        (1..model.bodies.len()).filter(|&b| !model.joints.iter().any(|j| j.parent_body == b))
    {
        let joints = model.chain(leaf);
        let names = joints
            .iter()
            .map(|&j| model.joints[j].name.clone())
            .collect();
        // The leaf body, or the nearest ancestor with collision shapes.
        let mut body = leaf;
        while model.bodies[body].shapes.is_empty() && body != 0 {
            body = model.bodies[body].parent.unwrap_or(0);
        }
        if body == 0 {
            chains.push(ChainProposal {
                joints: names,
                tip_link: None,
                pad: None,
                note: "no collision geometry on this chain: no pad".into(),
            });
            continue;
        }
        let shapes = &model.bodies[body].shapes;
        let (si, shape) = shapes
            .iter()
            .enumerate()
            .max_by(|a, b| {
                centre_in_body(a.1)
                    .coords
                    .norm()
                    .total_cmp(&centre_in_body(b.1).coords.norm())
            })
            .expect("non-empty");
        let link = shape.link.clone();
        let centre = at_open.bodies[body] * centre_in_body(shape);
        let Some((joint, closing)) = closing_direction(&model, &kin, &at_open, body, &centre)
        else {
            chains.push(ChainProposal {
                joints: names,
                tip_link: Some(link),
                pad: None,
                note: "no revolute joint moves this fingertip sideways: no pad".into(),
            });
            continue;
        };
        // The closing direction in the shape's frame.
        let shape_pose = at_open.bodies[body] * shape.origin;
        let d = shape_pose.rotation.inverse() * closing;
        let Some((pad_in_shape, pad_shape, how)) = fit_pad(&shape.geometry, &d) else {
            chains.push(ChainProposal {
                joints: names,
                tip_link: Some(link),
                pad: None,
                note: format!("collision shape #{si} of the body gave no pad surface"),
            });
            continue;
        };
        let offset = model.links[&link].offset;
        let in_link = offset.inverse() * shape.origin * pad_in_shape;
        let (r, p, y) = in_link.rotation.euler_angles();
        let pad = PadDescription {
            name: link.clone(),
            link: link.clone(),
            shape: pad_shape,
            origin: Origin {
                xyz: rounded(in_link.translation.vector.into(), 1e-6),
                rpy: rounded([r, p, y], 1e-7),
            },
            taxels: TaxelGrid::default(),
        };
        chains.push(ChainProposal {
            joints: names,
            tip_link: Some(link),
            pad: Some(pad),
            note: format!(
                "{how}; z faces the way '{}' closes the finger",
                model.joints[joint].name
            ),
        });
    }

    name_by_finger(&mut chains);

    // The proposal must load: a pad the loader refuses is dropped with a note, one at a
    // time (the loader names the first it refuses).
    loop {
        desc.pads = chains.iter().filter_map(|c| c.pad.clone()).collect();
        let Err(e) = HandModel::from_description(&desc) else {
            break;
        };
        let msg = e.to_string();
        let Some(c) = chains.iter_mut().find(|c| {
            c.pad
                .as_ref()
                .is_some_and(|p| msg.contains(&format!("('{}')", p.name)))
        }) else {
            return Err(e);
        };
        c.note = format!("the fitted pad did not load ({msg}): no pad");
        c.pad = None;
    }

    let efforts: Vec<(String, f64)> = model
        .joints
        .iter()
        .map(|j| (j.name.clone(), j.effort))
        .collect();
    let actuator = gains(&model);
    let open_named = model
        .joints
        .iter()
        .zip(open.iter())
        .filter(|(_, q)| **q != 0.0)
        .map(|(j, q)| (j.name.clone(), *q))
        .collect();
    Ok(HandProposal {
        robot: model.name.clone(),
        urdf: urdf.to_path_buf(),
        packages: packages.clone(),
        chains,
        actuator,
        efforts,
        open: open_named,
        warnings: model.warnings.clone(),
        format: model.format,
    })
}

/// The finger words a pad is named after when its link's name holds exactly one of them.
const FINGERS: [&str; 6] = ["thumb", "index", "middle", "ring", "little", "pinky"];

/// Finger abbreviations, matched as whole words of a link's name (`if_ds` → `index`): the
/// Shadow and LEAP conventions (`ff`, first finger, is the index).
const FINGER_ABBREVIATIONS: [(&str, &str); 6] = [
    ("th", "thumb"),
    ("ff", "index"),
    ("if", "index"),
    ("mf", "middle"),
    ("rf", "ring"),
    ("lf", "little"),
];

/// Renames each pad after the finger its link's name says (`right_hand_thumb_2_link` →
/// `thumb`) where that name is unique among the pads; the others keep the link's name.
fn name_by_finger(chains: &mut [ChainProposal]) {
    let word = |link: &str| {
        let l = link.to_ascii_lowercase();
        let mut hits: Vec<&str> = FINGERS.iter().copied().filter(|f| l.contains(f)).collect();
        for token in l.split(|c: char| !c.is_ascii_alphanumeric()) {
            for (short, finger) in FINGER_ABBREVIATIONS {
                if token == short && !hits.contains(&finger) {
                    hits.push(finger);
                }
            }
        }
        (hits.len() == 1).then(|| hits[0].to_string())
    };
    let words: Vec<Option<String>> = chains
        .iter()
        .map(|c| c.pad.as_ref().and_then(|p| word(&p.link)))
        .collect();
    for (c, w) in chains.iter_mut().zip(&words) {
        if let (Some(p), Some(w)) = (c.pad.as_mut(), w)
            && words.iter().filter(|x| x.as_ref() == Some(w)).count() == 1
        {
            p.name = w.clone();
        }
    }
}

/// The centre of a collision shape in its body frame (a mesh hull's vertex mean).
fn centre_in_body(s: &super::CollisionShape) -> Point3<f64> {
    let local = match &s.geometry {
        Geometry::ConvexMesh { vertices, .. } => Point3::from(
            vertices.iter().map(|v| v.coords).sum::<Vector3<f64>>() / vertices.len() as f64,
        ),
        _ => Point3::origin(),
    };
    s.origin * local
}

/// The palm-frame direction in which closing the chain moves `point` of `body`: the
/// nearest revolute joint (distal first) that moves it by at least 1 mm per radian, turned
/// toward its limit of larger magnitude. Returns the joint and the unit direction.
fn closing_direction(
    model: &HandModel,
    kin: &Kinematics,
    poses: &super::LinkPoses,
    body: usize,
    point: &Point3<f64>,
) -> Option<(usize, Vector3<f64>)> {
    for &j in model.chain(body).iter().rev() {
        let joint = &model.joints[j];
        if joint.kind != JointKind::Revolute {
            continue;
        }
        let (a, o) = kin.joint_axis_origin(poses, j);
        let v = a.cross(&(point - o));
        if v.norm() < 1e-3 {
            continue;
        }
        let sign = if joint.upper.abs() >= joint.lower.abs() {
            1.0
        } else {
            -1.0
        };
        return Some((j, v.normalize() * sign));
    }
    None
}

/// A rotation taking +z to `n` (unit), and +x to the component of `x_hint` normal to it
/// where that is not degenerate.
fn frame_facing(n: &Vector3<f64>, x_hint: &Vector3<f64>) -> UnitQuaternion<f64> {
    let z = n.normalize();
    let mut x = x_hint - z * z.dot(x_hint);
    if x.norm() < 1e-6 {
        x = if z.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        x -= z * z.dot(&x);
    }
    let x = x.normalize();
    let y = z.cross(&x);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[x, y, z]))
}

/// Fits a pad to `g` (its own frame) on the side facing `d` (unit, same frame): the pad
/// frame in the shape frame, the pad shape, and how it was fitted.
fn fit_pad(g: &Geometry, d: &Vector3<f64>) -> Option<(Isometry3<f64>, PadShape, String)> {
    let d = d.normalize();
    let cap = |centre: Point3<f64>, n: Vector3<f64>, radius: f64| {
        (
            Isometry3::from_parts(
                Translation3::from(centre.coords),
                frame_facing(&n, &Vector3::z()),
            ),
            PadShape::SphereCap {
                radius,
                half_angle: PAD_HALF_ANGLE,
            },
        )
    };
    // A patch around the shape's z axis (a cylinder or capsule side) facing d.
    let side = |radius: f64, half_length: f64| {
        let u = Vector3::new(d.x, d.y, 0.0);
        let u = if u.norm() < 1e-9 {
            Vector3::x()
        } else {
            u.normalize()
        };
        let y = u.cross(&Vector3::z());
        let rot = Rotation3::from_basis_unchecked(&[Vector3::z(), y, u]);
        (
            Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_rotation_matrix(&rot),
            ),
            PadShape::CylinderPatch {
                radius,
                length: 2.0 * half_length * 0.9,
                half_angle: PAD_HALF_ANGLE,
            },
        )
    };
    match g {
        Geometry::Sphere { radius } => {
            let (p, s) = cap(Point3::origin(), d, *radius);
            Some((
                p,
                s,
                format!("a cap on the {:.1} mm <sphere>", radius * 1e3),
            ))
        }
        Geometry::Capsule {
            radius,
            half_length,
        } => {
            if d.z.abs() > 0.7 {
                let (p, s) = cap(
                    Point3::new(0.0, 0.0, half_length * d.z.signum()),
                    d,
                    *radius,
                );
                Some((
                    p,
                    s,
                    format!("a cap on the end of the {:.1} mm <capsule>", radius * 1e3),
                ))
            } else {
                let (p, s) = side(*radius, *half_length);
                Some((
                    p,
                    s,
                    format!(
                        "a patch on the side of the {:.1} mm <capsule>",
                        radius * 1e3
                    ),
                ))
            }
        }
        Geometry::Cylinder {
            radius,
            half_length,
        } => {
            if d.z.abs() > 0.7 {
                let n = Vector3::z() * d.z.signum();
                let p = Isometry3::from_parts(
                    Translation3::from(n * *half_length),
                    frame_facing(&n, &Vector3::x()),
                );
                let size = 1.2 * radius;
                Some((
                    p,
                    PadShape::Flat { size: [size, size] },
                    format!(
                        "a flat patch on the end of the {:.1} mm <cylinder>",
                        radius * 1e3
                    ),
                ))
            } else {
                let (p, s) = side(*radius, *half_length);
                Some((
                    p,
                    s,
                    format!(
                        "a patch on the side of the {:.1} mm <cylinder>",
                        radius * 1e3
                    ),
                ))
            }
        }
        Geometry::Box { half_extents: h } => {
            let k = (0..3)
                .max_by(|&a, &b| d[a].abs().total_cmp(&d[b].abs()))
                .expect("three axes");
            let n = Vector3::ith(k, d[k].signum());
            let (a, b) = ((k + 1) % 3, (k + 2) % 3);
            let p = Isometry3::from_parts(
                Translation3::from(n * h[k]),
                frame_facing(&n, &Vector3::ith(a, 1.0)),
            );
            Some((
                p,
                PadShape::Flat {
                    size: [1.8 * h[a], 1.8 * h[b]],
                },
                "a flat patch on the <box> face".to_string(),
            ))
        }
        Geometry::ConvexMesh {
            vertices,
            triangles,
            source,
        } => {
            let file = source
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default();
            fit_hull(g, vertices, triangles, &d, &file)
        }
    }
}

/// The pad on a mesh hull: where the ray from the vertex mean along `d` leaves the hull; a
/// sphere cap fitted (least squares) to the hull vertices within 10 mm of that point when
/// they lie on a sphere of 4 to 40 mm within 0.3 mm RMS (facing `d` where that point of the
/// sphere is on the hull, else the hit point), else a flat patch on the face hit.
fn fit_hull(
    g: &Geometry,
    vertices: &[Point3<f64>],
    triangles: &[[u32; 3]],
    d: &Vector3<f64>,
    file: &str,
) -> Option<(Isometry3<f64>, PadShape, String)> {
    let c = Point3::from(
        vertices.iter().map(|v| v.coords).sum::<Vector3<f64>>() / vertices.len() as f64,
    );
    let mut best: Option<(f64, Vector3<f64>)> = None;
    for t in triangles {
        let [a, b, e] = t.map(|i| vertices[i as usize]);
        let n = (b - a).cross(&(e - a));
        if n.norm() < 1e-12 {
            continue;
        }
        let n = n.normalize();
        let nd = n.dot(d);
        if nd <= 1e-9 {
            continue;
        }
        let s = n.dot(&(a - c)) / nd;
        if s >= 0.0 && best.is_none_or(|(b, _)| s < b) {
            best = Some((s, n));
        }
    }
    let (s, face_normal) = best?;
    let hit = c + d * s;
    let near: Vec<Point3<f64>> = vertices
        .iter()
        .copied()
        .filter(|v| (v - hit).norm() < 0.010)
        .collect();
    if let Some((centre, radius, rms)) = fit_sphere(&near) {
        let n = hit - centre;
        if (0.004..=0.040).contains(&radius)
            && rms < 3e-4
            && n.norm() > 1e-6
            && n.normalize().dot(d) > 0.85
        {
            // Facing `d` itself where the fitted sphere meets the hull that way.
            let n = if g.surface_distance(&(centre + d * radius)) < 5e-4 {
                Some(*d)
            } else if g.surface_distance(&(centre + n.normalize() * radius)) < 5e-4 {
                Some(n.normalize())
            } else {
                None
            };
            if let Some(n) = n {
                let p = Isometry3::from_parts(
                    Translation3::from(centre.coords),
                    frame_facing(&n, &Vector3::z()),
                );
                return Some((
                    p,
                    PadShape::SphereCap {
                        radius,
                        half_angle: PAD_HALF_ANGLE.min((0.010 / radius).asin()),
                    },
                    format!(
                        "a {:.1} mm cap fitted to the hull of {file} ({:.2} mm RMS)",
                        radius * 1e3,
                        rms * 1e3
                    ),
                ));
            }
        }
    }
    // A flat patch over the hull's flat face around the hit point (its vertices within
    // 1.5 mm of the face's plane), centred on it, 4 to 40 mm a side: a contact on the
    // face is a pad contact wherever on the face it is.
    let rot = frame_facing(&face_normal, &Vector3::z());
    let (x, y) = (rot * Vector3::x(), rot * Vector3::y());
    let flat: Vec<&Point3<f64>> = vertices
        .iter()
        .filter(|v| face_normal.dot(&(*v - hit)).abs() < 0.0015)
        .collect();
    let span = |axis: &Vector3<f64>| {
        let (lo, hi) = flat.iter().fold((0.0f64, 0.0f64), |(lo, hi), v| {
            let t = axis.dot(&(*v - hit));
            (lo.min(t), hi.max(t))
        });
        let size = (hi - lo).clamp(0.004, 0.040);
        ((lo + hi) * 0.5, size)
    };
    let ((cx, sx), (cy, sy)) = (span(&x), span(&y));
    let centre = hit + x * cx + y * cy;
    Some((
        Isometry3::from_parts(Translation3::from(centre.coords), rot),
        PadShape::Flat { size: [sx, sy] },
        format!("a flat patch on the flat face of the hull of {file}"),
    ))
}

/// Least-squares sphere through points (`|p|² = 2 c·p + k`): centre, radius and RMS
/// distance of the points to it; `None` for fewer than 4 points or a degenerate fit.
fn fit_sphere(points: &[Point3<f64>]) -> Option<(Point3<f64>, f64, f64)> {
    if points.len() < 4 {
        return None;
    }
    let o =
        Point3::from(points.iter().map(|v| v.coords).sum::<Vector3<f64>>() / points.len() as f64);
    let a = nalgebra::DMatrix::from_fn(points.len(), 4, |i, j| {
        let p = points[i] - o;
        if j < 3 { 2.0 * p[j] } else { 1.0 }
    });
    let b = nalgebra::DVector::from_fn(points.len(), |i, _| (points[i] - o).norm_squared());
    let svd = a.svd(true, true);
    let s = &svd.singular_values;
    if s.min() < 1e-9 * s.max().max(1e-30) {
        return None;
    }
    let x = svd.solve(&b, 1e-15).ok()?;
    let c = Vector3::new(x[0], x[1], x[2]);
    let r2 = x[3] + c.norm_squared();
    if r2 <= 0.0 {
        return None;
    }
    let r = r2.sqrt();
    let centre = o + c;
    let rms = (points
        .iter()
        .map(|p| ((p - centre).norm() - r).powi(2))
        .sum::<f64>()
        / points.len() as f64)
        .sqrt();
    Some((centre, r, rms))
}

/// Servo gains: `effort / SERVO_SPAN` (prismatic: `/ SERVO_SPAN_PRISMATIC`), damping
/// `DAMPING_RATIO` of it; the most common revolute value is the default, the others are
/// per-joint overrides (torque caps stay each joint's effort, the loader's default).
fn gains(model: &HandModel) -> ActuatorConfig {
    let stiffness = |j: &super::Joint| match j.kind {
        JointKind::Revolute => j.effort / SERVO_SPAN,
        JointKind::Prismatic => j.effort / SERVO_SPAN_PRISMATIC,
    };
    let mut counts: BTreeMap<u64, usize> = BTreeMap::new();
    for j in &model.joints {
        *counts.entry(round_sig(stiffness(j)).to_bits()).or_default() += 1;
    }
    let common = counts
        .iter()
        .max_by_key(|(_, n)| **n)
        .map(|(k, _)| f64::from_bits(*k))
        .unwrap_or(2.0);
    let mut joints = BTreeMap::new();
    for j in &model.joints {
        let k = round_sig(stiffness(j));
        if k != common {
            joints.insert(
                j.name.clone(),
                ActuatorOverride {
                    stiffness: Some(k),
                    damping: Some(round_sig(k * DAMPING_RATIO)),
                    max_torque: None,
                },
            );
        }
    }
    ActuatorConfig {
        stiffness: common,
        damping: round_sig(common * DAMPING_RATIO),
        max_torque: None,
        joints,
    }
}

/// Rounds to 3 significant digits.
fn round_sig(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let e = 10f64.powi(2 - v.abs().log10().floor() as i32);
    (v * e).round() / e
}

fn rounded(v: [f64; 3], step: f64) -> [f64; 3] {
    v.map(|x| round_to(x, step))
}

/// A TOML key: bare when it can be, quoted otherwise.
pub fn toml_key(k: &str) -> String {
    if !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        k.to_string()
    } else {
        format!("{:?}", k)
    }
}

/// A TOML float with at most 7 decimals, trailing zeros trimmed (`-0` as `0.0`).
fn num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let s = format!("{v:.7}");
    let s = s.trim_end_matches('0');
    let s = if s.ends_with('.') {
        format!("{s}0")
    } else {
        s.to_string()
    };
    if s == "-0.0" { "0.0".into() } else { s }
}

fn arr(v: [f64; 3]) -> String {
    format!("[{}, {}, {}]", num(v[0]), num(v[1]), num(v[2]))
}

impl HandProposal {
    /// The commented `hand.toml` text, with the URDF path written relative to `dir` (the
    /// folder the file will be written to) where it can be.
    pub fn to_toml(&self, dir: &Path) -> String {
        let rel = |p: &Path| relative(p, dir).display().to_string();
        let mut o = String::new();
        let pads: Vec<&PadDescription> =
            self.chains.iter().filter_map(|c| c.pad.as_ref()).collect();
        o += &format!(
            "# hand.toml for '{}', proposed by `tactile-grasp hand init` from {}.\n",
            self.robot,
            self.urdf
                .file_name()
                .map(|f| f.to_string_lossy())
                .unwrap_or_default()
        );
        o += "# Every value below is a proposal: check the pads with `tactile-grasp hand check` on\n";
        o += "# this file, rename them, and find a grasp pose with `tactile-grasp hand grasp`.\n";
        for w in &self.warnings {
            let w = super::one_line(w);
            let short: String = w.chars().take(160).collect();
            let more = if short.len() < w.len() { " ..." } else { "" };
            o += &format!("# loader: {short}{more}\n");
        }
        let mjcf = self.format == super::ModelFormat::Mjcf;
        let key = if mjcf { "mjcf" } else { "urdf" };
        o += &format!("{key} = {:?}\n", rel(&self.urdf));
        o += "# kg/m³, for links without <inertial> (their mass comes from their collision shapes)\n";
        o += &format!("density = {}\n", num(super::hand::DEFAULT_DENSITY));
        if !self.packages.is_empty() {
            o += "\n[packages]              # ROS packages for package:// mesh paths\n";
            for (k, v) in &self.packages {
                o += &format!("{} = {:?}\n", toml_key(k), rel(v));
            }
        }
        let jd = super::JointDefaults::default();
        o += "\n[joint_defaults]        # where the URDF says effort=\"0\", velocity=\"0\" or has no <limit>\n";
        o += &format!("effort = {}                # N·m\n", num(jd.effort));
        o += &format!("velocity = {}              # rad/s\n", num(jd.velocity));
        o += "\n[actuator]\n";
        if mjcf {
            o += "# The MJCF's position actuators set the gains of the joints they drive (kp, kv plus\n# the joint's damping, forcerange as the torque cap); [actuator.joints.NAME] overrides\n# them. These defaults serve the joints without one.\n";
        }
        o += &format!(
            "# Position servos, stiffness = effort / {SERVO_SPAN} rad (the torque cap, each joint's effort,\n# is reached {SERVO_SPAN} rad off target), damping = {DAMPING_RATIO} s x stiffness.\n"
        );
        o += &format!(
            "stiffness = {}          # N·m/rad\n",
            num(self.actuator.stiffness)
        );
        o += &format!(
            "damping = {}            # N·m·s/rad\n",
            num(self.actuator.damping)
        );
        for (j, ov) in self.actuator.joints.iter().filter(|_| !mjcf) {
            let effort = self
                .efforts
                .iter()
                .find(|(n, _)| n == j)
                .map(|(_, e)| *e)
                .unwrap_or(f64::NAN);
            o += &format!(
                "[actuator.joints.{}]   # effort {} in the URDF\n",
                toml_key(j),
                num(effort)
            );
            if let Some(k) = ov.stiffness {
                o += &format!("stiffness = {}\n", num(k));
            }
            if let Some(c) = ov.damping {
                o += &format!("damping = {}\n", num(c));
            }
        }
        o += "\n# Chains, palm to fingertip (from the URDF):\n";
        for c in &self.chains {
            o += &format!(
                "#   {} -> {}\n",
                c.joints.join(" -> "),
                c.tip_link.as_deref().unwrap_or("(no collision geometry)")
            );
        }
        for c in &self.chains {
            o += "\n";
            match &c.pad {
                None => {
                    o += &format!(
                        "# No pad on the chain ending at {}: {}.\n",
                        c.tip_link.as_deref().unwrap_or("?"),
                        c.note
                    );
                }
                Some(p) => {
                    o += &format!("# {}.\n", c.note);
                    o += "[[pads]]\n";
                    o += &format!("name = {:?}\n", p.name);
                    o += &format!("link = {:?}\n", p.link);
                    o += &format!("shape = {}\n", shape_toml(&p.shape));
                    o += &format!(
                        "origin = {{ xyz = {}, rpy = {} }}   # pad frame in the link frame, z outward\n",
                        arr(p.origin.xyz),
                        arr(p.origin.rpy)
                    );
                }
            }
        }
        if pads.is_empty() {
            o += "\n# No pad could be placed: add [[pads]] by hand (see the README's hand.toml section).\n";
        }
        o += "\n[poses.open]             # joints not named are 0\n";
        for (j, v) in &self.open {
            o += &format!(
                "{} = {}   # 0 is outside its limits: the nearest limit\n",
                toml_key(j),
                num(*v)
            );
        }
        o
    }
}

fn shape_toml(s: &PadShape) -> String {
    match *s {
        PadShape::SphereCap { radius, half_angle } => format!(
            "{{ type = \"sphere_cap\", radius = {}, half_angle = {} }}",
            num(round_to(radius, 1e-5)),
            num(round_to(half_angle, 1e-3))
        ),
        PadShape::CylinderPatch {
            radius,
            length,
            half_angle,
        } => format!(
            "{{ type = \"cylinder_patch\", radius = {}, length = {}, half_angle = {} }}",
            num(round_to(radius, 1e-5)),
            num(round_to(length, 1e-5)),
            num(round_to(half_angle, 1e-3))
        ),
        PadShape::Flat { size } => format!(
            "{{ type = \"flat\", size = [{}, {}] }}",
            num(round_to(size[0], 1e-5)),
            num(round_to(size[1], 1e-5))
        ),
    }
}

/// `v` to a multiple of `step` (−0 as 0).
fn round_to(v: f64, step: f64) -> f64 {
    (v / step).round() * step + 0.0
}

/// `path` relative to `dir` when both are under a common ancestor, else `path` as given.
fn relative(path: &Path, dir: &Path) -> PathBuf {
    let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let (p, d) = (abs(path), abs(dir));
    let pc: Vec<_> = p.components().collect();
    let dc: Vec<_> = d.components().collect();
    let common = pc.iter().zip(&dc).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return path.to_path_buf();
    }
    let mut out = PathBuf::new();
    for _ in common..dc.len() {
        out.push("..");
    }
    for c in &pc[common..] {
        out.push(c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sphere_fit_recovers_the_centre_and_radius_of_points_on_a_cap() {
        let c = Point3::new(0.01, -0.02, 0.005);
        let pts: Vec<Point3<f64>> = (0..40)
            .map(|i| {
                let (t, p) = (0.05 * i as f64, 0.7 * (i % 7) as f64);
                c + 0.012 * Vector3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
            })
            .collect();
        let (centre, r, rms) = fit_sphere(&pts).unwrap();
        assert!((centre - c).norm() < 1e-9 && (r - 0.012).abs() < 1e-9 && rms < 1e-9);
        // Coplanar points have no sphere.
        let flat: Vec<Point3<f64>> = (0..10)
            .map(|i| Point3::new(i as f64 * 1e-3, (i * i) as f64 * 1e-4, 0.0))
            .collect();
        assert!(fit_sphere(&flat).is_none());
    }

    #[test]
    fn a_frame_facing_a_direction_maps_z_onto_it() {
        for n in [Vector3::z(), -Vector3::z(), Vector3::new(0.3, -0.4, 0.5)] {
            let q = frame_facing(&n, &Vector3::z());
            assert!((q * Vector3::z() - n.normalize()).norm() < 1e-12);
        }
    }
}
