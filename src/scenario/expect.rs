//! `[expect]`: what must hold for a scenario to pass, checked against an outcome.

use crate::runner::TrialOutcome;
use serde::{Deserialize, Serialize};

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
