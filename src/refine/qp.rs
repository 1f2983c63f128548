//! The local QP of the lesson (§4) on Clarabel, with a fixed sparsity pattern built once
//! from the hand's finger chains and updated in place every solve.
//!
//! Variables `x = [Δq (n); s (m)]`, one slack per pad. Problem:
//!
//! ```text
//! min ½ Δqᵀ H Δq + gᵀ Δq + ½ ρ₂ Σ s² + ρ₁ Σ s
//! s.t. |B Δq| ≤ ε                           (balance: net normal-force change, optional)
//!      lb ≤ Δq ≤ ub                         (joint limits ∩ trust region)
//!      ∇h_jᵀ Δq − s_j ≤ −margin − h_j       (linearised slip margin, pad j)
//!      s ≥ 0
//! ```
//!
//! `H` must be block-structured by finger chain (entries outside the union of the pads'
//! chain blocks are ignored); the slip rows touch one chain each.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolution, DefaultSolver, IPSolver,
    NonnegativeConeT, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector, Matrix3xX};

/// Rows of the balance block: `B Δq ≤ ε` and `−B Δq ≤ ε`, 3 components each.
const BAL: usize = 6;

/// The data of one local QP.
#[derive(Clone, Debug)]
pub struct QpData {
    /// Hessian of the joint part, n × n, symmetric positive definite.
    pub h: DMatrix<f64>,
    /// Gradient of the joint part.
    pub g: DVector<f64>,
    /// Lower bounds of Δq.
    pub lower: DVector<f64>,
    /// Upper bounds of Δq.
    pub upper: DVector<f64>,
    /// Per pad: `Some((∇h, rhs))` for the row `∇hᵀ Δq − s ≤ rhs`, `None` for no row.
    pub slip_rows: Vec<Option<(DVector<f64>, f64)>>,
    /// The balance rows `|B Δq| ≤ ε` componentwise (3 × n, ε in N), `None` to leave the net
    /// force free.
    pub balance: Option<(Matrix3xX<f64>, f64)>,
    /// Quadratic slack penalty ρ₂.
    pub slack_quadratic: f64,
    /// Linear slack penalty ρ₁.
    pub slack_linear: f64,
}

/// What a solve did, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum QpStatus {
    /// Clarabel `Solved`.
    Solved,
    /// Clarabel `AlmostSolved`: accepted, counted.
    AlmostSolved,
    /// Primal or dual infeasible (cannot happen with the slacks unless the bounds cross).
    Infeasible,
    /// Clarabel `NumericalError` or `InsufficientProgress`.
    NumericalError,
    /// Iteration or time limit.
    MaxIterations,
    /// NaN or infinity in the data: not solved.
    NonFiniteInput,
    /// Clarabel refused the problem (dimension or settings error) or a data update failed.
    SetupFailed,
}

impl QpStatus {
    /// Every status, in declaration order.
    pub const ALL: [QpStatus; 7] = [
        QpStatus::Solved,
        QpStatus::AlmostSolved,
        QpStatus::Infeasible,
        QpStatus::NumericalError,
        QpStatus::MaxIterations,
        QpStatus::NonFiniteInput,
        QpStatus::SetupFailed,
    ];

    /// Whether the solution may be used.
    pub fn is_usable(self) -> bool {
        matches!(self, QpStatus::Solved | QpStatus::AlmostSolved)
    }

    pub(super) fn of(s: SolverStatus) -> Self {
        match s {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
            SolverStatus::PrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::AlmostDualInfeasible => QpStatus::Infeasible,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
            SolverStatus::NumericalError | SolverStatus::InsufficientProgress => {
                QpStatus::NumericalError
            }
            SolverStatus::Unsolved | SolverStatus::CallbackTerminated => QpStatus::SetupFailed,
        }
    }
}

/// A solve's result.
#[derive(Clone, Debug)]
pub struct QpSolution {
    /// How it went.
    pub status: QpStatus,
    /// Δq (zero unless the status is usable).
    pub dq: DVector<f64>,
    /// Slacks.
    pub slack: DVector<f64>,
    /// Constraint multipliers (Clarabel's z), rows as in the module docs.
    pub z: DVector<f64>,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// The QP with its fixed pattern and its solver.
pub struct LocalQp {
    n: usize,
    m: usize,
    chains: Vec<Vec<usize>>,
    p: CscMatrix<f64>,
    /// (row, col) of each P nonzero.
    p_entries: Vec<(usize, usize)>,
    a: CscMatrix<f64>,
    /// For each A nonzero: what it holds.
    a_entries: Vec<AEntry>,
    q: Vec<f64>,
    b: Vec<f64>,
    /// Each constraint row is divided by its largest coefficient before the solve.
    row_scale: Vec<f64>,
    /// The objective is multiplied by this (1 / the largest joint diagonal of P).
    kappa: f64,
    settings: DefaultSettings<f64>,
    solver: Option<DefaultSolver<f64>>,
    /// The last solution (preallocated: a solve allocates nothing of ours).
    sol: QpSolution,
}

#[derive(Clone, Copy, Debug)]
enum AEntry {
    Balance(usize),
    Upper,
    Lower,
    /// Slip row of pad p, joint j.
    Grad(usize, usize),
    SlackInRow,
    SlackNonneg,
}

/// The column of the `k`-th stored entry of a CSC matrix.
fn col_of(a: &CscMatrix<f64>, k: usize) -> usize {
    a.colptr.partition_point(|&p| p <= k) - 1
}

/// Right-hand side of a row that is switched off (its coefficients are zero, or only the
/// slack's −1): `0 ≤ 1` can never bind. Finite, because Clarabel's presolve removes rows
/// with b ≥ 1e20, which would block the in-place updates; and of unit size, because a huge
/// slack in an interior-point method slows convergence (b = 1e6 took 17 iterations where
/// 9 suffice).
const FREE_ROW: f64 = 1.0;

impl std::fmt::Debug for LocalQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LocalQp")
            .field("n", &self.n)
            .field("m", &self.m)
            .finish()
    }
}

impl LocalQp {
    /// A QP over `n` joints with one slip row per pad; `chains[p]` are the joints pad `p`
    /// can move. Tolerances 1e-9 on the equilibrated problem (see `equilibrate`): 8-11
    /// iterations, ≈65 µs median for 16 joints on the default scenario's QPs.
    pub fn new(n: usize, chains: Vec<Vec<usize>>) -> Self {
        let m = chains.len();
        let nv = n + m;
        // P pattern: upper triangle of the union of chain blocks, plus the diagonal.
        let mut mask = vec![false; nv * nv];
        for i in 0..nv {
            mask[i * nv + i] = true;
        }
        for c in &chains {
            for &i in c {
                for &j in c {
                    if i <= j {
                        mask[j * nv + i] = true;
                    }
                }
            }
        }
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        let mut p_entries = Vec::new();
        for col in 0..nv {
            for row in 0..=col {
                if mask[col * nv + row] {
                    rowval.push(row);
                    p_entries.push((row, col));
                }
            }
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(nv, nv, colptr, rowval.clone(), vec![0.0; rowval.len()]);
        // A pattern, column by column, rows ascending.
        let rows = BAL + 2 * n + 2 * m;
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        let mut a_entries = Vec::new();
        for j in 0..n {
            for r in 0..BAL {
                rowval.push(r);
                a_entries.push(AEntry::Balance(r));
            }
            rowval.push(BAL + j);
            a_entries.push(AEntry::Upper);
            rowval.push(BAL + n + j);
            a_entries.push(AEntry::Lower);
            for (pi, c) in chains.iter().enumerate() {
                if c.contains(&j) {
                    rowval.push(BAL + 2 * n + pi);
                    a_entries.push(AEntry::Grad(pi, j));
                }
            }
            colptr.push(rowval.len());
        }
        for pi in 0..m {
            rowval.push(BAL + 2 * n + pi);
            a_entries.push(AEntry::SlackInRow);
            rowval.push(BAL + 2 * n + m + pi);
            a_entries.push(AEntry::SlackNonneg);
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(rows, nv, colptr, rowval.clone(), vec![0.0; rowval.len()]);
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .equilibrate_enable(false)
            .iterative_refinement_enable(false)
            .static_regularization_enable(false)
            .max_step_fraction(0.999)
            .tol_gap_abs(1e-9)
            .tol_gap_rel(1e-9)
            .tol_feas(1e-9)
            .max_iter(50)
            .build()
            .expect("valid settings");
        LocalQp {
            n,
            m,
            chains,
            p,
            p_entries,
            a,
            a_entries,
            q: vec![0.0; nv],
            b: vec![0.0; rows],
            row_scale: vec![1.0; rows],
            kappa: 1.0,
            settings,
            solver: None,
            sol: QpSolution {
                status: QpStatus::SetupFailed,
                dq: DVector::zeros(n),
                slack: DVector::zeros(m),
                z: DVector::zeros(rows),
                iterations: 0,
            },
        }
    }

    /// Number of joints.
    pub fn num_joints(&self) -> usize {
        self.n
    }

    /// The pads' chains.
    pub fn chains(&self) -> &[Vec<usize>] {
        &self.chains
    }

    /// The current constraint matrix and right-hand side as dense arrays (for checks): every
    /// row is an inequality `a x ≤ b`.
    pub fn dense_constraints(&self) -> (DMatrix<f64>, DVector<f64>) {
        let rows = BAL + 2 * self.n + 2 * self.m;
        let mut a = DMatrix::zeros(rows, self.n + self.m);
        for col in 0..self.n + self.m {
            for k in self.a.colptr[col]..self.a.colptr[col + 1] {
                let r = self.a.rowval[k];
                a[(r, col)] = self.a.nzval[k] * self.row_scale[r];
            }
        }
        let b = self.b.iter().zip(&self.row_scale).map(|(b, s)| b * s);
        (a, DVector::from_iterator(rows, b))
    }

    /// The current objective: full symmetric P and q.
    pub fn dense_objective(&self) -> (DMatrix<f64>, DVector<f64>) {
        let nv = self.n + self.m;
        let mut p = DMatrix::zeros(nv, nv);
        for (k, &(r, c)) in self.p_entries.iter().enumerate() {
            p[(r, c)] = self.p.nzval[k] / self.kappa;
            p[(c, r)] = self.p.nzval[k] / self.kappa;
        }
        (p, DVector::from_vec(self.q.clone()) / self.kappa)
    }

    /// Solves; never panics. Non-finite data is refused before Clarabel sees it.
    pub fn solve(&mut self, d: &QpData) -> &QpSolution {
        let (n, m) = (self.n, self.m);
        let fail = |sol: &mut QpSolution, status| {
            sol.status = status;
            sol.dq.fill(0.0);
            sol.slack.fill(0.0);
            sol.z.fill(0.0);
            sol.iterations = 0;
        };
        let finite = d.h.iter().all(|v| v.is_finite())
            && d.g.iter().all(|v| v.is_finite())
            && d.lower.iter().all(|v| v.is_finite())
            && d.upper.iter().all(|v| v.is_finite())
            && d.slack_quadratic.is_finite()
            && d.slack_linear.is_finite()
            && d.slip_rows
                .iter()
                .flatten()
                .all(|(g, r)| r.is_finite() && g.iter().all(|v| v.is_finite()))
            && d.balance
                .as_ref()
                .is_none_or(|(b, e)| e.is_finite() && b.iter().all(|v| v.is_finite()));
        if !finite || d.h.nrows() != n || d.slip_rows.len() != m {
            fail(&mut self.sol, QpStatus::NonFiniteInput);
            return &self.sol;
        }
        // Bounds that cross make the box empty: the QP is infeasible.
        if d.lower.iter().zip(d.upper.iter()).any(|(l, u)| l > u) {
            fail(&mut self.sol, QpStatus::Infeasible);
            return &self.sol;
        }
        for (k, &(r, c)) in self.p_entries.iter().enumerate() {
            self.p.nzval[k] = if r < n && c < n {
                0.5 * (d.h[(r, c)] + d.h[(c, r)])
            } else if r == c {
                d.slack_quadratic
            } else {
                0.0
            };
        }
        for j in 0..n {
            self.q[j] = d.g[j];
        }
        for pi in 0..m {
            self.q[n + pi] = d.slack_linear;
        }
        for (k, e) in self.a_entries.iter().enumerate() {
            self.a.nzval[k] = match *e {
                AEntry::Balance(r) => {
                    let j = col_of(&self.a, k);
                    let sign = if r < 3 { 1.0 } else { -1.0 };
                    d.balance
                        .as_ref()
                        .map_or(0.0, |(b, _)| sign * b[(r % 3, j)])
                }
                AEntry::Upper => 1.0,
                AEntry::Lower => -1.0,
                AEntry::Grad(pi, j) => d.slip_rows[pi].as_ref().map_or(0.0, |(g, _)| g[j]),
                AEntry::SlackInRow | AEntry::SlackNonneg => -1.0,
            };
        }
        for r in 0..BAL {
            self.b[r] = d.balance.as_ref().map_or(FREE_ROW, |(_, e)| e.max(0.0));
        }
        for j in 0..n {
            self.b[BAL + j] = d.upper[j];
            self.b[BAL + n + j] = -d.lower[j];
        }
        for pi in 0..m {
            self.b[BAL + 2 * n + pi] = d.slip_rows[pi].as_ref().map_or(FREE_ROW, |(_, r)| *r);
            self.b[BAL + 2 * n + m + pi] = 0.0;
        }
        self.equilibrate(n);
        let cones = [NonnegativeConeT(BAL + 2 * n + 2 * m)];
        let sol = match run_clarabel(
            &mut self.solver,
            &self.p,
            &self.q,
            &self.a,
            &self.b,
            &cones,
            &self.settings,
        ) {
            Ok(sol) => sol,
            Err((status, iterations)) => {
                fail(&mut self.sol, status);
                self.sol.iterations = iterations;
                return &self.sol;
            }
        };
        let status = QpStatus::of(sol.status);
        self.sol.status = status;
        self.sol.dq.copy_from_slice(&sol.x[..n]);
        self.sol.slack.copy_from_slice(&sol.x[n..]);
        for (r, z) in self.sol.z.iter_mut().enumerate() {
            *z = sol.z[r] / (self.kappa * self.row_scale[r]);
        }
        self.sol.iterations = sol.iterations;
        &self.sol
    }

    /// Scales the assembled problem in place: see [`equilibrate`].
    fn equilibrate(&mut self, n: usize) {
        self.kappa = equilibrate(
            &mut self.a,
            &mut self.b,
            &mut self.row_scale,
            &mut self.p,
            &self.p_entries,
            &mut self.q,
            n,
            &[],
        );
    }
}

/// Updates the solver in place (or builds it when there is none, or an update is refused)
/// and solves: the solution when its status is usable and every entry finite, else the
/// status to report and the iterations spent (`SetupFailed` when Clarabel refused the
/// problem; `NumericalError` for a usable status with a non-finite solution). The solve is
/// marked as Clarabel's for the allocation probe. (`Vec`s, not slices: Clarabel's
/// `update_q` and `update_b` take sized data.)
#[allow(clippy::ptr_arg)]
pub(super) fn run_clarabel<'s>(
    solver: &'s mut Option<DefaultSolver<f64>>,
    p: &CscMatrix<f64>,
    q: &Vec<f64>,
    a: &CscMatrix<f64>,
    b: &Vec<f64>,
    cones: &[SupportedConeT<f64>],
    settings: &DefaultSettings<f64>,
) -> Result<&'s DefaultSolution<f64>, (QpStatus, u32)> {
    let clarabel = crate::probe::Dependency::enter();
    let updated = match solver.as_mut() {
        Some(s) => {
            s.update_P(&p.nzval).is_ok()
                && s.update_q(q).is_ok()
                && s.update_A(&a.nzval).is_ok()
                && s.update_b(b).is_ok()
        }
        None => false,
    };
    if !updated {
        match DefaultSolver::new(p, q, a, b, cones, settings.clone()) {
            Ok(s) => *solver = Some(s),
            Err(_) => return Err((QpStatus::SetupFailed, 0)),
        }
    }
    let s = solver.as_mut().expect("built above");
    s.solve();
    drop(clarabel);
    let sol = &s.solution;
    let status = QpStatus::of(sol.status);
    if !status.is_usable() || sol.x.iter().any(|v| !v.is_finite()) {
        let status = if status.is_usable() {
            QpStatus::NumericalError
        } else {
            status
        };
        return Err((status, sol.iterations));
    }
    Ok(sol)
}

/// Scales an assembled problem in place and returns the objective's factor κ: every
/// constraint row divided by its largest coefficient (the rows of each range in `groups`,
/// a second-order cone, by the largest over the range, so the cone stays the same), the
/// objective by its largest curvature over the first `n` variables. Clarabel's termination
/// tests are absolute below unit norms, so unscaled data (curvatures ~10³, gradients of h
/// ~10²) made it take 15 iterations where 9 suffice for the same accuracy, and
/// occasionally stall; its own equilibration costs more than it saves at this size.
#[allow(clippy::too_many_arguments)]
pub(super) fn equilibrate(
    a: &mut CscMatrix<f64>,
    b: &mut [f64],
    row_scale: &mut [f64],
    p: &mut CscMatrix<f64>,
    p_entries: &[(usize, usize)],
    q: &mut [f64],
    n: usize,
    groups: &[std::ops::Range<usize>],
) -> f64 {
    row_scale.fill(0.0);
    for (k, v) in a.nzval.iter().enumerate() {
        let r = a.rowval[k];
        row_scale[r] = row_scale[r].max(v.abs());
    }
    for g in groups {
        let s = row_scale[g.clone()].iter().fold(0.0_f64, |m, v| m.max(*v));
        row_scale[g.clone()].iter_mut().for_each(|v| *v = s);
    }
    for s in row_scale.iter_mut() {
        if !(s.is_finite() && *s > 1e-12) {
            *s = 1.0;
        }
    }
    for (k, v) in a.nzval.iter_mut().enumerate() {
        *v /= row_scale[a.rowval[k]];
    }
    for (b, s) in b.iter_mut().zip(row_scale.iter()) {
        *b /= s;
    }
    let curvature = p_entries
        .iter()
        .zip(&p.nzval)
        .filter(|((r, c), _)| r == c && *r < n)
        .fold(0.0_f64, |m, (_, v)| m.max(*v));
    let kappa = if curvature.is_finite() && curvature > 0.0 {
        1.0 / curvature
    } else {
        1.0
    };
    p.nzval.iter_mut().for_each(|v| *v *= kappa);
    q.iter_mut().for_each(|v| *v *= kappa);
    kappa
}
