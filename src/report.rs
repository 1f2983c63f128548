//! Run directories: `summary.json` (deterministic), `timing.json` (wall clock),
//! `timeseries.csv` (one row per control tick), `taxels.npy` (ticks × pads × taxels). Files are written to a temporary name and
//! renamed, so a half-written file never looks complete.

use crate::runner::TrialOutcome;
use crate::scenario::{Check, Scenario};
use serde_json::json;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why outputs could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{}: cannot write: {source}", path.display())]
pub struct ReportError {
    /// The file or folder.
    pub path: PathBuf,
    /// The OS error.
    pub source: std::io::Error,
}

/// Writes `bytes` to `path` through a temporary file and a rename (synced first), so a
/// half-written file never appears under its name.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    let tmp = path.with_extension("partial");
    let e = |source| ReportError {
        path: path.to_path_buf(),
        source,
    };
    let mut f = std::fs::File::create(&tmp).map_err(e)?;
    f.write_all(bytes).map_err(e)?;
    f.sync_all().map_err(e)?;
    std::fs::rename(&tmp, path).map_err(e)
}

/// Creates the run directory (and checks it is writable).
pub fn prepare_dir(dir: &Path) -> Result<(), ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError {
        path: dir.to_path_buf(),
        source,
    })?;
    write_atomic(&dir.join(".write-test"), b"")?;
    std::fs::remove_file(dir.join(".write-test")).map_err(|source| ReportError {
        path: dir.to_path_buf(),
        source,
    })
}

/// The deterministic summary of a run.
pub fn summary(
    scenario_path: &Path,
    spec: &Scenario,
    o: &TrialOutcome,
    checks: &[Check],
) -> serde_json::Value {
    let pads = if o.ticks.is_empty() { 0 } else { o.pads };
    let mut est = Vec::new();
    for p in 0..pads {
        let ticks: Vec<_> = (0..o.ticks.len())
            .map(|k| &o.errors(k)[p])
            .filter(|e| e.true_f_n > 0.0)
            .collect();
        let n = ticks.len().max(1) as f64;
        est.push(json!({
            "pad": p,
            "ticks_in_contact": ticks.len(),
            "mean_abs_f_n_rel_error": ticks.iter().map(|e| e.f_n_rel.abs()).sum::<f64>() / n,
            "mean_cop_error_mm": ticks.iter().map(|e| e.cop_mm).sum::<f64>() / n,
            "mean_shear_error_n": ticks.iter().map(|e| e.shear_n).sum::<f64>() / n,
            "mean_abs_gamma_error_n": ticks.iter().map(|e| e.gamma_n.abs()).sum::<f64>() / n,
        }));
    }
    let statuses: serde_json::Map<String, serde_json::Value> = o
        .statuses
        .iter()
        .map(|(k, v)| (k.name().to_string(), json!(v)))
        .collect();
    let c = &o.slip_confusion;
    let mut s = json!({
        "scenario": scenario_path.display().to_string(),
        "description": spec.description,
        "controller": o.controller,
        "seed": spec.seed,
        "passed": checks.iter().all(|c| c.pass),
        "checks": checks,
        "outcome": {
            "result": o.outcome.name(),
            "held": o.held,
            "dropped": o.dropped,
            "diverged": o.diverged,
            "pads_in_contact": o.pads_in_contact,
            "unsensed_contacts": o.unsensed_contacts,
            "max_unsensed_force_n": o.max_unsensed_force,
            "max_slip_mm": o.max_slip * 1e3,
            "final_slip_mm": o.final_slip * 1e3,
            "max_contact_slip_mm": o.contact_slip * 1e3,
            "max_finger_displacement_mm": o.finger_displacement * 1e3,
            "margin_recovered_at_s": o.margin_recovered_at,
            "settled": {
                "ticks": o.settling.ticks,
                "margin_share": o.settling.margin_share,
                "force_ripple": o.settling.force_ripple,
            },
            "min_true_margin_n": o.ticks.iter().map(|t| t.min_true_margin).fold(f64::INFINITY, f64::min),
            "control_ticks": o.ticks.len(),
            "physics_steps": o.steps,
            "controller_statuses": statuses,
            "slip_flag": {
                "true_positive": c.true_positive, "false_positive": c.false_positive,
                "true_negative": c.true_negative, "false_negative": c.false_negative,
                "precision": o.slip_score.precision,
                "recall": o.slip_score.recall,
                "episodes": o.slip_score.episodes,
                "episodes_detected": o.slip_score.detected,
                "median_delay_s": o.slip_score.median_delay,
                "max_delay_s": o.slip_score.max_delay,
            },
            "mu_belief": o.mu_belief,
            "plan_error_mm": o.plan_error.map(|e| e * 1e3),
            "grasp_quality": {
                "epsilon_planned": o.quality.planned,
                "epsilon_estimated": o.quality.estimated,
                "epsilon_true": o.quality.truth,
            },
        },
        "estimation": est,
        "versions": {
            "tactile-grasp": env!("CARGO_PKG_VERSION"),
            "rapier3d": "0.36", "parry3d": "0.31", "clarabel": "0.11",
        },
        "scenario_echo": spec,
    });
    if o.interrupted {
        // Only when it applies: a complete run's summary is unchanged.
        s["incomplete"] = json!(true);
    }
    s
}

/// The per-tick CSV.
pub fn timeseries_csv(o: &TrialOutcome) -> String {
    let pads = if o.ticks.is_empty() { 0 } else { o.pads };
    let mut s = String::from(
        "time_s,slip_mm,min_true_margin_n,cost,dq_norm_rad,status,obj_x_m,obj_y_m,obj_z_m,obj_qw,obj_qx,obj_qy,obj_qz",
    );
    for p in 0..pads {
        for c in [
            "fn_est_n",
            "fn_true_n",
            "cop_err_mm",
            "shear_est_n",
            "shear_err_n",
            "gamma_est_n",
            "gamma_true_n",
            "h_est",
            "contact_est",
            "slip_est",
            "slip_true",
        ] {
            s.push_str(&format!(",pad{p}_{c}"));
        }
    }
    let quality = o
        .ticks
        .iter()
        .any(|t| t.quality_estimated.is_some() || t.quality_true.is_some());
    if quality {
        s.push_str(",epsilon_est,epsilon_true");
    }
    s.push('\n');
    for (k, t) in o.ticks.iter().enumerate() {
        s.push_str(&format!(
            "{:.4},{:.6},{:.6},{:.6e},{:.6e},{}",
            t.time,
            t.slip * 1e3,
            t.min_true_margin,
            t.cost,
            t.dq_norm,
            t.status.name()
        ));
        let (p, q) = (
            &t.object_pose.translation.vector,
            t.object_pose.rotation.quaternion(),
        );
        s.push_str(&format!(
            ",{:.7},{:.7},{:.7},{:.7},{:.7},{:.7},{:.7}",
            p.x, p.y, p.z, q.w, q.i, q.j, q.k
        ));
        for (e, r) in o.estimates(k).iter().zip(o.errors(k)) {
            s.push_str(&format!(
                ",{:.6},{:.6},{:.4},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{}",
                e.f_n,
                r.true_f_n,
                r.cop_mm,
                e.f_t.norm(),
                r.shear_n,
                e.gamma,
                r.true_gamma,
                e.h,
                e.in_contact as u8,
                e.slip as u8,
                r.true_slip as u8
            ));
        }
        if quality {
            let f = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
            s.push_str(&format!(
                ",{},{}",
                f(t.quality_estimated),
                f(t.quality_true)
            ));
        }
        s.push('\n');
    }
    s
}

/// The recorded taxel readings as a `.npy` array (float32, ticks × pads × taxels, Pa).
pub fn taxels_npy(o: &TrialOutcome) -> Vec<u8> {
    let (pads, taxels) = o.taxel_shape;
    let ticks = o.taxels.len().checked_div(pads * taxels).unwrap_or(0);
    let mut buf = Vec::new();
    use npyz::WriterBuilder;
    let mut w = npyz::WriteOptions::<f32>::new()
        .default_dtype()
        .shape(&[ticks as u64, pads as u64, taxels as u64])
        .writer(&mut buf)
        .begin_nd()
        .expect("in-memory writer");
    w.extend(o.taxels[..ticks * pads * taxels].iter().copied())
        .expect("in-memory writer");
    w.finish().expect("in-memory writer");
    buf
}

/// Writes `summary.json`, `timing.json`, `timeseries.csv` and (when recorded)
/// `taxels.npy` into `dir`.
pub fn write_run(
    dir: &Path,
    summary: &serde_json::Value,
    o: &TrialOutcome,
) -> Result<(), ReportError> {
    let timing = json!({
        "wall_time_s": o.wall_time,
        "physics_time_s": o.physics_time,
        "control_time_s": o.control_time,
        "simulated_to_wall": if o.wall_time > 0.0 { o.ticks.last().map_or(0.0, |t| t.time) / o.wall_time } else { 0.0 },
        "mean_control_us_per_tick": o.control_time / o.ticks.len().max(1) as f64 * 1e6,
    });
    write_atomic(&dir.join("timeseries.csv"), timeseries_csv(o).as_bytes())?;
    if !o.taxels.is_empty() {
        write_atomic(&dir.join("taxels.npy"), &taxels_npy(o))?;
    }
    write_atomic(
        &dir.join("timing.json"),
        serde_json::to_string_pretty(&timing)
            .expect("json")
            .as_bytes(),
    )?;
    // The summary last: its presence marks a complete run directory.
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(summary)
            .expect("json")
            .as_bytes(),
    )
}
