//! `qp`: force-level refinement. The lesson's QP in Δq, with the lesson's complete model
//! (grasp map, balance, contact forces predicted through the fingers' compliance, both
//! channels of h), friction cones with a margin, a rate limit and a cap on the normal
//! forces, no commanded tangential sliding, anti-windup, and a decision flow with
//! hysteresis on every threshold.
//!
//! Per control tick:
//! 1. **Model**: FK, then the [`GraspModel`] of the planned pads in contact: `G`, the
//!    measured forces on the object `f̂`, and `M` (`Δf = M Δq`, internal forces only, so
//!    `G (f̂ + Δf) = −ŵ_o`).
//! 2. **Predict**: the forces already commanded but not yet delivered (the servo's lag,
//!    first order with `τ = d / k` of the pad's slowest joint) are added to the measured
//!    ones; each pad's learnt scale of `M` is updated from what the last commands did.
//! 3. **Decide**: arm on a detected slip, a friction use above `1 − arm_margin` (the
//!    period's upper-quantile ratio, not the ratio of mean vectors) or a planned pad lost
//!    (once); converge when the predicted forces meet the cone margin and nothing is in
//!    flight; stall when the cone slacks stop falling (limits or caps reached), and re-arm
//!    after a stall only on a new slip or a clearly worse margin.
//! 4. **Solve** ([`ForceQp`]) and command Δq; what it will do to the forces joins the
//!    in-flight prediction.

use super::controllers::{Robot, emit, hold};
use super::force_qp::{ForceQp, ForceQpData, PadRows};
use super::grasp_map::{GraspModel, GraspModelConfig};
use super::{ControlInput, ControlOutput, ControlStatus, Controller, ControllerConfig, QpStatus};
use crate::model::HandModel;
use nalgebra::{Matrix3xX, Vector3};

/// Length that turns the object's rotation into motion for the motion weight, m (3 cm).
const MOVE_LENGTH: f64 = 0.03;

/// Settings of the force-level `qp` controller.
#[derive(Clone, Debug, PartialEq)]
pub struct ForceConfig {
    /// The grasp model.
    pub model: GraspModelConfig,
    /// Friction margin the QP asks of the predicted forces: `|f_t| ≤ μ̂ (1 − margin) F_n`
    /// (default 0.3).
    pub cone_margin: f64,
    /// Friction use `|f_t| / (μ̂ F_n)` above which a pad's shear estimate is not believed
    /// (default 1.5: a Coulomb contact sits at most on its cone, and the friction belief
    /// would have to be 33% too high to read 1.5).
    pub plausible_use: f64,
    /// Friction margin asked of a pad that slides or sits on its cone (default 0.5).
    pub slip_cone_margin: f64,
    /// Refinement arms when a planned pad's friction use `|f_t| / (μ̂ F_n)` exceeds
    /// `1 − arm_margin` (default 0.2: below the cone margin, so a converged grasp is not
    /// re-armed by its own noise).
    pub arm_margin: f64,
    /// Normal-force rate limit, N/s per pad, both ways (default 100: 1 N per 10 ms tick;
    /// the four-finger servo's time constant d/k is 25 ms, so a command reaches 63% of its
    /// force in that time, and the in-flight prediction accounts for the rest).
    pub force_rate: f64,
    /// Normal-force cap per pad, N (default 10).
    pub force_cap: f64,
    /// Largest commanded tangential fingertip motion per tangent axis per tick, m
    /// (default 1e-3: a curved fingertip pushed along its normal needs some; 2e-4 starved
    /// the squeeze, 62 against 84 of 100 training trials of the payload study).
    pub slide: f64,
    /// Per-joint trust region per tick, rad (default 0.02).
    pub trust_region: f64,
    /// Weight of the normal-force changes, per N² (default 1: squeeze no more than the
    /// cones need).
    pub w_force: f64,
    /// Weight of the tangential-force changes (load moved between pads), per N² (default
    /// 1). Free (0), the QP met the cones by moving tangential load between pads, which the
    /// model predicts least surely: on `slip.toml` with the magnetic skin the middle and
    /// ring pads traded load at ~12 Hz for 0.5 s. Tuned on the training seeds (100 trials of
    /// payload, friction drop, push; successes / successful trials with the true margin up
    /// in ≥ 95% of the settled ticks): 0 → 262 / 160, 1 → 262 / 203, 3 → 258 / 218,
    /// 10 → 254 / 228.
    pub w_shift: f64,
    /// Weight of the commanded tangential fingertip motion, per m² (default 1e4).
    pub w_slide: f64,
    /// Meet a rising tangential load where it will be when the command arrives: `|f_t|`
    /// plus its rate of rise times (the servo's time constant + one period) (default
    /// false: off since the force-level tuning of the controller issue).
    pub anticipate: bool,
    /// Weight of the predicted object motion `X Δq` (translation, and rotation times
    /// 3 cm), per m² (default 1e7): a command whose common mode moves the object (and the
    /// fingers with it) squeezes nothing and walks the grasp away.
    pub w_move: f64,
    /// Regularisation of Δq, per rad² (default 1).
    pub lambda: f64,
    /// Penalties of the cone slacks: quadratic per N², linear per N (default 1e4, 1e3).
    pub slack_weights: (f64, f64),
    /// Learn a per-pad scale of the predicted force changes from the measured ones
    /// (default true): least squares over the recent commands (forgetting factor 0.9 per
    /// tick), within [0.5, 2], reset after `learn_stale` s without a command.
    pub learn: bool,
    /// See `learn`, s (default 1).
    pub learn_stale: f64,
    /// Converged when the cone slacks sum below this, N (default 0.005), and no contact
    /// force would change by more than `force_deadband`.
    pub converge_slack: f64,
    /// See `converge_slack`, N (default 0.03: about 3σ of a magnetic skin's force noise
    /// over a control period).
    pub force_deadband: f64,
    /// Converged only when the measured friction use is at most `1 − cone_margin` plus
    /// this (default 0.05: about 2σ of the magnetic skin's h noise).
    pub converge_band: f64,
}

impl Default for ForceConfig {
    fn default() -> Self {
        ForceConfig {
            model: GraspModelConfig::default(),
            cone_margin: 0.3,
            plausible_use: 1.5,
            slip_cone_margin: 0.5,
            arm_margin: 0.2,
            force_rate: 100.0,
            force_cap: 10.0,
            slide: 1e-3,
            trust_region: 0.02,
            w_force: 1.0,
            w_shift: 1.0,
            w_slide: 1e4,
            anticipate: false,
            w_move: 1e7,
            lambda: 1.0,
            slack_weights: (1e4, 1e3),
            learn: true,
            learn_stale: 1.0,
            converge_slack: 0.005,
            force_deadband: 0.03,
            converge_band: 0.05,
        }
    }
}

impl ForceConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), crate::validate::FieldError> {
        use crate::validate::{fraction, non_negative as nonneg, positive as pos};
        pos(self.model.contact_stiffness, "contact_stiffness")?;
        fraction(self.cone_margin, "cone_margin")?;
        fraction(self.slip_cone_margin, "slip_cone_margin")?;
        fraction(self.arm_margin, "arm_margin")?;
        pos(self.force_rate, "force_rate")?;
        pos(self.plausible_use, "plausible_use")?;
        pos(self.force_cap, "force_cap")?;
        nonneg(self.slide, "slide")?;
        pos(self.trust_region, "trust_region")?;
        nonneg(self.w_force, "w_force")?;
        nonneg(self.w_slide, "w_slide")?;
        nonneg(self.w_shift, "w_shift")?;
        nonneg(self.w_move, "w_move")?;
        pos(self.lambda, "force_lambda")?;
        pos(self.slack_weights.0, "slack_weights")?;
        nonneg(self.slack_weights.1, "slack_weights")?;
        pos(self.learn_stale, "learn_stale")?;
        nonneg(self.converge_slack, "converge_slack")?;
        nonneg(self.force_deadband, "force_deadband")?;
        nonneg(self.converge_band, "converge_band")?;
        Ok(())
    }
}

/// What the force controller's decision flow did, counted.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ForceDecision {
    /// Refining now.
    pub refining: bool,
    /// Times refinement was armed.
    pub armed: u64,
    /// Times it converged.
    pub converged: u64,
    /// Times it stalled.
    pub stalled: u64,
    /// Planned pads lost (each counted once per loss).
    pub lost: u64,
    /// Ticks spent refining.
    pub refine_ticks: u64,
    /// Pad-ticks whose shear estimate was implausible (friction use above
    /// [`ForceConfig::plausible_use`]): their cones were left out.
    pub implausible_ticks: u64,
}

/// Per-pad learning of the scale of `M` from measured force changes.
#[derive(Clone, Copy, Debug)]
struct Learner {
    s_pm: f64,
    s_pp: f64,
    scale: f64,
    idle: u32,
}

impl Default for Learner {
    fn default() -> Self {
        Learner {
            s_pm: 0.0,
            s_pp: 0.0,
            scale: 1.0,
            idle: 0,
        }
    }
}

/// The force-level `qp` controller (see the module docs).
#[derive(Debug)]
pub struct ForceQpController {
    cfg: ControllerConfig,
    robot: Robot,
    grasp: GraspModel,
    qp: ForceQp,
    data: ForceQpData,
    decision: ForceDecision,
    /// Per pad: normal force predicted in flight (unscaled model units), 3-vector on the
    /// object, N.
    pending: Vec<Vector3<f64>>,
    /// Per pad: its servo time constant, s.
    tau: Vec<f64>,
    learners: Vec<Learner>,
    /// Per pad: the last tick's measured normal force (None: not in contact).
    last_fn: Vec<Option<f64>>,
    /// Per pad: last tick's tangential load |f_t| (None: not in contact) and its smoothed
    /// rate of rise, N/s.
    last_ft: Vec<Option<f64>>,
    ft_rate: Vec<f64>,
    /// Per pad: planned and known lost.
    lost: Vec<bool>,
    include: Vec<bool>,
    /// Per pad: whether its shear estimate is plausible (see `plausible_use`).
    trusted: Vec<bool>,
    scale: Vec<f64>,
    jc: Matrix3xX<f64>,
    dq: nalgebra::DVector<f64>,
    /// Per pad: the force change of the tick's solution (scaled model), N.
    df: Vec<Vector3<f64>>,
    slip_before: bool,
    /// Ticks in a row whose solutions squeezed nothing (the stall count); the friction use
    /// at the last stall.
    quiet_ticks: u32,
    stall_use: Option<f64>,
    /// The worst friction use of the tick (conservative).
    worst_use: f64,
    /// Windup limit per joint, rad.
    windup: Vec<f64>,
    status_counts: [u64; QpStatus::ALL.len()],
}

impl ForceQpController {
    /// For `hand`, with the pads' taxel pitches.
    pub fn new(hand: &HandModel, pitches: &[f64], cfg: &ControllerConfig) -> Self {
        let robot = Robot::new(hand, pitches);
        let n = hand.num_joints();
        let pads = robot.pad_bodies.len();
        let tau = robot
            .chains
            .iter()
            .map(|c| {
                c.iter()
                    .map(|&j| robot.damping[j] / robot.stiffness[j].max(1e-9))
                    .fold(1e-3, f64::max)
            })
            .collect();
        let windup = (0..n)
            .map(|j| robot.max_torque[j] / robot.stiffness[j].max(1e-9))
            .collect();
        let qp = ForceQp::new(n, &robot.chains);
        let mut data = ForceQpData::new(n, pads);
        data.slack = cfg.force.slack_weights;
        ForceQpController {
            cfg: cfg.clone(),
            grasp: GraspModel::new(pads, n),
            qp,
            data,
            decision: ForceDecision::default(),
            pending: vec![Vector3::zeros(); pads],
            tau,
            learners: vec![Learner::default(); pads],
            last_fn: vec![None; pads],
            last_ft: vec![None; pads],
            ft_rate: vec![0.0; pads],
            lost: vec![false; pads],
            include: vec![false; pads],
            trusted: vec![true; pads],
            scale: vec![1.0; pads],
            jc: Matrix3xX::zeros(n),
            dq: nalgebra::DVector::zeros(n),
            df: vec![Vector3::zeros(); pads],
            slip_before: false,
            quiet_ticks: 0,
            stall_use: None,
            worst_use: 0.0,
            windup,
            status_counts: [0; QpStatus::ALL.len()],
            robot,
        }
    }

    /// The decision state.
    pub fn decision(&self) -> &ForceDecision {
        &self.decision
    }

    /// The QP data of the last solve.
    pub fn last_data(&self) -> &ForceQpData {
        &self.data
    }

    /// The QP (for checks).
    pub fn qp(&self) -> &ForceQp {
        &self.qp
    }

    /// The joints that move each pad (the QP's pattern).
    pub fn chains(&self) -> &[Vec<usize>] {
        &self.robot.chains
    }

    /// Solves so far, by status.
    pub fn statuses(&self) -> std::collections::BTreeMap<QpStatus, u64> {
        QpStatus::ALL
            .iter()
            .filter(|s| self.status_counts[**s as usize] > 0)
            .map(|s| (*s, self.status_counts[*s as usize]))
            .collect()
    }

    /// The friction belief μ̂ behind an estimate (its h and γ carry it).
    fn mu_of(e: &crate::estimate::ContactEstimate) -> f64 {
        if e.f_n > 0.0 {
            ((e.gamma + e.f_t.norm()) / e.f_n).max(1e-3)
        } else {
            1.0
        }
    }

    /// Decays the in-flight forces by one control period and learns from what arrived.
    fn predict(&mut self, input: &ControlInput, period: f64) {
        let fc = &self.cfg.force;
        for p in 0..self.pending.len() {
            let e = &input.contacts[p];
            let decay = (-period / self.tau[p]).exp();
            let before = self.pending[p];
            self.pending[p] *= decay;
            if !e.in_contact {
                self.pending[p] = Vector3::zeros();
                self.last_fn[p] = None;
                self.last_ft[p] = None;
                self.ft_rate[p] = 0.0;
                continue;
            }
            let l = &mut self.learners[p];
            if let Some(prev) = self.last_fn[p]
                && fc.learn
            {
                let arrived = e.normal.dot(&(before - self.pending[p]));
                if arrived.abs() > 2e-3 {
                    l.s_pm = 0.9 * l.s_pm + arrived * (e.f_n - prev);
                    l.s_pp = 0.9 * l.s_pp + arrived * arrived;
                    l.idle = 0;
                    if l.s_pp > 1e-4 {
                        l.scale = (l.s_pm / l.s_pp).clamp(0.5, 2.0);
                    }
                } else {
                    l.idle += 1;
                    if l.idle as f64 * period > fc.learn_stale {
                        *l = Learner::default();
                    }
                }
            }
            self.last_fn[p] = Some(e.f_n);
            let ft = e.f_t.norm();
            if let Some(prev) = self.last_ft[p] {
                self.ft_rate[p] = 0.5 * self.ft_rate[p] + 0.5 * (ft - prev) / period.max(1e-6);
            }
            self.last_ft[p] = Some(ft);
        }
    }

    /// The decision flow; returns whether to refine.
    fn decide(&mut self, input: &ControlInput) -> bool {
        let fc = &self.cfg.force;
        let mut worst_use = 0.0_f64;
        let mut newly_lost = false;
        let mut slip = false;
        for p in 0..input.contacts.len() {
            if input.plan.c_des[p].is_none() {
                self.include[p] = false;
                continue;
            }
            let e = &input.contacts[p];
            if !e.in_contact {
                if !self.lost[p] {
                    self.lost[p] = true;
                    newly_lost = true;
                    self.decision.lost += 1;
                }
                self.include[p] = false;
                continue;
            }
            self.lost[p] = false;
            self.include[p] = true;
            let mu = Self::mu_of(e);
            let ratio = (e.f_t.norm() / e.f_n.max(1e-9)).max(e.ratio_upper);
            // A Coulomb contact cannot carry much more than its cone: a pad that says so
            // reads something else (a pressure-only pad's centre-of-pressure shift reads the
            // contact rolling over the fingertip as shear). Its cone is left out.
            self.trusted[p] = ratio / mu <= fc.plausible_use;
            if !self.trusted[p] {
                self.decision.implausible_ticks += 1;
                continue;
            }
            slip |= e.slip;
            worst_use = worst_use.max(ratio / mu);
        }
        let slip_edge = slip && !self.slip_before;
        self.slip_before = slip;
        let low_margin = worst_use > 1.0 - fc.arm_margin;
        let d = &mut self.decision;
        if !d.refining {
            let arm = match self.stall_use {
                // After a stall: only news re-arms (a new slip, a pad lost, or a friction use
                // clearly above the one that stalled).
                Some(level) => slip_edge || newly_lost || worst_use > level + fc.arm_margin / 2.0,
                None => low_margin || slip || newly_lost,
            };
            if arm {
                d.refining = true;
                d.armed += 1;
                self.stall_use = None;
                self.quiet_ticks = 0;
            }
        }
        if d.refining {
            d.refine_ticks += 1;
        }
        self.worst_use = worst_use;
        d.refining
    }
}

impl Controller for ForceQpController {
    fn name(&self) -> &'static str {
        super::ControllerKind::Qp.name()
    }
    fn rate_divisor(&self) -> usize {
        self.cfg.rate_divisor
    }
    fn control(&mut self, input: &ControlInput, delta: &mut [f64]) -> ControlOutput {
        let nonfinite = |me: &mut Self, delta: &mut [f64]| {
            me.status_counts[QpStatus::NonFiniteInput as usize] += 1;
            hold(
                delta,
                ControlStatus::Fallback(QpStatus::NonFiniteInput),
                0.0,
            )
        };
        if !self.robot.linearise(input, &self.cfg) {
            return nonfinite(self, delta);
        }
        let cost = self.robot.model.cost;
        self.predict(input, input.period);
        if !self.decide(input) {
            return hold(delta, ControlStatus::Hold, cost);
        }
        for (s, l) in self.scale.iter_mut().zip(&self.learners) {
            *s = l.scale;
        }
        let r = &self.robot;
        if !self.grasp.build(
            &r.kin,
            &r.poses,
            &r.pad_bodies,
            &r.stiffness,
            input.contacts,
            &self.include,
            &self.scale,
            &self.cfg.force.model,
            &mut self.jc,
        ) {
            return nonfinite(self, delta);
        }
        self.assemble(input);
        let sol = self.qp.solve(&self.data);
        self.status_counts[sol.status as usize] += 1;
        let status = match sol.status {
            QpStatus::Solved => ControlStatus::Solved,
            QpStatus::AlmostSolved => ControlStatus::AlmostSolved,
            other => return hold(delta, ControlStatus::Fallback(other), cost),
        };
        let slack: f64 = sol.slack.iter().sum();
        self.dq.copy_from(&sol.dq);
        // The largest commanded normal-force change (scaled model), N.
        let mut cmd = 0.0_f64;
        for p in 0..self.pending.len() {
            if self.grasp.active[p] {
                let mp = self.grasp.m_rows(p);
                let mut df = Vector3::zeros();
                for j in 0..self.dq.len() {
                    df += Vector3::new(mp[(0, j)], mp[(1, j)], mp[(2, j)]) * self.dq[j];
                }
                self.df[p] = df;
                cmd = cmd.max(self.df[p].dot(&self.grasp.normals[p]).abs());
            }
        }
        if !self.progress(slack, cmd) {
            return hold(delta, ControlStatus::Hold, cost);
        }
        // What the command will do to the forces joins the in-flight prediction (unscaled).
        for p in 0..self.pending.len() {
            if self.grasp.active[p] {
                self.pending[p] += self.df[p] / self.scale[p];
            }
        }
        emit(delta, &self.dq, status, cost)
    }
    fn reset(&mut self) {
        self.decision = ForceDecision::default();
        self.pending.iter_mut().for_each(|p| *p = Vector3::zeros());
        self.learners
            .iter_mut()
            .for_each(|l| *l = Learner::default());
        self.last_fn.iter_mut().for_each(|f| *f = None);
        self.last_ft.iter_mut().for_each(|f| *f = None);
        self.ft_rate.iter_mut().for_each(|r| *r = 0.0);
        self.lost.iter_mut().for_each(|l| *l = false);
        self.slip_before = false;
        self.quiet_ticks = 0;
        self.stall_use = None;
    }
}

impl ForceQpController {
    /// Fills the QP data from the grasp model and the estimates.
    fn assemble(&mut self, input: &ControlInput) {
        let fc = &self.cfg.force;
        let n = self.data.g.len();
        let period = input.period;
        // Objective: the lesson's position and alignment terms (no slip term: the cones
        // carry it), then the force, slide and regularisation terms.
        let mut cost = self.cfg.cost.clone();
        cost.w_slip = 0.0;
        cost.lambda = fc.lambda;
        self.robot
            .model
            .hessian_gradient(&cost, &mut self.data.h, &mut self.data.g);
        self.data.m.copy_from(&self.grasp.m);
        self.data.j.copy_from(&self.grasp.j);
        self.robot.bounds(input.targets, fc.trust_region);
        for j in 0..n {
            // Anti-windup: the servo torque saturates at |target − q| = τ_max / k, so the
            // target may not run further from q than that (moving back is always allowed).
            let off = input.targets[j] - input.q[j];
            let w = self.windup[j];
            let hi = self.robot.hi[j].min((w - off).max(0.0));
            let lo = self.robot.lo[j].max((-w - off).min(0.0));
            self.data.lower[j] = lo.min(0.0);
            self.data.upper[j] = hi.max(0.0);
        }
        // Object motion and normal-force changes are weighted inside the QP (lifted
        // variables), so H keeps the chains' block pattern.
        self.data.x.copy_from(&self.grasp.x);
        self.data.w_force = fc.w_force;
        self.data.w_shift = fc.w_shift;
        self.data.w_move = (fc.w_move, MOVE_LENGTH);
        for p in 0..self.data.pads.len() {
            let e = &input.contacts[p];
            let rows = &mut self.data.pads[p];
            if !self.grasp.active[p] {
                *rows = PadRows::default();
                continue;
            }
            let nrm = self.grasp.normals[p];
            // Conservative tangential force: the period's upper-quantile friction use.
            let ft = e.f_t.norm();
            // and the load's rise over the horizon the command needs to arrive (the servo's
            // time constant and one period): a growing load is met where it will be.
            let horizon = if fc.anticipate {
                self.tau[p] + period
            } else {
                0.0
            };
            let ft_cons = ft.max(e.ratio_upper * e.f_n) + self.ft_rate[p].max(0.0) * horizon;
            let ft_vec = if ft > 1e-12 {
                e.f_t * (ft_cons / ft)
            } else {
                e.f_t
            };
            let predicted = nrm * e.f_n - ft_vec + self.pending[p] * self.scale[p];
            let f_n = nrm.dot(&predicted);
            // A sliding pad shows its friction: μ is at most what it carries now.
            let mut mu = Self::mu_of(e);
            let mut margin = fc.cone_margin;
            // A pad sliding, or on its cone, carries less than its load: the reflex of a
            // human grip (a fixed extra share of grip force on slip) instead of chasing a
            // measured load that lags the real one.
            if e.slip || ft_cons >= mu * e.f_n * 0.97 {
                margin = margin.max(fc.slip_cone_margin);
            }
            if e.slip {
                mu = mu.min((ft / e.f_n.max(1e-9)).max(0.05));
            }
            *rows = PadRows {
                active: true,
                cone: self.trusted[p],
                force: predicted,
                normal: nrm,
                mu: mu * (1.0 - margin),
                cap: (fc.force_cap - f_n).max(0.0),
                rate_up: fc.force_rate * period,
                rate_down: fc.force_rate * period,
                slide: fc.slide,
            };
            // The slide term 2 w_s Σ_i (t_iᵀ J_c)ᵀ (t_iᵀ J_c), on the pad's chain only.
            let (t1, t2) = super::force_qp::tangent_basis(&nrm);
            let jp = self.grasp.j.rows(3 * p, 3);
            for &a in &self.robot.chains[p] {
                let ja = Vector3::new(jp[(0, a)], jp[(1, a)], jp[(2, a)]);
                let (t1a, t2a) = (t1.dot(&ja), t2.dot(&ja));
                for &b in &self.robot.chains[p] {
                    let jb = Vector3::new(jp[(0, b)], jp[(1, b)], jp[(2, b)]);
                    self.data.h[(a, b)] +=
                        2.0 * fc.w_slide * (t1a * t1.dot(&jb) + t2a * t2.dot(&jb));
                }
            }
        }
    }

    /// Convergence and stall, measured on the force targets; returns whether to apply the
    /// solution (`cmd`: its largest normal-force change, N).
    ///
    /// Converged when the solution meets every cone (slacks below `converge_slack`), moves
    /// no normal force by more than `force_deadband` (what is left is noise) and the
    /// measured friction use is within `converge_band` of the cone margin: a solution that
    /// meets the cones only by moving tangential load between pads is not convergence (the
    /// grasp model's tangential predictions are the least sure), it is applied. Stalled
    /// when for `stall_ticks` ticks in a row the solutions squeeze nothing (caps, limits,
    /// windup reached, or only tangential shifting, which has not brought the measured
    /// use down): refinement stops until there is news.
    fn progress(&mut self, slack: f64, cmd: f64) -> bool {
        let fc = &self.cfg.force;
        let d = &mut self.decision;
        let quiet = cmd < fc.force_deadband;
        if quiet
            && slack <= fc.converge_slack
            && self.worst_use <= 1.0 - fc.cone_margin + fc.converge_band
        {
            d.refining = false;
            d.converged += 1;
            self.quiet_ticks = 0;
            return false;
        }
        if self.cfg.stall_ticks == 0 || !quiet {
            self.quiet_ticks = 0;
            return true;
        }
        self.quiet_ticks += 1;
        if self.quiet_ticks >= self.cfg.stall_ticks {
            d.refining = false;
            d.stalled += 1;
            self.stall_use = Some(self.worst_use);
            self.quiet_ticks = 0;
            return false;
        }
        true
    }
}
