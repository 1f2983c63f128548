//! MJCF (MuJoCo's XML) → the URDF robot that [`super::urdf`] reduces to the hand's tree.
//!
//! What is read: `<include>` (paths relative to the main file, as MuJoCo does),
//! `<compiler>` (`angle`, `meshdir`, `assetdir`, `strippath`, `autolimits`, `eulerseq`,
//! `inertiafromgeom`), `<default>` classes (nested, with `class` and `childclass`), mesh
//! assets (`file`, `scale`), bodies and `<frame>`s (`pos`, `quat`, `axisangle`, `euler`,
//! `xyaxes`, `zaxis`), hinge and slide joints (`pos`, `axis`, `range`, `limited`,
//! `damping`, `actuatorfrcrange`), geoms (sphere, capsule, cylinder, box, mesh; `fromto`;
//! a geom with `contype` and `conaffinity` both 0 is visual and skipped), `<inertial>`
//! (`diaginertia`, `fullinertia`), position actuators and `general` actuators with an
//! affine bias (their `kp`, `kv`, `gear` and `forcerange` become the joint's servo), and
//! `<contact><exclude>` pairs (checked; hand links never touch each other here anyway).
//!
//! What is not, each with a warning: ball and free joints (held fixed), tendons and
//! equality constraints (coupled joints move independently), actuators on tendons or
//! sites, torque (`motor`) actuators, joint springs, armature and friction loss, planes
//! inside a body. An ellipsoid, height field or SDF collision geom is refused.
//!
//! Each body becomes a link of its own name; a body with one joint gets a link frame at
//! the joint's `pos` (a URDF child frame sits on its joint axis); a body with several
//! joints gets an intermediate massless link per extra joint, named `BODY/JOINT`.

use super::error::one_line;
use super::{ActuatorOverride, ModelError};
use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// What an MJCF file gives the loader: the robot as URDF, the servo gains its actuators
/// define (by joint name) and what the importer could not carry over.
pub(super) struct Imported {
    /// The kinematic tree, geometry and mass properties as URDF.
    pub robot: urdf_rs::Robot,
    /// Gains of joints driven by position actuators (stiffness `kp·gear²`, damping
    /// `kv·gear²` plus the joint's damping, torque cap `forcerange·gear`).
    pub gains: BTreeMap<String, ActuatorOverride>,
    /// What was skipped or approximated, one line each.
    pub warnings: Vec<String>,
}

/// Whether `text` is an MJCF document (its root element is `<mujoco>`).
pub(super) fn is_mjcf(text: &str) -> bool {
    // Skip the XML declaration, comments and whitespace before the root element.
    let mut rest = text.trim_start_matches('\u{feff}');
    loop {
        rest = rest.trim_start();
        if let Some(r) = rest.strip_prefix("<?") {
            rest = r.split_once("?>").map_or("", |(_, r)| r);
        } else if let Some(r) = rest.strip_prefix("<!--") {
            rest = r.split_once("-->").map_or("", |(_, r)| r);
        } else {
            break;
        }
    }
    rest.strip_prefix("<mujoco")
        .is_some_and(|r| r.starts_with(|c: char| c.is_whitespace() || c == '>' || c == '/'))
}

/// The deepest `<include>` nesting followed before the file is refused (a cycle).
const MAX_INCLUDE_DEPTH: usize = 16;

type Attrs = BTreeMap<String, String>;

/// Reads the MJCF document `text` (the file at `path`).
pub(super) fn import(text: &str, path: &Path) -> Result<Imported, ModelError> {
    let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let text = expand_includes(text, path, &dir, 0)?;
    let doc = roxmltree::Document::parse(&text).map_err(|e| ModelError::UrdfSyntax {
        path: path.to_path_buf(),
        msg: format!("not a valid MJCF document: {}", one_line(&e.to_string())),
    })?;
    let root = doc.root_element();
    if root.tag_name().name() != "mujoco" {
        return Err(ModelError::invalid(
            path,
            format!("<{}>", root.tag_name().name()),
            "expected an MJCF document (root element <mujoco>)",
        ));
    }
    let mut m = Mjcf {
        path,
        doc: &doc,

        meshdir: PathBuf::new(),
        radians: false,
        autolimits: true,
        strippath: false,
        eulerseq: *b"xyz",
        geom_inertia: false,
        classes: HashMap::new(),
        meshes: HashMap::new(),
        warnings: Vec::new(),
        links: Vec::new(),
        joints: Vec::new(),
        joint_damping: HashMap::new(),
        bodies: Vec::new(),
        unsupported: BTreeMap::new(),
        servos: BTreeMap::new(),
    };
    for c in root.children().filter(|n| n.has_tag_name("compiler")) {
        m.compiler(c)?;
    }
    m.classes.insert("main".into(), HashMap::new());
    for d in root.children().filter(|n| n.has_tag_name("default")) {
        m.defaults(d, "main", true)?;
    }
    for a in root.children().filter(|n| n.has_tag_name("asset")) {
        for mesh in a.children().filter(|n| n.has_tag_name("mesh")) {
            m.mesh_asset(mesh)?;
        }
    }
    let worldbodies: Vec<_> = root
        .children()
        .filter(|n| n.has_tag_name("worldbody"))
        .collect();
    let mut tops = Vec::new();
    let mut world_geoms = 0;
    for wb in &worldbodies {
        collect_tops(*wb, &mut tops, &mut world_geoms);
    }
    if world_geoms > 0 {
        m.warnings.push(format!(
            "{}: {world_geoms} geom(s) of <worldbody> outside any body skipped (the scenario supplies the table and objects)",
            path.display()
        ));
    }
    let name = |n: roxmltree::Node| n.attribute("name").unwrap_or("(unnamed)").to_string();
    match tops.len() {
        0 => {
            return Err(ModelError::invalid(
                path,
                "<worldbody>",
                "expected one <body> (the hand), found none",
            ));
        }
        1 => {}
        _ => {
            let names: Vec<String> = tops.iter().map(|n| name(*n)).collect();
            return Err(ModelError::invalid(
                path,
                "<worldbody>",
                format!(
                    "expected one <body> (the hand's root), found {}: {} (give the hand's own file, not a scene with objects)",
                    tops.len(),
                    names.join(", ")
                ),
            ));
        }
    }
    let top = tops[0];
    // The hand's pose in the world is the scenario's to set: the root body's frame is the
    // palm frame. A root body with joints hangs from a massless "world" link.
    let top_joints = top.children().filter(|n| is_joint(n)).count();
    let parent = if top_joints > 0 {
        m.links.push(empty_link("world"));
        Some(("world".to_string(), Isometry3::identity()))
    } else {
        None
    };
    m.body(top, parent, "main")?;
    m.actuators(root)?;
    m.contact(root)?;
    for (tag, what) in [
        (
            "tendon",
            "<tendon> not imported: tendon-coupled joints move independently",
        ),
        (
            "equality",
            "<equality> constraints not imported: coupled joints move independently",
        ),
    ] {
        if root.children().any(|n| n.has_tag_name(tag)) {
            m.warnings.push(format!("{}: {what}", path.display()));
        }
    }
    for (what, names) in &m.unsupported {
        m.warnings.push(format!(
            "{}: {} {what}: {}",
            path.display(),
            names.len(),
            names.join(", ")
        ));
    }
    let model = root.attribute("model").unwrap_or("mjcf").to_string();
    let gains = m.gains();
    Ok(Imported {
        robot: urdf_rs::Robot {
            name: model,
            version: None,
            links: m.links,
            joints: m.joints,
            materials: Vec::new(),
        },
        gains,
        warnings: m.warnings,
    })
}

/// Replaces each `<include file="..."/>` by the children of the included file's root.
fn expand_includes(
    text: &str,
    path: &Path,
    dir: &Path,
    depth: usize,
) -> Result<String, ModelError> {
    if !text.contains("<include") {
        return Ok(text.to_string());
    }
    let doc = roxmltree::Document::parse(text).map_err(|e| ModelError::UrdfSyntax {
        path: path.to_path_buf(),
        msg: format!("not a valid MJCF document: {}", one_line(&e.to_string())),
    })?;
    let mut out = String::with_capacity(text.len());
    let mut at = 0;
    for inc in doc.descendants().filter(|n| n.has_tag_name("include")) {
        let el = element(&doc, inc);
        let Some(file) = inc.attribute("file") else {
            return Err(ModelError::invalid(path, el, "expected a file attribute"));
        };
        if depth >= MAX_INCLUDE_DEPTH {
            return Err(ModelError::invalid(
                path,
                el,
                format!("includes nested deeper than {MAX_INCLUDE_DEPTH} (a cycle?)"),
            ));
        }
        let inc_path = dir.join(file);
        let inc_text = crate::validate::read_text_capped(&inc_path).map_err(|e| {
            ModelError::invalid(
                path,
                el.clone(),
                format!("cannot read the included file {}: {e}", inc_path.display()),
            )
        })?;
        let inc_text = expand_includes(&inc_text, &inc_path, dir, depth + 1)?;
        let inc_doc =
            roxmltree::Document::parse(&inc_text).map_err(|e| ModelError::UrdfSyntax {
                path: inc_path.clone(),
                msg: format!("not a valid MJCF document: {}", one_line(&e.to_string())),
            })?;
        let r = inc_doc.root_element();
        if r.tag_name().name() != "mujoco" {
            return Err(ModelError::invalid(
                &inc_path,
                format!("<{}>", r.tag_name().name()),
                "expected an included MJCF file (root element <mujoco>)",
            ));
        }
        let inner = match (r.first_child(), r.last_child()) {
            (Some(a), Some(b)) => &inc_text[a.range().start..b.range().end],
            _ => "",
        };
        out.push_str(&text[at..inc.range().start]);
        out.push_str(inner);
        at = inc.range().end;
    }
    out.push_str(&text[at..]);
    Ok(out)
}

/// "line N: <tag name='x'>" for error messages.
fn element(doc: &roxmltree::Document, n: roxmltree::Node) -> String {
    let pos = doc.text_pos_at(n.range().start);
    match n.attribute("name") {
        Some(name) => format!("line {}: <{} name='{name}'>", pos.row, n.tag_name().name()),
        None => format!("line {}: <{}>", pos.row, n.tag_name().name()),
    }
}

fn is_joint(n: &roxmltree::Node) -> bool {
    n.has_tag_name("joint") || n.has_tag_name("freejoint")
}

fn empty_link(name: &str) -> urdf_rs::Link {
    urdf_rs::Link {
        name: name.to_string(),
        inertial: Default::default(),
        visual: Vec::new(),
        collision: Vec::new(),
    }
}

/// The bodies directly under `node`, looking through `<frame>`s (whose pose the root's
/// placement by the scenario overrides); counts the geoms met outside any body.
fn collect_tops<'a, 'i>(
    node: roxmltree::Node<'a, 'i>,
    tops: &mut Vec<roxmltree::Node<'a, 'i>>,
    geoms: &mut usize,
) {
    for c in node.children() {
        if c.has_tag_name("body") {
            tops.push(c);
        } else if c.has_tag_name("frame") {
            collect_tops(c, tops, geoms);
        } else if c.has_tag_name("geom") {
            *geoms += 1;
        }
    }
}

/// A mesh asset: its file and scale.
struct MeshAsset {
    file: PathBuf,
    scale: [f64; 3],
}

struct Mjcf<'a, 'i> {
    path: &'a Path,
    doc: &'a roxmltree::Document<'i>,

    /// Mesh folder, relative to the main file's folder (as the loader resolves it).
    meshdir: PathBuf,
    radians: bool,
    autolimits: bool,
    strippath: bool,
    eulerseq: [u8; 3],
    /// `inertiafromgeom="true"`: every body's mass properties from its geoms.
    geom_inertia: bool,
    /// Class name → element tag → attributes (inherited ones merged in).
    classes: HashMap<String, HashMap<String, Attrs>>,
    meshes: HashMap<String, MeshAsset>,
    warnings: Vec<String>,
    links: Vec<urdf_rs::Link>,
    joints: Vec<urdf_rs::Joint>,
    /// Joint name → passive damping, N·m·s/rad.
    joint_damping: HashMap<String, f64>,
    /// Body names in file order (for `<exclude>` checks).
    bodies: Vec<String>,
    /// What was not carried over → the elements concerned.
    unsupported: BTreeMap<&'static str, Vec<String>>,
    /// Joint name → the gains of its position actuator (without the joint's damping).
    servos: BTreeMap<String, ActuatorOverride>,
}

impl<'a, 'i> Mjcf<'a, 'i> {
    fn el(&self, n: roxmltree::Node) -> String {
        element(self.doc, n)
    }

    fn bad(&self, n: roxmltree::Node, msg: impl Into<String>) -> ModelError {
        ModelError::invalid(self.path, self.el(n), msg)
    }

    fn compiler(&mut self, c: roxmltree::Node) -> Result<(), ModelError> {
        if let Some(a) = c.attribute("angle") {
            self.radians = match a {
                "radian" => true,
                "degree" => false,
                other => {
                    return Err(
                        self.bad(c, format!("angle='{other}': expected 'radian' or 'degree'"))
                    );
                }
            };
        }
        if let Some(d) = c.attribute("assetdir") {
            self.meshdir = PathBuf::from(d);
        }
        if let Some(d) = c.attribute("meshdir") {
            self.meshdir = PathBuf::from(d);
        }
        for (attr, slot) in [
            ("autolimits", &mut self.autolimits),
            ("strippath", &mut self.strippath),
        ] {
            if let Some(v) = c.attribute(attr) {
                *slot = match v {
                    "true" => true,
                    "false" => false,
                    other => {
                        return Err(ModelError::invalid(
                            self.path,
                            element(self.doc, c),
                            format!("{attr}='{other}': expected 'true' or 'false'"),
                        ));
                    }
                };
            }
        }
        if let Some(v) = c.attribute("inertiafromgeom") {
            self.geom_inertia = v == "true";
        }
        if let Some(s) = c.attribute("eulerseq") {
            let b = s.as_bytes();
            if b.len() != 3 || !b.iter().all(|c| b"xyzXYZ".contains(c)) {
                return Err(self.bad(
                    c,
                    format!("eulerseq='{s}': expected three of x, y, z (or X, Y, Z)"),
                ));
            }
            self.eulerseq = [b[0], b[1], b[2]];
        }
        if c.attribute("coordinate") == Some("global") {
            return Err(self.bad(
                c,
                "coordinate='global' is not supported (MuJoCo removed it): expected local coordinates",
            ));
        }
        Ok(())
    }

    /// Reads a `<default>` element: its class inherits `parent`'s attributes.
    fn defaults(&mut self, d: roxmltree::Node, parent: &str, top: bool) -> Result<(), ModelError> {
        let class = match (d.attribute("class"), top) {
            (Some(c), _) => c.to_string(),
            (None, true) => "main".to_string(),
            (None, false) => return Err(self.bad(d, "a nested <default> needs a class")),
        };
        let mut elems = self.classes.get(parent).cloned().unwrap_or_default();
        for c in d.children().filter(|n| n.is_element()) {
            if c.has_tag_name("default") {
                continue;
            }
            let e = elems.entry(c.tag_name().name().to_string()).or_default();
            for a in c.attributes() {
                e.insert(a.name().to_string(), a.value().to_string());
            }
        }
        self.classes.insert(class.clone(), elems);
        for c in d.children().filter(|n| n.has_tag_name("default")) {
            self.defaults(c, &class, false)?;
        }
        Ok(())
    }

    /// An element's attributes: its class's defaults for its tag, overlaid by its own.
    fn attrs(&self, n: roxmltree::Node, inherited: &str) -> Result<Attrs, ModelError> {
        let class = n.attribute("class").unwrap_or(inherited);
        let Some(c) = self.classes.get(class) else {
            let mut known: Vec<&str> = self.classes.keys().map(|s| s.as_str()).collect();
            known.sort();
            return Err(self.bad(
                n,
                format!(
                    "class '{class}' is not defined (expected one of: {})",
                    known.join(", ")
                ),
            ));
        };
        let mut a = c.get(n.tag_name().name()).cloned().unwrap_or_default();
        for at in n.attributes() {
            a.insert(at.name().to_string(), at.value().to_string());
        }
        Ok(a)
    }

    fn nums(
        &self,
        n: roxmltree::Node,
        a: &Attrs,
        key: &str,
        count: std::ops::RangeInclusive<usize>,
    ) -> Result<Option<Vec<f64>>, ModelError> {
        let Some(s) = a.get(key) else {
            return Ok(None);
        };
        let v: Result<Vec<f64>, _> = s.split_whitespace().map(str::parse::<f64>).collect();
        match v {
            Ok(v) if count.contains(&v.len()) && v.iter().all(|x| x.is_finite()) => Ok(Some(v)),
            _ => Err(self.bad(
                n,
                format!(
                    "{key}='{s}': expected {} finite number(s)",
                    if count.start() == count.end() {
                        count.start().to_string()
                    } else {
                        format!("{} to {}", count.start(), count.end())
                    }
                ),
            )),
        }
    }

    fn vec3(
        &self,
        n: roxmltree::Node,
        a: &Attrs,
        key: &str,
    ) -> Result<Option<Vector3<f64>>, ModelError> {
        Ok(self
            .nums(n, a, key, 3..=3)?
            .map(|v| Vector3::new(v[0], v[1], v[2])))
    }

    fn angle(&self, v: f64) -> f64 {
        if self.radians { v } else { v.to_radians() }
    }

    /// An element's frame: `pos` and one of `quat`, `axisangle`, `euler`, `xyaxes`, `zaxis`.
    fn pose(&self, n: roxmltree::Node, a: &Attrs) -> Result<Isometry3<f64>, ModelError> {
        let pos = self.vec3(n, a, "pos")?.unwrap_or_else(Vector3::zeros);
        let given: Vec<&str> = ["quat", "axisangle", "euler", "xyaxes", "zaxis"]
            .into_iter()
            .filter(|k| n.attribute(*k).is_some())
            .collect();
        if given.len() > 1 {
            return Err(self.bad(
                n,
                format!(
                    "expected one orientation attribute, got {}",
                    given.join(", ")
                ),
            ));
        }
        // Defaults may hold an orientation too; the element's own wins.
        let key = given.first().copied().or_else(|| {
            ["quat", "axisangle", "euler", "xyaxes", "zaxis"]
                .into_iter()
                .find(|k| a.contains_key(*k))
        });
        let rot = match key {
            None => UnitQuaternion::identity(),
            Some("quat") => {
                let q = self.nums(n, a, "quat", 4..=4)?.unwrap();
                let q = nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]);
                if q.norm() < 1e-12 {
                    return Err(self.bad(n, "quat: expected a non-zero quaternion"));
                }
                UnitQuaternion::from_quaternion(q)
            }
            Some("axisangle") => {
                let v = self.nums(n, a, "axisangle", 4..=4)?.unwrap();
                let axis = Unit::try_new(Vector3::new(v[0], v[1], v[2]), 1e-12)
                    .ok_or_else(|| self.bad(n, "axisangle: expected a non-zero axis"))?;
                UnitQuaternion::from_axis_angle(&axis, self.angle(v[3]))
            }
            Some("euler") => {
                let v = self.nums(n, a, "euler", 3..=3)?.unwrap();
                let mut q = UnitQuaternion::identity();
                for (k, c) in self.eulerseq.iter().enumerate() {
                    let axis = match c.to_ascii_lowercase() {
                        b'x' => Vector3::x_axis(),
                        b'y' => Vector3::y_axis(),
                        _ => Vector3::z_axis(),
                    };
                    let r = UnitQuaternion::from_axis_angle(&axis, self.angle(v[k]));
                    // Lower case: about the rotated (moving) axes; upper case: fixed axes.
                    q = if c.is_ascii_lowercase() { q * r } else { r * q };
                }
                q
            }
            Some("xyaxes") => {
                let v = self.nums(n, a, "xyaxes", 6..=6)?.unwrap();
                let x = Vector3::new(v[0], v[1], v[2]);
                let y = Vector3::new(v[3], v[4], v[5]);
                let x = x
                    .try_normalize(1e-12)
                    .ok_or_else(|| self.bad(n, "xyaxes: expected a non-zero x axis"))?;
                let y = (y - x * x.dot(&y))
                    .try_normalize(1e-12)
                    .ok_or_else(|| self.bad(n, "xyaxes: expected a y axis not along x"))?;
                let m = Matrix3::from_columns(&[x, y, x.cross(&y)]);
                UnitQuaternion::from_matrix(&m)
            }
            Some(_) => {
                let z = self.vec3(n, a, "zaxis")?.unwrap();
                let z = z
                    .try_normalize(1e-12)
                    .ok_or_else(|| self.bad(n, "zaxis: expected a non-zero axis"))?;
                UnitQuaternion::rotation_between(&Vector3::z(), &z).unwrap_or_else(|| {
                    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
                })
            }
        };
        Ok(Isometry3::from_parts(Translation3::from(pos), rot))
    }

    fn mesh_asset(&mut self, n: roxmltree::Node) -> Result<(), ModelError> {
        let a = self.attrs(n, "main")?;
        let Some(file) = a.get("file") else {
            return Err(self.bad(
                n,
                "expected a file attribute (meshes given by vertex lists are not supported)",
            ));
        };
        let file = if self.strippath {
            Path::new(file)
                .file_name()
                .map(PathBuf::from)
                .unwrap_or_default()
        } else {
            PathBuf::from(file)
        };
        let name = match a.get("name") {
            Some(nm) => nm.clone(),
            None => file
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or_default()
                .to_string(),
        };
        if a.contains_key("refpos") || a.contains_key("refquat") {
            return Err(self.bad(n, "refpos and refquat are not supported"));
        }
        let scale = match self.nums(n, &a, "scale", 3..=3)? {
            Some(s) => [s[0], s[1], s[2]],
            None => [1.0; 3],
        };
        let file = self.meshdir.join(file);
        self.meshes.insert(name, MeshAsset { file, scale });
        Ok(())
    }

    /// Converts `body` and its subtree. `parent` is the link it hangs from and the pose of
    /// `body`'s frame in that link's frame (`None` for the root body, whose frame is the
    /// palm frame).
    fn body(
        &mut self,
        body: roxmltree::Node,
        parent: Option<(String, Isometry3<f64>)>,
        inherited: &str,
    ) -> Result<(), ModelError> {
        let name = match body.attribute("name") {
            Some(n) => n.to_string(),
            None => format!("body{}", self.bodies.len()),
        };
        self.bodies.push(name.clone());
        let childclass = body
            .attribute("childclass")
            .unwrap_or(inherited)
            .to_string();
        if !self.classes.contains_key(&childclass) {
            return Err(self.bad(body, format!("childclass '{childclass}' is not defined")));
        }
        // The joints, in order; each link frame sits at its joint's pos, in the body's
        // orientation.
        let mut link_parent = parent;
        let mut at = Vector3::zeros();
        let joint_nodes: Vec<_> = body.children().filter(is_joint).collect();
        for (k, jn) in joint_nodes.iter().enumerate() {
            let a = self.attrs(*jn, &childclass)?;
            let kind = if jn.has_tag_name("freejoint") {
                "free"
            } else {
                a.get("type").map(|s| s.as_str()).unwrap_or("hinge")
            };
            let jname = a
                .get("name")
                .cloned()
                .unwrap_or_else(|| format!("{name}_joint{k}"));
            let jpos = self.vec3(*jn, &a, "pos")?.unwrap_or_else(Vector3::zeros);
            let this_link = if k + 1 == joint_nodes.len() {
                name.clone()
            } else {
                format!("{name}/{jname}")
            };
            let (plink, ppose) = link_parent
                .clone()
                .expect("a body with joints has a parent link");
            let origin = ppose * Translation3::from(jpos - at);
            let mut joint = fixed_joint(&jname, &plink, &this_link, &origin);
            match kind {
                "hinge" | "slide" => {
                    let axis = self
                        .vec3(*jn, &a, "axis")?
                        .unwrap_or_else(|| Vector3::new(0.0, 0.0, 1.0));
                    let axis = axis
                        .try_normalize(1e-12)
                        .ok_or_else(|| self.bad(*jn, "axis: expected a non-zero vector"))?;
                    joint.axis = urdf_rs::Axis {
                        xyz: urdf_rs::Vec3([axis.x, axis.y, axis.z]),
                    };
                    let range = self.nums(*jn, &a, "range", 2..=2)?;
                    let limited = match a.get("limited").map(|s| s.as_str()) {
                        Some("true") => true,
                        Some("false") => false,
                        _ => self.autolimits && range.is_some(),
                    };
                    let hinge = kind == "hinge";
                    joint.joint_type = match (hinge, limited) {
                        (true, false) => urdf_rs::JointType::Continuous,
                        (true, true) => urdf_rs::JointType::Revolute,
                        (false, _) => urdf_rs::JointType::Prismatic,
                    };
                    if limited {
                        let r = range.unwrap_or_else(|| vec![0.0, 0.0]);
                        let conv = |v: f64| if hinge { self.angle(v) } else { v };
                        joint.limit.lower = conv(r[0]);
                        joint.limit.upper = conv(r[1]);
                    } else if !hinge {
                        joint.limit.lower = f64::NEG_INFINITY;
                        joint.limit.upper = f64::INFINITY;
                    }
                    if let Some(r) = self.nums(*jn, &a, "actuatorfrcrange", 2..=2)? {
                        let limited =
                            a.get("actuatorfrclimited").map(|s| s.as_str()) != Some("false");
                        if limited {
                            let e = r[0].abs().max(r[1].abs());
                            joint.limit.effort = e;
                        }
                    }
                    if let Some(d) = self.nums(*jn, &a, "damping", 1..=1)? {
                        self.joint_damping.insert(jname.clone(), d[0].max(0.0));
                    }
                    for (attr, what) in [
                        (
                            "stiffness",
                            "joint(s) with a spring (stiffness) not modelled",
                        ),
                        ("armature", "joint(s) with armature not modelled"),
                        ("frictionloss", "joint(s) with friction loss not modelled"),
                    ] {
                        if self
                            .nums(*jn, &a, attr, 1..=1)?
                            .is_some_and(|v| v[0] != 0.0)
                        {
                            self.unsupported
                                .entry(what)
                                .or_default()
                                .push(jname.clone());
                        }
                    }
                }
                "ball" | "free" => {
                    self.unsupported
                        .entry("ball or free joint(s) held fixed")
                        .or_default()
                        .push(jname.clone());
                }
                other => {
                    return Err(self.bad(
                        *jn,
                        format!("type='{other}': expected hinge, slide, ball or free"),
                    ));
                }
            }
            self.joints.push(joint);
            if k + 1 < joint_nodes.len() {
                // MuJoCo's multi-joint body has no mass between its joints; a link here
                // needs some: the default mass floor's, at the joint.
                let floor = super::MassFloor::default();
                let mut link = empty_link(&this_link);
                link.inertial = urdf_rs::Inertial {
                    origin: Default::default(),
                    mass: urdf_rs::Mass { value: floor.mass },
                    inertia: urdf_rs::Inertia {
                        ixx: floor.inertia,
                        iyy: floor.inertia,
                        izz: floor.inertia,
                        ixy: 0.0,
                        ixz: 0.0,
                        iyz: 0.0,
                    },
                };
                self.links.push(link);
                self.unsupported
                    .entry("intermediate link(s) between the joints of a body with several, given the default mass floor (0.1 g)")
                    .or_default()
                    .push(this_link.clone());
            }
            at = jpos;
            link_parent = Some((this_link, Isometry3::identity()));
        }
        if joint_nodes.is_empty()
            && let Some((plink, ppose)) = &link_parent
        {
            self.joints
                .push(fixed_joint(&format!("{name}_fixed"), plink, &name, ppose));
        }
        // The link frame is the body frame moved to the last joint's pos.
        let shift = Isometry3::from(Translation3::from(-at));
        let mut link = empty_link(&name);
        self.contents(body, &shift, &childclass, &mut link, &name)?;
        self.links.push(link);
        Ok(())
    }

    /// The geoms, inertial and child bodies of `node` (a body or a frame in one), whose
    /// frame is at `frame` in the link frame.
    fn contents(
        &mut self,
        node: roxmltree::Node,
        frame: &Isometry3<f64>,
        class: &str,
        link: &mut urdf_rs::Link,
        link_name: &str,
    ) -> Result<(), ModelError> {
        for c in node.children().filter(|n| n.is_element()) {
            match c.tag_name().name() {
                "geom" => {
                    if let Some(col) = self.geom(c, frame, class)? {
                        link.collision.push(col);
                    }
                }
                "inertial" if !self.geom_inertia => {
                    let a = self.attrs(c, class)?;
                    let p = frame * self.pose(c, &a)?;
                    let mass = self
                        .nums(c, &a, "mass", 1..=1)?
                        .ok_or_else(|| self.bad(c, "expected a mass attribute"))?[0];
                    let inertia = if let Some(d) = self.nums(c, &a, "diaginertia", 3..=3)? {
                        urdf_rs::Inertia {
                            ixx: d[0],
                            iyy: d[1],
                            izz: d[2],
                            ixy: 0.0,
                            ixz: 0.0,
                            iyz: 0.0,
                        }
                    } else if let Some(f) = self.nums(c, &a, "fullinertia", 6..=6)? {
                        urdf_rs::Inertia {
                            ixx: f[0],
                            iyy: f[1],
                            izz: f[2],
                            ixy: f[3],
                            ixz: f[4],
                            iyz: f[5],
                        }
                    } else {
                        return Err(self.bad(c, "expected diaginertia or fullinertia"));
                    };
                    link.inertial = urdf_rs::Inertial {
                        origin: pose_of(&p),
                        mass: urdf_rs::Mass { value: mass },
                        inertia,
                    };
                }
                "body" => {
                    let a = self.attrs(c, class)?;
                    let p = frame * self.pose(c, &a)?;
                    self.body(c, Some((link_name.to_string(), p)), class)?;
                }
                "frame" => {
                    let a = self.attrs(c, class)?;
                    let p = frame * self.pose(c, &a)?;
                    let fclass = c.attribute("childclass").unwrap_or(class).to_string();
                    self.contents(c, &p, &fclass, link, link_name)?;
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// A collision geom as URDF collision geometry (`None` for a visual geom or a plane).
    fn geom(
        &mut self,
        n: roxmltree::Node,
        frame: &Isometry3<f64>,
        class: &str,
    ) -> Result<Option<urdf_rs::Collision>, ModelError> {
        let a = self.attrs(n, class)?;
        let int = |k: &str| {
            a.get(k)
                .map(|s| s.trim().parse::<i64>())
                .transpose()
                .map_err(|_| self.bad(n, format!("{k}: expected an integer")))
        };
        let contype = int("contype")?.unwrap_or(1);
        let conaffinity = int("conaffinity")?.unwrap_or(1);
        if contype == 0 && conaffinity == 0 {
            return Ok(None);
        }
        let kind = a.get("type").map(|s| s.as_str()).unwrap_or("sphere");
        let size = self.nums(n, &a, "size", 1..=3)?.unwrap_or_default();
        let s = |k: usize| size.get(k).copied().unwrap_or(0.0);
        let fromto = self.nums(n, &a, "fromto", 6..=6)?;
        let mut pose = frame * self.pose(n, &a)?;
        let geometry = match kind {
            "sphere" => urdf_rs::Geometry::Sphere { radius: s(0) },
            "capsule" | "cylinder" => {
                let half = if let Some(ft) = &fromto {
                    let p0 = Vector3::new(ft[0], ft[1], ft[2]);
                    let p1 = Vector3::new(ft[3], ft[4], ft[5]);
                    let d = p1 - p0;
                    let rot =
                        UnitQuaternion::rotation_between(&Vector3::z(), &d).unwrap_or_else(|| {
                            UnitQuaternion::from_axis_angle(
                                &Vector3::x_axis(),
                                std::f64::consts::PI,
                            )
                        });
                    pose = frame * Isometry3::from_parts(Translation3::from((p0 + p1) * 0.5), rot);
                    d.norm() * 0.5
                } else {
                    s(1)
                };
                if kind == "capsule" {
                    urdf_rs::Geometry::Capsule {
                        radius: s(0),
                        length: 2.0 * half,
                    }
                } else {
                    urdf_rs::Geometry::Cylinder {
                        radius: s(0),
                        length: 2.0 * half,
                    }
                }
            }
            "box" => urdf_rs::Geometry::Box {
                size: urdf_rs::Vec3([2.0 * s(0), 2.0 * s(1), 2.0 * s(2)]),
            },
            "mesh" => {
                let Some(mname) = a.get("mesh") else {
                    return Err(self.bad(n, "type='mesh' needs a mesh attribute"));
                };
                let Some(asset) = self.meshes.get(mname) else {
                    let mut known: Vec<&str> = self.meshes.keys().map(|s| s.as_str()).collect();
                    known.sort();
                    return Err(self.bad(
                        n,
                        format!(
                            "mesh '{mname}' is not an <asset> mesh (expected one of: {})",
                            known.join(", ")
                        ),
                    ));
                };
                urdf_rs::Geometry::Mesh {
                    filename: asset.file.display().to_string(),
                    scale: Some(urdf_rs::Vec3(asset.scale)),
                }
            }
            "plane" => {
                let el = self.el(n);
                self.unsupported
                    .entry("plane geom(s) inside a body skipped")
                    .or_default()
                    .push(el);
                return Ok(None);
            }
            other => {
                return Err(self.bad(
                    n,
                    format!(
                        "type='{other}' is not supported as collision geometry (expected sphere, capsule, cylinder, box or mesh; give it contype=\"0\" conaffinity=\"0\" to make it visual)"
                    ),
                ));
            }
        };
        Ok(Some(urdf_rs::Collision {
            name: n.attribute("name").map(str::to_string),
            origin: pose_of(&pose),
            geometry,
        }))
    }

    fn actuators(&mut self, root: roxmltree::Node) -> Result<(), ModelError> {
        let mut servos: BTreeMap<String, ActuatorOverride> = BTreeMap::new();
        let joints: std::collections::HashSet<String> =
            self.joints.iter().map(|j| j.name.clone()).collect();
        for act in root.children().filter(|n| n.has_tag_name("actuator")) {
            for n in act.children().filter(|n| n.is_element()) {
                let a = self.attrs(n, "main")?;
                let tag = n.tag_name().name();
                let el = self.el(n);
                let Some(joint) = a.get("joint") else {
                    self.unsupported
                        .entry("actuator(s) not on a joint (tendon, site or body) not imported")
                        .or_default()
                        .push(el);
                    continue;
                };
                if !joints.contains(joint) {
                    return Err(
                        self.bad(n, format!("joint '{joint}' is not a joint of this model"))
                    );
                }
                let gear = self.nums(n, &a, "gear", 1..=6)?.map_or(1.0, |g| g[0]);
                let (kp, kv) = match tag {
                    "position" => (
                        self.nums(n, &a, "kp", 1..=1)?.map_or(1.0, |v| v[0]),
                        self.nums(n, &a, "kv", 1..=1)?.map_or(0.0, |v| v[0]),
                    ),
                    "general" => {
                        let affine = a.get("biastype").map(|s| s.as_str()) == Some("affine");
                        let gain = self.nums(n, &a, "gainprm", 1..=10)?.unwrap_or(vec![1.0]);
                        let bias = self.nums(n, &a, "biasprm", 1..=10)?.unwrap_or_default();
                        let b = |k: usize| bias.get(k).copied().unwrap_or(0.0);
                        if !affine || (gain[0] + b(1)).abs() > 1e-9 * gain[0].abs().max(1.0) {
                            self.unsupported
                                .entry("general actuator(s) that are not position servos (gain = -bias[1]) not imported")
                                .or_default()
                                .push(el);
                            continue;
                        }
                        (gain[0], -b(2))
                    }
                    _ => {
                        self.unsupported
                            .entry("actuator(s) that are not position servos (motor, velocity, ...) not imported; their joints use hand.toml's [actuator] gains")
                            .or_default()
                            .push(el);
                        continue;
                    }
                };
                if !(kp.is_finite() && kp > 0.0 && kv.is_finite() && kv >= 0.0) {
                    return Err(self.bad(
                        n,
                        format!("expected kp > 0 and kv >= 0, got kp={kp}, kv={kv}"),
                    ));
                }
                let limited = match a.get("forcelimited").map(|s| s.as_str()) {
                    Some("true") => true,
                    Some("false") => false,
                    _ => a.contains_key("forcerange"),
                };
                let cap = if limited {
                    let r = self
                        .nums(n, &a, "forcerange", 2..=2)?
                        .ok_or_else(|| self.bad(n, "forcelimited needs a forcerange"))?;
                    Some(r[0].abs().max(r[1].abs()) * gear.abs())
                } else {
                    None
                };
                let g2 = gear * gear;
                if servos.contains_key(joint) {
                    return Err(
                        self.bad(n, format!("joint '{joint}' has a second position actuator"))
                    );
                }
                servos.insert(
                    joint.clone(),
                    ActuatorOverride {
                        stiffness: Some(kp * g2),
                        damping: Some(kv * g2),
                        max_torque: cap,
                    },
                );
            }
        }
        let mut unactuated = Vec::new();
        for j in &mut self.joints {
            if j.joint_type == urdf_rs::JointType::Fixed {
                continue;
            }
            match servos.get(&j.name) {
                Some(s) => {
                    if j.limit.effort == 0.0
                        && let Some(c) = s.max_torque
                    {
                        j.limit.effort = c;
                    }
                }
                None => unactuated.push(j.name.clone()),
            }
        }
        if !unactuated.is_empty() {
            self.warnings.push(format!(
                "{}: {} joint(s) without a position actuator, servoed with hand.toml's [actuator] gains: {}",
                self.path.display(),
                unactuated.len(),
                unactuated.join(", ")
            ));
        }
        self.servos = servos;
        Ok(())
    }

    /// Each actuated joint's servo: the actuator's gains, the joint's own damping added.
    fn gains(&self) -> BTreeMap<String, ActuatorOverride> {
        self.servos
            .iter()
            .map(|(j, s)| {
                let d = self.joint_damping.get(j).copied().unwrap_or(0.0);
                (
                    j.clone(),
                    ActuatorOverride {
                        stiffness: s.stiffness,
                        damping: s.damping.map(|v| v + d),
                        max_torque: s.max_torque,
                    },
                )
            })
            .collect()
    }

    fn contact(&mut self, root: roxmltree::Node) -> Result<(), ModelError> {
        let mut pairs = 0;
        for c in root.children().filter(|n| n.has_tag_name("contact")) {
            for e in c.children().filter(|n| n.is_element()) {
                match e.tag_name().name() {
                    "exclude" => {
                        for k in ["body1", "body2"] {
                            let Some(b) = e.attribute(k) else {
                                return Err(self.bad(e, format!("expected a {k} attribute")));
                            };
                            if !self.bodies.iter().any(|x| x == b) {
                                return Err(
                                    self.bad(e, format!("{k}='{b}' is not a body of this model"))
                                );
                            }
                        }
                        pairs += 1;
                    }
                    _ => {
                        let el = self.el(e);
                        self.unsupported
                            .entry("<contact> pair(s) not imported (contact parameters come from the scenario)")
                            .or_default()
                            .push(el)
                    }
                }
            }
        }
        if pairs > 0 {
            self.warnings.push(format!(
                "{}: {pairs} <exclude> contact pair(s) read: the hand's links never touch each other in tactile-grasp, so every pair is excluded already",
                self.path.display()
            ));
        }
        Ok(())
    }
}

/// A fixed URDF joint from `parent` to `child` at `origin` (the moving kinds fill in their
/// type, axis and limits).
fn fixed_joint(name: &str, parent: &str, child: &str, origin: &Isometry3<f64>) -> urdf_rs::Joint {
    urdf_rs::Joint {
        name: name.to_string(),
        joint_type: urdf_rs::JointType::Fixed,
        origin: pose_of(origin),
        parent: urdf_rs::LinkName {
            link: parent.to_string(),
        },
        child: urdf_rs::LinkName {
            link: child.to_string(),
        },
        axis: Default::default(),
        limit: urdf_rs::JointLimit {
            lower: 0.0,
            upper: 0.0,
            effort: 0.0,
            velocity: 0.0,
            acceleration: f64::INFINITY,
            deceleration: f64::INFINITY,
            jerk: f64::INFINITY,
        },
        calibration: None,
        dynamics: None,
        mimic: None,
        safety_controller: None,
    }
}

/// An isometry as a URDF origin (xyz, roll-pitch-yaw about fixed x, y, z).
fn pose_of(p: &Isometry3<f64>) -> urdf_rs::Pose {
    let (r, pi, y) = p.rotation.euler_angles();
    let t = p.translation.vector;
    urdf_rs::Pose {
        xyz: urdf_rs::Vec3([t.x, t.y, t.z]),
        rpy: urdf_rs::Vec3([r, pi, y]),
    }
}
