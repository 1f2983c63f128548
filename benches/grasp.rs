//! The grasp tools of issue 15: the Ferrari–Canny ε of three and four contacts (the exact
//! six-dimensional hull of 24 and 32 cone-edge wrenches), and one grasp search (the Allegro's
//! index, middle and thumb on the 6 cm sphere of `allegro.toml`); and `slip.toml` end to end
//! with and without the per-tick ε (`scenario --quality`), to give its cost as a ratio.
//!
//! `cargo bench --bench grasp`

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Point3, Vector3};
use std::hint::black_box;
use tactile_grasp::model::HandModel;
use tactile_grasp::quality::{CONE_EDGES, Contact, grasp_quality};
use tactile_grasp::search::{SearchConfig, search};
use tactile_grasp::sim::ObjectShape;

fn on_sphere(n: usize) -> Vec<Contact> {
    (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            let p = Vector3::new(a.cos(), a.sin(), 0.3 * (i as f64 - 1.0)).normalize() * 0.03;
            Contact {
                point: Point3::from(p),
                normal: -p.normalize(),
            }
        })
        .collect()
}

fn quality(c: &mut Criterion) {
    let mut g = c.benchmark_group("grasp_quality");
    for n in [3, 4] {
        let contacts = on_sphere(n);
        g.bench_function(format!("{n}_contacts_{CONE_EDGES}_edges"), |b| {
            b.iter(|| grasp_quality(black_box(&contacts), 0.8, CONE_EDGES, None))
        });
    }
    g.finish();
}

fn grasp_search(c: &mut Criterion) {
    let hand = HandModel::load("assets/hands/allegro/hand.toml").unwrap();
    let cfg = SearchConfig {
        pads: vec![0, 1, 3],
        ..Default::default()
    };
    let at = Isometry3::translation(0.1162, 0.0440, -0.0240);
    let sphere = ObjectShape::Sphere { radius: 0.03 };
    let mut g = c.benchmark_group("grasp_search");
    g.sample_size(10);
    g.bench_function("allegro_sphere_3_pads", |b| {
        b.iter(|| search(&hand, &sphere, black_box(&at), &cfg).unwrap())
    });
    g.finish();
}

fn quality_per_tick(c: &mut Criterion) {
    use tactile_grasp::runner::Recording;
    let sc = tactile_grasp::scenario::load(std::path::Path::new("scenarios/slip.toml")).unwrap();
    let stop = std::sync::atomic::AtomicBool::new(false);
    let mut g = c.benchmark_group("slip_scenario");
    g.sample_size(10);
    for (name, record) in [
        ("taxels", Recording::SCENARIO),
        ("taxels_and_quality", Recording::ALL),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| tactile_grasp::scenario::execute_with(&sc, &stop, record).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, quality, grasp_search, quality_per_tick);
criterion_main!(benches);
