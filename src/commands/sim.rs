//! `shearcell sim`: one scene on the DEM engine, with a progress bar, its log and CSV.

use std::path::PathBuf;

use shearcell_daq::simulated::scene_run;

use crate::exit::{Failure, Outcome};

// Run one scene on the DEM engine.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The scene (TOML).
    scene: PathBuf,
    /// Write the observables as DIR/observables.csv.
    #[arg(long, value_name = "DIR")]
    csv: Option<PathBuf>,
    /// Record the run as an MCAP log (docs/log-format.md).
    #[arg(long, value_name = "RUN.mcap")]
    out: Option<PathBuf>,
    /// Replace an existing --out log or observables.csv.
    #[arg(long)]
    force: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

pub(crate) fn run(args: Args) -> Outcome {
    let path = &args.scene;
    let bar = progress_bar(args.quiet);
    let outputs = scene_run::Outputs {
        log: args.out.as_deref(),
        csv_dir: args.csv.as_deref(),
        force: args.force,
    };
    let result = scene_run::run_scene(path, outputs, &mut |t, duration| {
        bar.set_message(format!("{duration}"));
        bar.set_position((t / duration.max(f64::MIN_POSITIVE) * 1000.0) as u64);
    });
    bar.finish_and_clear();
    match result {
        Ok(run) => {
            for file in &run.written.files {
                eprintln!("wrote {file}");
            }
            say!("{}", run.summary);
            Ok(())
        }
        Err(failure) => {
            for file in &failure.written.files {
                eprintln!("wrote {file}");
            }
            // The run's own failure is the error; the sinks' are printed, not lost.
            let mut errors = failure.errors.into_iter();
            let first = errors.next().map_or_else(
                || Failure::runtime(format!("{}: failed", path.display())),
                Failure::from,
            );
            for other in errors {
                eprintln!("error: {other:#}");
            }
            Err(if failure.started {
                first.context(format!("running {}", path.display()))
            } else {
                first
            })
        }
    }
}

/// The run's progress in simulated time, on standard error.
fn progress_bar(quiet: bool) -> indicatif::ProgressBar {
    if quiet {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(1000);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {percent:>3}% of t = {msg}, elapsed {elapsed}, ETA {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}
