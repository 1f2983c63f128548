//! FK plus the point and direction Jacobians of every fingertip pad (issue 2 figures).
//!
//! `cargo bench --bench kinematics`

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3xX, Point3, Vector3};
use std::hint::black_box;
use tactile_grasp::model::{HandModel, Kinematics, LinkPoses};

fn fk_and_jacobians(c: &mut Criterion) {
    let mut g = c.benchmark_group("fk_and_pad_jacobians");
    for (name, path) in [
        ("four_finger", "assets/hands/four_finger/hand.toml"),
        ("three_finger", "assets/hands/three_finger/hand.toml"),
        ("allegro", "assets/hands/allegro/hand.toml"),
    ] {
        let hand = HandModel::load(path).unwrap();
        let kin = Kinematics::new(&hand);
        let n = hand.num_joints();
        let q: Vec<f64> = hand
            .joints
            .iter()
            .map(|j| 0.5 * (j.lower + j.upper))
            .collect();
        let mut poses = LinkPoses::default();
        let mut jc = Matrix3xX::zeros(n);
        let mut jn = Matrix3xX::zeros(n);
        let pads: Vec<_> = hand.pads.iter().map(|p| (p.body, p.pose_in_body)).collect();
        g.bench_function(name, |b| {
            b.iter(|| {
                kin.forward(black_box(&q), &mut poses);
                let mut acc = 0.0;
                for (body, local) in &pads {
                    let pose = poses.bodies[*body] * local;
                    let p = Point3::from(pose.translation.vector);
                    let nrm = pose.rotation * Vector3::z();
                    kin.point_jacobian(&poses, *body, &p, &mut jc);
                    kin.direction_jacobian(&poses, *body, &nrm, &mut jn);
                    acc += jc[(0, 0)] + jn[(1, 1)];
                }
                black_box(acc)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, fk_and_jacobians);
criterion_main!(benches);
