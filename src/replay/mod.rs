//! 3D replays: a trial written as a Rerun recording (`.rrd`), opened by the Rerun viewer
//! (`rerun replay.rrd`). Built with the `replay` cargo feature.
//!
//! The recording holds the hand's geometry and the objects with their poses per frame
//! ([`crate::runner::Recording::frames`]), every solver contact and each pad's true
//! resultant force, the estimated contacts, the plan, each pad's taxel map as an image and
//! as coloured points on the pad, the time series of the estimates and the truth, and the
//! perturbations as events. Entity paths and units are listed in the README ("Replays").
//! Timelines: `time` (s into the main phase) and `step` (physics steps).
//!
//! Writing happens after the trial, from its [`TrialOutcome`]: recording a replay does not
//! change a trial's results.

use crate::model::{Geometry, HandModel, VisualGeometry};
use crate::runner::{Perturbation, TrialOutcome};
use crate::sim::{ObjectShape, ObjectSpec};
use nalgebra::{Isometry3, Point3, Vector3};
use std::path::{Path, PathBuf};

/// Arrow length per newton of force, m/N.
pub const ARROW_M_PER_N: f32 = 0.01;

/// A replay that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The trial kept no frames (it did not run with [`crate::runner::Recording::frames`]).
    #[error("the trial kept no replay frames")]
    NoFrames,
    /// The Rerun SDK refused (the file could not be created or written).
    #[error("{}: {message}", path.display())]
    Write {
        /// The recording's path.
        path: PathBuf,
        /// What went wrong, on one line.
        message: String,
    },
}

/// What a replay shows besides the trial's outcome.
#[derive(Clone, Debug, Default)]
pub struct ReplayContext<'a> {
    /// A title: the scenario, the controller, the trial.
    pub title: String,
    /// The objects, in world order (the grasped one first).
    pub objects: &'a [ObjectSpec],
    /// The scenario's perturbations (events on the timeline).
    pub perturbations: &'a [Perturbation],
    /// A study trial's drawn parameters, by name (empty for a scenario run).
    pub params: Vec<(String, f64)>,
}

fn quat(iso: &Isometry3<f64>) -> rerun::Quaternion {
    let q = iso.rotation.quaternion();
    rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32])
}

fn v3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn p3(p: &Point3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

fn transform(iso: &Isometry3<f64>) -> rerun::Transform3D {
    rerun::Transform3D::from_translation_rotation(v3(&iso.translation.vector), quat(iso))
}

/// Entity-path-safe name (Rerun escapes the rest, but plain names read better).
fn part(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

const HAND_RGBA: [u8; 4] = [170, 178, 190, 255];
const OBJECT_RGBA: [u8; 4] = [90, 140, 220, 200];
const PAD_COLORS: [[u8; 3]; 6] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
];

fn color(rgba: [u8; 4]) -> rerun::Color {
    rerun::Color::from_unmultiplied_rgba(rgba[0], rgba[1], rgba[2], rgba[3])
}

/// Area-weighted vertex normals of a triangle mesh.
fn vertex_normals(v: &[Point3<f64>], t: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let mut n = vec![Vector3::<f64>::zeros(); v.len()];
    for tri in t {
        let [a, b, c] = tri.map(|i| v[i as usize]);
        let f = (b - a).cross(&(c - a));
        for i in tri {
            n[*i as usize] += f;
        }
    }
    n.iter()
        .map(|x| v3(&x.try_normalize(1e-20).unwrap_or_else(Vector3::z)))
        .collect()
}

fn mesh(v: &[Point3<f64>], t: &[[u32; 3]], rgba: [u8; 4]) -> rerun::Mesh3D {
    rerun::Mesh3D::new(v.iter().map(p3))
        .with_triangle_indices(t.iter().map(|t| rerun::TriangleIndices::from(*t)))
        .with_vertex_normals(vertex_normals(v, t))
        .with_albedo_factor(rerun::datatypes::Rgba32::from(rgba))
}

type Rec = rerun::RecordingStream;
type RecResult = Result<(), rerun::RecordingStreamError>;

/// Logs a primitive or mesh at `path` (static), in its own frame `origin`.
fn log_geometry(
    rec: &Rec,
    path: &str,
    origin: &Isometry3<f64>,
    g: &Geometry,
    rgba: [u8; 4],
) -> RecResult {
    rec.log_static(path, &transform(origin))?;
    let c = [color(rgba)];
    match g {
        Geometry::Box { half_extents: h } => rec.log_static(
            path,
            &rerun::Boxes3D::from_half_sizes([v3(h)])
                .with_colors(c)
                .with_fill_mode(rerun::FillMode::Solid),
        ),
        Geometry::Sphere { radius } => rec.log_static(
            path,
            &rerun::Ellipsoids3D::from_radii([*radius as f32])
                .with_colors(c)
                .with_fill_mode(rerun::FillMode::Solid),
        ),
        Geometry::Cylinder {
            radius,
            half_length,
        } => rec.log_static(
            path,
            &rerun::Cylinders3D::from_lengths_and_radii(
                [2.0 * *half_length as f32],
                [*radius as f32],
            )
            .with_colors(c)
            .with_fill_mode(rerun::FillMode::Solid),
        ),
        Geometry::Capsule {
            radius,
            half_length,
        } => rec.log_static(
            path,
            // Rerun's capsule runs from its origin along +z.
            &rerun::Capsules3D::from_lengths_and_radii(
                [2.0 * *half_length as f32],
                [*radius as f32],
            )
            .with_translations([[0.0, 0.0, -(*half_length as f32)]])
            .with_colors(c),
        ),
        Geometry::ConvexMesh {
            vertices,
            triangles,
            ..
        } => rec.log_static(path, &mesh(vertices, triangles, rgba)),
    }
}

fn object_geometry(shape: &ObjectShape) -> Option<Geometry> {
    Some(match shape {
        ObjectShape::Box { half_extents } => Geometry::Box {
            half_extents: *half_extents,
        },
        ObjectShape::Sphere { radius } => Geometry::Sphere { radius: *radius },
        ObjectShape::Cylinder {
            radius,
            half_height,
        } => Geometry::Cylinder {
            radius: *radius,
            half_length: *half_height,
        },
        ObjectShape::Capsule {
            radius,
            half_height,
        } => Geometry::Capsule {
            radius: *radius,
            half_length: *half_height,
        },
        ObjectShape::ConvexMesh { points } => {
            let (vertices, triangles) = crate::model::convex_hull(points).ok()?;
            Geometry::ConvexMesh {
                vertices,
                triangles,
                source: PathBuf::new(),
            }
        }
        ObjectShape::TriMesh {
            vertices,
            triangles,
        } => Geometry::ConvexMesh {
            vertices: vertices.clone(),
            triangles: triangles.clone(),
            source: PathBuf::new(),
        },
    })
}

/// The hand's static geometry: each body's visuals (its collision shapes where it has
/// none, or where a visual mesh cannot be read). Returns how many visual meshes could not
/// be read.
fn log_hand(rec: &Rec, hand: &HandModel) -> Result<usize, rerun::RecordingStreamError> {
    let mut unread = 0;
    for b in &hand.bodies {
        let base = format!("world/hand/{}", part(&b.name));
        let mut drawn = 0;
        for (k, v) in b.visuals.iter().enumerate() {
            let rgba = v
                .rgba
                .map(|c| c.map(|x| (x.clamp(0.0, 1.0) * 255.0) as u8))
                .unwrap_or(HAND_RGBA);
            let g = match &v.geometry {
                VisualGeometry::Primitive(g) => Some(g.clone()),
                VisualGeometry::Mesh { path, scale } => crate::model::read_trimesh(path, *scale)
                    .ok()
                    .map(|(vertices, triangles)| Geometry::ConvexMesh {
                        vertices,
                        triangles,
                        source: path.clone(),
                    }),
            };
            match g {
                Some(g) => {
                    log_geometry(rec, &format!("{base}/visual/{k}"), &v.origin, &g, rgba)?;
                    drawn += 1;
                }
                None => unread += 1,
            }
        }
        if drawn == 0 {
            for (k, s) in b.shapes.iter().enumerate() {
                log_geometry(
                    rec,
                    &format!("{base}/collision/{k}"),
                    &s.origin,
                    &s.geometry,
                    HAND_RGBA,
                )?;
            }
        }
    }
    Ok(unread)
}

/// Writes the replay of `outcome` (a trial of `hand` run with replay frames) to `path`.
/// Returns the number of visual meshes that could not be read (drawn as their collision
/// shapes instead).
pub fn write(
    path: &Path,
    hand: &HandModel,
    outcome: &TrialOutcome,
    ctx: &ReplayContext,
) -> Result<usize, ReplayError> {
    let replay = outcome.replay.as_ref().ok_or(ReplayError::NoFrames)?;
    let err = |e: &dyn std::fmt::Display| ReplayError::Write {
        path: path.to_path_buf(),
        message: crate::model::one_line(&e.to_string()),
    };
    let rec = rerun::RecordingStreamBuilder::new("tactile-grasp")
        .recording_name(ctx.title.clone())
        .save(path)
        .map_err(|e| err(&e))?;
    let unread = log_all(&rec, hand, outcome, replay, ctx).map_err(|e| err(&e))?;
    rec.flush_blocking().map_err(|e| err(&e))?;
    drop(rec);
    Ok(unread)
}

fn log_all(
    rec: &Rec,
    hand: &HandModel,
    o: &TrialOutcome,
    replay: &crate::runner::Replay,
    ctx: &ReplayContext,
) -> Result<usize, rerun::RecordingStreamError> {
    rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    let mut about = format!("# {}\n\n", ctx.title);
    about.push_str(&format!(
        "outcome: {:?}, max displacement {:.2} mm, contact slip {:.2} mm; frames per {} tick\n",
        o.outcome,
        o.max_slip * 1e3,
        o.contact_slip * 1e3,
        replay.rate.name()
    ));
    if !ctx.params.is_empty() {
        about.push_str("\ndrawn parameters:\n");
        for (k, v) in &ctx.params {
            about.push_str(&format!("- {k} = {v}\n"));
        }
    }
    rec.log_static("trial", &rerun::TextDocument::from_markdown(about))?;
    let unread = log_hand(rec, hand)?;
    for (i, spec) in ctx.objects.iter().enumerate() {
        if let Some(g) = object_geometry(&spec.shape) {
            log_geometry(
                rec,
                &format!("world/objects/{i}/shape"),
                &Isometry3::identity(),
                &g,
                OBJECT_RGBA,
            )?;
        }
    }
    let palm = part(&hand.bodies[0].name);
    // The plan, in the palm frame.
    for (p, pad) in hand.pads.iter().enumerate() {
        if let Some(c) = replay.plan.c_des[p] {
            let base = format!("world/hand/{palm}/plan/{}", part(&pad.name));
            let n = replay.plan.n_des[p] * 0.01;
            rec.log_static(
                base.as_str(),
                &rerun::Arrows3D::from_vectors([v3(&n)])
                    .with_origins([p3(&c)])
                    .with_colors([rerun::Color::from_rgb(40, 40, 40)])
                    .with_labels([format!("plan {}", pad.name)]),
            )?;
        }
    }
    for ev in ctx.perturbations {
        rec.set_duration_secs("time", ev.start());
        rec.log(
            "events",
            &rerun::TextLog::new(format!("{ev:?}")).with_level(rerun::TextLogLevel::WARN),
        )?;
    }
    // Taxel positions on each pad, in its body frame.
    let layouts: Vec<Vec<[f32; 3]>> = hand
        .pads
        .iter()
        .map(|pad| {
            crate::tactile::TaxelLayout::new(&pad.shape, &pad.taxels)
                .taxels
                .iter()
                .map(|t| p3(&(pad.pose_in_body * t.position)))
                .collect()
        })
        .collect();
    let (pads, per) = o.taxel_shape;
    let vmax = o
        .taxels
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(1.0f32, f32::max) as f64;
    let mut tick = 0usize;
    for f in &replay.frames {
        rec.set_duration_secs("time", f.time);
        rec.set_time_sequence("step", f.step as i64);
        for (b, iso) in hand.bodies.iter().zip(&f.bodies) {
            rec.log(format!("world/hand/{}", part(&b.name)), &transform(iso))?;
        }
        for (i, iso) in f.objects.iter().enumerate() {
            rec.log(format!("world/objects/{i}"), &transform(iso))?;
        }
        let (pts, cols): (Vec<[f32; 3]>, Vec<rerun::Color>) = f
            .contacts
            .iter()
            .map(|c| {
                let col = if c.pads != 0 {
                    rerun::Color::from_rgb(30, 170, 60)
                } else if c.hand_body.is_some() {
                    rerun::Color::from_rgb(220, 30, 30)
                } else {
                    rerun::Color::from_rgb(120, 120, 120)
                };
                (p3(&c.point), col)
            })
            .unzip();
        rec.log(
            "world/contacts/points",
            &rerun::Points3D::new(pts)
                .with_colors(cols)
                .with_radii([0.0008]),
        )?;
        for (p, pad) in hand.pads.iter().enumerate() {
            let t = &f.pads[p];
            let force = if t.in_contact {
                t.force
            } else {
                Vector3::zeros()
            };
            rec.log(
                format!("world/contacts/true/{}", part(&pad.name)),
                &rerun::Arrows3D::from_vectors([v3(&(force * ARROW_M_PER_N as f64))])
                    .with_origins([p3(&t.point)])
                    .with_colors([rerun::Color::from_rgb(220, 60, 40)]),
            )?;
        }
        if !f.control_tick || tick >= o.ticks.len() {
            continue;
        }
        let tr = &o.ticks[tick];
        rec.log(
            "plots/displacement_mm",
            &rerun::Scalars::single(tr.slip * 1e3),
        )?;
        rec.log(
            "plots/min_true_margin_n",
            &rerun::Scalars::single(tr.min_true_margin),
        )?;
        rec.log("plots/control_us", &rerun::Scalars::single(tr.control_us))?;
        rec.log("plots/cost", &rerun::Scalars::single(tr.cost))?;
        rec.log(
            "controller/status",
            &rerun::TextLog::new(format!("{:?}", tr.status)).with_level(rerun::TextLogLevel::DEBUG),
        )?;
        for (p, pad) in hand.pads.iter().enumerate() {
            let name = part(&pad.name);
            let e = &o.tick_estimates[tick * o.pads + p];
            let er = &o.tick_errors[tick * o.pads + p];
            let rgb = PAD_COLORS[p % PAD_COLORS.len()];
            let pc = rerun::Color::from_rgb(rgb[0], rgb[1], rgb[2]);
            for (what, v) in [
                ("gamma_est_n", e.gamma),
                ("gamma_true_n", er.true_gamma),
                ("h_est", e.h),
                ("fn_est_n", e.f_n),
                ("fn_true_n", er.true_f_n),
                ("slip_detected", f64::from(u8::from(e.slip))),
                ("slip_true", f64::from(u8::from(er.true_slip))),
            ] {
                rec.log(format!("plots/{what}/{name}"), &rerun::Scalars::single(v))?;
            }
            // The estimated force on the object (palm frame): F_n along the pad's outward
            // normal, and the shear the pad feels, reversed.
            let est = if e.in_contact {
                e.normal * e.f_n - e.f_t
            } else {
                Vector3::zeros()
            };
            rec.log(
                format!("world/hand/{palm}/estimated/{name}"),
                &rerun::Arrows3D::from_vectors([v3(&(est * ARROW_M_PER_N as f64))])
                    .with_origins([p3(&e.cop)])
                    .with_colors([pc]),
            )?;
            if pads > 0 && !o.taxels.is_empty() {
                let m = &o.taxels[(tick * pads + p) * per..(tick * pads + p + 1) * per];
                let (rows, cols) = (pad.taxels.rows.max(1), pad.taxels.cols.max(1));
                let mut img = Vec::with_capacity(rows * cols * 3);
                let mut tcols = Vec::with_capacity(rows * cols);
                for k in 0..rows * cols {
                    let v = m.get(k).copied().unwrap_or(0.0) as f64;
                    let c = crate::plots::pressure_rgb(if v.is_finite() { v / vmax } else { 0.0 });
                    img.extend_from_slice(&c);
                    tcols.push(rerun::Color::from_rgb(c[0], c[1], c[2]));
                }
                rec.log(
                    format!("taxels/{name}"),
                    &rerun::Image::from_rgb24(img, [cols as u32, rows as u32]),
                )?;
                rec.log(
                    format!(
                        "world/hand/{}/taxels/{name}",
                        part(&hand.bodies[pad.body].name)
                    ),
                    &rerun::Points3D::new(layouts[p].iter().copied())
                        .with_colors(tcols)
                        .with_radii([0.0006]),
                )?;
            }
        }
        tick += 1;
    }
    Ok(unread)
}
