//! Statistics of a study: binomial intervals, the exact McNemar test, quantiles.

use serde::Serialize;

/// z for a two-sided 95% interval.
pub const Z95: f64 = 1.959_963_984_540_054;

/// Wilson score interval for `k` successes in `n` trials at `z` (95%: [`Z95`]);
/// `(0, 1)` when `n = 0`.
pub fn wilson(k: u64, n: u64, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// ln n!, by summation (exact to rounding; studies have at most millions of trials).
fn ln_factorial(n: u64) -> f64 {
    (2..=n).map(|k| (k as f64).ln()).sum()
}

/// Exact (binomial) two-sided McNemar test on the discordant pairs: `b` trials where only
/// the first controller succeeded, `c` where only the second did. Returns the p-value,
/// `min(1, 2 P(X <= min(b, c)))` with X ~ Binomial(b + c, 1/2); 1 when there are no
/// discordant pairs.
pub fn mcnemar_exact(b: u64, c: u64) -> f64 {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    let m = b.min(c);
    let ln_n = ln_factorial(n);
    let ln2n = n as f64 * std::f64::consts::LN_2;
    // ln C(n, k) incrementally: C(n, k+1) = C(n, k) (n − k) / (k + 1).
    let mut ln_c = 0.0;
    let mut terms = Vec::with_capacity(m as usize + 1);
    for k in 0..=m {
        if k > 0 {
            ln_c += ((n - k + 1) as f64).ln() - (k as f64).ln();
        }
        terms.push(ln_c - ln2n);
    }
    debug_assert!(
        (ln_c - (ln_n - ln_factorial(m) - ln_factorial(n - m))).abs() < 1e-6 * ln_n.max(1.0)
    );
    let top = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let tail = top.exp() * terms.iter().map(|t| (t - top).exp()).sum::<f64>();
    (2.0 * tail).min(1.0)
}

/// Quantile `q` in [0, 1] of sorted values, linear between order statistics (R's type 7);
/// NaN for an empty slice.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * q.clamp(0.0, 1.0);
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// A distribution summarised: count, mean and quantiles.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Spread {
    /// Values summarised.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// 5th percentile.
    pub p05: f64,
    /// First quartile.
    pub p25: f64,
    /// Median.
    pub median: f64,
    /// Third quartile.
    pub p75: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest.
    pub max: f64,
}

impl Spread {
    /// Summarises the finite values of `xs` (`None` when there are none).
    pub fn of(xs: impl IntoIterator<Item = f64>) -> Option<Spread> {
        let mut v: Vec<f64> = xs.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        Some(Spread {
            n: v.len(),
            mean: v.iter().sum::<f64>() / v.len() as f64,
            p05: quantile(&v, 0.05),
            p25: quantile(&v, 0.25),
            median: quantile(&v, 0.5),
            p75: quantile(&v, 0.75),
            p95: quantile(&v, 0.95),
            max: v[v.len() - 1],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Published Wilson intervals (Newcombe 1998, table I: 81/263 → 0.2553–0.3662; 15/148
    /// → 0.0624–0.1605; 0/20 → 0–0.1611; 1/29 → 0.0061–0.1718).
    #[test]
    fn wilson_matches_published_intervals() {
        for (k, n, lo, hi) in [
            (81, 263, 0.2553, 0.3662),
            (15, 148, 0.0624, 0.1605),
            (0, 20, 0.0, 0.1611),
            (1, 29, 0.0061, 0.1718),
        ] {
            let (a, b) = wilson(k, n, Z95);
            assert!(
                (a - lo).abs() < 1e-4 && (b - hi).abs() < 1e-4,
                "{k}/{n}: {a} {b}"
            );
        }
        assert_eq!(wilson(0, 0, Z95), (0.0, 1.0));
    }

    /// Against direct summation of exact binomial coefficients in integers.
    #[test]
    fn mcnemar_matches_integer_binomial_sums() {
        fn direct(b: u64, c: u64) -> f64 {
            let n = b + c;
            let mut coef: u128 = 1;
            let mut tail: u128 = 0;
            for k in 0..=b.min(c) {
                if k > 0 {
                    coef = coef * (n - k + 1) as u128 / k as u128;
                }
                tail += coef;
            }
            (2.0 * tail as f64 / 2f64.powi(n as i32)).min(1.0)
        }
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        assert!((mcnemar_exact(1, 6) - 0.125).abs() < 1e-12);
        for (b, c) in [(0, 5), (3, 3), (2, 9), (10, 30), (40, 61), (0, 100)] {
            let (x, y) = (mcnemar_exact(b, c), direct(b, c));
            assert!((x - y).abs() <= 1e-9 * y.max(1e-300), "{b},{c}: {x} vs {y}");
            assert_eq!(mcnemar_exact(b, c), mcnemar_exact(c, b));
        }
        // Far past the range of f64 binomial coefficients: still finite and tiny.
        let p = mcnemar_exact(0, 1000);
        assert!((p / 2f64.powi(-999) - 1.0).abs() < 1e-9, "{p}");
        assert!((mcnemar_exact(1000, 1000) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn quantiles_interpolate_like_r_type_7() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 4.0);
        assert_eq!(quantile(&v, 0.5), 2.5);
        // R: quantile(1:4, 0.1) = 1.3
        assert!((quantile(&v, 0.1) - 1.3).abs() < 1e-12);
        let s = Spread::of([3.0, f64::NAN, 1.0, 2.0]).unwrap();
        assert_eq!((s.n, s.median, s.max, s.mean), (3, 2.0, 3.0, 2.0));
        assert!(Spread::of([f64::NAN]).is_none());
    }
}
