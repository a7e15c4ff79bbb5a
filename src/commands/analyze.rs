//! `shearcell analyze`: recorded runs (lab or simulation) through the pipeline, into
//! results.json, the tables and the figures, with the table (or the JSON) printed.

use std::path::{Path, PathBuf};

use shearcell_daq::DaqError;

use crate::exit::{Failure, Outcome};

// Analyse recorded runs.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Logs, or folders searched for logs (a campaign's output).
    #[arg(required = true, value_name = "RUN.mcap")]
    runs: Vec<PathBuf>,
    /// Where results.json and the CSV tables go.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Print results.json on standard output instead of the tables.
    #[arg(long)]
    json: bool,
    /// The averaging window of ⟨δ⟩ and S(f), s after shear start (default: each run's
    /// protocol's), e.g. 6.4,22.4.
    #[arg(long, value_name = "T0,T1", value_parser = parse_window)]
    window: Option<[f64; 2]>,
    /// Replace an earlier analysis in DIR (its results.json and tables).
    #[arg(long)]
    force: bool,
}

pub(crate) fn run(args: Args) -> Outcome {
    analyze(&args.runs, &args.out, args.json, args.window, args.force).map(|_| ())
}

/// Analyse the logs under `paths` into `out`; print the table (or the JSON); the analysis.
pub(crate) fn analyze(
    paths: &[PathBuf],
    out: &Path,
    json: bool,
    window: Option<[f64; 2]>,
    force: bool,
) -> Outcome<shearcell_analysis::Analysis> {
    // An earlier analysis in `out` is replaced only with --force, as any output.
    let inputs: Vec<&Path> = paths.iter().map(PathBuf::as_path).collect();
    shearcell_daq::output::check_output(&out.join("results.json"), &inputs, force)?;
    let shearcell_analysis::Analyzed {
        analysis,
        runs,
        truncated,
    } = shearcell_analysis::analyze_logs(paths, window)?;
    for (log, why) in &truncated {
        eprintln!(
            "warning: {}: {why}; analysed as far as it goes",
            log.display()
        );
    }
    let mut files =
        shearcell_analysis::report::write_files(&analysis, &runs, out).map_err(|source| {
            DaqError::Io {
                path: out.display().to_string(),
                source,
            }
        })?;
    let plots = shearcell_analysis::plot::write_plots(&analysis, &runs, out);
    if json {
        say!("{}", serde_json::to_string_pretty(&analysis)?);
    } else {
        say!(
            "{}",
            shearcell_analysis::report::table(&analysis).trim_end()
        );
    }
    // The numbers are written even when the plots cannot be: report that last.
    let plot_error = match plots {
        Ok(p) => {
            files.extend(p);
            None
        }
        Err(e) => Some(e),
    };
    eprintln!(
        "wrote {}",
        files
            .iter()
            .map(|f| f.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    match plot_error {
        Some(e) => Err(Failure::runtime(format!("{}: plots: {e}", out.display()))),
        None => Ok(analysis),
    }
}

/// `--window T0,T1`: the shear's averaging window in seconds.
fn parse_window(text: &str) -> Result<[f64; 2], String> {
    let bad = || format!("expected T0,T1 in seconds with 0 ≤ T0 < T1, got {text:?}");
    let (a, b) = text.split_once(',').ok_or_else(bad)?;
    let (a, b): (f64, f64) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if a.is_finite() && b.is_finite() && 0.0 <= a && a < b {
        Ok([a, b])
    } else {
        Err(bad())
    }
}
