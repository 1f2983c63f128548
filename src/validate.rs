//! Validation shared by every configuration: one error type naming the key, what was
//! expected and what was found, the range checks every `validate()` uses, and the plausible
//! range of each physical quantity.
//!
//! A [`FieldError`]'s key is relative to the configuration that raised it (`cone_margin`);
//! an enclosing configuration prefixes its own key ([`FieldError::under`]), and the scenario
//! loader turns the full key path (`controller.cone_margin`) into a file, line and column.

use std::fmt::Display;

/// A value out of range: its key path, and what was expected instead. Display is one line,
/// `key: message`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{key}: {message}")]
pub struct FieldError {
    /// Dotted key path from the configuration's root (`dt`, `controller.cone_margin`,
    /// `perturbations.2.mass`); array indices are path segments.
    pub key: String,
    /// What was expected, and usually what was found (`expected a value > 0, got -1`).
    pub message: String,
}

impl FieldError {
    /// An error at `key` with `message`.
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        FieldError {
            key: key.into(),
            message: message.into(),
        }
    }

    /// An error at a key path given as segments (`["perturbations", "2", "mass"]`).
    pub fn at(keys: &[&str], message: impl Into<String>) -> Self {
        FieldError::new(keys.join("."), message)
    }

    /// The same error inside the table `prefix` (`cone_margin` → `controller.cone_margin`).
    pub fn under(self, prefix: &str) -> Self {
        let key = if self.key.is_empty() {
            prefix.to_string()
        } else {
            format!("{prefix}.{}", self.key)
        };
        FieldError { key, ..self }
    }

    /// The key path as segments.
    pub fn keys(&self) -> Vec<&str> {
        self.key.split('.').filter(|k| !k.is_empty()).collect()
    }
}

/// `Ok` for a finite value > 0.
pub fn positive(v: f64, key: &str) -> Result<(), FieldError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(FieldError::new(
            key,
            format!("expected a finite value > 0, got {}", show(v)),
        ))
    }
}

/// `Ok` for a finite value ≥ 0.
pub fn non_negative(v: f64, key: &str) -> Result<(), FieldError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(FieldError::new(
            key,
            format!("expected a finite value >= 0, got {}", show(v)),
        ))
    }
}

/// `Ok` for a finite value in [0, 1).
pub fn fraction(v: f64, key: &str) -> Result<(), FieldError> {
    if v.is_finite() && (0.0..1.0).contains(&v) {
        Ok(())
    } else {
        Err(FieldError::new(
            key,
            format!("expected a value in [0, 1), got {v}"),
        ))
    }
}

/// `Ok` for a value in [0, 1].
pub fn unit_interval(v: f64, key: &str) -> Result<(), FieldError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(FieldError::new(key, format!("expected 0..=1, got {v}")))
    }
}

/// `Ok` for a finite value in `[lo, hi]`; the message names `what` (`"a mass"`) and `unit`.
pub fn within(
    v: f64,
    lo: f64,
    hi: f64,
    key: &str,
    what: &str,
    unit: &str,
) -> Result<(), FieldError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(FieldError::new(
            key,
            format!(
                "expected {what} in [{}, {}]{}, got {}",
                show(lo),
                show(hi),
                space(unit),
                show(v)
            ),
        ))
    }
}

/// `Ok` for a finite value in `(0, hi]`.
pub fn positive_up_to(
    v: f64,
    hi: f64,
    key: &str,
    what: &str,
    unit: &str,
) -> Result<(), FieldError> {
    if v.is_finite() && v > 0.0 && v <= hi {
        Ok(())
    } else {
        Err(FieldError::new(
            key,
            format!(
                "expected {what} in (0, {}]{}, got {}",
                show(hi),
                space(unit),
                show(v)
            ),
        ))
    }
}

/// `Ok` when every component is finite with magnitude at most `max`.
pub fn bounded3(
    v: &[f64; 3],
    max: f64,
    key: &str,
    what: &str,
    unit: &str,
) -> Result<(), FieldError> {
    if v.iter().all(|x| x.is_finite() && x.abs() <= max) {
        Ok(())
    } else {
        Err(FieldError::new(
            key,
            format!(
                "expected {what} with finite components within ±{max}{}, got {}",
                space(unit),
                show3(v)
            ),
        ))
    }
}

/// `Ok` for an integer in `lo..=hi`.
pub fn count_within<T: PartialOrd + Display + Copy>(
    v: T,
    lo: T,
    hi: T,
    key: &str,
) -> Result<(), FieldError> {
    if v >= lo && v <= hi {
        Ok(())
    } else {
        Err(FieldError::new(
            key,
            format!("expected {lo}..={hi}, got {v}"),
        ))
    }
}

/// The number of physics steps of `dt` s in one period of a rate of `hz` Hz: `Ok` when the
/// rate is finite and positive and its period is a whole number (≥ 1) of steps, to 1e-6
/// relative (a 100 Hz rate at dt = 2 ms is 5 steps; 300 Hz is an error).
pub fn steps_per_period(hz: f64, dt: f64, key: &str) -> Result<usize, FieldError> {
    let steps = 1.0 / (hz * dt);
    let whole = steps.round();
    if hz.is_finite() && hz > 0.0 && whole >= 1.0 && (steps - whole).abs() <= 1e-6 * whole {
        Ok(whole as usize)
    } else {
        Err(FieldError::new(
            key,
            format!(
                "expected a rate whose period is a whole number of physics steps of {} s (at most {} Hz), got {} Hz",
                show(dt),
                show(1.0 / dt),
                show(hz)
            ),
        ))
    }
}

/// A rate given in Hz (`rate_hz`) or in physics steps (`rate_divisor`), at most one of
/// them, as physics steps of `dt` s; `default_hz` when neither is given (`None`: no
/// rate, `Ok(None)`). Errors carry the key `rate_hz`.
pub fn rate_steps(
    rate_hz: Option<f64>,
    rate_divisor: Option<usize>,
    dt: f64,
    default_hz: Option<f64>,
) -> Result<Option<usize>, FieldError> {
    match (rate_hz, rate_divisor) {
        (Some(_), Some(_)) => Err(FieldError::new(
            "rate_hz",
            "give rate_hz or rate_divisor, not both",
        )),
        (None, Some(r)) => Ok(Some(r)),
        (hz, None) => hz
            .or(default_hz)
            .map(|hz| steps_per_period(hz, dt, "rate_hz"))
            .transpose(),
    }
}

/// `Ok` when no entry of `v` repeats an earlier one; else the error at `key.i` of the
/// first repeat (`'qp' is listed twice`).
pub fn distinct<T: PartialEq + Display>(v: &[T], key: &str) -> Result<(), FieldError> {
    for (i, x) in v.iter().enumerate() {
        if v[..i].contains(x) {
            return Err(FieldError::new(
                format!("{key}.{i}"),
                format!("'{x}' is listed twice (each runs once)"),
            ));
        }
    }
    Ok(())
}

/// A number for a message: plain when moderate, in exponent form when huge or tiny
/// (`1e30`, not thirty-one digits).
pub fn show(v: f64) -> String {
    if v != 0.0 && v.is_finite() && (v.abs() >= 1e6 || v.abs() < 1e-4) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn space(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    }
}

fn show3(v: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", show(v[0]), show(v[1]), show(v[2]))
}

/// The plausible range of each physical quantity a scenario, a hand or a URDF may give.
///
/// Outside these a run would panic inside the engine, run for days or mean nothing (a
/// 1e30 kg object "held" by 4 N); a file that passes validation runs.
pub mod limits {
    /// Largest length anywhere (object size, pose offset, URDF geometry and origins), m.
    pub const LENGTH: f64 = 10.0;
    /// Largest object mass or payload, kg.
    pub const MASS: f64 = 1000.0;
    /// Largest external force, N.
    pub const FORCE: f64 = 10_000.0;
    /// Largest external torque, N·m.
    pub const TORQUE: f64 = 1000.0;
    /// Largest impulse, N·s.
    pub const IMPULSE: f64 = 100.0;
    /// Largest gravity component, m/s².
    pub const GRAVITY: f64 = 100.0;
    /// Largest friction coefficient.
    pub const FRICTION: f64 = 10.0;
    /// Time step range, s.
    pub const DT: (f64, f64) = (1e-5, 0.01);
    /// Largest trial duration, s.
    pub const DURATION: f64 = 3600.0;
    /// Largest number of solver iterations (substeps) or inner PGS iterations per step.
    pub const ITERATIONS: usize = 64;
    /// Range of the speculative-contact distance, m.
    pub const PREDICTION_DISTANCE: (f64, f64) = (1e-4, 0.1);
    /// Largest `[world] mass_matrix_tolerance`: 1% (rad, or rad/s over the time step).
    pub const MASS_MATRIX_TOLERANCE: f64 = 0.01;
    /// Largest number of physics steps of one trial (closing phase and main phase):
    /// about 2 h at 1 ms, or an hour of wall time at the slowest settings.
    pub const STEPS: f64 = 10_000_000.0;
    /// Largest link mass in a URDF, kg.
    pub const LINK_MASS: f64 = 1000.0;
    /// Largest file the loaders read (scenario, hand.toml, URDF, mesh), bytes.
    pub const FILE_BYTES: u64 = 256 * 1024 * 1024;
}

/// Reads a text file of at most [`limits::FILE_BYTES`] (a device or a huge file is refused
/// before memory grows).
pub fn read_text_capped(path: &std::path::Path) -> std::io::Result<String> {
    let bytes = read_capped(path)?;
    String::from_utf8(bytes)
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "not UTF-8 text"))
}

/// Reads a file of at most [`limits::FILE_BYTES`].
pub fn read_capped(path: &std::path::Path) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let f = std::fs::File::open(path)?;
    let meta = f.metadata()?;
    if !meta.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    let mut out = Vec::new();
    f.take(limits::FILE_BYTES + 1).read_to_end(&mut out)?;
    if out.len() as u64 > limits::FILE_BYTES {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("larger than {} MiB", limits::FILE_BYTES / (1024 * 1024)),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nested_error_names_the_full_key_path() {
        let e = positive(-1.0, "cone_margin")
            .unwrap_err()
            .under("controller");
        assert_eq!(e.key, "controller.cone_margin");
        assert_eq!(e.keys(), ["controller", "cone_margin"]);
        assert_eq!(
            e.to_string(),
            "controller.cone_margin: expected a finite value > 0, got -1"
        );
    }

    #[test]
    fn the_range_checks_reject_nan_infinity_and_the_edges_they_exclude() {
        for v in [f64::NAN, f64::INFINITY, -1.0, 0.0] {
            assert!(positive(v, "k").is_err(), "{v}");
        }
        assert!(non_negative(0.0, "k").is_ok());
        assert!(non_negative(-0.0001, "k").is_err());
        assert!(fraction(1.0, "k").is_err());
        assert!(fraction(0.0, "k").is_ok());
        assert!(unit_interval(1.0, "k").is_ok());
        assert!(unit_interval(f64::NAN, "k").is_err());
        assert!(within(10.0, 0.0, 10.0, "k", "a", "m").is_ok());
        assert!(within(10.5, 0.0, 10.0, "k", "a", "m").is_err());
        assert!(positive_up_to(0.0, 1.0, "k", "a", "s").is_err());
        assert!(bounded3(&[1.0, -2.0, 3.0], 3.0, "k", "a", "N").is_ok());
        assert!(bounded3(&[1.0, -3.5, 3.0], 3.0, "k", "a", "N").is_err());
        assert!(count_within(0usize, 1, 64, "k").is_err());
        assert_eq!(distinct(&["a", "b", "a"], "k").unwrap_err().key, "k.2");
        assert!(distinct(&["a", "b"], "k").is_ok());
    }

    #[test]
    fn a_device_is_not_read() {
        let e = read_capped(std::path::Path::new("/dev/zero")).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
    }
}
