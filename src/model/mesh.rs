//! Mesh files: STL (binary and ASCII) and their convex hulls.

use nalgebra::{Point3, Vector3};
use std::path::Path;

/// Why a mesh could not be used. Display is one line (the caller adds the file).
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read (missing, a device, over the size cap).
    #[error("cannot read mesh: {0}")]
    Io(#[from] std::io::Error),
    /// Not an STL file.
    #[error("not a valid STL file: {0}")]
    Stl(String),
    /// No triangles.
    #[error("mesh has no triangles")]
    Empty,
    /// A vertex is NaN or infinite.
    #[error("mesh has a non-finite vertex")]
    NonFinite,
    /// A vertex lies beyond the plausible size of a hand or object.
    #[error("mesh extends {0:.3e} m from its origin (expected within ±{max} m)", max = crate::validate::limits::LENGTH)]
    TooLarge(f64),
    /// The points do not bound a volume.
    #[error("degenerate mesh: {0}")]
    Degenerate(String),
}

fn read_stl(path: &Path) -> Result<stl_io::IndexedMesh, MeshError> {
    let bytes = crate::validate::read_capped(path)?;
    let mut cursor = std::io::Cursor::new(bytes);
    stl_io::read_stl(&mut cursor).map_err(|e| MeshError::Stl(e.to_string()))
}

fn check_extent(points: &[Point3<f64>]) -> Result<(), MeshError> {
    let far = points.iter().fold(0.0f64, |a, p| a.max(p.coords.amax()));
    if far.is_nan()
        || points
            .iter()
            .any(|p| !p.coords.iter().all(|c| c.is_finite()))
    {
        return Err(MeshError::NonFinite);
    }
    if far > crate::validate::limits::LENGTH {
        return Err(MeshError::TooLarge(far));
    }
    Ok(())
}

/// Reads an STL file (binary or ASCII) and returns its vertices scaled by `scale`.
pub fn read_stl_points(path: &Path, scale: Vector3<f64>) -> Result<Vec<Point3<f64>>, MeshError> {
    let mesh = read_stl(path)?;
    if mesh.faces.is_empty() || mesh.vertices.is_empty() {
        return Err(MeshError::Empty);
    }
    let mut pts = Vec::with_capacity(mesh.vertices.len());
    for v in &mesh.vertices {
        let p = Point3::new(
            v.0[0] as f64 * scale.x,
            v.0[1] as f64 * scale.y,
            v.0[2] as f64 * scale.z,
        );
        if !p.coords.iter().all(|c| c.is_finite()) {
            return Err(MeshError::NonFinite);
        }
        pts.push(p);
    }
    check_extent(&pts)?;
    Ok(pts)
}

/// Reads an STL file as an indexed triangle mesh (vertices scaled by `scale`).
pub fn read_stl_trimesh(path: &Path, scale: Vector3<f64>) -> Result<Hull, MeshError> {
    let mesh = read_stl(path)?;
    if mesh.faces.is_empty() {
        return Err(MeshError::Empty);
    }
    let vertices: Vec<Point3<f64>> = mesh
        .vertices
        .iter()
        .map(|v| {
            Point3::new(
                v.0[0] as f64 * scale.x,
                v.0[1] as f64 * scale.y,
                v.0[2] as f64 * scale.z,
            )
        })
        .collect();
    let faces = mesh
        .faces
        .iter()
        .map(|f| {
            [
                f.vertices[0] as u32,
                f.vertices[1] as u32,
                f.vertices[2] as u32,
            ]
        })
        .collect();
    check_extent(&vertices)?;
    Ok((vertices, faces))
}

/// Convex hull of a point set. Errors when the points do not span a volume (fewer than
/// four points, coplanar or collinear points).
/// Hull vertices and outward triangles.
pub type Hull = (Vec<Point3<f64>>, Vec<[u32; 3]>);

pub fn convex_hull(points: &[Point3<f64>]) -> Result<Hull, MeshError> {
    if points.len() < 4 {
        return Err(MeshError::Degenerate(format!(
            "{} distinct points cannot bound a volume",
            points.len()
        )));
    }
    let extent = points.iter().fold(0.0f64, |a, p| a.max(p.coords.amax()));
    let pts: Vec<_> = points
        .iter()
        .map(|p| parry3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32))
        .collect();
    let (v, idx) = parry3d::transformation::try_convex_hull(&pts)
        .map_err(|e| MeshError::Degenerate(format!("convex hull failed ({e:?})")))?;
    let verts: Vec<Point3<f64>> = v
        .iter()
        .map(|p| Point3::new(p.x as f64, p.y as f64, p.z as f64))
        .collect();
    let g = super::Geometry::ConvexMesh {
        vertices: verts.clone(),
        triangles: idx.clone(),
        source: Default::default(),
    };
    let vol = super::inertia::of_geometry(&g, 1.0).mass;
    // A hull thinner than ~1e-6 of its extent in some direction is flat.
    if idx.len() < 4 || vol.is_nan() || vol <= 1e-9 * extent.max(1e-6).powi(3) {
        return Err(MeshError::Degenerate(
            "its points are coplanar (zero volume)".into(),
        ));
    }
    Ok((verts, idx))
}
