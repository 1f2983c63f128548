//! Slip detection and the friction belief, from tactile estimates only.
//!
//! **The friction belief μ̂.** The estimator starts from a prior (`[controller] mu`, 0.8 by
//! default: a belief, not the truth) and learns from what the 3-axis pads report. A pad
//! that sees the slipping annulus at the edge of its contact measures μ itself
//! ([`super::edge_friction`]): when one does for [`FrictionBelief::confirm_ticks`] ticks in
//! a row, μ̂ becomes the median of the pads' sightings, up or down. Otherwise Coulomb's
//! bound `|f_t| / F_n ≤ μ` only raises it: a ratio above μ̂ (a loaded pad, period means,
//! `confirm_ticks` in a row) proves it low. Pressure-only pads give no evidence: their shear
//! is inferred from the centre of pressure, which also moves when the contact rolls.
//!
//! **The slip flag.** A sliding Coulomb contact sits on its cone, `h = 0`, never above.
//! A pad is *on its cone* when `h > −θ`, with `θ = max(cone_margin, noise_factor · σ_h)`:
//! σ_h is the pad's own noise level of `h`, estimated online from tick-to-tick differences
//! (`Var(h_k − h_{k−1}) = 2 σ²` for white noise; each difference clipped at twice the
//! current estimate plus a quarter of the margin, so that a step of load is not read as
//! noise; on white noise the clipped estimate is about 0.9 σ).
//! One pad on its cone does not move the
//! object: it sheds load to the others and creeps. The object slides when the grasp's
//! friction is exhausted, so a pad is flagged as slipping when it is on its cone and at
//! least `min_pads` pads in contact are on theirs. The flag is released when `h` falls
//! `release` below the threshold (hysteresis).

use super::{ContactEstimate, friction_margin, slip_indicator};

/// Settings of the slip flag.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlipDetectorConfig {
    /// Least distance of `h` from the cone that counts as on it (default 0.01).
    pub cone_margin: f64,
    /// The threshold in noise standard deviations of `h` (default 3).
    pub noise_factor: f64,
    /// Pads in contact that must be on their cones for any to be flagged (default 2).
    pub min_pads: usize,
    /// Hysteresis: a flag is released when `h < −θ − release` (default 0.005).
    pub release: f64,
    /// Weight of a new tick in the running noise estimate (default 0.05: about 20 ticks).
    pub noise_weight: f64,
}

impl Default for SlipDetectorConfig {
    fn default() -> Self {
        SlipDetectorConfig {
            cone_margin: 0.01,
            noise_factor: 3.0,
            min_pads: 2,
            release: 0.005,
            noise_weight: 0.05,
        }
    }
}

impl SlipDetectorConfig {
    /// Checks every value, naming the first bad one.
    pub fn validate(&self) -> Result<(), crate::validate::FieldError> {
        use crate::validate::{FieldError, non_negative};
        non_negative(self.cone_margin, "cone_margin")?;
        non_negative(self.noise_factor, "noise_factor")?;
        non_negative(self.release, "release")?;
        if !(self.noise_weight > 0.0 && self.noise_weight <= 1.0) {
            return Err(FieldError::new(
                "noise_weight",
                format!("expected a value in (0, 1], got {}", self.noise_weight),
            ));
        }
        crate::validate::count_within(self.min_pads, 1, usize::MAX, "min_pads")?;
        Ok(())
    }
}

/// Per-pad state of the slip flag (allocation-free after construction).
#[derive(Clone, Debug)]
pub struct SlipDetector {
    cfg: SlipDetectorConfig,
    last_h: Vec<Option<f64>>,
    var: Vec<f64>,
    flagged: Vec<bool>,
    on_cone: Vec<bool>,
}

impl SlipDetector {
    /// A detector for `pads` pads.
    pub fn new(cfg: SlipDetectorConfig, pads: usize) -> Self {
        SlipDetector {
            cfg,
            last_h: vec![None; pads],
            var: vec![0.0; pads],
            flagged: vec![false; pads],
            on_cone: vec![false; pads],
        }
    }

    /// The threshold θ of pad `p` now.
    pub fn threshold(&self, p: usize) -> f64 {
        self.cfg
            .cone_margin
            .max(self.cfg.noise_factor * (0.5 * self.var[p]).sqrt())
    }

    /// One control tick: reads each pad's `h` and writes its `slip` flag.
    pub fn update(&mut self, est: &mut [ContactEstimate]) {
        let w = self.cfg.noise_weight;
        for (p, e) in est.iter().enumerate() {
            if !e.in_contact {
                self.last_h[p] = None;
                self.on_cone[p] = false;
                continue;
            }
            if let Some(prev) = self.last_h[p] {
                // Huber-like: a change far beyond the current noise level is a change of
                // load, not noise; it may raise the estimate only by a bounded amount.
                let cap = 2.0 * self.var[p].sqrt() + 0.25 * self.cfg.cone_margin;
                let d = (e.h - prev).clamp(-cap, cap);
                self.var[p] += w * (d * d - self.var[p]);
            }
            self.last_h[p] = Some(e.h);
            let theta = self.threshold(p);
            self.on_cone[p] = if self.flagged[p] {
                e.h >= -theta - self.cfg.release
            } else {
                e.h > -theta
            };
        }
        let n_on = self.on_cone.iter().filter(|c| **c).count();
        for (p, e) in est.iter_mut().enumerate() {
            self.flagged[p] = e.in_contact && self.on_cone[p] && n_on >= self.cfg.min_pads;
            e.slip = self.flagged[p];
        }
    }

    /// Forgets all state.
    pub fn reset(&mut self) {
        self.last_h.fill(None);
        self.var.fill(0.0);
        self.flagged.fill(false);
        self.on_cone.fill(false);
    }
}

/// The friction belief μ̂: a prior, raised online when a contact's force ratio proves it
/// too low (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct FrictionBelief {
    /// The current belief.
    pub mu: f64,
    /// Least normal force for a pad's ratio to count, N (default 0.2).
    pub min_force: f64,
    /// Ticks in a row a ratio must exceed μ̂ before it raises it (default 3).
    pub confirm_ticks: u32,
    /// Largest belief, a physical bound (default 2).
    pub max_mu: f64,
    /// Which pads measure shear directly (only they give evidence).
    pub shear_pads: Vec<bool>,
    seen_ticks: u32,
    above: u32,
    evidence: f64,
}

impl FrictionBelief {
    /// A belief starting at `prior`, with evidence from the pads flagged in `shear_pads`.
    pub fn new(prior: f64, shear_pads: Vec<bool>) -> Self {
        FrictionBelief {
            mu: prior,
            min_force: 0.2,
            confirm_ticks: 3,
            max_mu: 2.0,
            shear_pads,
            seen_ticks: 0,
            above: 0,
            evidence: f64::INFINITY,
        }
    }

    /// One control tick's estimates (averaged over the period): moves μ̂ when the
    /// evidence says so, and rewrites every estimate's γ and h at the current μ̂. Returns
    /// whether μ̂ changed.
    ///
    /// Two kinds of evidence. A pad that sees the friction at the edge of its contact
    /// (`mu_seen`, a slipping annulus: see [`super::edge_friction`]) measures μ itself:
    /// when one does for `confirm_ticks` ticks in a row, μ̂ becomes the median of the pads'
    /// sightings, up or down. Otherwise the force ratios bound it from below.
    pub fn observe(&mut self, est: &mut [ContactEstimate]) -> bool {
        let mut seen = [0.0_f64; crate::model::MAX_PADS];
        let mut n_seen = 0;
        for (e, s) in est.iter().zip(&self.shear_pads) {
            if let (true, true, Some(m)) = (*s, e.in_contact && e.f_n >= self.min_force, e.mu_seen)
                && n_seen < seen.len()
            {
                seen[n_seen] = m;
                n_seen += 1;
            }
        }
        if n_seen > 0 {
            self.seen_ticks += 1;
            if self.seen_ticks >= self.confirm_ticks {
                let s = &mut seen[..n_seen];
                s.sort_by(f64::total_cmp);
                let median = s[n_seen / 2];
                let mu = median.clamp(1e-3, self.max_mu);
                self.above = 0;
                self.evidence = f64::INFINITY;
                if (mu - self.mu).abs() > 1e-12 {
                    self.mu = mu;
                    self.rewrite(est);
                    return true;
                }
                return false;
            }
        } else {
            self.seen_ticks = 0;
        }
        let ratio = est
            .iter()
            .zip(&self.shear_pads)
            .filter(|(e, s)| **s && e.in_contact && e.f_n >= self.min_force)
            .map(|(e, _)| e.f_t.norm() / e.f_n)
            .fold(0.0, f64::max);
        let mut changed = false;
        if ratio > self.mu {
            self.above += 1;
            // The least of the confirming ticks' ratios: each of them is a lower bound.
            self.evidence = self.evidence.min(ratio);
            if self.above >= self.confirm_ticks {
                self.mu = self.evidence.min(self.max_mu).max(self.mu);
                changed = true;
                self.above = 0;
                self.evidence = f64::INFINITY;
            }
        } else {
            self.above = 0;
            self.evidence = f64::INFINITY;
        }
        if changed {
            self.rewrite(est);
        }
        changed
    }

    /// Every estimate's γ and h at the current μ̂.
    fn rewrite(&self, est: &mut [ContactEstimate]) {
        for e in est.iter_mut().filter(|e| e.in_contact) {
            let ft = e.f_t.norm();
            e.gamma = friction_margin(self.mu, e.f_n, ft);
            e.h = slip_indicator(self.mu, e.f_n, ft);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn pad(f_n: f64, f_t: f64, mu: f64) -> ContactEstimate {
        ContactEstimate {
            in_contact: true,
            f_n,
            f_t: Vector3::new(f_t, 0.0, 0.0),
            gamma: friction_margin(mu, f_n, f_t),
            h: slip_indicator(mu, f_n, f_t),
            ..Default::default()
        }
    }

    #[test]
    fn one_pad_on_its_cone_is_not_slip_two_are() {
        let mut d = SlipDetector::new(SlipDetectorConfig::default(), 3);
        let mut est = [pad(1.0, 0.8, 0.8), pad(1.0, 0.5, 0.8), pad(2.0, 0.4, 0.8)];
        d.update(&mut est);
        assert!(est.iter().all(|e| !e.slip));
        let mut est = [pad(1.0, 0.8, 0.8), pad(1.0, 0.795, 0.8), pad(2.0, 0.4, 0.8)];
        d.update(&mut est);
        assert_eq!(est.map(|e| e.slip), [true, true, false]);
        // Hysteresis: h = −0.012 keeps the flag (θ + release = 0.015), −0.02 releases it.
        let mut est = [
            pad(1.0, 0.7904, 0.8),
            pad(1.0, 0.7904, 0.8),
            pad(2.0, 0.4, 0.8),
        ];
        d.update(&mut est);
        assert_eq!(est.map(|e| e.slip), [true, true, false]);
        let mut est = [
            pad(1.0, 0.784, 0.8),
            pad(1.0, 0.784, 0.8),
            pad(2.0, 0.4, 0.8),
        ];
        d.update(&mut est);
        assert!(est.iter().all(|e| !e.slip));
    }

    #[test]
    fn the_threshold_follows_the_noise_of_h() {
        let mut d = SlipDetector::new(SlipDetectorConfig::default(), 1);
        // Alternating ±0.05 around −0.2: the estimate grows past the clip to the true level.
        for k in 0..400 {
            let h = -0.2 + if k % 2 == 0 { 0.05 } else { -0.05 };
            let mut est = [ContactEstimate {
                in_contact: true,
                f_n: 1.0,
                h,
                ..Default::default()
            }];
            d.update(&mut est);
        }
        // Differences are ±0.1: Var(d) = 0.01, σ = √(0.01 / 2) = 0.0707, θ = 0.212.
        assert!((d.threshold(0) - 0.212).abs() < 0.005, "{}", d.threshold(0));
    }

    #[test]
    fn a_ratio_above_the_belief_raises_it_only_when_confirmed() {
        let mut b = FrictionBelief::new(0.8, vec![true]);
        let mut est = [pad(1.0, 0.9, 0.8)];
        assert!(!b.observe(&mut est));
        let mut est = [pad(1.0, 0.7, 0.8)];
        assert!(!b.observe(&mut est));
        for (k, r) in [0.92, 0.95, 0.93].iter().enumerate() {
            let mut est = [pad(1.0, *r, 0.8)];
            let changed = b.observe(&mut est);
            assert_eq!(changed, k == 2);
            if changed {
                assert!((est[0].h - (0.93 / 0.92 - 1.0)).abs() < 1e-12);
            }
        }
        assert!((b.mu - 0.92).abs() < 1e-12, "{}", b.mu);
        // Light contacts and pressure-only pads do not count.
        let mut b = FrictionBelief::new(0.8, vec![true, false]);
        for _ in 0..10 {
            b.observe(&mut [pad(0.1, 0.2, 0.8), pad(1.0, 1.5, 0.8)]);
        }
        assert_eq!(b.mu, 0.8);
    }
}
