//! The scenario schema. Units: m, kg, s, N, rad, Pa.

use super::{ScenarioError, locate};
use crate::estimate::EstimatorConfig;
use crate::grasp::{GraspSetup, HoldTest};
use crate::model::HandModel;
use crate::refine::{ControllerConfig, ControllerKind};
#[cfg(doc)]
use crate::refine::{CostConfig, ForceConfig};
use crate::runner::{TrialConfig, TrialOutcome};
use crate::sim::{HandPlacement, ObjectShape, ObjectSpec, WorldConfig};
use crate::tactile::SensorModel;
use crate::timeline::{Perturbation, Timeline};
use crate::validate::FieldError;
use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A pose: translation then roll-pitch-yaw (URDF convention).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PoseSpec {
    /// Translation, m (default 0).
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw, rad (default 0).
    pub rpy: [f64; 3],
}

impl PoseSpec {
    /// As an isometry.
    pub fn isometry(&self) -> Isometry3<f64> {
        crate::model::rpy_isometry(self.xyz, self.rpy)
    }
}

/// `[world]`: integration settings.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct WorldSpec {
    /// Time step, s, in [1e-5, 0.01] ([`WorldConfig::dt`]).
    pub dt: f64,
    /// Gravity, m/s², each component within ±100 ([`WorldConfig::gravity`]).
    pub gravity: [f64; 3],
    /// Solver iterations (substeps) per step, 1..=64 ([`WorldConfig::solver_iterations`]).
    pub solver_iterations: usize,
    /// Inner PGS iterations per substep, 1..=64 ([`WorldConfig::pgs_iterations`]).
    pub pgs_iterations: usize,
    /// Friction in the position-correction pass too
    /// ([`WorldConfig::friction_in_bias_pass`]).
    pub friction_in_bias_pass: bool,
    /// Friction of the hand's surfaces, in [0, 10]; a contact uses min(hand, object)
    /// ([`WorldConfig::hand_friction`]).
    pub hand_friction: f64,
}

impl Default for WorldSpec {
    fn default() -> Self {
        let w = WorldConfig::default();
        WorldSpec {
            dt: w.dt,
            gravity: w.gravity,
            solver_iterations: w.solver_iterations,
            pgs_iterations: w.pgs_iterations,
            friction_in_bias_pass: w.friction_in_bias_pass,
            hand_friction: w.hand_friction,
        }
    }
}

/// `[hand]`: which hand and where.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HandSpec {
    /// The hand description (`hand.toml`), relative to the scenario file.
    pub file: PathBuf,
    /// Palm pose in the world (default identity; z is up, the table top is at z = 0).
    #[serde(default)]
    pub palm: PoseSpec,
}

/// The object's shape.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeSpec {
    /// A box of full size `size`, m.
    Box {
        /// Full size along x, y, z, m.
        size: [f64; 3],
    },
    /// A sphere.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
    /// A cylinder along z.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Full height, m.
        height: f64,
    },
    /// A capsule along z.
    Capsule {
        /// Radius, m.
        radius: f64,
        /// Full height of the cylindrical part, m.
        height: f64,
    },
    /// An STL mesh: its convex hull, or the triangle mesh itself when `convex = false`.
    Mesh {
        /// The STL file, relative to the scenario.
        file: PathBuf,
        /// Scale per axis (default 1).
        #[serde(default = "ones")]
        scale: [f64; 3],
        /// Hull (default) or trimesh.
        #[serde(default = "yes")]
        convex: bool,
    },
}

fn ones() -> [f64; 3] {
    [1.0; 3]
}

fn yes() -> bool {
    true
}

/// `[object]`: the object to grasp (one per trial).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpecToml {
    /// Shape.
    pub shape: ShapeSpec,
    /// Mass, kg.
    pub mass: f64,
    /// Friction coefficient, in [0, 10] (default [`crate::sim::DEFAULT_FRICTION`]).
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Restitution (default 0).
    #[serde(default)]
    pub restitution: f64,
    /// Initial pose in the world, resting on the table (z = 0).
    #[serde(default)]
    pub pose: PoseSpec,
    /// Where the object really is relative to `pose` when the hand closes (the executed
    /// grasp differs from the plan; default none). Keep it on the table.
    #[serde(default)]
    pub pose_error: PoseSpec,
    /// Scale of the real object against the planned one (default 1).
    #[serde(default = "one")]
    pub scale: f64,
}

fn one() -> f64 {
    1.0
}

impl ObjectSpecToml {
    /// Checks every value against its plausible range; keys relative to the table.
    pub fn validate(&self) -> Result<(), FieldError> {
        use crate::validate::{bounded3, limits, positive_up_to, unit_interval, within};
        positive_up_to(self.mass, limits::MASS, "mass", "a mass", "kg")?;
        within(
            self.friction,
            0.0,
            limits::FRICTION,
            "friction",
            "a friction coefficient",
            "",
        )?;
        unit_interval(self.restitution, "restitution")?;
        let len = |v: f64, k: &str| positive_up_to(v, limits::LENGTH, k, "a length", "m");
        match &self.shape {
            ShapeSpec::Box { size } => {
                for v in size {
                    len(*v, "shape.size")?;
                }
            }
            ShapeSpec::Sphere { radius } => len(*radius, "shape.radius")?,
            ShapeSpec::Cylinder { radius, height } | ShapeSpec::Capsule { radius, height } => {
                len(*radius, "shape.radius")?;
                len(*height, "shape.height")?;
            }
            ShapeSpec::Mesh { scale, .. } => {
                for v in scale {
                    positive_up_to(*v, 1000.0, "shape.scale", "a mesh scale", "")?;
                }
            }
        }
        positive_up_to(self.scale, 10.0, "scale", "a scale", "")?;
        let angle = 2.0 * std::f64::consts::PI;
        bounded3(
            &self.pose.xyz,
            limits::LENGTH,
            "pose.xyz",
            "a position",
            "m",
        )?;
        bounded3(&self.pose.rpy, angle, "pose.rpy", "angles", "rad")?;
        bounded3(
            &self.pose_error.xyz,
            limits::LENGTH,
            "pose_error.xyz",
            "a position",
            "m",
        )?;
        bounded3(
            &self.pose_error.rpy,
            angle,
            "pose_error.rpy",
            "angles",
            "rad",
        )?;
        Ok(())
    }
}

fn default_friction() -> f64 {
    crate::sim::DEFAULT_FRICTION
}

/// `[grasp]`: the planned grasp and the closing phase.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GraspSpec {
    /// A named pose of the hand (`[poses.NAME]` in hand.toml) ...
    pub pose: Option<String>,
    /// ... or explicit joint values (joints not named keep the open pose).
    pub joints: Option<BTreeMap<String, f64>>,
    /// Then push pads this far further along their normals, m (default 0).
    #[serde(default)]
    pub squeeze: f64,
    /// Which pads the squeeze pushes, by name (default: every pad).
    pub squeeze_pads: Option<Vec<String>>,
    /// Instead of `pose`/`joints`: close each finger towards this named pose until its pad
    /// touches (by the tactile contact flag), then push `squeeze` m along the normals.
    pub close_toward: Option<String>,
    /// Ramp time from the open pose to the grasp, s, in [0, 60] (default
    /// [`HoldTest::close_time`]).
    #[serde(default = "d_close")]
    pub close_time: f64,
    /// Time closed on the table before it is removed, s, in [0, 60] (default
    /// [`HoldTest::squeeze_time`]).
    #[serde(default = "d_squeeze")]
    pub squeeze_time: f64,
    /// Settling time after the table is removed, s, in [0, 60] (default
    /// [`HoldTest::settle_time`]).
    #[serde(default = "d_settle")]
    pub settle_time: f64,
    /// Where the plan comes from: `"model"`, the grasp as planned (the pads' first contacts
    /// with the object at its nominal pose and size along the closing path), or
    /// `"settled"`, the executed grasp once it has settled (default `"settled"`).
    #[serde(default)]
    pub plan: PlanSource,
}

/// Where a trial's plan comes from (`[grasp] plan`).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PlanSource {
    /// The grasp as planned, from the model (`GraspSetup::model_plan`).
    Model,
    /// The executed grasp, recorded from the estimates after settling.
    #[default]
    Settled,
}

fn d_close() -> f64 {
    HoldTest::default().close_time
}
fn d_squeeze() -> f64 {
    HoldTest::default().squeeze_time
}
fn d_settle() -> f64 {
    HoldTest::default().settle_time
}

/// `[sensor]`: the sensor model of every pad: a named `preset` (default `ideal`: every
/// part off), with any field given here overriding it (see `tactile::SensorModel` for the
/// meaning of each field and `tactile::SensorPreset` for the presets).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpec {
    /// `ideal`, `capacitive_fingertip` or `magnetic_3axis` (default `ideal`).
    pub preset: Option<crate::tactile::SensorPreset>,
    /// Relative gain spread, ≥ 0 ([`SensorModel::gain_std`]).
    pub gain_std: Option<f64>,
    /// White noise, Pa, ≥ 0 ([`SensorModel::noise_std`]).
    pub noise_std: Option<f64>,
    /// Bias drift, Pa/√s, ≥ 0 ([`SensorModel::drift_std`]).
    pub drift_std: Option<f64>,
    /// Crosstalk fraction to each 4-neighbour, in [0, 0.25] ([`SensorModel::crosstalk`]).
    pub crosstalk: Option<f64>,
    /// ADC bits, 1..=32, 0 for none ([`SensorModel::adc_bits`]).
    pub adc_bits: Option<u32>,
    /// ADC full scale, Pa, > 0 ([`SensorModel::full_scale`]).
    pub full_scale: Option<f64>,
    /// Fraction of dead taxels, in [0, 1] ([`SensorModel::dead_fraction`]).
    pub dead_fraction: Option<f64>,
    /// Fraction of stuck taxels, in [0, 1] ([`SensorModel::stuck_fraction`]).
    pub stuck_fraction: Option<f64>,
    /// Value of stuck taxels, Pa, ≥ 0 ([`SensorModel::stuck_value`]).
    pub stuck_value: Option<f64>,
    /// Sample every N physics steps, 1..=10000 ([`SensorModel::rate_divisor`]).
    pub rate_divisor: Option<usize>,
    /// Latency, samples, 0..=10000 ([`SensorModel::latency`]).
    pub latency: Option<usize>,
    /// First-order lag time constant, s, ≥ 0 ([`SensorModel::lag_tau`]).
    pub lag_tau: Option<f64>,
    /// Override every pad's taxel rows (absent: the hand's).
    pub rows: Option<usize>,
    /// Override every pad's taxel columns (absent: the hand's).
    pub cols: Option<usize>,
    /// Override every pad's 3-axis flag (absent: the preset's, else the hand's).
    pub three_axis: Option<bool>,
}

impl SensorSpec {
    /// As the runtime model: the preset's, with the fields given here applied.
    pub fn model(&self) -> SensorModel {
        let mut m = self.preset.map_or_else(SensorModel::default, |p| p.model());
        let set = |dst: &mut f64, v: Option<f64>| {
            if let Some(v) = v {
                *dst = v;
            }
        };
        set(&mut m.gain_std, self.gain_std);
        set(&mut m.noise_std, self.noise_std);
        set(&mut m.drift_std, self.drift_std);
        set(&mut m.crosstalk, self.crosstalk);
        set(&mut m.full_scale, self.full_scale);
        set(&mut m.dead_fraction, self.dead_fraction);
        set(&mut m.stuck_fraction, self.stuck_fraction);
        set(&mut m.stuck_value, self.stuck_value);
        set(&mut m.lag_tau, self.lag_tau);
        if let Some(b) = self.adc_bits {
            m.adc_bits = (b > 0).then_some(b);
        }
        if let Some(r) = self.rate_divisor {
            m.rate_divisor = r;
        }
        if let Some(l) = self.latency {
            m.latency = l;
        }
        m
    }

    /// The pads' 3-axis flag: given here, else the preset's (`None`: the hand's).
    pub fn three_axis(&self) -> Option<bool> {
        self.three_axis
            .or_else(|| self.preset.and_then(|p| p.three_axis()))
    }
}

/// `[controller]`: which controller, and overrides of its defaults. Each key overrides
/// the runtime field named in its doc, where its unit, range and default are written (once).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// `open-loop`, `grip`, `gradient`, `qp` or `qp-lesson` ([`ControllerKind`], default
    /// `qp`).
    #[serde(default)]
    pub name: ControllerKind,
    /// Control rate as a divisor of the physics rate ([`ControllerConfig::rate_divisor`]).
    pub rate_divisor: Option<usize>,
    /// The prior belief μ̂ about the hand–object friction coefficient, in (0, 10]
    /// ([`EstimatorConfig::mu`]). A belief, not the truth: the object's friction (`[object]
    /// friction`) never reaches the estimator or the controller; μ̂ is refined online from
    /// the tactile evidence.
    pub mu: Option<f64>,
    /// Required slip margin ([`ControllerConfig::slip_margin`]).
    pub slip_margin: Option<f64>,
    /// Trust region per tick, rad: both [`ControllerConfig::trust_region`] and the `qp`
    /// controller's [`ForceConfig::trust_region`].
    pub trust_region: Option<f64>,
    /// Regularisation λ of the lesson's QP ([`CostConfig::lambda`]).
    pub lambda: Option<f64>,
    /// Slip weight ([`CostConfig::w_slip`]).
    pub w_slip: Option<f64>,
    /// Position weight per pitch² ([`CostConfig::w_pos`]).
    pub w_pos: Option<f64>,
    /// Alignment weight ([`CostConfig::w_align`]).
    pub w_align: Option<f64>,
    /// Gradient step α, rad per unit of gradient ([`ControllerConfig::step_size`]).
    pub step_size: Option<f64>,
    /// Grip push per tick, m ([`ControllerConfig::grip_step`]).
    pub grip_step: Option<f64>,
    /// Balance band on/off ([`ControllerConfig::balance`]).
    pub balance: Option<bool>,
    /// Stall detection window, control ticks; 0 turns it off
    /// ([`ControllerConfig::stall_ticks`]).
    pub stall_ticks: Option<u32>,
    /// Progress of the worst slip indicator a window must make
    /// ([`ControllerConfig::stall_progress`]).
    pub stall_progress: Option<f64>,
    /// Rise of the worst slip indicator above its stall level that restarts refinement
    /// ([`ControllerConfig::rearm_margin`]).
    pub rearm_margin: Option<f64>,
    /// `qp`: friction margin asked of the predicted forces, in [0, 1)
    /// ([`ForceConfig::cone_margin`]).
    pub cone_margin: Option<f64>,
    /// `qp`: friction margin asked of a pad that slides or sits on its cone, in [0, 1)
    /// ([`ForceConfig::slip_cone_margin`]).
    pub slip_cone_margin: Option<f64>,
    /// `qp`: refinement arms when a pad's friction use exceeds 1 − this, in [0, 1)
    /// ([`ForceConfig::arm_margin`]).
    pub arm_margin: Option<f64>,
    /// `qp`: normal-force rate limit per pad, N/s ([`ForceConfig::force_rate`]).
    pub force_rate: Option<f64>,
    /// `qp`: normal-force cap per pad, N ([`ForceConfig::force_cap`]).
    pub force_cap: Option<f64>,
    /// `qp`: contact stiffness of the grasp model, N/m
    /// ([`GraspModelConfig::contact_stiffness`](crate::refine::GraspModelConfig::contact_stiffness)).
    pub contact_stiffness: Option<f64>,
    /// `qp`: learn the per-pad scale of the predicted force changes
    /// ([`ForceConfig::learn`]).
    pub learn_force_scale: Option<bool>,
    /// `qp`: weight of the predicted object motion, per m² ([`ForceConfig::w_move`]).
    pub w_move: Option<f64>,
    /// `qp`: meet a rising tangential load where it will be when the command arrives
    /// ([`ForceConfig::anticipate`]).
    pub anticipate: Option<bool>,
    /// `qp`: weight of the normal-force changes, per N² ([`ForceConfig::w_force`]).
    pub w_force: Option<f64>,
    /// `qp`: weight of the tangential-force changes, per N² ([`ForceConfig::w_shift`]).
    pub w_shift: Option<f64>,
    /// `qp`: weight of the commanded tangential fingertip motion, per m²
    /// ([`ForceConfig::w_slide`]).
    pub w_slide: Option<f64>,
    /// `qp`: largest commanded tangential fingertip motion per tangent axis per tick, m
    /// ([`ForceConfig::slide`]).
    pub slide: Option<f64>,
    /// `qp`: regularisation of Δq, per rad² ([`ForceConfig::lambda`]).
    pub force_lambda: Option<f64>,
}

impl ControllerSpec {
    /// The controller settings (defaults with the overrides applied).
    pub fn config(&self) -> ControllerConfig {
        let mut c = ControllerConfig::default();
        if let Some(v) = self.rate_divisor {
            c.rate_divisor = v;
        }
        if let Some(v) = self.slip_margin {
            c.slip_margin = v;
        }
        if let Some(v) = self.trust_region {
            c.trust_region = v;
            c.force.trust_region = v;
        }
        if let Some(v) = self.lambda {
            c.cost.lambda = v;
        }
        if let Some(v) = self.w_slip {
            c.cost.w_slip = v;
        }
        if let Some(v) = self.w_pos {
            c.cost.w_pos = v;
        }
        if let Some(v) = self.w_align {
            c.cost.w_align = v;
        }
        if let Some(v) = self.step_size {
            c.step_size = v;
        }
        if let Some(v) = self.grip_step {
            c.grip_step = v;
        }
        if let Some(v) = self.balance {
            c.balance = v;
        }
        if let Some(v) = self.stall_ticks {
            c.stall_ticks = v;
        }
        if let Some(v) = self.stall_progress {
            c.stall_progress = v;
        }
        if let Some(v) = self.rearm_margin {
            c.rearm_margin = v;
        }
        if let Some(v) = self.cone_margin {
            c.force.cone_margin = v;
        }
        if let Some(v) = self.slip_cone_margin {
            c.force.slip_cone_margin = v;
        }
        if let Some(v) = self.arm_margin {
            c.force.arm_margin = v;
        }
        if let Some(v) = self.force_rate {
            c.force.force_rate = v;
        }
        if let Some(v) = self.force_cap {
            c.force.force_cap = v;
        }
        if let Some(v) = self.contact_stiffness {
            c.force.model.contact_stiffness = v;
        }
        if let Some(v) = self.learn_force_scale {
            c.force.learn = v;
        }
        if let Some(v) = self.w_move {
            c.force.w_move = v;
        }
        if let Some(v) = self.anticipate {
            c.force.anticipate = v;
        }
        if let Some(v) = self.w_force {
            c.force.w_force = v;
        }
        if let Some(v) = self.w_shift {
            c.force.w_shift = v;
        }
        if let Some(v) = self.w_slide {
            c.force.w_slide = v;
        }
        if let Some(v) = self.slide {
            c.force.slide = v;
        }
        if let Some(v) = self.force_lambda {
            c.force.lambda = v;
        }
        c
    }
}

/// `[expect]`: what must hold for the scenario to pass (each optional).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ExpectSpec {
    /// Whether the grasp holds (see [`crate::outcome`]: at least two pads in true contact
    /// at the end and the object within 10 mm of where the plan had it). Default: expected
    /// true, also when the scenario has no `[expect]` at all.
    pub held: Option<bool>,
    /// Largest displacement of the object in the palm frame, m.
    pub max_slip: Option<f64>,
    /// Largest sliding distance at any pad, m.
    pub max_contact_slip: Option<f64>,
    /// After every perturbation, the true margin is back above zero within this many s.
    pub margin_recovered_within: Option<f64>,
    /// From `time` s on, the minimum true friction margin stays ≥ `margin` N.
    pub min_margin_after: Option<MarginAfter>,
    /// After the last perturbation, the controller has stopped refining (holds its
    /// targets for the rest of the trial, at least 0.2 s) within this many s.
    pub converged_within: Option<f64>,
    /// The slip flag scored against true slip over the trial (per pad per tick):
    /// `{ precision, recall, median_delay }`, each optional.
    pub slip_detection: Option<SlipDetectionExpect>,
}

/// `slip_detection = { precision, recall, median_delay }`.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SlipDetectionExpect {
    /// Least precision, in [0, 1].
    pub precision: Option<f64>,
    /// Least recall, in [0, 1].
    pub recall: Option<f64>,
    /// Largest median detection delay, s.
    pub median_delay: Option<f64>,
}

/// `min_margin_after = { time, margin }`.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MarginAfter {
    /// From when, s.
    pub time: f64,
    /// Least margin, N.
    pub margin: f64,
}

/// One expectation checked against an outcome.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Check {
    /// Its key in `[expect]`.
    pub name: String,
    /// What was expected.
    pub expected: String,
    /// What happened.
    pub actual: String,
    /// Whether it held.
    pub pass: bool,
}

impl ExpectSpec {
    /// Checks every expectation against `o`; perturbation times for the recovery check.
    pub fn check(&self, o: &TrialOutcome, perturbation_times: &[f64]) -> Vec<Check> {
        let mut out = Vec::new();
        // A diverged trial never passes, whatever it expects: its figures mean nothing.
        if o.diverged {
            out.push(Check {
                name: "physics".into(),
                expected: "finite".into(),
                actual: "diverged".into(),
                pass: false,
            });
        }
        // Held is always checked: a scenario that does not say otherwise expects the grasp
        // to hold.
        let h = self.held.unwrap_or(true);
        out.push(Check {
            name: "held".into(),
            expected: h.to_string(),
            actual: if o.held {
                "true".into()
            } else {
                format!("false ({})", o.outcome.name())
            },
            pass: o.held == h,
        });
        if let Some(m) = self.max_slip {
            out.push(Check {
                name: "max_slip".into(),
                expected: format!("<= {:.2} mm", m * 1e3),
                actual: format!("{:.2} mm", o.max_slip * 1e3),
                pass: o.max_slip <= m && !o.dropped,
            });
        }
        if let Some(m) = self.max_contact_slip {
            out.push(Check {
                name: "max_contact_slip".into(),
                expected: format!("<= {:.2} mm", m * 1e3),
                actual: format!("{:.2} mm", o.contact_slip * 1e3),
                pass: o.contact_slip <= m && !o.dropped,
            });
        }
        if let Some(m) = self.min_margin_after {
            let min = o
                .ticks
                .iter()
                .filter(|t| t.time >= m.time)
                .map(|t| t.min_true_margin)
                .fold(f64::INFINITY, f64::min);
            out.push(Check {
                name: "min_margin_after".into(),
                expected: format!(">= {} N from {} s", m.margin, m.time),
                actual: if min.is_finite() {
                    format!("{min:.3} N")
                } else {
                    "no ticks".into()
                },
                pass: min.is_finite() && min >= m.margin && !o.dropped,
            });
        }
        if let Some(w) = self.converged_within {
            let last = perturbation_times.iter().copied().fold(0.0, f64::max);
            let end = o.ticks.last().map_or(0.0, |t| t.time);
            // The earliest tick after which every tick holds.
            let mut since = None;
            for t in o.ticks.iter().rev() {
                if t.status != crate::refine::ControlStatus::Hold {
                    break;
                }
                since = Some(t.time);
            }
            let ok = since.is_some_and(|t0| t0 <= last + w + 1e-9 && end - t0 >= 0.2 - 1e-9);
            out.push(Check {
                name: "converged_within".into(),
                expected: format!("holding from <= {w} s after {last} s"),
                actual: since.map_or("still refining at the end".into(), |t0| {
                    format!("holding from {:.3} s after", t0 - last)
                }),
                pass: ok && !o.dropped,
            });
        }
        if let Some(sd) = self.slip_detection {
            let s = &o.slip_score;
            let show = |v: Option<f64>| v.map_or("none".to_string(), |v| format!("{v:.3}"));
            for (name, want, got, at_least) in [
                ("precision", sd.precision, s.precision, true),
                ("recall", sd.recall, s.recall, true),
                ("median_delay", sd.median_delay, s.median_delay, false),
            ] {
                if let Some(w) = want {
                    out.push(Check {
                        name: format!("slip_detection.{name}"),
                        expected: format!("{} {w}", if at_least { ">=" } else { "<=" }),
                        actual: show(got),
                        pass: got.is_some_and(|g| if at_least { g >= w } else { g <= w }),
                    });
                }
            }
        }
        if let Some(w) = self.margin_recovered_within {
            for (k, tp) in perturbation_times.iter().enumerate() {
                let r = o.margin_recovered_at.get(k).copied().flatten();
                out.push(Check {
                    name: format!("margin_recovered_within[{k}]"),
                    expected: format!("<= {w} s after {tp} s"),
                    actual: r.map_or("never".into(), |t| format!("{:.3} s after", t - tp)),
                    pass: r.is_some_and(|t| t - tp <= w + 1e-9),
                });
            }
        }
        out
    }
}

/// The whole scenario file.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// What it tests (free text).
    #[serde(default)]
    pub description: String,
    /// Length of the main phase after the plan is recorded, s, in (0, 3600] (default
    /// [`TrialConfig::duration`]).
    #[serde(default = "d_duration")]
    pub duration: f64,
    /// Seed of the trial's random streams (default 0).
    #[serde(default)]
    pub seed: u64,
    /// Integration settings.
    #[serde(default)]
    pub world: WorldSpec,
    /// The hand.
    pub hand: HandSpec,
    /// The object to grasp.
    pub object: ObjectSpecToml,
    /// Other objects in the world (not scored; default none): same fields as `[object]`.
    #[serde(default)]
    pub extra_objects: Vec<ObjectSpecToml>,
    /// The planned grasp.
    pub grasp: GraspSpec,
    /// The sensors.
    #[serde(default)]
    pub sensor: SensorSpec,
    /// The controller.
    #[serde(default)]
    pub controller: ControllerSpec,
    /// The timeline.
    #[serde(default)]
    pub perturbations: Vec<Perturbation>,
    /// Pass/fail criteria.
    #[serde(default)]
    pub expect: ExpectSpec,
    /// Distributions for a Monte Carlo study (`tactile-grasp montecarlo`; ignored by
    /// `scenario`, which runs the nominal values).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub montecarlo: Option<super::MonteCarloSpec>,
}

fn d_duration() -> f64 {
    TrialConfig::default().duration
}

impl Scenario {
    pub(super) fn resolve_paths(&mut self, dir: &Path) {
        if self.hand.file.is_relative() {
            self.hand.file = dir.join(&self.hand.file);
        }
        for o in std::iter::once(&mut self.object).chain(self.extra_objects.iter_mut()) {
            if let ShapeSpec::Mesh { file, .. } = &mut o.shape
                && file.is_relative()
            {
                *file = dir.join(&*file);
            }
        }
    }

    /// Start times of the perturbations, s.
    pub fn perturbation_times(&self) -> Vec<f64> {
        self.perturbations.iter().map(|p| p.start()).collect()
    }

    /// Checks every value against its plausible range (see [`crate::validate::limits`]);
    /// the error names the key path. Names the hand must know are checked by
    /// `check_against_hand`.
    pub fn validate(&self) -> Result<(), FieldError> {
        use crate::validate::{
            bounded3, count_within, limits, non_negative, positive_up_to, unit_interval, within,
        };
        let err = |keys: &[&str], msg: String| Err(FieldError::at(keys, msg));
        positive_up_to(self.duration, limits::DURATION, "duration", "a time", "s")?;
        let w = &self.world;
        within(
            w.dt,
            limits::DT.0,
            limits::DT.1,
            "world.dt",
            "a time step",
            "s",
        )?;
        bounded3(
            &w.gravity,
            limits::GRAVITY,
            "world.gravity",
            "gravity",
            "m/s²",
        )?;
        count_within(
            w.solver_iterations,
            1,
            limits::ITERATIONS,
            "world.solver_iterations",
        )?;
        count_within(
            w.pgs_iterations,
            1,
            limits::ITERATIONS,
            "world.pgs_iterations",
        )?;
        within(
            w.hand_friction,
            0.0,
            limits::FRICTION,
            "world.hand_friction",
            "a friction coefficient",
            "",
        )?;
        let p = &self.hand.palm;
        bounded3(&p.xyz, limits::LENGTH, "hand.palm.xyz", "a position", "m")?;
        bounded3(
            &p.rpy,
            2.0 * std::f64::consts::PI,
            "hand.palm.rpy",
            "angles",
            "rad",
        )?;
        self.object.validate().map_err(|e| e.under("object"))?;
        for (i, x) in self.extra_objects.iter().enumerate() {
            x.validate()
                .map_err(|e| e.under(&format!("extra_objects.{i}")))?;
        }
        for (k, v) in [("rows", self.sensor.rows), ("cols", self.sensor.cols)] {
            if let Some(v) = v {
                count_within(v, 1, 64, &format!("sensor.{k}"))?;
            }
        }
        let g = &self.grasp;
        let given = [
            g.pose.is_some(),
            g.joints.is_some(),
            g.close_toward.is_some(),
        ]
        .iter()
        .filter(|b| **b)
        .count();
        if given != 1 {
            return err(
                &["grasp"],
                "expected exactly one of `pose` (a named pose), `joints`, or `close_toward` (close until contact)".into(),
            );
        }
        if let Some(j) = &g.joints {
            for (k, v) in j {
                if !v.is_finite() {
                    return err(
                        &["grasp", "joints", k],
                        format!("expected a finite joint value, got {v}"),
                    );
                }
            }
        }
        within(g.squeeze, 0.0, 0.05, "grasp.squeeze", "a distance", "m")?;
        for (k, v) in [
            ("close_time", g.close_time),
            ("squeeze_time", g.squeeze_time),
            ("settle_time", g.settle_time),
        ] {
            within(v, 0.0, 60.0, &format!("grasp.{k}"), "a time", "s")?;
        }
        // The budget of physics substeps: a trial that validates also finishes.
        let steps = (g.close_time + g.squeeze_time + g.settle_time + self.duration) / w.dt
            * w.solver_iterations as f64;
        if steps > limits::STEPS {
            return err(
                &["world", "dt"],
                format!(
                    "{steps:.3e} physics substeps (closing phase and duration {} s at dt = {} s x {} solver iterations) exceed the budget of {:.0e} per trial",
                    self.duration,
                    w.dt,
                    w.solver_iterations,
                    limits::STEPS
                ),
            );
        }
        self.sensor
            .model()
            .validate()
            .map_err(|e| e.under("sensor"))?;
        let c = &self.controller;
        c.config().validate().map_err(|e| e.under("controller"))?;
        if let Some(mu) = c.mu {
            positive_up_to(
                mu,
                limits::FRICTION,
                "controller.mu",
                "a friction belief",
                "",
            )?;
        }
        for (i, p) in self.perturbations.iter().enumerate() {
            p.validate(self.duration, self.object.mass)
                .map_err(|e| e.under(&format!("perturbations.{i}")))?;
        }
        let e = &self.expect;
        if let Some(m) = e.min_margin_after
            && !(m.time.is_finite()
                && m.time >= 0.0
                && m.time < self.duration
                && m.margin.is_finite())
        {
            return err(
                &["expect", "min_margin_after"],
                format!(
                    "expected a time in [0, duration = {}) s and a finite margin",
                    self.duration
                ),
            );
        }
        if let Some(v) = e.converged_within {
            non_negative(v, "expect.converged_within")?;
        }
        if let Some(sd) = e.slip_detection {
            for (k, v) in [("precision", sd.precision), ("recall", sd.recall)] {
                if let Some(v) = v {
                    unit_interval(v, &format!("expect.slip_detection.{k}"))?;
                }
            }
            if let Some(v) = sd.median_delay
                && !v.is_finite()
            {
                return err(
                    &["expect", "slip_detection", "median_delay"],
                    format!("expected a finite time in s, got {v}"),
                );
            }
        }
        for (k, v) in [
            ("max_slip", e.max_slip),
            ("max_contact_slip", e.max_contact_slip),
            ("margin_recovered_within", e.margin_recovered_within),
        ] {
            if let Some(v) = v {
                non_negative(v, &format!("expect.{k}"))?;
            }
        }
        Ok(())
    }

    /// Checks the names the scenario uses against the loaded hand.
    pub(super) fn check_against_hand(
        &self,
        hand: &HandModel,
        text: &str,
        path: &Path,
    ) -> Result<(), ScenarioError> {
        let err = |keys: &[&str], msg: String| {
            let (line, col) = locate(text, keys);
            Err(ScenarioError::At {
                path: path.to_path_buf(),
                line,
                col,
                msg: format!("{}: {msg}", keys.join(".")),
            })
        };
        if let Some(p) = &self.grasp.close_toward
            && !hand.poses.contains_key(p)
        {
            let names: Vec<&str> = hand.poses.keys().map(|s| s.as_str()).collect();
            return err(
                &["grasp", "close_toward"],
                format!(
                    "no pose '{p}' in {} (has: {})",
                    self.hand.file.display(),
                    names.join(", ")
                ),
            );
        }
        if let Some(p) = &self.grasp.pose
            && !hand.poses.contains_key(p)
        {
            let names: Vec<&str> = hand.poses.keys().map(|s| s.as_str()).collect();
            return err(
                &["grasp", "pose"],
                format!(
                    "no pose '{p}' in {} (has: {})",
                    self.hand.file.display(),
                    names.join(", ")
                ),
            );
        }
        // Pad names are resolved here, once, by the compiler the runner uses.
        if let Err(e) = Timeline::new(&self.perturbations, hand) {
            let (line, col) = locate(text, &e.keys());
            return Err(ScenarioError::Field {
                path: path.to_path_buf(),
                line,
                col,
                source: e,
            });
        }
        if let Some(j) = &self.grasp.joints {
            for (k, v) in j {
                let Some(i) = hand.joint_index(k) else {
                    return err(
                        &["grasp", "joints", k],
                        format!("no actuated joint '{k}' in the hand"),
                    );
                };
                // As in a hand.toml pose: a value beyond the limits is an error, not clamped.
                let joint = &hand.joints[i];
                if *v < joint.lower - 1e-9 || *v > joint.upper + 1e-9 {
                    return err(
                        &["grasp", "joints", k],
                        format!(
                            "{v} is outside the joint limits [{}, {}]",
                            joint.lower, joint.upper
                        ),
                    );
                }
            }
        }
        if let ShapeSpec::Mesh {
            file,
            scale,
            convex,
        } = &self.object.shape
        {
            let r = if *convex {
                crate::model::load_convex_mesh(file, Vector3::from(*scale)).map(|_| ())
            } else {
                crate::model::load_trimesh(file, Vector3::from(*scale)).map(|_| ())
            };
            if let Err(e) = r {
                return err(
                    &["object", "shape", "file"],
                    format!("{}: {e}", file.display()),
                );
            }
        }
        Ok(())
    }

    /// The object as the simulator takes it.
    pub fn object(&self) -> Result<ObjectSpec, FieldError> {
        to_object(&self.object).map_err(|e| e.under("object"))
    }

    /// The object as the grasp was planned for: its nominal pose (no `pose_error`) and
    /// size (`scale` 1).
    pub fn planned_object(&self) -> Result<ObjectSpec, FieldError> {
        let mut nominal = self.object.clone();
        nominal.pose_error = PoseSpec::default();
        nominal.scale = 1.0;
        to_object(&nominal).map_err(|e| e.under("object"))
    }
}

/// An `[object]` table as the simulator takes it (meshes are loaded here; a mesh that
/// cannot be read is an error at `shape.file`).
pub fn to_object(o: &ObjectSpecToml) -> Result<ObjectSpec, FieldError> {
    {
        let k = o.scale;
        let shape = match &o.shape {
            ShapeSpec::Box { size } => ObjectShape::Box {
                half_extents: Vector3::from(*size) * 0.5 * k,
            },
            ShapeSpec::Sphere { radius } => ObjectShape::Sphere { radius: radius * k },
            ShapeSpec::Cylinder { radius, height } => ObjectShape::Cylinder {
                radius: radius * k,
                half_height: height / 2.0 * k,
            },
            ShapeSpec::Capsule { radius, height } => ObjectShape::Capsule {
                radius: radius * k,
                half_height: height / 2.0 * k,
            },
            ShapeSpec::Mesh {
                file,
                scale,
                convex,
            } => {
                let sc = Vector3::from(*scale) * k;
                let bad = |e: crate::model::MeshError| {
                    FieldError::new("shape.file", format!("{}: {e}", file.display()))
                };
                if *convex {
                    ObjectShape::ConvexMesh {
                        points: crate::model::load_convex_mesh(file, sc).map_err(bad)?,
                    }
                } else {
                    let (vertices, triangles) =
                        crate::model::load_trimesh(file, sc).map_err(bad)?;
                    ObjectShape::TriMesh {
                        vertices,
                        triangles,
                    }
                }
            }
        };
        Ok(ObjectSpec {
            shape,
            mass: o.mass,
            friction: o.friction,
            restitution: o.restitution,
            pose: o.pose.isometry() * o.pose_error.isometry(),
        })
    }
}

impl Scenario {
    /// The grasp setup: placement, object and grasp targets.
    pub fn setup(&self, hand: &HandModel) -> Result<GraspSetup, FieldError> {
        let mut q = hand.poses["open"].clone();
        if let Some(p) = &self.grasp.pose {
            q = hand
                .poses
                .get(p)
                .ok_or_else(|| FieldError::at(&["grasp", "pose"], format!("no pose '{p}'")))?
                .clone();
        }
        if let Some(j) = &self.grasp.joints {
            for (k, v) in j {
                let i = hand.joint_index(k).ok_or_else(|| {
                    FieldError::at(&["grasp", "joints", k], format!("no joint '{k}'"))
                })?;
                q[i] = hand.joints[i].clamp(*v);
            }
        }
        let pads: Vec<usize> = match &self.grasp.squeeze_pads {
            None => (0..hand.pads.len()).collect(),
            Some(names) => names
                .iter()
                .map(|n| {
                    hand.pads.iter().position(|p| &p.name == n).ok_or_else(|| {
                        FieldError::at(&["grasp", "squeeze_pads"], format!("no pad '{n}'"))
                    })
                })
                .collect::<Result<_, _>>()?,
        };
        let close_until_contact = match &self.grasp.close_toward {
            Some(name) => Some(crate::grasp::CloseUntilContact {
                toward: hand
                    .poses
                    .get(name)
                    .ok_or_else(|| {
                        FieldError::at(&["grasp", "close_toward"], format!("no pose '{name}'"))
                    })?
                    .clone(),
                squeeze: self.grasp.squeeze,
                pads: pads.clone(),
            }),
            None => None,
        };
        if self.grasp.squeeze > 0.0 && close_until_contact.is_none() {
            q = crate::grasp::squeeze_targets(hand, &q, &pads, self.grasp.squeeze);
        }
        Ok(GraspSetup {
            placement: HandPlacement {
                pose: self.hand.palm.isometry(),
                driven: self.perturbations.iter().any(|p| p.is_wrist()),
                ..Default::default()
            },
            object: self.object()?,
            grasp: q,
            close_until_contact,
            planned_object: Some(self.planned_object()?),
            plan_from_model: self.grasp.plan == PlanSource::Model,
        })
    }

    /// The trial settings; errors when a mesh cannot be read or the timeline names a pad
    /// `hand` does not have (a scenario that was not checked against its hand).
    pub fn trial(&self, hand: &HandModel) -> Result<TrialConfig, FieldError> {
        Timeline::new(&self.perturbations, hand)?;
        let extra_objects = self
            .extra_objects
            .iter()
            .enumerate()
            .map(|(i, o)| to_object(o).map_err(|e| e.under(&format!("extra_objects.{i}"))))
            .collect::<Result<Vec<_>, _>>()?;
        let w = &self.world;
        let mut estimator = EstimatorConfig::default();
        if let Some(mu) = self.controller.mu {
            estimator.mu = mu;
        }
        // The robot knows its sensor's noise from the datasheet: pressures below 3 σ are
        // not contact (otherwise rectified noise over every taxel reads as force).
        let sensor = self.sensor.model();
        estimator.pressure_threshold = 3.0 * sensor.noise_std;
        Ok(TrialConfig {
            world: WorldConfig {
                dt: w.dt,
                gravity: w.gravity,
                solver_iterations: w.solver_iterations,
                pgs_iterations: w.pgs_iterations,
                friction_in_bias_pass: w.friction_in_bias_pass,
                hand_friction: w.hand_friction,
                ..Default::default()
            },
            sensor,
            estimator,
            slip_detector: Default::default(),
            seed: self.seed,
            closing: HoldTest {
                close_time: self.grasp.close_time,
                squeeze_time: self.grasp.squeeze_time,
                settle_time: self.grasp.settle_time,
                hold_time: 0.0,
            },
            duration: self.duration,
            perturbations: self.perturbations.clone(),
            outcome: Default::default(),
            record_taxels: true,
            extra_objects,
        })
    }
}
