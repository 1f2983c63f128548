use nalgebra::{Isometry3, Point3, Vector3};
use std::path::PathBuf;

/// A collision primitive, in its own frame (URDF conventions: cylinders and capsules are
/// along z and centred on the origin).
#[derive(Clone, Debug)]
pub enum Geometry {
    /// Box with half extents, m.
    Box {
        /// Half extents along x, y, z, m.
        half_extents: Vector3<f64>,
    },
    /// Sphere.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
    /// Cylinder along z.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Half of the length, m.
        half_length: f64,
    },
    /// Capsule along z: a cylinder of `2 half_length` with hemispherical caps.
    Capsule {
        /// Radius, m.
        radius: f64,
        /// Half of the cylindrical part's length, m.
        half_length: f64,
    },
    /// The convex hull of a mesh (already scaled).
    ConvexMesh {
        /// Hull vertices, m.
        vertices: Vec<Point3<f64>>,
        /// Hull triangles (indices into `vertices`), outward facing.
        triangles: Vec<[u32; 3]>,
        /// The mesh file it came from.
        source: PathBuf,
    },
}

/// One collision shape attached to a body.
#[derive(Clone, Debug)]
pub struct CollisionShape {
    /// The URDF link this shape came from (a merged fixed link keeps its own name).
    pub link: String,
    /// Pose of the shape in the body frame.
    pub origin: Isometry3<f64>,
    /// The shape.
    pub geometry: Geometry,
}

impl Geometry {
    /// Distance from `p` (in the shape's frame, m) to the shape's surface, m: zero on the
    /// surface, positive inside and outside alike.
    pub fn surface_distance(&self, p: &Point3<f64>) -> f64 {
        match self {
            Geometry::Sphere { radius } => (p.coords.norm() - radius).abs(),
            Geometry::Box { half_extents: h } => {
                let d = p.coords.abs() - h;
                if d.iter().any(|v| *v > 0.0) {
                    d.map(|v| v.max(0.0)).norm()
                } else {
                    -d.max()
                }
            }
            Geometry::Cylinder {
                radius,
                half_length,
            } => {
                let dr = p.x.hypot(p.y) - radius;
                let dz = p.z.abs() - half_length;
                match (dr > 0.0, dz > 0.0) {
                    (true, true) => dr.hypot(dz),
                    (true, false) => dr,
                    (false, true) => dz,
                    (false, false) => (-dr).min(-dz),
                }
            }
            Geometry::Capsule {
                radius,
                half_length,
            } => {
                let on_axis = Point3::new(0.0, 0.0, p.z.clamp(-half_length, *half_length));
                ((p - on_axis).norm() - radius).abs()
            }
            Geometry::ConvexMesh {
                vertices,
                triangles,
                ..
            } => {
                use parry3d::query::PointQuery;
                let v = |i: u32| {
                    let q = vertices[i as usize];
                    parry3d::math::Vector::new(q.x as f32, q.y as f32, q.z as f32)
                };
                let pt = parry3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32);
                triangles
                    .iter()
                    .map(|t| {
                        parry3d::shape::Triangle::new(v(t[0]), v(t[1]), v(t[2]))
                            .distance_to_local_point(pt, false) as f64
                    })
                    .fold(f64::INFINITY, f64::min)
            }
        }
    }

    /// Volume, m³.
    pub fn volume(&self) -> f64 {
        use std::f64::consts::PI;
        match self {
            Geometry::Box { half_extents: h } => 8.0 * h.x * h.y * h.z,
            Geometry::Sphere { radius: r } => 4.0 / 3.0 * PI * r.powi(3),
            Geometry::Cylinder {
                radius: r,
                half_length: l,
            } => PI * r * r * 2.0 * l,
            Geometry::Capsule {
                radius: r,
                half_length: l,
            } => PI * r * r * 2.0 * l + 4.0 / 3.0 * PI * r.powi(3),
            Geometry::ConvexMesh { .. } => super::inertia::of_geometry(self, 1.0).mass,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-6, "{a} vs {b}");
    }

    #[test]
    fn surface_distances_of_the_primitives_match_their_geometry() {
        let p = |x, y, z| Point3::new(x, y, z);
        let sphere = Geometry::Sphere { radius: 0.01 };
        close(sphere.surface_distance(&p(0.0, 0.0, 0.01)), 0.0);
        close(sphere.surface_distance(&p(0.03, 0.0, 0.0)), 0.02);
        close(sphere.surface_distance(&p(0.0, 0.0, 0.0)), 0.01);
        let cube = Geometry::Box {
            half_extents: Vector3::repeat(0.01),
        };
        close(cube.surface_distance(&p(0.0, 0.0, 0.01)), 0.0);
        close(cube.surface_distance(&p(0.0, 0.0, 0.004)), 0.006);
        // Beyond a corner: the distance to the corner.
        close(
            cube.surface_distance(&p(0.02, 0.02, 0.01)),
            2f64.sqrt() * 0.01,
        );
        let cyl = Geometry::Cylinder {
            radius: 0.01,
            half_length: 0.02,
        };
        close(cyl.surface_distance(&p(0.01, 0.0, 0.0)), 0.0);
        close(cyl.surface_distance(&p(0.0, 0.0, 0.025)), 0.005);
        close(cyl.surface_distance(&p(0.0, 0.0, 0.0)), 0.01);
        close(cyl.surface_distance(&p(0.013, 0.0, 0.024)), 0.005);
        let cap = Geometry::Capsule {
            radius: 0.01,
            half_length: 0.02,
        };
        close(cap.surface_distance(&p(0.0, 0.0, 0.03)), 0.0);
        close(cap.surface_distance(&p(0.0, 0.0, 0.035)), 0.005);
        // A mesh cube: the same distances as the box primitive, inside and outside.
        let v: Vec<Point3<f64>> = (0..8)
            .map(|i| {
                let s = |b| if i & b != 0 { 0.01 } else { -0.01 };
                p(s(1), s(2), s(4))
            })
            .collect();
        let (vertices, triangles) = super::super::mesh::convex_hull(&v).unwrap();
        let mesh = Geometry::ConvexMesh {
            vertices,
            triangles,
            source: PathBuf::new(),
        };
        for q in [p(0.0, 0.0, 0.004), p(0.02, 0.02, 0.01), p(0.0, 0.0, 0.01)] {
            close(mesh.surface_distance(&q), cube.surface_distance(&q));
        }
    }
}
