//! Issue 16's fidelity gate on the time step: the pull-out staircase (open loop) at the
//! default settings against a converged reference computed here, at dt = 0.25 ms with 16
//! inner PGS iterations. The slip onset's load over the pinch's friction capacity must be
//! within 5% of the reference's, and (stricter than the issue asks) the load the pinch
//! carries at the onset within 10%: the default dt of 1 ms measured 0.13% and 5.3%
//! (`scripts/dt_study.py`; 2 ms: 0.5% and 16%, which is why the default stays 1 ms).

use crate::common::tg;
use std::path::Path;

/// (onset time s, load N, load / capacity) of the staircase run at `dt`, `pgs`.
fn staircase(dt: f64, pgs: usize) -> (f64, f64, f64) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/pull_out_staircase.toml"))
        .unwrap()
        .replace("../assets/", &format!("{}/assets/", root.display()))
        .replace(
            "[hand]",
            &format!("[world]\ndt = {dt}\npgs_iterations = {pgs}\n\n[hand]"),
        )
        .replace(
            "[controller]\nname = \"open-loop\"",
            &format!(
                "[controller]\nname = \"open-loop\"\nrate_divisor = {}",
                (0.01 / dt).round() as usize
            ),
        );
    let dir = crate::common::tmp_dir("fidelity");
    let file = dir.join("s.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("run");
    let (code, o, e) = tg(&[
        "scenario",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(code == 0 || code == 1, "{o}{e}");
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let fn_cols: Vec<usize> = (0..head.len())
        .filter(|&k| head[k].ends_with("_fn_true_n"))
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let (t, s) = (col("time_s"), col("slip_mm"));
    for k in 1..rows.len() {
        if rows[k][t] > 0.2 && rows[k][s] > 0.5 {
            let prev = &rows[k - 1];
            let pull = 0.05 * (((prev[t] - 0.2) / 0.1 + 1e-9).floor() + 1.0);
            let load = 0.1 * 9.81 + pull;
            let capacity = 0.8 * fn_cols.iter().map(|&c| prev[c]).sum::<f64>();
            return (rows[k][t], load, load / capacity);
        }
    }
    panic!("the cube never slid at dt {dt}");
}

#[test]
fn the_default_time_step_keeps_the_pull_out_onset_of_a_converged_reference() {
    let (t_ref, load_ref, ratio_ref) = staircase(0.00025, 16);
    let (t, load, ratio) = staircase(0.001, 4);
    assert!(
        (ratio / ratio_ref - 1.0).abs() < 0.05,
        "onset load/capacity {ratio:.4} at 1 ms against {ratio_ref:.4} converged"
    );
    assert!(
        (load / load_ref - 1.0).abs() < 0.10,
        "onset at {t:.3} s, {load:.3} N at 1 ms against {t_ref:.3} s, {load_ref:.3} N converged"
    );
}
