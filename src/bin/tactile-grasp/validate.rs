//! `tactile-grasp validate FILE`: check a scenario and every asset it names without
//! running it, and print the loaders' warnings.

use crate::error::CliError;
use std::path::PathBuf;

/// The flags of `validate`.
#[derive(clap::Args)]
pub struct Args {
    /// The scenario file.
    file: PathBuf,
}

pub fn run(a: Args) -> Result<bool, CliError> {
    use tactile_grasp::scenario::ScenarioError;
    let path = tactile_grasp::scenario::resolve(&a.file);
    let sc = tactile_grasp::scenario::load(&path)?;
    for w in &sc.hand.warnings {
        eprintln!("warning: {w}");
    }
    // Compiling to a trial loads the meshes and resolves every name.
    let located = |e: tactile_grasp::validate::FieldError| -> CliError {
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        ScenarioError::field(&path, &text, e).into()
    };
    sc.spec.setup(&sc.hand).map_err(located)?;
    sc.spec.trial(&sc.hand).map_err(located)?;
    println!("{}: ok", path.display());
    Ok(true)
}
