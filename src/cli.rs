//! The `shearcell` command line as clap reads it: the commands and what each is for
//! (DESIGN.md's command-line contract). Each command's arguments are in its module under
//! `commands/`.

use clap::{Parser, Subcommand};

use crate::commands;

#[derive(Parser)]
#[command(
    name = "shearcell",
    version,
    about = "Granular shear-cell station and its digital twin"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// Validate a scene file without running it.
    Check(commands::check::Args),
    /// Run one scene on the DEM engine.
    Sim(commands::sim::Args),
    /// Run a protocol on a rig and record it.
    Run(commands::run::Args),
    /// Serve the simulated rig on a pseudo-terminal, speaking the rig protocol, until stopped:
    /// `shearcell run --rig serial --port PATH ...` drives it.
    Simrig(commands::simrig::Args),
    /// Run a simulation campaign: realizations × n × γ̇ × μ × P_w on the DEM rig.
    Campaign(commands::campaign::Args),
    /// The embedded default: a small campaign run end to end, and its summary.
    Demo(commands::demo::Args),
    /// Analyse recorded runs (lab or simulation): Φ_n, X_n, C, ⟨δ⟩, S(f), D_n, A and the fits.
    Analyze(commands::analyze::Args),
    /// Play a recorded log (or one still being written) through the terminal dashboard.
    Replay(commands::replay::Args),
    /// Write a valid, indexed log from a truncated one.
    Recover(commands::recover::Args),
    /// Print one topic of a log as CSV or JSON lines.
    Export(commands::export::Args),
    /// Studies of the digital twin.
    #[command(subcommand)]
    Study(commands::study::Command),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(commands::bench::Command),
}
