//! The lesson's §1 model of the grasp, from the estimates: the grasp map `G`, the contact
//! forces on the object, and how they change with the joint targets.
//!
//! Contact `j` (a planned pad in contact) sits at the estimated centre of pressure `c_j`
//! with the pad normal `n_j`; the force the pad applies to the object is
//! `f_j = F_n,j n_j − f_t,j` (`f_t` is the tangential force on the pad). With the object's
//! reference point `o` (the mean contact point), the grasp map stacks
//! `G_j = [I; [c_j − o]×]` (6 × 3m), and the object's balance is `w_o + G f = 0`: the
//! measured forces give the external wrench `ŵ_o = −G f̂` (gravity, payload, pushes).
//!
//! How forces change with Δq (the quasi-static grasp stiffness model): a change of the
//! targets moves each fingertip's servo equilibrium by `u = J Δq` (`J` the stacked contact
//! Jacobians); each finger is a spring in series with its contact,
//! `K = (J K_q⁻¹ Jᵀ + I / k_c)⁻¹` (3m × 3m, coupled where chains share joints); the free
//! object moves by `Δx = (G K Gᵀ)⁻¹ G K u` until it balances again, and the contact forces
//! change by
//!
//! ```text
//! Δf = K (J − Gᵀ X) Δq = M Δq,   X = (G K Gᵀ)⁻¹ G K J,
//! ```
//!
//! so `G Δf = 0`: every commanded change is an internal force, and the balance
//! `G (f̂ + Δf) = −ŵ_o` holds by construction (full 6-D). Pushing one pad squeezes the
//! others through the object (the coupling between pads), and the tangential forces
//! change as much as the normal ones: both channels of `h` are in `M`.
//!
//! Sizes are fixed at the hand's pad count (pads outside the model have zero rows), so a
//! tick allocates nothing.

use crate::estimate::ContactEstimate;
use crate::model::{Kinematics, LinkPoses};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix3xX, Matrix6, Matrix6xX, Point3, Vector3};

/// Settings of the grasp model.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspModelConfig {
    /// Stiffness of each contact (skin and contact), N/m, in every direction (default
    /// 5000: the fingers' servo springs are ~100-600 N/m at the fingertip, so the series
    /// stiffness is the servo's; the learnt per-pad scale corrects the rest).
    pub contact_stiffness: f64,
}

impl Default for GraspModelConfig {
    fn default() -> Self {
        GraspModelConfig {
            contact_stiffness: 5000.0,
        }
    }
}

/// The grasp model at one tick (palm frame, SI units).
#[derive(Clone, Debug)]
pub struct GraspModel {
    /// Per pad: whether it is in the model (planned and in contact).
    pub active: Vec<bool>,
    /// The object reference point: the mean of the active contact points.
    pub centre: Point3<f64>,
    /// Grasp map G, 6 × 3P (P pads; inactive pads' columns zero).
    pub g: Matrix6xX<f64>,
    /// Stacked contact Jacobians J, 3P × n.
    pub j: DMatrix<f64>,
    /// Contact-space stiffness K, 3P × 3P, N/m.
    pub k: DMatrix<f64>,
    /// Object displacement per change of targets, `Δx = X Δq` (6 × n: m, rad).
    pub x: Matrix6xX<f64>,
    /// Contact-force change per change of targets, `Δf = M Δq` (3P × n, N/rad).
    pub m: DMatrix<f64>,
    /// Measured contact forces on the object, 3P, N.
    pub f: DVector<f64>,
    /// Per pad: unit normal.
    pub normals: Vec<Vector3<f64>>,
    // Scratch.
    jw: DMatrix<f64>,
    c: DMatrix<f64>,
    gk: Matrix6xX<f64>,
    tmp: DMatrix<f64>,
}

impl GraspModel {
    /// An empty model for `pads` pads and `n` joints.
    pub fn new(pads: usize, n: usize) -> Self {
        let r = 3 * pads;
        GraspModel {
            active: vec![false; pads],
            centre: Point3::origin(),
            g: Matrix6xX::zeros(r),
            j: DMatrix::zeros(r, n),
            k: DMatrix::zeros(r, r),
            x: Matrix6xX::zeros(n),
            m: DMatrix::zeros(r, n),
            f: DVector::zeros(r),
            normals: vec![Vector3::z(); pads],
            jw: DMatrix::zeros(r, n),
            c: DMatrix::zeros(r, r),
            gk: Matrix6xX::zeros(r),
            tmp: DMatrix::zeros(r, n),
        }
    }

    /// The force on the object at pad `p`, N.
    pub fn force(&self, p: usize) -> Vector3<f64> {
        self.f.fixed_rows::<3>(3 * p).into_owned()
    }

    /// The rows of `M` of pad `p` (3 × n), as a view.
    pub fn m_rows(&self, p: usize) -> nalgebra::DMatrixView<'_, f64> {
        self.m.rows(3 * p, 3)
    }

    /// The estimated external wrench on the object, `ŵ_o = −G f̂` (force N, torque N·m
    /// about [`GraspModel::centre`]).
    pub fn external_wrench(&self) -> nalgebra::Vector6<f64> {
        -(&self.g * &self.f)
    }

    /// Builds the model at the measured configuration: `include[p]` says whether pad `p`
    /// takes part (planned and in contact, with force); `joint_stiffness` are the servo
    /// gains (N·m/rad); `scale[p]` multiplies pad `p`'s rows of `M` (a learnt correction, 1
    /// for none). Returns false (every pad left out) if the stiffness is singular.
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &mut self,
        kin: &Kinematics,
        poses: &LinkPoses,
        pad_bodies: &[usize],
        joint_stiffness: &[f64],
        est: &[ContactEstimate],
        include: &[bool],
        scale: &[f64],
        cfg: &GraspModelConfig,
        jc: &mut Matrix3xX<f64>,
    ) -> bool {
        self.set_contacts(est, include, |p, point, out| {
            kin.point_jacobian(poses, pad_bodies[p], point, jc);
            out.copy_from(jc);
        });
        self.solve_stiffness(joint_stiffness, scale, cfg)
    }

    /// First half of [`GraspModel::build`]: the active pads, their forces, the grasp map
    /// and the stacked Jacobian (`jacobian(p, point, rows)` writes pad `p`'s 3 × n point
    /// Jacobian at `point`).
    pub fn set_contacts(
        &mut self,
        est: &[ContactEstimate],
        include: &[bool],
        mut jacobian: impl FnMut(usize, &Point3<f64>, &mut nalgebra::DMatrixViewMut<'_, f64>),
    ) {
        let pads = self.active.len();
        self.j.fill(0.0);
        self.g.fill(0.0);
        self.f.fill(0.0);
        let mut centre = Vector3::zeros();
        let mut count = 0;
        for p in 0..pads {
            self.active[p] = include[p] && est[p].in_contact && est[p].f_n > 0.0;
            if self.active[p] {
                centre += est[p].cop.coords;
                count += 1;
            }
        }
        if count == 0 {
            return;
        }
        self.centre = Point3::from(centre / count as f64);
        for p in 0..pads {
            if !self.active[p] {
                continue;
            }
            let e = &est[p];
            self.normals[p] = e.normal;
            jacobian(p, &e.cop, &mut self.j.rows_mut(3 * p, 3));
            let f = e.normal * e.f_n - e.f_t;
            self.f.fixed_rows_mut::<3>(3 * p).copy_from(&f);
            let r = e.cop - self.centre;
            let mut gj = nalgebra::Matrix6x3::zeros();
            gj.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&Matrix3::identity());
            gj.fixed_view_mut::<3, 3>(3, 0).copy_from(&r.cross_matrix());
            self.g.columns_mut(3 * p, 3).copy_from(&gj);
        }
    }

    /// Second half of [`GraspModel::build`]: `K`, `X` and `M` from the Jacobians.
    pub fn solve_stiffness(
        &mut self,
        joint_stiffness: &[f64],
        scale: &[f64],
        cfg: &GraspModelConfig,
    ) -> bool {
        let pads = self.active.len();
        let n = self.j.ncols();
        let rows = 3 * pads;
        if !self.active.iter().any(|a| *a) {
            self.m.fill(0.0);
            self.x.fill(0.0);
            return true;
        }
        // C = J K_q⁻¹ Jᵀ + I / k_c (inactive pads: identity, decoupled).
        for (col, k) in joint_stiffness.iter().enumerate().take(n) {
            let w = 1.0 / k.max(1e-9);
            for r in 0..rows {
                self.jw[(r, col)] = self.j[(r, col)] * w;
            }
        }
        for a in 0..rows {
            for b in 0..=a {
                let mut s = 0.0;
                for col in 0..n {
                    s += self.jw[(a, col)] * self.j[(b, col)];
                }
                self.c[(a, b)] = s;
                self.c[(b, a)] = s;
            }
        }
        let kc = 1.0 / cfg.contact_stiffness.max(1e-9);
        for p in 0..pads {
            for d in 0..3 {
                let i = 3 * p + d;
                self.c[(i, i)] += if self.active[p] { kc } else { 1.0 };
            }
        }
        // K = C⁻¹, through a Cholesky factor made in C's own buffer (no allocation).
        let c = std::mem::replace(&mut self.c, DMatrix::zeros(0, 0));
        let chol = match nalgebra::Cholesky::new(c) {
            Some(ch) => ch,
            None => {
                self.c = DMatrix::zeros(rows, rows);
                return self.fail();
            }
        };
        self.k.fill_with_identity();
        chol.solve_mut(&mut self.k);
        self.c = chol.unpack();
        for p in 0..pads {
            if !self.active[p] {
                self.k.rows_mut(3 * p, 3).fill(0.0);
                self.k.columns_mut(3 * p, 3).fill(0.0);
            }
        }
        // A = G K Gᵀ (6 × 6), regularised for grasps that leave a rotation free (two point
        // contacts cannot resist a spin about the line through them).
        mul_into(&mut self.gk, &self.g, &self.k);
        let mut a = Matrix6::zeros();
        for r in 0..6 {
            for c in 0..6 {
                let mut s = 0.0;
                for i in 0..rows {
                    s += self.gk[(r, i)] * self.g[(c, i)];
                }
                a[(r, c)] = s;
            }
        }
        let eps = 1e-9 * a.trace().max(1e-12) / 6.0;
        for d in 0..6 {
            a[(d, d)] += eps;
        }
        let Some(chol6) = a.cholesky() else {
            return self.fail();
        };
        // X = A⁻¹ G K J;  M = K (J − Gᵀ X).
        mul_into(&mut self.x, &self.gk, &self.j);
        chol6.solve_mut(&mut self.x);
        // tmp = J − Gᵀ X
        for r in 0..rows {
            for c in 0..n {
                let mut s = self.j[(r, c)];
                for i in 0..6 {
                    s -= self.g[(i, r)] * self.x[(i, c)];
                }
                self.tmp[(r, c)] = s;
            }
        }
        mul_into(&mut self.m, &self.k, &self.tmp);
        for (p, s) in scale.iter().enumerate().take(pads) {
            if *s != 1.0 {
                self.m.rows_mut(3 * p, 3).scale_mut(*s);
            }
        }
        self.m.iter().all(|v| v.is_finite()) || self.fail()
    }

    fn fail(&mut self) -> bool {
        self.active.iter_mut().for_each(|a| *a = false);
        self.m.fill(0.0);
        self.x.fill(0.0);
        false
    }
}

/// `out = a b` by plain loops: the matrices are small, and nalgebra's general product
/// hands larger ones to a kernel that allocates packing buffers on every call.
fn mul_into<R1, C1, R2, C2, R3, C3, S1, S2, S3>(
    out: &mut nalgebra::Matrix<f64, R1, C1, S1>,
    a: &nalgebra::Matrix<f64, R2, C2, S2>,
    b: &nalgebra::Matrix<f64, R3, C3, S3>,
) where
    R1: nalgebra::Dim,
    C1: nalgebra::Dim,
    R2: nalgebra::Dim,
    C2: nalgebra::Dim,
    R3: nalgebra::Dim,
    C3: nalgebra::Dim,
    S1: nalgebra::StorageMut<f64, R1, C1>,
    S2: nalgebra::Storage<f64, R2, C2>,
    S3: nalgebra::Storage<f64, R3, C3>,
{
    debug_assert_eq!(a.ncols(), b.nrows());
    for r in 0..a.nrows() {
        for c in 0..b.ncols() {
            let mut s = 0.0;
            for i in 0..a.ncols() {
                s += a[(r, i)] * b[(i, c)];
            }
            out[(r, c)] = s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two opposed one-joint fingers on a 5 cm object: joint 0 moves contact 0 along +x
    /// (its normal) at `l` m/rad, joint 1 moves contact 1 along −x.
    fn opposed(l: f64, kq: [f64; 2], kc: f64) -> GraspModel {
        let mut gm = GraspModel::new(2, 2);
        let est = [
            ContactEstimate {
                in_contact: true,
                f_n: 1.0,
                cop: Point3::new(-0.025, 0.0, 0.1),
                normal: Vector3::x(),
                ..Default::default()
            },
            ContactEstimate {
                in_contact: true,
                f_n: 1.0,
                cop: Point3::new(0.025, 0.0, 0.1),
                normal: -Vector3::x(),
                ..Default::default()
            },
        ];
        gm.set_contacts(&est, &[true, true], |p, _, rows| {
            rows.fill(0.0);
            rows[(0, p)] = if p == 0 { l } else { -l };
        });
        let cfg = GraspModelConfig {
            contact_stiffness: kc,
        };
        assert!(gm.solve_stiffness(&kq, &[1.0, 1.0], &cfg));
        gm
    }

    #[test]
    fn opposed_pushes_squeeze_by_the_series_stiffness_and_stay_internal() {
        // Each finger: k_q / l² at the fingertip, in series with k_c. Pushing both by Δq,
        // the free object moves until the forces balance: Δf = 2 l Δq / (1/k_a + 1/k_b).
        let (l, kq, kc) = (0.1, [2.0, 6.0], 5000.0);
        let gm = opposed(l, kq, kc);
        let ks = |k: f64| 1.0 / (l * l / k + 1.0 / kc);
        let dq = DVector::from_vec(vec![1e-3, 1e-3]);
        let df = &gm.m * &dq;
        let expect = 2.0 * l * 1e-3 / (1.0 / ks(kq[0]) + 1.0 / ks(kq[1]));
        // (to the 1e-9 relative regularisation of G K Gᵀ)
        assert!(
            (df[0] - expect).abs() < 1e-5 * expect,
            "{} vs {expect}",
            df[0]
        );
        assert!(
            (df[3] + expect).abs() < 1e-5 * expect,
            "{} vs {expect}",
            df[3]
        );
        // The object moves towards the softer finger by l Δq (k_a − k_b) / (k_a + k_b).
        let dx = &gm.x * &dq;
        let shift = l * 1e-3 * (ks(kq[0]) - ks(kq[1])) / (ks(kq[0]) + ks(kq[1]));
        assert!(
            (dx[0] - shift).abs() < 1e-5 * shift.abs(),
            "{} vs {shift}",
            dx[0]
        );
        // Balance: G Δf = 0 whatever Δq, and pushing one finger alone squeezes both.
        for dq in [[1e-3, 0.0], [0.0, -2e-3], [5e-4, 3e-4]] {
            let df = &gm.m * DVector::from_row_slice(&dq);
            assert!((&gm.g * &df).norm() < 1e-5 * df.norm(), "{df}");
        }
        let one = &gm.m * DVector::from_vec(vec![1e-3, 0.0]);
        assert!(one[0] > 0.0 && one[3] < 0.0 && (one[0] + one[3]).abs() < 1e-9);
        // Two equal opposed forces: no external wrench.
        assert!(gm.external_wrench().norm() < 1e-12);
    }

    #[test]
    fn a_single_contact_cannot_squeeze_a_free_object() {
        let mut gm = GraspModel::new(1, 1);
        let est = [ContactEstimate {
            in_contact: true,
            f_n: 1.0,
            cop: Point3::new(0.0, 0.0, 0.1),
            normal: Vector3::x(),
            ..Default::default()
        }];
        gm.set_contacts(&est, &[true], |_, _, rows| {
            rows.fill(0.0);
            rows[(0, 0)] = 0.1;
        });
        assert!(gm.solve_stiffness(&[2.0], &[1.0], &GraspModelConfig::default()));
        // Without the object, a 10 mrad push would raise the force by k l Δq ≈ 0.2 N.
        let df = &gm.m * DVector::from_vec(vec![1e-2]);
        assert!(df.norm() < 1e-5, "{df}");
    }
}
