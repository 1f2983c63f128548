//! The estimates of a control period, averaged.

use crate::estimate::ContactEstimate;
use nalgebra::Vector3;

/// The `q` quantile of `v` (sorted in place; the sample at rank ⌈q·len⌉, 0 when empty).
fn upper_quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_unstable_by(f64::total_cmp);
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[k - 1]
}

/// Running mean of estimates over a control period.
#[derive(Clone, Debug, Default)]
pub(super) struct Accum {
    n: usize,
    contact: usize,
    f_n: f64,
    cop: Vector3<f64>,
    cop_pad: Vector3<f64>,
    normal: Vector3<f64>,
    f_t: Vector3<f64>,
    lit: usize,
    mu_seen: f64,
    mu_seen_n: usize,
    /// Per-sample `|f_t| / F_n` of the samples in contact (capacity kept across periods).
    ratios: Vec<f64>,
}

impl Accum {
    pub(super) fn add(&mut self, e: &ContactEstimate) {
        self.n += 1;
        if e.in_contact {
            self.contact += 1;
            self.f_n += e.f_n;
            self.cop += e.cop.coords;
            self.cop_pad += e.cop_pad.coords;
            self.normal += e.normal;
            self.f_t += e.f_t;
            self.lit += e.lit;
            self.ratios.push(e.ratio_upper);
            if let Some(m) = e.mu_seen {
                self.mu_seen += m;
                self.mu_seen_n += 1;
            }
        }
    }

    /// The mean over the samples in contact (in contact if most samples were), with γ and h
    /// recomputed from the means at friction `mu`; and reset.
    pub(super) fn take(&mut self, mu: f64) -> ContactEstimate {
        let mut out = ContactEstimate::default();
        if self.contact * 2 > self.n && self.contact > 0 {
            let k = self.contact as f64;
            let f_n = self.f_n / k;
            let f_t = self.f_t / k;
            out = ContactEstimate {
                in_contact: true,
                f_n,
                cop: nalgebra::Point3::from(self.cop / k),
                cop_pad: nalgebra::Point3::from(self.cop_pad / k),
                normal: (self.normal / k)
                    .try_normalize(1e-12)
                    .unwrap_or(Vector3::z()),
                f_t,
                gamma: crate::estimate::friction_margin(mu, f_n, f_t.norm()),
                h: crate::estimate::slip_indicator(mu, f_n, f_t.norm()),
                lit: self.lit / self.contact,
                slip: false,
                // Seen in most of the period's samples in contact.
                mu_seen: (self.mu_seen_n * 2 > self.contact)
                    .then(|| self.mu_seen / self.mu_seen_n as f64),
                ratio_upper: upper_quantile(&mut self.ratios, 0.8),
            };
        }
        let mut ratios = std::mem::take(&mut self.ratios);
        ratios.clear();
        *self = Accum {
            ratios,
            ..Accum::default()
        };
        out
    }
}
