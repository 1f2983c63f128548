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
