//! `shearcell demo`: the embedded small campaign run end to end, analysed, and its summary.

use std::path::PathBuf;

use shearcell_campaign::{self as campaign, layout::Layout, Campaign};

use crate::exit::Outcome;

// The embedded default: a small campaign run end to end, and its summary.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The output folder.
    #[arg(long, value_name = "DIR", default_value = "out/demo")]
    out: PathBuf,
    /// Tasks run at once (default: the number of cores).
    #[arg(long)]
    jobs: Option<usize>,
}

pub(crate) fn run(args: Args) -> Outcome {
    let out = args.out.as_path();
    let campaign_file = campaign::demo::write_inputs(out)?;
    eprintln!(
        "demo: the campaign {} (rerun to resume)",
        campaign_file.display()
    );
    let c = Campaign::load(&campaign_file)?;
    let manifest = super::campaign::run_here(&c, &Layout::new(out), args.jobs, false)?;
    let runs = [out.join("training"), out.join("runs")];
    eprintln!(
        "{}: analysing {} runs",
        out.display(),
        manifest.trajectories.len() + manifest.measurements.len()
    );
    let analysis_dir = out.join("analysis");
    // The demo's own analysis folder: replaced on every rerun, as its summary is.
    let analysis = super::analyze::analyze(&runs, &analysis_dir, false, None, true)?;
    say!(
        "\n{}",
        shearcell_analysis::report::laws_summary(&analysis).trim_end()
    );
    say!(
        "  figures: {}, {}",
        analysis_dir.join("x_n.png").display(),
        analysis_dir.join("scaling.png").display()
    );
    say!(
        "  (the demo's 100 disks and 3 trajectories a μ show the pipeline; the laws are decided at the paper's\n   size by campaigns/paper-mu0.1, 4000 disks and 12 trajectories, still running: docs/campaigns.md)"
    );
    Ok(())
}
