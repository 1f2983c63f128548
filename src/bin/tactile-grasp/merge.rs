//! `tactile-grasp merge DIRS... --out DIR`: combine the folders of a sharded study.

use crate::error::CliError;
use std::path::PathBuf;

/// The flags of `merge`.
#[derive(clap::Args)]
pub struct Args {
    /// The shard folders.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Output folder (must not hold a study yet).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(a: Args) -> Result<bool, CliError> {
    let s = tactile_grasp::montecarlo::merge(&a.dirs, &a.out)?;
    print!("{}", tactile_grasp::montecarlo::table(&s));
    println!("merged {} folders into {}", a.dirs.len(), a.out.display());
    Ok(true)
}
