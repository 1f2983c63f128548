//! Taxel grids on a pad surface, in the pad frame (z outward at the pad centre).
//!
//! - **Sphere cap** (`radius`, `half_angle`): rows × cols cells of a gnomonic grid, i.e. a
//!   square grid on the tangent plane `z = r` spanning `±tan(half_angle)·r`, projected
//!   onto the sphere. Cell areas are exact: `r² Ω` with Ω the cell's solid angle.
//!   `half_angle` is the half extent along x and y (the corners reach further).
//! - **Cylinder patch** (`radius`, `length`, `half_angle`): the cylinder's axis is the pad
//!   x axis; rows along x over `length`, columns over `±half_angle` around x from +z.
//! - **Flat** (`size`): a rectangle in the pad's xy plane facing +z.
//!
//! Taxel positions lie on the outer surface; row `i` runs along the pad's y axis (for the
//! cap and flat pad) and column `j` along x; index `k = i · cols + j`.

use crate::model::{PadShape, TaxelGrid};
use nalgebra::{Point3, Vector3};

/// One taxel, in the pad frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Taxel {
    /// Centre of the cell on the pad surface, m.
    pub position: Point3<f64>,
    /// Outward unit normal at the centre.
    pub normal: Vector3<f64>,
    /// Cell area, m².
    pub area: f64,
}

/// The taxels of one pad.
#[derive(Clone, Debug, PartialEq)]
pub struct TaxelLayout {
    /// Rows of the grid.
    pub rows: usize,
    /// Columns of the grid.
    pub cols: usize,
    /// Taxels, row-major.
    pub taxels: Vec<Taxel>,
    /// Mean centre-to-centre distance between neighbours along a row, m.
    pub pitch: f64,
}

/// Solid angle subtended at the origin by the rectangle `[0, x] × [0, y]` on the plane
/// `z = 1` (signed by the signs of x and y).
fn solid_angle_corner(x: f64, y: f64) -> f64 {
    (x * y / (1.0 + x * x + y * y).sqrt()).atan()
}

fn solid_angle_rect(x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    solid_angle_corner(x1, y1) - solid_angle_corner(x0, y1) - solid_angle_corner(x1, y0)
        + solid_angle_corner(x0, y0)
}

impl TaxelLayout {
    /// Builds the grid of `grid` on `shape`.
    pub fn new(shape: &PadShape, grid: &TaxelGrid) -> Self {
        let (rows, cols) = (grid.rows.max(1), grid.cols.max(1));
        let mut taxels = Vec::with_capacity(rows * cols);
        // Cell edges in [-1, 1], scaled per shape below.
        let edge = |k: usize, n: usize| -1.0 + 2.0 * k as f64 / n as f64;
        match *shape {
            PadShape::SphereCap { radius, half_angle } => {
                let t = half_angle.min(1.5).tan();
                for i in 0..rows {
                    let (y0, y1) = (edge(i, rows) * t, edge(i + 1, rows) * t);
                    for j in 0..cols {
                        let (x0, x1) = (edge(j, cols) * t, edge(j + 1, cols) * t);
                        let d = Vector3::new(0.5 * (x0 + x1), 0.5 * (y0 + y1), 1.0).normalize();
                        taxels.push(Taxel {
                            position: Point3::from(d * radius),
                            normal: d,
                            area: radius * radius * solid_angle_rect(x0, x1, y0, y1),
                        });
                    }
                }
            }
            PadShape::CylinderPatch {
                radius,
                length,
                half_angle,
            } => {
                for i in 0..rows {
                    let phi = 0.5 * (edge(i, rows) + edge(i + 1, rows)) * half_angle;
                    let n = Vector3::new(0.0, -phi.sin(), phi.cos());
                    for j in 0..cols {
                        let x = 0.5 * (edge(j, cols) + edge(j + 1, cols)) * 0.5 * length;
                        taxels.push(Taxel {
                            position: Point3::new(x, 0.0, 0.0) + n * radius,
                            normal: n,
                            area: radius
                                * (2.0 * half_angle / rows as f64)
                                * (length / cols as f64),
                        });
                    }
                }
            }
            PadShape::Flat { size } => {
                for i in 0..rows {
                    let y = 0.5 * (edge(i, rows) + edge(i + 1, rows)) * 0.5 * size[1];
                    for j in 0..cols {
                        let x = 0.5 * (edge(j, cols) + edge(j + 1, cols)) * 0.5 * size[0];
                        taxels.push(Taxel {
                            position: Point3::new(x, y, 0.0),
                            normal: Vector3::z(),
                            area: size[0] * size[1] / (rows * cols) as f64,
                        });
                    }
                }
            }
        }
        let mut sum = 0.0;
        let mut count = 0usize;
        for i in 0..rows {
            for j in 1..cols {
                let a = taxels[i * cols + j - 1].position;
                let b = taxels[i * cols + j].position;
                sum += (b - a).norm();
                count += 1;
            }
        }
        if count == 0 {
            for i in 1..rows {
                sum += (taxels[i * cols].position - taxels[(i - 1) * cols].position).norm();
                count += 1;
            }
        }
        let pitch = if count > 0 { sum / count as f64 } else { 0.0 };
        TaxelLayout {
            rows,
            cols,
            taxels,
            pitch,
        }
    }

    /// Number of taxels.
    pub fn len(&self) -> usize {
        self.taxels.len()
    }

    /// Whether the layout has no taxels (never, for a validated grid).
    pub fn is_empty(&self) -> bool {
        self.taxels.is_empty()
    }

    /// Total sensing area, m².
    pub fn total_area(&self) -> f64 {
        self.taxels.iter().map(|t| t.area).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(rows: usize, cols: usize) -> TaxelGrid {
        TaxelGrid {
            rows,
            cols,
            ..Default::default()
        }
    }

    #[test]
    fn sphere_cap_cells_tile_the_projected_square_exactly() {
        let (r, ha) = (0.012, 0.8);
        let t = f64::tan(ha);
        // Solid angle of the whole square [-t, t]^2 on z = 1: 4 atan(t^2 / sqrt(1 + 2 t^2)).
        let omega = 4.0 * (t * t / (1.0 + 2.0 * t * t).sqrt()).atan();
        for (rows, cols) in [(1, 1), (4, 4), (8, 8), (16, 5)] {
            let l = TaxelLayout::new(
                &PadShape::SphereCap {
                    radius: r,
                    half_angle: ha,
                },
                &grid(rows, cols),
            );
            assert_eq!(l.len(), rows * cols);
            assert!(
                (l.total_area() - r * r * omega).abs() < 1e-12 * r * r,
                "{rows}x{cols}"
            );
            for tx in &l.taxels {
                assert!((tx.position.coords.norm() - r).abs() < 1e-15);
                assert!((tx.normal - tx.position.coords / r).norm() < 1e-12);
                assert!(tx.area > 0.0 && tx.normal.z > 0.0);
            }
        }
        // As the cap shrinks it becomes a flat square of side 2 r tan(ha).
        let small = TaxelLayout::new(
            &PadShape::SphereCap {
                radius: r,
                half_angle: 1e-3,
            },
            &grid(8, 8),
        );
        let side = 2.0 * r * f64::tan(1e-3);
        assert!((small.total_area() - side * side).abs() < 1e-6 * side * side);
        assert!((small.pitch - side / 8.0).abs() < 1e-6 * side);
    }

    #[test]
    fn cylinder_patch_area_and_normals() {
        let (r, len, ha) = (0.01, 0.02, 0.9);
        let l = TaxelLayout::new(
            &PadShape::CylinderPatch {
                radius: r,
                length: len,
                half_angle: ha,
            },
            &grid(6, 4),
        );
        assert!((l.total_area() - r * 2.0 * ha * len).abs() < 1e-15);
        for tx in &l.taxels {
            let radial = Vector3::new(0.0, tx.position.y, tx.position.z);
            assert!((radial.norm() - r).abs() < 1e-15 && (radial / r - tx.normal).norm() < 1e-12);
            assert!(tx.position.x.abs() < len / 2.0);
        }
        assert!((l.pitch - len / 4.0).abs() < 1e-15);
    }

    #[test]
    fn flat_patch_is_a_regular_grid() {
        let l = TaxelLayout::new(&PadShape::Flat { size: [0.02, 0.01] }, &grid(4, 8));
        assert!((l.total_area() - 2e-4).abs() < 1e-18);
        assert!((l.pitch - 0.02 / 8.0).abs() < 1e-15);
        let c: Vector3<f64> = l
            .taxels
            .iter()
            .map(|t| t.position.coords)
            .sum::<Vector3<f64>>()
            / 32.0;
        assert!(c.norm() < 1e-15, "centred: {c:?}");
        // Row-major: k = i * cols + j, row i along y.
        assert!(l.taxels[8].position.y > l.taxels[0].position.y);
        assert!(l.taxels[1].position.x > l.taxels[0].position.x);
    }
}
