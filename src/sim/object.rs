use super::SimError;
use nalgebra::{Isometry3, Point3, Vector3};
use rapier3d::prelude::ColliderBuilder;

/// The shape of a simulated object, in its body frame (cylinders and capsules along z).
#[derive(Clone, Debug, PartialEq)]
pub enum ObjectShape {
    /// Box with half extents, m.
    Box {
        /// Half extents, m.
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
        /// Half height, m.
        half_height: f64,
    },
    /// Capsule along z.
    Capsule {
        /// Radius, m.
        radius: f64,
        /// Half height of the cylindrical part, m.
        half_height: f64,
    },
    /// Convex hull of points (e.g. an STL mesh).
    ConvexMesh {
        /// Points, m.
        points: Vec<Point3<f64>>,
    },
    /// A closed, consistently oriented triangle mesh used as is (not its hull); its mass
    /// properties are those of the solid it encloses.
    TriMesh {
        /// Vertices, m.
        vertices: Vec<Point3<f64>>,
        /// Triangles (indices into `vertices`), outward facing.
        triangles: Vec<[u32; 3]>,
    },
}

impl ObjectShape {
    /// The primitive as a hand collision geometry (same conventions: along z, centred),
    /// `None` for the meshes.
    pub(crate) fn primitive(&self) -> Option<crate::model::Geometry> {
        use crate::model::Geometry;
        Some(match *self {
            ObjectShape::Box { half_extents } => Geometry::Box { half_extents },
            ObjectShape::Sphere { radius } => Geometry::Sphere { radius },
            ObjectShape::Cylinder {
                radius,
                half_height,
            } => Geometry::Cylinder {
                radius,
                half_length: half_height,
            },
            ObjectShape::Capsule {
                radius,
                half_height,
            } => Geometry::Capsule {
                radius,
                half_length: half_height,
            },
            ObjectShape::ConvexMesh { .. } | ObjectShape::TriMesh { .. } => return None,
        })
    }

    /// Volume, m³.
    pub fn volume(&self) -> f64 {
        use crate::model::Geometry;
        match self {
            ObjectShape::ConvexMesh { points } => {
                let pts: Vec<_> = points
                    .iter()
                    .map(|p| parry3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32))
                    .collect();
                match parry3d::shape::ConvexPolyhedron::from_convex_hull(&pts) {
                    Some(c) => {
                        use parry3d::shape::Shape;
                        c.mass_properties(1.0).mass() as f64
                    }
                    None => 0.0,
                }
            }
            ObjectShape::TriMesh {
                vertices,
                triangles,
            } => Geometry::ConvexMesh {
                vertices: vertices.clone(),
                triangles: triangles.clone(),
                source: Default::default(),
            }
            .volume(),
            primitive => primitive.primitive().map_or(0.0, |g| g.volume()),
        }
    }

    pub(crate) fn collider(&self) -> (ColliderBuilder, Isometry3<f64>) {
        match self {
            ObjectShape::ConvexMesh { points } => {
                let pts: Vec<_> = points.iter().map(crate::convert::point_to_glam).collect();
                (
                    ColliderBuilder::convex_hull(&pts).expect("validated"),
                    Isometry3::identity(),
                )
            }
            ObjectShape::TriMesh {
                vertices,
                triangles,
            } => {
                let pts: Vec<_> = vertices.iter().map(crate::convert::point_to_glam).collect();
                (
                    ColliderBuilder::trimesh_with_flags(
                        pts,
                        triangles.clone(),
                        rapier3d::prelude::TriMeshFlags::ORIENTED,
                    )
                    .expect("validated"),
                    Isometry3::identity(),
                )
            }
            primitive => super::shape_collider(&primitive.primitive().expect("a primitive")),
        }
    }
}

/// An object to put in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectSpec {
    /// Shape.
    pub shape: ObjectShape,
    /// Mass, kg (uniform density).
    pub mass: f64,
    /// Friction coefficient (default 0.8).
    pub friction: f64,
    /// Restitution (default 0).
    pub restitution: f64,
    /// Initial pose in the world.
    pub pose: Isometry3<f64>,
}

/// The friction coefficient of an object that does not say (0.8: rubber-like pads on
/// plastic); also the estimator's prior belief μ̂ (`EstimatorConfig::mu`).
pub const DEFAULT_FRICTION: f64 = 0.8;

impl ObjectSpec {
    /// A box of the given full size (m) and mass (kg), friction [`DEFAULT_FRICTION`], at
    /// the origin.
    pub fn cube(size: f64, mass: f64) -> Self {
        ObjectSpec {
            shape: ObjectShape::Box {
                half_extents: Vector3::repeat(size / 2.0),
            },
            mass,
            friction: DEFAULT_FRICTION,
            restitution: 0.0,
            pose: Isometry3::identity(),
        }
    }

    /// Checks every value.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |msg: String| {
            Err(SimError::Config(crate::validate::FieldError::new(
                "object", msg,
            )))
        };
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return bad(format!("mass must be finite and > 0 kg, got {}", self.mass));
        }
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return bad(format!(
                "friction must be finite and >= 0, got {}",
                self.friction
            ));
        }
        if !(self.restitution.is_finite() && (0.0..=1.0).contains(&self.restitution)) {
            return bad(format!(
                "restitution must be in [0, 1], got {}",
                self.restitution
            ));
        }
        if !self.pose.translation.vector.iter().all(|v| v.is_finite())
            || !self.pose.rotation.coords.iter().all(|v| v.is_finite())
        {
            return Err(SimError::NonFinite {
                what: "object pose",
            });
        }
        let dims_ok = match &self.shape {
            ObjectShape::Box { half_extents } => {
                half_extents.iter().all(|v| v.is_finite() && *v > 0.0)
            }
            ObjectShape::Sphere { radius } => radius.is_finite() && *radius > 0.0,
            ObjectShape::Cylinder {
                radius,
                half_height,
            }
            | ObjectShape::Capsule {
                radius,
                half_height,
            } => {
                radius.is_finite() && *radius > 0.0 && half_height.is_finite() && *half_height > 0.0
            }
            ObjectShape::ConvexMesh { points } => {
                points
                    .iter()
                    .all(|p| p.coords.iter().all(|v| v.is_finite()))
                    && crate::model::hull_volume_ok(points)
            }
            ObjectShape::TriMesh {
                vertices,
                triangles,
            } => {
                vertices
                    .iter()
                    .all(|p| p.coords.iter().all(|v| v.is_finite()))
                    && triangles.len() >= 4
                    && triangles
                        .iter()
                        .all(|t| t.iter().all(|i| (*i as usize) < vertices.len()))
                    && self.shape.volume() > 0.0
            }
        };
        if !dims_ok {
            return bad(
                "shape dimensions must be finite and > 0 (mesh: a non-degenerate volume)".into(),
            );
        }
        Ok(())
    }
}
