//! Grasp quality: the Ferrari–Canny ε metric and the volume of the grasp wrench space.
//!
//! Each contact `i` at `p_i` (m, from the object's reference point) pushing along the unit
//! inward normal `n_i` with friction coefficient μ contributes the edges of its linearised
//! friction cone, `f_ij = n_i + μ (cos θ_j t1 + sin θ_j t2)` for `θ_j = 2π j / k` (unit
//! normal component), and their wrenches `w_ij = (f_ij, p_i × f_ij / ρ)`. Torques are
//! divided by `ρ` (m) so that both halves are in newtons. The grasp wrench space is the
//! convex hull of all `w_ij` (Ferrari and Canny's L1 space: contact normal forces summing
//! to at most 1 N); ε is the radius of the largest ball about the origin inside it (the
//! smallest wrench, in every direction, that the grasp resists with unit total normal
//! force), 0 when the origin is not inside (no force closure). The hull is exact
//! ([`hull`]: an incremental convex hull in any dimension).

use nalgebra::{DMatrix, Point3, Vector3};

/// Edges of each linearised friction cone (8).
pub const CONE_EDGES: usize = 8;

/// The joggle, relative to the points' extent (1e-6): large against the rounding error of
/// a facet normal through nearly dependent points (1e-16 / joggle), which keeps every
/// visibility test consistent (1e-9 was not, on the 6-cube); ε and the volume are exact
/// to this relative precision.
pub const JOGGLE: f64 = 1e-6;

/// One contact of a grasp: where it is and which way it pushes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Contact point, m, relative to the object's reference point (its centre of mass).
    pub point: Point3<f64>,
    /// Unit normal pointing into the object (the direction the finger pushes).
    pub normal: Vector3<f64>,
}

/// The quality of a grasp.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspQuality {
    /// Ferrari–Canny ε, N per N of total normal force (0 without force closure).
    pub epsilon: f64,
    /// Volume of the grasp wrench space, in (N)⁶ for unit total normal force with torques
    /// divided by `rho` (0 when the wrenches span fewer than six dimensions).
    pub volume: f64,
    /// Whether the origin lies strictly inside the wrench space (force closure).
    pub force_closure: bool,
    /// Dimension of the space the wrenches span (6 for a full grasp; 5 for two point
    /// contacts, which cannot resist a torque about the line through them).
    pub rank: usize,
    /// The torque scale ρ used, m.
    pub rho: f64,
}

/// The primitive wrenches of `contacts` (see the module doc), six numbers each.
pub fn wrenches(contacts: &[Contact], mu: f64, edges: usize, rho: f64) -> Vec<Vec<f64>> {
    let mut out = Vec::with_capacity(contacts.len() * edges);
    for c in contacts {
        let n = c.normal.normalize();
        let helper = if n.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let t1 = (helper - n * n.dot(&helper)).normalize();
        let t2 = n.cross(&t1);
        for j in 0..edges {
            let th = std::f64::consts::TAU * j as f64 / edges as f64;
            let f = n + mu * (th.cos() * t1 + th.sin() * t2);
            let tau = c.point.coords.cross(&f) / rho;
            out.push(vec![f.x, f.y, f.z, tau.x, tau.y, tau.z]);
        }
    }
    out
}

/// ε and the wrench-space volume of a grasp with friction coefficient `mu` and `edges`
/// cone edges. `rho` is the torque scale, m (`None`: the largest contact distance from the
/// reference point).
pub fn grasp_quality(
    contacts: &[Contact],
    mu: f64,
    edges: usize,
    rho: Option<f64>,
) -> GraspQuality {
    let rho = rho.unwrap_or_else(|| torque_scale(contacts));
    let w = wrenches(contacts, mu, edges.max(3), rho);
    let h = hull(&w, 6);
    GraspQuality {
        epsilon: h.epsilon.max(0.0),
        volume: h.volume,
        force_closure: h.rank == 6 && h.epsilon > 1e-9,
        rank: h.rank,
        rho,
    }
}

/// ε alone: [`grasp_quality`]'s `epsilon` without the volume, whose determinant per facet
/// costs about as much again.
pub fn grasp_epsilon(contacts: &[Contact], mu: f64, edges: usize, rho: Option<f64>) -> f64 {
    let rho = rho.unwrap_or_else(|| torque_scale(contacts));
    let w = wrenches(contacts, mu, edges.max(3), rho);
    hull_in(&w, 6, false).epsilon.max(0.0)
}

/// The default torque scale ρ: the largest contact distance from the reference point, m.
fn torque_scale(contacts: &[Contact]) -> f64 {
    contacts
        .iter()
        .map(|c| c.point.coords.norm())
        .fold(0.0, f64::max)
        .max(1e-6)
}

/// A convex hull, reduced to what the metrics need.
#[derive(Clone, Debug, PartialEq)]
pub struct Hull {
    /// Dimension spanned by the points (affine rank).
    pub rank: usize,
    /// The smallest signed distance from the origin to a facet's hyperplane (positive
    /// when the origin is inside; 0 when the points span fewer than `d` dimensions).
    pub epsilon: f64,
    /// Volume (0 when degenerate).
    pub volume: f64,
    /// Facets (each a simplex of `d` point indices), empty when degenerate.
    pub facets: Vec<Vec<usize>>,
}

/// The largest dimension [`hull`] takes (8).
pub const MAX_DIM: usize = 8;

type Pt = [f64; MAX_DIM];

struct Facet {
    verts: [u32; MAX_DIM],
    normal: Pt,
    offset: f64,
}

fn dotn<const D: usize>(a: &Pt, b: &Pt) -> f64 {
    (0..D).map(|k| a[k] * b[k]).sum()
}

/// The unit normal and offset (`n·x = offset`) of the hyperplane through `d` points, by
/// Gram–Schmidt on their differences and the coordinate axis farthest from their span;
/// `None` when they are affinely dependent. Allocation-free.
fn plane<const D: usize>(pts: &[Pt], verts: &[u32]) -> Option<(Pt, f64)> {
    let d = D;
    let o = &pts[verts[0] as usize];
    let mut basis = [[0.0; MAX_DIM]; MAX_DIM];
    let mut scale: f64 = 0.0;
    for (r, &v) in verts[1..d].iter().enumerate() {
        let mut w = [0.0; MAX_DIM];
        for k in 0..d {
            w[k] = pts[v as usize][k] - o[k];
        }
        scale = scale.max(dotn::<D>(&w, &w).sqrt());
        for _ in 0..2 {
            for b in basis.iter().take(r) {
                let c = dotn::<D>(&w, b);
                for k in 0..d {
                    w[k] -= c * b[k];
                }
            }
        }
        let n = dotn::<D>(&w, &w).sqrt();
        if n.is_nan() || n <= 1e-12 * scale.max(1e-300) {
            return None;
        }
        for k in 0..d {
            basis[r][k] = w[k] / n;
        }
    }
    // The coordinate axis farthest from the span: the one whose projection onto the
    // orthonormal basis is shortest (|P e_k|² = Σ_r b_r[k]²), orthogonalised alone.
    let mut axis = 0;
    let mut least = f64::INFINITY;
    for k in 0..d {
        let p: f64 = basis.iter().take(d - 1).map(|b| b[k] * b[k]).sum();
        if p < least {
            (axis, least) = (k, p);
        }
    }
    let mut n = [0.0; MAX_DIM];
    n[axis] = 1.0;
    for _ in 0..2 {
        for b in basis.iter().take(d - 1) {
            let c = dotn::<D>(&n, b);
            for k in 0..d {
                n[k] -= c * b[k];
            }
        }
    }
    let len = dotn::<D>(&n, &n).sqrt();
    if len.is_nan() || len <= 1e-9 {
        return None;
    }
    for v in n.iter_mut().take(d) {
        *v /= len;
    }
    Some((n, dotn::<D>(&n, o)))
}

/// |det| of the d×d matrix of rows `v_r − c`, by Gaussian elimination with partial pivoting.
fn abs_det<const D: usize>(pts: &[Pt], verts: &[u32], c: &Pt) -> f64 {
    let d = D;
    let mut m = [[0.0; MAX_DIM]; MAX_DIM];
    for r in 0..d {
        for k in 0..d {
            m[r][k] = pts[verts[r] as usize][k] - c[k];
        }
    }
    let mut det = 1.0;
    for col in 0..d {
        let piv = (col..d)
            .max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))
            .expect("rows");
        if m[piv][col] == 0.0 {
            return 0.0;
        }
        m.swap(piv, col);
        det *= m[col][col];
        for r in col + 1..d {
            let f = m[r][col] / m[col][col];
            for k in col..d {
                m[r][k] -= f * m[col][k];
            }
        }
    }
    det.abs()
}

/// The convex hull of `points` in `d` ≤ [`MAX_DIM`] dimensions: an incremental
/// (beneath–beyond) hull over the points joggled by [`JOGGLE`] (1e-6) of their extent (a
/// fixed pattern, so the result is deterministic), which puts them in general position:
/// every facet is a simplex. Fixed-size arithmetic, no allocation per facet.
///
/// # Panics
/// If `d` exceeds [`MAX_DIM`] or a point has fewer than `d` coordinates.
pub fn hull(points: &[Vec<f64>], d: usize) -> Hull {
    hull_in(points, d, true)
}

/// [`hull`], with the volume only when `volume` (else 0): the dimension dispatched to a
/// copy of the algorithm for each, so that its fixed-size loops unroll.
fn hull_in(points: &[Vec<f64>], d: usize, volume: bool) -> Hull {
    match d {
        0 => hull_d::<0>(points, volume),
        1 => hull_d::<1>(points, volume),
        2 => hull_d::<2>(points, volume),
        3 => hull_d::<3>(points, volume),
        4 => hull_d::<4>(points, volume),
        5 => hull_d::<5>(points, volume),
        6 => hull_d::<6>(points, volume),
        7 => hull_d::<7>(points, volume),
        8 => hull_d::<8>(points, volume),
        _ => panic!("hull: at most {MAX_DIM} dimensions"),
    }
}

fn hull_d<const D: usize>(points: &[Vec<f64>], with_volume: bool) -> Hull {
    let d = D;
    let degenerate = |rank| Hull {
        rank,
        epsilon: 0.0,
        volume: 0.0,
        facets: Vec::new(),
    };
    if points.len() <= d {
        return degenerate(affine_rank(points, d));
    }
    let scale = points
        .iter()
        .flat_map(|p| p.iter().map(|v| v.abs()))
        .fold(0.0, f64::max)
        .max(1e-300);
    let rank = affine_rank(points, d);
    if rank < d {
        return degenerate(rank);
    }
    // Joggle: a deterministic pattern (a fixed LCG).
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let pts: Vec<Pt> = points
        .iter()
        .map(|p| {
            let mut q = [0.0; MAX_DIM];
            for k in 0..d {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
                q[k] = p[k] + u * JOGGLE * scale;
            }
            q
        })
        .collect();
    // Initial simplex: greedily the points farthest from the affine hull of those chosen.
    let far = (0..pts.len())
        .max_by(|&a, &b| dist2(&pts[a], &pts[0]).total_cmp(&dist2(&pts[b], &pts[0])))
        .unwrap_or(0);
    let mut chosen = vec![far];
    while chosen.len() < d + 1 {
        let basis = orthonormal_basis(&pts, &chosen);
        let best = (0..pts.len())
            .filter(|i| !chosen.contains(i))
            .max_by(|&a, &b| {
                residual(&pts[a], &pts[chosen[0]], &basis).total_cmp(&residual(
                    &pts[b],
                    &pts[chosen[0]],
                    &basis,
                ))
            })
            .expect("more than d points");
        chosen.push(best);
    }
    let mut interior = [0.0; MAX_DIM];
    for k in 0..d {
        interior[k] = chosen.iter().map(|&i| pts[i][k]).sum::<f64>() / (d + 1) as f64;
    }
    let tol = 1e-12 * scale;
    let make = |verts: [u32; MAX_DIM]| -> Option<Facet> {
        let (normal, offset) = plane::<D>(&pts, &verts[..d])?;
        if dotn::<D>(&normal, &interior) - offset > 0.0 {
            let mut flipped = normal;
            flipped.iter_mut().for_each(|v| *v = -*v);
            Some(Facet {
                verts,
                normal: flipped,
                offset: -offset,
            })
        } else {
            Some(Facet {
                verts,
                normal,
                offset,
            })
        }
    };
    let mut facets: Vec<Facet> = (0..=d)
        .filter_map(|skip| {
            let mut v = [u32::MAX; MAX_DIM];
            for (k, &i) in chosen.iter().enumerate().filter(|(k, _)| *k != skip) {
                v[if k < skip { k } else { k - 1 }] = i as u32;
            }
            make(v)
        })
        .collect();
    let mut ridges: Vec<[u32; MAX_DIM]> = Vec::new();
    let mut visible = Vec::new();
    for (i, p) in pts.iter().enumerate() {
        if chosen.contains(&i) {
            continue;
        }
        visible.clear();
        visible.extend(
            (0..facets.len()).filter(|&f| dotn::<D>(&facets[f].normal, p) - facets[f].offset > tol),
        );
        if visible.is_empty() {
            continue;
        }
        // Horizon ridges: the (d−1)-subsets of visible facets that belong to exactly one
        // (sorted, so the order of the new facets is fixed).
        ridges.clear();
        for &f in &visible {
            for skip in 0..d {
                let mut r = [u32::MAX; MAX_DIM];
                let mut n = 0;
                for (k, &v) in facets[f].verts[..d].iter().enumerate() {
                    if k != skip {
                        r[n] = v;
                        n += 1;
                    }
                }
                r[..d - 1].sort_unstable();
                ridges.push(r);
            }
        }
        ridges.sort_unstable();
        let mut keep = vec![true; facets.len()];
        for &f in &visible {
            keep[f] = false;
        }
        let mut k = 0;
        facets.retain(|_| {
            k += 1;
            keep[k - 1]
        });
        let mut j = 0;
        while j < ridges.len() {
            let mut e = j + 1;
            while e < ridges.len() && ridges[e] == ridges[j] {
                e += 1;
            }
            if e - j == 1 {
                let mut verts = ridges[j];
                verts[d - 1] = i as u32;
                if let Some(f) = make(verts) {
                    facets.push(f);
                }
            }
            j = e;
        }
    }
    let epsilon = facets
        .iter()
        .map(|f| f.offset)
        .fold(f64::INFINITY, f64::min);
    let fact: f64 = (1..=d).map(|k| k as f64).product();
    let volume = if with_volume {
        facets
            .iter()
            .map(|f| abs_det::<D>(&pts, &f.verts[..d], &interior) / fact)
            .sum()
    } else {
        0.0
    };
    Hull {
        rank,
        epsilon,
        volume,
        facets: facets
            .into_iter()
            .map(|f| f.verts[..d].iter().map(|&v| v as usize).collect())
            .collect(),
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Orthonormal basis of the directions `p_k − p_0` of the chosen points (coordinates past
/// the dimension are 0 and stay 0).
fn orthonormal_basis(pts: &[Pt], chosen: &[usize]) -> Vec<Vec<f64>> {
    let mut basis: Vec<Vec<f64>> = Vec::new();
    for &c in &chosen[1..] {
        let mut v: Vec<f64> = pts[c]
            .iter()
            .zip(&pts[chosen[0]])
            .map(|(a, b)| a - b)
            .collect();
        for b in &basis {
            let k = dot(&v, b);
            v.iter_mut().zip(b).for_each(|(x, y)| *x -= k * y);
        }
        let n = dot(&v, &v).sqrt();
        if n > 0.0 {
            basis.push(v.iter().map(|x| x / n).collect());
        }
    }
    basis
}

/// Distance of `p` from the affine space through `o` spanned by `basis`.
fn residual(p: &[f64], o: &[f64], basis: &[Vec<f64>]) -> f64 {
    let mut v: Vec<f64> = p.iter().zip(o).map(|(a, b)| a - b).collect();
    for b in basis {
        let k = dot(&v, b);
        v.iter_mut().zip(b).for_each(|(x, y)| *x -= k * y);
    }
    dot(&v, &v).sqrt()
}

/// The affine rank of points: the dimension of their affine hull (relative tolerance 1e-9).
pub fn affine_rank(points: &[Vec<f64>], d: usize) -> usize {
    if points.len() < 2 {
        return 0;
    }
    let scale = points
        .iter()
        .flat_map(|p| p.iter().map(|v| v.abs()))
        .fold(0.0, f64::max)
        .max(1e-300);
    let m = DMatrix::from_fn(points.len() - 1, d, |r, c| points[r + 1][c] - points[0][c]);
    let sv = m.singular_values();
    sv.iter().filter(|s| **s > 1e-9 * scale).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit normal and offset (`n·x = offset`) of the hyperplane through `d` points, by
    /// the generalised cross product (cofactors); `None` when they are affinely dependent.
    fn hyperplane(pts: &[Vec<f64>], verts: &[usize], d: usize) -> Option<(Vec<f64>, f64)> {
        let o = &pts[verts[0]];
        let rows: Vec<Vec<f64>> = verts[1..]
            .iter()
            .map(|&v| pts[v].iter().zip(o).map(|(a, b)| a - b).collect())
            .collect();
        let mut n = vec![0.0; d];
        for (j, nj) in n.iter_mut().enumerate() {
            let minor =
                DMatrix::from_fn(d - 1, d - 1, |r, c| rows[r][if c < j { c } else { c + 1 }]);
            let sign = if j % 2 == 0 { 1.0 } else { -1.0 };
            *nj = sign * minor.determinant();
        }
        let len = dot(&n, &n).sqrt();
        if !(len.is_finite() && len > 1e-300) {
            return None;
        }
        n.iter_mut().for_each(|v| *v /= len);
        let offset = dot(&n, o);
        Some((n, offset))
    }

    /// Every facet by brute force (hyperplanes by cofactors, not the hull's Gram–Schmidt): the hyperplanes through d-subsets with all points on one
    /// side; ε = the smallest offset, volume = sum of the cones from the centroid.
    fn brute(points: &[Vec<f64>], d: usize) -> (f64, f64) {
        let n = points.len();
        let c: Vec<f64> = (0..d)
            .map(|k| points.iter().map(|p| p[k]).sum::<f64>() / n as f64)
            .collect();
        let mut eps = f64::INFINITY;
        let mut vol = 0.0;
        let fact: f64 = (1..=d).map(|k| k as f64).product();
        let mut idx: Vec<usize> = (0..d).collect();
        loop {
            if let Some((nrm, off)) = hyperplane(points, &idx, d) {
                let s: Vec<f64> = points.iter().map(|p| dot(&nrm, p) - off).collect();
                let (lo, hi) = s
                    .iter()
                    .fold((0.0f64, 0.0f64), |(a, b), v| (a.min(*v), b.max(*v)));
                if lo > -1e-12 || hi < 1e-12 {
                    let sign = if hi < 1e-12 { 1.0 } else { -1.0 };
                    eps = eps.min(sign * off);
                    let m = DMatrix::from_fn(d, d, |r, k| points[idx[r]][k] - c[k]);
                    vol += m.determinant().abs() / fact;
                }
            }
            // Next combination.
            let mut i = d;
            loop {
                if i == 0 {
                    return (eps, vol);
                }
                i -= 1;
                if idx[i] < n - d + i {
                    idx[i] += 1;
                    for k in i + 1..d {
                        idx[k] = idx[k - 1] + 1;
                    }
                    break;
                }
            }
        }
    }

    #[test]
    fn the_hull_of_a_cross_polytope_and_a_cube_in_six_dimensions_is_analytic() {
        let mut cross = Vec::new();
        for k in 0..6 {
            for s in [1.0, -1.0] {
                let mut p = vec![0.0; 6];
                p[k] = s;
                cross.push(p);
            }
        }
        let h = hull(&cross, 6);
        assert!(
            (h.epsilon - 1.0 / 6f64.sqrt()).abs() < 1e-5,
            "{}",
            h.epsilon
        );
        assert!((h.volume - 64.0 / 720.0).abs() < 1e-5, "{}", h.volume);
        assert_eq!(h.facets.len(), 64);
        // The d-cube: every facet holds 2^(d-1) coplanar points (the worst case for the
        // joggle); ε = 1, volume 2^d.
        for d in 2..=6 {
            let cube: Vec<Vec<f64>> = (0..1usize << d)
                .map(|i| {
                    (0..d)
                        .map(|k| if i >> k & 1 == 1 { 1.0 } else { -1.0 })
                        .collect()
                })
                .collect();
            let h = hull(&cube, d);
            assert!((h.epsilon - 1.0).abs() < 1e-5, "d {d}: {}", h.epsilon);
            let v = (1usize << d) as f64;
            assert!((h.volume - v).abs() < 1e-5 * v, "d {d}: {}", h.volume);
        }
    }

    #[test]
    fn the_incremental_hull_matches_brute_force_facet_enumeration() {
        let mut state = 7u64;
        let mut rnd = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for (d, n) in [(3, 20), (4, 14), (6, 11), (6, 13)] {
            for _ in 0..3 {
                let pts: Vec<Vec<f64>> = (0..n)
                    .map(|_| (0..d).map(|_| rnd() + 0.1).collect())
                    .collect();
                let h = hull(&pts, d);
                let (eps, vol) = brute(&pts, d);
                assert!(
                    (h.epsilon - eps).abs() < 1e-5,
                    "d {d}: {} vs {eps}",
                    h.epsilon
                );
                assert!(
                    (h.volume - vol).abs() < 1e-5 * vol.max(1.0),
                    "d {d}: {} vs {vol}",
                    h.volume
                );
            }
        }
    }

    /// Two contacts 6 cm apart along x, pushing toward each other.
    fn antipodal() -> [Contact; 2] {
        [
            Contact {
                point: Point3::new(0.03, 0.0, 0.0),
                normal: -Vector3::x(),
            },
            Contact {
                point: Point3::new(-0.03, 0.0, 0.0),
                normal: Vector3::x(),
            },
        ]
    }

    #[test]
    fn two_antipodal_point_contacts_are_not_force_closure_in_six_dimensions() {
        // Torsion about the line through the contacts cannot be resisted: rank 5, ε = 0.
        let c = antipodal();
        let q = grasp_quality(&c, 0.8, 8, None);
        assert_eq!(q.rank, 5);
        assert_eq!((q.epsilon, q.volume, q.force_closure), (0.0, 0.0, false));
    }

    #[test]
    fn the_force_space_of_two_antipodal_contacts_is_a_prism_with_analytic_epsilon() {
        // Forces only: edges (±1, μ cos θ, μ sin θ): a prism over the k-gon of circumradius
        // μ between x = ±1, so ε = min(1, μ cos(π/k)).
        for (mu, k) in [(0.5, 8), (0.8, 4), (1.5, 6)] {
            let c = antipodal();
            let f: Vec<Vec<f64>> = wrenches(&c, mu, k, 1.0)
                .into_iter()
                .map(|w| w[..3].to_vec())
                .collect();
            let h = hull(&f, 3);
            let want = (mu * (std::f64::consts::PI / k as f64).cos()).min(1.0);
            assert!(
                (h.epsilon - want).abs() < 1e-5,
                "mu {mu} k {k}: {} vs {want}",
                h.epsilon
            );
        }
    }

    #[test]
    fn epsilon_alone_equals_the_full_metric_bit_for_bit() {
        // Three fingers on a sphere (force closure) and two antipodal contacts (not).
        let sphere: Vec<Contact> = (0..3)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 3.0 + 0.2;
                let p = Point3::new(0.03 * a.cos(), 0.03 * a.sin(), 0.004 * k as f64);
                Contact {
                    point: p,
                    normal: -p.coords.normalize(),
                }
            })
            .collect();
        for (contacts, mu) in [(sphere, 0.6), (antipodal().to_vec(), 0.5)] {
            let full = grasp_quality(&contacts, mu, CONE_EDGES, None);
            let eps = grasp_epsilon(&contacts, mu, CONE_EDGES, None);
            assert_eq!(eps.to_bits(), full.epsilon.to_bits());
        }
    }

    #[test]
    fn three_fingers_on_a_sphere_are_force_closure_and_match_brute_force() {
        // Three contacts 120° apart on the equator of a 3 cm sphere, normals to its centre.
        let r = 0.03;
        let c: Vec<Contact> = (0..3)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / 3.0;
                let p = Vector3::new(a.cos(), a.sin(), 0.0) * r;
                Contact {
                    point: Point3::from(p),
                    normal: -p.normalize(),
                }
            })
            .collect();
        let q = grasp_quality(&c, 0.5, 4, None);
        assert!(q.force_closure && q.rank == 6, "{q:?}");
        let w = wrenches(&c, 0.5, 4, r);
        let (eps, vol) = brute(&w, 6);
        // Brute force on the exact (unjoggled) points: coplanar facets count more than once
        // in its volume, so only ε is compared.
        assert!((q.epsilon - eps).abs() < 1e-5, "{} vs {eps}", q.epsilon);
        assert!(vol > 0.0 && q.volume > 0.0);
        // Friction widens the cones: ε grows with μ; without friction there is no closure.
        assert!(grasp_quality(&c, 0.8, 4, None).epsilon > q.epsilon);
        assert!(!grasp_quality(&c, 0.0, 4, None).force_closure);
    }
}
