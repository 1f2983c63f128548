//! The statistics of a study: success rates with Wilson intervals, paired McNemar tests,
//! spreads and robustness curves; `curves.csv` and the printed table.

use super::*;

/// Per-controller statistics.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ControllerStats {
    /// The controller.
    pub controller: String,
    /// Valid trials.
    pub trials: u64,
    /// Trials that met every expectation.
    pub successes: u64,
    /// successes / trials.
    pub rate: f64,
    /// Wilson 95% interval of the rate.
    pub ci95: [f64; 2],
    /// Trials where the object was held.
    pub held: u64,
    /// Trials that errored (panic, failed setup, diverged); counted as failures.
    pub errors: u64,
    /// Largest displacement per trial, m.
    pub max_slip: Option<Spread>,
    /// Largest sliding at a pad per trial, m.
    pub contact_slip: Option<Spread>,
    /// Least true friction margin per trial, N.
    pub min_margin: Option<Spread>,
    /// Time for the true margin to come back after the first perturbation, s (trials where
    /// it came back).
    pub recovery_time: Option<Spread>,
    /// Trials where the margin never came back after the first perturbation.
    pub never_recovered: u64,
    /// Slip flag precision pooled over every pad-tick of every trial (`None`: nothing
    /// flagged).
    pub slip_precision: Option<f64>,
    /// Slip flag recall, pooled likewise (`None`: nothing slid).
    pub slip_recall: Option<f64>,
    /// Episodes of true slip, over all trials.
    pub slip_episodes: u64,
    /// Of those, detected.
    pub slip_detected: u64,
    /// Per-trial median detection delays, s.
    pub slip_delay: Option<Spread>,
}

/// A paired comparison of two controllers over the same trials.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PairStats {
    /// First controller.
    pub a: String,
    /// Second controller.
    pub b: String,
    /// Both succeeded.
    pub both: u64,
    /// Only `a` succeeded.
    pub only_a: u64,
    /// Only `b` succeeded.
    pub only_b: u64,
    /// Neither did.
    pub neither: u64,
    /// Success rate of `a` minus that of `b`.
    pub difference: f64,
    /// Exact two-sided McNemar p-value.
    pub p_value: f64,
}

/// One bin of a robustness curve.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct BinEdge {
    /// Lower edge.
    pub lo: f64,
    /// Upper edge.
    pub hi: f64,
    /// Where it is plotted (geometric centre for log-uniform).
    pub centre: f64,
}

/// One controller's count in one bin.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct BinCount {
    /// Trials in the bin.
    pub n: u64,
    /// Successes.
    pub successes: u64,
    /// successes / n (NaN-free: 0 for an empty bin).
    pub rate: f64,
    /// Wilson 95% interval.
    pub ci95: [f64; 2],
}

/// Success against one sampled parameter, binned.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Curve {
    /// The parameter.
    pub param: String,
    /// The bins.
    pub bins: Vec<BinEdge>,
    /// Per controller: counts per bin.
    pub controllers: Vec<(String, Vec<BinCount>)>,
}

/// The statistics of a study (`summary.json`): a pure function of the study description
/// and the records.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary {
    /// The study (shard included).
    pub study: StudyInfo,
    /// Trials finished.
    pub trials_done: u64,
    /// Trials whose draw was not a valid scenario (left out).
    pub invalid_draws: u64,
    /// Trials in the statistics.
    pub valid_trials: u64,
    /// Per controller.
    pub controllers: Vec<ControllerStats>,
    /// Every pair of controllers.
    pub paired: Vec<PairStats>,
    /// Robustness curves, one per parameter.
    pub curves: Vec<Curve>,
}

pub(super) fn bins_for(p: &ParamSpec, n: usize) -> Vec<BinEdge> {
    use crate::scenario::DistKind;
    if p.dist == DistKind::Choice {
        let mut v = p.values.clone().unwrap_or_default();
        v.sort_by(f64::total_cmp);
        v.dedup();
        return v
            .into_iter()
            .map(|x| BinEdge {
                lo: x,
                hi: x,
                centre: x,
            })
            .collect();
    }
    let (lo, hi) = p.range();
    let log = p.dist == DistKind::LogUniform;
    let at = |k: usize| {
        let f = k as f64 / n as f64;
        if log {
            (lo.ln() + f * (hi.ln() - lo.ln())).exp()
        } else {
            lo + f * (hi - lo)
        }
    };
    (0..n)
        .map(|k| {
            let (a, b) = (at(k), at(k + 1));
            BinEdge {
                lo: a,
                hi: b,
                centre: if log { (a * b).sqrt() } else { 0.5 * (a + b) },
            }
        })
        .collect()
}

pub(super) fn bin_of(p: &ParamSpec, edges: &[BinEdge], x: f64) -> usize {
    use crate::scenario::DistKind;
    if p.dist == DistKind::Choice {
        return edges
            .iter()
            .position(|e| e.lo == x)
            .unwrap_or(edges.len() - 1);
    }
    // Values beyond the ends (an untruncated normal's tails) fall in the end bins.
    edges
        .iter()
        .position(|e| x < e.hi)
        .unwrap_or(edges.len() - 1)
}

/// The statistics of a set of records.
pub fn summarize(info: &StudyInfo, records: &[&TrialRecord]) -> Summary {
    let valid: Vec<&TrialRecord> = records
        .iter()
        .copied()
        .filter(|r| r.invalid.is_none() && r.results.len() == info.controllers.len())
        .collect();
    fn result(r: &TrialRecord, c: usize) -> &ControllerResult {
        &r.results[c]
    }
    let controllers = info
        .controllers
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let rs: Vec<&ControllerResult> = valid.iter().map(|r| result(r, c)).collect();
            let n = rs.len() as u64;
            let k = rs.iter().filter(|r| r.success).count() as u64;
            let outs: Vec<&TrialMetrics> = rs.iter().filter_map(|r| r.outcome.as_ref()).collect();
            let first_p = |m: &TrialMetrics| m.recovered_after.first().copied();
            ControllerStats {
                controller: name.clone(),
                trials: n,
                successes: k,
                rate: if n > 0 { k as f64 / n as f64 } else { 0.0 },
                ci95: wilson(k, n, Z95).into(),
                held: outs.iter().filter(|m| m.held).count() as u64,
                errors: rs.iter().filter(|r| r.error.is_some()).count() as u64,
                max_slip: Spread::of(outs.iter().filter_map(|m| m.max_slip)),
                contact_slip: Spread::of(outs.iter().filter_map(|m| m.contact_slip)),
                min_margin: Spread::of(outs.iter().filter_map(|m| m.min_margin)),
                recovery_time: Spread::of(outs.iter().filter_map(|m| first_p(m).flatten())),
                never_recovered: outs
                    .iter()
                    .filter(|m| matches!(first_p(m), Some(None)))
                    .count() as u64,
                slip_precision: {
                    let (tp, fp) = outs
                        .iter()
                        .fold((0, 0), |(a, b), m| (a + m.slip_flag.tp, b + m.slip_flag.fp));
                    (tp + fp > 0).then(|| tp as f64 / (tp + fp) as f64)
                },
                slip_recall: {
                    let (tp, fn_) = outs.iter().fold((0, 0), |(a, b), m| {
                        (a + m.slip_flag.tp, b + m.slip_flag.fn_)
                    });
                    (tp + fn_ > 0).then(|| tp as f64 / (tp + fn_) as f64)
                },
                slip_episodes: outs.iter().map(|m| m.slip_flag.episodes).sum(),
                slip_detected: outs.iter().map(|m| m.slip_flag.detected).sum(),
                slip_delay: Spread::of(outs.iter().filter_map(|m| m.slip_flag.median_delay)),
            }
        })
        .collect();
    let mut paired = Vec::new();
    for a in 0..info.controllers.len() {
        for b in a + 1..info.controllers.len() {
            let (mut both, mut oa, mut ob, mut neither) = (0, 0, 0, 0);
            for r in &valid {
                match (result(r, a).success, result(r, b).success) {
                    (true, true) => both += 1,
                    (true, false) => oa += 1,
                    (false, true) => ob += 1,
                    (false, false) => neither += 1,
                }
            }
            let n = valid.len().max(1) as f64;
            paired.push(PairStats {
                a: info.controllers[a].clone(),
                b: info.controllers[b].clone(),
                both,
                only_a: oa,
                only_b: ob,
                neither,
                difference: (oa as f64 - ob as f64) / n,
                p_value: mcnemar_exact(oa, ob),
            });
        }
    }
    let curves = info
        .params
        .iter()
        .map(|p| {
            let edges = bins_for(p, info.bins);
            let controllers = info
                .controllers
                .iter()
                .enumerate()
                .map(|(c, name)| {
                    let mut n = vec![0u64; edges.len()];
                    let mut k = vec![0u64; edges.len()];
                    for r in &valid {
                        if let Some(&x) = r.params.get(p.label()) {
                            let b = bin_of(p, &edges, x);
                            n[b] += 1;
                            k[b] += result(r, c).success as u64;
                        }
                    }
                    let counts = n
                        .iter()
                        .zip(&k)
                        .map(|(&n, &k)| BinCount {
                            n,
                            successes: k,
                            rate: if n > 0 { k as f64 / n as f64 } else { 0.0 },
                            ci95: wilson(k, n, Z95).into(),
                        })
                        .collect();
                    (name.clone(), counts)
                })
                .collect();
            Curve {
                param: p.label().to_string(),
                bins: edges,
                controllers,
            }
        })
        .collect();
    Summary {
        study: info.clone(),
        trials_done: records.len() as u64,
        invalid_draws: records.iter().filter(|r| r.invalid.is_some()).count() as u64,
        valid_trials: valid.len() as u64,
        controllers,
        paired,
        curves,
    }
}

/// `curves.csv`: one row per parameter, bin and controller.
pub fn curves_csv(s: &Summary) -> String {
    let mut out =
        String::from("param,bin,lo,hi,centre,controller,n,successes,rate,ci95_lo,ci95_hi\n");
    for c in &s.curves {
        for (name, counts) in &c.controllers {
            for (b, (e, k)) in c.bins.iter().zip(counts).enumerate() {
                out.push_str(&format!(
                    "{},{b},{},{},{},{name},{},{},{},{},{}\n",
                    c.param, e.lo, e.hi, e.centre, k.n, k.successes, k.rate, k.ci95[0], k.ci95[1]
                ));
            }
        }
    }
    out
}

/// The short table printed on stdout.
pub fn table(s: &Summary) -> String {
    let mm = |x: &Option<Spread>, f: fn(&Spread) -> f64| {
        x.as_ref()
            .map(|s| format!("{:.1}", f(s) * 1e3))
            .unwrap_or_else(|| "-".into())
    };

    let mut out = format!(
        "{} trials ({} invalid draws left out), seed {}\n",
        s.trials_done, s.invalid_draws, s.study.seed
    );
    out.push_str(&format!(
        "{:<10} {:>9} {:>15} {:>16} {:>16} {:>17} {:>6}\n",
        "controller",
        "success",
        "95% CI",
        "slip mm p50/p95",
        "pad mm p50/p95",
        "margin back, p50",
        "errors"
    ));
    for c in &s.controllers {
        out.push_str(&format!(
            "{:<10} {:>9} {:>15} {:>16} {:>16} {:>17} {:>6}\n",
            c.controller,
            format!("{}/{}", c.successes, c.trials),
            format!("[{:.2}, {:.2}]", c.ci95[0], c.ci95[1]),
            format!(
                "{}/{}",
                mm(&c.max_slip, |s| s.median),
                mm(&c.max_slip, |s| s.p95)
            ),
            format!(
                "{}/{}",
                mm(&c.contact_slip, |s| s.median),
                mm(&c.contact_slip, |s| s.p95)
            ),
            match &c.recovery_time {
                Some(r) => format!("{}/{} {:.2} s", r.n, c.trials, r.median),
                None => "-".into(),
            },
            c.errors
        ));
    }
    let pct = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{:.0}%", v * 100.0));
    for c in &s.controllers {
        out.push_str(&format!(
            "{:<10} slip flag: precision {}, recall {}, {}/{} episodes detected, delay p50 {}\n",
            c.controller,
            pct(c.slip_precision),
            pct(c.slip_recall),
            c.slip_detected,
            c.slip_episodes,
            c.slip_delay
                .as_ref()
                .map_or("-".to_string(), |d| format!("{:.0} ms", d.median * 1e3)),
        ));
    }
    for p in &s.paired {
        out.push_str(&format!(
            "{} vs {}: {:+.3} success (only {} {}, only {} {}), McNemar p = {:.3e}\n",
            p.a, p.b, p.difference, p.a, p.only_a, p.b, p.only_b, p.p_value
        ));
    }
    out
}
