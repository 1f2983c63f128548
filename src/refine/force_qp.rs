//! The force-level refinement QP on Clarabel: Δq chosen so that the predicted contact
//! forces `f + M Δq` (see [`super::GraspModel`]) lie in their friction cones with a margin,
//! with rate and cap limits on the normal forces and no commanded tangential sliding.
//!
//! The force changes and the object's motion are lifted into variables of their own
//! (`Δf_p = B_p M_p Δq` in pad p's basis `B_p = [n_p t₁ t₂]ᵀ`, `Δx = X Δq`), so the dense
//! coupling through the object sits in 3P + 6 equality rows and every other row and the
//! Hessian stay sparse (storing the coupling in every force and cone row made the solve
//! 236 µs; see `benches/refine.rs`). Variables `x = [Δq (n); σ (P); Δf (3P); Δx (6)]`:
//!
//! ```text
//! min ½ Δqᵀ H Δq + gᵀ Δq + Σ_p (½ ρ₂ σ_p² + ρ₁ σ_p + w_f Δf_p,n² + w_t |Δf_p,t|²)
//!     + w_x Δxᵀ W Δx
//! s.t. Δf_p = B_p M_p Δq,  Δx = X Δq                the grasp model (equalities)
//!      lb ≤ Δq ≤ ub                                 joint limits ∩ trust region ∩ anti-windup
//!      −rate_down_p ≤ Δf_p,n ≤ min(cap_p, rate_up_p)     rate limit and cap
//!      |t_iᵀ J_c,p Δq| ≤ slide                      no commanded tangential sliding
//!      ‖t-part of (f_p + Δf_p)‖ ≤ μ'_p (F_n,p + Δf_p,n) + σ_p    friction cone (SOC)
//!      σ ≥ 0
//! ```
//!
//! `μ'_p = μ_p (1 − margin)`, `W = diag(1, 1, 1, L², L², L²)`. The slack makes every problem
//! feasible (Δq = 0 with a large σ satisfies every row), so a failed solve is numerical,
//! never a modelling accident. `H` must be block-structured by finger chain (entries
//! outside the union of the pads' chain blocks are ignored). Pads outside the model keep
//! their rows, with their force changes pinned to zero and rows that cannot bind.

use super::QpStatus;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, NonnegativeConeT, SecondOrderConeT,
    SupportedConeT, ZeroConeT,
};
use nalgebra::{DMatrix, DVector, Vector3};

/// Nonnegative rows per pad: normal-force upper bound, rate down, four slide rows, slack ≥ 0.
const PAD_ROWS: usize = 7;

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
    /// Force change per Δq, 3P × n (the grasp model's `M`, scaled).
    pub m: DMatrix<f64>,
    /// Contact Jacobians, 3P × n (the grasp model's `J`).
    pub j: DMatrix<f64>,
    /// Object motion per Δq, 6 × n (the grasp model's `X`).
    pub x: nalgebra::Matrix6xX<f64>,
    /// Weight of the normal-force changes `w_f`, per N².
    pub w_force: f64,
    /// Weight of the tangential-force changes `w_t` (load moved between pads), per N².
    pub w_shift: f64,
    /// Weight of the object's motion `w_x`, per m², and the length `L` that turns its
    /// rotation into motion, m.
    pub w_move: (f64, f64),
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
            x: nalgebra::Matrix6xX::zeros(n),
            w_force: 0.0,
            w_shift: 0.0,
            w_move: (0.0, 0.03),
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
    /// Δq column j in pad p's force row d: −(B_p M_p)[d, j].
    ForceRow(usize, usize, usize),
    /// Δq column j in object-motion row k: −X[k, j].
    MoveRow(usize, usize),
    /// A lifted variable's own +1 in its equality row.
    One,
    Upper,
    Lower,
    /// Pad p's slide row on tangent i with sign, joint j.
    Slide(usize, usize, usize, f64),
    /// Δf_p,n in its pad's upper (+1) or lower (−1) bound row.
    NormalBound(f64),
    /// Slack of pad p in its nonnegative row.
    SlackNonneg,
    /// Δf_p,n in pad p's cone row 0: −μ'.
    Cone0(usize),
    /// Δf_p,t in pad p's cone row 1 or 2: −1.
    ConeT(usize),
    /// Slack of pad p in its cone row 0: −1.
    SlackCone(usize),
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
    /// Divisor of each row (a cone: one for its three rows).
    row_scale: Vec<f64>,
    kappa: f64,
    cones: Vec<SupportedConeT<f64>>,
    settings: DefaultSettings<f64>,
    solver: Option<DefaultSolver<f64>>,
    sol: ForceQpSolution,
    /// Per pad: tangent basis of the tick.
    basis: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// Per pad: `B_p M_p` of the tick (3 × n: normal, t₁, t₂).
    rows: Vec<nalgebra::Matrix3xX<f64>>,
    /// Per pad: its cone's rows (kept, so a solve allocates nothing).
    cone_rows: Vec<std::ops::Range<usize>>,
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
    /// A QP over `n` joints and `pads` pads; `chains[p]` are the joints that move pad `p`.
    pub fn new(n: usize, chains: &[Vec<usize>]) -> Self {
        let pads = chains.len();
        let nv = n + pads + 3 * pads + 6;
        // P: the union of the chains' blocks over Δq, and the diagonal of everything.
        let mut mask = vec![false; n * n];
        for c in chains {
            for &i in c {
                for &j in c {
                    mask[j * n + i] = true;
                }
            }
        }
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        let mut p_entries = Vec::new();
        for col in 0..nv {
            for row in 0..=col {
                let keep = row == col || (col < n && mask[col * n + row]);
                if keep {
                    rowval.push(row);
                    p_entries.push((row, col));
                }
            }
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(nv, nv, colptr, rowval.clone(), vec![0.0; rowval.len()]);
        let zero = Self::zero_rows(pads);
        let nonneg = 2 * n + PAD_ROWS * pads;
        let rows = zero + nonneg + 3 * pads;
        let base = |pi: usize| zero + 2 * n + PAD_ROWS * pi;
        let cone = |pi: usize| zero + nonneg + 3 * pi;
        let mut colptr = vec![0];
        let mut rowval = Vec::new();
        let mut entries = Vec::new();
        for j in 0..n {
            for pi in 0..pads {
                for d in 0..3 {
                    rowval.push(3 * pi + d);
                    entries.push(Entry::ForceRow(pi, d, j));
                }
            }
            for k in 0..6 {
                rowval.push(3 * pads + k);
                entries.push(Entry::MoveRow(k, j));
            }
            rowval.push(zero + j);
            entries.push(Entry::Upper);
            rowval.push(zero + n + j);
            entries.push(Entry::Lower);
            for (pi, chain) in chains.iter().enumerate() {
                if chain.contains(&j) {
                    for (k, (t, sign)) in [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)]
                        .into_iter()
                        .enumerate()
                    {
                        rowval.push(base(pi) + 2 + k);
                        entries.push(Entry::Slide(pi, t, j, sign));
                    }
                }
            }
            colptr.push(rowval.len());
        }
        for pi in 0..pads {
            rowval.push(base(pi) + 6);
            entries.push(Entry::SlackNonneg);
            rowval.push(cone(pi));
            entries.push(Entry::SlackCone(pi));
            colptr.push(rowval.len());
        }
        for pi in 0..pads {
            for d in 0..3 {
                rowval.push(3 * pi + d);
                entries.push(Entry::One);
                if d == 0 {
                    rowval.push(base(pi));
                    entries.push(Entry::NormalBound(1.0));
                    rowval.push(base(pi) + 1);
                    entries.push(Entry::NormalBound(-1.0));
                    rowval.push(cone(pi));
                    entries.push(Entry::Cone0(pi));
                } else {
                    rowval.push(cone(pi) + d);
                    entries.push(Entry::ConeT(pi));
                }
                colptr.push(rowval.len());
            }
        }
        for k in 0..6 {
            rowval.push(3 * pads + k);
            entries.push(Entry::One);
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(rows, nv, colptr, rowval.clone(), vec![0.0; rowval.len()]);
        let mut cones = vec![ZeroConeT(zero), NonnegativeConeT(nonneg)];
        cones.extend((0..pads).map(|_| SecondOrderConeT(3)));
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .equilibrate_enable(false)
            .iterative_refinement_enable(false)
            .static_regularization_enable(false)
            .max_step_fraction(0.999)
            .tol_gap_abs(1e-6)
            .tol_gap_rel(1e-6)
            .tol_feas(1e-6)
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
            cone_rows: vec![0..0; pads],
        }
    }

    fn zero_rows(pads: usize) -> usize {
        3 * pads + 6
    }

    /// Number of equality rows (3P + 6; the nonnegative rows follow, then the cones).
    pub fn equality_rows(&self) -> usize {
        Self::zero_rows(self.pads)
    }

    /// Number of nonnegative rows.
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
            && d.x.iter().all(|v| v.is_finite())
            && d.lower.iter().all(|v| v.is_finite())
            && d.upper.iter().all(|v| v.is_finite())
            && [
                d.slack.0, d.slack.1, d.w_force, d.w_shift, d.w_move.0, d.w_move.1,
            ]
            .iter()
            .all(|v| v.is_finite());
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
                let on = if pd.active { 1.0 } else { 0.0 };
                r[(0, j)] = on * pd.normal.dot(&col);
                r[(1, j)] = on * t1.dot(&col);
                r[(2, j)] = on * t2.dot(&col);
            }
        }
        let nf = n + pads;
        let nx = nf + 3 * pads;
        let (wx, len) = d.w_move;
        for (k, &(r, c)) in self.p_entries.iter().enumerate() {
            self.p.nzval[k] = if c < n {
                0.5 * (d.h[(r, c)] + d.h[(c, r)])
            } else if c < nf {
                d.slack.0
            } else if c < nx {
                // The normal component by w_f, the tangential ones by w_t.
                if (c - nf) % 3 == 0 {
                    2.0 * d.w_force
                } else {
                    2.0 * d.w_shift
                }
            } else if c - nx < 3 {
                2.0 * wx
            } else {
                2.0 * wx * len * len
            };
        }
        self.q.iter_mut().for_each(|v| *v = 0.0);
        self.q[..n].copy_from_slice(d.g.as_slice());
        self.q[n..nf].iter_mut().for_each(|v| *v = d.slack.1);
        for k in 0..self.a_entries.len() {
            let e = self.a_entries[k];
            let cone_on = |pi: usize| d.pads[pi].active && d.pads[pi].cone;
            self.a.nzval[k] = match e {
                Entry::ForceRow(pi, dd, j) => -self.rows[pi][(dd, j)],
                Entry::MoveRow(kk, j) => -d.x[(kk, j)],
                Entry::One => 1.0,
                Entry::Upper => 1.0,
                Entry::Lower => -1.0,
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
                Entry::NormalBound(sign) => sign,
                Entry::SlackNonneg => -1.0,
                Entry::Cone0(pi) if cone_on(pi) => -d.pads[pi].mu,
                Entry::ConeT(pi) if cone_on(pi) => -1.0,
                Entry::SlackCone(pi) if cone_on(pi) => -1.0,
                Entry::Cone0(_) | Entry::ConeT(_) | Entry::SlackCone(_) => 0.0,
            };
        }
        let zero = self.equality_rows();
        self.b[..zero].iter_mut().for_each(|v| *v = 0.0);
        for j in 0..n {
            self.b[zero + j] = d.upper[j];
            self.b[zero + n + j] = -d.lower[j];
        }
        let nonneg = self.nonneg_rows();
        for (pi, pd) in d.pads.iter().enumerate() {
            let base = zero + 2 * n + PAD_ROWS * pi;
            let cone = zero + nonneg + 3 * pi;
            if pd.active {
                self.b[base] = pd.cap.min(pd.rate_up).max(0.0);
                self.b[base + 1] = pd.rate_down.max(0.0);
                for k in 0..4 {
                    self.b[base + 2 + k] = pd.slide.max(0.0);
                }
            } else {
                // Δf is pinned to zero by its equality row; these cannot bind.
                for k in 0..6 {
                    self.b[base + k] = 1.0;
                }
            }
            self.b[base + 6] = 0.0;
            if pd.active && pd.cone {
                let (t1, t2) = self.basis[pi];
                self.b[cone] = pd.mu * pd.normal.dot(&pd.force);
                self.b[cone + 1] = t1.dot(&pd.force);
                self.b[cone + 2] = t2.dot(&pd.force);
            } else {
                self.b[cone] = 1.0;
                self.b[cone + 1] = 0.0;
                self.b[cone + 2] = 0.0;
            }
        }
        self.equilibrate();
        let sol = match super::qp::run_clarabel(
            &mut self.solver,
            &self.p,
            &self.q,
            &self.a,
            &self.b,
            &self.cones,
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
        self.sol.slack.copy_from_slice(&sol.x[n..nf]);
        self.sol.iterations = sol.iterations;
        &self.sol
    }

    /// Scales the assembled problem in place (each cone's three rows by one factor): see
    /// [`super::qp::equilibrate`].
    fn equilibrate(&mut self) {
        let first_cone = self.equality_rows() + self.nonneg_rows();
        for pi in 0..self.pads {
            self.cone_rows[pi] = first_cone + 3 * pi..first_cone + 3 * pi + 3;
        }
        self.kappa = super::qp::equilibrate(
            &mut self.a,
            &mut self.b,
            &mut self.row_scale,
            &mut self.p,
            &self.p_entries,
            &mut self.q,
            self.n,
            &self.cone_rows,
        );
    }
}
