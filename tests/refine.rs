//! Issue 4: the local QP and the controllers.

use nalgebra::{DMatrix, DVector, Matrix3xX, Point3, Vector3};
use rand::{RngExt, SeedableRng, rngs::StdRng};
use tactile_grasp::estimate::ContactEstimate;
use tactile_grasp::model::HandModel;
use tactile_grasp::refine::*;

/// The lesson's Proposition, and why λ matters: H = 2 Σ (w_p J_cᵀJ_c + w_a J_nᵀJ_n) + λI is
/// symmetric positive definite for λ > 0 even when the stacked Jacobian is rank deficient.
#[test]
fn hessian_is_spd_for_positive_lambda_even_with_rank_deficient_jacobians() {
    let n = 16;
    let mut rng = StdRng::seed_from_u64(1);
    let mut model = LocalModel::new(2, n);
    // Two contacts whose Jacobians only touch joints 0..3 and are rank 1: the stack has
    // rank 2 of 16.
    for p in 0..2 {
        model.active[p] = true;
        let col: Vec<f64> = (0..3).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut jc = Matrix3xX::zeros(n);
        let mut jn = Matrix3xX::zeros(n);
        for j in 0..4 {
            let s = rng.random_range(-1.0..1.0);
            for r in 0..3 {
                jc[(r, j)] = col[r] * s;
                jn[(r, j)] = 0.5 * col[r] * s;
            }
        }
        model.jc[p] = jc;
        model.jn[p] = jn;
        model.r_pos[p] = Vector3::new(0.001, 0.0, 0.0);
        model.inv_pitch2[p] = 1e5;
    }
    let mut h = DMatrix::zeros(n, n);
    let mut g = DVector::zeros(n);
    let cfg = CostConfig {
        lambda: 0.0,
        ..Default::default()
    };
    model.hessian_gradient(&cfg, &mut h, &mut g);
    let eig0 = h.clone().symmetric_eigenvalues();
    assert!(
        eig0.min().abs() < 1e-9,
        "without lambda H is singular: min eigenvalue {}",
        eig0.min()
    );
    for lambda in [1e-3, 1.0, 200.0] {
        let cfg = CostConfig {
            lambda,
            ..Default::default()
        };
        model.hessian_gradient(&cfg, &mut h, &mut g);
        assert!((&h - h.transpose()).amax() < 1e-12, "symmetric");
        let eig = h.clone().symmetric_eigenvalues();
        assert!(
            eig.min() >= lambda * (1.0 - 1e-9),
            "lambda {lambda}: min eigenvalue {}",
            eig.min()
        );
        assert!(h.clone().cholesky().is_some(), "Cholesky succeeds");
    }
}

/// The KKT residuals of a primal-dual point of `min ½xᵀPx + qᵀx s.t. Ax ≤ b`, computed
/// here from the dense data (not read from the solver): primal infeasibility, most negative
/// multiplier, stationarity `‖Px + q + Aᵀz‖∞`, complementarity `max |z_i (b − Ax)_i|`.
fn kkt_residual(
    p: &DMatrix<f64>,
    q: &DVector<f64>,
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    x: &DVector<f64>,
    z: &DVector<f64>,
) -> (f64, f64, f64, f64) {
    let slack = b - a * x;
    let primal = slack.iter().map(|s| (-s).max(0.0)).fold(0.0, f64::max);
    let dual = z.iter().map(|v| (-v).max(0.0)).fold(0.0, f64::max);
    let stat = (p * x + q + a.transpose() * z).amax();
    let compl = slack
        .iter()
        .zip(z.iter())
        .map(|(s, z)| (s * z).abs())
        .fold(0.0, f64::max);
    (primal, dual, stat, compl)
}

/// A random QP of the four-finger shape: H block-diagonal by finger and SPD, a quarter of
/// the slip rows switched off, the balance band on or off. `scale` multiplies the
/// objective (H and g) and the slip-row gradients, to check that the solver does not
/// depend on the data's units.
fn random_problem(rng: &mut StdRng, chains: &[Vec<usize>], balance: bool, scale: f64) -> QpData {
    let n = 16;
    let mut h = DMatrix::zeros(n, n);
    for c in chains {
        let m = DMatrix::from_fn(4, 4, |_, _| rng.random_range(-1.0..1.0));
        let blk = &m * m.transpose() * 100.0;
        for (i, &a) in c.iter().enumerate() {
            for (j, &b) in c.iter().enumerate() {
                h[(a, b)] = blk[(i, j)];
            }
        }
    }
    for i in 0..n {
        h[(i, i)] += 10.0;
    }
    let g = DVector::from_fn(n, |_, _| rng.random_range(-2.0..2.0));
    let tr = 0.01;
    let slip_rows = chains
        .iter()
        .map(|c| {
            if rng.random_range(0.0..1.0) < 0.25 {
                return None;
            }
            let mut gh = DVector::zeros(n);
            for &j in c {
                gh[j] = rng.random_range(-30.0..5.0) * scale;
            }
            Some((gh, rng.random_range(-0.3..0.1)))
        })
        .collect();
    let mut bal = Matrix3xX::zeros(n);
    for v in bal.iter_mut() {
        *v = rng.random_range(-1.0..1.0);
    }
    QpData {
        h: h * scale,
        g: g * scale,
        lower: DVector::from_element(n, -tr),
        upper: DVector::from_element(n, tr),
        slip_rows,
        balance: balance.then_some((bal, 0.01)),
        slack_quadratic: 1e4,
        slack_linear: 1e3,
    }
}

/// Solves 50 random problems and checks each against its KKT conditions, computed here
/// from the dense data, and against feasible random neighbours. Returns the worst
/// residuals (primal, dual sign, stationarity relative to ‖q‖∞ + 1, complementarity) and
/// the largest iteration count.
fn solve_and_check(balance: bool, scale: f64, seed: u64) -> ((f64, f64, f64, f64), u32) {
    let n = 16;
    // Four 4-joint fingers.
    let chains: Vec<Vec<usize>> = (0..4).map(|f| (4 * f..4 * f + 4).collect()).collect();
    let mut qp = LocalQp::new(n, chains.clone());
    let mut rng = StdRng::seed_from_u64(seed);
    let mut worst: (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
    let mut iterations = 0;
    for _ in 0..50 {
        let data = random_problem(&mut rng, &chains, balance, scale);
        let sol = qp.solve(&data).clone();
        assert!(sol.status.is_usable(), "{:?}", sol.status);
        iterations = iterations.max(sol.iterations);
        let (p, q) = qp.dense_objective();
        let (a, b) = qp.dense_constraints();
        let x = DVector::from_iterator(n + 4, sol.dq.iter().chain(sol.slack.iter()).copied());
        let r = kkt_residual(&p, &q, &a, &b, &x, &sol.z);
        // And the primal point is optimal: no feasible descent along random directions.
        let f = |v: &DVector<f64>| 0.5 * (v.transpose() * &p * v)[0] + q.dot(v);
        for _ in 0..20 {
            let d = DVector::from_fn(n + 4, |_, _| rng.random_range(-1e-4..1e-4));
            let y = &x + &d;
            if (&b - &a * &y).min() >= 0.0 {
                assert!(
                    f(&y) >= f(&x) - 1e-9 * scale,
                    "a feasible neighbour is better"
                );
            }
        }
        let qn = q.amax() + 1.0;
        worst = (
            worst.0.max(r.0),
            worst.1.max(r.1),
            worst.2.max(r.2 / qn),
            worst.3.max(r.3 / qn),
        );
    }
    (worst, iterations)
}

#[test]
fn qp_solutions_satisfy_kkt_on_random_well_posed_problems() {
    let (worst, iterations) = solve_and_check(true, 1.0, 2);
    eprintln!(
        "worst primal {:e}, dual sign {:e}, stationarity {:e}, complementarity {:e}; {iterations} iterations at most",
        worst.0, worst.1, worst.2, worst.3
    );
    assert!(
        worst.0 <= 1e-6 && worst.1 <= 1e-6 && worst.2 <= 1e-6 && worst.3 <= 1e-6,
        "worst primal {:e}, dual sign {:e}, stationarity {:e}, complementarity {:e}",
        worst.0,
        worst.1,
        worst.2,
        worst.3
    );
}

/// Regression: switched-off rows used b = 1e6 and the data was passed unscaled, so a QP
/// without the balance band took 16-19 interior-point iterations (and some scenario QPs
/// hit the 50-iteration limit) where 8-11 suffice (on these random problems: up to 22 where 15 suffice). Now the rows are equilibrated, the
/// objective normalised and free rows read `0 ≤ 1`: the iteration count must not depend on
/// the band or on the data's units, and the answers must stay exact.
#[test]
fn switched_off_rows_and_the_data_scale_do_not_cost_iterations() {
    let mut most = Vec::new();
    for (balance, scale) in [(true, 1.0), (false, 1.0), (true, 1e3), (false, 1e-2)] {
        let (worst, iterations) = solve_and_check(balance, scale, 5);
        eprintln!("balance {balance}, scale {scale}: {iterations} iterations at most, {worst:?}");
        assert!(
            worst.0 <= 1e-6 && worst.1 <= 1e-6 && worst.2 <= 1e-6 && worst.3 <= 1e-6,
            "balance {balance}, scale {scale}: {worst:?}"
        );
        most.push(iterations);
    }
    // Before the fix: 22, 22, 15 and 19 at most; after: 14, 14, 11 and 15.
    assert!(most.iter().all(|&i| i <= 16), "iterations at most {most:?}");
}

/// Lesson Problem 3: on J(q) = ½ qᵀ A q with L = λ_max(A), a gradient step with α < 2/L
/// decreases J, and α > 2/L can increase it.
#[test]
fn gradient_step_decreases_below_2_over_l_and_can_increase_above() {
    let a = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 4.0, 10.0]));
    let l = 10.0;
    let j = |q: &DVector<f64>| 0.5 * (q.transpose() * &a * q)[0];
    let q0 = DVector::from_vec(vec![1.0, -1.0, 0.5]);
    let wide = DVector::from_element(3, 1e9);
    for alpha in [0.01, 0.1, 0.19] {
        assert!(alpha < 2.0 / l);
        let q1 = &q0 + projected_gradient_step(&(&a * &q0), alpha, &-&wide, &wide);
        assert!(j(&q1) < j(&q0), "alpha {alpha}: {} !< {}", j(&q1), j(&q0));
        // The descent lemma bound holds.
        let g2 = (&a * &q0).norm_squared();
        assert!(j(&q1) <= j(&q0) - alpha * (1.0 - l * alpha / 2.0) * g2 + 1e-12);
    }
    // α = 0.3 > 2/L = 0.2: the stiffest mode is amplified (|1 − αL| = 2) and J grows.
    let q1 = &q0 + projected_gradient_step(&(&a * &q0), 0.3, &-&wide, &wide);
    assert!(
        j(&q1) > j(&q0),
        "alpha 0.3 > 2/L increases J here: {} vs {}",
        j(&q1),
        j(&q0)
    );
}

fn hand() -> HandModel {
    HandModel::load("assets/hands/four_finger/hand.toml").unwrap()
}

fn contacts(hand: &HandModel) -> (Vec<ContactEstimate>, GraspPlan, Vec<f64>) {
    // Four pads in contact at their pad centres (open pose), on the verge of slipping.
    let kin = tactile_grasp::model::Kinematics::new(hand);
    let q = hand.poses["open"].clone();
    let poses = kin.poses(q.as_slice());
    let est: Vec<ContactEstimate> = hand
        .pads
        .iter()
        .map(|p| {
            let pose = poses.bodies[p.body] * p.pose_in_body;
            let n = pose.rotation * Vector3::z();
            ContactEstimate {
                in_contact: true,
                f_n: 1.0,
                cop: Point3::from(pose.translation.vector + n * 0.012),
                cop_pad: Point3::new(0.0, 0.0, 0.012),
                normal: n,
                f_t: Vector3::new(0.0, 0.0, 0.78),
                gamma: 0.02,
                h: -0.025,
                lit: 12,
                slip: false,
                mu_seen: None,
                ratio_upper: 0.78,
            }
        })
        .collect();
    let plan = GraspPlan::from_estimates(&est);
    (est, plan, q.iter().copied().collect())
}

#[test]
fn non_finite_inputs_and_singular_jacobians_give_a_counted_fallback_and_a_finite_step() {
    let hand = hand();
    let pitches = vec![0.00175; 4];
    let cfg = ControllerConfig::default();
    let (est, plan, q) = contacts(&hand);
    let mut delta = vec![f64::NAN; q.len()];
    for name in ControllerKind::ALL {
        let mut c = name.build(&hand, &pitches, &cfg);
        // NaN in the joint angles.
        let mut bad_q = q.clone();
        bad_q[3] = f64::NAN;
        let out = c.control(
            &ControlInput {
                time: 0.0,
                q: &bad_q,
                targets: &q,
                period: 0.01,
                contacts: &est,
                plan: &plan,
                readings: &[],
            },
            &mut delta,
        );
        assert!(delta.iter().all(|v| *v == 0.0), "{name}");
        if name != ControllerKind::OpenLoop {
            assert_eq!(
                out.status,
                ControlStatus::Fallback(QpStatus::NonFiniteInput),
                "{name}"
            );
        }
        // NaN in an estimate.
        let mut bad = est.clone();
        bad[1].f_t = Vector3::new(f64::NAN, 0.0, 0.0);
        bad[1].h = f64::NAN;
        c.control(
            &ControlInput {
                time: 0.0,
                q: &q,
                targets: &q,
                period: 0.01,
                contacts: &bad,
                plan: &plan,
                readings: &[],
            },
            &mut delta,
        );
        assert!(delta.iter().all(|v| v.is_finite()), "{name}");
    }
    // A singular configuration: the open hand's fingers are straight, so their Jacobians
    // lose rank; the QP still solves (λ > 0) and the step is finite.
    let mut qp = QpController::new(&hand, &pitches, &cfg);
    let out = qp.control(
        &ControlInput {
            time: 0.0,
            q: &q,
            targets: &q,
            period: 0.01,
            contacts: &est,
            plan: &plan,
            readings: &[],
        },
        &mut delta,
    );
    assert!(
        matches!(
            out.status,
            ControlStatus::Solved | ControlStatus::AlmostSolved
        ),
        "{:?}",
        out.status
    );
    let delta = nalgebra::DVector::from_column_slice(&delta);
    assert!(delta.iter().all(|v| v.is_finite()) && delta.norm() > 0.0);
    // The slip rows ask for a lower h: the step pushes pads into the object.
    let data = qp.last_data();
    for (p, row) in data.slip_rows.iter().enumerate() {
        let (gh, _) = row.as_ref().unwrap();
        assert!(gh.dot(&delta) < 0.0, "pad {p}: h must decrease");
    }
}

#[test]
fn crossed_bounds_are_reported_infeasible_not_solved() {
    let mut qp = LocalQp::new(2, vec![vec![0], vec![1]]);
    let data = QpData {
        h: DMatrix::identity(2, 2),
        g: DVector::zeros(2),
        lower: DVector::from_vec(vec![0.1, 0.0]),
        upper: DVector::from_vec(vec![0.0, 0.0]),
        slip_rows: vec![None, None],
        balance: None,
        slack_quadratic: 1.0,
        slack_linear: 1.0,
    };
    let s = qp.solve(&data);
    assert_eq!(s.status, QpStatus::Infeasible);
    assert!(s.dq.iter().all(|v| *v == 0.0));
    // A NaN Hessian is refused before Clarabel sees it.
    let mut d2 = data.clone();
    d2.lower[0] = -0.1;
    d2.h[(0, 0)] = f64::NAN;
    assert_eq!(qp.solve(&d2).status, QpStatus::NonFiniteInput);
}

#[test]
fn controllers_are_selected_by_name_and_unknown_names_refused() {
    let hand = hand();
    let cfg = ControllerConfig::default();
    for kind in ControllerKind::ALL {
        let c = kind
            .name()
            .parse::<ControllerKind>()
            .unwrap()
            .build(&hand, &[0.002; 4], &cfg);
        assert_eq!(c.name(), kind.name());
        assert_eq!(c.rate_divisor(), 10);
    }
    let e = "pid".parse::<ControllerKind>().unwrap_err().to_string();
    assert!(e.contains("'pid'") && e.contains("qp-lesson"), "{e}");
    let e = ControllerConfig {
        trust_region: 0.0,
        ..Default::default()
    }
    .validate()
    .unwrap_err();
    assert_eq!(e.key, "trust_region");
}
