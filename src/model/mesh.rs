//! Mesh files: STL (binary and ASCII) and their convex hulls.

use nalgebra::{Point3, Vector3};
use std::path::Path;

/// Reads an STL file (binary or ASCII) and returns its vertices scaled by `scale`.
pub fn read_stl_points(path: &Path, scale: Vector3<f64>) -> Result<Vec<Point3<f64>>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read mesh: {e}"))?;
    let mut cursor = std::io::Cursor::new(bytes);
    let mesh = stl_io::read_stl(&mut cursor).map_err(|e| format!("not a valid STL file: {e}"))?;
    if mesh.faces.is_empty() || mesh.vertices.is_empty() {
        return Err("mesh has no triangles".into());
    }
    let mut pts = Vec::with_capacity(mesh.vertices.len());
    for v in &mesh.vertices {
        let p = Point3::new(
            v.0[0] as f64 * scale.x,
            v.0[1] as f64 * scale.y,
            v.0[2] as f64 * scale.z,
        );
        if !p.coords.iter().all(|c| c.is_finite()) {
            return Err("mesh has a non-finite vertex".into());
        }
        pts.push(p);
    }
    Ok(pts)
}

/// Reads an STL file as an indexed triangle mesh (vertices scaled by `scale`).
pub fn read_stl_trimesh(path: &Path, scale: Vector3<f64>) -> Result<Hull, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read mesh: {e}"))?;
    let mut cursor = std::io::Cursor::new(bytes);
    let mesh = stl_io::read_stl(&mut cursor).map_err(|e| format!("not a valid STL file: {e}"))?;
    if mesh.faces.is_empty() {
        return Err("mesh has no triangles".into());
    }
    let vertices = mesh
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
    Ok((vertices, faces))
}

/// Convex hull of a point set. Errors when the points do not span a volume (fewer than
/// four points, coplanar or collinear points).
/// Hull vertices and outward triangles.
pub type Hull = (Vec<Point3<f64>>, Vec<[u32; 3]>);

pub fn convex_hull(points: &[Point3<f64>]) -> Result<Hull, String> {
    if points.len() < 4 {
        return Err(format!(
            "degenerate mesh: {} distinct points cannot bound a volume",
            points.len()
        ));
    }
    let extent = points.iter().fold(0.0f64, |a, p| a.max(p.coords.amax()));
    let pts: Vec<_> = points
        .iter()
        .map(|p| parry3d::math::Vector::new(p.x as f32, p.y as f32, p.z as f32))
        .collect();
    let (v, idx) = parry3d::transformation::try_convex_hull(&pts)
        .map_err(|e| format!("degenerate mesh: convex hull failed ({e:?})"))?;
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
        return Err("degenerate mesh: its points are coplanar (zero volume)".into());
    }
    Ok((verts, idx))
}
