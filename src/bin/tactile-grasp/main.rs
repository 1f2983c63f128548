//! The `tactile-grasp` command line: one module per subcommand, each with its own `Args`.
//!
//! Exit codes: 0 the run met its expectations, 1 it did not, 2 bad input (a file, a flag or
//! a value), 3 a run failed (the engine or the file system), 130 interrupted.

mod bench;
mod check;
mod compare;
mod error;
mod flags;
mod hand;
mod hold;
mod interrupt;
mod merge;
mod montecarlo;
mod replay;
mod scenario;
mod validate;

use clap::{Parser, Subcommand};
use error::CliError;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "tactile-grasp",
    version,
    about = "Headless testbed for tactile-aware grasp refinement of multi-finger hands"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario: print a summary, write the run directory, exit 0 when its
    /// expectations hold, 1 when they do not, 2 on bad input, 3 when the run fails.
    ///
    /// A bare file name not found in the current directory is looked up in scenarios/.
    /// Ctrl-C stops the run, writes what it has (summary.json marked "incomplete") and
    /// exits 130.
    ///
    /// Examples:
    ///   tactile-grasp scenario slip.toml
    ///   tactile-grasp scenario scenarios/slip.toml --controller open-loop --out runs/ol
    #[command(verbatim_doc_comment)]
    Scenario(scenario::Args),
    /// Run every scenario (in parallel), print a pass/fail table, optionally write JUnit XML.
    ///
    /// Exit 0 when every scenario passes, 1 when one fails, 2 when one is bad input (all
    /// files are validated before anything runs), 3 when one could not run.
    ///
    /// Examples:
    ///   tactile-grasp check scenarios/
    ///   tactile-grasp check scenarios/slip.toml scenarios/push.toml --junit check.xml
    #[command(verbatim_doc_comment)]
    Check(check::Args),
    /// Run a Monte Carlo study: a scenario with a [montecarlo] table, N trials, each drawn
    /// once and run under every controller (paired). Writes study.json, trials.jsonl (one
    /// line per finished trial, flushed), summary.json, curves.csv, curve_<param>.png and
    /// timing.json into the output folder and prints a table.
    ///
    /// Trial i's draw is a pure function of (--seed, i): the records do not depend on
    /// --jobs, on resuming or on sharding. Ctrl-C stops cleanly (the running trials finish
    /// and are kept; a second Ctrl-C exits at once); --resume runs the rest. Exit 0 when
    /// every trial ran, 130 when interrupted, 2 on bad input.
    ///
    /// Examples:
    ///   tactile-grasp montecarlo scenarios/montecarlo/payload_slip.toml --trials 200
    ///   tactile-grasp montecarlo payload_slip.toml --trials 50 --controllers open-loop,qp --jobs 2
    ///   tactile-grasp montecarlo payload_slip.toml --trials 1000 --shard 3/8 --out runs/mc/shard3
    ///   tactile-grasp montecarlo payload_slip.toml --out runs/mc/payload_slip --resume
    #[command(verbatim_doc_comment)]
    Montecarlo(montecarlo::Args),
    /// Combine the folders of a sharded study into one: the same trials.jsonl, statistics
    /// and curves as one unsharded run.
    ///
    /// Example:
    ///   tactile-grasp merge runs/mc/shard* --out runs/mc/all
    #[command(verbatim_doc_comment)]
    Merge(merge::Args),
    /// Time every stage of the loop on the committed fixtures, in one run: physics steps of
    /// the three held-object worlds, sensing (synthesis + sensor model + estimation) at 64,
    /// 256 and 1024 taxels per pad, the QP tick, the closed-loop step, and the default
    /// scenario end to end; then how the cost scales with taxels, pads, mesh triangles and
    /// Monte Carlo threads. Prints medians and the ratios taken within the run.
    ///
    /// Single-threaded except the Monte Carlo line. The machine's load shows in the
    /// figures: compare ratios within one run. Criterion benches of the same stages:
    /// `cargo bench`.
    ///
    /// Examples:
    ///   tactile-grasp bench
    ///   tactile-grasp bench --quick --no-scaling
    #[command(verbatim_doc_comment)]
    Bench(bench::Args),
    /// Check a scenario file and every asset it names, without running it; prints the
    /// loaders' warnings.
    ///
    /// Example:
    ///   tactile-grasp validate scenarios/slip.toml
    #[command(verbatim_doc_comment)]
    Validate(validate::Args),
    /// Close a hand on an object on the table, remove the table, and hold the object.
    ///
    /// A built-in scenario run open loop. Passes (exit 0) when the object drops at most
    /// 2 mm after a 0.5 s settle, no joint exceeds its limit by more than 0.02 rad and
    /// nothing diverges.
    ///
    /// Examples:
    ///   tactile-grasp hold
    ///   tactile-grasp hold --mass 0.3 --friction 0.5
    ///   tactile-grasp hold --setup allegro-sphere
    #[command(verbatim_doc_comment)]
    Hold(hold::Args),
    /// Compare controllers on one payload-step trial of the four-finger hand and the cube.
    ///
    /// The built-in four-finger-cube scenario: the hand closes on the 100 g cube, the
    /// table goes, and at t = 0.2 s a payload is added. Prints, per controller: held or
    /// not, the largest slip of the cube in the palm frame, the controller's statuses and
    /// its time per control tick.
    ///
    /// Examples:
    ///   tactile-grasp compare
    ///   tactile-grasp compare --payload 0.15 --controllers open-loop,qp
    #[command(verbatim_doc_comment)]
    Compare(compare::Args),
    /// Set up and check a hand: `hand check HAND.toml` reports its pads and warnings.
    Hand(hand::Args),
}

fn main() -> ExitCode {
    // Die quietly on a closed pipe (`... | head`), like other command-line tools, instead of
    // panicking inside println!.
    #[cfg(unix)]
    // SAFETY: resetting a signal disposition to its default at start-up, before any
    // threads exist.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // A panic inside the physics engine is caught and reported as a divergence: no
    // backtrace on the terminal.
    tactile_grasp::probe::quiet_caught_panics();
    let result = match Cli::parse().command {
        Command::Scenario(a) => scenario::run(a),
        Command::Check(a) => check::run(a),
        Command::Montecarlo(a) => montecarlo::run(a),
        Command::Merge(a) => merge::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Validate(a) => validate::run(a),
        Command::Hold(a) => hold::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Hand(a) => hand::run(a),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            if !matches!(e, CliError::Interrupted) {
                eprintln!("error: {e}");
            }
            ExitCode::from(e.exit_code())
        }
    }
}
