//! What a trial's result means, defined once: when a grasp counts as held, when a pad
//! truly slides, and how far it slid. Ground truth only: for scoring, never for a
//! controller.
//!
//! - **Held**: at the end of the trial at least [`OutcomeConfig::min_pads`] pads are in
//!   true contact with the object (sensed contacts carrying force) and the object's
//!   displacement in the palm frame is within [`OutcomeConfig::held_within`]. Contacts on
//!   links without a pad, or off a pad's sensing surface, never make a grasp held.
//! - Otherwise **lost** (something of the hand still touches the object), **dropped**
//!   (nothing does) or **diverged** (the physics failed).
//! - **True slip** of a pad: the relative tangential velocity of object and pad at its
//!   contact points (from the bodies' velocities, force-weighted), low-passed with time
//!   constant [`OutcomeConfig::slip_filter`]; the pad *slides* once that speed has stayed
//!   above [`OutcomeConfig::slip_speed`] for [`OutcomeConfig::slip_min_time`] while its
//!   friction is saturated (`|f_t| ≥ (1 − cone_tolerance) μ F_n`: under Coulomb friction
//!   a contact slides only on its cone; relative motion well inside it is the solver's
//!   compliance, which grows with the speeds involved, not slip). Sliding
//!   distance integrates the filtered speed over sliding intervals only (their qualifying
//!   start included), so contact chatter and micro-motion below the threshold do not count.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// How outcomes are judged. Plain data; every default written once, here.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutcomeConfig {
    /// Pads in true contact needed at the end for the grasp to count as held (default 2).
    pub min_pads: usize,
    /// Largest final displacement of the object in the palm frame for a held grasp, m
    /// (default 0.01).
    pub held_within: f64,
    /// Relative tangential speed above which a pad contact is moving, m/s (default 1e-3).
    pub slip_speed: f64,
    /// How long the speed must stay above `slip_speed` before the pad counts as sliding, s
    /// (default 0.005).
    pub slip_min_time: f64,
    /// Time constant of the low-pass filter on the tangential velocity, s (default 0.002).
    pub slip_filter: f64,
    /// How far inside its friction cone a contact may be and still count as sliding, as a
    /// fraction of `μ F_n` (default 0.05).
    pub cone_tolerance: f64,
    /// The trial stops early once the object is this far from where the plan had it, m
    /// (default 0.05): it is gone.
    pub stop_distance: f64,
}

impl Default for OutcomeConfig {
    fn default() -> Self {
        OutcomeConfig {
            min_pads: 2,
            held_within: 0.01,
            slip_speed: crate::metrics::SLIP_SPEED,
            slip_min_time: 0.005,
            slip_filter: 0.002,
            cone_tolerance: 0.05,
            stop_distance: 0.05,
        }
    }
}

impl OutcomeConfig {
    /// Checks every field, naming the first bad one.
    pub fn validate(&self) -> Result<(), crate::sim::SimError> {
        let bad = |field: &'static str, v: f64| {
            crate::sim::SimError::Config(crate::validate::FieldError::new(
                field,
                format!("expected a finite value > 0, got {v}"),
            ))
        };
        for (field, v) in [
            ("held_within", self.held_within),
            ("slip_speed", self.slip_speed),
            ("slip_min_time", self.slip_min_time),
            ("slip_filter", self.slip_filter),
            ("cone_tolerance", self.cone_tolerance),
            ("stop_distance", self.stop_distance),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(field, v));
            }
        }
        if self.min_pads == 0 {
            return Err(crate::sim::SimError::Config(
                crate::validate::FieldError::new("min_pads", "expected at least 1"),
            ));
        }
        Ok(())
    }

    /// Whether a pad's contact is on its friction cone: tangential force `f_t` and normal
    /// force `f_n` (N) at friction `mu`.
    pub fn on_cone(&self, f_t: f64, f_n: f64, mu: f64) -> bool {
        f_n > 0.0 && f_t >= (1.0 - self.cone_tolerance) * mu * f_n
    }

    /// Classifies the end of a trial.
    pub fn classify(&self, end: &EndState) -> GraspOutcome {
        if end.diverged {
            GraspOutcome::Diverged
        } else if end.pads_in_contact >= self.min_pads && end.displacement <= self.held_within {
            GraspOutcome::Held
        } else if end.pads_in_contact > 0 || end.unsensed_contacts > 0 {
            GraspOutcome::Lost
        } else {
            GraspOutcome::Dropped
        }
    }
}

/// What a trial did with the object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspOutcome {
    /// Enough pads hold it, and it stayed where the plan had it.
    Held,
    /// The hand still touches it, but it moved beyond `held_within` or too few pads hold it.
    Lost,
    /// Nothing of the hand touches it.
    Dropped,
    /// The physics diverged.
    Diverged,
}

impl GraspOutcome {
    /// Short name for tables, CSV and JSON.
    pub fn name(&self) -> &'static str {
        match self {
            GraspOutcome::Held => "held",
            GraspOutcome::Lost => "lost",
            GraspOutcome::Dropped => "dropped",
            GraspOutcome::Diverged => "diverged",
        }
    }
}

/// The state a trial ended in, as [`OutcomeConfig::classify`] needs it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EndState {
    /// The physics diverged.
    pub diverged: bool,
    /// Pads in true contact with the object.
    pub pads_in_contact: usize,
    /// Hand contacts on the object that no pad senses.
    pub unsensed_contacts: usize,
    /// The object's displacement in the palm frame, m.
    pub displacement: f64,
}

/// True slip of one pad, tracked one physics step at a time (allocation-free).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SlipTracker {
    /// The low-passed relative tangential velocity, m/s.
    pub velocity: Vector3<f64>,
    /// Whether the pad is sliding now.
    pub sliding: bool,
    /// How long the filtered speed has been above the threshold, s.
    above_for: f64,
    /// Distance covered while above the threshold but not yet confirmed as sliding, m.
    pending: f64,
    /// Sliding distance accumulated over the trial, m.
    pub distance: f64,
    /// Time spent sliding, s.
    pub sliding_time: f64,
    /// Whether the pad slid at any step since [`SlipTracker::take_period`].
    period: bool,
}

impl SlipTracker {
    /// One step of `dt` s: `touching` with tangential relative velocity `v_t` (m/s).
    pub fn step(&mut self, cfg: &OutcomeConfig, touching: bool, v_t: &Vector3<f64>, dt: f64) {
        if !touching {
            let period = self.period;
            *self = SlipTracker {
                distance: self.distance,
                sliding_time: self.sliding_time,
                period,
                ..Default::default()
            };
            return;
        }
        let a = dt / (cfg.slip_filter + dt);
        self.velocity += (v_t - self.velocity) * a;
        let speed = self.velocity.norm();
        if speed > cfg.slip_speed {
            self.above_for += dt;
            if self.sliding {
                self.distance += speed * dt;
                self.sliding_time += dt;
            } else {
                self.pending += speed * dt;
                if self.above_for >= cfg.slip_min_time - 1e-12 {
                    self.sliding = true;
                    self.distance += self.pending;
                    self.sliding_time += self.above_for;
                    self.pending = 0.0;
                }
            }
        } else {
            self.sliding = false;
            self.above_for = 0.0;
            self.pending = 0.0;
        }
        self.period |= self.sliding;
    }

    /// Whether the pad slid during the period since the last call; starts a new period.
    pub fn take_period(&mut self) -> bool {
        std::mem::replace(&mut self.period, self.sliding)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_steady_sliding_speed_integrates_to_its_distance() {
        let cfg = OutcomeConfig::default();
        let mut s = SlipTracker::default();
        let v = Vector3::new(0.01, 0.0, 0.0); // 10 mm/s for 1 s
        for _ in 0..1000 {
            s.step(&cfg, true, &v, 1e-3);
        }
        // The filter's lag loses about v·τ = 0.02 mm of the 10 mm.
        assert!((s.distance - 0.01).abs() < 0.01 * 0.01, "{}", s.distance);
        assert!(s.sliding);
    }

    #[test]
    fn chatter_below_the_minimum_time_does_not_count() {
        let cfg = OutcomeConfig::default();
        let mut s = SlipTracker::default();
        // ±5 mm/s alternating every step: the filtered speed stays below 1 mm/s.
        for k in 0..1000 {
            let v = Vector3::new(if k % 2 == 0 { 0.005 } else { -0.005 }, 0.0, 0.0);
            s.step(&cfg, true, &v, 1e-3);
        }
        assert_eq!(s.distance, 0.0);
        // Creep below the threshold (0.5 mm/s) is not sliding either.
        let mut s = SlipTracker::default();
        for _ in 0..1000 {
            s.step(&cfg, true, &Vector3::new(0.0005, 0.0, 0.0), 1e-3);
        }
        assert_eq!(s.distance, 0.0, "{s:?}");
    }

    #[test]
    fn classification_follows_contacts_and_displacement() {
        let c = OutcomeConfig::default();
        let end = |pads, unsensed, d| EndState {
            diverged: false,
            pads_in_contact: pads,
            unsensed_contacts: unsensed,
            displacement: d,
        };
        assert_eq!(c.classify(&end(3, 0, 0.002)), GraspOutcome::Held);
        assert_eq!(c.classify(&end(2, 0, 0.0099)), GraspOutcome::Held);
        assert_eq!(c.classify(&end(3, 0, 0.011)), GraspOutcome::Lost);
        // Caged by the links with no pad touching: never held.
        assert_eq!(c.classify(&end(0, 5, 0.001)), GraspOutcome::Lost);
        assert_eq!(c.classify(&end(1, 0, 0.001)), GraspOutcome::Lost);
        assert_eq!(c.classify(&end(0, 0, 0.03)), GraspOutcome::Dropped);
        let mut e = end(3, 0, 0.0);
        e.diverged = true;
        assert_eq!(c.classify(&e), GraspOutcome::Diverged);
    }
}
