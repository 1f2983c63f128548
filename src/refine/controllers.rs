//! The baselines, the lesson's QP (`qp-lesson`) and the decision flow they share (lesson
//! Problem 5); the force-level `qp` is in `force.rs`.

use super::{
    ControlInput, ControlOutput, ControlStatus, Controller, ControllerKind, CostConfig, LocalModel,
    LocalQp, QpData, QpStatus,
};
use crate::model::{HandModel, Kinematics, LinkPoses};
use crate::validate::{FieldError, count_within, non_negative, positive};
use nalgebra::{DMatrix, DVector};

/// The default control rate, Hz: scenarios without `[controller] rate_hz` or
/// `rate_divisor` run their controller at this rate whatever their dt.
pub const CONTROL_RATE_HZ: f64 = 100.0;

/// Settings shared by the refining controllers.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerConfig {
    /// Control rate as a divisor of the physics rate (default: [`CONTROL_RATE_HZ`] at the
    /// default dt, 10 steps of 1 ms).
    pub rate_divisor: usize,
    /// The cost.
    pub cost: CostConfig,
    /// Required slip margin: the QP enforces `h ≤ −margin` (default 0.2).
    pub slip_margin: f64,
    /// Refinement starts when some planned pad has `h > −trigger` (default 0.3) ...
    pub trigger: f64,
    /// ... or its centre of pressure is more than this many pitches from the plan
    /// (default 2), or a planned pad has lost contact.
    pub deviation_pitches: f64,
    /// Per-joint trust region per tick, rad (default 0.01).
    pub trust_region: f64,
    /// Converged when |ΔJ| < this (relative, default 1e-3), |Δq| < `converge_dq` and every
    /// planned pad has `h ≤ −slip_margin`.
    pub converge_dj: f64,
    /// See `converge_dj`, rad (default 1e-4).
    pub converge_dq: f64,
    /// Gradient step size α, rad per unit of gradient (default 0.00025: tuned on the
    /// training seeds of the payload, push and friction-drop studies, 100 trials each:
    /// 79 + 70 + 92 successes against 65 + 51 + 45 at the former 0.005).
    pub step_size: f64,
    /// Grip baseline: push per tick along each pad normal, m (default 0.00025: tuned as
    /// `step_size`: 61 + 71 + 88 against 31 + 72 + 66 at the former 0.0005).
    pub grip_step: f64,
    /// Slack penalties of the QP: quadratic and linear (default 1e4 and 1e3).
    pub slack_weights: (f64, f64),
    /// Keep the predicted net normal-force change on the object within
    /// `balance_tolerance` per tick: squeeze through internal forces, do not push the object
    /// away (default true).
    pub balance: bool,
    /// See `balance`, N per component per tick (default 0.02).
    pub balance_tolerance: f64,
    /// Largest decrease of h the QP asks for in one tick (default 0.05).
    pub max_dh: f64,
    /// Learn each pad's grip stiffness online from the force change after each push
    /// (default true); otherwise use the servo model only.
    pub learn_stiffness: bool,
    /// Stall detection (the lesson's "or a maximum number of iterations"): refinement stops
    /// when the worst planned pad's h has not come down by `stall_progress` over this many
    /// ticks (default 30: 0.3 s at 100 Hz; 0 turns it off) ...
    pub stall_ticks: u32,
    /// ... see `stall_ticks` (default 0.01) ...
    pub stall_progress: f64,
    /// ... and after a stall it restarts only when that h has risen by this much above its
    /// level at the stall, or a planned pad lost contact (default 0.05).
    pub rearm_margin: f64,
    /// The force-level `qp` controller's own settings.
    pub force: super::ForceConfig,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            rate_divisor: crate::validate::steps_per_period(
                CONTROL_RATE_HZ,
                crate::sim::WorldConfig::default().dt,
                "rate_divisor",
            )
            .expect("the default rate divides the default step"),
            cost: CostConfig::default(),
            slip_margin: 0.2,
            trigger: 0.3,
            deviation_pitches: 2.0,
            trust_region: 0.01,
            converge_dj: 1e-3,
            converge_dq: 1e-4,
            step_size: 0.00025,
            grip_step: 0.00025,
            slack_weights: (1e4, 1e3),
            balance: true,
            balance_tolerance: 0.02,
            max_dh: 0.05,
            learn_stiffness: true,
            stall_ticks: 30,
            stall_progress: 0.01,
            rearm_margin: 0.05,
            force: super::ForceConfig::default(),
        }
    }
}

impl ControllerConfig {
    /// Checks every value; the message names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        let (pos, nonneg) = (positive, non_negative);
        count_within(self.rate_divisor, 1, 1000, "rate_divisor")?;
        nonneg(self.cost.w_slip, "w_slip")?;
        nonneg(self.cost.w_pos, "w_pos")?;
        nonneg(self.cost.w_align, "w_align")?;
        pos(self.cost.lambda, "lambda")?;
        if let Some(k) = self.cost.grip_stiffness {
            pos(k, "grip_stiffness")?;
        }
        nonneg(self.slip_margin, "slip_margin")?;
        nonneg(self.trigger, "trigger")?;
        pos(self.deviation_pitches, "deviation_pitches")?;
        pos(self.trust_region, "trust_region")?;
        pos(self.step_size, "step_size")?;
        nonneg(self.grip_step, "grip_step")?;
        pos(self.slack_weights.0, "slack_weights")?;
        nonneg(self.slack_weights.1, "slack_weights")?;
        nonneg(self.balance_tolerance, "balance_tolerance")?;
        pos(self.max_dh, "max_dh")?;
        nonneg(self.stall_progress, "stall_progress")?;
        nonneg(self.rearm_margin, "rearm_margin")?;
        self.force.validate()
    }
}

/// The decision state: refine or hold, with convergence and re-arming.
#[derive(Clone, Debug, Default)]
pub struct Decision {
    refining: bool,
    last_cost: Option<f64>,
    /// Ticks spent refining.
    pub refine_ticks: u64,
    /// Times refinement was (re)armed.
    pub armed: u64,
    /// Times it converged.
    pub converged: u64,
    /// Times it stalled (see [`ControllerConfig::stall_ticks`]).
    pub stalled: u64,
    /// The worst h when it last stalled, until it restarts.
    stall_level: Option<f64>,
    /// The worst h at the start of the current progress window, and the window's ticks.
    window: Option<(f64, u32)>,
}

impl Decision {
    /// Whether to refine at this tick, given the model and the last step size.
    fn decide(
        &mut self,
        model: &LocalModel,
        input: &ControlInput,
        cfg: &ControllerConfig,
        pitches: &[f64],
        last_dq: f64,
    ) -> bool {
        let mut trigger = false;
        let mut lost = false;
        let mut all_safe = true;
        let mut worst = f64::NEG_INFINITY;
        for p in 0..input.contacts.len() {
            let Some(_) = input.plan.c_des[p] else {
                continue;
            };
            let e = &input.contacts[p];
            if !e.in_contact {
                trigger = true;
                lost = true;
                continue;
            }
            worst = worst.max(e.h);
            if e.h > -cfg.trigger {
                trigger = true;
            }
            if e.h > -cfg.slip_margin {
                all_safe = false;
            }
            if model.r_pos[p].norm() > cfg.deviation_pitches * pitches[p] {
                trigger = true;
            }
        }
        // After a stall, only a clearly worse margin or a lost contact restarts refinement.
        if let Some(level) = self.stall_level
            && !lost
            && worst <= level + cfg.rearm_margin
        {
            trigger = false;
        }
        if !self.refining && trigger {
            self.refining = true;
            self.armed += 1;
            self.last_cost = None;
            self.stall_level = None;
            self.window = None;
        } else if self.refining {
            let dj = self
                .last_cost
                .map(|c| (c - model.cost).abs() / c.max(1e-12))
                .unwrap_or(f64::INFINITY);
            if dj < cfg.converge_dj && last_dq < cfg.converge_dq && all_safe {
                self.refining = false;
                self.converged += 1;
            } else if cfg.stall_ticks > 0 && worst.is_finite() {
                let (start, ticks) = self.window.get_or_insert((worst, 0));
                *ticks += 1;
                if *ticks >= cfg.stall_ticks {
                    if worst > *start - cfg.stall_progress {
                        self.refining = false;
                        self.stalled += 1;
                        self.stall_level = Some(worst);
                        self.window = None;
                    } else {
                        self.window = Some((worst, 0));
                    }
                }
            }
        }
        self.last_cost = Some(model.cost);
        if self.refining {
            self.refine_ticks += 1;
        }
        self.refining
    }
}

/// What every refining controller needs: the robot's kinematics and pads.
#[derive(Clone, Debug)]
pub(super) struct Robot {
    pub(super) kin: Kinematics,
    pub(super) poses: LinkPoses,
    pub(super) pad_bodies: Vec<usize>,
    pub(super) pitches: Vec<f64>,
    pub(super) chains: Vec<Vec<usize>>,
    lower: DVector<f64>,
    upper: DVector<f64>,
    /// Servo stiffness per joint, N·m/rad.
    pub(super) stiffness: Vec<f64>,
    /// Servo damping per joint, N·m·s/rad.
    pub(super) damping: Vec<f64>,
    /// Torque cap per joint, N·m.
    pub(super) max_torque: Vec<f64>,
    pub(super) model: LocalModel,
    /// Δq bounds of the tick (see [`Robot::bounds`]).
    pub(super) lo: DVector<f64>,
    pub(super) hi: DVector<f64>,
}

impl Robot {
    pub(super) fn new(hand: &HandModel, pitches: &[f64]) -> Self {
        let kin = Kinematics::new(hand);
        let pad_bodies: Vec<usize> = hand.pads.iter().map(|p| p.body).collect();
        let chains = pad_bodies.iter().map(|b| kin.chain(*b).to_vec()).collect();
        Robot {
            model: LocalModel::new(pad_bodies.len(), hand.num_joints()),
            kin,
            poses: LinkPoses::default(),
            pad_bodies,
            pitches: pitches.to_vec(),
            chains,
            lower: hand.lower_limits(),
            upper: hand.upper_limits(),
            stiffness: hand.actuators.iter().map(|a| a.stiffness).collect(),
            damping: hand.actuators.iter().map(|a| a.damping).collect(),
            max_torque: hand.actuators.iter().map(|a| a.max_torque).collect(),
            lo: DVector::zeros(hand.num_joints()),
            hi: DVector::zeros(hand.num_joints()),
        }
    }

    pub(super) fn linearise(&mut self, input: &ControlInput, cfg: &ControllerConfig) -> bool {
        if !input.q.iter().all(|v| v.is_finite()) {
            return false;
        }
        self.kin.forward(input.q, &mut self.poses);
        self.model.update(
            &self.kin,
            &self.poses,
            &self.pad_bodies,
            &self.pitches,
            &self.stiffness,
            input.contacts,
            input.plan,
            &cfg.cost,
        );
        self.model.cost.is_finite()
    }

    /// Linearises and runs the decision flow: `Ok(cost)` to refine, `Err(output)` to return
    /// at once (hold, or a fallback on non-finite input).
    fn prepare(
        &mut self,
        decision: &mut Decision,
        input: &ControlInput,
        cfg: &ControllerConfig,
        last_dq: &mut f64,
        delta: &mut [f64],
    ) -> Result<f64, ControlOutput> {
        if !self.linearise(input, cfg) {
            return Err(hold(
                delta,
                ControlStatus::Fallback(QpStatus::NonFiniteInput),
                0.0,
            ));
        }
        let cost = self.model.cost;
        if !decision.decide(&self.model, input, cfg, &self.pitches, *last_dq) {
            *last_dq = 0.0;
            return Err(hold(delta, ControlStatus::Hold, cost));
        }
        Ok(cost)
    }

    /// Δq bounds into `self.lo`, `self.hi`: joint limits on targets + Δq, intersected with
    /// the trust region.
    pub(super) fn bounds(&mut self, targets: &[f64], tr: f64) {
        for j in 0..targets.len() {
            (self.lo[j], self.hi[j]) = dq_bounds(self.lower[j], self.upper[j], targets[j], tr);
        }
    }
}

/// The bounds on one joint's Δq at a tick: its limits `[lower, upper]` on the target
/// `target + Δq`, within the trust region `±tr` (and never excluding 0, so that holding is
/// always allowed).
pub fn dq_bounds(lower: f64, upper: f64, target: f64, tr: f64) -> (f64, f64) {
    (
        (lower - target).max(-tr).min(0.0),
        (upper - target).min(tr).max(0.0),
    )
}

/// Zero change: hold the targets.
pub(super) fn hold(delta: &mut [f64], status: ControlStatus, cost: f64) -> ControlOutput {
    delta.fill(0.0);
    ControlOutput {
        status,
        cost: if cost.is_finite() { cost } else { 0.0 },
    }
}

/// Writes `dq` into `delta` if every entry is finite (else holds).
pub(super) fn emit(
    delta: &mut [f64],
    dq: &DVector<f64>,
    status: ControlStatus,
    cost: f64,
) -> ControlOutput {
    if dq.len() != delta.len() || !dq.iter().all(|v| v.is_finite()) {
        return hold(
            delta,
            ControlStatus::Fallback(QpStatus::NonFiniteInput),
            cost,
        );
    }
    delta.copy_from_slice(dq.as_slice());
    ControlOutput { status, cost }
}

/// `open-loop`: holds the planned targets.
#[derive(Clone, Debug)]
pub struct OpenLoop {
    n: usize,
    rate: usize,
}

impl OpenLoop {
    /// For `n` joints.
    pub fn new(n: usize, cfg: &ControllerConfig) -> Self {
        OpenLoop {
            n,
            rate: cfg.rate_divisor,
        }
    }
}

impl Controller for OpenLoop {
    fn name(&self) -> &'static str {
        ControllerKind::OpenLoop.name()
    }
    fn rate_divisor(&self) -> usize {
        self.rate
    }
    fn control(&mut self, _input: &ControlInput, delta: &mut [f64]) -> ControlOutput {
        debug_assert_eq!(delta.len(), self.n);
        hold(delta, ControlStatus::Hold, 0.0)
    }
    fn reset(&mut self) {}
}

/// `grip`: the reactive baseline. When a planned pad's slip indicator rises above
/// `−trigger`, squeeze: push every planned pad `grip_step` along its normal through
/// `J_cᵀ` (damped least squares), within the trust region.
#[derive(Clone, Debug)]
pub struct GripController {
    cfg: ControllerConfig,
    robot: Robot,
    dq: DVector<f64>,
}

impl GripController {
    /// For `hand`, with the pads' taxel pitches.
    pub fn new(hand: &HandModel, pitches: &[f64], cfg: &ControllerConfig) -> Self {
        GripController {
            cfg: cfg.clone(),
            robot: Robot::new(hand, pitches),
            dq: DVector::zeros(hand.num_joints()),
        }
    }
}

impl Controller for GripController {
    fn name(&self) -> &'static str {
        ControllerKind::Grip.name()
    }
    fn rate_divisor(&self) -> usize {
        self.cfg.rate_divisor
    }
    fn control(&mut self, input: &ControlInput, delta: &mut [f64]) -> ControlOutput {
        if !self.robot.linearise(input, &self.cfg) {
            return hold(
                delta,
                ControlStatus::Fallback(QpStatus::NonFiniteInput),
                0.0,
            );
        }
        let m = &self.robot.model;
        let slipping = (0..m.active.len()).any(|p| m.active[p] && m.h[p] > -self.cfg.trigger);
        if !slipping {
            return hold(delta, ControlStatus::Hold, m.cost);
        }
        let cost = m.cost;
        self.dq.fill(0.0);
        for p in 0..m.active.len() {
            if !m.active[p] {
                continue;
            }
            let jc = &m.jc[p];
            // J_c J_cᵀ entry by entry (no temporary transpose).
            let a = nalgebra::Matrix3::from_fn(|r, c| jc.row(r).dot(&jc.row(c)))
                + nalgebra::Matrix3::identity() * 1e-4;
            if let Some(inv) = a.try_inverse() {
                let v = inv * (input.contacts[p].normal * self.cfg.grip_step);
                self.dq.gemv_tr(1.0, jc, &v, 1.0);
            }
        }
        self.robot.bounds(input.targets, self.cfg.trust_region);
        for j in 0..self.dq.len() {
            self.dq[j] = self.dq[j].clamp(self.robot.lo[j], self.robot.hi[j]);
        }
        emit(delta, &self.dq, ControlStatus::Step, cost)
    }
    fn reset(&mut self) {}
}

/// One projected gradient step `Δq = clamp(−α ∇J, lb, ub)` (lesson §6, with real normals
/// and the real shear estimate).
pub fn projected_gradient_step(
    grad: &DVector<f64>,
    alpha: f64,
    lo: &DVector<f64>,
    hi: &DVector<f64>,
) -> DVector<f64> {
    (-grad * alpha).zip_zip_map(lo, hi, |v, l, h| v.clamp(l, h))
}

/// `gradient`: the lesson's projected gradient step on J, under the decision flow.
#[derive(Clone, Debug)]
pub struct GradientController {
    cfg: ControllerConfig,
    robot: Robot,
    decision: Decision,
    h: DMatrix<f64>,
    g: DVector<f64>,
    dq: DVector<f64>,
    last_dq: f64,
}

impl GradientController {
    /// For `hand`, with the pads' taxel pitches.
    pub fn new(hand: &HandModel, pitches: &[f64], cfg: &ControllerConfig) -> Self {
        let n = hand.num_joints();
        GradientController {
            cfg: cfg.clone(),
            robot: Robot::new(hand, pitches),
            decision: Decision::default(),
            h: DMatrix::zeros(n, n),
            g: DVector::zeros(n),
            dq: DVector::zeros(n),
            last_dq: 0.0,
        }
    }

    /// The decision state.
    pub fn decision(&self) -> &Decision {
        &self.decision
    }
}

impl Controller for GradientController {
    fn name(&self) -> &'static str {
        ControllerKind::Gradient.name()
    }
    fn rate_divisor(&self) -> usize {
        self.cfg.rate_divisor
    }
    fn control(&mut self, input: &ControlInput, delta: &mut [f64]) -> ControlOutput {
        let cost = match self.robot.prepare(
            &mut self.decision,
            input,
            &self.cfg,
            &mut self.last_dq,
            delta,
        ) {
            Ok(c) => c,
            Err(out) => return out,
        };
        let mut cfg_cost = self.cfg.cost.clone();
        cfg_cost.lambda = 0.0;
        self.robot
            .model
            .hessian_gradient(&cfg_cost, &mut self.h, &mut self.g);
        // The slip margin as a penalty: push h below −margin, not just below 0. For h > 0
        // this adds to the lesson's own max(0, h)² term, so the coefficient is continuous
        // at h = 0 (it used to apply only for h ≤ 0, and fell ~200× just above 0).
        let m = &self.robot.model;
        for p in 0..m.active.len() {
            if m.active[p] && m.h[p] > -self.cfg.slip_margin {
                let w = 2.0 * self.cfg.cost.w_slip * (m.h[p] + self.cfg.slip_margin);
                self.g.axpy(w, &m.grad_h[p], 1.0);
            }
        }
        self.robot.bounds(input.targets, self.cfg.trust_region);
        let alpha = self.cfg.step_size;
        for j in 0..self.dq.len() {
            self.dq[j] = (-self.g[j] * alpha).clamp(self.robot.lo[j], self.robot.hi[j]);
        }
        let out = emit(delta, &self.dq, ControlStatus::Step, cost);
        self.last_dq = if out.status == ControlStatus::Step {
            self.dq.norm()
        } else {
            0.0
        };
        out
    }
    fn reset(&mut self) {
        self.decision = Decision::default();
        self.last_dq = 0.0;
    }
}

/// `qp-lesson`: the lesson's local QP with linearised slip margins `h + ∇hᵀ Δq ≤ −margin`
/// (penalised slack), joint limits and a trust region, solved with Clarabel.
#[derive(Debug)]
pub struct QpController {
    cfg: ControllerConfig,
    robot: Robot,
    decision: Decision,
    qp: LocalQp,
    data: QpData,
    balance: nalgebra::Matrix3xX<f64>,
    last_dq: f64,
    /// Online grip stiffness per pad (N/m), learnt from ΔF_n against the commanded push.
    k_online: Vec<Option<f64>>,
    /// Last tick's commanded normal push per pad (m) and normal force (N).
    last_push: Vec<Option<(f64, f64)>>,
    /// Slip rows of pads that went inactive, kept for reuse.
    spare_rows: Vec<Option<(DVector<f64>, f64)>>,
    /// The balance rows while the band is off, kept for reuse.
    spare_balance: Option<(nalgebra::Matrix3xX<f64>, f64)>,
    /// Solves per status, indexed by `QpStatus as usize` (see [`QpController::statuses`]).
    status_counts: [u64; QpStatus::ALL.len()],
}

impl QpController {
    /// For `hand`, with the pads' taxel pitches.
    pub fn new(hand: &HandModel, pitches: &[f64], cfg: &ControllerConfig) -> Self {
        let robot = Robot::new(hand, pitches);
        let n = hand.num_joints();
        let m = robot.pad_bodies.len();
        let qp = LocalQp::new(n, robot.chains.clone());
        QpController {
            cfg: cfg.clone(),
            decision: Decision::default(),
            qp,
            data: QpData {
                h: DMatrix::zeros(n, n),
                g: DVector::zeros(n),
                lower: DVector::zeros(n),
                upper: DVector::zeros(n),
                slip_rows: vec![None; m],
                slack_quadratic: cfg.slack_weights.0,
                slack_linear: cfg.slack_weights.1,
                balance: None,
            },
            balance: nalgebra::Matrix3xX::zeros(n),
            robot,
            last_dq: 0.0,
            k_online: vec![None; m],
            last_push: vec![None; m],
            // Made here, so that the first solve (often long after warm-up) allocates
            // nothing of ours.
            spare_rows: vec![Some((DVector::zeros(n), 0.0)); m],
            status_counts: [0; QpStatus::ALL.len()],
            spare_balance: Some((nalgebra::Matrix3xX::zeros(n), 0.0)),
        }
    }

    /// The decision state.
    pub fn decision(&self) -> &Decision {
        &self.decision
    }

    /// Solves so far, by status (statuses never seen are left out).
    pub fn statuses(&self) -> std::collections::BTreeMap<QpStatus, u64> {
        QpStatus::ALL
            .iter()
            .filter(|s| self.status_counts[**s as usize] > 0)
            .map(|s| (*s, self.status_counts[*s as usize]))
            .collect()
    }

    /// The QP data of the last solve (for checks).
    pub fn last_data(&self) -> &QpData {
        &self.data
    }

    /// The QP (for checks).
    pub fn qp(&self) -> &LocalQp {
        &self.qp
    }
}

impl Controller for QpController {
    fn name(&self) -> &'static str {
        ControllerKind::QpLesson.name()
    }
    fn rate_divisor(&self) -> usize {
        self.cfg.rate_divisor
    }
    fn control(&mut self, input: &ControlInput, delta: &mut [f64]) -> ControlOutput {
        let cost = match self.robot.prepare(
            &mut self.decision,
            input,
            &self.cfg,
            &mut self.last_dq,
            delta,
        ) {
            Ok(c) => c,
            Err(out) => {
                if let ControlStatus::Fallback(s) = out.status {
                    self.status_counts[s as usize] += 1;
                }
                return out;
            }
        };
        if self.cfg.learn_stiffness {
            self.learn_stiffness(input);
        }
        let m = &self.robot.model;
        m.hessian_gradient(&self.cfg.cost, &mut self.data.h, &mut self.data.g);
        self.robot.bounds(input.targets, self.cfg.trust_region);
        self.data.lower.copy_from(&self.robot.lo);
        self.data.upper.copy_from(&self.robot.hi);
        let m = &self.robot.model;
        for p in 0..m.active.len() {
            // Ask for the margin, but for at most `max_dh` of it per tick: the linear force
            // model overestimates what a push does to a free object (series compliance).
            let rhs = (-self.cfg.slip_margin - m.h[p]).max(-self.cfg.max_dh);
            let slot = &mut self.data.slip_rows[p];
            if m.active[p] {
                // A row's vector is made the first time its pad is active, then reused.
                let mut row = slot
                    .take()
                    .or_else(|| self.spare_rows[p].take())
                    .unwrap_or_else(|| (m.grad_h[p].clone(), rhs));
                row.0.copy_from(&m.grad_h[p]);
                row.1 = rhs;
                *slot = Some(row);
            } else if let Some(row) = slot.take() {
                self.spare_rows[p] = Some(row);
            }
        }
        if self.cfg.balance {
            m.balance(input.contacts, &mut self.balance);
            let mut rows = self
                .data
                .balance
                .take()
                .or_else(|| self.spare_balance.take())
                .unwrap_or_else(|| (self.balance.clone(), 0.0));
            rows.0.copy_from(&self.balance);
            rows.1 = self.cfg.balance_tolerance;
            self.data.balance = Some(rows);
        } else if let Some(rows) = self.data.balance.take() {
            self.spare_balance = Some(rows);
        }
        let sol = self.qp.solve(&self.data);
        self.status_counts[sol.status as usize] += 1;
        let status = match sol.status {
            QpStatus::Solved => ControlStatus::Solved,
            QpStatus::AlmostSolved => ControlStatus::AlmostSolved,
            other => {
                self.last_dq = 0.0;
                return hold(delta, ControlStatus::Fallback(other), cost);
            }
        };
        self.last_dq = sol.dq.norm();
        let m = &self.robot.model;
        for p in 0..m.active.len() {
            self.last_push[p] = m.active[p].then(|| {
                let u = input.contacts[p].normal.dot(&(&m.jc[p] * &sol.dq));
                (u, input.contacts[p].f_n)
            });
        }
        emit(delta, &sol.dq, status, cost)
    }
    fn reset(&mut self) {
        self.decision = Decision::default();
        self.last_dq = 0.0;
        self.k_online.iter_mut().for_each(|k| *k = None);
        self.last_push.iter_mut().for_each(|k| *k = None);
    }
}

impl QpController {
    /// Updates each pad's grip stiffness from the force change that followed the last push
    /// (`k ← 0.8 k + 0.2 ΔF_n / u`, clamped to [0.1, 10] × the servo model), and rescales
    /// the model's ∇h and stiffness with it.
    fn learn_stiffness(&mut self, input: &ControlInput) {
        let m = &mut self.robot.model;
        for p in 0..m.active.len() {
            if !m.active[p] {
                self.last_push[p] = None;
                continue;
            }
            let servo = m.stiffness[p];
            if let Some((u, f_prev)) = self.last_push[p]
                && u.abs() > 2e-5
                && servo > 0.0
            {
                let sample =
                    ((input.contacts[p].f_n - f_prev) / u).clamp(0.1 * servo, 10.0 * servo);
                let k = self.k_online[p].map_or(sample, |k| 0.8 * k + 0.2 * sample);
                self.k_online[p] = Some(k);
            }
            if let Some(k) = self.k_online[p] {
                m.grad_h[p] *= k / servo;
                m.stiffness[p] = k;
            }
        }
    }
}
