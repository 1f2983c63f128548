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
            .with_colors(c)
            .with_fill_mode(rerun::FillMode::Solid),
        ),
        Geometry::ConvexMesh {
            vertices,
            triangles,
            ..
        } => rec.log_static(path, &mesh(vertices, triangles, rgba)),
    }
}

fn object_geometry(shape: &ObjectShape) -> Option<Geometry> {
    match shape {
        ObjectShape::ConvexMesh { points } => {
            let (vertices, triangles) = crate::model::convex_hull(points).ok()?;
            Some(Geometry::ConvexMesh {
                vertices,
                triangles,
                source: PathBuf::new(),
            })
        }
        ObjectShape::TriMesh {
            vertices,
            triangles,
        } => Some(Geometry::ConvexMesh {
            vertices: vertices.clone(),
            triangles: triangles.clone(),
            source: PathBuf::new(),
        }),
        primitive => primitive.primitive(),
    }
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
    // Every time-varying entity goes in as one column per component (`send_columns`):
    // logging row by row costs a channel hand-over per row, more than the trial itself.
    let frames = &replay.frames;
    let at = |sel: &[usize]| {
        [
            rerun::TimeColumn::new_duration_secs("time", sel.iter().map(|&k| frames[k].time)),
            rerun::TimeColumn::new_sequence("step", sel.iter().map(|&k| frames[k].step)),
        ]
    };
    let all: Vec<usize> = (0..frames.len()).collect();
    // The frames of the control ticks, in tick order.
    let ticks: Vec<usize> = all
        .iter()
        .copied()
        .filter(|&k| frames[k].control_tick)
        .take(o.ticks.len())
        .collect();
    let send = |path: String,
                sel: &[usize],
                cols: rerun::SerializationResult<
        Box<dyn Iterator<Item = rerun::SerializedComponentColumn>>,
    >|
     -> RecResult { rec.send_columns(path, at(sel), cols?) };
    fn boxed<I: Iterator<Item = rerun::SerializedComponentColumn> + 'static>(
        c: rerun::SerializationResult<I>,
    ) -> rerun::SerializationResult<Box<dyn Iterator<Item = rerun::SerializedComponentColumn>>>
    {
        c.map(|c| Box::new(c) as Box<dyn Iterator<Item = _>>)
    }
    let poses = |pose: &dyn Fn(&crate::runner::Frame) -> Isometry3<f64>| {
        boxed(
            rerun::Transform3D::update_fields()
                .with_many_translation(frames.iter().map(|f| v3(&pose(f).translation.vector)))
                .with_many_quaternion(frames.iter().map(|f| quat(&pose(f))))
                .columns_of_unit_batches(),
        )
    };
    for (b, body) in hand.bodies.iter().enumerate() {
        send(
            format!("world/hand/{}", part(&body.name)),
            &all,
            poses(&|f| f.bodies[b]),
        )?;
    }
    for i in 0..frames.first().map_or(0, |f| f.objects.len()) {
        send(format!("world/objects/{i}"), &all, poses(&|f| f.objects[i]))?;
    }
    // Every solver contact: green on a pad, red on the hand off the pads, grey elsewhere.
    let contact_color = |c: &crate::runner::FrameContact| {
        if c.pads != 0 {
            rerun::Color::from_rgb(30, 170, 60)
        } else if c.hand_body.is_some() {
            rerun::Color::from_rgb(220, 30, 30)
        } else {
            rerun::Color::from_rgb(120, 120, 120)
        }
    };
    let points = frames.iter().flat_map(|f| f.contacts.iter());
    send(
        "world/contacts/points".into(),
        &all,
        boxed(
            rerun::Points3D::update_fields()
                .with_positions(points.clone().map(|c| p3(&c.point)))
                .with_colors(points.clone().map(contact_color))
                .with_radii(points.map(|_| 0.0008f32))
                .columns(frames.iter().map(|f| f.contacts.len()).collect::<Vec<_>>()),
        ),
    )?;
    for (p, pad) in hand.pads.iter().enumerate() {
        let force = |f: &crate::runner::Frame| {
            let t = &f.pads[p];
            if t.in_contact {
                t.force
            } else {
                Vector3::zeros()
            }
        };
        send(
            format!("world/contacts/true/{}", part(&pad.name)),
            &all,
            boxed(
                rerun::Arrows3D::update_fields()
                    .with_vectors(
                        frames
                            .iter()
                            .map(|f| v3(&(force(f) * ARROW_M_PER_N as f64))),
                    )
                    .with_origins(frames.iter().map(|f| p3(&f.pads[p].point)))
                    .with_colors(frames.iter().map(|_| rerun::Color::from_rgb(220, 60, 40)))
                    .columns_of_unit_batches(),
            ),
        )?;
    }
    let n = ticks.len();
    let tick = &o.ticks[..n];
    let scalars = |v: Vec<f64>| boxed(rerun::Scalars::new(v).columns_of_unit_batches());
    send(
        "plots/displacement_mm".into(),
        &ticks,
        scalars(tick.iter().map(|t| t.slip * 1e3).collect()),
    )?;
    send(
        "plots/min_true_margin_n".into(),
        &ticks,
        scalars(tick.iter().map(|t| t.min_true_margin).collect()),
    )?;
    send(
        "plots/control_us".into(),
        &ticks,
        scalars(tick.iter().map(|t| t.control_us).collect()),
    )?;
    send(
        "plots/cost".into(),
        &ticks,
        scalars(tick.iter().map(|t| t.cost).collect()),
    )?;
    send(
        "controller/status".into(),
        &ticks,
        boxed(
            rerun::TextLog::update_fields()
                .with_many_text(tick.iter().map(|t| format!("{:?}", t.status)))
                .with_many_level(tick.iter().map(|_| rerun::TextLogLevel::DEBUG))
                .columns_of_unit_batches(),
        ),
    )?;
    // Taxel positions on each pad, in its body frame.
    let (pads, per) = o.taxel_shape;
    let vmax = o
        .taxels
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(1.0f32, f32::max) as f64;
    for (p, pad) in hand.pads.iter().enumerate() {
        let name = part(&pad.name);
        let est = |k: usize| &o.tick_estimates[k * o.pads + p];
        let err = |k: usize| &o.tick_errors[k * o.pads + p];
        for (what, v) in [
            (
                "gamma_est_n",
                (0..n).map(|k| est(k).gamma).collect::<Vec<_>>(),
            ),
            ("gamma_true_n", (0..n).map(|k| err(k).true_gamma).collect()),
            ("h_est", (0..n).map(|k| est(k).h).collect()),
            ("fn_est_n", (0..n).map(|k| est(k).f_n).collect()),
            ("fn_true_n", (0..n).map(|k| err(k).true_f_n).collect()),
            (
                "slip_detected",
                (0..n).map(|k| f64::from(u8::from(est(k).slip))).collect(),
            ),
            (
                "slip_true",
                (0..n)
                    .map(|k| f64::from(u8::from(err(k).true_slip)))
                    .collect(),
            ),
        ] {
            send(format!("plots/{what}/{name}"), &ticks, scalars(v))?;
        }
        // The estimated force on the object (palm frame): F_n along the pad's outward
        // normal, and the shear the pad feels, reversed.
        let force = |k: usize| {
            let e = est(k);
            if e.in_contact {
                e.normal * e.f_n - e.f_t
            } else {
                Vector3::zeros()
            }
        };
        let rgb = PAD_COLORS[p % PAD_COLORS.len()];
        send(
            format!("world/hand/{palm}/estimated/{name}"),
            &ticks,
            boxed(
                rerun::Arrows3D::update_fields()
                    .with_vectors((0..n).map(|k| v3(&(force(k) * ARROW_M_PER_N as f64))))
                    .with_origins((0..n).map(|k| p3(&est(k).cop)))
                    .with_colors((0..n).map(|_| rerun::Color::from_rgb(rgb[0], rgb[1], rgb[2])))
                    .columns_of_unit_batches(),
            ),
        )?;
        if pads == 0 || o.taxels.is_empty() {
            continue;
        }
        let (rows, cols) = (pad.taxels.rows.max(1), pad.taxels.cols.max(1));
        let rgb_of = |k: usize| -> Vec<[u8; 3]> {
            let m = &o.taxels[(k * pads + p) * per..(k * pads + p + 1) * per];
            (0..rows * cols)
                .map(|i| {
                    let v = m.get(i).copied().unwrap_or(0.0) as f64;
                    crate::plots::pressure_rgb(if v.is_finite() { v / vmax } else { 0.0 })
                })
                .collect()
        };
        let maps: Vec<Vec<[u8; 3]>> = (0..n).map(rgb_of).collect();
        let image = format!("taxels/{name}");
        rec.log_static(
            image.as_str(),
            &rerun::Image::update_fields().with_format(rerun::components::ImageFormat::rgb8([
                cols as u32,
                rows as u32,
            ])),
        )?;
        send(
            image,
            &ticks,
            boxed(
                rerun::Image::update_fields()
                    .with_many_buffer(maps.iter().map(|m| m.concat()))
                    .columns_of_unit_batches(),
            ),
        )?;
        // The same colours on the pad's surface, at the taxel centres (body frame).
        let on_pad = format!(
            "world/hand/{}/taxels/{name}",
            part(&hand.bodies[pad.body].name)
        );
        let layout: Vec<[f32; 3]> = crate::tactile::TaxelLayout::new(&pad.shape, &pad.taxels)
            .taxels
            .iter()
            .map(|t| p3(&(pad.pose_in_body * t.position)))
            .collect();
        rec.log_static(
            on_pad.as_str(),
            &rerun::Points3D::new(layout.iter().copied()).with_radii([0.0006]),
        )?;
        send(
            on_pad,
            &ticks,
            boxed(
                rerun::Points3D::update_fields()
                    .with_colors(
                        maps.iter()
                            .flatten()
                            .map(|c| rerun::Color::from_rgb(c[0], c[1], c[2])),
                    )
                    .columns(maps.iter().map(|m| m.len()).collect::<Vec<_>>()),
            ),
        )?;
    }
    Ok(unread)
}
