//! The scenario schema. Units: m, kg, s, N, rad, Pa.

use super::ExpectSpec;
use crate::estimate::EstimatorConfig;
use crate::grasp::HoldTest;
use crate::refine::{ControllerConfig, ControllerKind};
#[cfg(doc)]
use crate::refine::{CostConfig, ForceConfig};
use crate::runner::TrialConfig;
use crate::sim::WorldConfig;
use crate::tactile::SensorModel;
use crate::timeline::Perturbation;
use crate::validate::{FieldError, rate_steps};
use nalgebra::Isometry3;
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
    /// Speculative-contact distance, m, in [1e-4, 0.1] ([`WorldConfig::prediction_distance`]).
    pub prediction_distance: f64,
    /// How far a finger's state may move before its mass matrices are reassembled, in
    /// [0, 0.01]; 0 reassembles them every step ([`WorldConfig::mass_matrix_tolerance`]).
    pub mass_matrix_tolerance: f64,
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
            prediction_distance: w.prediction_distance,
            mass_matrix_tolerance: w.mass_matrix_tolerance,
        }
    }
}

impl WorldSpec {
    /// As the runtime settings: these fields over [`WorldConfig`]'s defaults (the inverse
    /// of `WorldSpec::default`).
    pub fn config(&self) -> WorldConfig {
        WorldConfig {
            dt: self.dt,
            gravity: self.gravity,
            solver_iterations: self.solver_iterations,
            pgs_iterations: self.pgs_iterations,
            friction_in_bias_pass: self.friction_in_bias_pass,
            hand_friction: self.hand_friction,
            prediction_distance: self.prediction_distance,
            mass_matrix_tolerance: self.mass_matrix_tolerance,
            ..Default::default()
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
    /// Instead of `squeeze`: squeeze to a normal force, N, in (0, 50], by a force loop on
    /// the tactile reading during the squeeze phase: one force for every pad of
    /// `squeeze_pads` (`squeeze_force = 2.0`), or one per pad by name (`squeeze_force =
    /// { index = 1.0, thumb = 3.0 }`; pads not named keep their targets). Default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub squeeze_force: Option<SqueezeForceSpec>,
    /// Which pads the squeeze pushes, by name (default: every pad).
    pub squeeze_pads: Option<Vec<String>>,
    /// Instead of `pose`/`joints`: close each finger towards this named pose until its pad
    /// touches (by the tactile contact flag), then push `squeeze` m along the normals.
    pub close_toward: Option<String>,
    /// Instead of `pose`/`joints`/`close_toward`: find the grasp by a search over the
    /// hand's kinematics for the object at its nominal pose (see [`SearchSpec`]); then
    /// `squeeze` or `squeeze_force` as for a named pose. Default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub search: Option<SearchSpec>,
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

/// `[grasp] search = { pads = [...] }`: the grasp pose found by [`crate::search::search`]:
/// joint values where the named pads' centres touch the object at its nominal pose (no
/// `pose_error`) with their normals opposed to its surface, within the joint limits and
/// without the hand entering it, ranked by force closure and the Ferrari–Canny ε. The
/// ranking uses the estimator's prior friction ([`crate::sim::DEFAULT_FRICTION`]), not the
/// object's. It runs when the scenario is checked and again for every trial (about 0.1 s
/// for three Allegro fingers).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SearchSpec {
    /// The pads that must touch the object, by name (at least one).
    pub pads: Vec<String>,
    /// Seeded starting configurations, in 1..=10000 (default
    /// [`crate::search::SearchConfig::starts`]).
    #[serde(default = "d_starts")]
    pub starts: usize,
    /// Seed of the starting configurations (default [`crate::search::SearchConfig::seed`]).
    #[serde(default = "d_search_seed")]
    pub seed: u64,
    /// Which grasp of the ranking to take, 0 for the best (default 0).
    #[serde(default)]
    pub rank: usize,
}

fn d_starts() -> usize {
    crate::search::SearchConfig::default().starts
}

fn d_search_seed() -> u64 {
    crate::search::SearchConfig::default().seed
}

/// `[grasp] squeeze_force`: one normal force for every squeezing pad, or one per pad.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum SqueezeForceSpec {
    /// The same force for every pad of `squeeze_pads`, N.
    All(f64),
    /// A force per pad, by pad name, N.
    PerPad(BTreeMap<String, f64>),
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
    /// Sample rate, Hz, whose period must be a whole number of physics steps (default: the
    /// preset's, else every physics step). Or, instead:
    pub rate_hz: Option<f64>,
    /// sample every N physics steps, 1..=10000 ([`SensorModel::rate_divisor`]).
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
    /// As the runtime model at a physics step of `dt` s: the preset's, with the fields given
    /// here applied. An error (key relative to `[sensor]`) when the sample rate does not
    /// divide into whole steps, or when both `rate_hz` and `rate_divisor` are given.
    pub fn model(&self, dt: f64) -> Result<SensorModel, FieldError> {
        let preset_hz = self.preset.and_then(|p| p.rate_hz());
        let mut m = self
            .preset
            .map_or_else(SensorModel::default, |p| p.figures());
        // A rate given here replaces the preset's, which then need not divide dt.
        if let Some(r) = rate_steps(self.rate_hz, self.rate_divisor, dt, preset_hz)? {
            m.rate_divisor = r;
        }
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
        if let Some(l) = self.latency {
            m.latency = l;
        }
        Ok(m)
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
    /// Control rate, Hz, whose period must be a whole number of physics steps (default
    /// [`CONTROL_RATE_HZ`](crate::refine::CONTROL_RATE_HZ), 100 Hz). Or, instead:
    pub rate_hz: Option<f64>,
    /// the control rate as a divisor of the physics rate
    /// ([`ControllerConfig::rate_divisor`]).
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
    /// The prior friction belief μ̂ the estimator starts from (`mu`, else
    /// [`EstimatorConfig::mu`]'s default).
    pub fn prior_mu(&self) -> f64 {
        self.mu.unwrap_or_else(|| EstimatorConfig::default().mu)
    }

    /// The controller settings at a physics step of `dt` s (defaults with the overrides
    /// applied). An error (key relative to `[controller]`) when the control rate does not
    /// divide into whole steps, or when both `rate_hz` and `rate_divisor` are given.
    pub fn config(&self, dt: f64) -> Result<ControllerConfig, FieldError> {
        let rate = rate_steps(
            self.rate_hz,
            self.rate_divisor,
            dt,
            Some(crate::refine::CONTROL_RATE_HZ),
        )?;
        let mut c = ControllerConfig {
            rate_divisor: rate.expect("a default rate"),
            ..ControllerConfig::default()
        };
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
        Ok(c)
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
    /// The controller settings at this scenario's dt ([`ControllerSpec::config`]).
    pub fn controller_config(&self) -> Result<ControllerConfig, FieldError> {
        self.controller
            .config(self.world.dt)
            .map_err(|e| e.under("controller"))
    }

    /// The sensor model at this scenario's dt ([`SensorSpec::model`]).
    pub fn sensor_model(&self) -> Result<SensorModel, FieldError> {
        self.sensor
            .model(self.world.dt)
            .map_err(|e| e.under("sensor"))
    }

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
}
