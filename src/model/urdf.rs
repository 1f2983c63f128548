//! URDF → reduced kinematic tree.

use super::error::one_line;
use super::hand::rpy_isometry;
use super::inertia::{self, Inertial};
use super::mesh;
use super::{
    Actuator, Body, CollisionShape, Geometry, HandDescription, HandModel, Joint, JointKind,
    LinkFrame, ModelError, Pad, Visual, VisualGeometry,
};
use nalgebra::{DVector, Isometry3, Matrix3, Unit, Vector3};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Below this mass a link's non-positive-semi-definite inertia is taken for a stand-in link
/// and recomputed from its geometry (with a warning) instead of refused, kg.
const LIGHT_LINK: f64 = 0.01;

/// The mass given to a moving link with neither an `<inertial>` nor collision geometry, kg
/// (1 g), ...
const MASS_FLOOR: f64 = 1e-3;

/// ... and its inertia, kg m² (4e-8: a 1 g ball of 1 cm radius).
const INERTIA_FLOOR: f64 = 4e-8;

pub(super) fn build(desc: &HandDescription) -> Result<HandModel, ModelError> {
    let path = desc.urdf.as_path();
    let text = crate::validate::read_text_capped(path).map_err(|source| ModelError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut warnings = Vec::new();
    // An MJCF file arrives as the URDF robot it describes, with its actuators' gains.
    let format = if super::mjcf::is_mjcf(&text) {
        super::ModelFormat::Mjcf
    } else {
        super::ModelFormat::Urdf
    };
    let (robot, model_gains) = if format == super::ModelFormat::Mjcf {
        let imported = super::mjcf::import(&text, path)?;
        warnings.extend(imported.warnings);
        (imported.robot, imported.gains)
    } else {
        check_finite_attributes(&text, path)?;
        let text = tolerate(&text, path, &mut warnings);
        let robot = urdf_rs::read_from_string(&text).map_err(|e| ModelError::UrdfSyntax {
            path: path.to_path_buf(),
            msg: syntax_message(&text, &e.to_string()),
        })?;
        (robot, BTreeMap::new())
    };
    let tree = Tree::new(&robot, path)?;
    check_magnitudes(&robot, path)?;
    let no_collision: Vec<&str> = robot
        .links
        .iter()
        .filter(|l| l.collision.is_empty())
        .map(|l| l.name.as_str())
        .collect();
    if !no_collision.is_empty() {
        warnings.push(format!(
            "{}: {} link(s) have no <collision> geometry (nothing of them touches anything): {}",
            path.display(),
            no_collision.len(),
            no_collision.join(", ")
        ));
    }

    // Per-link collision shapes and mass properties, in the link frame.
    let mut link_shapes: HashMap<&str, Vec<(Isometry3<f64>, Geometry)>> = HashMap::new();
    // Per-link visuals, in the link frame.
    let mut link_visuals: HashMap<&str, Vec<Visual>> = HashMap::new();
    let mut link_inertial: HashMap<&str, Inertial> = HashMap::new();
    let mut computed_inertial = Vec::new();
    let mut degenerate_inertial = Vec::new();
    let mut balanced_inertial: Vec<String> = Vec::new();
    let mut zero_size: Vec<String> = Vec::new();
    let mut reshaped_inertial: Vec<String> = Vec::new();
    let mut clipped_inertial: Vec<String> = Vec::new();
    let mut floored: Vec<String> = Vec::new();
    let mut as_fixed: Vec<String> = Vec::new();
    let mut below_floor: Vec<String> = Vec::new();
    for link in &robot.links {
        let el = format!("link '{}'", link.name);
        let mut shapes = Vec::new();
        for (ci, c) in link.collision.iter().enumerate() {
            let origin = rpy_isometry(c.origin.xyz.0, c.origin.rpy.0);
            let el = format!("{el} <collision> #{ci}");
            // A primitive of size exactly 0 touches nothing: skipped, as ROS tools do.
            let zero = match &c.geometry {
                urdf_rs::Geometry::Box { size } => size.0.contains(&0.0),
                urdf_rs::Geometry::Sphere { radius } => *radius == 0.0,
                urdf_rs::Geometry::Cylinder { radius, length }
                | urdf_rs::Geometry::Capsule { radius, length } => *radius == 0.0 || *length == 0.0,
                urdf_rs::Geometry::Mesh { .. } => false,
            };
            if zero {
                zero_size.push(el.clone());
                continue;
            }
            match (&c.geometry, desc.decompose_meshes) {
                (urdf_rs::Geometry::Mesh { filename, scale }, true) => {
                    for g in decomposed(filename, scale.as_ref(), path, &desc.packages, &el)? {
                        shapes.push((origin, g));
                    }
                }
                (g, _) => shapes.push((origin, geometry(g, path, &desc.packages, &el)?)),
            }
        }
        let mut visuals = Vec::new();
        for (vi, v) in link.visual.iter().enumerate() {
            let origin = rpy_isometry(v.origin.xyz.0, v.origin.rpy.0);
            // A material by name only refers to one of the robot's.
            let rgba = v.material.as_ref().and_then(|m| {
                m.color
                    .as_ref()
                    .or_else(|| {
                        robot
                            .materials
                            .iter()
                            .find(|g| g.name == m.name)
                            .and_then(|g| g.color.as_ref())
                    })
                    .map(|c| c.rgba.0.map(|x| x as f32))
            });
            let geometry = match &v.geometry {
                urdf_rs::Geometry::Mesh { filename, scale } => {
                    match resolve_mesh_path(filename, path, &desc.packages) {
                        Ok(file) => Some(VisualGeometry::Mesh {
                            path: file,
                            scale: Vector3::from(scale.as_ref().map(|s| s.0).unwrap_or([1.0; 3])),
                        }),
                        Err(e) => {
                            warnings.push(format!(
                                "{}: {el} <visual> #{vi}: {e} (visual geometry is not simulated)",
                                path.display()
                            ));
                            None
                        }
                    }
                }
                // A bad visual primitive only loses its replay.
                g => geometry(g, path, &desc.packages, &el)
                    .ok()
                    .map(VisualGeometry::Primitive),
            };
            if let Some(geometry) = geometry {
                visuals.push(Visual {
                    link: link.name.clone(),
                    origin,
                    geometry,
                    rgba,
                });
            }
        }
        link_visuals.insert(link.name.as_str(), visuals);
        let i = &link.inertial;
        let m = i.mass.value;
        let t = &i.inertia;
        let missing = m == 0.0
            && [t.ixx, t.iyy, t.izz, t.ixy, t.ixz, t.iyz]
                .iter()
                .all(|v| *v == 0.0);
        let tensor = Matrix3::new(
            t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
        );
        let not_psd = tensor
            .symmetric_eigenvalues()
            .iter()
            .any(|e| *e < -1e-12 * tensor.norm().max(1e-30));
        // What ROS tools tolerate: a massless link with a stray inertia, or a light link
        // (a stand-in or sensor-frame link) whose inertia is not positive semi-definite, gets its
        // mass properties from its collision geometry, with a warning.
        let degenerate = !missing && (m == 0.0 || (not_psd && m > 0.0 && m < LIGHT_LINK));
        if degenerate {
            degenerate_inertial.push(link.name.clone());
        }
        // A heavier link with a non-PSD inertia keeps its mass and centre of mass; its
        // inertia is its collision geometry's, scaled to that mass (with a warning).
        let reshaped =
            !missing && !degenerate && not_psd && m.is_finite() && m > 0.0 && !shapes.is_empty();
        // Without geometry, its negative moments are clipped to 0 (then balanced below).
        let clipped =
            !missing && !degenerate && not_psd && m.is_finite() && m > 0.0 && shapes.is_empty();
        let tensor = if clipped {
            let se = tensor.symmetric_eigen();
            clipped_inertial.push(link.name.clone());
            se.eigenvectors
                * Matrix3::from_diagonal(&se.eigenvalues.map(|e| e.max(0.0)))
                * se.eigenvectors.transpose()
        } else {
            tensor
        };
        let not_psd = not_psd && !clipped;
        let inertial = if reshaped {
            let geo = shapes.iter().fold(Inertial::zero(), |acc, (o, g)| {
                acc.combined(&inertia::of_geometry(g, desc.density).transformed(o))
            });
            reshaped_inertial.push(link.name.clone());
            Inertial {
                mass: m,
                com: Vector3::from(i.origin.xyz.0),
                inertia: geo.inertia * (m / geo.mass.max(1e-300)),
            }
        } else if missing || degenerate {
            if missing && !shapes.is_empty() {
                computed_inertial.push(link.name.clone());
            }
            shapes.iter().fold(Inertial::zero(), |acc, (o, g)| {
                acc.combined(&inertia::of_geometry(g, desc.density).transformed(o))
            })
        } else {
            if m.is_nan() || m <= 0.0 {
                return Err(ModelError::invalid(
                    path,
                    format!("{el} <inertial> <mass>"),
                    format!("expected a mass > 0 kg, got {m}"),
                ));
            }
            if not_psd {
                return Err(ModelError::invalid(
                    path,
                    format!("{el} <inertial> <inertia>"),
                    "expected a positive semi-definite inertia tensor",
                ));
            }
            if m > crate::validate::limits::LINK_MASS {
                return Err(ModelError::invalid(
                    path,
                    format!("{el} <inertial> <mass>"),
                    format!(
                        "expected a mass in (0, {}] kg, got {m}",
                        crate::validate::limits::LINK_MASS
                    ),
                ));
            }
            // A rigid body's principal moments obey the triangle inequality (each at most
            // the sum of the other two). CAD exports often break it (ROS tools load such
            // files; MuJoCo balances them on request): beyond 1% of slack the two smaller
            // moments are scaled up to sum to the largest, about the same axes, with a
            // warning.
            let mut tensor = tensor;
            let se = tensor.symmetric_eigen();
            let mut order = [0usize, 1, 2];
            order.sort_by(|a, b| se.eigenvalues[*a].total_cmp(&se.eigenvalues[*b]));
            let p = order.map(|k| se.eigenvalues[k].max(0.0));
            if p[0] + p[1] < p[2] * 0.99 {
                let mut e = se.eigenvalues;
                if p[0] + p[1] > 0.0 {
                    let k = p[2] / (p[0] + p[1]);
                    e[order[0]] = p[0] * k;
                    e[order[1]] = p[1] * k;
                } else {
                    e[order[0]] = p[2] / 2.0;
                    e[order[1]] = p[2] / 2.0;
                }
                tensor = se.eigenvectors * Matrix3::from_diagonal(&e) * se.eigenvectors.transpose();
                balanced_inertial.push(format!(
                    "{} ({:.3e}, {:.3e}, {:.3e} kg m^2)",
                    link.name, p[0], p[1], p[2]
                ));
            }
            let frame = rpy_isometry(i.origin.xyz.0, i.origin.rpy.0);
            Inertial {
                mass: m,
                com: Vector3::zeros(),
                inertia: tensor,
            }
            .transformed(&frame)
        };
        link_shapes.insert(link.name.as_str(), shapes);
        link_inertial.insert(link.name.as_str(), inertial);
    }
    if !degenerate_inertial.is_empty() {
        warnings.push(format!(
            "{}: {} link(s) have a mass of 0 with a non-zero inertia, or an inertia that is not positive semi-definite below {LIGHT_LINK} kg; mass and inertia computed from collision geometry at {} kg/m^3: {}",
            path.display(),
            degenerate_inertial.len(),
            desc.density,
            degenerate_inertial.join(", ")
        ));
    }
    if !balanced_inertial.is_empty() {
        warnings.push(format!(
            "{}: {} link(s) have principal moments that violate the triangle inequality (the largest exceeds the sum of the others: no rigid body has them); the two smaller moments were scaled up to sum to the largest: {}",
            path.display(),
            balanced_inertial.len(),
            balanced_inertial.join(", ")
        ));
    }
    if !computed_inertial.is_empty() {
        warnings.push(format!(
            "{}: {} link(s) have no <inertial>; mass and inertia computed from collision geometry at {} kg/m^3: {}",
            path.display(),
            computed_inertial.len(),
            desc.density,
            computed_inertial.join(", ")
        ));
    }

    // Depth-first reduction: fixed joints merge the child link into the parent body.
    let mut bodies: Vec<Body> = Vec::new();
    let mut joints: Vec<Joint> = Vec::new();
    let mut links: BTreeMap<String, LinkFrame> = BTreeMap::new();
    let mut zero_effort = Vec::new();
    let mut zero_velocity = Vec::new();
    let mut no_limits = Vec::new();
    bodies.push(Body {
        name: tree.root.to_string(),
        parent: None,
        shapes: Vec::new(),
        visuals: Vec::new(),
        inertial: Inertial::zero(),
    });
    // Stack entries: (link, body it joins or None for a new body, offset, pending joint).
    // A moving joint's body is created when its entry is popped, so bodies and joints are
    // numbered in true depth-first order (each finger's joints contiguous).
    type Visit<'a> = (&'a str, Option<usize>, Isometry3<f64>, Option<Joint>);
    let mut stack: Vec<Visit> = vec![(tree.root, Some(0), Isometry3::identity(), None)];
    while let Some((link, body, offset, pending)) = stack.pop() {
        let body = match (body, pending) {
            (Some(b), _) => b,
            (None, Some(joint)) => {
                let parent = joint.parent_body;
                joints.push(joint);
                bodies.push(Body {
                    name: link.to_string(),
                    parent: Some(parent),
                    shapes: Vec::new(),
                    visuals: Vec::new(),
                    inertial: Inertial::zero(),
                });
                bodies.len() - 1
            }
            (None, None) => unreachable!("a new body always has its joint"),
        };
        links.insert(link.to_string(), LinkFrame { body, offset });
        for (o, g) in &link_shapes[link] {
            bodies[body].shapes.push(CollisionShape {
                link: link.to_string(),
                origin: offset * o,
                geometry: g.clone(),
            });
        }
        for v in &link_visuals[link] {
            bodies[body].visuals.push(Visual {
                origin: offset * v.origin,
                ..v.clone()
            });
        }
        let inert = link_inertial[link].transformed(&offset);
        bodies[body].inertial = bodies[body].inertial.combined(&inert);
        // Children in reverse file order on the stack so that they pop in file order.
        for &ji in tree
            .children
            .get(link)
            .map(|v| v.as_slice())
            .unwrap_or(&[])
            .iter()
            .rev()
        {
            let uj = &robot.joints[ji];
            let el = format!("joint '{}'", uj.name);
            let origin = offset * rpy_isometry(uj.origin.xyz.0, uj.origin.rpy.0);
            let child = uj.child.link.as_str();
            let kind = match uj.joint_type {
                urdf_rs::JointType::Fixed => {
                    stack.push((child, Some(body), origin, None));
                    continue;
                }
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    JointKind::Revolute
                }
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                // A floating or planar joint (a robot's base on the world): the scenario
                // places the palm, so it is held fixed, with a warning.
                urdf_rs::JointType::Floating | urdf_rs::JointType::Planar => {
                    as_fixed.push(uj.name.clone());
                    stack.push((child, Some(body), origin, None));
                    continue;
                }
                ref other => {
                    return Err(ModelError::invalid(
                        path,
                        el,
                        format!(
                            "joint type {other:?} is not supported (expected revolute, continuous, prismatic or fixed)"
                        ),
                    ));
                }
            };
            let axis = Vector3::from(uj.axis.xyz.0);
            let Some(axis) = Unit::try_new(axis, 1e-9) else {
                return Err(ModelError::invalid(
                    path,
                    format!("{el} <axis>"),
                    "expected a non-zero axis vector",
                ));
            };
            let lim = &uj.limit;
            let (lower, upper) = if uj.joint_type == urdf_rs::JointType::Continuous {
                (f64::NEG_INFINITY, f64::INFINITY)
            } else if !lim.lower.is_finite()
                || !lim.upper.is_finite()
                || (lim.lower == 0.0 && lim.upper == 0.0)
            {
                no_limits.push(uj.name.clone());
                (desc.joint_defaults.lower, desc.joint_defaults.upper)
            } else if lim.lower > lim.upper {
                return Err(ModelError::invalid(
                    path,
                    format!("{el} <limit>"),
                    format!(
                        "expected lower <= upper, got lower={} > upper={}",
                        lim.lower, lim.upper
                    ),
                ));
            } else {
                (lim.lower, lim.upper)
            };
            let effort = if lim.effort > 0.0 && lim.effort.is_finite() {
                lim.effort
            } else if lim.effort < 0.0 {
                return Err(ModelError::invalid(
                    path,
                    format!("{el} <limit>"),
                    format!("expected effort >= 0, got {}", lim.effort),
                ));
            } else {
                zero_effort.push(uj.name.clone());
                desc.joint_defaults.effort
            };
            let velocity = if lim.velocity > 0.0 && lim.velocity.is_finite() {
                lim.velocity
            } else {
                zero_velocity.push(uj.name.clone());
                desc.joint_defaults.velocity
            };
            if let Some(mimic) = &uj.mimic
                && !robot.joints.iter().any(|j| j.name == mimic.joint)
            {
                return Err(ModelError::invalid(
                    path,
                    format!("{el} <mimic>"),
                    format!(
                        "names joint '{}', which the URDF does not have",
                        mimic.joint
                    ),
                ));
            }
            if uj.mimic.is_some() {
                warnings.push(format!(
                    "{}: {el}: <mimic> is not supported; the joint is actuated independently",
                    path.display()
                ));
            }
            let joint = Joint {
                name: uj.name.clone(),
                kind,
                parent_body: body,
                origin,
                axis,
                lower,
                upper,
                effort,
                velocity,
            };
            stack.push((child, None, Isometry3::identity(), Some(joint)));
        }
    }
    let list = |v: &[String]| v.join(", ");
    if !zero_effort.is_empty() {
        warnings.push(format!(
            "{}: {} joint(s) have effort=\"0\" or no limit; using joint_defaults.effort = {}: {}",
            path.display(),
            zero_effort.len(),
            desc.joint_defaults.effort,
            list(&zero_effort)
        ));
    }
    if !zero_velocity.is_empty() {
        warnings.push(format!(
            "{}: {} joint(s) have velocity=\"0\" or no limit; using joint_defaults.velocity = {}: {}",
            path.display(),
            zero_velocity.len(),
            desc.joint_defaults.velocity,
            list(&zero_velocity)
        ));
    }
    if !no_limits.is_empty() {
        warnings.push(format!(
            "{}: {} joint(s) have no position limits; using joint_defaults [{}, {}]: {}",
            path.display(),
            no_limits.len(),
            desc.joint_defaults.lower,
            desc.joint_defaults.upper,
            list(&no_limits)
        ));
    }
    for (i, b) in bodies.iter_mut().enumerate().skip(1) {
        if b.inertial.mass.is_nan() {
            return Err(ModelError::invalid(
                path,
                format!("link '{}'", b.name),
                "a moving link needs mass: give it an <inertial> or collision geometry",
            ));
        }
        // A moving link with neither mass nor geometry (a frame on a joint): a floor mass.
        if b.inertial.mass <= 0.0 {
            b.inertial = Inertial {
                mass: MASS_FLOOR,
                com: Vector3::zeros(),
                inertia: Matrix3::identity() * INERTIA_FLOOR,
            };
            floored.push(b.name.clone());
        }
        // Near-massless links: raised to `[mass_floor]`.
        let floor = desc.mass_floor;
        let mut raised = false;
        if b.inertial.mass < floor.mass {
            b.inertial.mass = floor.mass;
            raised = true;
        }
        let se = b.inertial.inertia.symmetric_eigen();
        if se.eigenvalues.iter().any(|e| *e < floor.inertia) {
            let e = se.eigenvalues.map(|e| e.max(floor.inertia));
            b.inertial.inertia =
                se.eigenvectors * Matrix3::from_diagonal(&e) * se.eigenvectors.transpose();
            raised = true;
        }
        if raised {
            below_floor.push(b.name.clone());
        }
        debug_assert_eq!(joints[i - 1].parent_body, b.parent.unwrap());
    }

    for (list, what) in [
        (
            &zero_size,
            "collision primitive(s) of size 0 skipped (they touch nothing)",
        ),
        (
            &clipped_inertial,
            "link(s) without collision geometry with an inertia that is not positive semi-definite: their negative principal moments clipped to 0",
        ),
        (
            &reshaped_inertial,
            "link(s) of 10 g or more with an inertia that is not positive semi-definite keep their mass; their inertia is their collision geometry's, scaled to it",
        ),
        (
            &floored,
            "moving link(s) without mass or collision geometry given a floor of 1 g and 4e-8 kg m^2",
        ),
        (
            &below_floor,
            "moving link(s) below [mass_floor] raised to it (mass, principal moments)",
        ),
        (
            &as_fixed,
            "floating or planar joint(s) held fixed (the scenario places the palm)",
        ),
    ] {
        if !list.is_empty() {
            warnings.push(format!(
                "{}: {} {what}: {}",
                path.display(),
                list.len(),
                list.join(", ")
            ));
        }
    }

    let hand_path = desc.source.as_path();
    // Actuators.
    for name in desc.actuator.joints.keys() {
        if !joints.iter().any(|j| &j.name == name) {
            return Err(ModelError::invalid(
                hand_path,
                format!("actuator.joints.{name}"),
                format!("no actuated joint named '{name}' in {}", path.display()),
            ));
        }
    }
    let actuators = joints
        .iter()
        .map(|j| {
            // hand.toml's per-joint values, else the model's own actuator (MJCF), else
            // hand.toml's [actuator] defaults.
            let o = desc
                .actuator
                .joints
                .get(&j.name)
                .cloned()
                .unwrap_or_default();
            let m = model_gains.get(&j.name).cloned().unwrap_or_default();
            Actuator {
                stiffness: o
                    .stiffness
                    .or(m.stiffness)
                    .unwrap_or(desc.actuator.stiffness),
                damping: o.damping.or(m.damping).unwrap_or(desc.actuator.damping),
                max_torque: o
                    .max_torque
                    .or(m.max_torque)
                    .or(desc.actuator.max_torque)
                    .unwrap_or(j.effort),
            }
        })
        .collect();

    // Pads.
    let mut pads = Vec::new();
    if desc.pads.len() > crate::model::MAX_PADS {
        return Err(ModelError::invalid(
            hand_path,
            "pads",
            format!(
                "expected at most {} pads, got {}",
                crate::model::MAX_PADS,
                desc.pads.len()
            ),
        ));
    }
    for (i, pd) in desc.pads.iter().enumerate() {
        let el = format!("pads[{i}] ('{}')", pd.name);
        let Some(lf) = links.get(&pd.link) else {
            return Err(ModelError::invalid(
                hand_path,
                format!("{el}.link"),
                format!("link '{}' is not in {}", pd.link, path.display()),
            ));
        };
        let shape_indices: Vec<usize> = bodies[lf.body]
            .shapes
            .iter()
            .enumerate()
            .filter(|(_, s)| s.link == pd.link)
            .map(|(k, _)| k)
            .collect();
        if shape_indices.is_empty() {
            return Err(ModelError::invalid(
                hand_path,
                format!("{el}.link"),
                format!(
                    "link '{}' has no collision geometry, so the pad could never touch anything",
                    pd.link
                ),
            ));
        }
        let pose_in_body = lf.offset * pd.origin.to_isometry();
        // The pad's centre must lie on its link's collision surface: a pad off the surface
        // would sense contacts the link never makes (or never sense the ones it does).
        let centre = pose_in_body * pd.shape.centre();
        let off = shape_indices
            .iter()
            .map(|&k| {
                let s = &bodies[lf.body].shapes[k];
                s.geometry.surface_distance(&(s.origin.inverse() * centre))
            })
            .fold(f64::INFINITY, f64::min);
        if off > super::SENSING_DEPTH {
            return Err(ModelError::invalid(
                hand_path,
                format!("{el}.origin"),
                format!(
                    "the pad's centre is {:.1} mm from the collision surface of link '{}' (expected within {} mm: a pad lies on its link)",
                    off * 1e3,
                    pd.link,
                    super::SENSING_DEPTH * 1e3
                ),
            ));
        }
        pads.push(Pad {
            name: pd.name.clone(),
            link: pd.link.clone(),
            body: lf.body,
            pose_in_body,
            shape: pd.shape.clone(),
            taxels: pd.taxels,
            shape_indices,
        });
    }

    // Poses.
    let mut poses = BTreeMap::new();
    for (pname, values) in &desc.poses {
        let mut q = DVector::zeros(joints.len());
        for (jname, v) in values {
            let Some(k) = joints.iter().position(|j| &j.name == jname) else {
                return Err(ModelError::invalid(
                    hand_path,
                    format!("poses.{pname}.{jname}"),
                    format!("no actuated joint named '{jname}' in {}", path.display()),
                ));
            };
            let j = &joints[k];
            if *v < j.lower - 1e-9 || *v > j.upper + 1e-9 {
                return Err(ModelError::invalid(
                    hand_path,
                    format!("poses.{pname}.{jname}"),
                    format!("{v} is outside the joint limits [{}, {}]", j.lower, j.upper),
                ));
            }
            q[k] = *v;
        }
        for (k, j) in joints.iter().enumerate() {
            if !values.contains_key(&j.name) && (0.0 < j.lower || 0.0 > j.upper) {
                q[k] = j.clamp(0.0);
            }
        }
        poses.insert(pname.clone(), q);
    }

    Ok(HandModel {
        name: robot.name.clone(),
        urdf_path: path.to_path_buf(),
        format,
        bodies,
        joints,
        actuators,
        links,
        pads,
        poses,
        warnings,
    })
}

/// The link graph, validated: unique names, joints naming existing links, one parent per
/// link, one root, no cycles.
struct Tree<'a> {
    root: &'a str,
    children: HashMap<&'a str, Vec<usize>>,
}

impl<'a> Tree<'a> {
    fn new(robot: &'a urdf_rs::Robot, path: &Path) -> Result<Self, ModelError> {
        let mut names: HashMap<&str, usize> = HashMap::new();
        for (i, l) in robot.links.iter().enumerate() {
            if names.insert(l.name.as_str(), i).is_some() {
                return Err(ModelError::invalid(
                    path,
                    format!("link '{}'", l.name),
                    "duplicate link name",
                ));
            }
        }
        if robot.links.is_empty() {
            return Err(ModelError::invalid(
                path,
                "<robot>",
                "expected at least one <link>",
            ));
        }
        let mut parent_of: HashMap<&str, &str> = HashMap::new();
        let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
        let mut joint_names = std::collections::HashSet::new();
        for (ji, j) in robot.joints.iter().enumerate() {
            let el = format!("joint '{}'", j.name);
            if !joint_names.insert(j.name.as_str()) {
                return Err(ModelError::invalid(path, el, "duplicate joint name"));
            }
            for (role, l) in [("parent", &j.parent.link), ("child", &j.child.link)] {
                if !names.contains_key(l.as_str()) {
                    return Err(ModelError::invalid(
                        path,
                        format!("{el} <{role}>"),
                        format!("link '{l}' does not exist"),
                    ));
                }
            }
            if j.parent.link == j.child.link {
                return Err(ModelError::invalid(
                    path,
                    el,
                    format!("link '{}' is its own parent (a cycle)", j.child.link),
                ));
            }
            if let Some(prev) = parent_of.insert(j.child.link.as_str(), j.parent.link.as_str()) {
                return Err(ModelError::invalid(
                    path,
                    el,
                    format!(
                        "link '{}' already has parent '{prev}': a link has one parent (a kinematic loop?)",
                        j.child.link
                    ),
                ));
            }
            children.entry(j.parent.link.as_str()).or_default().push(ji);
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !parent_of.contains_key(n))
            .collect();
        match roots.len() {
            0 => {
                return Err(ModelError::invalid(
                    path,
                    "<robot>",
                    "no root link: the joints form a cycle",
                ));
            }
            1 => {}
            _ => {
                return Err(ModelError::invalid(
                    path,
                    "<robot>",
                    format!(
                        "expected one root link, found {}: {}",
                        roots.len(),
                        roots.join(", ")
                    ),
                ));
            }
        }
        // Every link must be reachable from the root, or it sits on a cycle.
        let mut seen = std::collections::HashSet::new();
        let mut stack = vec![roots[0]];
        while let Some(l) = stack.pop() {
            seen.insert(l);
            for &ji in children.get(l).map(|v| v.as_slice()).unwrap_or(&[]) {
                stack.push(robot.joints[ji].child.link.as_str());
            }
        }
        if let Some(l) = robot.links.iter().find(|l| !seen.contains(l.name.as_str())) {
            return Err(ModelError::invalid(
                path,
                format!("link '{}'", l.name),
                "is on a cycle of joints (unreachable from the root)",
            ));
        }
        Ok(Tree {
            root: roots[0],
            children,
        })
    }
}

fn geometry(
    g: &urdf_rs::Geometry,
    urdf: &Path,
    packages: &BTreeMap<String, PathBuf>,
    el: &str,
) -> Result<Geometry, ModelError> {
    let pos = |v: f64, what: &str| {
        if v > 0.0 && v.is_finite() {
            Ok(v)
        } else {
            Err(ModelError::invalid(
                urdf,
                el,
                format!("expected {what} > 0, got {v}"),
            ))
        }
    };
    Ok(match g {
        urdf_rs::Geometry::Box { size } => Geometry::Box {
            half_extents: Vector3::new(
                pos(size.0[0], "box size x")?,
                pos(size.0[1], "box size y")?,
                pos(size.0[2], "box size z")?,
            ) * 0.5,
        },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere {
            radius: pos(*radius, "sphere radius")?,
        },
        urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
            radius: pos(*radius, "cylinder radius")?,
            half_length: pos(*length, "cylinder length")? * 0.5,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
            radius: pos(*radius, "capsule radius")?,
            half_length: pos(*length, "capsule length")? * 0.5,
        },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let file = resolve_mesh_path(filename, urdf, packages)
                .map_err(|e| ModelError::invalid(urdf, el, e))?;
            let s = scale.as_ref().map(|s| s.0).unwrap_or([1.0; 3]);
            // A negative scale mirrors the mesh (ROS does the same); zero flattens it.
            for v in s {
                pos(v.abs(), "mesh scale magnitude")?;
            }
            let pts = mesh::read_points(&file, Vector3::from(s))
                .map_err(|e| ModelError::invalid(urdf, el, format!("{}: {e}", file.display())))?;
            let (vertices, triangles) = mesh::convex_hull(&pts)
                .map_err(|e| ModelError::invalid(urdf, el, format!("{}: {e}", file.display())))?;
            Geometry::ConvexMesh {
                vertices,
                triangles,
                source: file,
            }
        }
    })
}

/// A collision mesh as the convex parts of its approximate convex decomposition (Parry's
/// VHACD at its default resolution and concavity), each part's hull a shape.
fn decomposed(
    filename: &str,
    scale: Option<&urdf_rs::Vec3>,
    urdf: &Path,
    packages: &BTreeMap<String, PathBuf>,
    el: &str,
) -> Result<Vec<Geometry>, ModelError> {
    use parry3d::transformation::vhacd::{VHACD, VHACDParameters};
    let file = resolve_mesh_path(filename, urdf, packages)
        .map_err(|e| ModelError::invalid(urdf, el, e))?;
    let s = scale.map(|s| s.0).unwrap_or([1.0; 3]);
    if s.iter().any(|v| !(v.is_finite() && *v != 0.0)) {
        return Err(ModelError::invalid(
            urdf,
            el,
            format!("expected a finite, non-zero mesh scale, got {s:?}"),
        ));
    }
    let bad =
        |e: mesh::MeshError| ModelError::invalid(urdf, el, format!("{}: {e}", file.display()));
    let (vertices, faces) = mesh::read_trimesh(&file, Vector3::from(s)).map_err(bad)?;
    let pts: Vec<parry3d::math::Vector> = vertices
        .iter()
        .map(|p| parry3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32))
        .collect();
    // The decomposition panics on some degenerate meshes: that is an error of this mesh.
    let hulls = std::panic::catch_unwind(|| {
        VHACD::decompose(&VHACDParameters::default(), &pts, &faces, true)
            .compute_exact_convex_hulls(&pts, &faces)
    })
    .map_err(|_| {
        bad(mesh::MeshError::Degenerate(
            "its convex decomposition failed".into(),
        ))
    })?;
    let mut parts = Vec::new();
    for (hull, _) in hulls {
        let hp: Vec<nalgebra::Point3<f64>> = hull
            .iter()
            .map(|p| nalgebra::Point3::new(p.x as f64, p.y as f64, p.z as f64))
            .collect();
        // A sliver part that bounds no volume adds nothing to contact.
        if let Ok((vertices, triangles)) = mesh::convex_hull(&hp) {
            parts.push(Geometry::ConvexMesh {
                vertices,
                triangles,
                source: file.clone(),
            });
        }
    }
    if parts.is_empty() {
        return Err(bad(mesh::MeshError::Degenerate(
            "its convex decomposition has no part with a volume".into(),
        )));
    }
    Ok(parts)
}

/// Resolves a URDF mesh reference. `package://NAME/rest` (also `package:///NAME/rest`) is
/// looked for under the hand.toml's `[packages]` folder NAME, each `ROS_PACKAGE_PATH` entry
/// (as `ENTRY/NAME` and, for a folder that is the package itself, `ENTRY`), every ancestor
/// folder of the URDF called NAME, the URDF's folder and its parent; `file://` paths are
/// taken as they are, relative paths against the URDF's folder. The error lists every
/// place looked.
/// The `<name>` in `dir/package.xml`, if there is one (read up to 64 KiB).
fn package_xml_name(dir: &Path) -> Option<String> {
    use std::io::Read;
    let mut text = String::new();
    std::fs::File::open(dir.join("package.xml"))
        .ok()?
        .take(65536)
        .read_to_string(&mut text)
        .ok()?;
    let start = text.find("<name>")? + "<name>".len();
    let end = start + text[start..].find("</name>")?;
    Some(text[start..end].trim().to_string())
}

pub(crate) fn resolve_mesh_path(
    filename: &str,
    urdf: &Path,
    packages: &BTreeMap<String, PathBuf>,
) -> Result<PathBuf, String> {
    let dir = urdf.parent().unwrap_or(Path::new("."));
    let candidates: Vec<PathBuf> = if let Some(rest) = filename.strip_prefix("package://") {
        let rest = rest.trim_start_matches('/');
        let (pkg, rel) = rest.split_once('/').unwrap_or((rest, ""));
        let mut c = Vec::new();
        if let Some(p) = packages.get(pkg) {
            c.push(p.join(rel));
        }
        if let Some(ros) = std::env::var_os("ROS_PACKAGE_PATH") {
            for entry in std::env::split_paths(&ros) {
                c.push(entry.join(pkg).join(rel));
                if entry.file_name().and_then(|n| n.to_str()) == Some(pkg) {
                    c.push(entry.join(rel));
                }
            }
        }
        for anc in dir.ancestors() {
            // A ROS package is the folder named after it, or (as rospack finds it) the
            // folder whose package.xml names it.
            if anc.file_name().and_then(|n| n.to_str()) == Some(pkg)
                || package_xml_name(anc).as_deref() == Some(pkg)
            {
                c.push(anc.join(rel));
            }
        }
        c.push(dir.join(rel));
        if let Some(parent) = dir.parent() {
            c.push(parent.join(rel));
        }
        c
    } else if let Some(abs) = filename.strip_prefix("file://") {
        vec![PathBuf::from(abs)]
    } else {
        vec![dir.join(filename)]
    };
    candidates
        .iter()
        .find(|p| p.is_file())
        .cloned()
        .ok_or_else(|| {
            let looked: Vec<String> = candidates.iter().map(|p| p.display().to_string()).collect();
            let hint = if filename.starts_with("package://") {
                " (name the package's folder in hand.toml's [packages] table or ROS_PACKAGE_PATH)"
            } else {
                ""
            };
            format!(
                "mesh '{filename}' not found (looked at {}){hint}",
                looked.join(", ")
            )
        })
}

/// What ROS's own parser tolerates and urdf-rs does not, made acceptable without moving a
/// line: a `<texture/>` without a filename (visual only) is blanked, and a namespace prefix
/// used without its `xmlns:` declaration (an unexpanded xacro file's `xacro:` tags) is
/// declared on `<robot>`. Each is a warning.
/// `s` with every byte but newlines made a space: the same length in bytes (so offsets
/// after it hold, whatever characters it had) and the same line numbers.
fn blanked_bytes(s: &str) -> String {
    s.bytes()
        .map(|b| if b == b'\n' { '\n' } else { ' ' })
        .collect()
}

/// The byte ranges of every start tag beginning with `open` (`"<axis"`): from `<` to the
/// `>` that closes it.
fn open_tags(text: &str, open: &str) -> Vec<std::ops::Range<usize>> {
    text.match_indices(open)
        .filter_map(|(start, _)| text[start..].find('>').map(|e| start..start + e + 1))
        .collect()
}

fn tolerate(text: &str, path: &Path, warnings: &mut Vec<String>) -> String {
    let mut out = text.to_string();
    // Textures without a filename.
    let mut blanked = 0;
    for tag in open_tags(&out, "<texture") {
        if out[tag.clone()].ends_with("/>") && !out[tag.clone()].contains("filename") {
            let blank = blanked_bytes(&out[tag.clone()]);
            out.replace_range(tag, &blank);
            blanked += 1;
        }
    }
    if blanked > 0 {
        warnings.push(format!(
            "{}: {blanked} <texture/> element(s) without a filename ignored (visual only)",
            path.display()
        ));
    }
    // <material> inside a <visual>, more than one or without a name: visual only, and the
    // parser wants at most one, named. Blanked (same length, so line numbers hold).
    let mut materials = 0;
    let mut from = 0;
    while let Some(off) = out[from..].find("<visual") {
        let start = from + off;
        let Some(end) = out[start..].find("</visual>").map(|e| start + e) else {
            break;
        };
        let mut at = start;
        while let Some(m) = out[at..end].find("<material") {
            let m = at + m;
            let Some(close) = out[m..end].find('>').map(|e| m + e + 1) else {
                break;
            };
            let stop = if out[m..close].ends_with("/>") {
                close
            } else {
                match out[close..end].find("</material>") {
                    Some(e) => close + e + "</material>".len(),
                    None => break,
                }
            };
            let blank = blanked_bytes(&out[m..stop]);
            out.replace_range(m..stop, &blank);
            materials += 1;
            at = stop;
        }
        from = end + "</visual>".len();
    }
    if materials > 0 {
        warnings.push(format!(
            "{}: {materials} <material> element(s) of <visual> geometry ignored (visual only)",
            path.display()
        ));
    }
    // <axis> without xyz: (1, 0, 0), as ROS's urdfdom takes it. Last first: an insertion
    // moves what follows it.
    let mut axes = 0;
    for tag in open_tags(&out, "<axis").into_iter().rev() {
        if !out[tag.clone()].contains("xyz") {
            out.insert_str(tag.start + "<axis".len(), r#" xyz="1 0 0""#);
            axes += 1;
        }
    }
    if axes > 0 {
        warnings.push(format!(
            "{}: {axes} <axis> element(s) without xyz taken as x (1 0 0), as ROS does",
            path.display()
        ));
    }
    // Undeclared namespace prefixes in tag and attribute names.
    let mut prefixes = std::collections::BTreeSet::new();
    for (i, _) in out.match_indices('<') {
        let rest = &out[i + 1..];
        if rest.starts_with('!') || rest.starts_with('?') || rest.starts_with('/') {
            continue;
        }
        let tag = &rest[..rest.find('>').unwrap_or(rest.len())];
        let name: String = tag
            .chars()
            .take_while(|c| !c.is_whitespace() && *c != '/')
            .collect();
        let attrs = tag
            .split_whitespace()
            .skip(1)
            .filter_map(|t| t.split_once('=').map(|(a, _)| a));
        for n in std::iter::once(name.as_str()).chain(attrs) {
            if let Some((p, _)) = n.split_once(':')
                && !p.is_empty()
                && p != "xml"
                && p != "xmlns"
                && p.chars()
                    .all(|c| c.is_alphanumeric() || c == '_' || c == '-')
                && !out.contains(&format!("xmlns:{p}="))
            {
                prefixes.insert(p.to_string());
            }
        }
    }
    if !prefixes.is_empty()
        && let Some(robot) = out.find("<robot")
    {
        let at = robot + "<robot".len();
        let decl: String = prefixes
            .iter()
            .map(|p| format!(" xmlns:{p}=\"urn:tactile-grasp:undeclared:{p}\""))
            .collect();
        out.insert_str(at, &decl);
        warnings.push(format!(
            "{}: namespace prefix(es) used without a declaration, declared and their elements ignored (an unexpanded xacro file?): {}",
            path.display(),
            prefixes.into_iter().collect::<Vec<_>>().join(", ")
        ));
    }
    out
}

/// The parser's message, on one line, with a plain cause when the file ends early (the XML
/// parser says only "No elements found" or "Unexpected end").
fn syntax_message(text: &str, msg: &str) -> String {
    let msg = one_line(msg);
    let trimmed = text.trim_end();
    if !trimmed.ends_with("</robot>") && !trimmed.ends_with("/>") {
        format!("the file ends before </robot> (truncated?): {msg}")
    } else {
        msg
    }
}

/// Every length (geometry sizes, origins) within [`crate::validate::limits::LENGTH`] m: a
/// 1e30 m box passes every other check and then panics inside the engine.
fn check_magnitudes(robot: &urdf_rs::Robot, path: &Path) -> Result<(), ModelError> {
    use crate::validate::limits::LENGTH;
    let bad = |el: String, what: &str, v: f64| {
        ModelError::invalid(
            path,
            el,
            format!(
                "expected {what} within ±{LENGTH} m, got {}",
                crate::validate::show(v)
            ),
        )
    };
    let origin = |o: &urdf_rs::Pose, el: String| -> Result<(), ModelError> {
        for v in o.xyz.0 {
            if v.abs() > LENGTH {
                return Err(bad(el, "an origin", v));
            }
        }
        Ok(())
    };
    let size = |g: &urdf_rs::Geometry, el: String| -> Result<(), ModelError> {
        let vals: Vec<f64> = match g {
            urdf_rs::Geometry::Box { size } => size.0.to_vec(),
            urdf_rs::Geometry::Sphere { radius } => vec![*radius],
            urdf_rs::Geometry::Cylinder { radius, length }
            | urdf_rs::Geometry::Capsule { radius, length } => vec![*radius, *length],
            urdf_rs::Geometry::Mesh { scale, .. } => {
                scale.as_ref().map(|s| s.0.to_vec()).unwrap_or_default()
            }
        };
        for v in vals {
            if v.abs() > LENGTH {
                return Err(bad(el, "a size", v));
            }
        }
        Ok(())
    };
    for l in &robot.links {
        let el = format!("link '{}'", l.name);
        origin(&l.inertial.origin, format!("{el} <inertial> <origin>"))?;
        for (i, c) in l.collision.iter().enumerate() {
            origin(&c.origin, format!("{el} <collision> #{i} <origin>"))?;
            size(&c.geometry, format!("{el} <collision> #{i} <geometry>"))?;
        }
    }
    for j in &robot.joints {
        origin(&j.origin, format!("joint '{}' <origin>", j.name))?;
    }
    Ok(())
}

/// Rejects NaN and infinite numbers in any attribute, naming the line and element. (The
/// URDF parser would accept them silently.)
fn check_finite_attributes(text: &str, path: &Path) -> Result<(), ModelError> {
    let bytes = text.as_bytes();
    let mut i = 0;
    while let Some(off) = text[i..].find('<') {
        let start = i + off;
        let Some(end_off) = text[start..].find('>') else {
            break;
        };
        let end = start + end_off;
        let tag = &text[start + 1..end];
        i = end + 1;
        if tag.starts_with('!') || tag.starts_with('?') || tag.starts_with('/') {
            if tag.starts_with("!--")
                && let Some(c) = text[start..].find("-->")
            {
                i = start + c + 3;
            }
            continue;
        }
        let name = tag.split_whitespace().next().unwrap_or("");
        let mut rest = &tag[name.len()..];
        while let Some(eq) = rest.find('=') {
            let attr = rest[..eq].trim();
            let after = rest[eq + 1..].trim_start();
            let Some(q) = after.chars().next().filter(|c| *c == '"' || *c == '\'') else {
                break;
            };
            let Some(close) = after[1..].find(q) else {
                break;
            };
            let value = &after[1..1 + close];
            if value
                .split_whitespace()
                .any(|t| t.parse::<f64>().map(|v| !v.is_finite()).unwrap_or(false))
            {
                let line = bytes[..start].iter().filter(|b| **b == b'\n').count() + 1;
                return Err(ModelError::invalid(
                    path,
                    format!("line {line}: <{name} {attr}=\"{value}\">"),
                    "expected finite numbers (NaN and Inf are not allowed)",
                ));
            }
            rest = &after[1 + close + 1..];
        }
    }
    Ok(())
}
