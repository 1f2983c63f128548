//! A trial in its main phase, one physics step at a time.

use super::accum::Accum;
use super::closing::close;
use super::outcome::{HoldFigures, QualityFigures, TickRecord, TrialOutcome, recovery_time};
use super::{RECOVERY_MARGIN, TrialConfig};
use crate::estimate::{ContactEstimate, FrictionBelief, Perception, SlipDetector};
use crate::grasp::GraspSetup;
use crate::metrics::{EstimationError, SETTLE_AFTER, Settling, SlipScore};
use crate::model::HandModel;
use crate::outcome::{EndState, GraspOutcome, SlipTracker};
use crate::refine::{ControlInput, ControlOutput, ControlStatus, Controller, GraspPlan};
use crate::sim::{GroundTruth, SimError, StepStatus, World};
use crate::tactile::TactileSystem;
use crate::timeline::Timeline;
use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// A trial's state at the end of its closing phase, before any controller acts: the world,
/// the tactile layer (with its random streams), the perception and the joint positions.
#[derive(Clone)]
pub struct ClosedGrasp {
    world: World,
    obj: usize,
    tactile: TactileSystem,
    perception: Perception,
    truth: GroundTruth,
    q: Vec<f64>,
    closed: super::closing::Closed,
    /// The plan from the model ([`GraspSetup::model_plan`]) when the setup asks for one:
    /// it depends on the setup alone, so it is computed once per closed grasp, not once
    /// per controller run from it.
    model_plan: Option<GraspPlan>,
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
    taxel_shear: Vec<f32>,
    frames: Vec<super::Frame>,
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
    /// Stopped by the caller (in the closing phase, or by `run_trial_until`).
    interrupted: bool,
    squeeze: Option<super::SqueezeFigures>,
    /// Scoring code's view of each control tick (see [`Trial::observe_ticks`]).
    observer: Option<TickObserver<'a>>,
}

/// What scoring code learns at each control tick, before the controller acts: ground
/// truth, which the controller never sees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickTruth {
    /// Time in the main phase, s.
    pub time: f64,
    /// The object's displacement in the palm frame since t = 0, m.
    pub displacement: f64,
    /// The smallest true friction margin `μ f_n − |f_t|` over the planned pads in true
    /// contact, N (0 when none touches).
    pub min_true_margin: f64,
    /// Planned pads in true contact.
    pub pads_in_contact: usize,
}

/// A callback that receives each tick's [`TickTruth`].
pub type TickObserver<'a> = Box<dyn FnMut(&TickTruth) + Send + 'a>;

/// What a controller is shown at a tick of trial `$t` (a macro so that the borrows stay
/// field by field, beside the trial's own controller's).
macro_rules! control_input {
    ($t:expr, $time:expr) => {
        ControlInput {
            time: $time,
            q: &$t.q,
            targets: &$t.targets,
            period: $t.dt * $t.rate as f64,
            contacts: &$t.mean,
            plan: &$t.plan,
            readings: $t.tactile.readings(),
        }
    };
}

/// A controller's own part of one tick's record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct MemberTick {
    /// [`TickRecord::cost`].
    pub cost: f64,
    /// [`TickRecord::dq_norm`].
    pub dq_norm: f64,
    /// [`TickRecord::status`].
    pub status: ControlStatus,
    /// [`TickRecord::control_us`].
    pub control_us: f64,
}

/// A controller's own records of a trial it shares with others (see
/// `runner::lockstep`): everything of its trial that is not the shared trajectory.
#[derive(Clone, Debug, Default)]
pub(crate) struct ControllerRecords {
    /// One per tick so far.
    pub ticks: Vec<MemberTick>,
    /// Ticks per status.
    pub statuses: BTreeMap<ControlStatus, u64>,
    /// Wall time of its control calls, s.
    pub control_time: f64,
    /// Its last change of the joint targets, rad (or m).
    pub dq: Vec<f64>,
}

impl ControllerRecords {
    /// Empty records for `n` joints.
    pub fn new(n: usize) -> Self {
        ControllerRecords {
            dq: vec![0.0; n],
            ..Default::default()
        }
    }

    /// Counts one tick's answer (with `self.dq` holding its change of the targets), as
    /// [`Trial`]'s control and record steps count their own controller's.
    pub fn count(&mut self, out: ControlOutput, us: f64) {
        self.control_time += us;
        *self.statuses.entry(out.status).or_insert(0) += 1;
        self.ticks.push(MemberTick {
            cost: out.cost,
            dq_norm: dq_norm(&self.dq),
            status: out.status,
            control_us: us * 1e6,
        });
    }
}

/// Asks `ctrl` for its change of the joint targets into `dq` (zeroed when not finite: the
/// controller promises finite values, the hand does not trust it). Returns the answer and
/// the call's wall time, s.
fn ask(ctrl: &mut dyn Controller, input: &ControlInput, dq: &mut [f64]) -> (ControlOutput, f64) {
    let tc = Instant::now();
    let out = ctrl.control(input, dq);
    let us = tc.elapsed().as_secs_f64();
    if !dq.iter().all(|v| v.is_finite()) {
        dq.fill(0.0);
    }
    (out, us)
}

/// The Euclidean norm of a change of the joint targets.
fn dq_norm(dq: &[f64]) -> f64 {
    dq.iter().map(|v| v * v).sum::<f64>().sqrt()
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
        Self::start_until(hand, setup, cfg, controller, &AtomicBool::new(false))
    }

    /// [`Trial::start`], with a closing phase that stops when `stop` is raised (checked
    /// before every physics step): the trial is then over before its main phase and its
    /// outcome is marked [`TrialOutcome::interrupted`].
    pub fn start_until(
        hand: &'a HandModel,
        setup: &GraspSetup,
        cfg: &'a TrialConfig,
        controller: &'a mut dyn Controller,
        stop: &AtomicBool,
    ) -> Result<Trial<'a>, SimError> {
        let closed = Self::close(hand, setup, cfg, stop)?;
        Self::from_closed(hand, cfg, controller, closed)
    }

    /// The closing phase alone (it does not involve the controller): the state a main
    /// phase starts from. Clone it to run several controllers from the same closed grasp;
    /// [`Trial::from_closed`] then continues exactly as [`Trial::start_until`] would.
    pub fn close(
        hand: &HandModel,
        setup: &GraspSetup,
        cfg: &TrialConfig,
        stop: &AtomicBool,
    ) -> Result<ClosedGrasp, SimError> {
        Timeline::new(&cfg.perturbations, hand).map_err(SimError::Config)?;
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
        // Closing phase, open loop: ramp, squeeze on the table, tare, remove the table, settle.
        let closed = close(
            hand,
            setup,
            &cfg.closing,
            &mut world,
            &mut tactile,
            &mut perception,
            &mut truth,
            &mut q,
            stop,
            cfg.record.frames,
        )?;
        let model_plan = if setup.plan_from_model {
            setup.model_plan(hand)?
        } else {
            None
        };
        Ok(ClosedGrasp {
            world,
            obj,
            tactile,
            perception,
            truth,
            q,
            closed,
            model_plan,
        })
    }

    /// Starts the main phase from a closed grasp (see [`Trial::close`]; the grasp carries
    /// what it needs of the setup it was closed with, the plan included).
    pub fn from_closed(
        hand: &'a HandModel,
        cfg: &'a TrialConfig,
        controller: &'a mut dyn Controller,
        grasp: ClosedGrasp,
    ) -> Result<Trial<'a>, SimError> {
        let timeline = Timeline::new(&cfg.perturbations, hand).map_err(SimError::Config)?;
        let ClosedGrasp {
            world,
            obj,
            tactile,
            perception,
            truth,
            q,
            closed,
            model_plan,
        } = grasp;
        let n = hand.num_joints();
        let (diverged, max_limit_violation) = (closed.diverged, closed.max_limit_violation);
        let dt = world.dt();
        let steps = |t: f64| (t / dt).round() as u64;
        cfg.outcome.validate()?;
        let plan = model_plan.unwrap_or_else(|| GraspPlan::from_estimates(perception.estimates()));
        let down = nalgebra::Vector3::from(cfg.world.gravity)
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
            taxels: if cfg.record.taxels {
                Vec::with_capacity(n_ticks * pads * max_taxels)
            } else {
                Vec::new()
            },
            taxel_shear: Vec::new(),
            // The closing phase's frames: empty unless `cfg.record.frames` asked for them.
            frames: closed.frames,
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
            interrupted: closed.interrupted,
            squeeze: closed.squeeze,
            observer: None,
        })
    }

    /// Whether the trial is over (its duration reached, the object gone beyond `stop_distance`, or the physics
    /// diverged).
    pub fn is_over(&self) -> bool {
        self.diverged || self.gone || self.interrupted || self.i >= self.n_main
    }

    /// Calls `f` at every control tick, before the controller, with that tick's ground
    /// truth: for scoring code (a reward), never for the controller.
    pub fn observe_ticks(&mut self, f: TickObserver<'a>) {
        self.observer = Some(f);
    }

    /// The plan recorded at the end of the closing phase.
    pub fn plan(&self) -> &GraspPlan {
        &self.plan
    }

    /// One physics step of the main phase (and a control tick when it is due). Returns
    /// whether there are more steps to run.
    pub fn step(&mut self) -> Result<bool, SimError> {
        if let Some((time, slip)) = self.advance()? {
            self.prepare_control();
            let (out, us) = self.consult_own(time);
            self.finish_own_tick(time, slip, out, us)?;
        }
        Ok(!self.is_over())
    }

    /// The step up to its control tick: the timeline, the physics, sensing, the frame and
    /// the stop test, and at a tick the observer. Returns the tick's time, s, and the
    /// object's displacement, m, when a control tick is due.
    pub(crate) fn advance(&mut self) -> Result<Option<(f64, f64)>, SimError> {
        if self.is_over() {
            return Ok(None);
        }
        self.started.get_or_insert_with(Instant::now);
        let (dt, i) = (self.dt, self.i);
        let t = i as f64 * dt;
        self.i += 1;
        self.timeline.apply(
            t,
            dt,
            &self.palm0,
            &mut self.world,
            self.obj,
            &mut self.tactile,
        )?;
        let Some(stepped_at) = self.physics() else {
            return Ok(None);
        };
        let slip = self.sense(stepped_at);
        let tick = (i + 1) % self.rate == 0;
        if let Some(rate) = self.cfg.record.frames
            && (tick || rate == super::FrameRate::Physics)
        {
            self.frames.push(super::Frame::of(
                &self.world,
                &self.truth,
                t + dt,
                i as i64,
                tick,
                self.hand.bodies.len(),
            ));
        }
        if slip > self.cfg.outcome.stop_distance {
            self.gone = true;
            return Ok(None);
        }
        if !tick {
            return Ok(None);
        }
        if let Some(f) = self.observer.as_mut() {
            let (mut margin, mut touching) = (f64::INFINITY, 0);
            for (p, pc) in self.truth.pads.iter().enumerate() {
                let c = &pc.contact;
                if self.plan.c_des[p].is_some() && pc.in_contact && c.normal_force > 0.0 {
                    margin = margin.min(c.friction * c.normal_force - c.tangential_force.norm());
                    touching += 1;
                }
            }
            f(&TickTruth {
                time: t + dt,
                displacement: slip,
                min_true_margin: if touching > 0 { margin } else { 0.0 },
                pads_in_contact: touching,
            });
        }
        Ok(Some((t + dt, slip)))
    }

    /// Physics: one step of the world, with the drop and joint-limit figures. Returns when
    /// it ended (for the sensing time), `None` when the physics diverged.
    fn physics(&mut self) -> Option<Instant> {
        let t0 = Instant::now();
        let status = self.world.step();
        let t1 = Instant::now();
        self.physics_time += (t1 - t0).as_secs_f64();
        self.steps += 1;
        let drop = self.world.object_com(self.obj).coords.dot(&self.down) - self.z0;
        self.max_drop = self.max_drop.max(drop);
        if status == StepStatus::Diverged {
            self.diverged = true;
            return None;
        }
        Some(t1)
    }

    /// Sensing: ground truth, true slip, taxel synthesis, the sensors and the estimators
    /// (accumulated over the control period). Returns the object's displacement in the palm
    /// frame since t = 0, m.
    fn sense(&mut self, stepped_at: Instant) -> f64 {
        let (world, obj, dt) = (&mut self.world, self.obj, self.dt);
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
        self.max_limit_violation = self.max_limit_violation.max(world.limit_violation(&self.q));
        let est =
            self.perception
                .update_kept(&self.q, self.tactile.readings(), self.tactile.written());
        for (a, e) in self.acc.iter_mut().zip(est) {
            a.add(e);
        }
        let palm = world.palm_pose();
        let rel = palm.inverse() * world.object_pose(obj);
        let slip = (rel.translation.vector - self.obj0.translation.vector).norm();
        self.max_slip = self.max_slip.max(slip);
        self.final_slip = slip;
        self.sense_time += stepped_at.elapsed().as_secs_f64();
        slip
    }

    /// Control, the part of a tick that does not involve the controller: the period's mean
    /// estimates, the friction belief and the slip flag (then [`Self::consult_own`] asks
    /// the controller and [`Self::finish_own_tick`] applies and records its answer).
    pub(crate) fn prepare_control(&mut self) {
        let mu = self.belief.mu;
        for (m, a) in self.mean.iter_mut().zip(self.acc.iter_mut()) {
            *m = a.take(mu);
        }
        self.belief.observe(&mut self.mean);
        self.detector.update(&mut self.mean);
    }

    /// The trial's own controller's answer to this tick (after [`Self::prepare_control`]),
    /// written into its change of the targets, with its wall time, s.
    pub(crate) fn consult_own(&mut self, time: f64) -> (ControlOutput, f64) {
        let input = control_input!(self, time);
        ask(&mut *self.controller, &input, &mut self.dq)
    }

    /// Another controller's answer to this tick (after [`Self::prepare_control`]), written
    /// into `dq`, with its wall time, s: what [`Self::consult_own`] would have given, had
    /// `ctrl` been the trial's controller.
    pub(crate) fn consult(
        &self,
        ctrl: &mut dyn Controller,
        time: f64,
        dq: &mut [f64],
    ) -> (ControlOutput, f64) {
        ask(ctrl, &control_input!(self, time), dq)
    }

    /// The joint targets that a change `dq` of them gives (before the world's clamp), into
    /// `out`; `None` for `dq`: the trial's own controller's last answer.
    pub(crate) fn targets_after(&self, dq: Option<&[f64]>, out: &mut Vec<f64>) {
        let dq = dq.unwrap_or(&self.dq);
        out.clear();
        out.extend(self.targets.iter().zip(dq).map(|(t, d)| t + d));
    }

    /// The rest of a tick after [`Self::consult_own`]: the answer (in `self.dq`) applied
    /// (its status and time counted, the joint targets moved) and recorded.
    pub(crate) fn finish_own_tick(
        &mut self,
        time: f64,
        slip: f64,
        out: ControlOutput,
        us: f64,
    ) -> Result<(), SimError> {
        self.control_time += us;
        *self.statuses.entry(out.status).or_insert(0) += 1;
        for j in 0..self.dq.len() {
            self.targets[j] += self.dq[j];
        }
        self.world.set_joint_targets(&self.targets)?;
        self.targets.copy_from_slice(self.world.joint_targets());
        self.record(time, slip, out, us);
        Ok(())
    }

    /// The control rate: physics steps per control tick.
    pub(crate) fn rate(&self) -> u64 {
        self.rate
    }

    /// A copy of the trial, state and records, run from now on by `controller` (whose
    /// records so far [`Self::adopt`] then puts in place of this trial's controller's).
    /// The copy has no tick observer.
    pub(crate) fn fork(&self, controller: &'a mut dyn Controller) -> Trial<'a> {
        Trial {
            hand: self.hand,
            cfg: self.cfg,
            controller,
            world: self.world.clone(),
            obj: self.obj,
            tactile: self.tactile.clone(),
            perception: self.perception.clone(),
            truth: self.truth.clone(),
            q: self.q.clone(),
            targets: self.targets.clone(),
            dq: self.dq.clone(),
            plan: self.plan.clone(),
            palm0: self.palm0,
            obj0: self.obj0,
            dt: self.dt,
            rate: self.rate,
            n_main: self.n_main,
            i: self.i,
            acc: self.acc.clone(),
            belief: self.belief.clone(),
            detector: self.detector.clone(),
            mean: self.mean.clone(),
            errors: self.errors.clone(),
            timeline: self.timeline.clone(),
            slip: self.slip.clone(),
            pads0: self.pads0.clone(),
            finger_displacement: self.finger_displacement,
            max_unsensed_force: self.max_unsensed_force,
            ticks: self.ticks.clone(),
            tick_estimates: self.tick_estimates.clone(),
            tick_errors: self.tick_errors.clone(),
            statuses: self.statuses.clone(),
            max_slip: self.max_slip,
            final_slip: self.final_slip,
            gone: self.gone,
            diverged: self.diverged,
            taxels: self.taxels.clone(),
            taxel_shear: self.taxel_shear.clone(),
            frames: self.frames.clone(),
            max_taxels: self.max_taxels,
            perturb_times: self.perturb_times.clone(),
            settle_windows: self.settle_windows.clone(),
            physics_time: self.physics_time,
            control_time: self.control_time,
            sense_time: self.sense_time,
            steps: self.steps,
            started: self.started,
            down: self.down,
            z0: self.z0,
            max_drop: self.max_drop,
            max_limit_violation: self.max_limit_violation,
            interrupted: self.interrupted,
            squeeze: self.squeeze.clone(),
            observer: None,
        }
    }

    /// Puts a controller's own records (one [`MemberTick`] per tick so far, its status
    /// counts and control time, its last change of the targets) in place of those of the
    /// controller the trial was run by: with the trajectory the same, they are all that
    /// differs between the two controllers' trials.
    pub(crate) fn adopt(&mut self, own: &ControllerRecords) {
        assert_eq!(own.ticks.len(), self.ticks.len(), "one record per tick");
        for (t, m) in self.ticks.iter_mut().zip(&own.ticks) {
            t.cost = m.cost;
            t.dq_norm = m.dq_norm;
            t.status = m.status;
            t.control_us = m.control_us;
        }
        self.statuses = own.statuses.clone();
        self.control_time = own.control_time;
        self.dq.copy_from_slice(&own.dq);
    }

    /// Record: the tick's true margins, estimation errors, fingertip motion and (when
    /// asked) the taxel readings.
    fn record(&mut self, time: f64, slip: f64, out: ControlOutput, control_s: f64) {
        let world = &self.world;
        let palm = world.palm_pose();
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
        if self.cfg.record.taxels {
            let any_shear = self
                .tactile
                .readings()
                .iter()
                .any(|r| !r.shear().is_empty());
            for r in self.tactile.readings() {
                let p = r.pressure();
                self.taxels.extend(p.iter().map(|v| *v as f32));
                self.taxels
                    .extend(std::iter::repeat_n(f32::NAN, self.max_taxels - p.len()));
                if any_shear {
                    let sh = r.shear();
                    for k in 0..self.max_taxels {
                        match sh.get(k) {
                            Some(v) => self
                                .taxel_shear
                                .extend([v.x as f32, v.y as f32, v.z as f32]),
                            None => self.taxel_shear.extend([f32::NAN; 3]),
                        }
                    }
                }
            }
        }
        self.tick_estimates.extend_from_slice(&self.mean);
        self.tick_errors.extend_from_slice(&self.errors);
        let (quality_estimated, quality_true) = if self.cfg.record.quality {
            (self.estimated_quality(&self.mean), self.true_quality())
        } else {
            (None, None)
        };
        self.ticks.push(TickRecord {
            time,
            slip,
            object_pose: self.world.object_pose(self.obj),
            min_true_margin,
            cost: out.cost,
            dq_norm: dq_norm(&self.dq),
            status: out.status,
            control_us: control_s * 1e6,
            quality_estimated,
            quality_true,
        });
    }

    /// ε of the estimated contacts (centres of pressure and pad normals of the pads in
    /// contact, about their centroid, μ the belief).
    fn estimated_quality(&self, estimates: &[ContactEstimate]) -> Option<f64> {
        let c: Vec<_> = estimates
            .iter()
            .filter(|e| e.in_contact)
            .map(|e| (e.cop, e.normal))
            .collect();
        epsilon(&c, None, self.belief.mu)
    }

    /// ε of the true pad contacts, about the object's centre of mass, with their μ.
    fn true_quality(&self) -> Option<f64> {
        let touching: Vec<_> = self
            .truth
            .pads
            .iter()
            .filter(|t| t.in_contact && t.contact.normal_force > 0.0)
            .collect();
        let c: Vec<_> = touching
            .iter()
            .map(|t| (t.contact.point, t.contact.normal))
            .collect();
        let mu = touching.first().map_or(0.0, |t| t.contact.friction);
        epsilon(&c, Some(self.world.object_com(self.obj)), mu)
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
        let quality = if !self.cfg.record.grasp_quality {
            QualityFigures::default()
        } else {
            let planned: Vec<_> = self
                .plan
                .c_des
                .iter()
                .zip(&self.plan.n_des)
                .filter_map(|(c, n)| c.map(|c| (c, *n)))
                .collect();
            let last = self
                .tick_estimates
                .len()
                .saturating_sub(self.hand.pads.len());
            QualityFigures {
                planned: epsilon(&planned, None, self.cfg.estimator.mu),
                estimated: self.estimated_quality(&self.tick_estimates[last..]),
                truth: self.true_quality(),
            }
        };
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
            interrupted: self.interrupted,
            squeeze: self.squeeze,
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
            quality,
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
            taxel_shear: self.taxel_shear,
            replay: self.cfg.record.frames.map(|rate| super::Replay {
                rate,
                frames: self.frames,
                plan: self.plan.clone(),
                object: self.obj,
            }),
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

/// The Ferrari–Canny ε of contacts (points, unit inward normals) with friction `mu`,
/// torques about `about` (default their centroid); `None` without a contact.
fn epsilon(
    c: &[(nalgebra::Point3<f64>, Vector3<f64>)],
    about: Option<nalgebra::Point3<f64>>,
    mu: f64,
) -> Option<f64> {
    use crate::quality::{CONE_EDGES, Contact, grasp_epsilon};
    if c.is_empty() {
        return None;
    }
    let centroid = nalgebra::Point3::from(
        c.iter().map(|(p, _)| p.coords).sum::<Vector3<f64>>() / c.len() as f64,
    );
    let o = about.unwrap_or(centroid);
    let contacts: Vec<Contact> = c
        .iter()
        .map(|(p, n)| Contact {
            point: nalgebra::Point3::from(p - o),
            normal: *n,
        })
        .collect();
    Some(grasp_epsilon(&contacts, mu, CONE_EDGES, None))
}
