//! Issue 2, part 3: kinematics against central finite differences and against Rapier.

use nalgebra::{Isometry3, Matrix3xX, Point3, Vector3};
use rand::{RngExt, SeedableRng, rngs::StdRng};
use tactile_grasp::model::{HandModel, Kinematics};
use tactile_grasp::sim::{HandPlacement, World, WorldConfig};

const HANDS: [&str; 3] = [
    "assets/hands/four_finger/hand.toml",
    "assets/hands/three_finger/hand.toml",
    "assets/hands/allegro/hand.toml",
];

fn random_q(hand: &HandModel, rng: &mut StdRng) -> Vec<f64> {
    hand.joints
        .iter()
        .map(|j| {
            let (lo, hi) = (j.lower.max(-3.0), j.upper.min(3.0));
            rng.random_range(lo..=hi)
        })
        .collect()
}

#[test]
fn jacobians_match_central_finite_differences_on_every_hand() {
    let mut rng = StdRng::seed_from_u64(7);
    for path in HANDS {
        let hand = HandModel::load(path).unwrap();
        let kin = Kinematics::new(&hand);
        let n = hand.num_joints();
        let mut jc = Matrix3xX::zeros(n);
        let mut jn = Matrix3xX::zeros(n);
        let mut worst: f64 = 0.0;
        for _ in 0..20 {
            let q = random_q(&hand, &mut rng);
            let poses = kin.poses(&q);
            // Every body, a point and a direction fixed on it (pads included).
            for b in 1..hand.bodies.len() {
                let local_p = Point3::new(0.01, -0.02, 0.03);
                let local_d = Vector3::new(0.3, -0.5, 0.8).normalize();
                let p = poses.bodies[b] * local_p;
                let d = poses.bodies[b] * local_d;
                kin.point_jacobian(&poses, b, &p, &mut jc);
                kin.direction_jacobian(&poses, b, &d, &mut jn);
                let h = 1e-6;
                for j in 0..n {
                    let mut qp = q.clone();
                    let mut qm = q.clone();
                    qp[j] += h;
                    qm[j] -= h;
                    let (pp, pm) = (kin.poses(&qp), kin.poses(&qm));
                    let fd_p = (pp.bodies[b] * local_p - pm.bodies[b] * local_p) / (2.0 * h);
                    let fd_d = (pp.bodies[b] * local_d - pm.bodies[b] * local_d) / (2.0 * h);
                    worst = worst
                        .max((fd_p - jc.column(j)).amax())
                        .max((fd_d - jn.column(j)).amax());
                }
            }
        }
        assert!(worst <= 1e-6, "{path}: max |J - J_fd| = {worst:e}");
    }
}

#[test]
fn forward_kinematics_matches_rapier_after_the_world_moved_the_joints() {
    let mut rng = StdRng::seed_from_u64(11);
    for path in HANDS {
        let hand = HandModel::load(path).unwrap();
        let kin = Kinematics::new(&hand);
        let placement = HandPlacement {
            pose: Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.3, -0.4, 0.5)),
            ..Default::default()
        };
        let config = WorldConfig {
            gravity: [0.0; 3],
            ..Default::default()
        };
        let mut world = World::new(&config, &hand, &placement).unwrap();
        // Drive the joints to a random configuration well inside the limits.
        let target: Vec<f64> = random_q(&hand, &mut rng)
            .iter()
            .zip(&hand.joints)
            .map(|(v, j)| {
                let mid = 0.5 * (j.lower.max(-3.0) + j.upper.min(3.0));
                mid + 0.6 * (v - mid)
            })
            .collect();
        world.set_joint_targets(&target).unwrap();
        for _ in 0..1500 {
            world.step();
        }
        let q = world.joint_positions();
        let moved = (&q - &hand.poses["open"]).amax();
        assert!(moved > 0.1, "{path}: joints did not move ({moved})");
        let poses = kin.poses(q.as_slice());
        let palm = world.palm_pose();
        let (mut dp, mut dr): (f64, f64) = (0.0, 0.0);
        for b in 0..hand.bodies.len() {
            let ours = palm * poses.bodies[b];
            let rapier = world.body_pose(b);
            dp = dp.max((ours.translation.vector - rapier.translation.vector).norm());
            dr = dr.max(ours.rotation.angle_to(&rapier.rotation));
        }
        assert!(
            dp <= 1e-5 && dr <= 1e-5,
            "{path}: position error {dp:e} m, rotation error {dr:e} rad"
        );
        // And the servos reached their targets (a consistency check of the joint angle sign).
        let err = q
            .iter()
            .zip(&target)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 0.02, "{path}: servo error {err}");
    }
}

#[test]
fn a_world_built_at_a_nonzero_initial_configuration_starts_there() {
    let mut rng = StdRng::seed_from_u64(5);
    for path in HANDS {
        let hand = HandModel::load(path).unwrap();
        let kin = Kinematics::new(&hand);
        let q0 = nalgebra::DVector::from_vec(random_q(&hand, &mut rng));
        let placement = HandPlacement {
            pose: Isometry3::translation(0.0, 0.0, 0.5),
            q0: Some(q0.clone()),
            ..Default::default()
        };
        let world = World::new(&WorldConfig::default(), &hand, &placement).unwrap();
        let q = world.joint_positions();
        assert!(
            (&q - &q0).amax() < 1e-6,
            "{path}: joint coordinates {q} vs {q0}"
        );
        let poses = kin.poses(q0.as_slice());
        for b in 0..hand.bodies.len() {
            let d = (placement.pose * poses.bodies[b]).translation.vector
                - world.body_pose(b).translation.vector;
            assert!(d.norm() < 1e-5, "{path}: body {b} placed {d:?} off");
        }
    }
}
