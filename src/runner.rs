//! The closed loop of one trial: close the hand on the object, settle, record the plan,
//! then run the perturbation timeline with a controller in the loop, and score it.
//!
//! Per physics step: physics → ground truth → taxel synthesis → sensors → estimates
//! (averaged over the control period). Per control tick: decide → solve → move the joint
//! targets. Ground truth feeds the synthesis and the metrics, never the controller.

use crate::estimate::{
    ContactEstimate, EstimatorConfig, FrictionBelief, Perception, SlipDetector, SlipDetectorConfig,
};
use crate::grasp::{GraspSetup, HoldTest};
use crate::metrics::{EstimationError, SETTLE_AFTER, Settling, SlipConfusion, SlipScore};
use crate::model::HandModel;
use crate::outcome::{EndState, GraspOutcome, OutcomeConfig, SlipTracker};
use crate::refine::{ControlInput, ControlStatus, Controller, GraspPlan};
use crate::sim::{GroundTruth, SimError, StepStatus, World, WorldConfig};
use crate::tactile::{SensorModel, TactileSystem};
pub use crate::timeline::Perturbation;
use crate::timeline::Timeline;
use nalgebra::{DVector, Vector3};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// How long the minimum true margin must stay positive to count as recovered, s.
pub const RECOVERY_HOLD: f64 = 0.2;

/// The margin that counts as positive, N: a sliding contact sits exactly on the cone, where
/// Rapier's friction clamp leaves a margin of rounding error.
pub const RECOVERY_MARGIN: f64 = 0.01;

/// Everything about a trial except the controller.
#[derive(Clone, Debug)]
pub struct TrialConfig {
    /// Integration settings (the ground is added for the closing phase).
    pub world: WorldConfig,
    /// The sensor model of every pad.
    pub sensor: SensorModel,
    /// Estimator settings (`mu` is the prior of the friction belief).
    pub estimator: EstimatorConfig,
    /// The slip flag's settings.
    pub slip_detector: SlipDetectorConfig,
    /// Seed of the trial's random streams.
    pub seed: u64,
    /// Closing-phase timing (close, squeeze on the table, settle after the table goes).
    pub closing: HoldTest,
    /// Length of the main phase, s, > 0 (default 2).
    pub duration: f64,
    /// The timeline of the main phase (default none; see [`crate::timeline`]).
    pub perturbations: Vec<Perturbation>,
    /// How the outcome is judged (held, lost, dropped; true slip).
    pub outcome: OutcomeConfig,
    /// Keep every control tick's pressure readings in [`TrialOutcome::taxels`] (default
    /// false).
    pub record_taxels: bool,
    /// More objects in the world besides the grasped one (obstacles, a second object
    /// touching a pad); they are not scored (default none).
    pub extra_objects: Vec<crate::sim::ObjectSpec>,
}

impl Default for TrialConfig {
    fn default() -> Self {
        TrialConfig {
            world: WorldConfig::default(),
            sensor: SensorModel::default(),
            estimator: EstimatorConfig::default(),
            slip_detector: SlipDetectorConfig::default(),
            seed: 0,
            closing: HoldTest::default(),
            duration: 2.0,
            perturbations: Vec::new(),
            outcome: OutcomeConfig::default(),
            record_taxels: false,
            extra_objects: Vec::new(),
        }
    }
}

/// One control tick's record.
#[derive(Clone, Debug)]
pub struct TickRecord {
    /// Time in the main phase, s.
    pub time: f64,
    /// Object displacement in the palm frame since t = 0, m.
    pub slip: f64,
    /// Minimum true friction margin over the planned pads in contact, N (NaN-free: 0
    /// when no pad touches).
    pub min_true_margin: f64,
    /// Cost J.
    pub cost: f64,
    /// |Δq| applied, rad.
    pub dq_norm: f64,
    /// What the controller did.
    pub status: ControlStatus,
    /// Wall time of the controller call, µs (not deterministic: never compared).
    pub control_us: f64,
}

/// What the `hold` command reports of a trial: the object's drop along gravity during the
/// main phase and the hand's forces on it at the end.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HoldFigures {
    /// Largest drop of the object's centre below its height at t = 0, along gravity, m.
    pub max_drop: f64,
    /// The drop at the end, m.
    pub final_drop: f64,
    /// Largest joint-limit violation over the closing and main phases, rad.
    pub max_limit_violation: f64,
    /// Sum of the hand's normal forces on the object at the end, N.
    pub hand_normal_force: f64,
    /// Magnitude of the hand's total force on the object at the end, N.
    pub hand_force: f64,
}

/// How a trial ended.
#[derive(Clone, Debug)]
pub struct TrialOutcome {
    /// The object's drop and the hand's forces (what `hold` reports).
    pub hold: HoldFigures,
    /// The run was stopped before the end of its main phase (the outcome covers what ran).
    pub interrupted: bool,
    /// The controller's name.
    pub controller: String,
    /// What happened to the object (see [`crate::outcome`]).
    pub outcome: GraspOutcome,
    /// `outcome == Held`: enough pads in true contact at the end and the object within
    /// `held_within` of where the plan had it.
    pub held: bool,
    /// `outcome == Dropped`: nothing of the hand touches the object at the end.
    pub dropped: bool,
    /// `outcome == Diverged`.
    pub diverged: bool,
    /// Pads in true contact with the object at the end.
    pub pads_in_contact: usize,
    /// Hand contacts on the object that no pad senses, at the end (solver points).
    pub unsensed_contacts: usize,
    /// Largest total normal force of unsensed hand contacts on the object during the main
    /// phase, N.
    pub max_unsensed_force: f64,
    /// Largest object displacement in the palm frame during the main phase, m: sliding at
    /// the pads plus the fingers' own compliance.
    pub max_slip: f64,
    /// Largest sliding distance of one pad during the main phase, m: its true relative
    /// tangential speed integrated over its sliding intervals only (slip proper).
    pub contact_slip: f64,
    /// Largest displacement of the fingertips in the palm frame during the main phase, m:
    /// the mean over the planned pads of each pad origin's distance from where it was at
    /// t = 0 (the fingers' compliance and the controller's moves, not sliding).
    pub finger_displacement: f64,
    /// Final displacement, m.
    pub final_slip: f64,
    /// Per perturbation: the earliest time at or after it from which the minimum true
    /// friction margin stays above [`RECOVERY_MARGIN`] for [`RECOVERY_HOLD`] s (or to the end
    /// of the trial); `None`: never.
    pub margin_recovered_at: Vec<Option<f64>>,
    /// How still the grasp is once the perturbations are over (true margins, force
    /// oscillation): see [`Settling`].
    pub settling: Settling,
    /// Controller statuses, counted.
    pub statuses: BTreeMap<ControlStatus, u64>,
    /// Slip-flag confusion over all ticks and pads.
    pub slip_confusion: SlipConfusion,
    /// The slip flag scored against true slip: precision, recall, detection delay.
    pub slip_score: SlipScore,
    /// The friction belief μ̂ at the end (the prior, raised online by the evidence).
    pub mu_belief: f64,
    /// At the end, the mean distance between each planned pad's true contact point and its
    /// planned contact, m (`None`: no planned pad in contact). With the plan from the model
    /// it measures how far the executed grasp is from the planned one.
    pub plan_error: Option<f64>,
    /// Records, one per control tick.
    pub ticks: Vec<TickRecord>,
    /// The averaged estimates of every pad at every tick, ticks × pads (see
    /// [`TrialOutcome::estimates`]).
    pub tick_estimates: Vec<ContactEstimate>,
    /// The estimation errors of every pad at every tick, ticks × pads.
    pub tick_errors: Vec<EstimationError>,
    /// Pads per tick in `tick_estimates` and `tick_errors`.
    pub pads: usize,
    /// Physics steps of the main phase.
    pub steps: u64,
    /// Wall time of the main phase, s.
    pub wall_time: f64,
    /// Wall time spent in physics stepping, s.
    pub physics_time: f64,
    /// Wall time spent in the controller, s.
    pub control_time: f64,
    /// Wall time spent after physics in each step: ground truth, synthesis, sensors,
    /// estimation, s.
    pub sense_time: f64,
    /// With `record_taxels`: the pressure readings (Pa) of every pad at every control
    /// tick, ticks × pads × taxels, row-major (pads with fewer taxels padded with NaN).
    pub taxels: Vec<f32>,
    /// (pads, taxels per pad) of `taxels`.
    pub taxel_shape: (usize, usize),
    /// Rows and columns of each pad's grid.
    pub taxel_grids: Vec<(usize, usize)>,
}

impl TrialOutcome {
    /// The averaged estimates of every pad at tick `k`.
    pub fn estimates(&self, k: usize) -> &[ContactEstimate] {
        &self.tick_estimates[k * self.pads..(k + 1) * self.pads]
    }

    /// The estimation errors of every pad at tick `k`.
    pub fn errors(&self, k: usize) -> &[EstimationError] {
        &self.tick_errors[k * self.pads..(k + 1) * self.pads]
    }
}

/// Runs one trial: [`Trial::start`], [`Trial::step`] to the end, [`Trial::finish`].
pub fn run_trial(
    hand: &HandModel,
    setup: &GraspSetup,
    cfg: &TrialConfig,
    controller: &mut dyn Controller,
) -> Result<TrialOutcome, SimError> {
    run_trial_until(hand, setup, cfg, controller, &AtomicBool::new(false))
}

/// [`run_trial`], stopping early when `stop` is raised (checked before every physics
/// step): the outcome then covers the main phase up to that step and is marked
/// [`TrialOutcome::interrupted`].
pub fn run_trial_until(
    hand: &HandModel,
    setup: &GraspSetup,
    cfg: &TrialConfig,
    controller: &mut dyn Controller,
    stop: &AtomicBool,
) -> Result<TrialOutcome, SimError> {
    let mut trial = Trial::start(hand, setup, cfg, controller)?;
    let mut interrupted = false;
    loop {
        if stop.load(Ordering::Relaxed) {
            interrupted = !trial.is_over();
            break;
        }
        if !trial.step()? {
            break;
        }
    }
    let mut outcome = trial.finish();
    outcome.interrupted = interrupted;
    Ok(outcome)
}

/// A trial in its main phase, advanced one physics step at a time.
///
/// [`Trial::start`] builds the world, closes the hand on the object (open loop), tares the
/// pads, removes the table, settles and records the plan. Each [`Trial::step`] then runs
/// the timeline, one physics step, ground truth, taxel synthesis, the sensors and the
/// estimators, and every `rate_divisor` steps a control tick and its record. Every buffer
/// of the step is allocated in `start`: after it, the step itself allocates nothing (the
/// physics engine and the QP solver aside; see `tests/no_alloc.rs`).
pub struct Trial<'a> {
    hand: &'a HandModel,
    cfg: &'a TrialConfig,
    controller: &'a mut dyn Controller,
    world: World,
    obj: usize,
    tactile: TactileSystem,
    perception: Perception,
    truth: GroundTruth,
    q: Vec<f64>,
    targets: Vec<f64>,
    dq: Vec<f64>,
    plan: GraspPlan,
    palm0: nalgebra::Isometry3<f64>,
    obj0: nalgebra::Isometry3<f64>,
    dt: f64,
    rate: u64,
    n_main: u64,
    i: u64,
    acc: Vec<Accum>,
    belief: FrictionBelief,
    detector: SlipDetector,
    mean: Vec<ContactEstimate>,
    errors: Vec<EstimationError>,
    timeline: Timeline,
    slip: Vec<SlipTracker>,
    pads0: Vec<Vector3<f64>>,
    finger_displacement: f64,
    max_unsensed_force: f64,
    ticks: Vec<TickRecord>,
    tick_estimates: Vec<ContactEstimate>,
    tick_errors: Vec<EstimationError>,
    statuses: BTreeMap<ControlStatus, u64>,
    max_slip: f64,
    final_slip: f64,
    gone: bool,
    diverged: bool,
    taxels: Vec<f32>,
    max_taxels: usize,
    perturb_times: Vec<f64>,
    settle_windows: Vec<(f64, f64)>,
    physics_time: f64,
    control_time: f64,
    sense_time: f64,
    steps: u64,
    started: Option<Instant>,
    down: Vector3<f64>,
    z0: f64,
    max_drop: f64,
    max_limit_violation: f64,
}

impl<'a> Trial<'a> {
    /// Builds the world and runs the closing phase up to the plan (t = 0 of the main
    /// phase).
    pub fn start(
        hand: &'a HandModel,
        setup: &GraspSetup,
        cfg: &'a TrialConfig,
        controller: &'a mut dyn Controller,
    ) -> Result<Trial<'a>, SimError> {
        let timeline = Timeline::new(&cfg.perturbations, hand).map_err(SimError::Config)?;
        let mut tactile = TactileSystem::new(hand, &cfg.sensor, cfg.seed)
            .map_err(|e| SimError::Config(e.under("sensor")))?;
        cfg.estimator
            .validate()
            .map_err(|e| SimError::Config(e.under("estimator")))?;
        let mut perception = Perception::new(hand, &tactile.synth.pads, &cfg.estimator);
        let mut world_cfg = cfg.world.clone();
        world_cfg.ground.get_or_insert(Default::default());
        let mut world = World::new(&world_cfg, hand, &setup.placement)?;
        let obj = world.add_object(&setup.object)?;
        for extra in &cfg.extra_objects {
            world.add_object(extra)?;
        }
        let n = hand.num_joints();
        let mut truth = GroundTruth::default();
        let mut q = vec![0.0; n];
        let mut diverged = false;
        let mut max_limit_violation: f64 = 0.0;

        // Closing phase, open loop: ramp, squeeze on the table, tare, remove the table, settle.
        let dt = world.dt();
        let steps = |t: f64| (t / dt).round() as u64;
        let open = setup
            .placement
            .q0
            .clone()
            .unwrap_or_else(|| hand.poses["open"].clone());
        let n_close = steps(cfg.closing.close_time).max(1);
        let total_closing =
            n_close + steps(cfg.closing.squeeze_time) + steps(cfg.closing.settle_time);
        let tare_at = n_close + steps(cfg.closing.squeeze_time);
        // Close-until-contact: per pad, the fraction of the ramp at which it touched.
        let kin = crate::model::Kinematics::new(hand);
        let strategy = setup.close_until_contact.as_ref();
        let pad_joints: Vec<Vec<usize>> = hand
            .pads
            .iter()
            .map(|p| kin.chain(p.body).to_vec())
            .collect();
        let mut touched_at: Vec<Option<f64>> = vec![None; hand.pads.len()];
        let mut targets_now = open.clone();
        for i in 0..total_closing {
            if i < n_close {
                let s = (i + 1) as f64 / n_close as f64;
                match strategy {
                    None => targets_now = &open * (1.0 - s) + &setup.grasp * s,
                    Some(c) => {
                        let mut frac = DVector::from_element(n, s);
                        for &p in &c.pads {
                            if touched_at[p].is_none() && perception.estimates()[p].in_contact {
                                touched_at[p] = Some(s);
                            }
                            if let Some(sp) = touched_at[p] {
                                for &j in &pad_joints[p] {
                                    frac[j] = frac[j].min(sp);
                                }
                            }
                        }
                        targets_now = open.zip_zip_map(&c.toward, &frac, |o, t, f| o + f * (t - o));
                    }
                }
                world.set_joint_targets(targets_now.as_slice())?;
            }
            if i == n_close
                && let Some(c) = strategy
            {
                // Squeeze the pads that touched from where they touched.
                let pads: Vec<usize> = c
                    .pads
                    .iter()
                    .copied()
                    .filter(|p| touched_at[*p].is_some())
                    .collect();
                let squeezed = crate::grasp::squeeze_targets(hand, &targets_now, &pads, c.squeeze);
                world.set_joint_targets(squeezed.as_slice())?;
            }
            if i == tare_at {
                perception.tare();
                world.remove_ground();
            }
            let status = world.step();
            max_limit_violation = max_limit_violation.max(world.max_limit_violation());
            if status == StepStatus::Diverged {
                diverged = true;
                break;
            }
            world.ground_truth_into(&mut truth);
            tactile.step(&world, &truth);
            world.read_joint_positions(&mut q);
            perception.update(&q, tactile.readings());
        }
        cfg.outcome.validate()?;
        let model_plan = if setup.plan_from_model {
            setup.model_plan(hand)?
        } else {
            None
        };
        let plan = model_plan.unwrap_or_else(|| GraspPlan::from_estimates(perception.estimates()));
        let down = nalgebra::Vector3::from(world_cfg.gravity)
            .try_normalize(1e-12)
            .unwrap_or(-Vector3::z());
        let z0 = world.object_com(obj).coords.dot(&down);
        let palm0 = world.palm_pose();
        let obj0 = palm0.inverse() * world.object_pose(obj);
        let pads0 = pad_origins(hand, &world);
        let shear_pads = tactile
            .synth
            .pads
            .iter()
            .map(|p| p.grid.three_axis)
            .collect();
        let rate = controller.rate_divisor().max(1) as u64;
        let n_main = steps(cfg.duration);
        let targets: Vec<f64> = world.joint_targets().to_vec();
        let pads = hand.pads.len();
        let max_taxels = tactile
            .synth
            .pads
            .iter()
            .map(|p| p.layout.len())
            .max()
            .unwrap_or(0);
        let n_ticks = (n_main / rate + 1) as usize;
        let settle_windows = timeline.settled_windows(SETTLE_AFTER);
        let perturb_times = timeline.starts();
        Ok(Trial {
            hand,
            cfg,
            controller,
            world,
            obj,
            tactile,
            perception,
            truth,
            q,
            dq: vec![0.0; n],
            targets,
            plan,
            palm0,
            obj0,
            dt,
            rate,
            n_main,
            i: 0,
            acc: vec![Accum::default(); pads],
            belief: FrictionBelief::new(cfg.estimator.mu, shear_pads),
            detector: SlipDetector::new(cfg.slip_detector, pads),
            mean: vec![ContactEstimate::default(); pads],
            errors: vec![EstimationError::default(); pads],
            timeline,
            slip: vec![SlipTracker::default(); pads],
            pads0,
            finger_displacement: 0.0,
            max_unsensed_force: 0.0,
            ticks: Vec::with_capacity(n_ticks),
            tick_estimates: Vec::with_capacity(n_ticks * pads),
            tick_errors: Vec::with_capacity(n_ticks * pads),
            statuses: BTreeMap::new(),
            max_slip: 0.0,
            final_slip: 0.0,
            gone: false,
            diverged,
            taxels: if cfg.record_taxels {
                Vec::with_capacity(n_ticks * pads * max_taxels)
            } else {
                Vec::new()
            },
            max_taxels,
            perturb_times,
            settle_windows,
            physics_time: 0.0,
            control_time: 0.0,
            sense_time: 0.0,
            steps: 0,
            started: None,
            down,
            z0,
            max_drop: 0.0,
            max_limit_violation,
        })
    }

    /// Whether the trial is over (its duration reached, the object gone beyond `stop_distance`, or the physics
    /// diverged).
    pub fn is_over(&self) -> bool {
        self.diverged || self.gone || self.i >= self.n_main
    }

    /// The plan recorded at the end of the closing phase.
    pub fn plan(&self) -> &GraspPlan {
        &self.plan
    }

    /// One physics step of the main phase (and a control tick when it is due). Returns
    /// whether there are more steps to run.
    pub fn step(&mut self) -> Result<bool, SimError> {
        if self.is_over() {
            return Ok(false);
        }
        self.started.get_or_insert_with(Instant::now);
        let (dt, i) = (self.dt, self.i);
        let t = i as f64 * dt;
        self.i += 1;
        let world = &mut self.world;
        let obj = self.obj;
        self.timeline
            .apply(t, dt, &self.palm0, world, obj, &mut self.tactile)?;
        let t0 = Instant::now();
        let status = world.step();
        let t1 = Instant::now();
        self.physics_time += (t1 - t0).as_secs_f64();
        self.steps += 1;
        self.max_limit_violation = self.max_limit_violation.max(world.max_limit_violation());
        let drop = world.object_com(obj).coords.dot(&self.down) - self.z0;
        self.max_drop = self.max_drop.max(drop);
        if status == StepStatus::Diverged {
            self.diverged = true;
            return Ok(false);
        }
        world.ground_truth_into(&mut self.truth);
        for (s, pc) in self.slip.iter_mut().zip(&self.truth.pads) {
            let c = &pc.contact;
            let touching = pc.in_contact && c.normal_force > 0.0;
            // Motion well inside the friction cone is the solver's compliance, not slip.
            let v =
                if self
                    .cfg
                    .outcome
                    .on_cone(c.tangential_force.norm(), c.normal_force, c.friction)
                {
                    c.slip_velocity
                } else {
                    Vector3::zeros()
                };
            s.step(&self.cfg.outcome, touching, &v, dt);
        }
        self.tactile.step(world, &self.truth);
        world.read_joint_positions(&mut self.q);
        let est = self.perception.update(&self.q, self.tactile.readings());
        for (a, e) in self.acc.iter_mut().zip(est) {
            a.add(e);
        }
        let palm = world.palm_pose();
        let rel = palm.inverse() * world.object_pose(obj);
        let slip = (rel.translation.vector - self.obj0.translation.vector).norm();
        self.max_slip = self.max_slip.max(slip);
        self.final_slip = slip;
        self.sense_time += t1.elapsed().as_secs_f64();
        if slip > self.cfg.outcome.stop_distance {
            self.gone = true;
            return Ok(false);
        }
        if (i + 1) % self.rate != 0 {
            return Ok(!self.is_over());
        }
        // Control tick on the period's mean estimates.
        let mu = self.belief.mu;
        for (m, a) in self.mean.iter_mut().zip(self.acc.iter_mut()) {
            *m = a.take(mu);
        }
        self.belief.observe(&mut self.mean);
        self.detector.update(&mut self.mean);
        let input = ControlInput {
            time: t + dt,
            q: &self.q,
            targets: &self.targets,
            period: dt * self.rate as f64,
            contacts: &self.mean,
            plan: &self.plan,
        };
        let tc = Instant::now();
        let out = self.controller.control(&input, &mut self.dq);
        let us = tc.elapsed().as_secs_f64();
        self.control_time += us;
        *self.statuses.entry(out.status).or_insert(0) += 1;
        // The controller promises finite values; do not trust it with the hand.
        if !self.dq.iter().all(|v| v.is_finite()) {
            self.dq.fill(0.0);
        }
        for j in 0..self.dq.len() {
            self.targets[j] += self.dq[j];
        }
        let world = &mut self.world;
        world.set_joint_targets(&self.targets)?;
        self.targets.copy_from_slice(world.joint_targets());
        let mut min_true_margin = f64::INFINITY;
        let unsensed = self.truth.unsensed_on(self.obj).normal_force;
        self.max_unsensed_force = self.max_unsensed_force.max(unsensed);
        let mut moved = 0.0;
        let mut planned = 0;
        for (p, pad) in self.hand.pads.iter().enumerate() {
            if self.plan.c_des[p].is_some() {
                let now = palm.inverse() * (world.body_pose(pad.body) * pad.pose_in_body);
                moved += (now.translation.vector - self.pads0[p]).norm();
                planned += 1;
            }
        }
        if planned > 0 {
            self.finger_displacement = self.finger_displacement.max(moved / planned as f64);
        }
        for p in 0..self.mean.len() {
            let mut e = EstimationError::of(&self.mean[p], &self.truth.pads[p], &palm);
            e.true_slip = self.slip[p].take_period();
            if self.plan.c_des[p].is_some() && self.truth.pads[p].in_contact {
                min_true_margin = min_true_margin.min(e.true_gamma);
            }
            self.errors[p] = e;
        }
        let min_true_margin = if min_true_margin.is_finite() {
            min_true_margin
        } else {
            0.0
        };
        if self.cfg.record_taxels {
            for r in self.tactile.readings() {
                let p = r.pressure();
                self.taxels.extend(p.iter().map(|v| *v as f32));
                self.taxels
                    .extend(std::iter::repeat_n(f32::NAN, self.max_taxels - p.len()));
            }
        }
        self.tick_estimates.extend_from_slice(&self.mean);
        self.tick_errors.extend_from_slice(&self.errors);
        self.ticks.push(TickRecord {
            time: t + dt,
            slip,
            min_true_margin,
            cost: out.cost,
            dq_norm: self.dq.iter().map(|v| v * v).sum::<f64>().sqrt(),
            status: out.status,
            control_us: us * 1e6,
        });
        Ok(!self.is_over())
    }

    /// Scores the trial.
    pub fn finish(self) -> TrialOutcome {
        let mut mask = 0u64;
        for (o, c) in &self.truth.points {
            if *o == self.obj && c.normal_force() > 0.0 {
                mask |= c.pads;
            }
        }
        let end = EndState {
            diverged: self.diverged,
            pads_in_contact: mask.count_ones() as usize,
            unsensed_contacts: self.truth.unsensed_on(self.obj).count,
            displacement: self.final_slip,
        };
        let outcome = self.cfg.outcome.classify(&end);
        let slip_score = SlipScore::of(
            &self.tick_errors,
            self.hand.pads.len(),
            self.dt * self.rate as f64,
        );
        let palm_inv = self.world.palm_pose().inverse();
        let errs: Vec<f64> = self
            .plan
            .c_des
            .iter()
            .zip(&self.truth.pads)
            .filter_map(|(c, t)| {
                let c = c.as_ref()?;
                (t.in_contact && t.contact.normal_force > 0.0)
                    .then(|| (palm_inv * t.contact.point - c).norm())
            })
            .collect();
        let plan_error = (!errs.is_empty()).then(|| errs.iter().sum::<f64>() / errs.len() as f64);
        let recovered = self
            .perturb_times
            .iter()
            .map(|&tp| recovery_time(&self.ticks, tp))
            .collect();
        let pads = self.hand.pads.len();
        let settling = {
            let times: Vec<f64> = self.ticks.iter().map(|t| t.time).collect();
            let margins: Vec<f64> = self.ticks.iter().map(|t| t.min_true_margin).collect();
            let forces: Vec<Vec<f64>> = (0..pads)
                .filter(|p| self.plan.c_des[*p].is_some())
                .map(|p| {
                    (0..self.ticks.len())
                        .map(|k| self.tick_errors[k * pads + p].true_f_n)
                        .collect()
                })
                .collect();
            Settling::measure(
                &times,
                &margins,
                &forces,
                &self.settle_windows,
                RECOVERY_MARGIN,
            )
        };
        let final_drop = self.world.object_com(self.obj).coords.dot(&self.down) - self.z0;
        let hold = HoldFigures {
            max_drop: self.max_drop.max(final_drop),
            final_drop,
            max_limit_violation: self.max_limit_violation,
            hand_normal_force: self.truth.links.iter().map(|l| l.normal_force).sum(),
            hand_force: self.truth.hand_force_on(self.obj).norm(),
        };
        TrialOutcome {
            interrupted: false,
            hold,
            settling,
            controller: self.controller.name().to_string(),
            outcome,
            held: outcome == GraspOutcome::Held,
            dropped: outcome == GraspOutcome::Dropped,
            diverged: outcome == GraspOutcome::Diverged,
            pads_in_contact: end.pads_in_contact,
            unsensed_contacts: end.unsensed_contacts,
            max_unsensed_force: self.max_unsensed_force,
            max_slip: self.max_slip,
            contact_slip: self.slip.iter().map(|s| s.distance).fold(0.0, f64::max),
            finger_displacement: self.finger_displacement,
            final_slip: self.final_slip,
            margin_recovered_at: recovered,
            statuses: self.statuses,
            slip_confusion: slip_score.confusion,
            slip_score,
            mu_belief: self.belief.mu,
            plan_error,
            ticks: self.ticks,
            tick_estimates: self.tick_estimates,
            tick_errors: self.tick_errors,
            pads,
            steps: self.steps,
            wall_time: self.started.map_or(0.0, |s| s.elapsed().as_secs_f64()),
            physics_time: self.physics_time,
            sense_time: self.sense_time,
            control_time: self.control_time,
            taxels: self.taxels,
            taxel_shape: (pads, self.max_taxels),
            taxel_grids: self
                .tactile
                .synth
                .pads
                .iter()
                .map(|p| (p.layout.rows, p.layout.cols))
                .collect(),
        }
    }
}

/// Every pad origin in the palm frame, m.
fn pad_origins(hand: &HandModel, world: &World) -> Vec<Vector3<f64>> {
    let palm_inv = world.palm_pose().inverse();
    hand.pads
        .iter()
        .map(|p| {
            (palm_inv * (world.body_pose(p.body) * p.pose_in_body))
                .translation
                .vector
        })
        .collect()
}

/// The earliest tick time ≥ `tp` from which the minimum true margin stays > 0 for
/// [`RECOVERY_HOLD`] s or to the last tick.
fn recovery_time(ticks: &[TickRecord], tp: f64) -> Option<f64> {
    let after: Vec<&TickRecord> = ticks.iter().filter(|t| t.time >= tp).collect();
    for (i, t) in after.iter().enumerate() {
        if t.min_true_margin <= RECOVERY_MARGIN {
            continue;
        }
        let ok = after[i..]
            .iter()
            .take_while(|u| u.time <= t.time + RECOVERY_HOLD)
            .all(|u| u.min_true_margin > RECOVERY_MARGIN);
        if ok {
            return Some(t.time);
        }
    }
    None
}

/// The `q` quantile of `v` (sorted in place; the sample at rank ⌈q·len⌉, 0 when empty).
fn upper_quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_unstable_by(f64::total_cmp);
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[k - 1]
}

/// Running mean of estimates over a control period.
#[derive(Clone, Debug, Default)]
struct Accum {
    n: usize,
    contact: usize,
    f_n: f64,
    cop: Vector3<f64>,
    cop_pad: Vector3<f64>,
    normal: Vector3<f64>,
    f_t: Vector3<f64>,
    lit: usize,
    mu_seen: f64,
    mu_seen_n: usize,
    /// Per-sample `|f_t| / F_n` of the samples in contact (capacity kept across periods).
    ratios: Vec<f64>,
}

impl Accum {
    fn add(&mut self, e: &ContactEstimate) {
        self.n += 1;
        if e.in_contact {
            self.contact += 1;
            self.f_n += e.f_n;
            self.cop += e.cop.coords;
            self.cop_pad += e.cop_pad.coords;
            self.normal += e.normal;
            self.f_t += e.f_t;
            self.lit += e.lit;
            self.ratios.push(e.ratio_upper);
            if let Some(m) = e.mu_seen {
                self.mu_seen += m;
                self.mu_seen_n += 1;
            }
        }
    }

    /// The mean over the samples in contact (in contact if most samples were), with γ and h
    /// recomputed from the means at friction `mu`; and reset.
    fn take(&mut self, mu: f64) -> ContactEstimate {
        let mut out = ContactEstimate::default();
        if self.contact * 2 > self.n && self.contact > 0 {
            let k = self.contact as f64;
            let f_n = self.f_n / k;
            let f_t = self.f_t / k;
            out = ContactEstimate {
                in_contact: true,
                f_n,
                cop: nalgebra::Point3::from(self.cop / k),
                cop_pad: nalgebra::Point3::from(self.cop_pad / k),
                normal: (self.normal / k)
                    .try_normalize(1e-12)
                    .unwrap_or(Vector3::z()),
                f_t,
                gamma: crate::estimate::friction_margin(mu, f_n, f_t.norm()),
                h: crate::estimate::slip_indicator(mu, f_n, f_t.norm()),
                lit: self.lit / self.contact,
                slip: false,
                // Seen in most of the period's samples in contact.
                mu_seen: (self.mu_seen_n * 2 > self.contact)
                    .then(|| self.mu_seen / self.mu_seen_n as f64),
                ratio_upper: upper_quantile(&mut self.ratios, 0.8),
            };
        }
        let mut ratios = std::mem::take(&mut self.ratios);
        ratios.clear();
        *self = Accum {
            ratios,
            ..Accum::default()
        };
        out
    }
}
