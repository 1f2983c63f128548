//! The sensor model: what a real taxel array does to the true map. Every part is
//! switchable (its default is "off"); every random draw comes from the pad's own stream.
//!
//! Order per physics step: first-order lag (the skin and front-end filter) → per-taxel gain
//! mismatch → spatial crosstalk → bias drift (random walk) + Gaussian noise → dead and stuck
//! taxels → ADC quantisation and saturation → sampling at `rate_divisor` → latency. The same
//! chain applies to each shear component of 3-axis pads (ADC range symmetric).

use super::PadMap;
use crate::validate::FieldError;

/// What a pad's sensor reports: the corrupted map. Only a [`PadSensor`] (or recorded data,
/// through [`Reading::from_recorded`]) makes one, so the estimators cannot be handed the
/// true map by mistake.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Reading {
    map: PadMap,
}

impl Reading {
    /// An all-zero reading for `n` taxels.
    pub fn zeros(n: usize, three_axis: bool) -> Self {
        Reading {
            map: PadMap::zeros(n, three_axis),
        }
    }

    /// Wraps recorded sensor data (pressures in Pa, tangential tractions in the pad frame,
    /// Pa, empty for pressure-only pads), e.g. from a real sensor or a log.
    pub fn from_recorded(pressure: Vec<f64>, shear: Vec<Vector3<f64>>) -> Self {
        Reading {
            map: PadMap { pressure, shear },
        }
    }

    /// Pressure per taxel, Pa.
    pub fn pressure(&self) -> &[f64] {
        &self.map.pressure
    }

    /// Tangential traction per taxel, pad frame, Pa (empty for pressure-only pads).
    pub fn shear(&self) -> &[Vector3<f64>] {
        &self.map.shear
    }
}
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
// Xoshiro256++: fast, and specified, so the same seed gives the same draws on every
// platform (rand's StdRng and SmallRng promise neither).
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus as PadRng;

/// Parameters of the sensor model, physical units. `Default` is an ideal sensor.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorModel {
    /// Relative standard deviation of the per-taxel gain (drawn once per trial; default 0).
    pub gain_std: f64,
    /// Standard deviation of the additive white noise, Pa (default 0).
    pub noise_std: f64,
    /// Bias drift: standard deviation of the random walk after 1 s, Pa/√s (default 0).
    pub drift_std: f64,
    /// Fraction of each taxel's signal leaking into each of its 4 neighbours (default 0;
    /// the taxel keeps `1 − 4 c` of its own, so the total is conserved in the interior).
    pub crosstalk: f64,
    /// ADC resolution in bits (default `None`: no quantisation, no saturation).
    pub adc_bits: Option<u32>,
    /// ADC full scale, Pa (default 1e6): readings saturate at `[0, full_scale]`.
    pub full_scale: f64,
    /// Fraction of taxels that are dead (read 0), drawn once per trial (default 0).
    pub dead_fraction: f64,
    /// Explicitly dead taxels, by index (default none).
    pub dead_taxels: Vec<usize>,
    /// Fraction of taxels stuck at `stuck_value`, drawn once per trial (default 0).
    pub stuck_fraction: f64,
    /// The value stuck taxels read, Pa (default 0).
    pub stuck_value: f64,
    /// The sensor samples every `rate_divisor` physics steps and holds in between (default 1).
    pub rate_divisor: usize,
    /// Latency in samples (default 0).
    pub latency: usize,
    /// Time constant of the first-order lag, s (default 0: none).
    pub lag_tau: f64,
}

impl Default for SensorModel {
    fn default() -> Self {
        SensorModel {
            gain_std: 0.0,
            noise_std: 0.0,
            drift_std: 0.0,
            crosstalk: 0.0,
            adc_bits: None,
            full_scale: 1e6,
            dead_fraction: 0.0,
            dead_taxels: Vec::new(),
            stuck_fraction: 0.0,
            stuck_value: 0.0,
            rate_divisor: 1,
            latency: 0,
            lag_tau: 0.0,
        }
    }
}

impl SensorModel {
    /// Checks every value; the message names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        use crate::validate::{
            count_within, non_negative as nonneg, positive, unit_interval, within,
        };
        nonneg(self.gain_std, "gain_std")?;
        nonneg(self.noise_std, "noise_std")?;
        nonneg(self.drift_std, "drift_std")?;
        nonneg(self.lag_tau, "lag_tau")?;
        nonneg(self.stuck_value, "stuck_value")?;
        within(self.crosstalk, 0.0, 0.25, "crosstalk", "a fraction", "")?;
        unit_interval(self.dead_fraction, "dead_fraction")?;
        unit_interval(self.stuck_fraction, "stuck_fraction")?;
        positive(self.full_scale, "full_scale")?;
        if let Some(b) = self.adc_bits {
            count_within(b, 1, 32, "adc_bits")?;
        }
        count_within(self.rate_divisor, 1, 10_000, "rate_divisor")?;
        count_within(self.latency, 0, 10_000, "latency")?;
        Ok(())
    }
}

/// Derives the seed of pad `pad`'s stream from the trial seed (SplitMix64 of both): a pure
/// function, so one pad's draws never depend on another's configuration.
pub fn pad_seed(trial_seed: u64, pad: usize) -> u64 {
    let mut z = trial_seed ^ (0x9E37_79B9_7F4A_7C15u64.wrapping_mul(pad as u64 + 1));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Fault {
    None,
    Dead,
    Stuck,
}

/// The sensor of one pad: its model, its random stream and its state.
#[derive(Clone, Debug)]
pub struct PadSensor {
    model: SensorModel,
    rows: usize,
    cols: usize,
    channels: usize,
    rng: PadRng,
    gains: Vec<f64>,
    faults: Vec<Fault>,
    /// Whether any taxel has a fault.
    any_fault: bool,
    /// Per channel-major value: [pressure..., shear x..., shear y..., shear z...].
    lagged: Vec<f64>,
    bias: Vec<f64>,
    scratch: Vec<f64>,
    /// Ring of `latency + 1` sampled frames.
    ring: Vec<Vec<f64>>,
    head: usize,
    steps: u64,
    samples: u64,
    started: bool,
    /// The output changed other than by a sample (a new latency): the next
    /// [`Self::step_kept`] writes it.
    reemit: bool,
    /// The last true map a pass-through step copied ([`Self::passes_through`]); the ring's
    /// newest frame is built from it only when needed (`ring_stale`, a new latency).
    last_truth: PadMap,
    /// The ring's newest frame has not been written since the last pass-through step.
    ring_stale: bool,
    /// Never pass through (a test's handle on the full model's path; not in other builds).
    #[cfg(test)]
    full_model_only: bool,
}

/// What one [`PadSensor::step_kept`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct KeptStep {
    /// A new sample was taken.
    pub sampled: bool,
    /// The reading was written (a new sample, or the same one re-emitted after a latency
    /// change); when false it is the previous step's, bit for bit.
    pub written: bool,
}

impl PadSensor {
    /// A sensor for a `rows × cols` pad (with 3 shear channels when `three_axis`), its
    /// stream seeded by `seed` (use [`pad_seed`]).
    pub fn new(model: &SensorModel, rows: usize, cols: usize, three_axis: bool, seed: u64) -> Self {
        let n = rows * cols;
        let channels = if three_axis { 4 } else { 1 };
        let mut rng = PadRng::seed_from_u64(seed);
        // Per-trial draws, in a fixed order: gains, then faults.
        let gains = if model.gain_std > 0.0 {
            let d = Normal::new(1.0, model.gain_std).expect("validated");
            (0..n).map(|_| d.sample(&mut rng)).collect()
        } else {
            vec![1.0; n]
        };
        let mut faults = vec![Fault::None; n];
        for k in 0..n {
            let u: f64 = rng.random();
            if u < model.dead_fraction {
                faults[k] = Fault::Dead;
            } else if u < model.dead_fraction + model.stuck_fraction {
                faults[k] = Fault::Stuck;
            }
        }
        for &k in &model.dead_taxels {
            if k < n {
                faults[k] = Fault::Dead;
            }
        }
        let m = n * channels;
        PadSensor {
            model: model.clone(),
            rows,
            cols,
            channels,
            rng,
            gains,
            any_fault: faults.iter().any(|f| *f != Fault::None),
            faults,
            lagged: vec![0.0; m],
            bias: vec![0.0; m],
            scratch: vec![0.0; n],
            ring: vec![vec![0.0; m]; model.latency + 1],
            head: 0,
            steps: 0,
            samples: 0,
            started: false,
            reemit: true,
            last_truth: PadMap::zeros(n, three_axis),
            ring_stale: false,
            #[cfg(test)]
            full_model_only: false,
        }
    }

    /// Whether this sensor, as it is now, reports the true map unchanged at every physics
    /// step: no lag, sampling at the physics rate without latency, no gain, crosstalk,
    /// drift, noise, faults or quantization (the `ideal` preset). Its steps are then plain
    /// copies, the same bits as the full model gives (which only copies in that case).
    fn passes_through(&self) -> bool {
        #[cfg(test)]
        if self.full_model_only {
            return false;
        }
        let m = &self.model;
        // Each figure at or below 0 switches its stage off in `advance` (a NaN takes the
        // full path, which treats it the same).
        m.lag_tau <= 0.0
            && m.rate_divisor == 1
            && self.ring.len() == 1
            && m.gain_std <= 0.0
            && m.crosstalk <= 0.0
            && m.drift_std <= 0.0
            && m.noise_std <= 0.0
            && m.adc_bits.is_none()
            && !self.any_fault
    }

    /// A pass-through step ([`Self::passes_through`]): the reading is the true map.
    fn pass_through(&mut self, truth: &PadMap, out: &mut Reading) {
        let n = self.len();
        self.started = true;
        self.steps += 1;
        self.samples += 1;
        self.last_truth.pressure[..n].copy_from_slice(&truth.pressure[..n]);
        out.map.pressure[..n].copy_from_slice(&truth.pressure[..n]);
        if self.channels == 4 {
            self.last_truth.shear[..n].copy_from_slice(&truth.shear[..n]);
            let s = out.map.shear.len();
            out.map.shear.copy_from_slice(&truth.shear[..s]);
        }
        self.ring_stale = true;
    }

    /// Writes the ring's newest frame from the last pass-through step's map, if it is stale.
    fn refresh_ring(&mut self) {
        if !self.ring_stale {
            return;
        }
        let n = self.len();
        let frame = &mut self.ring[self.head];
        frame[..n].copy_from_slice(&self.last_truth.pressure[..n]);
        if self.channels == 4 {
            for (k, s) in self.last_truth.shear[..n].iter().enumerate() {
                for c in 0..3 {
                    frame[(c + 1) * n + k] = s[c];
                }
            }
        }
        self.ring_stale = false;
    }

    /// Number of taxels.
    pub fn len(&self) -> usize {
        self.rows * self.cols
    }

    /// Whether the pad has no taxels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Indices of the taxels that are dead in this trial.
    pub fn dead_taxels(&self) -> Vec<usize> {
        (0..self.len())
            .filter(|k| self.faults[*k] == Fault::Dead)
            .collect()
    }

    /// Turns more taxels dead from now on (a fault injected mid-trial).
    pub fn kill_taxels(&mut self, taxels: &[usize]) {
        for &k in taxels {
            if k < self.faults.len() {
                self.faults[k] = Fault::Dead;
                self.any_fault = true;
            }
        }
    }

    /// Changes the latency from now on, samples (at most 10000): the delay line is refilled
    /// with the newest sample, so the output holds until the new delay has elapsed.
    pub fn set_latency(&mut self, latency: usize) {
        self.refresh_ring();
        let latency = latency.min(10_000);
        let newest = self.ring[self.head].clone();
        self.ring = vec![newest; latency + 1];
        self.head = 0;
        self.model.latency = latency;
        self.reemit = true;
    }

    /// Changes the noise level from now on (e.g. a noise burst), Pa.
    pub fn set_noise_std(&mut self, noise_std: f64) {
        self.model.noise_std = noise_std.max(0.0);
    }

    /// Advances one physics step of length `dt` with the true map; writes the reading into
    /// `out` and returns whether a new sample was taken this step.
    pub fn step(&mut self, truth: &PadMap, dt: f64, out: &mut Reading) -> bool {
        if self.passes_through() {
            self.pass_through(truth, out);
            return true;
        }
        let sampled = self.advance(truth, dt);
        self.emit(out);
        sampled
    }

    /// [`Self::step`] for a caller that keeps `out` from the previous step: the reading
    /// changes only when a sample is taken (or the latency changed), so only then is it
    /// written. Returns whether a sample was taken and whether `out` was written.
    pub(crate) fn step_kept(&mut self, truth: &PadMap, dt: f64, out: &mut Reading) -> KeptStep {
        if self.passes_through() {
            self.pass_through(truth, out);
            self.reemit = false;
            return KeptStep {
                sampled: true,
                written: true,
            };
        }
        let sampled = self.advance(truth, dt);
        let written = sampled || self.reemit;
        if written {
            self.emit(out);
            self.reemit = false;
        }
        KeptStep { sampled, written }
    }

    /// The lag filter at the physics rate, and a new sample in the latency ring when one
    /// is due; returns whether one was taken.
    fn advance(&mut self, truth: &PadMap, dt: f64) -> bool {
        let n = self.len();
        let m = &self.model;
        // Lag, at the physics rate (channel-major state).
        let alpha = if m.lag_tau > 0.0 && self.started {
            dt / (m.lag_tau + dt)
        } else {
            1.0
        };
        lerp_into(&mut self.lagged[..n], &truth.pressure[..n], alpha);
        if self.channels == 4 {
            // One contiguous pass per shear channel (the state is channel-major).
            for c in 0..3 {
                let y = &mut self.lagged[(c + 1) * n..(c + 2) * n];
                let t = truth.shear.iter().take(n);
                if alpha == 1.0 {
                    y.iter_mut().zip(t).for_each(|(y, t)| *y = t[c]);
                } else {
                    y.iter_mut()
                        .zip(t)
                        .for_each(|(y, t)| *y += alpha * (t[c] - *y));
                }
            }
        }
        self.started = true;
        self.steps += 1;
        if !(self.steps - 1).is_multiple_of(m.rate_divisor as u64) {
            return false;
        }
        let dt_sample = dt * m.rate_divisor as f64;
        let noise = (m.noise_std > 0.0).then(|| Normal::new(0.0, m.noise_std).expect("finite"));
        let drift = (m.drift_std > 0.0)
            .then(|| Normal::new(0.0, m.drift_std * dt_sample.sqrt()).expect("finite"));
        let any_fault = self.any_fault;
        // The new sample is built in place in the ring slot it goes to (latency: the ring
        // holds `latency + 1` samples and the oldest is emitted).
        self.head = (self.head + 1) % self.ring.len();
        let frame = &mut self.ring[self.head];
        for c in 0..self.channels {
            let base = c * n;
            let src = &self.lagged[base..base + n];
            let work = &mut frame[base..base + n];
            if m.crosstalk > 0.0 {
                if m.gain_std > 0.0 {
                    for k in 0..n {
                        self.scratch[k] = src[k] * self.gains[k];
                    }
                } else {
                    self.scratch[..n].copy_from_slice(src);
                }
                crosstalk(&self.scratch[..n], work, self.rows, self.cols, m.crosstalk);
            } else if m.gain_std > 0.0 {
                for k in 0..n {
                    work[k] = src[k] * self.gains[k];
                }
            } else {
                work.copy_from_slice(src);
            }
            if let Some(d) = &drift {
                let bias = &mut self.bias[base..base + n];
                for k in 0..n {
                    bias[k] += d.sample(&mut self.rng);
                    work[k] += bias[k];
                }
            }
            if let Some(d) = &noise {
                for w in work.iter_mut() {
                    *w += d.sample(&mut self.rng);
                }
            }
            if any_fault {
                for k in 0..n {
                    match self.faults[k] {
                        Fault::None => {}
                        Fault::Dead => work[k] = 0.0,
                        Fault::Stuck => work[k] = if c == 0 { m.stuck_value } else { 0.0 },
                    }
                }
            }
            if let Some(bits) = m.adc_bits {
                let lo = if c == 0 { 0.0 } else { -m.full_scale };
                let levels = ((1u64 << bits.min(32)) - 1) as f64;
                let step = (m.full_scale - lo) / levels;
                for w in work.iter_mut() {
                    *w = ((w.clamp(lo, m.full_scale) - lo) / step).round() * step + lo;
                }
            }
        }
        self.samples += 1;
        true
    }

    fn emit(&self, out: &mut Reading) {
        let out = &mut out.map;
        let n = self.len();
        let len = self.ring.len();
        // Until `latency` samples exist, the output is the first sample's predecessor (0).
        let frame = &self.ring[(self.head + 1) % len];
        out.pressure[..n].copy_from_slice(&frame[..n]);
        for (k, s) in out.shear.iter_mut().enumerate() {
            if self.channels == 4 {
                *s = Vector3::new(frame[n + k], frame[2 * n + k], frame[3 * n + k]);
            }
        }
    }
}

fn lerp_into(y: &mut [f64], x: &[f64], alpha: f64) {
    if alpha == 1.0 {
        y.copy_from_slice(x);
    } else {
        for (y, x) in y.iter_mut().zip(x) {
            *y += alpha * (x - *y);
        }
    }
}

/// Each taxel keeps `1 − c·(number of neighbours)` of its signal and receives `c` of each
/// 4-neighbour's.
fn crosstalk(src: &[f64], out: &mut [f64], rows: usize, cols: usize, c: f64) {
    for i in 0..rows {
        for j in 0..cols {
            let k = i * cols + j;
            let mut leak = 0.0;
            let mut own = 1.0;
            if i > 0 {
                leak += src[k - cols];
                own -= c;
            }
            if i + 1 < rows {
                leak += src[k + cols];
                own -= c;
            }
            if j > 0 {
                leak += src[k - 1];
                own -= c;
            }
            if j + 1 < cols {
                leak += src[k + 1];
                own -= c;
            }
            out[k] = own * src[k] + c * leak;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `step_kept` (the reading written only when it changes) gives the same reading as
    /// `step` (written every step) at every step: through lag, noise, drift, sampling at a
    /// tenth of the physics rate, latency and a latency change between two samples.
    #[test]
    fn a_kept_reading_equals_one_written_every_step() {
        let model = SensorModel {
            noise_std: 50.0,
            drift_std: 5.0,
            rate_divisor: 10,
            latency: 2,
            lag_tau: 0.005,
            ..Default::default()
        };
        let (rows, cols) = (4, 4);
        let mut every = PadSensor::new(&model, rows, cols, true, 9);
        let mut kept = PadSensor::new(&model, rows, cols, true, 9);
        let (mut a, mut b) = (Reading::zeros(16, true), Reading::zeros(16, true));
        let mut truth = PadMap::zeros(16, true);
        let mut changed = 0;
        for i in 0..400 {
            for k in 0..16 {
                let x = (i as f64 * 0.01 + k as f64).sin();
                truth.pressure[k] = 1000.0 * (1.0 + x);
                truth.shear[k] = Vector3::new(100.0 * x, -50.0 * x, 0.0);
            }
            if i == 123 {
                every.set_latency(5);
                kept.set_latency(5);
            }
            let before = b.clone();
            let k = kept.step_kept(&truth, 0.001, &mut b);
            assert_eq!(every.step(&truth, 0.001, &mut a), k.sampled);
            if b.pressure() != before.pressure() {
                changed += 1;
                assert!(
                    k.written,
                    "step {i}: the reading changed but is reported kept"
                );
            }
            if !k.written {
                assert_eq!(
                    b, before,
                    "step {i}: a kept reading must be the previous one"
                );
            }
            let bits = |r: &Reading| {
                let mut v: Vec<u64> = r.pressure().iter().map(|x| x.to_bits()).collect();
                v.extend(r.shear().iter().flat_map(|s| s.iter().map(|x| x.to_bits())));
                v
            };
            assert_eq!(bits(&a), bits(&b), "step {i}");
        }
        // The readings did move: the comparison is not between two constant outputs.
        assert!(changed > 30, "{changed} changes");
    }

    fn bits(r: &Reading) -> Vec<u64> {
        let mut v: Vec<u64> = r.pressure().iter().map(|x| x.to_bits()).collect();
        v.extend(r.shear().iter().flat_map(|s| s.iter().map(|x| x.to_bits())));
        v
    }

    /// An ideal sensor passes the true map through as copies; the same readings, bit for
    /// bit, as the full model's path (lag filter, latency ring, channel passes), through
    /// non-finite values and signed zeros, and after the mid-trial changes that end the
    /// pass-through: a latency (the ring's newest frame rebuilt from the last copied map),
    /// a noise burst and dead taxels.
    #[test]
    fn an_ideal_sensor_passes_the_map_through_as_the_full_model_would() {
        for three_axis in [true, false] {
            let model = SensorModel::default();
            let (rows, cols, n) = (3, 5, 15);
            // Pass-through and full model, each stepped with `step_kept` and with `step`.
            let fast = PadSensor::new(&model, rows, cols, three_axis, 4);
            let mut full = fast.clone();
            full.full_model_only = true;
            let mut s = [fast.clone(), full.clone(), fast, full];
            let mut r: [Reading; 4] = std::array::from_fn(|_| Reading::zeros(n, three_axis));
            let mut truth = PadMap::zeros(n, three_axis);
            let mut passed = 0;
            for i in 0..300 {
                for k in 0..n {
                    let x = (i as f64 * 0.07 + k as f64 * 1.3).sin();
                    truth.pressure[k] = match (i + k) % 17 {
                        0 => f64::NAN,
                        1 => -0.0,
                        2 => f64::INFINITY,
                        _ => 1000.0 * x,
                    };
                    if three_axis {
                        truth.shear[k] = Vector3::new(100.0 * x, -0.0, f64::NAN * x);
                    }
                }
                // A latency set and taken back, a noise burst, then dead taxels.
                for x in &mut s {
                    match i {
                        100 => x.set_latency(3),
                        150 => x.set_latency(0),
                        200 => x.set_noise_std(30.0),
                        250 => {
                            x.set_noise_std(0.0);
                            x.kill_taxels(&[2, 7]);
                        }
                        _ => {}
                    }
                }
                passed += s[0].passes_through() as usize;
                let [k0, k1] = [0, 1].map(|j| s[j].step_kept(&truth, 0.001, &mut r[j]));
                assert_eq!(k0, k1, "three_axis {three_axis}, step {i}");
                let [e2, e3] = [2, 3].map(|j| s[j].step(&truth, 0.001, &mut r[j]));
                assert_eq!(e2, e3, "three_axis {three_axis}, step {i}");
                for (p, q) in [(0, 1), (2, 3)] {
                    assert_eq!(
                        bits(&r[p]),
                        bits(&r[q]),
                        "three_axis {three_axis}, step {i}"
                    );
                }
            }
            // Steps 0-99 and 150-199 passed through; the rest ran the full model.
            assert_eq!(passed, 150);
        }
    }
}
