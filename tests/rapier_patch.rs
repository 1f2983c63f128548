//! Regression tests for the patches in `vendor/rapier3d` (see its `PATCHED.md`), against
//! independent expectations: the joint-space mass matrix assembled here from the bodies'
//! Jacobians and mass properties, and a world whose forward kinematics is run by hand.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6};
use rapier3d::parry::utils::SdpMatrix3;
use rapier3d::prelude::*;

/// A fixed base and a chain of `n` revolute links about alternating axes, each offset
/// 4 cm from its parent, with the joints displaced from zero so that the Jacobians are
/// dense. No gravity and no motion unless a test adds them.
fn chain(
    n: usize,
) -> (
    PhysicsWorld,
    Vec<MultibodyJointHandle>,
    Vec<RigidBodyHandle>,
) {
    let mut pw = PhysicsWorld::new();
    pw.gravity = Vector::ZERO;
    let base = pw.insert_body(RigidBodyBuilder::fixed().build());
    let mut parent = base;
    let mut joints = Vec::new();
    let mut links = Vec::new();
    for k in 0..n {
        let body = pw.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.04 * (k + 1) as f32, 0.0, 0.0))
                .build(),
        );
        let collider = ColliderBuilder::cuboid(0.015, 0.006 + 0.002 * k as f32, 0.004)
            .density(1000.0 + 300.0 * k as f32)
            .build();
        pw.insert_collider(collider, Some(body));
        let axis = [Vector::Z, Vector::Y, Vector::X][k % 3];
        let joint = RevoluteJointBuilder::new(axis)
            .local_anchor1(Vector::new(0.04, 0.0, 0.0))
            .contacts_enabled(false)
            .build();
        let h = pw
            .multibody_joints
            .insert(parent, body, joint, true)
            .expect("a tree");
        let (mb, link) = pw.multibody_joints.get_mut(h).expect("joint");
        mb.link_mut(link)
            .expect("link")
            .joint
            .apply_displacement(&[0.3 + 0.2 * k as f32]);
        joints.push(h);
        links.push(body);
        parent = body;
    }
    let (mb, _) = pw.multibody_joints.get_mut(joints[0]).expect("joint");
    mb.forward_kinematics(&pw.bodies, true);
    mb.update_rigid_bodies(&mut pw.bodies, true);
    (pw, joints, links)
}

fn na3(i: &SdpMatrix3<f32>) -> Matrix3<f64> {
    let (a, b, c, d, e, f) = (i.m11, i.m12, i.m13, i.m22, i.m23, i.m33);
    Matrix3::new(a, b, c, b, d, e, c, e, f).map(|x| x as f64)
}

#[test]
fn the_patched_mass_matrix_equals_jt_m_j_assembled_from_the_bodies() {
    let (mut pw, joints, links) = chain(4);
    let dt: f32 = 0.001;
    pw.integration_parameters.dt = dt;
    pw.integration_parameters.num_solver_iterations = 1;
    let damping: [f32; 4] = [0.02, 0.05, 0.01, 0.03];
    let (mb, _) = pw.multibody_joints.get_mut(joints[0]).expect("joint");
    mb.damping_mut().copy_from_slice(&damping);
    pw.step();
    let (mb, _) = pw.multibody_joints.get(joints[0]).expect("joint");
    let n = mb.ndofs();
    assert_eq!(n, 4);
    // M = Σ Jᵢᵀ diag(mᵢ, Iᵢ) Jᵢ over the links (the base has no dofs), plus the implicit
    // joint damping's dt · d on the diagonal.
    let mut m = DMatrix::<f64>::from_diagonal(&DVector::from_iterator(
        n,
        damping.iter().map(|d| (d * dt) as f64),
    ));
    for i in 0..mb.num_links() {
        let link = mb.link(i).expect("link");
        let rb = &pw.bodies[link.rigid_body_handle()];
        let props = rb.mass_properties();
        let mass = props.effective_mass();
        let inertia = na3(&props.effective_angular_inertia());
        let mut body = Matrix6::<f64>::zeros();
        for r in 0..3 {
            body[(r, r)] = [mass.x, mass.y, mass.z][r] as f64;
        }
        body.fixed_view_mut::<3, 3>(3, 3).copy_from(&inertia);
        let j = mb.body_jacobian(i).map(|x| x as f64);
        m += j.transpose() * body * &j;
    }
    assert!(links.iter().all(|h| pw.bodies[*h].mass() > 0.0));
    // Rapier's factored matrix applied to M eₖ must give back eₖ.
    let lu = mb.inv_augmented_mass();
    for k in 0..n {
        let mut x = DVector::<f32>::from_iterator(n, m.column(k).iter().map(|v| *v as f32));
        lu.solve_mut(&mut x);
        for r in 0..n {
            let want = if r == k { 1.0 } else { 0.0 };
            assert!(
                (x[r] - want).abs() < 2e-3,
                "column {k}, row {r}: M⁻¹ (M eₖ) = {} instead of {want}",
                x[r]
            );
        }
    }
}

/// A state of every body, bit for bit: poses and velocities as raw bits.
fn state_bits(pw: &PhysicsWorld, bodies: &[RigidBodyHandle]) -> Vec<u32> {
    bodies
        .iter()
        .flat_map(|h| {
            let rb = &pw.bodies[*h];
            let (p, q) = (rb.translation(), rb.rotation());
            let (v, w) = (rb.linvel(), rb.angvel());
            [
                p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z,
            ]
        })
        .map(f32::to_bits)
        .collect()
}

/// `chain(5)` under gravity at dt = 1 ms, its links kept awake: the start of the tests
/// that compare the fixed-size paths with the general ones.
fn falling_chain() -> (
    PhysicsWorld,
    Vec<MultibodyJointHandle>,
    Vec<RigidBodyHandle>,
) {
    let (mut pw, joints, links) = chain(5);
    pw.gravity = Vector::new(0.0, 0.0, -9.81);
    pw.integration_parameters.dt = 0.001;
    for h in &links {
        *pw.bodies[*h].activation_mut() = RigidBodyActivation::cannot_sleep();
    }
    (pw, joints, links)
}

/// Steps both worlds `steps` times, asserting after each step that `bodies` are in the
/// same state bit for bit, and hands `small` to `each` after every step.
fn step_in_lockstep(
    small: &mut PhysicsWorld,
    general: &mut PhysicsWorld,
    bodies: &[RigidBodyHandle],
    steps: usize,
    mut each: impl FnMut(&PhysicsWorld),
) {
    for step in 0..steps {
        small.step();
        general.step();
        assert_eq!(
            state_bits(small, bodies),
            state_bits(general, bodies),
            "step {step}"
        );
        each(small);
    }
}

/// The fixed-size assembly of a small multibody's mass matrices (patch 5) is the general
/// one's, bit for bit: two copies of a chain thrown under gravity with spinning links (so
/// that the gyroscopic and Coriolis terms are large), one forced onto the general path,
/// stay identical over 600 steps (a changed order of one product's sums shows within 300).
#[test]
fn the_fixed_size_mass_matrix_assembly_is_bit_identical_to_the_general_one() {
    let world = |general: bool| {
        let (mut pw, joints, links) = falling_chain();
        let (mb, _) = pw.multibody_joints.get_mut(joints[0]).expect("joint");
        mb.set_general_assembly(general);
        // Rapier's default joint damping would stop these light links within a step.
        mb.damping_mut().fill(0.0);
        for (k, v) in mb.generalized_velocity_mut().iter_mut().enumerate() {
            *v = [4.0, -6.0, 9.0, -3.0, 7.0][k];
        }
        (pw, links)
    };
    let (mut small, links) = world(false);
    let (mut general, _) = world(true);
    let start: Vec<Vector> = links
        .iter()
        .map(|h| small.bodies[*h].translation())
        .collect();
    step_in_lockstep(&mut small, &mut general, &links, 600, |_| {});
    // The chain really moved and spun (the comparison is not of two resting copies).
    for (k, h) in links.iter().enumerate() {
        let rb = &small.bodies[*h];
        let moved = (rb.translation() - start[k]).length();
        // The first link's centre is on its joint's axis.
        assert!(k == 0 || moved > 0.005, "link {k} moved {moved} m");
        assert!(
            rb.angvel().length() > 1.0,
            "link {k}: |ω| = {}",
            rb.angvel().length()
        );
    }
}

/// Patch 7: a multibody's own joint rows (motors, limits) solved on the fixed-size path
/// are the general path's, bit for bit. Two copies of a five-link chain under gravity,
/// each joint driven by a position motor towards a target past one of its limits, one
/// copy forced onto the general paths, stay identical over 600 steps; the motors and the
/// limits really act (every joint moves towards its target, most end on their limits).
#[test]
fn the_fixed_size_joint_rows_are_bit_identical_to_the_general_ones() {
    // The chain starts at 0.3, 0.5, …, 1.1 rad: inside the limits.
    let (lo, hi) = (-1.2_f32, 1.2_f32);
    let world = |general: bool| {
        let (mut pw, joints, _) = falling_chain();
        for (k, h) in joints.iter().enumerate() {
            let (mb, link) = pw.multibody_joints.get_mut(*h).expect("joint");
            let data = &mut mb.link_mut(link).expect("link").joint.data;
            data.set_limits(JointAxis::AngX, [lo, hi]);
            let target = if k % 2 == 0 { 2.0 } else { -2.0 };
            data.set_motor_position(JointAxis::AngX, target, 2000.0, 60.0);
        }
        let (mb, _) = pw.multibody_joints.get_mut(joints[0]).expect("joint");
        mb.set_general_assembly(general);
        (pw, joints)
    };
    let (mut small, joints) = world(false);
    let (mut general, _) = world(true);
    let links: Vec<RigidBodyHandle> = small.bodies.iter().map(|(h, _)| h).collect();
    step_in_lockstep(&mut small, &mut general, &links, 600, |_| {});
    // The motors drive every joint towards its target (by more than 0.3 rad from where
    // it started, or onto the limit on that side), and the limits stop them there.
    let (mb, _) = small.multibody_joints.get(joints[0]).expect("joint");
    let mut at_limit = 0;
    for (k, h) in joints.iter().enumerate() {
        let (_, link) = small.multibody_joints.get(*h).expect("joint");
        let q = mb.link(link).expect("link").joint.coords()[3];
        let (q0, sign) = (0.3 + 0.2 * k as f32, if k % 2 == 0 { 1.0 } else { -1.0 });
        let limit = if sign > 0.0 { hi } else { lo };
        let on_limit = (q - limit).abs() < 0.01;
        assert!(
            sign * (q - q0) > 0.3 || on_limit,
            "joint {k}: {q0} -> {q} rad"
        );
        assert!(q > lo - 0.01 && q < hi + 0.01, "joint {k}: q = {q} rad");
        at_limit += on_limit as usize;
    }
    assert!(at_limit >= 3, "{at_limit} joints at a limit");
}

/// Patches 8 and 9: a multibody's contact rows (their Jacobians `Jᵀ f` and `M⁻¹ J`, and
/// their solve against its velocities) on the fixed-size paths are the general paths',
/// bit for bit. Two copies of a five-link chain, motors holding its joints, thrown onto a
/// fixed slab and a dynamic box under gravity, one copy forced onto the general paths,
/// stay identical over 600 steps; the contacts really act (the links come to rest on the
/// slab, above it, and the box is pushed).
#[test]
fn the_fixed_size_contact_rows_are_bit_identical_to_the_general_ones() {
    let world = |general: bool| {
        let (mut pw, joints, links) = falling_chain();
        let slab = pw.insert_body(
            RigidBodyBuilder::fixed()
                .translation(Vector::new(0.1, 0.0, -0.05))
                .build(),
        );
        pw.insert_collider(ColliderBuilder::cuboid(0.3, 0.3, 0.01).build(), Some(slab));
        let cube = pw.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.16, 0.03, -0.025))
                .build(),
        );
        pw.insert_collider(
            ColliderBuilder::cuboid(0.015, 0.015, 0.015)
                .density(300.0)
                .build(),
            Some(cube),
        );
        for h in &joints {
            let (mb, link) = pw.multibody_joints.get_mut(*h).expect("joint");
            let data = &mut mb.link_mut(link).expect("link").joint.data;
            data.set_motor_position(JointAxis::AngX, 0.0, 50.0, 5.0);
        }
        let (mb, _) = pw.multibody_joints.get_mut(joints[0]).expect("joint");
        mb.set_general_assembly(general);
        (pw, links, cube)
    };
    let (mut small, links, cube) = world(false);
    let (mut general, _, _) = world(true);
    let mut all = links.clone();
    all.push(cube);
    let cube0 = small.bodies[cube].translation();
    let mut touching = 0;
    step_in_lockstep(&mut small, &mut general, &all, 600, |pw| {
        touching += pw
            .narrow_phase
            .contact_pairs()
            .filter(|p| p.has_any_active_contact())
            .count();
    });
    assert!(touching > 1000, "{touching} touching pair-steps");
    for (k, h) in links.iter().enumerate().skip(1) {
        let z = small.bodies[*h].translation().z;
        assert!(z > -0.045, "link {k} at z = {z} m, inside the slab");
    }
    let pushed = (small.bodies[cube].translation() - cube0).length();
    assert!(pushed > 1e-3, "the box moved {pushed} m");
}

/// Skipping the step's first forward kinematics when nothing changed must not skip it when
/// something did: a joint displaced between two steps gives the same state as one whose
/// forward kinematics was run by hand after the displacement, bit for bit.
#[test]
fn a_joint_moved_between_steps_is_seen_by_the_next_step_as_if_kinematics_ran() {
    let run = |displace: bool, by_hand: bool| {
        let (mut pw, joints, links) = chain(3);
        pw.gravity = Vector::new(0.0, 0.0, -9.81);
        for _ in 0..20 {
            pw.step();
        }
        if displace {
            let (mb, link) = pw.multibody_joints.get_mut(joints[1]).expect("joint");
            mb.link_mut(link)
                .expect("link")
                .joint
                .apply_displacement(&[0.25]);
            if by_hand {
                mb.forward_kinematics(&pw.bodies, true);
                mb.update_rigid_bodies(&mut pw.bodies, true);
            }
        }
        for _ in 0..20 {
            pw.step();
        }
        links
            .iter()
            .flat_map(|h| {
                let p = pw.bodies[*h].position();
                let (t, r) = (p.translation.to_array(), p.rotation.to_array());
                t.into_iter().chain(r).map(f32::to_bits).collect::<Vec<_>>()
            })
            .collect::<Vec<u32>>()
    };
    let moved = run(true, false);
    assert_eq!(
        moved,
        run(true, true),
        "the step missed the displaced joint"
    );
    assert_ne!(moved, run(false, false), "the displacement changed nothing");
}

/// The narrow phase's far-pair test (patch 4) against Parry's distance query: a shape
/// brought past a fixed one, from farther than Rapier's 4 cm broad-phase skin to
/// overlapping, one millimetre per step, has contact points within the prediction distance
/// exactly at the steps where the true distance is within it. A test that drops a pair too
/// early (a box not loosened by the prediction distance, a skin forgotten) leaves steps
/// with a true distance inside the prediction distance and no point.
#[test]
fn far_pairs_skipped_by_the_narrow_phase_are_farther_than_the_prediction_distance() {
    let cases: [(&str, SharedShape, Rotation); 3] = [
        ("ball", SharedShape::ball(0.012), Rotation::IDENTITY),
        (
            "tilted capsule",
            SharedShape::capsule_z(0.015, 0.006),
            Rotation::from_scaled_axis(Vector::new(0.4, 0.3, 0.0)),
        ),
        (
            "rotated cuboid",
            SharedShape::cuboid(0.01, 0.008, 0.006),
            Rotation::from_scaled_axis(Vector::new(0.2, -0.5, 0.7)),
        ),
    ];
    // The cube's contact skin, m (the moving shapes have none).
    const SKIN: f32 = 0.0005;
    for (name, shape, rot) in cases {
        let mut pw = PhysicsWorld::new();
        pw.gravity = Vector::ZERO;
        // As the project's worlds run (recycling would keep a pair's last contacts while
        // it moves less than 5 cm).
        pw.integration_parameters.contact_recycling = false;
        let fixed = pw.insert_body(RigidBodyBuilder::fixed().build());
        let target = pw.insert_collider(
            ColliderBuilder::cuboid(0.025, 0.025, 0.025)
                .contact_skin(SKIN)
                .build(),
            Some(fixed),
        );
        let start = Vector::new(-0.11, 0.004, 0.003);
        let dt = pw.integration_parameters.dt;
        let mover = pw.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(start, rot))
                .linvel(Vector::new(0.001 / dt, 0.0, 0.0))
                .lock_rotations()
                .can_sleep(false)
                .build(),
        );
        let moving = pw.insert_collider(ColliderBuilder::new(shape).build(), Some(mover));
        let prediction = pw.integration_parameters.prediction_distance();
        let (mut far_steps, mut near_steps) = (0, 0);
        for step in 0..80 {
            // The step detects contacts at the poses it starts from.
            let co1 = &pw.colliders[target];
            let co2 = &pw.colliders[moving];
            let dist = rapier3d::parry::query::distance(
                co1.position(),
                co1.shape(),
                co2.position(),
                co2.shape(),
            )
            .expect("supported shapes")
            .distance;
            pw.step();
            let points = pw
                .narrow_phase
                .contact_pair(target, moving)
                .and_then(|p| p.rigid())
                .map_or(0, |r| {
                    r.manifolds.iter().map(|m| m.points.len()).sum::<usize>()
                });
            // Rounding at the boundary decides either way; everything else must agree.
            if (dist - (prediction + SKIN)).abs() < 1e-4 {
                continue;
            }
            if dist < prediction + SKIN {
                near_steps += 1;
                assert!(
                    points > 0,
                    "{name}, step {step}: {dist} m apart and no contact point"
                );
            } else {
                far_steps += 1;
                assert_eq!(
                    points, 0,
                    "{name}, step {step}: {dist} m apart and a contact point"
                );
            }
        }
        assert!(
            far_steps > 20 && near_steps > 10,
            "{name}: {far_steps} far, {near_steps} near"
        );
    }
}

/// A deterministic pseudo-random value in [-1, 1).
fn rnd(s: &mut u64) -> f32 {
    *s = s
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*s >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
}

/// Patch 6: a small mass matrix's stack LU solves as nalgebra's LU does, bit for bit
/// (factors and pivots alike: every right-hand side of an identity gives the same
/// columns), on random, symmetric positive-definite, rank-deficient, zero-column and
/// badly scaled matrices of every size the patch covers, with several right-hand sides.
#[test]
fn the_stack_mass_matrix_lu_solves_bit_for_bit_as_nalgebras() {
    use rapier3d::dynamics::{MassLu, SMALL_LU_DIM};
    let bits = |m: &DMatrix<f32>| m.iter().map(|v| v.to_bits()).collect::<Vec<u32>>();
    let mut s = 7u64;
    let mut swapped = 0;
    for n in 1..=SMALL_LU_DIM {
        for case in 0..200 {
            let mut m = DMatrix::from_fn(n, n, |_, _| rnd(&mut s));
            match case % 5 {
                1 => m = &m * m.transpose() + DMatrix::identity(n, n) * 1e-3,
                2 if n > 1 => {
                    let c0 = m.column(0) * 2.0;
                    m.set_column(n - 1, &c0);
                }
                3 => m.column_mut(0).fill(0.0),
                4 => m.row_mut(0).iter_mut().for_each(|v| *v *= 1e-6),
                _ => {}
            }
            let want_lu = nalgebra::LU::new(m.clone());
            swapped += !want_lu.p().is_empty() as usize;
            let got_lu = MassLu::new(m.as_view(), true);
            assert!(matches!(got_lu, MassLu::Small(_)), "n = {n}");
            let mut rhs = DMatrix::from_fn(n, 3 + n, |_, _| rnd(&mut s));
            rhs.columns_mut(3, n).copy_from(&DMatrix::identity(n, n));
            let (mut want, mut got) = (rhs.clone(), rhs.clone());
            let want_ok = want_lu.solve_mut(&mut want);
            assert_eq!(want_ok, got_lu.solve_mut(&mut got), "n = {n}, case {case}");
            assert_eq!(bits(&want), bits(&got), "n = {n}, case {case}");
            // Column by column (as Rapier's rows solve) gives the same bits too.
            let mut one = DVector::from_column_slice(rhs.column(0).as_slice());
            let mut want_one = one.clone();
            if want_lu.solve_mut(&mut want_one) {
                got_lu.solve_mut(&mut one);
                assert_eq!(
                    one.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    want_one.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
                );
            }
        }
    }
    // The cases exercise pivoting (not only matrices factored in their own row order).
    assert!(
        swapped > 500,
        "{swapped} of 1600 factorisations swapped rows"
    );
    // Larger matrices, and the general-assembly hook, keep nalgebra's LU.
    let big = DMatrix::<f32>::identity(SMALL_LU_DIM + 1, SMALL_LU_DIM + 1);
    assert!(matches!(
        MassLu::new(big.as_view(), true),
        MassLu::General(_)
    ));
    let four = DMatrix::<f32>::identity(4, 4);
    assert!(matches!(
        MassLu::new(four.as_view(), false),
        MassLu::General(_)
    ));
}

/// Relative Frobenius distance `‖a − b‖ / ‖b‖`.
fn rel_distance(a: &DMatrix<f32>, b: &DMatrix<f32>) -> f64 {
    let d: f64 = a
        .iter()
        .zip(b.iter())
        .map(|(x, y)| ((x - y) as f64).powi(2))
        .sum();
    let n: f64 = b.iter().map(|y| (*y as f64).powi(2)).sum();
    (d / n).sqrt()
}

/// `falling_chain` with joint damping, so that it swings down and comes to rest, stepped
/// 1,500 times (one substep each) with `multibody_mass_tolerance = tol`. After each step
/// the matrices the step used are compared with both assembled afresh (on a copy) at the
/// state the step started from, which is what the step would have assembled with no
/// tolerance: returns the largest relative distance of each (the augmented mass, the
/// free-motion matrix) and the (assemblies, kept) counts.
fn kept_mass_error(tol: f32) -> (f64, f64, (u64, u64)) {
    let (mut pw, joints, _) = falling_chain();
    pw.integration_parameters.num_solver_iterations = 1;
    pw.integration_parameters.multibody_mass_tolerance = tol;
    let (mb, _) = pw.multibody_joints.get_mut(joints[0]).expect("joint");
    mb.damping_mut().fill(0.004);
    let dt = pw.integration_parameters.dt;
    let fresh = |pw: &PhysicsWorld| {
        let (mb, _) = pw.multibody_joints.get(joints[0]).expect("joint");
        let mut copy = mb.clone();
        copy.assemble_mass_matrices(dt, &pw.bodies);
        (
            copy.augmented_mass().clone(),
            copy.free_motion_mass().clone(),
        )
    };
    let (mut worst_m, mut worst_acc) = (0.0_f64, 0.0_f64);
    let mut before = None;
    for _ in 0..1500 {
        pw.step();
        let (mb, _) = pw.multibody_joints.get(joints[0]).expect("joint");
        if let Some((m, acc)) = &before {
            worst_m = worst_m.max(rel_distance(mb.augmented_mass(), m));
            worst_acc = worst_acc.max(rel_distance(mb.free_motion_mass(), acc));
        }
        before = Some(fresh(&pw));
    }
    let (mb, _) = pw.multibody_joints.get(joints[0]).expect("joint");
    (worst_m, worst_acc, mb.mass_matrix_assemblies())
}

/// Patch 11: matrices kept under `multibody_mass_tolerance` differ from those the step
/// would have assembled by about the tolerance (relative), and no more: the comparison is
/// with the state of the last assembly, not of the last step, so that slow motion cannot
/// drift the kept matrices away (comparing with the last step instead fails here, as does
/// keeping them regardless). Measured: 0.97 and 1.19 times the tolerance at 1e-3 and
/// 1e-2, the free-motion matrix 5e-5 from a fresh one with no tolerance (velocities read
/// after the step instead of at the next one's start).
#[test]
fn kept_mass_matrices_stay_within_the_tolerance_of_the_state_they_are_used_at() {
    let (m, acc, (assembled, kept)) = kept_mass_error(0.0);
    assert_eq!((m, kept), (0.0, 0), "no tolerance: assembled at every step");
    assert!(acc < 1e-4, "free-motion matrix {acc:e} from a fresh one");
    assert_eq!(assembled, 1500);
    for tol in [1e-3_f32, 1e-2] {
        let (m, acc, (assembled, kept)) = kept_mass_error(tol);
        let bound = 1.5 * tol as f64 + 1e-4;
        assert!(
            m <= bound && acc <= bound,
            "tolerance {tol}: kept matrices {m:e} and {acc:e} from fresh ones (bound {bound:e})"
        );
        assert!(
            kept >= 500 && assembled >= 100,
            "tolerance {tol}: {assembled} assemblies, {kept} kept"
        );
    }
}

/// A body's world-space mass properties as a fresh computation from its local ones gives
/// them (parry's `world_com` and `world_inv_inertia`, then the locked axes' and a
/// non-dynamic body's rows zeroed, as upstream's `update_world_mass_properties` does), as
/// raw bits: centre of mass, effective inverse mass, effective inverse inertia.
fn fresh_world_mass_bits(rb: &RigidBody) -> Vec<u32> {
    let mp = rb.mass_properties();
    let local = &mp.local_mprops;
    let com = local.world_com(rb.position());
    let mut inv_mass = Vector::splat(local.inv_mass);
    let mut i = local.world_inv_inertia(&rb.position().rotation);
    let locked = |axis: LockedAxes| !rb.body_type().is_dynamic() || mp.flags.contains(axis);
    if locked(LockedAxes::TRANSLATION_LOCKED_X) {
        inv_mass.x = 0.0;
    }
    if locked(LockedAxes::TRANSLATION_LOCKED_Y) {
        inv_mass.y = 0.0;
    }
    if locked(LockedAxes::TRANSLATION_LOCKED_Z) {
        inv_mass.z = 0.0;
    }
    if locked(LockedAxes::ROTATION_LOCKED_X) {
        (i.m11, i.m12, i.m13) = (0.0, 0.0, 0.0);
    }
    if locked(LockedAxes::ROTATION_LOCKED_Y) {
        (i.m22, i.m12, i.m23) = (0.0, 0.0, 0.0);
    }
    if locked(LockedAxes::ROTATION_LOCKED_Z) {
        (i.m33, i.m13, i.m23) = (0.0, 0.0, 0.0);
    }
    mass_bits(com, inv_mass, &i)
}

/// The same, as the body holds them.
fn held_world_mass_bits(rb: &RigidBody) -> Vec<u32> {
    let mp = rb.mass_properties();
    mass_bits(
        mp.world_com,
        mp.effective_inv_mass,
        &mp.effective_world_inv_inertia,
    )
}

/// Centre of mass, inverse mass and inverse inertia as raw bits.
fn mass_bits(com: Vector, inv_mass: Vector, i: &SdpMatrix3<f32>) -> Vec<u32> {
    [com.x, com.y, com.z, inv_mass.x, inv_mass.y, inv_mass.z]
        .into_iter()
        .chain([i.m11, i.m12, i.m13, i.m22, i.m23, i.m33])
        .map(f32::to_bits)
        .collect()
}

/// Patch 12 returns early from `update_world_mass_properties` when its inputs equal the last
/// call's bit for bit. A body at rest (no gravity on it, never asleep), whose pose never changes,
/// is where a key missing an input would serve stale properties: its extra mass, its locked
/// rotations, its type and a teleport are changed between steps, and after every step each
/// body's world-space mass properties must be a fresh computation's, bit for bit (the swinging
/// chain's links too, whose start-of-step update is the call the patch skips).
#[test]
fn world_mass_properties_follow_every_change_of_their_inputs() {
    let (mut pw, _, links) = chain(4);
    pw.integration_parameters.dt = 0.001;
    let resting = pw.insert_body(
        RigidBodyBuilder::dynamic()
            .translation(Vector::new(0.0, 0.3, 0.0))
            .rotation(Vector::new(0.2, -0.4, 0.7))
            .gravity_scale(0.0)
            .can_sleep(false)
            .build(),
    );
    pw.insert_collider(
        ColliderBuilder::cuboid(0.02, 0.01, 0.005)
            .density(900.0)
            .build(),
        Some(resting),
    );
    for h in &links {
        *pw.bodies[*h].activation_mut() = RigidBodyActivation::cannot_sleep();
    }
    pw.gravity = Vector::new(0.0, 0.0, -9.81);
    let mut bodies = links.clone();
    bodies.push(resting);
    let before = held_world_mass_bits(&pw.bodies[resting]);
    for step in 0..60 {
        let rb = &mut pw.bodies[resting];
        match step {
            10 => rb.set_additional_mass(0.05, true),
            20 => rb.set_locked_axes(LockedAxes::ROTATION_LOCKED_X, true),
            30 => rb.set_body_type(RigidBodyType::KinematicPositionBased, true),
            35 => rb.set_body_type(RigidBodyType::Dynamic, true),
            40 => rb.set_rotation(Rotation::from_rotation_z(0.9), true),
            50 => rb.set_additional_mass(0.0, true),
            _ => {}
        }
        pw.step();
        for h in &bodies {
            let rb = &pw.bodies[*h];
            assert_eq!(
                held_world_mass_bits(rb),
                fresh_world_mass_bits(rb),
                "step {step}, body {h:?}"
            );
        }
    }
    // The changes did reach the resting body (so the comparisons above saw them).
    assert_ne!(held_world_mass_bits(&pw.bodies[resting]), before);
}
