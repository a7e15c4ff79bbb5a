//! `shearcell check`: validate an input file without running it.

use std::path::PathBuf;

use crate::exit::Outcome;

// Validate a scene file without running it.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The scene (TOML).
    file: PathBuf,
}

pub(crate) fn run(args: Args) -> Outcome {
    let checked = shearcell_campaign::inspect::check_file(&args.file)?;
    say!("{}: ok — {checked}", args.file.display());
    Ok(())
}
