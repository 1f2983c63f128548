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
    /// The slip flag of the estimate ([`crate::estimate::SlipDetector`]).
    pub est_slip: bool,
    /// Ground truth slips: here the instantaneous tangential slip speed above
    /// [`SLIP_SPEED`]; the runner replaces it with the pad's sliding state over the control
    /// period ([`crate::outcome::SlipTracker`]).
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
            est_slip: est.in_contact && est.slip,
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

/// The slip flag scored against true slip, per pad per tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SlipScore {
    /// The counts.
    pub confusion: SlipConfusion,
    /// `TP / (TP + FP)` (`None` when nothing was flagged).
    pub precision: Option<f64>,
    /// `TP / (TP + FN)` (`None` when nothing slid).
    pub recall: Option<f64>,
    /// Episodes of true slip (a pad's run of sliding ticks).
    pub episodes: u64,
    /// Episodes flagged at some tick from their start to their end.
    pub detected: u64,
    /// Median delay from an episode's first sliding tick to its first flagged tick, over
    /// the detected episodes, s (negative: the flag came first; `None`: none detected).
    pub median_delay: Option<f64>,
    /// Largest such delay, s.
    pub max_delay: Option<f64>,
}

impl SlipScore {
    /// Scores `errors` (ticks × `pads`, row-major) with control period `period` s. A flag
    /// raised up to 3 ticks before an episode, and still up when it starts, counts as an
    /// early detection (negative delay).
    pub fn of(errors: &[EstimationError], pads: usize, period: f64) -> Self {
        let mut s = SlipScore::default();
        if pads == 0 {
            return s;
        }
        let ticks = errors.len() / pads;
        let mut delays = Vec::new();
        for p in 0..pads {
            let at = |k: usize| &errors[k * pads + p];
            let mut k = 0;
            while k < ticks {
                s.confusion.add(at(k));
                if at(k).true_slip && (k == 0 || !at(k - 1).true_slip) {
                    s.episodes += 1;
                    let start = k;
                    let mut end = k;
                    while end + 1 < ticks && at(end + 1).true_slip {
                        end += 1;
                    }
                    // An early flag: up before the start and still up at it.
                    let mut first = (start..=end).find(|&j| at(j).est_slip);
                    if first == Some(start) {
                        let mut j = start;
                        while j > 0 && start - j < 3 && at(j - 1).est_slip {
                            j -= 1;
                        }
                        first = Some(j);
                    }
                    if let Some(f) = first {
                        s.detected += 1;
                        delays.push((f as f64 - start as f64) * period);
                    }
                    for j in start + 1..=end {
                        s.confusion.add(at(j));
                    }
                    k = end + 1;
                    continue;
                }
                k += 1;
            }
        }
        let c = &s.confusion;
        let (tp, fp, fn_) = (
            c.true_positive as f64,
            c.false_positive as f64,
            c.false_negative as f64,
        );
        s.precision = (tp + fp > 0.0).then(|| tp / (tp + fp));
        s.recall = (tp + fn_ > 0.0).then(|| tp / (tp + fn_));
        delays.sort_by(f64::total_cmp);
        s.median_delay = (!delays.is_empty()).then(|| delays[delays.len() / 2]);
        s.max_delay = delays.last().copied();
        s
    }
}

/// Time after a perturbation's end before the grasp counts as settled, s (0.3).
pub const SETTLE_AFTER: f64 = 0.3;
/// Frequency above which normal-force variation counts as oscillation, Hz (3).
pub const RIPPLE_FREQUENCY: f64 = 3.0;

/// How still the grasp is once the perturbations are over: measured over the settled
/// windows, from [`SETTLE_AFTER`] after each perturbation's end to the next one's start
/// (the last to the end of the trial; with no perturbation, from `SETTLE_AFTER`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Settling {
    /// Control ticks in the settled windows.
    pub ticks: usize,
    /// Share of those ticks whose minimum true friction margin is above
    /// `RECOVERY_MARGIN` (0.01 N) (`None`: no settled tick).
    pub margin_share: Option<f64>,
    /// Largest normal-force oscillation above [`RIPPLE_FREQUENCY`] over the planned pads,
    /// as a share of the pad's mean force: see [`ripple`] (`None`: fewer than 16 ticks).
    pub force_ripple: Option<f64>,
}

/// Largest single-sided amplitude above `f_min` Hz of a signal sampled every `dt` s,
/// divided by its mean: the signal is detrended (least-squares line) and Hann-windowed,
/// and each DFT bin's amplitude is `2 |X_k| / Σ w` (exact for a sinusoid on a bin).
/// `None` for fewer than 16 samples or a mean ≤ 0.
pub fn ripple(x: &[f64], dt: f64, f_min: f64) -> Option<f64> {
    let n = x.len();
    if n < 16 || dt.is_nan() || dt <= 0.0 {
        return None;
    }
    let nf = n as f64;
    let mean = x.iter().sum::<f64>() / nf;
    if mean.is_nan() || mean <= 0.0 {
        return None;
    }
    let tm = (nf - 1.0) / 2.0;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, v) in x.iter().enumerate() {
        let t = i as f64 - tm;
        sxy += t * (v - mean);
        sxx += t * t;
    }
    let slope = sxy / sxx;
    let w: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (nf - 1.0)).cos())
        .collect();
    let wsum: f64 = w.iter().sum();
    let y: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(i, v)| (v - mean - slope * (i as f64 - tm)) * w[i])
        .collect();
    // e^{-2πi m/n} for m in 0..n: bin k's term i is entry (k i) mod n, so the DFT costs
    // n trigonometric calls instead of n²/2.
    let twiddle: Vec<(f64, f64)> = (0..n)
        .map(|m| (-2.0 * std::f64::consts::PI * m as f64 / nf).sin_cos())
        .collect();
    let mut best = 0.0_f64;
    for k in 1..=n / 2 {
        let f = k as f64 / (nf * dt);
        if f < f_min {
            continue;
        }
        let (mut re, mut im) = (0.0, 0.0);
        let mut m = 0;
        for v in &y {
            let (sin, cos) = twiddle[m];
            re += v * cos;
            im += v * sin;
            m += k;
            if m >= n {
                m -= n;
            }
        }
        best = best.max(2.0 * (re * re + im * im).sqrt() / wsum);
    }
    Some(best / mean)
}

impl Settling {
    /// From per-tick times, minimum true margins and the planned pads' true normal forces
    /// (`forces[p][k]`), with the settled windows `[from, to)`.
    pub fn measure(
        times: &[f64],
        margins: &[f64],
        forces: &[Vec<f64>],
        windows: &[(f64, f64)],
        margin_floor: f64,
    ) -> Self {
        let inside = |t: f64| windows.iter().any(|(a, b)| t >= *a && t < *b);
        let idx: Vec<usize> = (0..times.len()).filter(|&k| inside(times[k])).collect();
        let ok = idx.iter().filter(|&&k| margins[k] > margin_floor).count();
        let dt = if times.len() > 1 {
            (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64
        } else {
            0.0
        };
        // Ripple over the longest settled window (a DFT needs contiguous samples).
        let longest = windows
            .iter()
            .map(|(a, b)| {
                (0..times.len())
                    .filter(|&k| times[k] >= *a && times[k] < *b)
                    .collect::<Vec<_>>()
            })
            .max_by_key(|v| v.len())
            .unwrap_or_default();
        let force_ripple = forces
            .iter()
            .filter_map(|f| {
                let s: Vec<f64> = longest.iter().map(|&k| f[k]).collect();
                ripple(&s, dt, RIPPLE_FREQUENCY)
            })
            .reduce(f64::max);
        Settling {
            ticks: idx.len(),
            margin_share: (!idx.is_empty()).then(|| ok as f64 / idx.len() as f64),
            force_ripple,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ticks(est: &str, truth: &str) -> Vec<EstimationError> {
        est.chars()
            .zip(truth.chars())
            .map(|(e, t)| EstimationError {
                est_slip: e == '1',
                true_slip: t == '1',
                ..Default::default()
            })
            .collect()
    }

    #[test]
    fn precision_recall_and_delay_by_hand() {
        // One pad. Episodes: ticks 2-5 (flagged from 4: delay 2 ticks) and 8-9 (flag up
        // from 7: 1 tick early). False positive at tick 11.
        let e = ticks("000011011101", "001111001100");
        let s = SlipScore::of(&e, 1, 0.01);
        assert_eq!(s.confusion.true_positive, 4);
        assert_eq!(s.confusion.false_negative, 2);
        assert_eq!(s.confusion.false_positive, 2);
        assert_eq!(s.episodes, 2);
        assert_eq!(s.detected, 2);
        assert!((s.precision.unwrap() - 4.0 / 6.0).abs() < 1e-12);
        assert!((s.recall.unwrap() - 4.0 / 6.0).abs() < 1e-12);
        assert!((s.max_delay.unwrap() - 0.02).abs() < 1e-12);
        assert!((s.median_delay.unwrap() - 0.02).abs() < 1e-12);
        // Two pads interleaved: the counts add.
        let two: Vec<_> = e.iter().flat_map(|x| [*x, *x]).collect();
        let s2 = SlipScore::of(&two, 2, 0.01);
        assert_eq!(s2.episodes, 4);
        assert_eq!(s2.confusion.true_positive, 8);
    }

    #[test]
    fn ripple_equals_a_direct_dft() {
        // The twiddle table against cos/sin of every bin's own angle, on an odd and an even
        // length, with energy spread over many bins.
        for n in [151usize, 200] {
            let dt = 0.01;
            let x: Vec<f64> = (0..n)
                .map(|i| {
                    let t = i as f64 * dt;
                    3.0 + 0.2 * (37.0 * t).sin() + 0.05 * (91.0 * t * t).cos() + 0.01 * t
                })
                .collect();
            let direct = {
                let nf = n as f64;
                let mean = x.iter().sum::<f64>() / nf;
                let tm = (nf - 1.0) / 2.0;
                let (sxy, sxx) = x.iter().enumerate().fold((0.0, 0.0), |(a, b), (i, v)| {
                    let t = i as f64 - tm;
                    (a + t * (v - mean), b + t * t)
                });
                let w: Vec<f64> = (0..n)
                    .map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (nf - 1.0)).cos())
                    .collect();
                let wsum: f64 = w.iter().sum();
                let y: Vec<f64> = (0..n)
                    .map(|i| (x[i] - mean - sxy / sxx * (i as f64 - tm)) * w[i])
                    .collect();
                let mut best = 0.0_f64;
                for k in 1..=n / 2 {
                    if (k as f64 / (nf * dt)) < 3.0 {
                        continue;
                    }
                    let (re, im) = y.iter().enumerate().fold((0.0, 0.0), |(re, im), (i, v)| {
                        let a = -2.0 * std::f64::consts::PI * (k * i) as f64 / nf;
                        (re + v * a.cos(), im + v * a.sin())
                    });
                    best = best.max(2.0 * (re * re + im * im).sqrt() / wsum);
                }
                best / mean
            };
            let r = ripple(&x, dt, 3.0).unwrap();
            assert!((r - direct).abs() <= 1e-12 * direct, "{n}: {r} vs {direct}");
            assert!(r > 0.01, "{r}");
        }
    }

    #[test]
    fn ripple_reads_a_sinusoids_amplitude_on_a_ramp() {
        // 2 N mean, rising 1 N over the window, with a 0.1 N, 7 Hz oscillation: 5%.
        let dt = 0.01;
        let n = 200;
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 * dt;
                2.0 + 0.5 * (t - 1.0) + 0.1 * (2.0 * std::f64::consts::PI * 7.0 * t).sin()
            })
            .collect();
        let r = ripple(&x, dt, 3.0).unwrap();
        assert!((r - 0.05).abs() < 0.004, "{r}");
        // Below 3 Hz it is not oscillation.
        let slow: Vec<f64> = (0..n)
            .map(|i| 2.0 + 0.3 * (2.0 * std::f64::consts::PI * 1.0 * i as f64 * dt).sin())
            .collect();
        assert!(ripple(&slow, dt, 3.0).unwrap() < 0.01);
        assert!(ripple(&x[..10], dt, 3.0).is_none());
    }

    #[test]
    fn settling_counts_only_the_settled_windows() {
        let times: Vec<f64> = (0..100).map(|i| i as f64 * 0.01).collect();
        // Margin low before 0.5 s, fine after.
        let margins: Vec<f64> = times
            .iter()
            .map(|t| if *t < 0.5 { 0.0 } else { 0.2 })
            .collect();
        let forces = vec![vec![1.0; 100]];
        let s = Settling::measure(&times, &margins, &forces, &[(0.4, 10.0)], 0.01);
        assert_eq!(s.ticks, 60);
        assert!((s.margin_share.unwrap() - 50.0 / 60.0).abs() < 1e-12);
        assert!(s.force_ripple.unwrap() < 1e-12);
    }
}
