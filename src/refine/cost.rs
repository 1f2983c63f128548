//! The lesson's cost (§3) linearised at the current contacts (§4).
//!
//! Per planned pad `j` in contact, with `c_j`, `n_j` the estimated centre of pressure and
//! pad normal (palm frame), `h_j` the slip indicator:
//!
//! ```text
//! J = Σ_j  w_slip max(0, h_j)² + w_pos |c_j − c_des,j|² / pitch² + w_align |n_j − n_des,j|²
//! ```
//!
//! The position weight is per pitch², so a one-taxel jump of the centre of pressure costs
//! `w_pos` whatever the taxel size. Slip changes through the normal force: pushing the pad
//! along `n_j` raises `F_n` with an effective grip stiffness `k`, `ΔF_n ≈ k n_jᵀ J_c Δq`,
//! so `∇h_j = −|f_t| / (μ F_n²) · k J_cᵀ n_j`. Gauss-Newton: `H = 2 Σ (w J_rᵀ J_r) + λ I`,
//! `g = 2 Σ w J_rᵀ r`.

use crate::estimate::ContactEstimate;
use crate::model::{Kinematics, LinkPoses};
use nalgebra::{DMatrix, DVector, Matrix3xX, Point3, Vector3};

/// The planned grasp the refinement holds on to (palm frame).
#[derive(Clone, Debug, PartialEq)]
pub struct GraspPlan {
    /// Planned centre of pressure per pad (`None`: the pad is not part of the grasp).
    pub c_des: Vec<Option<Point3<f64>>>,
    /// Planned pad normal per pad.
    pub n_des: Vec<Vector3<f64>>,
}

impl GraspPlan {
    /// The plan recorded from estimates once the planned grasp has settled: every pad in
    /// contact is part of it.
    pub fn from_estimates(est: &[ContactEstimate]) -> Self {
        GraspPlan {
            c_des: est.iter().map(|e| e.in_contact.then_some(e.cop)).collect(),
            n_des: est.iter().map(|e| e.normal).collect(),
        }
    }
}

/// Weights and models of the cost.
#[derive(Clone, Debug, PartialEq)]
pub struct CostConfig {
    /// Slip penalty weight (default 10).
    pub w_slip: f64,
    /// Position weight per taxel pitch² (default 0.002). Small on purpose: once a payload
    /// has moved the object, pulling the contacts back to the plan slides the fingertips
    /// over the object and loosens the grasp (measured: 0.05 turned a 2.7 mm hold of the
    /// payload-step trial into a 25 mm one).
    pub w_pos: f64,
    /// Normal alignment weight (default 0.02; small for the same reason).
    pub w_align: f64,
    /// Regularisation λ of the Hessian (default 200; the order of 1/α of the gradient step).
    pub lambda: f64,
    /// Effective grip stiffness k: normal force per metre of commanded push, N/m. `None`
    /// (default): from the servo gains, `k_j = 1 / (nᵀ J_c K⁻¹ J_cᵀ n)` with `K` the joint
    /// stiffnesses (the servo is far softer than the contact).
    pub grip_stiffness: Option<f64>,
}

impl Default for CostConfig {
    fn default() -> Self {
        CostConfig {
            w_slip: 10.0,
            w_pos: 0.002,
            w_align: 0.02,
            lambda: 200.0,
            grip_stiffness: None,
        }
    }
}

/// The cost linearised at one configuration.
#[derive(Clone, Debug)]
pub struct LocalModel {
    /// Per pad: whether it takes part (planned and in contact).
    pub active: Vec<bool>,
    /// Per pad: slip indicator h.
    pub h: Vec<f64>,
    /// Per pad: ∇h (n).
    pub grad_h: Vec<DVector<f64>>,
    /// Per pad: J_c at the centre of pressure (3 × n).
    pub jc: Vec<Matrix3xX<f64>>,
    /// Per pad: J_n of the normal.
    pub jn: Vec<Matrix3xX<f64>>,
    /// Per pad: c − c_des.
    pub r_pos: Vec<Vector3<f64>>,
    /// Per pad: n − n_des.
    pub r_align: Vec<Vector3<f64>>,
    /// Per pad: 1 / pitch².
    pub inv_pitch2: Vec<f64>,
    /// Per pad: grip stiffness along the normal, N/m.
    pub stiffness: Vec<f64>,
    /// Cost value.
    pub cost: f64,
}

impl LocalModel {
    /// Empty model for `pads` pads and `n` joints.
    pub fn new(pads: usize, n: usize) -> Self {
        LocalModel {
            active: vec![false; pads],
            h: vec![-1.0; pads],
            grad_h: vec![DVector::zeros(n); pads],
            jc: vec![Matrix3xX::zeros(n); pads],
            jn: vec![Matrix3xX::zeros(n); pads],
            r_pos: vec![Vector3::zeros(); pads],
            r_align: vec![Vector3::zeros(); pads],
            inv_pitch2: vec![1.0; pads],
            stiffness: vec![0.0; pads],
            cost: 0.0,
        }
    }

    /// Fills the model at the measured configuration (`poses` from FK of q).
    /// `joint_stiffness` are the servo gains (N·m/rad), for the grip stiffness.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        kin: &Kinematics,
        poses: &LinkPoses,
        pad_bodies: &[usize],
        pitches: &[f64],
        joint_stiffness: &[f64],
        est: &[ContactEstimate],
        plan: &GraspPlan,
        cfg: &CostConfig,
    ) {
        let mut cost = 0.0;
        for p in 0..est.len() {
            let e = &est[p];
            let planned = plan.c_des[p];
            self.active[p] = e.in_contact && planned.is_some() && e.f_n > 0.0;
            if !self.active[p] {
                self.h[p] = -1.0;
                self.grad_h[p].fill(0.0);
                continue;
            }
            kin.point_jacobian(poses, pad_bodies[p], &e.cop, &mut self.jc[p]);
            kin.direction_jacobian(poses, pad_bodies[p], &e.normal, &mut self.jn[p]);
            self.r_pos[p] = e.cop - planned.expect("active");
            self.r_align[p] = e.normal - plan.n_des[p];
            self.inv_pitch2[p] = 1.0 / pitches[p].max(1e-4).powi(2);
            self.h[p] = e.h;
            // J_cᵀ n, in place in ∇h (scaled below).
            let jtn = &mut self.grad_h[p];
            jtn.gemv_tr(1.0, &self.jc[p], &e.normal, 0.0);
            let k = cfg.grip_stiffness.unwrap_or_else(|| {
                let compliance: f64 = jtn
                    .iter()
                    .zip(joint_stiffness)
                    .map(|(a, k)| a * a / k.max(1e-9))
                    .sum();
                if compliance > 0.0 {
                    1.0 / compliance
                } else {
                    0.0
                }
            });
            self.stiffness[p] = k;
            // dh/dF_n · k · J_cᵀ n, with dh/dF_n = −|f_t| / (μ̂ F_n²) = −(h + 1) / F_n: the
            // estimator's h carries the friction belief μ̂, so the cost needs none of its own.
            let dh_dfn = -(e.h + 1.0) / e.f_n;
            *jtn *= dh_dfn * k;
            cost += cfg.w_slip * e.h.max(0.0).powi(2)
                + cfg.w_pos * self.r_pos[p].norm_squared() * self.inv_pitch2[p]
                + cfg.w_align * self.r_align[p].norm_squared();
        }
        self.cost = cost;
    }

    /// The predicted change of the net normal force on the object, `B Δq` with
    /// `B = Σ_j k_j n_j n_jᵀ J_c,j` over active pads (3 × n), into `b`.
    pub fn balance(&self, est: &[ContactEstimate], b: &mut Matrix3xX<f64>) {
        b.fill(0.0);
        for p in 0..self.active.len() {
            if self.active[p] {
                let n = est[p].normal;
                b.gemm(self.stiffness[p], &(n * n.transpose()), &self.jc[p], 1.0);
            }
        }
    }

    /// Gauss-Newton Hessian and gradient of J at Δq = 0 (into `h`, `g`).
    pub fn hessian_gradient(&self, cfg: &CostConfig, h: &mut DMatrix<f64>, g: &mut DVector<f64>) {
        h.fill(0.0);
        g.fill(0.0);
        for p in 0..self.active.len() {
            if !self.active[p] {
                continue;
            }
            let wp = cfg.w_pos * self.inv_pitch2[p];
            let jc = &self.jc[p];
            let jn = &self.jn[p];
            // In place (BLAS-style), so a tick allocates nothing.
            h.gemm_tr(2.0 * wp, jc, jc, 1.0);
            h.gemm_tr(2.0 * cfg.w_align, jn, jn, 1.0);
            g.gemv_tr(2.0 * wp, jc, &self.r_pos[p], 1.0);
            g.gemv_tr(2.0 * cfg.w_align, jn, &self.r_align[p], 1.0);
            if self.h[p] > 0.0 {
                let gh = &self.grad_h[p];
                h.ger(2.0 * cfg.w_slip, gh, gh, 1.0);
                g.axpy(2.0 * cfg.w_slip * self.h[p], gh, 1.0);
            }
        }
        for i in 0..h.nrows() {
            h[(i, i)] += cfg.lambda;
        }
    }
}
