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
