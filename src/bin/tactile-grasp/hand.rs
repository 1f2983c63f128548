//! `tactile-grasp hand check HAND.toml`: load a hand and report its pads: where each sits on
//! its link, which way it faces, the region it reaches; and the loader's warnings.

use crate::error::CliError;
use std::path::PathBuf;
use tactile_grasp::model::HandModel;

/// The subcommands of `hand`.
#[derive(clap::Subcommand)]
pub enum HandCommand {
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
    }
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
            p.surface_distance * 1e3,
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
