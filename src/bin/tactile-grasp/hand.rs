//! `tactile-grasp hand init URDF`: propose a commented hand.toml for a URDF;
//! `tactile-grasp hand check HAND.toml`: load a hand and report its pads: where each sits on
//! its link, which way it faces, the region it reaches; and the loader's warnings.

use crate::error::CliError;
use std::path::PathBuf;
use tactile_grasp::model::HandModel;

/// The subcommands of `hand`.
#[derive(clap::Subcommand)]
pub enum HandCommand {
    /// Propose a hand.toml for a URDF: its chains, a pad on each fingertip's collision
    /// surface facing the way the finger closes (a cap on a sphere or capsule end, a
    /// cylinder patch on a capsule side, a flat patch on a box face, a cap or flat patch
    /// fitted to a mesh hull), servo gains from the joints' effort limits and an `open`
    /// pose. The file is commented and loads as written; review it with `hand check`.
    /// Writes HAND.toml beside the URDF unless --output names another file; never replaces
    /// an existing file without --force.
    ///
    /// Example:
    ///   tactile-grasp hand init my_hand/urdf/my_hand.urdf --output my_hand/hand.toml
    #[command(verbatim_doc_comment)]
    Init(InitArgs),
    /// Search the hand's kinematics for grasps of an object: joint values where the chosen
    /// pads' centres touch the object's surface with their normals opposed, within the
    /// joint limits and without the hand entering it, ranked by force closure and the
    /// Ferrari-Canny epsilon (mu 0.8, 8-edge cones). Without --at the object's position in
    /// the palm frame is solved for too. Prints the best grasps, the best one's joint values
    /// and a scenario snippet that places palm and object on the table; --write NAME adds the
    /// best grasp to the hand.toml as [poses.NAME].
    ///
    /// Example:
    ///   tactile-grasp hand grasp assets/hands/allegro/hand.toml --pads index,middle,thumb \
    ///     --object '{ type = "sphere", radius = 0.03 }' --write pinch_found
    #[command(verbatim_doc_comment)]
    Grasp(GraspArgs),
    /// Survey every URDF under a folder: propose a hand.toml for each (as `hand init`),
    /// keep one pad, load it and hold it at its open pose for --seconds of simulation.
    /// Each file ran, diverged (detected), went silently non-finite, is broken as shipped
    /// (a mesh it names is missing, or it is unexpanded xacro), was refused, or panicked.
    /// Prints a line per file and the counts; --out writes them as CSV. Exit 0 when nothing
    /// panicked or diverged silently, 1 otherwise.
    ///
    /// Example:
    ///   tactile-grasp hand survey ~/robot-descriptions --out survey.csv
    #[command(verbatim_doc_comment)]
    Survey(SurveyArgs),
    /// Load a hand.toml (and its URDF and meshes) and report every pad: its link, its
    /// distance to the link's collision surface, its centre and normal in the open pose, and
    /// the box its centre reaches over the joint ranges; then the loader's warnings (links
    /// without collision geometry, computed inertia, missing limits). Exit 0 when it loads,
    /// 2 when it does not (the one-line error names the element).
    ///
    /// Example:
    ///   tactile-grasp hand check assets/hands/allegro/hand.toml
    #[command(verbatim_doc_comment)]
    Check(CheckArgs),
}

/// The flags of `hand init`.
#[derive(clap::Args)]
pub struct InitArgs {
    /// The URDF.
    urdf: PathBuf,
    /// Where to write the hand description (default: hand.toml beside the URDF).
    #[arg(long, short)]
    output: Option<PathBuf>,
    /// Replace the output file if it exists.
    #[arg(long)]
    force: bool,
    /// A ROS package folder for package:// mesh paths, as NAME=DIR (repeatable; written
    /// into the file's [packages] table).
    #[arg(long = "package", value_name = "NAME=DIR", value_parser = package)]
    packages: Vec<(String, PathBuf)>,
}

fn package(s: &str) -> Result<(String, PathBuf), crate::flags::BadValue> {
    match s.split_once('=') {
        Some((n, d)) if !n.trim().is_empty() && !d.trim().is_empty() => {
            Ok((n.trim().to_string(), PathBuf::from(d.trim())))
        }
        _ => Err(crate::flags::BadValue::new(format!(
            "expected NAME=DIR (a ROS package name and its folder), got '{s}'"
        ))),
    }
}

/// The flags of `hand grasp`.
#[derive(clap::Args)]
pub struct GraspArgs {
    /// The hand description.
    file: PathBuf,
    /// The pads that must touch, by name, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    pads: Vec<String>,
    /// The object's shape, as a scenario's `[object] shape` (a TOML inline table), e.g.
    /// '{ type = "box", size = [0.05, 0.05, 0.05] }'.
    #[arg(long)]
    object: String,
    /// The object's centre in the palm frame, m, as X,Y,Z (default: solved for).
    #[arg(long, value_parser = vec3, allow_hyphen_values = true)]
    at: Option<[f64; 3]>,
    /// The palm's orientation in the world, roll,pitch,yaw in rad, with the object upright
    /// on the table (default: the rotation that points the pads' mean, from the palm, down;
    /// without --at the object's orientation is solved for from it, and the palm's follows).
    #[arg(long, value_parser = vec3, allow_hyphen_values = true)]
    palm_rpy: Option<[f64; 3]>,
    /// Seeded starting configurations.
    #[arg(long, default_value_t = tactile_grasp::search::SearchConfig::default().starts, value_parser = starts)]
    starts: usize,
    /// Seed of the starting configurations.
    #[arg(long, default_value_t = tactile_grasp::search::SearchConfig::default().seed, value_parser = crate::flags::seed)]
    seed: u64,
    /// Grasps to list.
    #[arg(long, default_value_t = 5, value_parser = show)]
    show: usize,
    /// Add the best grasp to the hand.toml as [poses.NAME].
    #[arg(long, value_name = "NAME")]
    write: Option<String>,
}

fn vec3(s: &str) -> Result<[f64; 3], crate::flags::BadValue> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            crate::flags::BadValue::new(format!("expected X,Y,Z (three numbers), got '{s}'"))
        })?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|a| a.is_finite() && a.abs() <= 10.0) => Ok([*x, *y, *z]),
        _ => Err(crate::flags::BadValue::new(format!(
            "expected X,Y,Z (three finite numbers within 10), got '{s}'"
        ))),
    }
}

fn starts(s: &str) -> Result<usize, crate::flags::BadValue> {
    crate::flags::count(s, 1, 10_000)
}

fn show(s: &str) -> Result<usize, crate::flags::BadValue> {
    crate::flags::count(s, 1, 1000)
}

/// The flags of `hand survey`.
#[derive(clap::Args)]
pub struct SurveyArgs {
    /// The folder searched for .urdf files (recursively).
    dir: PathBuf,
    /// Simulated seconds at the open pose.
    #[arg(long, default_value_t = 0.2, value_parser = seconds)]
    seconds: f64,
    /// Write a CSV of the outcomes.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn seconds(s: &str) -> Result<f64, crate::flags::BadValue> {
    match s.trim().parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 10.0 => Ok(v),
        _ => Err(crate::flags::BadValue::new(format!(
            "expected seconds in (0, 10], got '{s}'"
        ))),
    }
}

/// The flags of `hand check`.
#[derive(clap::Args)]
pub struct CheckArgs {
    /// The hand description.
    file: PathBuf,
    /// Joint configurations sampled for the workspaces (besides the named poses).
    #[arg(long, default_value_t = 2000, value_parser = samples)]
    samples: usize,
}

fn samples(s: &str) -> Result<usize, crate::flags::BadValue> {
    crate::flags::count(s, 1, 1_000_000)
}

/// The flags of `hand`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: HandCommand,
}

pub fn run(a: Args) -> Result<bool, CliError> {
    match a.command {
        HandCommand::Check(c) => check(c),
        HandCommand::Init(i) => init(i),
        HandCommand::Grasp(g) => grasp(g),
        HandCommand::Survey(s) => survey(s),
    }
}

fn init(a: InitArgs) -> Result<bool, CliError> {
    let output = a.output.clone().unwrap_or_else(|| {
        a.urdf
            .parent()
            .unwrap_or(std::path::Path::new("."))
            .join("hand.toml")
    });
    if output.exists() && !a.force {
        return Err(CliError::Output {
            path: output,
            message: "exists (pass --force to replace it)".into(),
        });
    }
    let packages = a.packages.into_iter().collect();
    let proposal = tactile_grasp::model::init::propose(&a.urdf, &packages)?;
    let dir = output
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    let text = proposal.to_toml(dir);
    std::fs::write(&output, &text).map_err(|e| CliError::Output {
        path: output.clone(),
        message: format!("cannot write: {e}"),
    })?;
    let pads: Vec<&str> = proposal
        .chains
        .iter()
        .filter_map(|c| c.pad.as_ref().map(|p| p.name.as_str()))
        .collect();
    println!(
        "wrote {}: {} chains, {} pads ({})",
        output.display(),
        proposal.chains.len(),
        pads.len(),
        pads.join(", ")
    );
    for c in proposal.chains.iter().filter(|c| c.pad.is_none()) {
        println!(
            "no pad on {}: {}",
            c.tip_link.as_deref().unwrap_or("?"),
            c.note
        );
    }
    println!("next: tactile-grasp hand check {}", output.display());
    Ok(true)
}

fn check(a: CheckArgs) -> Result<bool, CliError> {
    let hand = HandModel::load(&a.file)?;
    let r = tactile_grasp::model::check::check(&hand, a.samples, 1);
    println!(
        "{}: {} joints, {} bodies, {} pads, poses: {}",
        a.file.display(),
        hand.num_joints(),
        hand.bodies.len(),
        hand.pads.len(),
        hand.poses.keys().cloned().collect::<Vec<_>>().join(", ")
    );
    let mm = |p: &nalgebra::Point3<f64>| {
        format!("[{:.1}, {:.1}, {:.1}]", p.x * 1e3, p.y * 1e3, p.z * 1e3)
    };
    println!(
        "{:<10} {:<16} {:>9}  {:<24} {:<20}  workspace (palm frame, mm, {} samples + named poses)",
        "pad", "link", "off (mm)", "centre, open (mm)", "normal, open", r.samples
    );
    for p in &r.pads {
        let n = p.normal_open;
        println!(
            "{:<10} {:<16} {:>9.2}  {:<24} {:<20}  {} .. {}",
            p.name,
            p.link,
            p.surface_distance.abs() * 1e3,
            mm(&p.centre_open),
            format!("[{:.2}, {:.2}, {:.2}]", n.x, n.y, n.z),
            mm(&p.workspace.0),
            mm(&p.workspace.1)
        );
    }
    for w in &hand.warnings {
        println!("warning: {w}");
    }
    Ok(true)
}

fn grasp(a: GraspArgs) -> Result<bool, CliError> {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    use tactile_grasp::model::Kinematics;
    use tactile_grasp::scenario::ObjectSpecToml;
    let hand = HandModel::load(&a.file)?;
    let spec: ObjectSpecToml = toml::from_str(&format!("shape = {}\nmass = 0.1", a.object))
        .map_err(|e| {
            CliError::flag(
                "--object",
                format!(
                    "expected a shape table such as '{{ type = \"sphere\", radius = 0.03 }}': {}",
                    e.message().split_whitespace().collect::<Vec<_>>().join(" ")
                ),
            )
        })?;
    spec.validate()
        .map_err(|e| CliError::flag("--object", e.to_string()))?;
    let object = tactile_grasp::scenario::to_object(&spec)
        .map_err(|e| CliError::flag("--object", e.to_string()))?;
    let pads = a
        .pads
        .iter()
        .map(|n| hand.pad_index(n).map_err(|m| CliError::flag("--pads", m)))
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(name) = &a.write
        && hand.poses.contains_key(name)
    {
        return Err(CliError::flag(
            "--write",
            format!(
                "{} already has a pose '{name}': choose another name",
                a.file.display()
            ),
        ));
    }
    // The palm's world orientation; the object stands upright in the world.
    let kin = Kinematics::new(&hand);
    let palm_rot = match a.palm_rpy {
        Some(r) => UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
        None => {
            let mid: Vec<f64> = hand
                .joints
                .iter()
                .map(|j| 0.5 * (j.lower.max(-3.2) + j.upper.min(3.2)))
                .collect();
            let at = kin.poses(&mid);
            let mean = pads
                .iter()
                .map(|&p| {
                    let pad = &hand.pads[p];
                    (at.bodies[pad.body] * pad.pose_in_body * pad.shape.centre()).coords
                })
                .sum::<Vector3<f64>>()
                / pads.len() as f64;
            UnitQuaternion::rotation_between(&mean, &-Vector3::z()).unwrap_or_else(|| {
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
            })
        }
    };
    let start = a.at.map(Vector3::from).unwrap_or_else(Vector3::zeros);
    let in_palm = Isometry3::from_parts(Translation3::from(start), palm_rot.inverse());
    let cfg = tactile_grasp::search::SearchConfig {
        pads: pads.clone(),
        starts: a.starts,
        seed: a.seed,
        free_object: a.at.is_none(),
        table: Some(tactile_grasp::search::Table {
            up: Vector3::z(),
            height: resting_height(&object.shape),
        }),
        ..Default::default()
    };
    let report = tactile_grasp::search::search(&hand, &object.shape, &in_palm, &cfg)
        .map_err(|e| CliError::flag("--pads", e.to_string()))?;
    println!(
        "{}: {} starts, {} reached the surface with the pads' normals opposed, {} of those entered the object or the table, {} distinct grasps",
        a.file.display(),
        report.starts,
        report.converged,
        report.penetrating,
        report.candidates.len()
    );
    let Some(best) = report.candidates.first() else {
        return Err(CliError::Failed(format!(
            "no grasp found: move the object (--at), change --palm-rpy or --pads, or add --starts (now {})",
            a.starts
        )));
    };
    println!(
        "{:>4} {:>8} {:>10} {:>8} {:>8} {:>10} {:>8}  object centre, palm frame (mm)",
        "rank", "epsilon", "volume", "closure", "gap(mm)", "normal(°)", "enter(mm)"
    );
    for (i, c) in report.candidates.iter().take(a.show).enumerate() {
        let t = c.object_in_palm.translation.vector * 1e3;
        println!(
            "{:>4} {:>8.4} {:>10.3e} {:>8} {:>8.3} {:>10.2} {:>8.3}  [{:.1}, {:.1}, {:.1}]",
            i,
            c.quality.epsilon,
            c.quality.volume,
            if c.quality.force_closure { "yes" } else { "no" },
            c.gap * 1e3,
            c.normal_error.to_degrees(),
            c.penetration * 1e3,
            t.x,
            t.y,
            t.z
        );
    }
    let open = &hand.poses["open"];
    let mut joints = String::new();
    for (j, joint) in hand.joints.iter().enumerate() {
        if (best.q[j] - open[j]).abs() > 1e-9 {
            joints += &format!("{:?} = {:.4}\n", joint.name, best.q[j]);
        }
    }
    // Place the palm so that the object rests upright on the table at the origin: the
    // palm's world orientation undoes the object's orientation in the palm frame.
    let palm_rot = best.object_in_palm.rotation.inverse();
    let c_world = palm_rot * best.object_in_palm.translation.vector;
    let rest = resting_height(&object.shape);
    let palm_xyz = Vector3::new(0.0, 0.0, rest) - c_world;
    let (r, p, y) = palm_rot.euler_angles();
    let name = a.write.clone();
    println!("\nbest grasp, joint values (rad; the others at the open pose):\n{joints}");
    println!("scenario (the object resting on the table, the palm above it):");
    println!("[hand]\nfile = {:?}", a.file.display().to_string());
    println!(
        "palm = {{ xyz = [{:.4}, {:.4}, {:.4}], rpy = [{:.4}, {:.4}, {:.4}] }}",
        palm_xyz.x, palm_xyz.y, palm_xyz.z, r, p, y
    );
    println!(
        "[object]\nshape = {}\nmass = 0.05\npose = {{ xyz = [0.0, 0.0, {rest:.4}] }}",
        a.object
    );
    match &name {
        Some(n) => println!("[grasp]\npose = {n:?}\nsqueeze_force = 2.0"),
        None => println!(
            "[grasp]\nsearch = {{ pads = [{}] }}\nsqueeze_force = 2.0",
            a.pads
                .iter()
                .map(|p| format!("{p:?}"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
    if let Some(n) = name {
        let text = std::fs::read_to_string(&a.file).map_err(|e| CliError::Output {
            path: a.file.clone(),
            message: format!("cannot read: {e}"),
        })?;
        let t = best.object_in_palm.translation.vector * 1e3;
        let added = format!(
            "\n# Found by `tactile-grasp hand grasp --pads {} --object '{}'`: the object's centre at\n# [{:.1}, {:.1}, {:.1}] mm in the palm frame; epsilon {:.4} (mu 0.8, 8-edge cones).\n[poses.{}]\n{}",
            a.pads.join(","),
            a.object,
            t.x,
            t.y,
            t.z,
            best.quality.epsilon,
            tactile_grasp::model::init::toml_key(&n),
            joints
        );
        let new = format!(
            "{}{}{added}",
            text,
            if text.ends_with('\n') { "" } else { "\n" }
        );
        std::fs::write(&a.file, &new).map_err(|e| CliError::Output {
            path: a.file.clone(),
            message: format!("cannot write: {e}"),
        })?;
        if let Err(e) = HandModel::load(&a.file) {
            let _ = std::fs::write(&a.file, &text);
            return Err(CliError::Output {
                path: a.file.clone(),
                message: format!("the pose did not load back ({e}); the file is unchanged"),
            });
        }
        println!("\nwrote [poses.{n}] to {}", a.file.display());
    }
    Ok(true)
}

/// Height of the object's centre above a table it rests on upright, m.
fn resting_height(shape: &tactile_grasp::sim::ObjectShape) -> f64 {
    use tactile_grasp::sim::ObjectShape;
    match shape {
        ObjectShape::Box { half_extents } => half_extents.z,
        ObjectShape::Sphere { radius } => *radius,
        ObjectShape::Cylinder { half_height, .. } => *half_height,
        ObjectShape::Capsule {
            radius,
            half_height,
        } => radius + half_height,
        ObjectShape::ConvexMesh { points } => -points.iter().map(|p| p.z).fold(0.0, f64::min),
        ObjectShape::TriMesh { vertices, .. } => -vertices.iter().map(|p| p.z).fold(0.0, f64::min),
    }
}

fn survey(a: SurveyArgs) -> Result<bool, CliError> {
    use tactile_grasp::survey::{SurveyOutcome, survey, urdfs};
    if !a.dir.is_dir() {
        return Err(CliError::Output {
            path: a.dir.clone(),
            message: "not a folder".into(),
        });
    }
    let files = urdfs(&a.dir);
    let mut counts: std::collections::BTreeMap<&'static str, usize> = Default::default();
    let mut csv = String::from("file,outcome,joints,pads,detail\n");
    for f in &files {
        let rel = f.strip_prefix(&a.dir).unwrap_or(f).display().to_string();
        let o = survey(f, a.seconds);
        *counts.entry(o.name()).or_default() += 1;
        let (joints, pads, detail) = match &o {
            SurveyOutcome::Ran { joints, pads } => {
                (joints.to_string(), pads.to_string(), String::new())
            }
            SurveyOutcome::Diverged { joints } => {
                (joints.to_string(), String::new(), String::new())
            }
            SurveyOutcome::SilentDivergence { detail } => {
                (String::new(), String::new(), detail.clone())
            }
            SurveyOutcome::Broken { error } | SurveyOutcome::Refused { error } => {
                (String::new(), String::new(), error.clone())
            }
            SurveyOutcome::Panicked { message } => (String::new(), String::new(), message.clone()),
        };
        println!(
            "{:<9} {rel}{}",
            o.name(),
            if detail.is_empty() {
                String::new()
            } else {
                format!(": {detail}")
            }
        );
        csv += &format!(
            "{},{},{joints},{pads},{}\n",
            csv_field(&rel),
            o.name(),
            csv_field(&detail)
        );
    }
    let n = |k: &str| counts.get(k).copied().unwrap_or(0);
    let not_broken = files.len() - n("broken");
    let ran = n("ran");
    println!(
        "{} URDFs: {} ran, {} diverged (detected), {} silent divergences, {} panics, {} refused, {} broken as shipped; {} of {} not broken ran ({:.1}%)",
        files.len(),
        ran,
        n("diverged"),
        n("silent"),
        n("panicked"),
        n("refused"),
        n("broken"),
        ran,
        not_broken,
        if not_broken > 0 {
            100.0 * ran as f64 / not_broken as f64
        } else {
            0.0
        }
    );
    if let Some(out) = &a.out {
        std::fs::write(out, csv).map_err(|e| CliError::Output {
            path: out.clone(),
            message: format!("cannot write: {e}"),
        })?;
    }
    Ok(n("panicked") == 0 && n("silent") == 0)
}

fn csv_field(s: &str) -> String {
    if s.contains(',') || s.contains('"') {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}
