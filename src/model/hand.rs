//! The hand description file, `hand.toml`, beside the URDF.
//!
//! ```toml
//! urdf = "four_finger.urdf"        # relative to this file; or mjcf = "hand.xml" (MuJoCo)
//! density = 1100.0                 # kg/m³, for links without <inertial> (default 1000)
//!
//! [joint_defaults]                 # used where the URDF says effort="0" or has no limits
//! effort = 0.7                     # N·m (default 0.7)
//! velocity = 6.0                   # rad/s (default 6.0)
//! lower = -0.5                     # rad (default -1.5708)
//! upper = 1.6                      # rad (default 1.5708)
//!
//! [actuator]                       # position servo of every joint
//! stiffness = 3.0                  # N·m/rad (default 3.0)
//! damping = 0.05                   # N·m·s/rad (default 0.05)
//! # max_torque = 0.7               # N·m (default: the joint's effort)
//! [actuator.joints.thumb_mcp]      # per-joint overrides
//! stiffness = 9.0
//!
//! [[pads]]
//! name = "index"
//! link = "index_tip"
//! shape = { type = "sphere_cap", radius = 0.012, half_angle = 1.2 }
//! origin = { xyz = [0, 0, 0], rpy = [0, 0, 0] }  # pad frame in the link frame; z is outward
//! taxels = { rows = 8, cols = 8 }  # taxel grid and skin (see TaxelGrid)
//!
//! [mass_floor]                     # least mass properties of a moving link
//! mass = 1e-4                      # kg (default 1e-4; 0 turns it off)
//! inertia = 1e-9                   # kg·m², principal moments (default 1e-9)
//!
//! [poses.open]                     # required; joints not named are 0
//! index_mcp = 0.0
//! ```

use super::ModelError;
use super::error::one_line;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Defaults for joints whose URDF limits are missing or zero.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointDefaults {
    /// Effort limit, N·m, where the URDF says `effort="0"` (default 0.7).
    pub effort: f64,
    /// Velocity limit, rad/s, where the URDF says `velocity="0"` (default 6.0).
    pub velocity: f64,
    /// Lower limit, rad, for a revolute joint without limits (default −π/2).
    pub lower: f64,
    /// Upper limit, rad, for a revolute joint without limits (default π/2).
    pub upper: f64,
}

impl Default for JointDefaults {
    fn default() -> Self {
        JointDefaults {
            effort: 0.7,
            velocity: 6.0,
            lower: -std::f64::consts::FRAC_PI_2,
            upper: std::f64::consts::FRAC_PI_2,
        }
    }
}

/// Per-joint override of the actuator defaults.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorOverride {
    /// Position gain, N·m/rad.
    pub stiffness: Option<f64>,
    /// Velocity gain, N·m·s/rad.
    pub damping: Option<f64>,
    /// Torque cap, N·m.
    pub max_torque: Option<f64>,
}

/// Position-servo gains of the joints.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorConfig {
    /// Position gain, N·m/rad (default 3.0).
    pub stiffness: f64,
    /// Velocity gain, N·m·s/rad (default 0.05).
    pub damping: f64,
    /// Torque cap, N·m (default: each joint's effort limit).
    pub max_torque: Option<f64>,
    /// Overrides by joint name.
    pub joints: BTreeMap<String, ActuatorOverride>,
}

impl Default for ActuatorConfig {
    fn default() -> Self {
        ActuatorConfig {
            stiffness: 3.0,
            damping: 0.05,
            max_torque: None,
            joints: BTreeMap::new(),
        }
    }
}

/// The surface a pad's taxels lie on, in the pad frame (z outward at the pad centre).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum PadShape {
    /// A spherical cap of a sphere centred at the pad origin, around +z.
    SphereCap {
        /// Sphere radius, m.
        radius: f64,
        /// Half opening angle of the cap, rad (default 1.0).
        #[serde(default = "default_half_angle")]
        half_angle: f64,
    },
    /// A patch of a cylinder whose axis is the pad's x axis through the origin, around +z.
    CylinderPatch {
        /// Cylinder radius, m.
        radius: f64,
        /// Length along x, m.
        length: f64,
        /// Half angular extent around x, rad (default 1.0).
        #[serde(default = "default_half_angle")]
        half_angle: f64,
    },
    /// A flat rectangle in the pad's xy plane, facing +z.
    Flat {
        /// Size along x and y, m.
        size: [f64; 2],
    },
}

fn default_half_angle() -> f64 {
    1.0
}

impl PadShape {
    /// The centre of the sensing surface in the pad frame, m: on +z, at the radius of a
    /// cap or a cylinder patch, at the origin of a flat pad.
    pub fn centre(&self) -> nalgebra::Point3<f64> {
        match *self {
            PadShape::SphereCap { radius, .. } | PadShape::CylinderPatch { radius, .. } => {
                nalgebra::Point3::new(0.0, 0.0, radius)
            }
            PadShape::Flat { .. } => nalgebra::Point3::origin(),
        }
    }
}

/// How far off a pad's surface, along its normal, a contact point may lie and still be
/// sensed by it, m (3 mm: a skin a few millimetres thick, solver penetrations below 1 mm).
pub const SENSING_DEPTH: f64 = 0.003;

/// How far beyond the edge of a pad's patch, along the surface, a contact point may lie and
/// still be sensed by it, m (1 mm: the skin's edge taxels deform under a load that close).
pub const SENSING_EDGE: f64 = 0.001;

impl PadShape {
    /// Whether a point (pad frame, m) lies on the sensing surface: within
    /// [`SENSING_DEPTH`] of the surface along its normal and within [`SENSING_EDGE`] of the
    /// patch along it. Contacts elsewhere on the pad's link are not sensed.
    pub fn senses(&self, p: &nalgebra::Point3<f64>) -> bool {
        match *self {
            PadShape::SphereCap { radius, half_angle } => {
                let r = p.coords.norm();
                if (r - radius).abs() > SENSING_DEPTH || r == 0.0 {
                    return false;
                }
                let angle = (p.z / r).clamp(-1.0, 1.0).acos();
                angle <= half_angle + SENSING_EDGE / radius
            }
            PadShape::CylinderPatch {
                radius,
                length,
                half_angle,
            } => {
                let r = p.y.hypot(p.z);
                if (r - radius).abs() > SENSING_DEPTH || r == 0.0 {
                    return false;
                }
                let angle = p.y.atan2(p.z).abs();
                p.x.abs() <= 0.5 * length + SENSING_EDGE
                    && angle <= half_angle + SENSING_EDGE / radius
            }
            PadShape::Flat { size } => {
                p.z.abs() <= SENSING_DEPTH
                    && p.x.abs() <= 0.5 * size[0] + SENSING_EDGE
                    && p.y.abs() <= 0.5 * size[1] + SENSING_EDGE
            }
        }
    }
}

/// The taxel grid and skin of a pad.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TaxelGrid {
    /// Rows (default 8).
    pub rows: usize,
    /// Columns (default 8).
    pub cols: usize,
    /// Elastomer skin thickness, m (default 0.002).
    pub skin_thickness: f64,
    /// Skin Young's modulus, Pa (default 2e5, a soft silicone). The skin is an elastic
    /// foundation of stiffness `modulus / skin_thickness` (Pa per m of indentation).
    pub modulus: f64,
    /// Whether each taxel also measures tangential traction (default false: pressure only,
    /// shear is read from the centre-of-pressure shift).
    pub three_axis: bool,
    /// Tangential stiffness of the skin, N/m (default 2000): a tangential force `f_t`
    /// shifts the pressure pattern by `f_t / shear_stiffness` on pressure-only pads.
    pub shear_stiffness: f64,
}

impl Default for TaxelGrid {
    fn default() -> Self {
        TaxelGrid {
            rows: 8,
            cols: 8,
            skin_thickness: 0.002,
            modulus: 2e5,
            three_axis: false,
            shear_stiffness: 2000.0,
        }
    }
}

/// A pose as in URDF: translation then roll-pitch-yaw (fixed axes x, y, z).
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Origin {
    /// Translation, m.
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw, rad.
    pub rpy: [f64; 3],
}

impl Origin {
    /// As an isometry.
    pub fn to_isometry(self) -> Isometry3<f64> {
        rpy_isometry(self.xyz, self.rpy)
    }
}

/// URDF pose convention: `R = Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn rpy_isometry(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// A sensor pad as described in `hand.toml`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PadDescription {
    /// Pad name (unique).
    pub name: String,
    /// The URDF link carrying the pad.
    pub link: String,
    /// Pad surface.
    pub shape: PadShape,
    /// Pad frame in the link frame (default identity).
    #[serde(default)]
    pub origin: Origin,
    /// Taxel grid (default 8 × 8, 2 mm skin).
    #[serde(default)]
    pub taxels: TaxelGrid,
}

/// The contents of `hand.toml`. Paths are resolved against the file's folder.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandDescription {
    /// The robot file, `urdf = "..."` or `mjcf = "..."` (either key takes either format:
    /// the file's root element, `<robot>` or `<mujoco>`, decides); resolved against this
    /// file's folder at load.
    #[serde(alias = "mjcf")]
    pub urdf: PathBuf,
    /// Density used for links without `<inertial>`, kg/m³ (default 1000).
    #[serde(default = "default_density")]
    pub density: f64,
    /// Defaults for missing or zero joint limits.
    #[serde(default)]
    pub joint_defaults: JointDefaults,
    /// Servo gains.
    #[serde(default)]
    pub actuator: ActuatorConfig,
    /// Fingertip pads.
    #[serde(default)]
    pub pads: Vec<PadDescription>,
    /// Named poses, joint name → value; must contain `open`.
    pub poses: BTreeMap<String, BTreeMap<String, f64>>,
    /// Split every non-convex collision mesh into convex parts (Parry's VHACD) instead of
    /// taking its convex hull (default false: one hull per mesh). Slower to load; each part
    /// is a collision shape of its link.
    #[serde(default)]
    pub decompose_meshes: bool,
    /// The least mass and principal moment of a moving link (default
    /// [`MassFloor::default`]; zeros turn the floor off, for a study of the raw values).
    #[serde(default)]
    pub mass_floor: MassFloor,
    /// ROS package folders by name, for `package://NAME/...` mesh paths (relative paths
    /// resolve against this file's folder; default none). Searched before the folders in
    /// `ROS_PACKAGE_PATH` and the URDF's own ancestors.
    #[serde(default)]
    pub packages: BTreeMap<String, PathBuf>,
    /// The file this came from (set by [`HandDescription::load`]).
    #[serde(skip)]
    pub source: PathBuf,
}

/// `[mass_floor]`: the least mass properties of a moving link. Below them a near-massless
/// link (a sensor frame, a CAD stand-in) makes the solver's effective mass matrix singular
/// and the world diverge; they are raised to the floor with a warning.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MassFloor {
    /// Least mass, kg (default 1e-4: 0.1 g).
    pub mass: f64,
    /// Least principal moment of inertia about the centre of mass, kg·m² (default 1e-9:
    /// a 0.1 g ball of 5 mm radius).
    pub inertia: f64,
}

impl Default for MassFloor {
    fn default() -> Self {
        MassFloor {
            mass: 1e-4,
            inertia: 1e-9,
        }
    }
}

/// Density of links without `<inertial>` when `hand.toml` names none, kg/m³.
pub const DEFAULT_DENSITY: f64 = 1000.0;

fn default_density() -> f64 {
    DEFAULT_DENSITY
}

impl HandDescription {
    /// The description of `urdf` a hand.toml with only `urdf`, `[packages]` and these pads
    /// would give: every default, an `open` pose naming no joint (as `hand init` and
    /// `hand survey` load a URDF before any hand.toml exists).
    pub fn for_urdf(
        urdf: &Path,
        packages: BTreeMap<String, PathBuf>,
        pads: Vec<PadDescription>,
    ) -> Self {
        HandDescription {
            urdf: urdf.to_path_buf(),
            density: DEFAULT_DENSITY,
            joint_defaults: Default::default(),
            actuator: Default::default(),
            pads,
            poses: BTreeMap::from([("open".to_string(), BTreeMap::new())]),
            decompose_meshes: false,
            mass_floor: Default::default(),
            packages,
            source: urdf.to_path_buf(),
        }
    }

    /// Reads and validates `hand.toml`; `urdf` is resolved against the file's folder.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let text = crate::validate::read_text_capped(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses `text` as if it were the file at `path`.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ModelError> {
        let mut desc: HandDescription = toml::from_str(text).map_err(|e| {
            let (line, col) = e.span().map(|s| line_col(text, s.start)).unwrap_or((1, 1));
            ModelError::Toml {
                path: path.to_path_buf(),
                line,
                col,
                msg: one_line(e.message()),
            }
        })?;
        desc.source = path.to_path_buf();
        let dir = path.parent().unwrap_or(Path::new("."));
        if desc.urdf.is_relative() {
            desc.urdf = dir.join(&desc.urdf);
        }
        for p in desc.packages.values_mut() {
            if p.is_relative() {
                *p = dir.join(&*p);
            }
        }
        desc.validate()?;
        Ok(desc)
    }

    fn validate(&self) -> Result<(), ModelError> {
        let p = &self.source;
        let positive = |v: f64, what: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ModelError::invalid(
                    p,
                    what,
                    format!("expected a finite value > 0, got {v}"),
                ))
            }
        };
        let nonneg = |v: f64, what: &str| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(ModelError::invalid(
                    p,
                    what,
                    format!("expected a finite value >= 0, got {v}"),
                ))
            }
        };
        positive(self.density, "density")?;
        nonneg(self.mass_floor.mass, "mass_floor.mass")?;
        nonneg(self.mass_floor.inertia, "mass_floor.inertia")?;
        if self.mass_floor.mass > 1.0 || self.mass_floor.inertia > 1e-3 {
            return Err(ModelError::invalid(
                p,
                "mass_floor",
                format!(
                    "expected a floor of at most 1 kg and 1e-3 kg m^2, got {} kg and {} kg m^2",
                    self.mass_floor.mass, self.mass_floor.inertia
                ),
            ));
        }
        positive(self.joint_defaults.effort, "joint_defaults.effort")?;
        positive(self.joint_defaults.velocity, "joint_defaults.velocity")?;
        let jd = &self.joint_defaults;
        if !(jd.lower.is_finite() && jd.upper.is_finite() && jd.lower <= jd.upper) {
            return Err(ModelError::invalid(
                p,
                "joint_defaults",
                format!(
                    "expected finite lower <= upper, got {} > {}",
                    jd.lower, jd.upper
                ),
            ));
        }
        positive(self.actuator.stiffness, "actuator.stiffness")?;
        nonneg(self.actuator.damping, "actuator.damping")?;
        if let Some(t) = self.actuator.max_torque {
            positive(t, "actuator.max_torque")?;
        }
        for (j, o) in &self.actuator.joints {
            if let Some(v) = o.stiffness {
                positive(v, &format!("actuator.joints.{j}.stiffness"))?;
            }
            if let Some(v) = o.damping {
                nonneg(v, &format!("actuator.joints.{j}.damping"))?;
            }
            if let Some(v) = o.max_torque {
                positive(v, &format!("actuator.joints.{j}.max_torque"))?;
            }
        }
        let mut names = std::collections::BTreeSet::new();
        for (i, pad) in self.pads.iter().enumerate() {
            let el = format!("pads[{i}] ('{}')", pad.name);
            if !names.insert(pad.name.clone()) {
                return Err(ModelError::invalid(p, el, "duplicate pad name"));
            }
            match &pad.shape {
                PadShape::SphereCap { radius, half_angle } => {
                    positive(*radius, &format!("{el}.shape.radius"))?;
                    angle(p, *half_angle, &format!("{el}.shape.half_angle"))?;
                }
                PadShape::CylinderPatch {
                    radius,
                    length,
                    half_angle,
                } => {
                    positive(*radius, &format!("{el}.shape.radius"))?;
                    positive(*length, &format!("{el}.shape.length"))?;
                    angle(p, *half_angle, &format!("{el}.shape.half_angle"))?;
                }
                PadShape::Flat { size } => {
                    positive(size[0], &format!("{el}.shape.size[0]"))?;
                    positive(size[1], &format!("{el}.shape.size[1]"))?;
                }
            }
            if !pad
                .origin
                .xyz
                .iter()
                .chain(&pad.origin.rpy)
                .all(|v| v.is_finite())
            {
                return Err(ModelError::invalid(
                    p,
                    format!("{el}.origin"),
                    "expected finite numbers",
                ));
            }
            let t = &pad.taxels;
            if !(1..=64).contains(&t.rows) || !(1..=64).contains(&t.cols) {
                return Err(ModelError::invalid(
                    p,
                    format!("{el}.taxels"),
                    format!("expected 1..=64 rows and cols, got {}x{}", t.rows, t.cols),
                ));
            }
            positive(t.skin_thickness, &format!("{el}.taxels.skin_thickness"))?;
            positive(t.modulus, &format!("{el}.taxels.modulus"))?;
            positive(t.shear_stiffness, &format!("{el}.taxels.shear_stiffness"))?;
        }
        if !self.poses.contains_key("open") {
            return Err(ModelError::invalid(
                p,
                "poses",
                "expected a [poses.open] table (the open hand)",
            ));
        }
        for (name, pose) in &self.poses {
            for (j, v) in pose {
                if !v.is_finite() {
                    return Err(ModelError::invalid(
                        p,
                        format!("poses.{name}.{j}"),
                        format!("expected a finite joint value, got {v}"),
                    ));
                }
            }
        }
        Ok(())
    }
}

fn angle(p: &Path, v: f64, what: &str) -> Result<(), ModelError> {
    if v.is_finite() && v > 0.0 && v <= std::f64::consts::PI {
        Ok(())
    } else {
        Err(ModelError::invalid(
            p,
            what,
            format!("expected an angle in (0, pi] rad, got {v}"),
        ))
    }
}

/// 1-based line and column of a byte offset in `text`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

#[cfg(test)]
mod sensing_surface_tests {
    use super::*;
    use nalgebra::Point3;

    #[test]
    fn a_sphere_cap_senses_its_cap_and_not_the_rest_of_the_sphere() {
        let cap = PadShape::SphereCap {
            radius: 0.012,
            half_angle: 0.6,
        };
        let at = |angle: f64, r: f64| Point3::new(r * angle.sin(), 0.0, r * angle.cos());
        assert!(cap.senses(&at(0.0, 0.012)));
        assert!(cap.senses(&at(0.59, 0.0115)));
        // 1 mm of arc beyond the edge is the tolerance: 0.6 + 0.001 / 0.012 = 0.683 rad.
        assert!(cap.senses(&at(0.68, 0.012)));
        assert!(!cap.senses(&at(0.69, 0.012)));
        assert!(!cap.senses(&at(1.5, 0.012)));
        assert!(!cap.senses(&at(0.0, 0.012 + 0.0031)));
        assert!(!cap.senses(&Point3::origin()));
    }

    #[test]
    fn a_cylinder_patch_and_a_flat_patch_sense_their_extent() {
        let cyl = PadShape::CylinderPatch {
            radius: 0.01,
            length: 0.02,
            half_angle: 0.5,
        };
        assert!(cyl.senses(&Point3::new(0.0105, 0.0, 0.01)));
        assert!(!cyl.senses(&Point3::new(0.0115, 0.0, 0.01)));
        assert!(cyl.senses(&Point3::new(
            0.0,
            0.01 * 0.55_f64.sin(),
            0.01 * 0.55_f64.cos()
        )));
        assert!(!cyl.senses(&Point3::new(
            0.0,
            0.01 * 0.7_f64.sin(),
            0.01 * 0.7_f64.cos()
        )));
        let flat = PadShape::Flat { size: [0.02, 0.01] };
        assert!(flat.senses(&Point3::new(0.0105, 0.0055, 0.002)));
        assert!(!flat.senses(&Point3::new(0.0115, 0.0, 0.0)));
        assert!(!flat.senses(&Point3::new(0.0, 0.0, 0.0035)));
    }
}
