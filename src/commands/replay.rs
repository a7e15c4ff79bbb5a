//! `shearcell replay`: a recorded log (or one still being written) through the dashboard.

use std::path::PathBuf;

use crate::exit::{Failure, Outcome};

// Play a recorded log through the terminal dashboard.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The log.
    file: PathBuf,
    /// Playback speed, × the recording's clock.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
}

pub(crate) fn run(args: Args) -> Outcome {
    let speed = args.speed;
    if !(speed.is_finite() && speed > 0.0) {
        return Err(Failure::usage(format!(
            "--speed: expected a number > 0, got {speed}"
        )));
    }
    // Read (and refuse a bad log) before the terminal is taken over.
    shearcell_format::read_log(&args.file)?;
    shearcell_replay::require_terminal()?;
    shearcell_replay::app::replay(&args.file, speed)?;
    Ok(())
}
