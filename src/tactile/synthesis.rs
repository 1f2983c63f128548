//! Taxel maps from the physics: Parry point queries shape the map, the solver's pad force
//! sets its magnitude.
//!
//! Per pad and tick:
//! 1. pads with no solver contact are skipped (their map is zero);
//! 2. the signed distance `d_k` from each taxel to the nearest touching object surface
//!    (`project_local_point` in the object's frame; negative inside);
//! 3. an elastic-foundation skin `σ_k = k_skin · max(0, δ − d_k)`, `k_skin = E / t`, with
//!    the one indentation `δ` for which `Σ σ_k a_k` equals the solver's normal force on the
//!    pad (piecewise linear and increasing in δ: solved exactly after sorting `d_k`);
//! 4. shear: on a 3-axis pad each taxel reports the traction `σ_k f_t / F_n` (so
//!    `Σ τ_k a_k = f_t`); on a pressure-only pad the pattern is sampled at `p_k − s` with
//!    `s = P_T f_t / K_s`, which displaces the centre of pressure by `s` (the lesson's model).
//!
//! Forces are those the object exerts **on the pad** (the sensor's convention).

use super::{Taxel, TaxelLayout};
use crate::convert::*;
use crate::model::{HandModel, PadShape, TaxelGrid};
use crate::sim::{GroundTruth, World};
use nalgebra::{Isometry3, Vector3};
use parry3d::math::{Pose, Vector};

/// The true (noise-free) map of one pad.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PadMap {
    /// Normal pressure per taxel, Pa.
    pub pressure: Vec<f64>,
    /// Tangential traction per taxel in the pad frame, Pa (3-axis pads; empty otherwise).
    pub shear: Vec<Vector3<f64>>,
}

impl PadMap {
    /// A zero map for `n` taxels.
    pub fn zeros(n: usize, three_axis: bool) -> Self {
        PadMap {
            pressure: vec![0.0; n],
            shear: if three_axis {
                vec![Vector3::zeros(); n]
            } else {
                Vec::new()
            },
        }
    }

    fn clear(&mut self) {
        self.pressure.iter_mut().for_each(|p| *p = 0.0);
        self.shear.iter_mut().for_each(|s| *s = Vector3::zeros());
    }
}

/// What the synthesis knows of one pad.
#[derive(Clone, Debug)]
pub struct PadGeometry {
    /// Pad name.
    pub name: String,
    /// Body carrying the pad.
    pub body: usize,
    /// Collision shapes of the pad link (contacts on them are pad contacts).
    pub shapes: Vec<usize>,
    /// Pad frame in the body frame.
    pub pose_in_body: Isometry3<f64>,
    /// Surface shape.
    pub shape: PadShape,
    /// Grid and skin.
    pub grid: TaxelGrid,
    /// Taxels in the pad frame.
    pub layout: TaxelLayout,
}

impl PadGeometry {
    /// The pads of a hand.
    pub fn of_hand(hand: &HandModel) -> Vec<PadGeometry> {
        hand.pads
            .iter()
            .map(|p| PadGeometry {
                name: p.name.clone(),
                body: p.body,
                shapes: p.shape_indices.clone(),
                pose_in_body: p.pose_in_body,
                shape: p.shape.clone(),
                grid: p.taxels,
                layout: TaxelLayout::new(&p.shape, &p.taxels),
            })
            .collect()
    }

    /// A pad on body 0 at the body origin (for rigs and unit tests).
    pub fn standalone(name: &str, shape: PadShape, grid: TaxelGrid) -> Self {
        PadGeometry {
            name: name.into(),
            body: 0,
            shapes: vec![0],
            pose_in_body: Isometry3::identity(),
            layout: TaxelLayout::new(&shape, &grid),
            shape,
            grid,
        }
    }

    /// Skin foundation stiffness `E / t`, Pa/m.
    pub fn skin_stiffness(&self) -> f64 {
        self.grid.modulus / self.grid.skin_thickness
    }
}

/// The physical contact load on one pad, as the synthesis uses it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PadLoad {
    /// Normal force on the pad, N (≥ 0).
    pub normal_force: f64,
    /// Tangential force on the pad, pad frame, N.
    pub tangential_force: Vector3<f64>,
    /// The contact's true friction coefficient (`None`: unknown; shear is then shared in
    /// proportion to pressure). With it, 3-axis maps carry partial slip: see
    /// [`partial_slip_traction`].
    pub friction: Option<f64>,
}

/// Turns ground truth into taxel maps. Holds scratch buffers: no allocation per tick.
#[derive(Clone, Debug)]
pub struct Synthesizer {
    /// The pads, in model order.
    pub pads: Vec<PadGeometry>,
    /// Taxel positions per pad, pad frame, as three coordinate arrays (the distance loop
    /// over them vectorises).
    taxels_f32: Vec<[Vec<f32>; 3]>,
    /// Shifted taxel positions (pressure-only pads under shear), same layout.
    shifted: [Vec<f32>; 3],
    /// One object's distances, f32.
    dist_f32: Vec<f32>,
    dist: Vec<f64>,
    order: Vec<(f64, f64)>,
    traction: Vec<f64>,
    /// Loaded taxels of the traction solve (s², area, index): a reusable buffer.
    active: Vec<(f64, f64, usize)>,
    objects: Vec<usize>,
}

impl Synthesizer {
    /// For the pads of `hand`.
    pub fn new(hand: &HandModel) -> Self {
        Self::from_pads(PadGeometry::of_hand(hand))
    }

    /// For explicit pads.
    pub fn from_pads(pads: Vec<PadGeometry>) -> Self {
        let taxels_f32 = pads
            .iter()
            .map(|p| {
                let t = &p.layout.taxels;
                [
                    t.iter().map(|t| t.position.x as f32).collect(),
                    t.iter().map(|t| t.position.y as f32).collect(),
                    t.iter().map(|t| t.position.z as f32).collect(),
                ]
            })
            .collect();
        let n = pads.iter().map(|p| p.layout.len()).max().unwrap_or(0);
        Synthesizer {
            pads,
            taxels_f32,
            shifted: [vec![0.0; n], vec![0.0; n], vec![0.0; n]],
            dist_f32: vec![0.0; n],
            dist: Vec::with_capacity(n),
            order: Vec::with_capacity(n),
            traction: Vec::with_capacity(n),
            active: Vec::with_capacity(n),
            objects: Vec::with_capacity(4),
        }
    }

    /// Empty maps, one per pad.
    pub fn empty_maps(&self) -> Vec<PadMap> {
        self.pads
            .iter()
            .map(|p| PadMap::zeros(p.layout.len(), p.grid.three_axis))
            .collect()
    }

    /// The loads on every pad, from ground truth, in each pad's frame.
    pub fn loads(&self, world: &World, truth: &GroundTruth, out: &mut Vec<PadLoad>) {
        out.clear();
        for (pi, pad) in self.pads.iter().enumerate() {
            let pc = &truth.pads[pi].contact;
            if !truth.pads[pi].in_contact || pc.normal_force <= 0.0 {
                out.push(PadLoad::default());
                continue;
            }
            let pose = world.body_pose(pad.body) * pad.pose_in_body;
            // The force on the pad is minus the force on the object.
            let ft_world = -pc.tangential_force;
            out.push(PadLoad {
                normal_force: pc.normal_force,
                tangential_force: pose.inverse_transform_vector(&ft_world),
                friction: Some(pc.friction),
            });
        }
    }

    /// Synthesises every pad's map for the world's current contacts.
    pub fn synthesize(&mut self, world: &World, truth: &GroundTruth, maps: &mut [PadMap]) {
        for pi in 0..self.pads.len() {
            let pc = &truth.pads[pi];
            if !pc.in_contact || pc.contact.normal_force <= 0.0 {
                maps[pi].clear();
                continue;
            }
            let pad = &self.pads[pi];
            // Objects touching this pad.
            self.objects.clear();
            for (oi, c) in &truth.points {
                if c.sensed_by(pi) && !self.objects.contains(oi) {
                    self.objects.push(*oi);
                }
            }
            let pad_pose = world.body_pose_f32(pad.body) * iso_to_glam(&pad.pose_in_body);
            let pose64 = iso_from_glam(&pad_pose);
            let load = PadLoad {
                normal_force: pc.contact.normal_force,
                friction: Some(pc.contact.friction),
                tangential_force: pose64.inverse_transform_vector(&-pc.contact.tangential_force),
            };
            let shift = self.begin(pi, &load);
            for oi in 0..self.objects.len() {
                let (shape, obj_pose) = world.object_geometry(self.objects[oi]);
                self.add_object(pi, &pad_pose, shape, &obj_pose, shift);
            }
            self.finish(pi, &load, &mut maps[pi]);
        }
    }

    /// The map of pad `pi` at `pad_pose` (world) against `objects` (shape, world pose)
    /// under `load`. The building block of [`Synthesizer::synthesize`], usable on its own.
    pub fn map_pad(
        &mut self,
        pi: usize,
        pad_pose: &Pose,
        objects: &[(&dyn parry3d::shape::Shape, Pose)],
        load: &PadLoad,
        out: &mut PadMap,
    ) {
        let shift = self.begin(pi, load);
        for (shape, obj_pose) in objects {
            self.add_object(pi, pad_pose, *shape, obj_pose, shift);
        }
        self.finish(pi, load, out);
    }

    /// Resets the distances of pad `pi`; returns the pattern shift of a pressure-only pad.
    fn begin(&mut self, pi: usize, load: &PadLoad) -> Vector {
        let pad = &self.pads[pi];
        self.dist.clear();
        self.dist.resize(pad.layout.len(), f64::INFINITY);
        if pad.grid.three_axis {
            Vector::ZERO
        } else {
            // Pressure-only pads: the pattern moves by s = P_T f_t / K_s.
            let ft = load.tangential_force;
            vec_to_glam(&(Vector3::new(ft.x, ft.y, 0.0) / pad.grid.shear_stiffness))
        }
    }

    /// Lowers each taxel's distance to that of one more touching object.
    fn add_object(
        &mut self,
        pi: usize,
        pad_pose: &Pose,
        shape: &dyn parry3d::shape::Shape,
        obj_pose: &Pose,
        shift: Vector,
    ) {
        let pad = &self.pads[pi];
        let n = pad.layout.len();
        let to_obj = obj_pose.inverse() * *pad_pose;
        let [xs, ys, zs] = if shift == Vector::ZERO {
            &self.taxels_f32[pi]
        } else {
            // The pattern value at p_k is the unshifted pattern's at the surface point a
            // distance s behind it.
            let [x0, y0, z0] = &self.taxels_f32[pi];
            for k in 0..n {
                let q = onto_surface(&pad.shape, Vector::new(x0[k], y0[k], z0[k]) - shift);
                self.shifted[0][k] = q.x;
                self.shifted[1][k] = q.y;
                self.shifted[2][k] = q.z;
            }
            &self.shifted
        };
        let out = &mut self.dist_f32[..n];
        let frame = Frame::of(&to_obj);
        match Sdf::of(shape) {
            // The common shapes get their own loops, which vectorise.
            Sdf::Ball(r) => frame.fill(xs, ys, zs, out, |p| ball_distance(r, p)),
            Sdf::Cuboid(h) => frame.fill(xs, ys, zs, out, |p| cuboid_distance(h, p)),
            sdf => frame.fill(xs, ys, zs, out, |p| sdf.signed_distance(p)),
        }
        for (d, e) in self.dist.iter_mut().zip(out.iter()) {
            *d = d.min(*e as f64);
        }
    }

    /// Solves the indentation and writes the map.
    fn finish(&mut self, pi: usize, load: &PadLoad, out: &mut PadMap) {
        let pad = &self.pads[pi];
        let n = pad.layout.len();
        let f_n = load.normal_force;
        if f_n.is_nan() || f_n <= 0.0 {
            out.clear();
            return;
        }
        let k_skin = pad.skin_stiffness();
        let Some(delta) = solve_indentation(
            &self.dist,
            &pad.layout.taxels,
            f_n / k_skin,
            &mut self.order,
        ) else {
            out.clear();
            return;
        };
        for k in 0..n {
            out.pressure[k] = k_skin * (delta - self.dist[k]).max(0.0);
        }
        if pad.grid.three_axis {
            let ft = load.tangential_force.norm();
            match load.friction {
                Some(mu) if mu > 0.0 && ft > 0.0 => {
                    let dir = load.tangential_force / ft;
                    partial_slip_traction(
                        &out.pressure,
                        &pad.layout.taxels,
                        mu,
                        ft,
                        &mut self.traction,
                        &mut self.active,
                    );
                    for k in 0..n {
                        out.shear[k] = dir * self.traction[k];
                    }
                }
                _ => {
                    for k in 0..n {
                        out.shear[k] = load.tangential_force * (out.pressure[k] / f_n);
                    }
                }
            }
        }
    }
}

/// Tangential traction magnitudes (Pa) of a contact under tangential load `f_t` (N) with
/// friction `mu`, after Cattaneo and Mindlin: the contact sticks in its interior and slips
/// in an annulus at its edge, where the traction is at its local limit `μ σ`. For a Hertzian
/// pressure `p = p₀ √(1 − r²/a²)` the traction is `μ p − μ p₀ √(c²/a² − r²/a²)` inside the
/// stick radius `c` and `μ p` outside it, with `(c/a)³ = 1 − f_t / (μ F_n)`. Written in the
/// map's own pressures (`r²/a² = 1 − (σ/p₀)²`, `p₀` the peak), that is
/// `τ_k = μ σ_k − μ p₀ √(max(0, s_k² − u))` with `s_k = σ_k / p₀` and `u = 1 − c²/a²`;
/// `u` is solved so that `Σ τ_k a_k = f_t` exactly (Newton on a monotone function), so the
/// map still carries exactly the physics' force. At `f_t ≥ μ F_n` every taxel slips.
/// `scratch` is a reusable buffer (its contents are overwritten).
pub fn partial_slip_traction(
    pressure: &[f64],
    taxels: &[crate::tactile::Taxel],
    mu: f64,
    f_t: f64,
    out: &mut Vec<f64>,
    scratch: &mut Vec<(f64, f64, usize)>,
) {
    let n = pressure.len();
    out.clear();
    out.resize(n, 0.0);
    let p0 = pressure.iter().copied().fold(0.0, f64::max);
    let f_n: f64 = pressure.iter().zip(taxels).map(|(p, t)| p * t.area).sum();
    if p0 <= 0.0 || f_n <= 0.0 {
        return;
    }
    let cap = mu * f_n;
    if f_t >= cap {
        for k in 0..n {
            out[k] = pressure[k] * f_t / f_n;
        }
        return;
    }
    // G(u) = Σ a_k √(max(0, s_k² − u)), decreasing from G(0) = F_n / p₀ to G(1) = 0; we
    // need G(u) = (μ F_n − f_t) / (μ p₀).
    let target = (cap - f_t) / (mu * p0);
    // Only the loaded taxels enter G (an unloaded one has s² − u ≤ 0 for every u in
    // [0, 1]), in map order so that the sums are the same; each as (s², a, k), the two
    // factors the iterations need and the taxel's index.
    scratch.clear();
    scratch.extend(
        pressure
            .iter()
            .zip(taxels)
            .enumerate()
            .filter(|(_, (p, _))| **p > 0.0)
            .map(|(k, (p, t))| {
                let s = p / p0;
                (s * s, t.area, k)
            }),
    );
    let active = &*scratch;
    let g = |u: f64| -> (f64, f64) {
        let (mut v, mut d) = (0.0, 0.0);
        for &(s2, area, _) in active {
            let x = s2 - u;
            if x > 0.0 {
                let r = x.sqrt();
                v += area * r;
                d -= 0.5 * area / r.max(1e-9);
            }
        }
        (v, d)
    };
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    let mut u = 1.0 - (1.0 - f_t / cap).powf(2.0 / 3.0);
    for _ in 0..40 {
        let (v, d) = g(u);
        let err = v - target;
        if err.abs() <= 1e-12 * (1.0 + target) {
            break;
        }
        if err > 0.0 {
            lo = u;
        } else {
            hi = u;
        }
        let step = if d < 0.0 { u - err / d } else { f64::NAN };
        u = if step.is_finite() && step > lo && step < hi {
            step
        } else {
            0.5 * (lo + hi)
        };
        if hi - lo < 1e-15 {
            break;
        }
    }
    // An unloaded taxel carries no traction (`out` holds 0 there), so only the loaded ones
    // are written, in map order: the same sum as over the whole map.
    let mut sum = 0.0;
    for &(s2, area, k) in active {
        out[k] = (mu * pressure[k] - mu * p0 * (s2 - u).max(0.0).sqrt()).max(0.0);
        sum += out[k] * area;
    }
    // Exact total (the solve leaves a rounding residual).
    if sum > 0.0 {
        let scale = f_t / sum;
        for v in out.iter_mut() {
            *v *= scale;
        }
    }
}

/// The point of the pad surface nearest to `p` (pad frame), for shifting the pattern along
/// the surface.
fn onto_surface(shape: &PadShape, p: Vector) -> Vector {
    match *shape {
        PadShape::SphereCap { radius, .. } => p.normalize_or_zero() * radius as f32,
        PadShape::CylinderPatch { radius, .. } => {
            let yz = parry3d::math::Vec2::new(p.y, p.z).normalize_or_zero() * radius as f32;
            Vector::new(p.x, yz.x, yz.y)
        }
        PadShape::Flat { .. } => Vector::new(p.x, p.y, 0.0),
    }
}

/// A rigid transform as rotation columns and translation, for the taxel loop.
struct Frame {
    c: [Vector; 3],
    t: Vector,
}

impl Frame {
    fn of(pose: &Pose) -> Self {
        Frame {
            c: [
                pose.rotation * Vector::X,
                pose.rotation * Vector::Y,
                pose.rotation * Vector::Z,
            ],
            t: pose.translation,
        }
    }

    /// `out[k] = f(self · p_k)` for the points `(xs[k], ys[k], zs[k])`.
    #[inline(always)]
    fn fill(&self, xs: &[f32], ys: &[f32], zs: &[f32], out: &mut [f32], f: impl Fn(Vector) -> f32) {
        let [c0, c1, c2] = self.c;
        for (((o, x), y), z) in out.iter_mut().zip(xs).zip(ys).zip(zs) {
            *o = f(c0 * *x + c1 * *y + c2 * *z + self.t);
        }
    }
}

/// Signed distance to an object shape in its own frame (negative inside): closed forms for
/// the primitives, Parry's projection otherwise. The closed forms are what
/// `project_local_point(p, false)` computes (distance to the nearest surface point, signed
/// by the inside flag), without its dispatch and its projected point: about 5 ns per taxel
/// against 25-40 ns (see the test against Parry below).
#[derive(Clone, Copy)]
enum Sdf<'a> {
    Ball(f32),
    Cuboid(Vector),
    Capsule(Vector, Vector, f32),
    /// Half height (along y) and radius.
    Cylinder(f32, f32),
    Other(&'a dyn parry3d::shape::Shape),
}

impl<'a> Sdf<'a> {
    fn of(shape: &'a dyn parry3d::shape::Shape) -> Self {
        if let Some(b) = shape.as_ball() {
            Sdf::Ball(b.radius)
        } else if let Some(c) = shape.as_cuboid() {
            Sdf::Cuboid(c.half_extents)
        } else if let Some(c) = shape.as_capsule() {
            Sdf::Capsule(c.segment.a, c.segment.b, c.radius)
        } else if let Some(c) = shape.as_cylinder() {
            Sdf::Cylinder(c.half_height, c.radius)
        } else {
            Sdf::Other(shape)
        }
    }

    #[inline]
    fn signed_distance(&self, p: Vector) -> f32 {
        match *self {
            Sdf::Ball(r) => ball_distance(r, p),
            Sdf::Cuboid(h) => cuboid_distance(h, p),
            Sdf::Capsule(a, b, r) => {
                let ab = b - a;
                let len2 = ab.length_squared();
                let t = if len2 > 0.0 {
                    ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p - (a + ab * t)).length() - r
            }
            Sdf::Cylinder(h, r) => {
                let radial = (p.x * p.x + p.z * p.z).sqrt() - r;
                let axial = p.y.abs() - h;
                let outside =
                    (radial.max(0.0) * radial.max(0.0) + axial.max(0.0) * axial.max(0.0)).sqrt();
                outside + radial.max(axial).min(0.0)
            }
            Sdf::Other(shape) => {
                let proj = shape.project_local_point(p, false);
                let d = (proj.point - p).length();
                if proj.is_inside { -d } else { d }
            }
        }
    }
}

/// Signed distance to a ball of radius `r` at the origin.
#[inline(always)]
fn ball_distance(r: f32, p: Vector) -> f32 {
    p.length() - r
}

/// Signed distance to a cuboid of half extents `h` at the origin.
#[inline(always)]
fn cuboid_distance(h: Vector, p: Vector) -> f32 {
    let q = p.abs() - h;
    q.max(Vector::ZERO).length() + q.max_element().min(0.0)
}

/// The indentation δ with `Σ a_k max(0, δ − d_k) = target` (target = F_n / k_skin, m³).
/// Exact: the left side is convex, piecewise linear and increasing in δ, so Newton's method
/// from a point right of the root decreases monotonically onto it and stops, exactly, when
/// the set of pressed taxels no longer changes (two to four passes over the candidates,
/// instead of sorting them). `None` when no taxel has a finite distance (no object).
fn solve_indentation(
    d: &[f64],
    taxels: &[Taxel],
    target: f64,
    order: &mut Vec<(f64, f64)>,
) -> Option<f64> {
    // Pressing only the closest taxel needs the deepest indentation, so δ ≤ d_min + target /
    // a_min: taxels farther than that can never be pressed, and the bound is a start right
    // of the root.
    let (mut d_min, mut a_at) = (f64::INFINITY, 1.0);
    for (d, t) in d.iter().zip(taxels) {
        if *d < d_min {
            d_min = *d;
            a_at = t.area;
        }
    }
    if !d_min.is_finite() {
        return None;
    }
    let mut delta = d_min + target / a_at;
    order.clear();
    order.extend(
        d.iter()
            .zip(taxels)
            .filter(|(d, _)| **d <= delta)
            .map(|(d, t)| (*d, t.area)),
    );
    let mut pressed = usize::MAX;
    loop {
        // Newton step from δ: with the taxels closer than δ pressed, Σ a (δ' − d) = target.
        let (mut sum_a, mut sum_ad, mut count) = (0.0, 0.0, 0);
        for &(d, a) in order.iter() {
            if d < delta {
                sum_a += a;
                sum_ad += a * d;
                count += 1;
            }
        }
        if count == 0 || count == pressed {
            return Some(delta);
        }
        pressed = count;
        let next = (target + sum_ad) / sum_a;
        // Rounding aside, Newton from the right only moves left.
        if next.partial_cmp(&delta) != Some(std::cmp::Ordering::Less) {
            return Some(delta);
        }
        delta = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    #[test]
    fn indentation_solve_is_exact_and_monotone() {
        let taxels: Vec<Taxel> = (0..5)
            .map(|k| Taxel {
                position: Point3::origin(),
                normal: Vector3::z(),
                area: 1.0 + k as f64,
            })
            .collect();
        let d = [0.3, -0.1, 0.2, 0.5, 0.0];
        let mut order = Vec::new();
        let mut last = f64::NEG_INFINITY;
        for target in [1e-6, 0.01, 0.3, 1.0, 5.0, 50.0] {
            let delta = solve_indentation(&d, &taxels, target, &mut order).expect("finite");
            let got: f64 = d
                .iter()
                .zip(&taxels)
                .map(|(d, t)| t.area * (delta - d).max(0.0))
                .sum();
            assert!(
                (got - target).abs() < 1e-12 * target.max(1.0),
                "{target}: {got}"
            );
            assert!(delta > last);
            last = delta;
        }
    }
}

#[cfg(test)]
mod fast_path_tests {
    use super::*;
    use nalgebra::Point3;
    use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder, Shape};
    use rand::{RngExt, SeedableRng, rngs::StdRng};

    /// Parry's signed distance, as the synthesis computed it before the closed forms.
    fn parry_distance(shape: &dyn Shape, p: Vector) -> f32 {
        let proj = shape.project_local_point(p, false);
        let d = (proj.point - p).length();
        if proj.is_inside { -d } else { d }
    }

    #[test]
    fn closed_form_distances_match_parrys_projection_inside_and_outside() {
        let shapes: Vec<Box<dyn Shape>> = vec![
            Box::new(Ball::new(0.03)),
            Box::new(Cuboid::new(Vector::new(0.025, 0.01, 0.04))),
            Box::new(Capsule::new(
                Vector::new(-0.01, -0.02, 0.005),
                Vector::new(0.015, 0.02, -0.01),
                0.012,
            )),
            Box::new(Cylinder::new(0.03, 0.02)),
        ];
        let mut rng = StdRng::seed_from_u64(3);
        for shape in &shapes {
            let sdf = Sdf::of(shape.as_ref());
            assert!(!matches!(sdf, Sdf::Other(_)), "a closed form is used");
            let (mut inside, mut worst) = (0, 0.0f32);
            for _ in 0..20_000 {
                let p = Vector::new(
                    rng.random_range(-0.06..0.06),
                    rng.random_range(-0.06..0.06),
                    rng.random_range(-0.06..0.06),
                );
                let (a, b) = (sdf.signed_distance(p), parry_distance(shape.as_ref(), p));
                inside += usize::from(b < 0.0);
                worst = worst.max((a - b).abs());
            }
            assert!(inside > 200, "points inside too: {inside}");
            assert!(
                worst <= 2e-7,
                "{:?}: worst difference {worst} m",
                shape.shape_type()
            );
        }
    }

    #[test]
    fn taxel_distances_of_a_turned_pad_match_parry_for_every_object_shape() {
        let shape = PadShape::SphereCap {
            radius: 0.012,
            half_angle: 0.6,
        };
        let grid = TaxelGrid::default();
        let mut s = Synthesizer::from_pads(vec![PadGeometry::standalone("p", shape, grid)]);
        let pad_pose = Pose::from_parts(
            Vector::new(0.003, -0.002, 0.001),
            parry3d::math::Rot3::from_scaled_axis(Vector::new(0.3, -0.5, 0.2)),
        );
        let obj_pose = Pose::from_parts(
            Vector::new(0.001, 0.002, 0.03),
            parry3d::math::Rot3::from_scaled_axis(Vector::new(-0.2, 0.4, 0.7)),
        );
        let shapes: Vec<Box<dyn Shape>> = vec![
            Box::new(Ball::new(0.02)),
            Box::new(Cuboid::new(Vector::new(0.025, 0.015, 0.02))),
            Box::new(Capsule::new_y(0.01, 0.015)),
            Box::new(Cylinder::new(0.02, 0.018)),
            Box::new(
                parry3d::shape::ConvexPolyhedron::from_convex_hull(&[
                    Vector::new(-0.02, -0.02, -0.02),
                    Vector::new(0.02, -0.02, -0.02),
                    Vector::new(0.0, 0.03, -0.02),
                    Vector::new(0.0, 0.0, 0.025),
                ])
                .expect("hull"),
            ),
        ];
        for (i, obj) in shapes.iter().enumerate() {
            s.begin(0, &PadLoad::default());
            s.add_object(0, &pad_pose, obj.as_ref(), &obj_pose, Vector::ZERO);
            let to_obj = obj_pose.inverse() * pad_pose;
            for (k, t) in s.pads[0].layout.taxels.iter().enumerate() {
                let p = Vector::new(
                    t.position.x as f32,
                    t.position.y as f32,
                    t.position.z as f32,
                );
                let want = parry_distance(obj.as_ref(), to_obj.transform_point(p)) as f64;
                assert!(
                    (s.dist[k] - want).abs() <= 1e-6,
                    "shape {i}, taxel {k}: {} vs {want}",
                    s.dist[k]
                );
            }
        }
    }

    /// The sorting solver the Newton iteration replaced: a second implementation.
    fn by_sorting(d: &[f64], taxels: &[Taxel], target: f64) -> f64 {
        let mut order: Vec<(f64, f64)> = d.iter().zip(taxels).map(|(d, t)| (*d, t.area)).collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut sum_a, mut sum_ad) = (0.0, 0.0);
        for m in 0..order.len() {
            sum_a += order[m].1;
            sum_ad += order[m].1 * order[m].0;
            let delta = (target + sum_ad) / sum_a;
            if m + 1 == order.len() || delta <= order[m + 1].0 {
                return delta;
            }
        }
        unreachable!()
    }

    #[test]
    fn newton_indentation_equals_the_sorted_solution() {
        let mut rng = StdRng::seed_from_u64(4);
        let mut order = Vec::new();
        for case in 0..2000 {
            let n = rng.random_range(1..300);
            let taxels: Vec<Taxel> = (0..n)
                .map(|_| Taxel {
                    position: Point3::origin(),
                    normal: Vector3::z(),
                    area: rng.random_range(1e-6..4e-6),
                })
                .collect();
            // Distances of a curved pad against a surface: a few pressed, most far.
            let d: Vec<f64> = (0..n)
                .map(|_| {
                    rng.random_range(-2e-4..3e-3_f64)
                        .powi(if case % 2 == 0 { 1 } else { 3 })
                })
                .collect();
            let target = rng.random_range(1e-12..1e-8);
            let a = solve_indentation(&d, &taxels, target, &mut order).expect("finite");
            let b = by_sorting(&d, &taxels, target);
            assert!(
                (a - b).abs() <= 1e-12 * b.abs().max(1e-6),
                "case {case}: {a} vs {b}"
            );
        }
    }
}

#[cfg(test)]
mod shift_tests {
    use super::*;
    use crate::model::TaxelGrid;
    use parry3d::shape::Cuboid;

    #[test]
    fn pressure_only_shear_moves_the_centre_of_pressure_by_f_over_k() {
        let grid = TaxelGrid {
            shear_stiffness: 1000.0,
            ..Default::default()
        };
        let shape = PadShape::SphereCap {
            radius: 0.012,
            half_angle: 0.6,
        };
        let mut s = Synthesizer::from_pads(vec![PadGeometry::standalone("p", shape, grid)]);
        let cube = Cuboid::new(Vector::new(0.02, 0.02, 0.01));
        // The cube's bottom face 0.1 mm into the sphere top.
        let obj = Pose::from_translation(Vector::new(0.0, 0.0, 0.012 + 0.01 - 1e-4));
        let mut map = PadMap::zeros(64, false);
        let cop = |m: &PadMap, s: &Synthesizer| {
            let l = &s.pads[0].layout;
            let f: f64 = m
                .pressure
                .iter()
                .zip(&l.taxels)
                .map(|(p, t)| p * t.area)
                .sum();
            m.pressure
                .iter()
                .zip(&l.taxels)
                .map(|(p, t)| t.position.coords * (*p * t.area))
                .sum::<Vector3<f64>>()
                / f
        };
        let mut last = 0.0;
        for ft in [0.0, 0.25, 0.5, 1.0, 2.0] {
            let load = PadLoad {
                normal_force: 4.0,
                tangential_force: Vector3::new(ft, 0.0, 0.0),
                friction: None,
            };
            s.map_pad(0, &Pose::IDENTITY, &[(&cube, obj)], &load, &mut map);
            let c = cop(&map, &s);
            let expected = ft / 1000.0;
            eprintln!(
                "f_t {ft}: CoP x {:.4} mm (expected {:.4} mm)",
                c.x * 1e3,
                expected * 1e3
            );
            // The CoP (a chord point, inside the sphere) moves by the arc shift, within 10%.
            assert!(
                (c.x - expected).abs() <= 0.1 * expected + 1e-9,
                "f_t {ft}: {} vs {}",
                c.x,
                expected
            );
            assert!(c.x >= last);
            last = c.x;
        }
    }
}

#[cfg(test)]
mod partial_slip_tests {
    use super::partial_slip_traction;
    use crate::tactile::Taxel;
    use nalgebra::{Point3, Vector3};

    /// A Hertzian pressure `p₀ √(1 − r²/a²)` sampled on a fine square grid.
    fn hertz(p0: f64, a: f64, n: usize) -> (Vec<f64>, Vec<Taxel>, Vec<f64>) {
        let h = 2.2 * a / n as f64;
        let (mut p, mut t, mut r) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..n {
            for j in 0..n {
                let x = -1.1 * a + (i as f64 + 0.5) * h;
                let y = -1.1 * a + (j as f64 + 0.5) * h;
                let rr = (x * x + y * y).sqrt();
                p.push(p0 * (1.0 - (rr / a).powi(2)).max(0.0).sqrt());
                t.push(Taxel {
                    position: Point3::new(x, y, 0.0),
                    normal: Vector3::z(),
                    area: h * h,
                });
                r.push(rr);
            }
        }
        (p, t, r)
    }

    #[test]
    fn traction_sums_to_the_load_and_never_exceeds_the_local_friction_limit() {
        let (p, t, _) = hertz(1e5, 0.003, 40);
        let f_n: f64 = p.iter().zip(&t).map(|(p, t)| p * t.area).sum();
        let mut out = Vec::new();
        for frac in [0.05, 0.3, 0.7, 0.99, 1.0, 1.5] {
            let f_t = frac * 0.8 * f_n;
            partial_slip_traction(&p, &t, 0.8, f_t, &mut out, &mut Vec::new());
            let sum: f64 = out.iter().zip(&t).map(|(v, t)| v * t.area).sum();
            assert!((sum - f_t).abs() <= 1e-9 * f_t, "{frac}: {sum} vs {f_t}");
            if frac <= 1.0 {
                for (k, v) in out.iter().enumerate() {
                    assert!(*v <= 0.8 * p[k] * (1.0 + 1e-6) + 1e-9, "{frac}: taxel {k}");
                }
            }
        }
    }

    #[test]
    fn on_a_hertzian_contact_the_stick_radius_follows_cattaneo_mindlin() {
        // (c/a)³ = 1 − f_t / (μ F_n): taxels outside c carry μ p, inside less.
        let a = 0.003;
        let (p, t, r) = hertz(1e5, a, 80);
        let f_n: f64 = p.iter().zip(&t).map(|(p, t)| p * t.area).sum();
        let mu = 0.6;
        let mut out = Vec::new();
        for frac in [0.2_f64, 0.5, 0.8] {
            partial_slip_traction(&p, &t, mu, frac * mu * f_n, &mut out, &mut Vec::new());
            let c = a * (1.0 - frac).cbrt();
            for k in 0..p.len() {
                if p[k] < 0.05 * 1e5 {
                    continue;
                }
                let ratio = out[k] / (mu * p[k]);
                if r[k] > c * 1.05 {
                    assert!(
                        ratio > 0.97,
                        "{frac}: r {:.2} mm slips, ratio {ratio}",
                        r[k] * 1e3
                    );
                } else if r[k] < c * 0.9 {
                    assert!(
                        ratio < 0.97,
                        "{frac}: r {:.2} mm sticks, ratio {ratio}",
                        r[k] * 1e3
                    );
                }
            }
        }
    }
}
