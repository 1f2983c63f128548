//! The force-level refinement QP on Clarabel: Δq chosen so that the predicted contact
//! forces `f + M Δq` (see [`super::GraspModel`]) lie in their friction cones with a margin,
//! with rate and cap limits on the normal forces and no commanded tangential sliding.
//!
//! Variables `x = [Δq (n); σ (P)]`, one cone slack per pad. For each pad `p` in the model,
//! with `a_p = n_pᵀ M_p` (normal-force change per Δq), tangent basis `t₁, t₂`:
//!
//! ```text
//! min ½ Δqᵀ H Δq + gᵀ Δq + Σ_p (½ ρ₂ σ_p² + ρ₁ σ_p)
//! s.t. lb ≤ Δq ≤ ub                                      joint limits ∩ trust region ∩ anti-windup
//!      a_pᵀ Δq ≤ cap_p                                   normal-force cap
//!      −rate_down_p ≤ a_pᵀ Δq ≤ rate_up_p                rate limit (N per tick)
//!      |t_iᵀ J_c,p Δq| ≤ slide                           no commanded tangential sliding
//!      ‖P_T (f_p + M_p Δq)‖ ≤ μ'_p (F_n,p + a_pᵀ Δq) + σ_p    friction cone with margin (SOC)
//!      σ ≥ 0
//! ```
//!
//! `μ'_p = μ_p (1 − margin)`. The slack makes every problem feasible (Δq = 0 with a large
//! σ satisfies every row), so a failed solve is numerical, never a modelling accident.
//! Pads outside the model keep their rows with zero coefficients and rows that cannot bind.

use super::QpStatus;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SecondOrderConeT, SupportedConeT,
};
use nalgebra::{DMatrix, DVector, Vector3};

/// Nonnegative rows per pad: cap, rate up, rate down, four slide rows, slack ≥ 0.
const PAD_ROWS: usize = 8;

/// Per-pad data of one force QP.
#[derive(Clone, Debug, PartialEq)]
pub struct PadRows {
    /// Whether the pad is in the problem.
    pub active: bool,
    /// Whether its friction cone is (false: its shear estimate is not trusted; its force
    /// rows still apply).
    pub cone: bool,
    /// Predicted force on the object now (measured plus in flight), N.
    pub force: Vector3<f64>,
    /// Unit normal (into the object).
    pub normal: Vector3<f64>,
    /// Friction coefficient for the cone, with the margin applied (μ'), > 0.
    pub mu: f64,
    /// Largest normal-force increase this tick, N (the cap minus the force, ≥ 0).
    pub cap: f64,
    /// Largest normal-force increase this tick, N (the rate limit).
    pub rate_up: f64,
    /// Largest normal-force decrease this tick, N.
    pub rate_down: f64,
    /// Largest commanded tangential fingertip motion per tangent axis this tick, m.
    pub slide: f64,
}

impl Default for PadRows {
    fn default() -> Self {
        PadRows {
            active: false,
            cone: false,
            force: Vector3::zeros(),
            normal: Vector3::z(),
            mu: 1.0,
            cap: 0.0,
            rate_up: 0.0,
            rate_down: 0.0,
            slide: 0.0,
        }
    }
}

/// The data of one force QP (sizes fixed: n joints, P pads).
#[derive(Clone, Debug)]
pub struct ForceQpData {
    /// Hessian of the joint part (n × n, symmetric positive definite).
    pub h: DMatrix<f64>,
    /// Gradient of the joint part.
    pub g: DVector<f64>,
    /// Lower bounds of Δq.
    pub lower: DVector<f64>,
    /// Upper bounds of Δq.
    pub upper: DVector<f64>,
    /// Force change per Δq, 3P × n (the grasp model's `M`).
    pub m: DMatrix<f64>,
    /// Contact Jacobians, 3P × n (the grasp model's `J`).
    pub j: DMatrix<f64>,
    /// Per pad.
    pub pads: Vec<PadRows>,
    /// Quadratic and linear penalties of the cone slacks (ρ₂, ρ₁).
    pub slack: (f64, f64),
}

impl ForceQpData {
    /// Zero data for `n` joints and `pads` pads.
    pub fn new(n: usize, pads: usize) -> Self {
        ForceQpData {
            h: DMatrix::identity(n, n),
            g: DVector::zeros(n),
            lower: DVector::zeros(n),
            upper: DVector::zeros(n),
            m: DMatrix::zeros(3 * pads, n),
            j: DMatrix::zeros(3 * pads, n),
            pads: vec![PadRows::default(); pads],
            slack: (1e3, 1e2),
        }
    }
}

/// A solve's result.
#[derive(Clone, Debug)]
pub struct ForceQpSolution {
    /// How it went.
    pub status: QpStatus,
    /// Δq (zero unless the status is usable).
    pub dq: DVector<f64>,
    /// Cone slacks per pad, N (how far the margin is from reach this tick).
    pub slack: DVector<f64>,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// A tangent basis of the plane normal to `n`.
pub fn tangent_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let a = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let t1 = n.cross(&a).normalize();
    (t1, n.cross(&t1))
}

#[derive(Clone, Copy, Debug)]
enum Entry {
    Upper,
    Lower,
    /// Pad p's normal-force row (cap, rate up: +a; rate down: −a) at joint j.
    Normal(usize, usize, f64),
    /// Pad p's slide row on tangent i with sign, joint j.
    Slide(usize, usize, usize, f64),
    /// Slack of pad p in its nonnegative row.
    SlackNonneg,
    /// Pad p's cone row 0 at joint j (−μ' a), row 1/2 (−t_iᵀ M).
    Cone0(usize, usize),
    ConeT(usize, usize, usize),
    /// Slack in pad p's cone row 0.
    SlackCone,
}

/// The force QP with its fixed pattern and solver.
pub struct ForceQp {
    n: usize,
    pads: usize,
    p: CscMatrix<f64>,
    p_entries: Vec<(usize, usize)>,
    a: CscMatrix<f64>,
    a_entries: Vec<Entry>,
    q: Vec<f64>,
    b: Vec<f64>,
    /// Divisor of each row (cones: one per cone).
    row_scale: Vec<f64>,
    kappa: f64,
    cones: Vec<SupportedConeT<f64>>,
    settings: DefaultSettings<f64>,
    solver: Option<DefaultSolver<f64>>,
    sol: ForceQpSolution,
    /// Per pad: tangent basis of the tick.
    basis: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// Per pad: `a_p` and `t_iᵀ M_p` of the tick (3 × n: normal, t₁, t₂).
    rows: Vec<nalgebra::Matrix3xX<f64>>,
}

impl std::fmt::Debug for ForceQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ForceQp")
            .field("n", &self.n)
            .field("pads", &self.pads)
            .finish()
    }
}

impl ForceQp {
    /// A QP over `n` joints and `pads` pads; `chains[p]` are the joints that move pad `p`
    /// (the slide rows touch only those).
    pub fn new(n: usize, chains: &[Vec<usize>]) -> Self {
        let pads = chains.len();
        let nv = n + pads;
        // P: dense upper triangle over the joints (the force terms couple every joint
        // through the object), diagonal over the slacks.
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        let mut p_entries = Vec::new();
        for col in 0..nv {
            for row in 0..=col {
                if (row < n && col < n) || row == col {
                    rowval.push(row);
                    p_entries.push((row, col));
                }
            }
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(nv, nv, colptr, rowval.clone(), vec![0.0; rowval.len()]);
        let nonneg = 2 * n + PAD_ROWS * pads;
        let rows = nonneg + 3 * pads;
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        let mut entries = Vec::new();
        for j in 0..n {
            rowval.push(j);
            entries.push(Entry::Upper);
            rowval.push(n + j);
            entries.push(Entry::Lower);
            for (pi, chain) in chains.iter().enumerate() {
                let base = 2 * n + PAD_ROWS * pi;
                for (k, sign) in [(0, 1.0), (1, 1.0), (2, -1.0)] {
                    rowval.push(base + k);
                    entries.push(Entry::Normal(pi, j, sign));
                }
                if chain.contains(&j) {
                    for (k, (t, sign)) in [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)]
                        .into_iter()
                        .enumerate()
                    {
                        rowval.push(base + 3 + k);
                        entries.push(Entry::Slide(pi, t, j, sign));
                    }
                }
            }
            for pi in 0..pads {
                let base = nonneg + 3 * pi;
                rowval.push(base);
                entries.push(Entry::Cone0(pi, j));
                rowval.push(base + 1);
                entries.push(Entry::ConeT(pi, 0, j));
                rowval.push(base + 2);
                entries.push(Entry::ConeT(pi, 1, j));
            }
            colptr.push(rowval.len());
        }
        for pi in 0..pads {
            rowval.push(2 * n + PAD_ROWS * pi + 7);
            entries.push(Entry::SlackNonneg);
            rowval.push(nonneg + 3 * pi);
            entries.push(Entry::SlackCone);
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(rows, nv, colptr, rowval.clone(), vec![0.0; rowval.len()]);
        let mut cones = vec![NonnegativeConeT(nonneg)];
        cones.extend((0..pads).map(|_| SecondOrderConeT(3)));
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .equilibrate_enable(false)
            .iterative_refinement_enable(false)
            .static_regularization_enable(false)
            .max_step_fraction(0.999)
            .tol_gap_abs(1e-8)
            .tol_gap_rel(1e-8)
            .tol_feas(1e-8)
            .max_iter(50)
            .build()
            .expect("valid settings");
        ForceQp {
            n,
            pads,
            p,
            p_entries,
            a,
            a_entries: entries,
            q: vec![0.0; nv],
            b: vec![0.0; rows],
            row_scale: vec![1.0; rows],
            kappa: 1.0,
            cones,
            settings,
            solver: None,
            sol: ForceQpSolution {
                status: QpStatus::SetupFailed,
                dq: DVector::zeros(n),
                slack: DVector::zeros(pads),
                iterations: 0,
            },
            basis: vec![(Vector3::x(), Vector3::y()); pads],
            rows: vec![nalgebra::Matrix3xX::zeros(n); pads],
        }
    }

    /// The current constraints densely, each row as `a x ≤ b` for the nonnegative rows and
    /// the cone rows as stored (`b − A x` in the cone), unscaled (for checks).
    pub fn dense_constraints(&self) -> (DMatrix<f64>, DVector<f64>) {
        let rows = self.b.len();
        let nv = self.n + self.pads;
        let mut a = DMatrix::zeros(rows, nv);
        for col in 0..nv {
            for k in self.a.colptr[col]..self.a.colptr[col + 1] {
                let r = self.a.rowval[k];
                a[(r, col)] = self.a.nzval[k] * self.row_scale[r];
            }
        }
        let b = self.b.iter().zip(&self.row_scale).map(|(b, s)| b * s);
        (a, DVector::from_iterator(rows, b))
    }

    /// The last solution's cone slack of pad `p`, N.
    pub fn solution_slack(&self, p: usize) -> f64 {
        self.sol.slack[p]
    }

    /// Number of nonnegative rows (the cone rows follow, 3 per pad).
    pub fn nonneg_rows(&self) -> usize {
        2 * self.n + PAD_ROWS * self.pads
    }

    /// Solves; never panics. Non-finite data is refused before Clarabel sees it.
    pub fn solve(&mut self, d: &ForceQpData) -> &ForceQpSolution {
        let (n, pads) = (self.n, self.pads);
        let fail = |sol: &mut ForceQpSolution, status| {
            sol.status = status;
            sol.dq.fill(0.0);
            sol.slack.fill(0.0);
            sol.iterations = 0;
        };
        let pads_finite = d.pads.iter().all(|p| {
            p.force.iter().all(|v| v.is_finite())
                && p.normal.iter().all(|v| v.is_finite())
                && [p.mu, p.cap, p.rate_up, p.rate_down, p.slide]
                    .iter()
                    .all(|v| v.is_finite())
        });
        let finite = pads_finite
            && d.h.iter().all(|v| v.is_finite())
            && d.g.iter().all(|v| v.is_finite())
            && d.m.iter().all(|v| v.is_finite())
            && d.j.iter().all(|v| v.is_finite())
            && d.lower.iter().all(|v| v.is_finite())
            && d.upper.iter().all(|v| v.is_finite())
            && d.slack.0.is_finite()
            && d.slack.1.is_finite();
        if !finite || d.h.nrows() != n || d.pads.len() != pads || d.m.nrows() != 3 * pads {
            fail(&mut self.sol, QpStatus::NonFiniteInput);
            return &self.sol;
        }
        if d.lower.iter().zip(d.upper.iter()).any(|(l, u)| l > u) {
            fail(&mut self.sol, QpStatus::Infeasible);
            return &self.sol;
        }
        for (pi, pd) in d.pads.iter().enumerate() {
            self.basis[pi] = tangent_basis(&pd.normal);
            let (t1, t2) = self.basis[pi];
            let mp = d.m.rows(3 * pi, 3);
            let r = &mut self.rows[pi];
            for j in 0..n {
                let col = Vector3::new(mp[(0, j)], mp[(1, j)], mp[(2, j)]);
                if pd.active {
                    r[(0, j)] = pd.normal.dot(&col);
                    r[(1, j)] = t1.dot(&col);
                    r[(2, j)] = t2.dot(&col);
                } else {
                    r[(0, j)] = 0.0;
                    r[(1, j)] = 0.0;
                    r[(2, j)] = 0.0;
                }
            }
        }
        for (k, &(r, c)) in self.p_entries.iter().enumerate() {
            self.p.nzval[k] = if r < n && c < n {
                0.5 * (d.h[(r, c)] + d.h[(c, r)])
            } else {
                d.slack.0
            };
        }
        self.q[..n].copy_from_slice(d.g.as_slice());
        self.q[n..].iter_mut().for_each(|v| *v = d.slack.1);
        for k in 0..self.a_entries.len() {
            let e = self.a_entries[k];
            self.a.nzval[k] = match e {
                Entry::Upper => 1.0,
                Entry::Lower => -1.0,
                Entry::Normal(pi, j, sign) => sign * self.rows[pi][(0, j)],
                Entry::Slide(pi, t, j, sign) => {
                    if d.pads[pi].active {
                        let tv = if t == 0 {
                            self.basis[pi].0
                        } else {
                            self.basis[pi].1
                        };
                        let jp = d.j.rows(3 * pi, 3);
                        sign * (tv.x * jp[(0, j)] + tv.y * jp[(1, j)] + tv.z * jp[(2, j)])
                    } else {
                        0.0
                    }
                }
                Entry::SlackNonneg => -1.0,
                Entry::Cone0(pi, j) if d.pads[pi].cone => -d.pads[pi].mu * self.rows[pi][(0, j)],
                Entry::ConeT(pi, t, j) if d.pads[pi].cone => -self.rows[pi][(1 + t, j)],
                Entry::Cone0(..) | Entry::ConeT(..) => 0.0,
                Entry::SlackCone => {
                    let pd = &d.pads[pi_of_slack(&self.a, k, n)];
                    if pd.active && pd.cone { -1.0 } else { 0.0 }
                }
            };
        }
        for j in 0..n {
            self.b[j] = d.upper[j];
            self.b[n + j] = -d.lower[j];
        }
        let nonneg = self.nonneg_rows();
        for (pi, pd) in d.pads.iter().enumerate() {
            let base = 2 * n + PAD_ROWS * pi;
            let cone = nonneg + 3 * pi;
            if pd.active {
                let (t1, t2) = self.basis[pi];
                self.b[base] = pd.cap.max(0.0);
                self.b[base + 1] = pd.rate_up.max(0.0);
                self.b[base + 2] = pd.rate_down.max(0.0);
                for k in 0..4 {
                    self.b[base + 3 + k] = pd.slide.max(0.0);
                }
                if pd.cone {
                    self.b[cone] = pd.mu * pd.normal.dot(&pd.force);
                    self.b[cone + 1] = t1.dot(&pd.force);
                    self.b[cone + 2] = t2.dot(&pd.force);
                } else {
                    self.b[cone] = 1.0;
                    self.b[cone + 1] = 0.0;
                    self.b[cone + 2] = 0.0;
                }
            } else {
                for k in 0..7 {
                    self.b[base + k] = 1.0;
                }
                self.b[cone] = 1.0;
                self.b[cone + 1] = 0.0;
                self.b[cone + 2] = 0.0;
            }
            self.b[base + 7] = 0.0;
        }
        self.equilibrate();
        let clarabel = crate::probe::Dependency::enter();
        let updated = match self.solver.as_mut() {
            Some(s) => {
                s.update_P(&self.p.nzval).is_ok()
                    && s.update_q(&self.q).is_ok()
                    && s.update_A(&self.a.nzval).is_ok()
                    && s.update_b(&self.b).is_ok()
            }
            None => false,
        };
        if !updated {
            match DefaultSolver::new(
                &self.p,
                &self.q,
                &self.a,
                &self.b,
                &self.cones,
                self.settings.clone(),
            ) {
                Ok(s) => self.solver = Some(s),
                Err(_) => {
                    fail(&mut self.sol, QpStatus::SetupFailed);
                    return &self.sol;
                }
            }
        }
        let solver = self.solver.as_mut().expect("built above");
        solver.solve();
        drop(clarabel);
        let sol = &solver.solution;
        let status = QpStatus::of(sol.status);
        if !status.is_usable() || sol.x.iter().any(|v| !v.is_finite()) {
            let iterations = sol.iterations;
            fail(
                &mut self.sol,
                if status.is_usable() {
                    QpStatus::NumericalError
                } else {
                    status
                },
            );
            self.sol.iterations = iterations;
            return &self.sol;
        }
        self.sol.status = status;
        self.sol.dq.copy_from_slice(&sol.x[..n]);
        self.sol.slack.copy_from_slice(&sol.x[n..]);
        self.sol.iterations = sol.iterations;
        &self.sol
    }

    /// Rows divided by their largest coefficient (a cone by the largest of its three rows,
    /// so the cone stays the same), the objective by its largest joint curvature: see
    /// [`super::LocalQp`] for why.
    fn equilibrate(&mut self) {
        self.row_scale.fill(0.0);
        for (k, v) in self.a.nzval.iter().enumerate() {
            let r = self.a.rowval[k];
            self.row_scale[r] = self.row_scale[r].max(v.abs());
        }
        let nonneg = self.nonneg_rows();
        for pi in 0..self.pads {
            let c = nonneg + 3 * pi;
            let s = self.row_scale[c..c + 3]
                .iter()
                .fold(0.0_f64, |a, b| a.max(*b));
            self.row_scale[c..c + 3].iter_mut().for_each(|v| *v = s);
        }
        for s in self.row_scale.iter_mut() {
            if !(s.is_finite() && *s > 1e-12) {
                *s = 1.0;
            }
        }
        for (k, v) in self.a.nzval.iter_mut().enumerate() {
            *v /= self.row_scale[self.a.rowval[k]];
        }
        for (b, s) in self.b.iter_mut().zip(&self.row_scale) {
            *b /= s;
        }
        let n = self.n;
        let curvature = self
            .p_entries
            .iter()
            .zip(&self.p.nzval)
            .filter(|((r, c), _)| r == c && *r < n)
            .fold(0.0_f64, |m, (_, v)| m.max(*v));
        self.kappa = if curvature.is_finite() && curvature > 0.0 {
            1.0 / curvature
        } else {
            1.0
        };
        self.p.nzval.iter_mut().for_each(|v| *v *= self.kappa);
        self.q.iter_mut().for_each(|v| *v *= self.kappa);
    }
}

/// The pad of the slack column holding stored entry `k`.
fn pi_of_slack(a: &CscMatrix<f64>, k: usize, n: usize) -> usize {
    a.colptr.partition_point(|&p| p <= k) - 1 - n
}
