//! `shearcell study accuracy` and `shearcell study convergence`: the digital twin's studies,
//! their tables printed and their files listed.

use std::path::PathBuf;

use crate::exit::{Context, Failure, Outcome};

#[derive(clap::Subcommand)]
pub(crate) enum Command {
    /// What accuracy costs in time: dt, the equilibrium tolerance, the skin and the number of
    /// disks against the error on restitution, Φ_1(P_max), ⟨δ⟩ and D; a table (DIR/accuracy.md,
    /// .csv) and plots of error against wall time with the Pareto front (resumable).
    Accuracy {
        /// The output folder.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// A small study that runs in a minute (20 + 20 disks, two settings a knob).
        #[arg(long)]
        quick: bool,
        /// Runs at once (default 1; each run is timed on its own thread's CPU clock).
        #[arg(long, default_value_t = 1)]
        jobs: usize,
    },
    /// How the paper's estimates (C, the X_n exponent, the collapse's amplitude and exponent)
    /// move with system size and with the number of training cycles, extrapolated to 4000
    /// disks, with bootstrap intervals: DIR/convergence.md, .csv, .json
    /// (campaigns/convergence/).
    Convergence {
        /// Each size's campaign folder (`campaign --out`), as DISKS=DIR; at least two sizes
        /// for the extrapolation.
        #[arg(required = true, value_name = "DISKS=DIR")]
        campaigns: Vec<shearcell_study::convergence::Input>,
        /// The output folder.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Bootstrap resamples.
        #[arg(long, default_value_t = 1000)]
        resamples: usize,
    },
}

pub(crate) fn run(command: Command) -> Outcome {
    match command {
        Command::Accuracy { out, quick, jobs } => {
            let study = shearcell_study::accuracy::run(
                &out,
                shearcell_study::accuracy::StudyOptions { quick, jobs },
            )
            .context("study accuracy")?;
            let table = std::fs::read_to_string(out.join("accuracy.md")).unwrap_or_default();
            say!("{table}");
            for f in &study.files {
                say!("wrote {}", f.display());
            }
        }
        Command::Convergence {
            campaigns,
            out,
            resamples,
        } => {
            if resamples < 2 {
                return Err(Failure::usage(format!(
                    "--resamples {resamples}: at least 2"
                )));
            }
            let options = shearcell_analysis::bootstrap::Options {
                resamples,
                ..Default::default()
            };
            let report = shearcell_study::convergence::run(&campaigns, &out, options)
                .context("study convergence")?;
            say!(
                "{}",
                shearcell_study::convergence::markdown(&report.convergence, &campaigns).trim_end()
            );
            for f in &report.files {
                eprintln!("wrote {}", f.display());
            }
        }
    }
    Ok(())
}
