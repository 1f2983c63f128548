use super::Geometry;
use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

/// Mass properties of a body, in the body frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass, m.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, in body-frame axes, kg·m².
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    /// No mass at all.
    pub fn zero() -> Self {
        Inertial {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// The same mass properties expressed in a parent frame, given `pose` of this frame in it.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Self {
        let r = pose.rotation.to_rotation_matrix();
        Inertial {
            mass: self.mass,
            com: pose.transform_point(&Point3::from(self.com)).coords,
            inertia: r.matrix() * self.inertia * r.matrix().transpose(),
        }
    }

    /// Sum of two sets of mass properties in the same frame (parallel-axis theorem).
    pub fn combined(&self, other: &Inertial) -> Self {
        let m = self.mass + other.mass;
        if m <= 0.0 {
            return Inertial::zero();
        }
        let com = (self.com * self.mass + other.com * other.mass) / m;
        let shift = |i: &Inertial| {
            let d = i.com - com;
            i.inertia + i.mass * (Matrix3::identity() * d.dot(&d) - d * d.transpose())
        };
        Inertial {
            mass: m,
            com,
            inertia: shift(self) + shift(other),
        }
    }
}

/// Mass properties of a solid geometry of uniform `density` (kg/m³), in its own frame.
pub fn of_geometry(g: &Geometry, density: f64) -> Inertial {
    use std::f64::consts::PI;
    match g {
        Geometry::Box { half_extents: h } => {
            let m = density * 8.0 * h.x * h.y * h.z;
            let d = Vector3::new(
                h.y * h.y + h.z * h.z,
                h.x * h.x + h.z * h.z,
                h.x * h.x + h.y * h.y,
            ) * (m / 3.0);
            Inertial {
                mass: m,
                com: Vector3::zeros(),
                inertia: Matrix3::from_diagonal(&d),
            }
        }
        Geometry::Sphere { radius: r } => {
            let m = density * 4.0 / 3.0 * PI * r.powi(3);
            Inertial {
                mass: m,
                com: Vector3::zeros(),
                inertia: Matrix3::identity() * (0.4 * m * r * r),
            }
        }
        Geometry::Cylinder {
            radius: r,
            half_length: hl,
        } => {
            let l = 2.0 * hl;
            let m = density * PI * r * r * l;
            let ixx = m * (3.0 * r * r + l * l) / 12.0;
            Inertial {
                mass: m,
                com: Vector3::zeros(),
                inertia: Matrix3::from_diagonal(&Vector3::new(ixx, ixx, 0.5 * m * r * r)),
            }
        }
        Geometry::Capsule {
            radius: r,
            half_length: hl,
        } => {
            let l = 2.0 * hl;
            let mc = density * PI * r * r * l;
            let mh = density * 2.0 / 3.0 * PI * r.powi(3);
            let izz = 0.5 * mc * r * r + 2.0 * (0.4 * mh * r * r);
            let ixx = mc * (3.0 * r * r + l * l) / 12.0
                + 2.0 * mh * (0.4 * r * r + l * l / 4.0 + 3.0 * l * r / 8.0);
            Inertial {
                mass: mc + 2.0 * mh,
                com: Vector3::zeros(),
                inertia: Matrix3::from_diagonal(&Vector3::new(ixx, ixx, izz)),
            }
        }
        Geometry::ConvexMesh {
            vertices,
            triangles,
            ..
        } => polyhedron(vertices, triangles, density),
    }
}

/// Mass properties of a closed triangulated polyhedron by signed tetrahedra from a
/// reference point (exact for any closed, consistently oriented surface).
fn polyhedron(vertices: &[Point3<f64>], triangles: &[[u32; 3]], density: f64) -> Inertial {
    if vertices.is_empty() {
        return Inertial::zero();
    }
    let origin =
        vertices.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / vertices.len() as f64;
    // Covariance of the canonical tetrahedron (0, e1, e2, e3), per unit of det.
    let canon = Matrix3::new(2.0, 1.0, 1.0, 1.0, 2.0, 1.0, 1.0, 1.0, 2.0) / 120.0;
    let mut vol = 0.0;
    let mut first = Vector3::zeros();
    let mut cov = Matrix3::zeros();
    for t in triangles {
        let a = vertices[t[0] as usize].coords - origin;
        let b = vertices[t[1] as usize].coords - origin;
        let c = vertices[t[2] as usize].coords - origin;
        let m = Matrix3::from_columns(&[a, b, c]);
        let det = m.determinant();
        vol += det / 6.0;
        first += det / 24.0 * (a + b + c);
        cov += det * m * canon * m.transpose();
    }
    let sign = if vol < 0.0 { -1.0 } else { 1.0 };
    let (vol, first, cov) = (vol * sign, first * sign, cov * sign);
    if vol <= 0.0 {
        return Inertial::zero();
    }
    let com_rel = first / vol;
    // Covariance about the centre of mass.
    let cov_c = cov - vol * com_rel * com_rel.transpose();
    let inertia = (Matrix3::identity() * cov_c.trace() - cov_c) * density;
    Inertial {
        mass: vol * density,
        com: com_rel + origin,
        inertia,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn box_mesh(h: Vector3<f64>) -> Geometry {
        let mut v = Vec::new();
        for &x in &[-1.0, 1.0] {
            for &y in &[-1.0, 1.0] {
                for &z in &[-1.0, 1.0] {
                    v.push(Point3::new(x * h.x + 0.3, y * h.y - 0.1, z * h.z + 0.2));
                }
            }
        }
        let (vertices, idx) = super::super::mesh::convex_hull(&v).unwrap();
        Geometry::ConvexMesh {
            vertices,
            triangles: idx,
            source: PathBuf::from("box"),
        }
    }

    #[test]
    fn polyhedron_matches_analytic_box() {
        let h = Vector3::new(0.02, 0.03, 0.05);
        let analytic = of_geometry(&Geometry::Box { half_extents: h }, 1000.0);
        let mesh = of_geometry(&box_mesh(h), 1000.0);
        assert!((mesh.mass - analytic.mass).abs() < 1e-6 * analytic.mass);
        assert!((mesh.com - Vector3::new(0.3, -0.1, 0.2)).norm() < 1e-6);
        assert!((mesh.inertia - analytic.inertia).norm() < 1e-5 * analytic.inertia.norm());
    }

    #[test]
    fn capsule_is_cylinder_plus_sphere_in_mass_and_izz() {
        let (r, hl, rho) = (0.01, 0.02, 1200.0);
        let cap = of_geometry(
            &Geometry::Capsule {
                radius: r,
                half_length: hl,
            },
            rho,
        );
        let cyl = of_geometry(
            &Geometry::Cylinder {
                radius: r,
                half_length: hl,
            },
            rho,
        );
        let sph = of_geometry(&Geometry::Sphere { radius: r }, rho);
        assert!((cap.mass - cyl.mass - sph.mass).abs() < 1e-12);
        // About the axis, the two hemispheres together are a sphere.
        let izz = cyl.inertia[(2, 2)] + sph.inertia[(2, 2)];
        assert!((cap.inertia[(2, 2)] - izz).abs() < 1e-15);
    }

    #[test]
    fn combining_two_point_like_spheres_gives_parallel_axis_term() {
        let s = of_geometry(&Geometry::Sphere { radius: 1e-3 }, 1000.0);
        let a = s.transformed(&Isometry3::translation(0.1, 0.0, 0.0));
        let b = s.transformed(&Isometry3::translation(-0.1, 0.0, 0.0));
        let c = a.combined(&b);
        assert!((c.mass - 2.0 * s.mass).abs() < 1e-15);
        assert!(c.com.norm() < 1e-15);
        let expected_iyy = 2.0 * s.mass * 0.01 + 2.0 * s.inertia[(1, 1)];
        assert!((c.inertia[(1, 1)] - expected_iyy).abs() < 1e-12 * expected_iyy);
        assert!((c.inertia[(0, 0)] - 2.0 * s.inertia[(0, 0)]).abs() < 1e-18);
    }
}
