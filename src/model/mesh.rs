//! Mesh files: STL (binary and ASCII, read by `stl_io`), Wavefront OBJ and COLLADA DAE
//! (read by `mesh-loader`, with a DAE file's unit and node transforms applied), and their
//! convex hulls.

use nalgebra::{Point3, Vector3};
use std::path::Path;

/// Why a mesh could not be used. Display is one line (the caller adds the file).
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read (missing, a device, over the size cap).
    #[error("cannot read mesh: {0}")]
    Io(#[from] std::io::Error),
    /// Not a valid file of its format (`STL`, `OBJ`, `DAE`).
    #[error("not a valid {format} file: {msg}")]
    Format {
        /// The format, from the extension.
        format: &'static str,
        /// The parser's message, on one line.
        msg: String,
    },
    /// An extension the loaders do not read.
    #[error("unsupported mesh format '{0}' (expected .stl, .obj or .dae)")]
    Unsupported(String),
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

/// Vertices (as stored, f32) and triangles.
type RawMesh = (Vec<[f32; 3]>, Vec<[u32; 3]>);

/// Vertices (as stored, f32) and triangles of a mesh file, by its extension. Several meshes
/// in one file (OBJ groups, DAE nodes) are merged.
fn read_indexed(path: &Path) -> Result<RawMesh, MeshError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    let bytes = crate::validate::read_capped(path)?;
    let format = match ext.as_str() {
        "stl" => {
            let mut cursor = std::io::Cursor::new(bytes);
            let mesh = stl_io::read_stl(&mut cursor).map_err(|e| MeshError::Format {
                format: "STL",
                msg: super::one_line(&e.to_string()),
            })?;
            let faces = mesh
                .faces
                .iter()
                .map(|f| f.vertices.map(|v| v as u32))
                .collect();
            return Ok((mesh.vertices.iter().map(|v| v.0).collect(), faces));
        }
        "obj" => "OBJ",
        "dae" => "DAE",
        _ => return Err(MeshError::Unsupported(format!(".{ext}"))),
    };
    // A DAE file's <unit meter> scales the whole document, node transforms included;
    // mesh-loader applies it before the node transforms, so it is taken out here and
    // applied to the assembled vertices instead.
    let (bytes, unit) = if format == "DAE" {
        dae_without_unit(bytes)
    } else {
        (bytes, 1.0)
    };
    let scene = mesh_loader::Loader::default()
        .load_from_slice(&bytes, path)
        .map_err(|e| MeshError::Format {
            format,
            msg: super::one_line(&e.to_string()),
        })?;
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for m in scene.meshes {
        let base = vertices.len() as u32;
        vertices.extend(m.vertices.iter().map(|v| v.map(|c| c * unit)));
        faces.extend(m.faces.iter().map(|f| f.map(|i| i + base)));
    }
    if faces
        .iter()
        .flatten()
        .any(|i| *i as usize >= vertices.len())
    {
        return Err(MeshError::Format {
            format,
            msg: "a face names a vertex the file does not have".into(),
        });
    }
    Ok((vertices, faces))
}

/// The document with its asset `<unit meter="x">` set to 1, and x (1 when absent or not a
/// positive number).
fn dae_without_unit(bytes: Vec<u8>) -> (Vec<u8>, f32) {
    let Ok(text) = String::from_utf8(bytes.clone()) else {
        return (bytes, 1.0);
    };
    let Some(start) = text.find("<unit") else {
        return (bytes, 1.0);
    };
    let Some(end) = text[start..].find('>').map(|e| start + e) else {
        return (bytes, 1.0);
    };
    let tag = &text[start..end];
    let Some(m) = tag.find("meter=") else {
        return (bytes, 1.0);
    };
    let quote_at = start + m + "meter=".len();
    let Some(q) = text[quote_at..]
        .chars()
        .next()
        .filter(|c| *c == '"' || *c == '\'')
    else {
        return (bytes, 1.0);
    };
    let Some(close) = text[quote_at + 1..].find(q).map(|c| quote_at + 1 + c) else {
        return (bytes, 1.0);
    };
    let unit: f32 = match text[quote_at + 1..close].trim().parse() {
        Ok(u) if u > 0.0 && f32::is_finite(u) => u,
        _ => return (bytes, 1.0),
    };
    let mut out = String::with_capacity(text.len());
    out.push_str(&text[..quote_at + 1]);
    out.push('1');
    out.push_str(&text[close..]);
    (out.into_bytes(), unit)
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

/// Reads a mesh file (STL, OBJ or DAE) and returns its vertices scaled by `scale`.
pub fn read_points(path: &Path, scale: Vector3<f64>) -> Result<Vec<Point3<f64>>, MeshError> {
    let (vertices, faces) = read_indexed(path)?;
    if faces.is_empty() || vertices.is_empty() {
        return Err(MeshError::Empty);
    }
    let mut pts = Vec::with_capacity(vertices.len());
    for v in &vertices {
        let p = Point3::new(
            v[0] as f64 * scale.x,
            v[1] as f64 * scale.y,
            v[2] as f64 * scale.z,
        );
        if !p.coords.iter().all(|c| c.is_finite()) {
            return Err(MeshError::NonFinite);
        }
        pts.push(p);
    }
    check_extent(&pts)?;
    Ok(pts)
}

/// Reads a mesh file (STL, OBJ or DAE) as an indexed triangle mesh (vertices scaled by
/// `scale`).
pub fn read_trimesh(path: &Path, scale: Vector3<f64>) -> Result<Hull, MeshError> {
    let (vertices, faces) = read_indexed(path)?;
    if faces.is_empty() {
        return Err(MeshError::Empty);
    }
    let vertices: Vec<Point3<f64>> = vertices
        .iter()
        .map(|v| {
            Point3::new(
                v[0] as f64 * scale.x,
                v[1] as f64 * scale.y,
                v[2] as f64 * scale.z,
            )
        })
        .collect();
    check_extent(&vertices)?;
    Ok((vertices, faces))
}

/// Hull vertices and outward triangles.
pub type Hull = (Vec<Point3<f64>>, Vec<[u32; 3]>);

/// Convex hull of a point set. Errors when the points do not span a volume (fewer than
/// four points, coplanar or collinear points).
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
