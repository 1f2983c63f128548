//! Contact features from what the sensors report and the kinematics: normal force, centre
//! of pressure, shear, contact normal, friction margin and slip indicator (lesson §2–3).
//!
//! Knows nothing of ground truth: the inputs are [`Reading`]s and pad poses computed from
//! measured joint angles. Never produces NaN: zero pressure is "no contact".

mod slip;

pub use slip::{FrictionBelief, SlipDetector, SlipDetectorConfig};

use crate::model::PadShape;
use crate::tactile::{PadGeometry, Reading, TaxelLayout};
use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

/// Estimator settings.
#[derive(Clone, Debug, PartialEq)]
pub struct EstimatorConfig {
    /// Friction coefficient assumed by the estimator, > 0 (the robot's belief, not the
    /// truth; default [`crate::sim::DEFAULT_FRICTION`], the nominal object's).
    pub mu: f64,
    /// Normal force above which contact starts, N (default 0.05).
    pub contact_on: f64,
    /// Normal force below which contact ends, N (default 0.02; hysteresis).
    pub contact_off: f64,
    /// Pressures at or below this are ignored, Pa (default 0; set ~3 noise σ with noise).
    pub pressure_threshold: f64,
    /// A taxel reading exactly 0 while at least 3 of its 4 neighbours read above the
    /// threshold, this many samples in a row, is declared dead and replaced by the mean of
    /// its live neighbours (default 25; 0 disables detection).
    pub dead_after: u32,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            mu: crate::sim::DEFAULT_FRICTION,
            contact_on: 0.05,
            contact_off: 0.02,
            pressure_threshold: 0.0,
            dead_after: 25,
        }
    }
}

impl EstimatorConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), crate::validate::FieldError> {
        use crate::validate::{FieldError, non_negative, positive};
        positive(self.mu, "mu")?;
        non_negative(self.contact_off, "contact_off")?;
        if !(self.contact_on >= self.contact_off && self.contact_on.is_finite()) {
            return Err(FieldError::new(
                "contact_on",
                format!(
                    "expected a finite value >= contact_off = {}, got {}",
                    self.contact_off, self.contact_on
                ),
            ));
        }
        non_negative(self.pressure_threshold, "pressure_threshold")?;
        Ok(())
    }
}

/// The features of one pad's contact. Vectors and points are in the frame of the pad pose
/// given to [`PadEstimator::update`] (the palm frame when fed from FK).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactEstimate {
    /// Contact flag (threshold with hysteresis).
    pub in_contact: bool,
    /// Normal force `F_n = Σ σ a`, N.
    pub f_n: f64,
    /// Centre of pressure.
    pub cop: Point3<f64>,
    /// Centre of pressure in the pad frame.
    pub cop_pad: Point3<f64>,
    /// Outward pad normal at the centre of pressure (unit).
    pub normal: Vector3<f64>,
    /// Tangential force on the pad, N.
    pub f_t: Vector3<f64>,
    /// Friction margin `γ = μ F_n − |f_t|`, N (0 without contact).
    pub gamma: f64,
    /// Slip indicator `h = |f_t| / (μ F_n) − 1` (−1 without load).
    pub h: f64,
    /// Taxels above the threshold.
    pub lit: usize,
    /// Slip flag of the [`SlipDetector`] (set per control tick; false in per-sample
    /// estimates).
    pub slip: bool,
    /// The friction coefficient the pad sees at the edge of its contact (3-axis pads), when
    /// it sees one: see [`edge_friction`] (`None`: no slipping annulus in view).
    pub mu_seen: Option<f64>,
    /// A conservative window statistic of the friction use: the 80% quantile over the
    /// control period's samples in contact of `|f_t| / F_n` (a per-sample estimate: its own
    /// ratio; 0 without contact). Bursts of shear show here where the period's mean vectors
    /// cancel them.
    pub ratio_upper: f64,
}

impl Default for ContactEstimate {
    fn default() -> Self {
        ContactEstimate {
            in_contact: false,
            f_n: 0.0,
            cop: Point3::origin(),
            cop_pad: Point3::origin(),
            normal: Vector3::z(),
            f_t: Vector3::zeros(),
            gamma: 0.0,
            h: -1.0,
            lit: 0,
            slip: false,
            mu_seen: None,
            ratio_upper: 0.0,
        }
    }
}

/// Least share of the peak pressure for a taxel's traction ratio to be trusted (20%).
pub const EDGE_MIN_PRESSURE: f64 = 0.2;
/// Taxels within this fraction of the largest ratio count as on the plateau (3%).
pub const EDGE_PLATEAU: f64 = 0.03;
/// The plateau must span this ratio of pressures (2): equal ratios at equal pressures
/// are a ring of sticking taxels, equal ratios across pressures a slipping annulus.
pub const EDGE_SPREAD: f64 = 2.0;

/// The friction coefficient a 3-axis pad sees at the edge of its contact. Under a
/// tangential load a contact sticks in its interior and slips in an annulus at its edge
/// (Cattaneo–Mindlin), where each taxel's traction is at its local limit, `|τ_k| = μ σ_k`;
/// inside, the ratio `|τ_k| / σ_k` is lower and grows with the distance from the centre,
/// that is as the pressure falls. So when the taxels with the largest ratio (within
/// [`EDGE_PLATEAU`]) span a range of pressures ([`EDGE_SPREAD`]), they are the annulus
/// and their mean ratio is μ. Taxels below [`EDGE_MIN_PRESSURE`] of the peak are too noisy
/// to trust. `None` when no such plateau is seen (full stick, or too few taxels).
pub fn edge_friction(pressure: &[f64], shear: &[Vector3<f64>]) -> Option<f64> {
    let p0 = pressure.iter().copied().fold(0.0, f64::max);
    let all: Vec<usize> = (0..pressure.len()).collect();
    edge_friction_with(
        pressure,
        shear,
        p0,
        &all,
        &mut Vec::with_capacity(pressure.len()),
    )
}

/// [`edge_friction`] with the peak pressure `p0` known, over the taxels `loaded` (in
/// order; every taxel with a positive pressure must be among them), with a reusable buffer
/// for the trusted taxels' (ratio, pressure) so that each ratio is computed once.
fn edge_friction_with(
    pressure: &[f64],
    shear: &[Vector3<f64>],
    p0: f64,
    loaded: &[usize],
    trusted: &mut Vec<(f64, f64)>,
) -> Option<f64> {
    if p0 <= 0.0 || shear.len() != pressure.len() {
        return None;
    }
    let floor = EDGE_MIN_PRESSURE * p0;
    trusted.clear();
    let mut top = 0.0_f64;
    for &k in loaded {
        let p = pressure[k];
        if p >= floor {
            let r = shear[k].norm() / p;
            top = top.max(r);
            trusted.push((r, p));
        }
    }
    if top <= 0.0 {
        return None;
    }
    let (mut n, mut sum, mut lo, mut hi) = (0, 0.0, f64::INFINITY, 0.0_f64);
    for &(r, p) in trusted.iter() {
        if r >= (1.0 - EDGE_PLATEAU) * top {
            n += 1;
            sum += r;
            lo = lo.min(p);
            hi = hi.max(p);
        }
    }
    (n >= 3 && hi >= EDGE_SPREAD * lo).then(|| sum / n as f64)
}

/// Friction margin `γ = μ F_n − |f_t|` (lesson §1).
pub fn friction_margin(mu: f64, f_n: f64, f_t_norm: f64) -> f64 {
    mu * f_n - f_t_norm
}

/// Slip indicator `h = |f_t| / (μ F_n) − 1` (lesson §3); −1 when there is no load at all,
/// and a large positive value (1e6) for shear without normal force.
pub fn slip_indicator(mu: f64, f_n: f64, f_t_norm: f64) -> f64 {
    let cap = mu * f_n;
    if cap > 0.0 {
        f_t_norm / cap - 1.0
    } else if f_t_norm > 0.0 {
        1e6
    } else {
        -1.0
    }
}

/// `F_n = Σ w_k a_k` and the centre of pressure `Σ w_k a_k p_k / F_n` (lesson §2), the
/// minimiser of `Σ w_k a_k |p − p_k|²` (Problem 1). `None` when the total weight is 0.
pub fn centre_of_pressure(weights: &[f64], layout: &TaxelLayout) -> Option<(f64, Point3<f64>)> {
    let mut f = 0.0;
    let mut m = Vector3::zeros();
    for (w, t) in weights.iter().zip(&layout.taxels) {
        let wa = w * t.area;
        f += wa;
        m += t.position.coords * wa;
    }
    (f > 0.0).then(|| (f, Point3::from(m / f)))
}

/// Outward surface normal of a pad shape near a point of the pad frame.
pub fn pad_normal(shape: &PadShape, p: &Point3<f64>) -> Vector3<f64> {
    match shape {
        PadShape::SphereCap { .. } => p.coords.try_normalize(1e-9).unwrap_or(Vector3::z()),
        PadShape::CylinderPatch { .. } => Vector3::new(0.0, p.y, p.z)
            .try_normalize(1e-9)
            .unwrap_or(Vector3::z()),
        PadShape::Flat { .. } => Vector3::z(),
    }
}

/// The 4-neighbours of taxel `k` on a `rows` × `cols` grid (row-major) that are among the
/// first `n`.
fn neighbours(k: usize, rows: usize, cols: usize, n: usize) -> impl Iterator<Item = usize> {
    let (i, j) = (k / cols, k % cols);
    [
        (i > 0, k.wrapping_sub(cols)),
        (i + 1 < rows, k + cols),
        (j > 0, k.wrapping_sub(1)),
        (j + 1 < cols, k + 1),
    ]
    .into_iter()
    .filter_map(move |(ok, m)| (ok && m < n).then_some(m))
}

/// The estimator of one pad, with its state (contact flag, rest centre of pressure, dead
/// taxel detection).
#[derive(Clone, Debug)]
pub struct PadEstimator {
    cfg: EstimatorConfig,
    layout: TaxelLayout,
    shape: PadShape,
    three_axis: bool,
    shear_stiffness: f64,
    in_contact: bool,
    c_rest: Option<Point3<f64>>,
    zero_run: Vec<u32>,
    dead: Vec<bool>,
    weights: Vec<f64>,
    /// The taxels of the current update with a positive weight, in order.
    lit: Vec<usize>,
    /// Scratch: lit 4-neighbours per taxel.
    lit_neighbours: Vec<u8>,
    /// Whether any taxel is believed dead.
    any_dead: bool,
    /// The taxels whose zero count the last full update advanced (read exactly 0 amid at
    /// least 3 lit neighbours), in the order found; every other taxel's count is 0.
    counting: Vec<usize>,
    /// Scratch: the taxels this update counts up, with their new counts.
    fresh: Vec<(usize, u32)>,
    /// Scratch for [`edge_friction_with`].
    trusted: Vec<(f64, f64)>,
    /// The pad-frame result of the last update, which a repeat of its reading reuses
    /// ([`Self::update_repeat`]); `None` before the first and after a tare.
    last: Option<PadFrameEstimate>,
}

/// The part of an estimate that does not depend on the pad pose: the estimate with its
/// vectors and points in the pad frame, or no load at all.
#[derive(Clone, Copy, Debug)]
enum PadFrameEstimate {
    /// No taxel above the threshold.
    Unloaded,
    /// A load; `cop`, `normal` and `f_t` are in the pad frame.
    Loaded(ContactEstimate),
}

impl PadFrameEstimate {
    /// The estimate with the pad pose `pad_pose` (pad frame → output frame).
    fn place(&self, pad_pose: &Isometry3<f64>) -> ContactEstimate {
        match self {
            PadFrameEstimate::Unloaded => ContactEstimate {
                cop: pad_pose * Point3::origin(),
                normal: pad_pose * Vector3::z(),
                ..Default::default()
            },
            PadFrameEstimate::Loaded(e) => ContactEstimate {
                cop: pad_pose * e.cop_pad,
                normal: pad_pose * e.normal,
                f_t: pad_pose * e.f_t,
                ..*e
            },
        }
    }
}

impl PadEstimator {
    /// For a pad (its layout, shape and skin are the robot designer's knowledge).
    pub fn new(pad: &PadGeometry, cfg: &EstimatorConfig) -> Self {
        let n = pad.layout.len();
        PadEstimator {
            cfg: cfg.clone(),
            layout: pad.layout.clone(),
            shape: pad.shape.clone(),
            three_axis: pad.grid.three_axis,
            shear_stiffness: pad.grid.shear_stiffness,
            in_contact: false,
            c_rest: None,
            zero_run: vec![0; n],
            dead: vec![false; n],
            weights: vec![0.0; n],
            lit: Vec::with_capacity(n),
            lit_neighbours: vec![0; n],
            any_dead: false,
            counting: Vec::with_capacity(n),
            fresh: Vec::with_capacity(n),
            trusted: Vec::with_capacity(n),
            last: None,
        }
    }

    /// Taxels currently believed dead.
    pub fn dead_taxels(&self) -> Vec<usize> {
        (0..self.dead.len()).filter(|k| self.dead[*k]).collect()
    }

    /// Tare: the next contact sample becomes the rest centre of pressure. Call it when the
    /// grasp has settled and carries no tangential load (e.g. closed on an object still on
    /// the table): until then the pressure-only shear estimate also reads the contact
    /// rolling over the fingertip while the fingers close.
    pub fn tare(&mut self) {
        self.c_rest = None;
        self.last = None;
    }

    /// The rest centre of pressure (pad frame), calibrated at the first contact sample.
    pub fn rest_cop(&self) -> Option<Point3<f64>> {
        self.c_rest
    }

    /// Features from one reading, with the pad pose (pad frame → output frame).
    pub fn update(&mut self, reading: &Reading, pad_pose: &Isometry3<f64>) -> ContactEstimate {
        let p = reading.pressure();
        let n = self.layout.len().min(p.len());
        let (rows, cols) = (self.layout.rows, self.layout.cols);
        let thr = self.cfg.pressure_threshold;
        // The cleaned readings (finite and above the threshold, else 0; `v < ∞` with
        // `v > thr` is `v.is_finite() && v > thr` for every `thr`, in a loop that
        // vectorises), then the (usually few) lit taxels in order.
        for (w, v) in self.weights[..n].iter_mut().zip(&p[..n]) {
            *w = if *v > thr && *v < f64::INFINITY {
                *v
            } else {
                0.0
            };
        }
        self.lit.clear();
        for (k, w) in self.weights[..n].iter().enumerate() {
            if *w > 0.0 {
                self.lit.push(k);
            }
        }
        // Dead-taxel detection and repair.
        if self.cfg.dead_after > 0 {
            // Lit 4-neighbours per taxel, counted from the lit taxels.
            let nb = &mut self.lit_neighbours;
            nb.fill(0);
            for &k in &self.lit {
                for m in neighbours(k, rows, cols, n) {
                    nb[m] += 1;
                }
            }
            // A taxel reading exactly 0 amid at least 3 lit neighbours (so itself a lit
            // taxel's neighbour) counts up; any other reading resets its count (the counts
            // of dead taxels no longer matter). Every count but those of the last update's
            // `counting` is already 0.
            self.fresh.clear();
            for &k in &self.lit {
                for m in neighbours(k, rows, cols, n) {
                    if nb[m] >= 3 && p[m] == 0.0 {
                        self.fresh.push((m, self.zero_run[m] + 1));
                        nb[m] = 0;
                    }
                }
            }
            for &k in &self.counting {
                self.zero_run[k] = 0;
            }
            self.counting.clear();
            let after = self.cfg.dead_after;
            for &(k, run) in &self.fresh {
                self.zero_run[k] = run;
                self.counting.push(k);
                if run >= after && !self.dead[k] {
                    self.dead[k] = true;
                    self.any_dead = true;
                }
            }
            if self.any_dead {
                for k in 0..n {
                    if self.dead[k] {
                        let (mut s, mut c) = (0.0, 0);
                        for m in neighbours(k, rows, cols, n) {
                            if !self.dead[m] {
                                s += self.weights[m];
                                c += 1;
                            }
                        }
                        self.weights[k] = if c > 0 { s / c as f64 } else { 0.0 };
                    }
                }
                // The repair changed the lit set.
                self.lit.clear();
                self.lit.extend((0..n).filter(|&k| self.weights[k] > 0.0));
            }
        }
        // One pass over the lit taxels for their count, the force, its moment, the peak and
        // (3-axis pads) the shear sum.
        let (mut f_n, mut moment, mut shear, mut p0) =
            (0.0, Vector3::zeros(), Vector3::zeros(), 0.0_f64);
        let shears = if self.three_axis {
            reading.shear()
        } else {
            &[]
        };
        for &k in &self.lit {
            let (w, t) = (self.weights[k], &self.layout.taxels[k]);
            let wa = w * t.area;
            p0 = p0.max(w);
            f_n += wa;
            moment += t.position.coords * wa;
            if let Some(s) = shears.get(k)
                && s.iter().all(|v| v.is_finite())
            {
                shear += s * t.area;
            }
        }
        let lit = self.lit.len();
        let cop = (f_n > 0.0).then(|| (f_n, Point3::from(moment / f_n)));
        let Some((f_n, cop_pad)) = cop else {
            self.in_contact = false;
            self.c_rest = None;
            let frame = PadFrameEstimate::Unloaded;
            self.last = Some(frame);
            return frame.place(pad_pose);
        };
        self.in_contact = self.contact_flag(f_n);
        let normal_pad = pad_normal(&self.shape, &cop_pad);
        let proj = Matrix3::identity() - normal_pad * normal_pad.transpose();
        let f_t_pad = if !self.in_contact {
            self.c_rest = None;
            Vector3::zeros()
        } else if self.three_axis {
            proj * shear
        } else {
            let rest = *self.c_rest.get_or_insert(cop_pad);
            proj * ((cop_pad - rest) * self.shear_stiffness)
        };
        let ft = f_t_pad.norm();
        let (gamma, h) = if self.in_contact {
            (
                friction_margin(self.cfg.mu, f_n, ft),
                slip_indicator(self.cfg.mu, f_n, ft),
            )
        } else {
            (0.0, -1.0)
        };
        let frame = PadFrameEstimate::Loaded(ContactEstimate {
            in_contact: self.in_contact,
            f_n,
            cop: cop_pad,
            cop_pad,
            normal: normal_pad,
            f_t: f_t_pad,
            gamma,
            h,
            lit,
            slip: false,
            mu_seen: if self.in_contact && self.three_axis {
                edge_friction_with(&self.weights[..n], shears, p0, &self.lit, &mut self.trusted)
            } else {
                None
            },
            ratio_upper: if self.in_contact && f_n > 0.0 {
                ft / f_n
            } else {
                0.0
            },
        });
        self.last = Some(frame);
        frame.place(pad_pose)
    }

    /// The contact flag after a load of `f_n`, N, from the flag now (hysteresis).
    fn contact_flag(&self, f_n: f64) -> bool {
        if self.in_contact {
            f_n > self.cfg.contact_off
        } else {
            f_n >= self.cfg.contact_on
        }
    }

    /// [`Self::update`] with the same reading as the previous update (a sensor slower than
    /// the physics holds its reading between samples), bit for bit the same result at less
    /// cost: the pad-frame features are reused and only placed with the new pose, while
    /// the dead-taxel counts still advance. Falls back to a full update when the counts
    /// make a taxel dead at this update, when the contact flag would switch, and when there
    /// is no previous result (the first update, after a tare).
    pub fn update_repeat(
        &mut self,
        reading: &Reading,
        pad_pose: &Isometry3<f64>,
    ) -> ContactEstimate {
        let Some(frame) = self.last else {
            return self.update(reading, pad_pose);
        };
        if let PadFrameEstimate::Loaded(e) = &frame
            && self.contact_flag(e.f_n) != self.in_contact
        {
            return self.update(reading, pad_pose);
        }
        if self.cfg.dead_after > 0 {
            // The same reading counts the same taxels up (those the last update listed);
            // every other count is already 0.
            let after = self.cfg.dead_after;
            let newly_dead = self
                .counting
                .iter()
                .any(|&k| !self.dead[k] && self.zero_run[k] + 1 >= after);
            if newly_dead {
                return self.update(reading, pad_pose);
            }
            for &k in &self.counting {
                self.zero_run[k] += 1;
            }
        }
        frame.place(pad_pose)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::TaxelGrid;
    use crate::tactile::Taxel;

    #[test]
    fn problem_4_friction_margin_and_slip_indicator() {
        // F_n = 5 N, |f_t| = 2 N, mu = 0.5 -> gamma = 0.5 N, h = -0.2: inside the cone.
        assert!((friction_margin(0.5, 5.0, 2.0) - 0.5).abs() < 1e-15);
        assert!((slip_indicator(0.5, 5.0, 2.0) + 0.2).abs() < 1e-15);
        assert_eq!(slip_indicator(0.5, 0.0, 0.0), -1.0);
        assert!(slip_indicator(0.5, 0.0, 1.0) > 0.0);
    }

    #[test]
    fn problem_1_centre_of_pressure_minimises_the_weighted_squared_distance() {
        let layout = TaxelLayout::new(
            &PadShape::SphereCap {
                radius: 0.012,
                half_angle: 0.6,
            },
            &TaxelGrid::default(),
        );
        // Arbitrary non-negative weights.
        let w: Vec<f64> = (0..64).map(|k| ((k * 37 % 11) as f64).powi(2)).collect();
        let (f, c) = centre_of_pressure(&w, &layout).unwrap();
        let e = |p: &Point3<f64>| -> f64 {
            w.iter()
                .zip(&layout.taxels)
                .map(|(w, t): (&f64, &Taxel)| w * t.area * (p - t.position).norm_squared())
                .sum()
        };
        // Gradient 2 (F p - sum w a p_k) vanishes at c, by central differences.
        let h = 1e-7;
        for axis in 0..3 {
            let mut d = Vector3::zeros();
            d[axis] = h;
            let g = (e(&(c + d)) - e(&(c - d))) / (2.0 * h);
            assert!(g.abs() < 1e-9 * f, "gradient along {axis}: {g}");
        }
        // And any other point is worse.
        for dp in [Vector3::new(1e-3, 0.0, 0.0), Vector3::new(0.0, -2e-3, 1e-3)] {
            assert!(e(&(c + dp)) > e(&c));
        }
        assert!(centre_of_pressure(&vec![0.0; 64], &layout).is_none());
    }
}

/// Every pad's estimator plus the kinematics that place the pads: from measured joint
/// angles and sensor readings to contact estimates in the palm frame. Allocation-free per
/// update.
#[derive(Clone, Debug)]
pub struct Perception {
    kin: crate::model::Kinematics,
    pads: Vec<(usize, Isometry3<f64>)>,
    estimators: Vec<PadEstimator>,
    poses: crate::model::LinkPoses,
    out: Vec<ContactEstimate>,
}

impl Perception {
    /// For `hand` and its pads (as the tactile layer describes them).
    pub fn new(
        hand: &crate::model::HandModel,
        pads: &[PadGeometry],
        cfg: &EstimatorConfig,
    ) -> Self {
        Perception {
            kin: crate::model::Kinematics::new(hand),
            pads: pads.iter().map(|p| (p.body, p.pose_in_body)).collect(),
            estimators: pads.iter().map(|p| PadEstimator::new(p, cfg)).collect(),
            poses: Default::default(),
            out: vec![ContactEstimate::default(); pads.len()],
        }
    }

    /// Updates every pad from the measured joint angles `q` and the readings.
    pub fn update(&mut self, q: &[f64], readings: &[Reading]) -> &[ContactEstimate] {
        self.update_pads(q, readings, |_| true)
    }

    /// [`Self::update`] where pad `i`'s reading is the one of the previous update unless
    /// `written[i]` ([`crate::tactile::TactileSystem::written`]): those pads reuse their
    /// pad-frame features ([`PadEstimator::update_repeat`]). The same estimates, bit for
    /// bit.
    pub fn update_kept(
        &mut self,
        q: &[f64],
        readings: &[Reading],
        written: &[bool],
    ) -> &[ContactEstimate] {
        self.update_pads(q, readings, |i| written[i])
    }

    /// Places the pads from `q` and updates pad `i` in full when `fresh(i)`, else as a
    /// repeat of its previous reading.
    fn update_pads(
        &mut self,
        q: &[f64],
        readings: &[Reading],
        fresh: impl Fn(usize) -> bool,
    ) -> &[ContactEstimate] {
        self.kin.forward(q, &mut self.poses);
        for (i, ((body, local), est)) in self.pads.iter().zip(&mut self.estimators).enumerate() {
            let pose = self.poses.bodies[*body] * local;
            self.out[i] = if fresh(i) {
                est.update(&readings[i], &pose)
            } else {
                est.update_repeat(&readings[i], &pose)
            };
        }
        &self.out
    }

    /// Tares every pad (see [`PadEstimator::tare`]).
    pub fn tare(&mut self) {
        self.estimators.iter_mut().for_each(PadEstimator::tare);
    }

    /// The latest estimates.
    pub fn estimates(&self) -> &[ContactEstimate] {
        &self.out
    }

    /// The estimator of pad `i`.
    pub fn estimator(&self, i: usize) -> &PadEstimator {
        &self.estimators[i]
    }
}

#[cfg(test)]
mod hysteresis_tests {
    use super::*;
    use crate::model::TaxelGrid;

    #[test]
    fn the_contact_flag_switches_on_and_off_at_different_forces() {
        let shape = PadShape::Flat { size: [0.01, 0.01] };
        let grid = TaxelGrid {
            rows: 2,
            cols: 2,
            ..Default::default()
        };
        let pad = PadGeometry::standalone("p", shape, grid);
        let cfg = EstimatorConfig {
            contact_on: 0.05,
            contact_off: 0.02,
            dead_after: 0,
            ..Default::default()
        };
        let mut est = PadEstimator::new(&pad, &cfg);
        let area = 0.01 * 0.01;
        // Uniform pressure giving force f.
        let mut at = |f: f64| {
            est.update(
                &Reading::from_recorded(vec![f / area; 4], vec![]),
                &Isometry3::identity(),
            )
            .in_contact
        };
        let seq = [0.03, 0.06, 0.03, 0.021, 0.019, 0.03, 0.05];
        let flags: Vec<bool> = seq.iter().map(|f| at(*f)).collect();
        assert_eq!(flags, [false, true, true, true, false, false, true]);
    }
}

#[cfg(test)]
mod repeat_tests {
    use super::*;
    use crate::model::TaxelGrid;
    use nalgebra::{Translation3, UnitQuaternion};

    /// The estimate's fields as bits, so that the comparison is exact (NaN included).
    fn bits(e: &ContactEstimate) -> Vec<u64> {
        let mut v = vec![e.in_contact as u64, e.lit as u64, e.slip as u64];
        v.extend(
            [
                e.f_n,
                e.gamma,
                e.h,
                e.ratio_upper,
                e.mu_seen.unwrap_or(-7.0),
            ]
            .iter()
            .chain(e.cop.coords.iter())
            .chain(e.cop_pad.coords.iter())
            .chain(e.normal.iter())
            .chain(e.f_t.iter())
            .map(|x| x.to_bits()),
        );
        v.push(e.mu_seen.is_some() as u64);
        v
    }

    /// A 4 × 4 pad's reading number `r`: a moving blob whose force grows and falls, with
    /// an unloaded reading now and then, and taxel 5 reading exactly 0 amid lit neighbours
    /// from reading 6 on (a dead taxel, found after `dead_after` updates).
    fn reading(r: usize, three_axis: bool) -> Reading {
        let n = 16;
        if r % 9 == 4 {
            return Reading::from_recorded(vec![0.0; n], vec![Vector3::zeros(); n]);
        }
        let load = 0.5 + 0.5 * (r as f64 * 0.7).sin();
        let (ci, cj) = (1.0 + (r % 3) as f64 * 0.5, 1.5 + (r as f64 * 0.3).cos());
        let mut p = vec![0.0; n];
        let mut t = vec![Vector3::zeros(); n];
        for k in 0..n {
            let (i, j) = ((k / 4) as f64, (k % 4) as f64);
            let d2 = (i - ci).powi(2) + (j - cj).powi(2);
            p[k] = load * 4e4 * (-d2 / 3.0).exp();
            if three_axis {
                t[k] = Vector3::new(0.3 * p[k], -0.1 * p[k] * load, 0.0);
            }
        }
        if r >= 6 {
            p[5] = 0.0;
            t[5] = Vector3::zeros();
        }
        Reading::from_recorded(p, if three_axis { t } else { vec![] })
    }

    #[test]
    fn a_repeated_reading_gives_the_estimate_of_a_full_update_bit_for_bit() {
        // The third case is a config that validation refuses (contact_on below
        // contact_off): with a load between the two the flag flips at every update, so a
        // repeat must fall back to a full update.
        for (three_axis, on, off) in [(false, 0.3, 0.1), (true, 0.3, 0.1), (true, 0.1, 0.3)] {
            let grid = TaxelGrid {
                rows: 4,
                cols: 4,
                three_axis,
                ..Default::default()
            };
            let shape = PadShape::SphereCap {
                radius: 0.012,
                half_angle: 0.6,
            };
            let pad = PadGeometry::standalone("p", shape, grid);
            // Hysteresis wide enough that the blob's force crosses it both ways, and a
            // dead taxel found in the middle of a reading's hold (holds of 7 updates).
            let cfg = EstimatorConfig {
                contact_on: on,
                contact_off: off,
                dead_after: 10,
                ..Default::default()
            };
            let (mut full, mut kept) =
                (PadEstimator::new(&pad, &cfg), PadEstimator::new(&pad, &cfg));
            let (mut repeats, mut switches, mut was) = (0, 0, false);
            for step in 0..7 * 40 {
                let (r, written) = (step / 7, step % 7 == 0);
                if step == 7 * 20 + 3 {
                    full.tare();
                    kept.tare();
                }
                let reading = reading(r, three_axis);
                let pose = Isometry3::from_parts(
                    Translation3::new(0.01 * step as f64, -0.002, 0.05),
                    UnitQuaternion::from_euler_angles(0.01 * step as f64, 0.3, -0.2),
                );
                let a = full.update(&reading, &pose);
                let b = if written {
                    kept.update(&reading, &pose)
                } else {
                    repeats += 1;
                    kept.update_repeat(&reading, &pose)
                };
                assert_eq!(bits(&a), bits(&b), "three_axis {three_axis}, step {step}");
                assert_eq!(full.dead_taxels(), kept.dead_taxels(), "step {step}");
                switches += (a.in_contact != was) as usize;
                was = a.in_contact;
            }
            // What the sequence exercised: repeats, the flag switching both ways, the
            // dead taxel found.
            assert!(repeats > 200);
            assert!(switches >= 4, "{switches} switches");
            assert_eq!(kept.dead_taxels(), vec![5]);
        }
    }
}

#[cfg(test)]
mod edge_friction_tests {
    use super::edge_friction;
    use crate::tactile::{Taxel, partial_slip_traction};
    use nalgebra::{Point3, Vector3};

    /// A Hertzian map on an 8 × 8 grid of 1.5 mm cells (a fingertip pad's resolution).
    fn map() -> (Vec<f64>, Vec<Taxel>) {
        let (mut p, mut t) = (Vec::new(), Vec::new());
        for i in 0..8 {
            for j in 0..8 {
                let (x, y) = ((i as f64 - 3.5) * 1.5e-3, (j as f64 - 3.5) * 1.5e-3);
                let r2 = (x * x + y * y) / (5.5e-3_f64).powi(2);
                p.push(8e4 * (1.0 - r2).max(0.0).sqrt());
                t.push(Taxel {
                    position: Point3::new(x, y, 0.0),
                    normal: Vector3::z(),
                    area: 2.25e-6,
                });
            }
        }
        (p, t)
    }

    #[test]
    fn the_slipping_annulus_reads_the_friction_and_full_stick_reads_nothing() {
        let (p, t) = map();
        let f_n: f64 = p.iter().zip(&t).map(|(p, t)| p * t.area).sum();
        let mut tau = Vec::new();
        for mu in [0.4, 0.8, 1.2] {
            // 70% of the capacity: the annulus covers the rings at 27%, 62% and 73% of the
            // peak pressure (at 50% it covers only the 27% ring on this coarse grid, and
            // one ring is not a plateau across pressures).
            partial_slip_traction(&p, &t, mu, 0.7 * mu * f_n, &mut tau, &mut Vec::new());
            let shear: Vec<_> = tau.iter().map(|v| Vector3::new(*v, 0.0, 0.0)).collect();
            let seen = edge_friction(&p, &shear).expect("an annulus in view");
            assert!((seen - mu).abs() < 0.01 * mu, "mu {mu}: seen {seen}");
            // 2% of it: the annulus lies in the edge taxels only, too light to trust.
            partial_slip_traction(&p, &t, mu, 0.02 * mu * f_n, &mut tau, &mut Vec::new());
            let shear: Vec<_> = tau.iter().map(|v| Vector3::new(*v, 0.0, 0.0)).collect();
            assert_eq!(edge_friction(&p, &shear), None, "mu {mu} at 2% of capacity");
        }
        // Shear in proportion to pressure, as at gross slip (every taxel at its limit): the
        // plateau spans every pressure and reads that ratio.
        let shear: Vec<_> = p.iter().map(|v| Vector3::new(0.3 * v, 0.0, 0.0)).collect();
        assert!((edge_friction(&p, &shear).unwrap() - 0.3).abs() < 1e-9);
    }
}

#[cfg(test)]
mod reference_tests {
    //! The estimator against the one it replaced (a full scan of every taxel for the
    //! dead-taxel counts, the force and the edge friction; `e6ea7af`..`7b824e1`), kept here
    //! verbatim as the reference: the same estimates and dead taxels, bit for bit.
    use super::*;
    use crate::model::TaxelGrid;
    use crate::tactile::TaxelLayout;
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::{RngExt, SeedableRng};

    fn old_edge_friction(pressure: &[f64], shear: &[Vector3<f64>]) -> Option<f64> {
        let p0 = pressure.iter().copied().fold(0.0, f64::max);
        if p0 <= 0.0 || shear.len() != pressure.len() {
            return None;
        }
        let floor = EDGE_MIN_PRESSURE * p0;
        let ratio = |k: usize| shear[k].norm() / pressure[k];
        let trusted = || (0..pressure.len()).filter(|&k| pressure[k] >= floor);
        let top = trusted().map(ratio).fold(0.0, f64::max);
        if top <= 0.0 {
            return None;
        }
        let (mut n, mut sum, mut lo, mut hi) = (0, 0.0, f64::INFINITY, 0.0_f64);
        for k in trusted() {
            let r = ratio(k);
            if r >= (1.0 - EDGE_PLATEAU) * top {
                n += 1;
                sum += r;
                lo = lo.min(pressure[k]);
                hi = hi.max(pressure[k]);
            }
        }
        (n >= 3 && hi >= EDGE_SPREAD * lo).then(|| sum / n as f64)
    }

    struct Old {
        cfg: EstimatorConfig,
        layout: TaxelLayout,
        shape: PadShape,
        three_axis: bool,
        shear_stiffness: f64,
        in_contact: bool,
        c_rest: Option<Point3<f64>>,
        zero_run: Vec<u32>,
        dead: Vec<bool>,
        weights: Vec<f64>,
        lit_neighbours: Vec<u8>,
    }

    impl Old {
        fn new(pad: &PadGeometry, cfg: &EstimatorConfig) -> Self {
            let n = pad.layout.len();
            Old {
                cfg: cfg.clone(),
                layout: pad.layout.clone(),
                shape: pad.shape.clone(),
                three_axis: pad.grid.three_axis,
                shear_stiffness: pad.grid.shear_stiffness,
                in_contact: false,
                c_rest: None,
                zero_run: vec![0; n],
                dead: vec![false; n],
                weights: vec![0.0; n],
                lit_neighbours: vec![0; n],
            }
        }

        fn dead_taxels(&self) -> Vec<usize> {
            (0..self.dead.len()).filter(|k| self.dead[*k]).collect()
        }

        fn contact_flag(&self, f_n: f64) -> bool {
            if self.in_contact {
                f_n > self.cfg.contact_off
            } else {
                f_n >= self.cfg.contact_on
            }
        }

        fn update(&mut self, reading: &Reading, pad_pose: &Isometry3<f64>) -> ContactEstimate {
            let p = reading.pressure();
            let n = self.layout.len().min(p.len());
            let (rows, cols) = (self.layout.rows, self.layout.cols);
            let thr = self.cfg.pressure_threshold;
            let clean = |v: f64| if v.is_finite() && v > thr { v } else { 0.0 };
            // Dead-taxel detection and repair.
            for k in 0..n {
                self.weights[k] = clean(p[k]);
            }
            if self.cfg.dead_after > 0 {
                // Lit 4-neighbours per taxel, counted from the (few) lit taxels.
                self.lit_neighbours.fill(0);
                for i in 0..rows {
                    for j in 0..cols {
                        let k = i * cols + j;
                        if k >= n {
                            break;
                        }
                        if self.weights[k] > 0.0 {
                            let nb = &mut self.lit_neighbours;
                            if i > 0 {
                                nb[k - cols] += 1;
                            }
                            if i + 1 < rows && k + cols < n {
                                nb[k + cols] += 1;
                            }
                            if j > 0 {
                                nb[k - 1] += 1;
                            }
                            if j + 1 < cols && k + 1 < n {
                                nb[k + 1] += 1;
                            }
                        }
                    }
                }
                // A taxel reading exactly 0 amid at least 3 lit neighbours counts up; any other
                // reading resets its count (the counts of dead taxels no longer matter).
                let mut any_dead = false;
                let after = self.cfg.dead_after;
                for (((run, dead), nb), v) in self.zero_run[..n]
                    .iter_mut()
                    .zip(&mut self.dead[..n])
                    .zip(&self.lit_neighbours[..n])
                    .zip(&p[..n])
                {
                    *run = if *v == 0.0 && *nb >= 3 { *run + 1 } else { 0 };
                    *dead |= *run >= after;
                    any_dead |= *dead;
                }
                if any_dead {
                    for k in 0..n {
                        if self.dead[k] {
                            let (i, j) = (k / cols, k % cols);
                            let (mut s, mut c) = (0.0, 0);
                            for (ok, m) in [
                                (i > 0, k.wrapping_sub(cols)),
                                (i + 1 < rows, k + cols),
                                (j > 0, k.wrapping_sub(1)),
                                (j + 1 < cols, k + 1),
                            ] {
                                if ok && m < n && !self.dead[m] {
                                    s += self.weights[m];
                                    c += 1;
                                }
                            }
                            self.weights[k] = if c > 0 { s / c as f64 } else { 0.0 };
                        }
                    }
                }
            }
            // One pass for the lit count, the force, its moment and (3-axis pads) the shear sum.
            let (mut lit, mut f_n, mut moment, mut shear) =
                (0, 0.0, Vector3::zeros(), Vector3::zeros());
            let shears = if self.three_axis {
                reading.shear()
            } else {
                &[]
            };
            for (k, (w, t)) in self.weights[..n]
                .iter()
                .zip(&self.layout.taxels)
                .enumerate()
            {
                if *w > 0.0 {
                    let wa = w * t.area;
                    lit += 1;
                    f_n += wa;
                    moment += t.position.coords * wa;
                    if let Some(s) = shears.get(k)
                        && s.iter().all(|v| v.is_finite())
                    {
                        shear += s * t.area;
                    }
                }
            }
            let cop = (f_n > 0.0).then(|| (f_n, Point3::from(moment / f_n)));
            let Some((f_n, cop_pad)) = cop else {
                self.in_contact = false;
                self.c_rest = None;
                let frame = PadFrameEstimate::Unloaded;
                return frame.place(pad_pose);
            };
            self.in_contact = self.contact_flag(f_n);
            let normal_pad = pad_normal(&self.shape, &cop_pad);
            let proj = Matrix3::identity() - normal_pad * normal_pad.transpose();
            let f_t_pad = if !self.in_contact {
                self.c_rest = None;
                Vector3::zeros()
            } else if self.three_axis {
                proj * shear
            } else {
                let rest = *self.c_rest.get_or_insert(cop_pad);
                proj * ((cop_pad - rest) * self.shear_stiffness)
            };
            let ft = f_t_pad.norm();
            let (gamma, h) = if self.in_contact {
                (
                    friction_margin(self.cfg.mu, f_n, ft),
                    slip_indicator(self.cfg.mu, f_n, ft),
                )
            } else {
                (0.0, -1.0)
            };
            let frame = PadFrameEstimate::Loaded(ContactEstimate {
                in_contact: self.in_contact,
                f_n,
                cop: cop_pad,
                cop_pad,
                normal: normal_pad,
                f_t: f_t_pad,
                gamma,
                h,
                lit,
                slip: false,
                mu_seen: if self.in_contact && self.three_axis {
                    old_edge_friction(&self.weights[..n], shears)
                } else {
                    None
                },
                ratio_upper: if self.in_contact && f_n > 0.0 {
                    ft / f_n
                } else {
                    0.0
                },
            });
            frame.place(pad_pose)
        }
    }

    fn bits(e: &ContactEstimate) -> Vec<u64> {
        let mut v = vec![
            e.in_contact as u64,
            e.lit as u64,
            e.mu_seen.is_some() as u64,
        ];
        v.extend(
            [
                e.f_n,
                e.gamma,
                e.h,
                e.ratio_upper,
                e.mu_seen.unwrap_or(-7.0),
            ]
            .iter()
            .chain(e.cop.coords.iter())
            .chain(e.cop_pad.coords.iter())
            .chain(e.normal.iter())
            .chain(e.f_t.iter())
            .map(|x| x.to_bits()),
        );
        v
    }

    /// Random sparse blobs on grids of several shapes, with taxels reading exactly 0 amid
    /// lit ones (which die after `dead_after` readings), non-finite values, a threshold,
    /// readings shorter than the grid, shear in and out of proportion to the pressure,
    /// unloaded readings and tares.
    #[test]
    fn the_lit_taxel_estimator_matches_the_full_scan_bit_for_bit() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(16);
        let (mut died, mut seen, mut loaded) = (0, 0, 0);
        for case in 0..48 {
            let (rows, cols) = [(8, 8), (4, 4), (3, 5), (6, 2), (1, 7)][case % 5];
            let three_axis = case % 2 == 0;
            let grid = TaxelGrid {
                rows,
                cols,
                three_axis,
                ..Default::default()
            };
            let shape = match case % 3 {
                0 => PadShape::SphereCap {
                    radius: 0.012,
                    half_angle: 0.6,
                },
                1 => PadShape::Flat {
                    size: [0.01, 0.012],
                },
                _ => PadShape::CylinderPatch {
                    radius: 0.01,
                    length: 0.02,
                    half_angle: 0.7,
                },
            };
            let pad = PadGeometry::standalone("p", shape, grid);
            let cfg = EstimatorConfig {
                dead_after: [0, 3, 25][case % 3],
                pressure_threshold: if case % 4 == 3 { 500.0 } else { 0.0 },
                ..Default::default()
            };
            let (mut new, mut old) = (PadEstimator::new(&pad, &cfg), Old::new(&pad, &cfg));
            let full = rows * cols;
            let len = if case % 7 == 6 { full - 2 } else { full };
            // A blob that wanders about a centre, with a taxel there and one anywhere that
            // read 0 whatever the load (dead in the hardware).
            let (ci0, cj0) = (rng.random_range(0..rows), rng.random_range(0..cols));
            let holes = [ci0 * cols + cj0, rng.random_range(0..full)];
            for step in 0..60 {
                let mut p = vec![0.0; len];
                let mut t = vec![Vector3::zeros(); if three_axis { len } else { 0 }];
                if step % 11 != 5 {
                    let (ci, cj) = if step % 4 == 0 {
                        (
                            rng.random_range(0.0..rows as f64),
                            rng.random_range(0.0..cols as f64),
                        )
                    } else {
                        (
                            ci0 as f64 + rng.random_range(-0.3..0.3),
                            cj0 as f64 + rng.random_range(-0.3..0.3),
                        )
                    };
                    let (r2, load) = (rng.random_range(0.5..6.0), rng.random_range(0.0..5e4));
                    let ratio = rng.random_range(0.0..1.2);
                    for k in 0..len {
                        let (i, j) = ((k / cols) as f64, (k % cols) as f64);
                        let d2 = (i - ci).powi(2) + (j - cj).powi(2);
                        p[k] = (load * (1.0 - d2 / r2)).max(0.0);
                        if three_axis {
                            let s = if step % 3 == 0 {
                                ratio
                            } else {
                                ratio * d2 / r2
                            };
                            t[k] = Vector3::new(s * p[k], -0.3 * s * p[k], 0.0);
                        }
                    }
                    for &h in &holes {
                        if h < len {
                            p[h] = 0.0;
                        }
                    }
                    if step % 13 == 7 {
                        let k = rng.random_range(0..len);
                        p[k] = [f64::NAN, f64::INFINITY, -3.0][step % 3];
                        if three_axis {
                            t[k].x = [f64::NAN, 1.0, f64::INFINITY][step % 3];
                        }
                    }
                }
                if step == 40 {
                    new.tare();
                    old.c_rest = None;
                }
                let reading = Reading::from_recorded(p, t);
                let pose = Isometry3::from_parts(
                    Translation3::new(0.01 * step as f64, -0.002, 0.05),
                    UnitQuaternion::from_euler_angles(0.01 * step as f64, 0.3, -0.2),
                );
                let (a, b) = (new.update(&reading, &pose), old.update(&reading, &pose));
                assert_eq!(bits(&a), bits(&b), "case {case}, step {step}");
                assert_eq!(
                    new.dead_taxels(),
                    old.dead_taxels(),
                    "case {case}, step {step}"
                );
                seen += a.mu_seen.is_some() as usize;
                loaded += (a.f_n > 0.0) as usize;
            }
            died += new.dead_taxels().len();
        }
        // What the cases exercised: dead taxels found and repaired, edge friction seen.
        assert!(died >= 6, "{died} dead");
        assert!(seen >= 100, "{seen} edge readings");
        assert!(loaded >= 2000, "{loaded} loaded");
    }
}
