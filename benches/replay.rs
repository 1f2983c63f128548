//! What a replay costs (`cargo bench --features replay --bench replay`): `slip.toml` run as
//! `scenario` runs it, without and with replay frames (at control-tick and physics rate),
//! the latter including writing the `.rrd`; and the two parts of the cost apart: the
//! trial keeping frames, and the writing alone.

use criterion::{Criterion, criterion_group, criterion_main};
use tactile_grasp::runner::{FrameRate, Recording};

fn replay(c: &mut Criterion) {
    let sc = tactile_grasp::scenario::load(std::path::Path::new("scenarios/slip.toml")).unwrap();
    let setup = sc.spec.setup(&sc.hand).unwrap();
    let objects = [setup.object.clone()];
    let stop = std::sync::atomic::AtomicBool::new(false);
    let file = std::env::temp_dir().join(format!("tg-bench-{}.rrd", std::process::id()));
    let ctx = tactile_grasp::replay::ReplayContext {
        title: "bench".into(),
        objects: &objects,
        perturbations: &sc.spec.perturbations,
        params: Vec::new(),
    };
    let mut g = c.benchmark_group("slip_replay");
    g.sample_size(10);
    g.bench_function("no_replay", |b| {
        b.iter(|| tactile_grasp::scenario::execute_with(&sc, &stop, Recording::SCENARIO).unwrap())
    });
    for (name, rate) in [
        ("control_rate", FrameRate::Control),
        ("physics_rate", FrameRate::Physics),
    ] {
        let record = Recording {
            frames: Some(rate),
            ..Recording::SCENARIO
        };
        g.bench_function(name, |b| {
            b.iter(|| {
                let run = tactile_grasp::scenario::execute_with(&sc, &stop, record).unwrap();
                tactile_grasp::replay::write(&file, &sc.hand, &run.outcome, &ctx).unwrap()
            })
        });
    }
    // The writing alone, from one recorded trial.
    let record = Recording {
        frames: Some(FrameRate::Control),
        ..Recording::SCENARIO
    };
    let run = tactile_grasp::scenario::execute_with(&sc, &stop, record).unwrap();
    g.bench_function("write_only_control_rate", |b| {
        b.iter(|| tactile_grasp::replay::write(&file, &sc.hand, &run.outcome, &ctx).unwrap())
    });
    // The trial with frames kept, nothing written.
    g.bench_function("frames_only_control_rate", |b| {
        b.iter(|| tactile_grasp::scenario::execute_with(&sc, &stop, record).unwrap())
    });
    g.finish();
    let _ = std::fs::remove_file(&file);
}

criterion_group!(benches, replay);
criterion_main!(benches);
