//! Value parsers shared by the commands' flags: each checks its range and says what it
//! expected, so a bad value is a one-line error naming the flag (clap adds the flag).

use tactile_grasp::validate::limits;

/// A flag value out of its range: what was expected and what was given (clap adds the
/// flag).
#[derive(Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct BadValue(String);

impl BadValue {
    /// A bad value, with what was expected.
    pub fn new(message: String) -> Self {
        BadValue(message)
    }
}

/// A seed: any unsigned 64-bit integer (`-1` is refused with its range, not taken for a
/// flag: give the flag `allow_hyphen_values`).
pub fn seed(s: &str) -> Result<u64, BadValue> {
    s.trim().parse().map_err(|_| {
        BadValue(format!(
            "expected an integer in 0..={}, got '{s}'",
            u64::MAX
        ))
    })
}

fn real(s: &str, lo: f64, hi: f64, open_lo: bool, unit: &str) -> Result<f64, BadValue> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| BadValue(format!("expected a number, got '{s}'")))?;
    let ok = v.is_finite() && v <= hi && if open_lo { v > lo } else { v >= lo };
    if ok {
        Ok(v)
    } else {
        Err(BadValue(format!(
            "expected a value in {}{lo}, {hi}] {unit}, got {v}",
            if open_lo { "(" } else { "[" }
        )))
    }
}

fn int(s: &str, lo: u64, hi: u64) -> Result<u64, BadValue> {
    let v: u64 = s
        .trim()
        .parse()
        .map_err(|_| BadValue(format!("expected an integer in {lo}..={hi}, got '{s}'")))?;
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(BadValue(format!(
            "expected an integer in {lo}..={hi}, got {v}"
        )))
    }
}

/// An integer in `lo..=hi`.
pub fn count(s: &str, lo: u64, hi: u64) -> Result<usize, BadValue> {
    int(s, lo, hi).map(|v| v as usize)
}

/// Worker threads: 1..=256.
pub fn jobs(s: &str) -> Result<usize, BadValue> {
    int(s, 1, tactile_grasp::montecarlo::MAX_JOBS as u64).map(|v| v as usize)
}

/// Monte Carlo trials: 1..=10⁷.
pub fn trials(s: &str) -> Result<u64, BadValue> {
    int(s, 1, tactile_grasp::montecarlo::MAX_TRIALS)
}

/// Solver or PGS iterations: 1..=`limits::ITERATIONS`.
pub fn iterations(s: &str) -> Result<usize, BadValue> {
    int(s, 1, limits::ITERATIONS as u64).map(|v| v as usize)
}

/// A payload: [0, 10] kg.
pub fn payload(s: &str) -> Result<f64, BadValue> {
    real(s, 0.0, 10.0, false, "kg")
}

/// An object mass: (0, `limits::MASS`] kg.
pub fn mass(s: &str) -> Result<f64, BadValue> {
    real(s, 0.0, limits::MASS, true, "kg")
}

/// A friction coefficient: [0, `limits::FRICTION`].
pub fn friction(s: &str) -> Result<f64, BadValue> {
    real(s, 0.0, limits::FRICTION, false, "")
}

/// A main-phase duration for `compare`: (0.2, 600] s (the payload comes at 0.2 s).
pub fn compare_duration(s: &str) -> Result<f64, BadValue> {
    real(s, 0.2, 600.0, true, "s")
}

/// A holding time: (0, 3600] s.
pub fn hold_time(s: &str) -> Result<f64, BadValue> {
    real(s, 0.0, 3600.0, true, "s")
}

/// A physics time step: `limits::DT` s.
pub fn dt(s: &str) -> Result<f64, BadValue> {
    real(s, limits::DT.0, limits::DT.1, false, "s")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_outside_their_ranges_are_refused_with_the_range() {
        assert_eq!(seed("18446744073709551615"), Ok(u64::MAX));
        assert!(
            seed("-1")
                .unwrap_err()
                .0
                .contains("0..=18446744073709551615")
        );
        assert!(jobs("0").is_err());
        assert_eq!(jobs("256"), Ok(256));
        assert!(jobs("257").is_err());
        assert!(payload("nan").is_err());
        assert!(payload("-0.1").is_err());
        assert_eq!(payload("0"), Ok(0.0));
        assert!(mass("0").is_err());
        assert!(mass("1e30").is_err());
        assert!(dt("1e-9").is_err());
        assert!(iterations("1000").is_err());
    }
}
