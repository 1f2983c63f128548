//! Issue 3, part 3: each term of the sensor model has the statistics it is configured
//! with; same seed, same maps to the bit; pads draw from independent streams.

use tactile_grasp::model::HandModel;
use tactile_grasp::tactile::{PadMap, PadSensor, Reading, SensorModel, TactileSystem};

const DT: f64 = 0.001;

fn constant(n: usize, v: f64) -> PadMap {
    PadMap {
        pressure: vec![v; n],
        shear: Vec::new(),
    }
}

fn mean_var(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (
        m,
        x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0),
    )
}

#[test]
fn additive_noise_has_zero_mean_and_the_configured_variance() {
    let model = SensorModel {
        noise_std: 50.0,
        ..Default::default()
    };
    let mut s = PadSensor::new(&model, 8, 8, false, 1);
    let truth = constant(64, 1000.0);
    let mut r = Reading::zeros(64, false);
    let mut dev = Vec::new();
    for _ in 0..5000 {
        s.step(&truth, DT, &mut r);
        dev.extend(r.pressure().iter().map(|p| p - 1000.0));
    }
    let (m, v) = mean_var(&dev);
    let n = dev.len() as f64;
    assert!(m.abs() < 4.0 * 50.0 / n.sqrt(), "mean {m}");
    // Sampling sd of the variance estimate: sigma^2 sqrt(2/n).
    assert!(
        (v - 2500.0).abs() < 4.0 * 2500.0 * (2.0 / n).sqrt(),
        "variance {v}"
    );
}

#[test]
fn gain_mismatch_is_drawn_once_with_the_configured_spread() {
    let model = SensorModel {
        gain_std: 0.1,
        ..Default::default()
    };
    let mut s = PadSensor::new(&model, 32, 32, false, 2);
    let truth = constant(1024, 1000.0);
    let mut r = Reading::zeros(1024, false);
    s.step(&truth, DT, &mut r);
    let g: Vec<f64> = r.pressure().iter().map(|p| p / 1000.0).collect();
    let (m, v) = mean_var(&g);
    assert!((m - 1.0).abs() < 4.0 * 0.1 / 32.0, "mean gain {m}");
    assert!((v.sqrt() - 0.1).abs() < 0.1 * 0.1, "gain sd {}", v.sqrt());
    // Drawn once: the next sample is identical.
    let first = r.pressure().to_vec();
    s.step(&truth, DT, &mut r);
    assert_eq!(first, r.pressure());
}

#[test]
fn bias_drift_is_a_random_walk_with_variance_growing_linearly() {
    let model = SensorModel {
        drift_std: 100.0,
        ..Default::default()
    };
    let mut s = PadSensor::new(&model, 32, 32, false, 3);
    let truth = constant(1024, 0.0);
    let mut r = Reading::zeros(1024, false);
    let mut var_at = Vec::new();
    for step in 1..=2000 {
        s.step(&truth, DT, &mut r);
        if step == 250 || step == 2000 {
            var_at.push(mean_var(r.pressure()).1);
        }
    }
    // Var = drift^2 t: 2500 Pa^2 at 0.25 s, 20000 Pa^2 at 2 s (1024 walks: ~9% sampling sd).
    assert!((var_at[0] - 2500.0).abs() < 0.3 * 2500.0, "{var_at:?}");
    assert!((var_at[1] - 20000.0).abs() < 0.3 * 20000.0, "{var_at:?}");
}

#[test]
fn crosstalk_leaks_to_the_four_neighbours_and_conserves_the_signal() {
    let model = SensorModel {
        crosstalk: 0.05,
        ..Default::default()
    };
    let mut s = PadSensor::new(&model, 5, 5, false, 4);
    let mut truth = constant(25, 0.0);
    truth.pressure[12] = 1000.0;
    let mut r = Reading::zeros(25, false);
    s.step(&truth, DT, &mut r);
    let p = r.pressure();
    assert!((p[12] - 800.0).abs() < 1e-9);
    for k in [7, 11, 13, 17] {
        assert!((p[k] - 50.0).abs() < 1e-9, "neighbour {k}: {}", p[k]);
    }
    assert!((p.iter().sum::<f64>() - 1000.0).abs() < 1e-9);
}

#[test]
fn quantisation_rounds_to_levels_and_saturates() {
    let model = SensorModel {
        adc_bits: Some(8),
        full_scale: 2550.0,
        ..Default::default()
    };
    let mut s = PadSensor::new(&model, 1, 4, false, 5);
    let truth = PadMap {
        pressure: vec![1234.0, 5000.0, -20.0, 1236.0],
        shear: Vec::new(),
    };
    let mut r = Reading::zeros(4, false);
    s.step(&truth, DT, &mut r);
    assert_eq!(r.pressure(), &[1230.0, 2550.0, 0.0, 1240.0]);
}

#[test]
fn dead_and_stuck_taxels_take_their_share_and_their_values() {
    let model = SensorModel {
        dead_fraction: 0.25,
        stuck_fraction: 0.1,
        stuck_value: 500.0,
        ..Default::default()
    };
    let mut s = PadSensor::new(&model, 32, 32, false, 6);
    let truth = constant(1024, 1000.0);
    let mut r = Reading::zeros(1024, false);
    s.step(&truth, DT, &mut r);
    let dead = r.pressure().iter().filter(|p| **p == 0.0).count() as f64;
    let stuck = r.pressure().iter().filter(|p| **p == 500.0).count() as f64;
    let sd = |p: f64| (1024.0 * p * (1.0 - p)).sqrt();
    assert!((dead - 256.0).abs() < 4.0 * sd(0.25), "dead {dead}");
    assert!((stuck - 102.4).abs() < 4.0 * sd(0.1), "stuck {stuck}");
    assert_eq!(s.dead_taxels().len() as f64, dead);
}

#[test]
fn sample_rate_latency_and_lag_shape_the_time_response() {
    // Rate divisor 4: a new sample every 4 physics steps, held in between.
    let model = SensorModel {
        rate_divisor: 4,
        noise_std: 10.0,
        ..Default::default()
    };
    let mut s = PadSensor::new(&model, 1, 1, false, 7);
    let truth = constant(1, 100.0);
    let mut r = Reading::zeros(1, false);
    let mut new = Vec::new();
    let mut vals = Vec::new();
    for _ in 0..12 {
        new.push(s.step(&truth, DT, &mut r));
        vals.push(r.pressure()[0]);
    }
    assert_eq!(
        new,
        [
            true, false, false, false, true, false, false, false, true, false, false, false
        ]
    );
    assert!(vals[0] == vals[3] && vals[4] == vals[7] && vals[0] != vals[4]);

    // Latency 3 samples: a step at sample 10 shows at sample 13.
    let model = SensorModel {
        latency: 3,
        ..Default::default()
    };
    let mut s = PadSensor::new(&model, 1, 1, false, 8);
    let mut out = Vec::new();
    for i in 0..20 {
        let truth = constant(1, if i >= 10 { 1.0 } else { 0.0 });
        s.step(&truth, DT, &mut r);
        out.push(r.pressure()[0]);
    }
    assert_eq!(out.iter().position(|v| *v == 1.0), Some(13));

    // First-order lag, tau = 10 ms at dt = 1 ms: y_n = 1 - (1 - a)^n, a = dt / (tau + dt).
    let model = SensorModel {
        lag_tau: 0.01,
        ..Default::default()
    };
    let mut s = PadSensor::new(&model, 1, 1, false, 9);
    s.step(&constant(1, 0.0), DT, &mut r);
    for _ in 0..10 {
        s.step(&constant(1, 1.0), DT, &mut r);
    }
    let a: f64 = 0.001 / 0.011;
    let expected = 1.0 - (1.0 - a).powi(10);
    assert!((r.pressure()[0] - expected).abs() < 1e-12);
    assert!(
        (expected - (1.0 - (-1.0f64).exp())).abs() < 0.03,
        "close to the continuous 1 - 1/e"
    );
}

fn run_system(models: &[SensorModel], seed: u64) -> Vec<Vec<f64>> {
    // The four-finger hand's sensors, through the trial-level seeding, on a fixed true map.
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    let mut sys = TactileSystem::with_models(&hand, models, seed).unwrap();
    let maps: Vec<PadMap> = sys
        .synth
        .pads
        .iter()
        .map(|p| constant(p.layout.len(), 1000.0))
        .collect();
    let mut out = vec![Vec::new(); models.len()];
    for _ in 0..200 {
        sys.step_with_maps(&maps, DT);
        for (i, r) in sys.readings().iter().enumerate() {
            out[i].extend_from_slice(r.pressure());
        }
    }
    out
}

#[test]
fn same_seed_same_maps_and_each_pad_its_own_stream() {
    let noisy = SensorModel {
        noise_std: 30.0,
        gain_std: 0.05,
        drift_std: 10.0,
        dead_fraction: 0.1,
        ..Default::default()
    };
    let a = run_system(&vec![noisy.clone(); 4], 42);
    let b = run_system(&vec![noisy.clone(); 4], 42);
    assert!(
        a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .all(|(x, y)| x.to_bits() == y.to_bits()),
        "same seed must give the same bits"
    );
    let c = run_system(&vec![noisy.clone(); 4], 43);
    assert_ne!(a[0], c[0], "another seed, other draws");
    // Changing pad 1's noise leaves pad 0's draws untouched.
    let mut models = vec![noisy.clone(); 4];
    models[1].noise_std = 300.0;
    let d = run_system(&models, 42);
    assert_eq!(a[0], d[0]);
    assert_ne!(a[1], d[1]);
    // Pad streams are uncorrelated (white noise only: random walks correlate spuriously).
    let white = SensorModel {
        noise_std: 30.0,
        ..Default::default()
    };
    let w = run_system(&vec![white; 4], 42);
    let x: Vec<f64> = w[0].iter().map(|v| v - 1000.0).collect();
    let y: Vec<f64> = w[2].iter().map(|v| v - 1000.0).collect();
    let (mx, vx) = mean_var(&x);
    let (my, vy) = mean_var(&y);
    let cov = x
        .iter()
        .zip(&y)
        .map(|(a, b)| (a - mx) * (b - my))
        .sum::<f64>()
        / (x.len() as f64 - 1.0);
    let corr = cov / (vx * vy).sqrt();
    // 12800 pairs: the sampling sd of a zero correlation is ~0.009.
    assert!(corr.abs() < 0.04, "pads 0 and 2 correlate: {corr}");
}

#[test]
fn invalid_sensor_settings_are_refused_by_name() {
    let hand = HandModel::load("assets/hands/four_finger/hand.toml").unwrap();
    for (m, field) in [
        (
            SensorModel {
                noise_std: -1.0,
                ..Default::default()
            },
            "noise_std",
        ),
        (
            SensorModel {
                crosstalk: 0.3,
                ..Default::default()
            },
            "crosstalk",
        ),
        (
            SensorModel {
                dead_fraction: 1.5,
                ..Default::default()
            },
            "dead_fraction",
        ),
        (
            SensorModel {
                rate_divisor: 0,
                ..Default::default()
            },
            "rate_divisor",
        ),
        (
            SensorModel {
                adc_bits: Some(0),
                ..Default::default()
            },
            "adc_bits",
        ),
        (
            SensorModel {
                lag_tau: f64::NAN,
                ..Default::default()
            },
            "lag_tau",
        ),
    ] {
        let e = TactileSystem::new(&hand, &m, 1).unwrap_err();
        assert_eq!(e.key, format!("pads.index.{field}"), "{e}");
    }
}
