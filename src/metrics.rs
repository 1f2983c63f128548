//! Scoring estimates against ground truth (for reports only: controllers never see this).

use crate::estimate::ContactEstimate;
use crate::sim::PadContact;
use nalgebra::{Isometry3, Vector3};

/// Slip speed above which ground truth counts a contact as slipping, m/s (1 mm/s).
pub const SLIP_SPEED: f64 = 1e-3;

/// How far one pad's estimate is from the truth at one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EstimationError {
    /// True normal force on the pad, N.
    pub true_f_n: f64,
    /// `(F_n,est − F_n,true) / F_n,true` (0 when both are 0, 1 when only the estimate is).
    pub f_n_rel: f64,
    /// Distance between the estimated centre of pressure and the solver's force-weighted
    /// contact point, mm (0 without true contact).
    pub cop_mm: f64,
    /// `|f_t,est − f_t,true|`, N, with f_t the tangential force on the pad.
    pub shear_n: f64,
    /// `γ_est − γ_true`, N, with γ_true from the true friction coefficient.
    pub gamma_n: f64,
    /// True friction margin, N.
    pub true_gamma: f64,
    /// The estimate says slip is occurring or imminent (`h > 0`).
    pub est_slip: bool,
    /// Ground truth slips (tangential slip speed above [`SLIP_SPEED`]).
    pub true_slip: bool,
}

impl EstimationError {
    /// Compares `est` (in the palm frame) with `truth` (world frame), given the palm pose.
    pub fn of(est: &ContactEstimate, truth: &PadContact, palm: &Isometry3<f64>) -> Self {
        let c = &truth.contact;
        let touching = truth.in_contact && c.normal_force > 0.0;
        let true_f_n = if touching { c.normal_force } else { 0.0 };
        let f_n_rel = if true_f_n > 0.0 {
            (est.f_n - true_f_n) / true_f_n
        } else if est.f_n > 0.0 {
            1.0
        } else {
            0.0
        };
        let cop_mm = if touching {
            (palm * est.cop - c.point).norm() * 1e3
        } else {
            0.0
        };
        let ft_true: Vector3<f64> = if touching {
            -c.tangential_force
        } else {
            Vector3::zeros()
        };
        let shear_n = (palm * est.f_t - ft_true).norm();
        let true_gamma = if touching {
            c.friction * true_f_n - ft_true.norm()
        } else {
            0.0
        };
        EstimationError {
            true_f_n,
            f_n_rel,
            cop_mm,
            shear_n,
            gamma_n: est.gamma - true_gamma,
            true_gamma,
            est_slip: est.in_contact && est.h > 0.0,
            true_slip: touching && c.slip_velocity.norm() > SLIP_SPEED,
        }
    }
}

/// Counts of the slip flag against ground truth.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SlipConfusion {
    /// Flagged and slipping.
    pub true_positive: u64,
    /// Flagged, not slipping.
    pub false_positive: u64,
    /// Not flagged, not slipping.
    pub true_negative: u64,
    /// Not flagged, slipping.
    pub false_negative: u64,
}

impl SlipConfusion {
    /// Adds one tick's flags.
    pub fn add(&mut self, e: &EstimationError) {
        match (e.est_slip, e.true_slip) {
            (true, true) => self.true_positive += 1,
            (true, false) => self.false_positive += 1,
            (false, false) => self.true_negative += 1,
            (false, true) => self.false_negative += 1,
        }
    }
}
