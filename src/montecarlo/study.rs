//! A study: its identity, its slices, and one trial run under every controller.

use super::*;

/// A slice of a study: the trials `i` with `i % count == index` (0-based `index`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which slice, 0-based (a Slurm array index or a Kubernetes completion index).
    pub index: u64,
    /// How many slices.
    pub count: u64,
}

impl Shard {
    /// Whether trial `i` belongs to this slice.
    pub fn contains(&self, i: u64) -> bool {
        i % self.count == self.index
    }
}

/// A shard that is not `K/N` with 0 <= K < N.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("expected K/N with integers 0 <= K < N (e.g. 0/4), got '{0}'")]
pub struct BadShard(pub String);

impl std::str::FromStr for Shard {
    type Err = BadShard;
    /// Parses `K/N` with 0 <= K < N.
    fn from_str(s: &str) -> Result<Shard, BadShard> {
        let bad = || BadShard(s.to_string());
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (u64, u64) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if n == 0 || k >= n {
            return Err(bad());
        }
        Ok(Shard { index: k, count: n })
    }
}

/// What a study is: written to `study.json`; a resumed run or a merge must match it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StudyInfo {
    /// The scenario's file name.
    pub scenario: String,
    /// FNV-1a 64 of the scenario file's bytes, hex.
    pub scenario_hash: String,
    /// Study seed.
    pub seed: u64,
    /// Trials in the whole study.
    pub trials: u64,
    /// Controllers, in order.
    pub controllers: Vec<String>,
    /// The sampled parameters.
    pub params: Vec<ParamSpec>,
    /// Bins per robustness curve.
    pub bins: usize,
    /// The slice this folder holds (`None`: the whole study).
    pub shard: Option<Shard>,
    /// tactile-grasp version.
    pub version: String,
}

impl StudyInfo {
    /// Trials in this folder's slice (all of them when not sharded).
    pub fn trials_in_slice(&self) -> u64 {
        match self.shard {
            None => self.trials,
            Some(s) => (0..self.trials).filter(|i| s.contains(*i)).count() as u64,
        }
    }
}

pub(super) fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    h
}

/// A loaded study: the scenario, its sampler and the hand.
#[derive(Debug, Clone)]
pub struct Study {
    /// The scenario file.
    pub path: PathBuf,
    /// The base scenario and its distributions.
    pub sampler: Sampler,
    /// The hand (sensor overrides of the base scenario applied).
    pub hand: HandModel,
    /// FNV-1a 64 of the file, hex.
    pub hash: String,
}

impl Study {
    /// Loads and validates a study file (a scenario with a `[montecarlo]` table).
    pub fn load(path: &Path) -> Result<Study, StudyError> {
        let sc = crate::scenario::load(path)?;
        let text = crate::validate::read_capped(path).map_err(|e| file_err(path, e))?;
        let text_s = String::from_utf8_lossy(&text);
        let sampler = Sampler::new(&sc.spec, &text_s, path)?;
        Ok(Study {
            path: path.to_path_buf(),
            sampler,
            hand: sc.hand,
            hash: format!("{:016x}", fnv1a(&text)),
        })
    }

    /// The study's identity for these options.
    pub fn info(&self, opts: &RunOptions) -> StudyInfo {
        StudyInfo {
            scenario: self
                .path
                .file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            scenario_hash: self.hash.clone(),
            seed: opts.seed,
            trials: opts.trials,
            controllers: opts
                .controllers
                .iter()
                .map(|c| c.name().to_string())
                .collect(),
            params: self.sampler.spec.params.clone(),
            bins: self.sampler.spec.bins,
            shard: opts.shard,
            version: env!("CARGO_PKG_VERSION").into(),
        }
    }

    /// Trial `i`'s record so far (its draw) and its scenario, or why the draw is not a
    /// valid scenario.
    fn trial_scenario(&self, seed: u64, i: u64) -> (TrialRecord, Result<LoadedScenario, String>) {
        let d = self.sampler.draw(seed, i);
        let params = self
            .sampler
            .spec
            .params
            .iter()
            .zip(&d.values)
            .filter(|(_, v)| v.is_finite())
            .map(|(p, v)| (p.label().to_string(), *v))
            .collect();
        let rec = TrialRecord {
            trial: i,
            seed: d.seed,
            params,
            invalid: None,
            results: Vec::new(),
        };
        let sc = d
            .scenario
            .map_err(|e| e.to_string())
            .map(|spec| LoadedScenario {
                path: self.path.clone(),
                hand: crate::scenario::hand_with_overrides(&self.hand, &spec),
                spec,
            });
        (rec, sc)
    }

    /// Runs trial `i` under every controller.
    pub fn run_trial(&self, seed: u64, i: u64, controllers: &[ControllerChoice]) -> TrialRecord {
        let (mut rec, sc) = self.trial_scenario(seed, i);
        let sc = match sc {
            Ok(s) => s,
            Err(e) => {
                rec.invalid = Some(e);
                return rec;
            }
        };
        let starts = sc.spec.perturbation_times();
        // One closing phase for every controller (it does not involve them); a trial
        // reports scores only: no taxel or per-tick quality recording.
        let runs = crate::scenario::execute_controllers(
            &sc,
            controllers,
            crate::runner::Recording::default(),
        );
        for (c, run) in controllers.iter().zip(runs) {
            rec.results.push(controller_result(c.name(), &starts, &run));
        }
        rec
    }

    /// Runs trial `i` again under `controller` alone, keeping what `record` asks for (a
    /// replay of a failure): the trial's scenario and run, and the result as its record
    /// scores it (equal to the study's, the runs being deterministic). `Err`: the draw is
    /// not a valid scenario.
    pub fn rerun_trial(
        &self,
        seed: u64,
        i: u64,
        controller: &ControllerChoice,
        record: crate::runner::Recording,
    ) -> Result<RerunTrial, String> {
        let (rec, sc) = self.trial_scenario(seed, i);
        let sc = sc?;
        let starts = sc.spec.perturbation_times();
        let run =
            crate::scenario::execute_controllers(&sc, std::slice::from_ref(controller), record)
                .pop()
                .expect("one run per controller");
        let result = controller_result(controller.name(), &starts, &run);
        Ok(RerunTrial {
            params: rec.params.into_iter().collect(),
            scenario: sc,
            run,
            result,
        })
    }
}

/// A study trial run again under one controller ([`Study::rerun_trial`]).
#[derive(Debug)]
pub struct RerunTrial {
    /// The drawn parameters, by name.
    pub params: Vec<(String, f64)>,
    /// The trial's scenario.
    pub scenario: LoadedScenario,
    /// Its run.
    pub run: Result<crate::scenario::ScenarioRun, crate::scenario::RunError>,
    /// Its result, as the study scores it.
    pub result: ControllerResult,
}

pub(super) fn fin(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// What one controller's run of a trial scores; `starts` are the perturbation times.
pub(super) fn controller_result(
    name: &str,
    starts: &[f64],
    run: &Result<crate::scenario::ScenarioRun, crate::scenario::RunError>,
) -> ControllerResult {
    match run {
        Err(e) => ControllerResult {
            controller: name.to_string(),
            success: false,
            outcome: None,
            error: Some(crate::model::one_line(&e.to_string())),
        },
        Ok(run) => {
            let o = &run.outcome;
            let min_margin = o
                .ticks
                .iter()
                .map(|t| t.min_true_margin)
                .fold(f64::INFINITY, f64::min);
            let failed: Vec<String> = run
                .checks
                .iter()
                .filter(|c| !c.pass)
                .map(|c| c.name.clone())
                .collect();
            let success = if run.checks.is_empty() {
                o.held
            } else {
                failed.is_empty()
            };
            ControllerResult {
                controller: name.to_string(),
                success,
                error: o.diverged.then(|| "the physics diverged".to_string()),
                outcome: Some(TrialMetrics {
                    result: o.outcome,
                    held: o.held,
                    dropped: o.dropped,
                    diverged: o.diverged,
                    max_slip: fin(o.max_slip),
                    contact_slip: fin(o.contact_slip),
                    final_slip: fin(o.final_slip),
                    min_margin: fin(min_margin),
                    recovered_after: o
                        .margin_recovered_at
                        .iter()
                        .zip(starts)
                        // To the microsecond: the step times carry float noise.
                        .map(|(r, t)| r.map(|r| ((r - t) * 1e6).round() / 1e6))
                        .collect(),
                    failed_checks: failed,
                    statuses: o
                        .statuses
                        .iter()
                        .map(|(k, v)| (k.name().to_string(), *v))
                        .collect(),
                    slip_flag: SlipFlagCounts {
                        tp: o.slip_score.confusion.true_positive,
                        fp: o.slip_score.confusion.false_positive,
                        fn_: o.slip_score.confusion.false_negative,
                        episodes: o.slip_score.episodes,
                        detected: o.slip_score.detected,
                        // To the microsecond, like the recovery times.
                        median_delay: o.slip_score.median_delay.map(|d| (d * 1e6).round() / 1e6),
                    },
                    settled_margin_share: o.settling.margin_share,
                    force_ripple: o.settling.force_ripple.and_then(fin),
                }),
            }
        }
    }
}
