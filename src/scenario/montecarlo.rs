//! `[montecarlo]`: distributions over the numeric fields of a scenario.
//!
//! A parameter names a field by its path into the scenario (`object.mass`,
//! `object.pose_error.xyz[0]`, `perturbations[0].magnitude`, `sensor.noise_std`, ...) and a
//! distribution to draw it from. Every draw of a trial is a pure function of the study seed
//! and the trial index ([`trial_seed`]); the drawn scenario is validated like a scenario
//! file.
//!
//! At load time every parameter is checked at the ends of its support (the others at their
//! nominal values), so a distribution that reaches invalid values is reported at its own
//! line before anything runs.

use super::{Scenario, ScenarioError};
use crate::refine::ControllerKind;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The kind of a distribution.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DistKind {
    /// Uniform on `[min, max]`.
    Uniform,
    /// Normal with `mean` and `std`, truncated to `[min, max]` when given (by rejection).
    Normal,
    /// Log-uniform on `[min, max]`, 0 < min < max.
    LogUniform,
    /// One of `values`, each equally likely.
    Choice,
}

/// One `[[montecarlo.params]]` entry.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ParamSpec {
    /// Path of the field into the scenario: keys separated by `.`, array indices as `[i]`
    /// or `.i` (`perturbations[0].mass`). Fields that take integers get the draw rounded.
    pub path: String,
    /// Name in reports and plots (default: the path).
    pub name: Option<String>,
    /// The distribution.
    pub dist: DistKind,
    /// Lower end (uniform, log-uniform; truncation for normal).
    pub min: Option<f64>,
    /// Upper end (uniform, log-uniform; truncation for normal).
    pub max: Option<f64>,
    /// Mean (normal).
    pub mean: Option<f64>,
    /// Standard deviation (normal).
    pub std: Option<f64>,
    /// The values (choice).
    pub values: Option<Vec<f64>>,
}

impl ParamSpec {
    /// Its name in reports: `name`, or the path.
    pub fn label(&self) -> &str {
        self.name.as_deref().unwrap_or(&self.path)
    }

    /// The range the draws fall in, for binning: `[min, max]`, the choice values' span, or
    /// mean ± 3 std for an untruncated normal.
    pub fn range(&self) -> (f64, f64) {
        match self.dist {
            DistKind::Choice => {
                let v = self.values.as_deref().unwrap_or(&[]);
                let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                (lo, hi)
            }
            DistKind::Normal => {
                let (m, s) = (self.mean.unwrap_or(0.0), self.std.unwrap_or(0.0));
                (
                    self.min.unwrap_or(m - 3.0 * s),
                    self.max.unwrap_or(m + 3.0 * s),
                )
            }
            _ => (self.min.unwrap_or(0.0), self.max.unwrap_or(0.0)),
        }
    }

    /// The values at the ends of the support, checked at load time.
    fn extremes(&self) -> Vec<f64> {
        match self.dist {
            DistKind::Choice => self.values.clone().unwrap_or_default(),
            DistKind::Normal => {
                let (m, s) = (self.mean.unwrap_or(0.0), self.std.unwrap_or(0.0));
                vec![
                    self.min.unwrap_or(m - 4.0 * s).max(m - 4.0 * s),
                    self.max.unwrap_or(m + 4.0 * s).min(m + 4.0 * s),
                ]
            }
            _ => vec![self.min.unwrap_or(0.0), self.max.unwrap_or(0.0)],
        }
    }

    /// One draw.
    fn sample(&self, rng: &mut Xoshiro256PlusPlus) -> Result<f64, String> {
        let u = |rng: &mut Xoshiro256PlusPlus| rng.random::<f64>();
        match self.dist {
            DistKind::Uniform => {
                let (a, b) = (self.min.unwrap_or(0.0), self.max.unwrap_or(0.0));
                Ok(a + (b - a) * u(rng))
            }
            DistKind::LogUniform => {
                let (a, b) = (self.min.unwrap_or(1.0).ln(), self.max.unwrap_or(1.0).ln());
                Ok((a + (b - a) * u(rng)).exp())
            }
            DistKind::Choice => {
                let v = self.values.as_deref().unwrap_or(&[]);
                let k = ((u(rng) * v.len() as f64) as usize).min(v.len().saturating_sub(1));
                v.get(k).copied().ok_or_else(|| "empty choice".into())
            }
            DistKind::Normal => {
                let (m, s) = (self.mean.unwrap_or(0.0), self.std.unwrap_or(0.0));
                let n = Normal::new(m, s).map_err(|e| e.to_string())?;
                let (lo, hi) = (
                    self.min.unwrap_or(f64::NEG_INFINITY),
                    self.max.unwrap_or(f64::INFINITY),
                );
                // Rejection keeps the exact truncated density; load-time validation keeps
                // the interval within 4 std of the mean, so the acceptance rate is sane.
                for _ in 0..10_000_000 {
                    let x = n.sample(rng);
                    if (lo..=hi).contains(&x) {
                        return Ok(x);
                    }
                }
                Err(format!(
                    "{}: the truncated normal rejected 10^7 draws",
                    self.label()
                ))
            }
        }
    }
}

/// The `[montecarlo]` table.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MonteCarloSpec {
    /// Trials when `--trials` is not given (default 100).
    #[serde(default = "d_trials")]
    pub trials: usize,
    /// Study seed when `--seed` is not given (default 0).
    #[serde(default)]
    pub seed: u64,
    /// Controllers when `--controllers` is not given (default: all five, each once).
    #[serde(default = "d_controllers")]
    pub controllers: Vec<ControllerKind>,
    /// Bins of each robustness curve (default 8; a choice gets one bin per value).
    #[serde(default = "d_bins")]
    pub bins: usize,
    /// The sampled fields.
    #[serde(default)]
    pub params: Vec<ParamSpec>,
}

fn d_trials() -> usize {
    100
}
fn d_bins() -> usize {
    8
}
fn d_controllers() -> Vec<ControllerKind> {
    ControllerKind::ALL.to_vec()
}

/// One step of a parameter path.
#[derive(Clone, Debug, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

fn parse_path(p: &str) -> Result<Vec<Seg>, String> {
    let mut out = Vec::new();
    for part in p.split('.') {
        let (key, rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if key.is_empty() && out.is_empty() {
            return Err(format!("`{p}`: a path starts with a key"));
        }
        if !key.is_empty() {
            match key.parse::<usize>() {
                Ok(i) => out.push(Seg::Index(i)),
                Err(_) => out.push(Seg::Key(key.to_string())),
            }
        }
        let mut r = rest;
        while !r.is_empty() {
            let Some(close) = r.find(']') else {
                return Err(format!("`{p}`: unclosed `[`"));
            };
            let idx: usize = r[1..close]
                .parse()
                .map_err(|_| format!("`{p}`: expected an index in [..], got `{}`", &r[1..close]))?;
            out.push(Seg::Index(idx));
            r = &r[close + 1..];
            if !r.is_empty() && !r.starts_with('[') {
                return Err(format!("`{p}`: expected `.` or `[` after `]`"));
            }
        }
    }
    if out.is_empty() {
        return Err("empty path".into());
    }
    Ok(out)
}

/// Sets the field at `path` in a serialized scenario (a missing last key is created).
fn set_at(root: &mut toml::Value, path: &[Seg], v: toml::Value) -> Result<(), String> {
    let mut cur = root;
    let mut at = String::new();
    for (k, seg) in path.iter().enumerate() {
        let last = k + 1 == path.len();
        match seg {
            Seg::Key(key) => {
                let toml::Value::Table(t) = cur else {
                    return Err(format!("`{at}` is not a table"));
                };
                if last {
                    t.insert(key.clone(), v);
                    return Ok(());
                }
                if !at.is_empty() {
                    at.push('.');
                }
                at.push_str(key);
                cur = t
                    .get_mut(key)
                    .ok_or_else(|| format!("the scenario has no `{at}`"))?;
            }
            Seg::Index(i) => {
                let toml::Value::Array(a) = cur else {
                    return Err(format!("`{at}` is not an array"));
                };
                let n = a.len();
                let slot = a
                    .get_mut(*i)
                    .ok_or_else(|| format!("`{at}` has {n} entries, no [{i}]"))?;
                at.push_str(&format!("[{i}]"));
                if last {
                    *slot = v;
                    return Ok(());
                }
                cur = slot;
            }
        }
    }
    Ok(())
}

/// A base scenario and its `[montecarlo]` table, ready to draw trials from.
#[derive(Clone, Debug)]
pub struct Sampler {
    /// The base (nominal) scenario, without its `[montecarlo]` table.
    pub base: Scenario,
    /// The study.
    pub spec: MonteCarloSpec,
    value: toml::Value,
    paths: Vec<Vec<Seg>>,
    integer: Vec<bool>,
}

/// Why a draw is not a valid scenario. Display is one line (recorded in `trials.jsonl`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InvalidDraw {
    /// A distribution could not be sampled (a truncated normal rejected every draw).
    #[error("{0}")]
    Sample(String),
    /// A drawn value could not be set at its path.
    #[error("{0}")]
    Path(String),
    /// The scenario with the drawn values does not match the schema.
    #[error("{0}")]
    Schema(String),
    /// A drawn value is out of its range.
    #[error(transparent)]
    Field(#[from] crate::validate::FieldError),
}

/// One trial's draw: the parameter values (in `[montecarlo.params]` order, after rounding)
/// and the scenario they make.
#[derive(Clone, Debug)]
pub struct Draw {
    /// The drawn values.
    pub values: Vec<f64>,
    /// The scenario's seed for this trial (sensor noise and every other stream).
    pub seed: u64,
    /// The scenario, validated; `Err`: why this draw is not a valid scenario.
    pub scenario: Result<Scenario, InvalidDraw>,
}

/// SplitMix64's finaliser: a bijective 64-bit mix.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of trial `i` of a study with seed `s`: a pure function of (s, i).
pub fn trial_seed(s: u64, i: u64) -> u64 {
    mix(mix(s) ^ mix(i.wrapping_add(0x5851_F42D_4C95_7F2D)))
}

impl Sampler {
    /// Checks a scenario's `[montecarlo]` table against the scenario: each path names a
    /// numeric field, each distribution is well formed, and the scenario is valid at both
    /// ends of each distribution. Errors are located at the parameter in `text`.
    pub fn new(spec: &Scenario, text: &str, file: &Path) -> Result<Sampler, ScenarioError> {
        let mc = spec.montecarlo.clone().ok_or_else(|| ScenarioError::At {
            path: file.to_path_buf(),
            line: 1,
            col: 1,
            msg: "montecarlo: the file has no [montecarlo] table".into(),
        })?;
        let err = |keys: &[&str], msg: String| {
            ScenarioError::field(file, text, crate::validate::FieldError::at(keys, msg))
        };
        if mc.trials == 0 {
            return Err(err(&["montecarlo", "trials"], "expected at least 1".into()));
        }
        if !(1..=100).contains(&mc.bins) {
            return Err(err(
                &["montecarlo", "bins"],
                format!("expected 1..=100, got {}", mc.bins),
            ));
        }
        if mc.controllers.is_empty() {
            return Err(err(
                &["montecarlo", "controllers"],
                "expected at least one controller".into(),
            ));
        }
        crate::validate::distinct(&mc.controllers, "montecarlo.controllers")
            .map_err(|e| ScenarioError::field(file, text, e))?;
        let mut base = spec.clone();
        base.montecarlo = None;
        let value = toml::Value::try_from(&base).map_err(|e| {
            err(
                &["montecarlo"],
                format!("cannot re-serialize the scenario: {e}"),
            )
        })?;
        let mut sampler = Sampler {
            base,
            spec: mc.clone(),
            value,
            paths: Vec::new(),
            integer: Vec::new(),
        };
        let mut labels = std::collections::BTreeSet::new();
        for (i, p) in mc.params.iter().enumerate() {
            let idx = i.to_string();
            let at = |k: &'static str| ["montecarlo", "params", idx.as_str(), k];
            let path = parse_path(&p.path).map_err(|m| err(&at("path"), m))?;
            if let Some(Seg::Key(k)) = path.first()
                && (k == "montecarlo" || k == "seed")
            {
                return Err(err(
                    &at("path"),
                    format!(
                        "`{k}` cannot be sampled (each trial's seed is drawn from the study seed)"
                    ),
                ));
            }
            if !labels.insert(p.label().to_string()) {
                return Err(err(
                    &at(if p.name.is_some() { "name" } else { "path" }),
                    format!("a second parameter named `{}`", p.label()),
                ));
            }
            check_dist(p).map_err(|(k, m)| err(&at(k), m))?;
            // Integer or real field? Probe with both; a path that takes neither is not a
            // numeric field of the scenario.
            let probe = |v: toml::Value| -> Result<(), String> {
                let mut x = sampler.value.clone();
                set_at(&mut x, &path, v)?;
                x.try_into::<Scenario>()
                    .map(|_| ())
                    .map_err(|e| crate::model::one_line(&e.to_string()))
            };
            let real = probe(toml::Value::Float(0.5));
            let int = probe(toml::Value::Integer(1));
            let integer = match (real, int) {
                (Ok(()), _) => false,
                (Err(_), Ok(())) => true,
                (Err(e), Err(_)) => {
                    return Err(err(
                        &at("path"),
                        format!("`{}` is not a numeric field of the scenario: {e}", p.path),
                    ));
                }
            };
            if let Some(k) = sampler.paths.iter().position(|q| *q == path) {
                return Err(err(
                    &at("path"),
                    format!(
                        "`{}` is sampled twice (also by montecarlo.params.{k}): one field takes one distribution",
                        p.path
                    ),
                ));
            }
            sampler.paths.push(path);
            sampler.integer.push(integer);
        }
        // The scenario must be valid at the ends of every distribution.
        for (i, p) in mc.params.iter().enumerate() {
            let nominal: Vec<Option<f64>> = vec![None; mc.params.len()];
            for x in p.extremes() {
                let mut vals = nominal.clone();
                vals[i] = Some(x);
                if let Err(m) = sampler.build(&vals, sampler.base.seed) {
                    let idx = i.to_string();
                    return Err(err(
                        &["montecarlo", "params", idx.as_str(), "dist"],
                        format!("at {} = {x} the scenario is invalid: {m}", p.label()),
                    ));
                }
            }
        }
        Ok(sampler)
    }

    /// The scenario with the given values set (`None`: nominal), validated.
    fn build(&self, vals: &[Option<f64>], seed: u64) -> Result<Scenario, InvalidDraw> {
        let mut x = self.value.clone();
        for (k, v) in vals.iter().enumerate() {
            let Some(v) = *v else { continue };
            let tv = if self.integer[k] {
                toml::Value::Integer(v.round() as i64)
            } else {
                toml::Value::Float(v)
            };
            set_at(&mut x, &self.paths[k], tv).map_err(InvalidDraw::Path)?;
        }
        let mut sc: Scenario = x.try_into().map_err(|e: toml::de::Error| {
            InvalidDraw::Schema(crate::model::one_line(&e.to_string()))
        })?;
        sc.seed = seed;
        sc.validate()?;
        Ok(sc)
    }

    /// Trial `i` of the study with seed `study_seed`.
    pub fn draw(&self, study_seed: u64, i: u64) -> Draw {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(study_seed, i));
        let seed = rng.random::<u64>();
        let mut values = Vec::with_capacity(self.spec.params.len());
        let mut failed = None;
        for (k, p) in self.spec.params.iter().enumerate() {
            match p.sample(&mut rng) {
                Ok(v) => values.push(if self.integer[k] { v.round() } else { v }),
                Err(e) => {
                    values.push(f64::NAN);
                    failed.get_or_insert(e);
                }
            }
        }
        let scenario = match failed {
            Some(e) => Err(InvalidDraw::Sample(e)),
            None => {
                let vals: Vec<Option<f64>> = values.iter().map(|v| Some(*v)).collect();
                self.build(&vals, seed)
            }
        };
        Draw {
            values,
            seed,
            scenario,
        }
    }
}

/// Checks a distribution's fields: (offending key, message).
fn check_dist(p: &ParamSpec) -> Result<(), (&'static str, String)> {
    let fin = |k: &'static str, v: Option<f64>| -> Result<Option<f64>, (&'static str, String)> {
        match v {
            Some(x) if !x.is_finite() => Err((k, format!("expected a finite number, got {x}"))),
            v => Ok(v),
        }
    };
    let (min, max) = (fin("min", p.min)?, fin("max", p.max)?);
    let (mean, std) = (fin("mean", p.mean)?, fin("std", p.std)?);
    let forbid = |k: &'static str, present: bool| {
        if present {
            Err((
                k,
                format!("`{k}` does not apply to a {:?} distribution", p.dist).to_lowercase(),
            ))
        } else {
            Ok(())
        }
    };
    match p.dist {
        DistKind::Uniform | DistKind::LogUniform => {
            forbid("mean", mean.is_some())?;
            forbid("std", std.is_some())?;
            forbid("values", p.values.is_some())?;
            let a = min.ok_or(("dist", "needs `min`".to_string()))?;
            let b = max.ok_or(("dist", "needs `max`".to_string()))?;
            if b <= a {
                return Err(("max", format!("expected max > min = {a}, got {b}")));
            }
            if p.dist == DistKind::LogUniform && a <= 0.0 {
                return Err(("min", format!("a log-uniform needs min > 0, got {a}")));
            }
        }
        DistKind::Normal => {
            forbid("values", p.values.is_some())?;
            let m = mean.ok_or(("dist", "needs `mean`".to_string()))?;
            let s = std.ok_or(("dist", "needs `std`".to_string()))?;
            if s <= 0.0 {
                return Err(("std", format!("expected std > 0, got {s}")));
            }
            if let (Some(a), Some(b)) = (min, max)
                && b <= a
            {
                return Err(("max", format!("expected max > min = {a}, got {b}")));
            }
            if let Some(a) = min
                && a >= m + 4.0 * s
            {
                return Err((
                    "min",
                    format!("the truncation [{a}, ..] lies beyond mean + 4 std"),
                ));
            }
            if let Some(b) = max
                && b <= m - 4.0 * s
            {
                return Err((
                    "max",
                    format!("the truncation [.., {b}] lies below mean - 4 std"),
                ));
            }
        }
        DistKind::Choice => {
            forbid("min", min.is_some())?;
            forbid("max", max.is_some())?;
            forbid("mean", mean.is_some())?;
            forbid("std", std.is_some())?;
            let v = p
                .values
                .as_ref()
                .ok_or(("dist", "needs `values = [...]`".to_string()))?;
            if v.is_empty() {
                return Err(("values", "expected at least one value".into()));
            }
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(("values", format!("expected finite numbers, got {x}")));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn param(dist: DistKind) -> ParamSpec {
        ParamSpec {
            path: "object.mass".into(),
            name: None,
            dist,
            min: None,
            max: None,
            mean: None,
            std: None,
            values: None,
        }
    }

    #[test]
    fn paths_parse_with_brackets_or_dots() {
        let a = parse_path("perturbations[0].mass").unwrap();
        let b = parse_path("perturbations.0.mass").unwrap();
        assert_eq!(a, b);
        assert_eq!(
            a,
            vec![
                Seg::Key("perturbations".into()),
                Seg::Index(0),
                Seg::Key("mass".into())
            ]
        );
        assert_eq!(
            parse_path("object.pose_error.xyz[2]").unwrap().last(),
            Some(&Seg::Index(2))
        );
        assert!(parse_path("a[x]").is_err());
        assert!(parse_path("a[1").is_err());
        assert!(parse_path("").is_err());
    }

    #[test]
    fn trial_seeds_are_distinct_and_pure() {
        let mut seen = std::collections::HashSet::new();
        for s in 0..4 {
            for i in 0..1000 {
                assert!(seen.insert(trial_seed(s, i)), "collision at ({s}, {i})");
            }
        }
        assert_eq!(trial_seed(7, 3), trial_seed(7, 3));
    }

    /// Sample moments against the analytic ones (10^5 draws: the tolerances are > 5 standard
    /// errors).
    #[test]
    fn distributions_have_their_moments() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let n = 100_000;
        let stats = |p: &ParamSpec, rng: &mut Xoshiro256PlusPlus, f: fn(f64) -> f64| {
            let xs: Vec<f64> = (0..n).map(|_| f(p.sample(rng).unwrap())).collect();
            let m = xs.iter().sum::<f64>() / n as f64;
            let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
            let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (m, v, lo, hi)
        };
        let mut u = param(DistKind::Uniform);
        (u.min, u.max) = (Some(2.0), Some(5.0));
        let (m, v, lo, hi) = stats(&u, &mut rng, |x| x);
        assert!((m - 3.5).abs() < 0.02 && (v - 0.75).abs() < 0.02, "{m} {v}");
        assert!(lo >= 2.0 && hi <= 5.0);

        let mut l = param(DistKind::LogUniform);
        (l.min, l.max) = (Some(0.01), Some(1.0));
        let (m, v, lo, hi) = stats(&l, &mut rng, f64::ln);
        let (a, b) = (0.01f64.ln(), 0.0);
        assert!((m - (a + b) / 2.0).abs() < 0.02, "{m}");
        assert!((v - (b - a).powi(2) / 12.0).abs() < 0.03, "{v}");
        assert!(lo >= a - 1e-12 && hi <= b + 1e-12);

        let mut g = param(DistKind::Normal);
        (g.mean, g.std) = (Some(1.0), Some(0.5));
        let (m, v, _, _) = stats(&g, &mut rng, |x| x);
        assert!((m - 1.0).abs() < 0.01 && (v - 0.25).abs() < 0.01, "{m} {v}");

        // Truncated to [mean, ∞): the half-normal, mean μ + σ√(2/π), variance σ²(1 − 2/π).
        g.min = Some(1.0);
        let (m, v, lo, _) = stats(&g, &mut rng, |x| x);
        let pi = std::f64::consts::PI;
        assert!((m - (1.0 + 0.5 * (2.0 / pi).sqrt())).abs() < 0.01, "{m}");
        assert!((v - 0.25 * (1.0 - 2.0 / pi)).abs() < 0.01, "{v}");
        assert!(lo >= 1.0);

        let mut c = param(DistKind::Choice);
        c.values = Some(vec![1.0, 2.0, 4.0]);
        let xs: Vec<f64> = (0..30_000).map(|_| c.sample(&mut rng).unwrap()).collect();
        for want in [1.0, 2.0, 4.0] {
            let k = xs.iter().filter(|x| **x == want).count();
            assert!((k as i64 - 10_000).abs() < 500, "{want}: {k}");
        }
    }

    #[test]
    fn malformed_distributions_name_the_key() {
        let mut u = param(DistKind::Uniform);
        assert_eq!(check_dist(&u).unwrap_err().0, "dist");
        (u.min, u.max) = (Some(1.0), Some(1.0));
        assert_eq!(check_dist(&u).unwrap_err().0, "max");
        u.max = Some(2.0);
        u.std = Some(1.0);
        assert_eq!(check_dist(&u).unwrap_err().0, "std");
        let mut l = param(DistKind::LogUniform);
        (l.min, l.max) = (Some(0.0), Some(1.0));
        assert_eq!(check_dist(&l).unwrap_err().0, "min");
        let mut g = param(DistKind::Normal);
        (g.mean, g.std) = (Some(0.0), Some(-1.0));
        assert_eq!(check_dist(&g).unwrap_err().0, "std");
        (g.std, g.min) = (Some(1.0), Some(5.0));
        assert_eq!(check_dist(&g).unwrap_err().0, "min");
        let mut c = param(DistKind::Choice);
        c.values = Some(vec![]);
        assert_eq!(check_dist(&c).unwrap_err().0, "values");
    }
}
