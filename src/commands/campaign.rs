//! `shearcell campaign`: a campaign run here (resumable, with a progress bar), one task of it,
//! its Slurm scripts, or its manifest.

use std::path::{Path, PathBuf};

use shearcell_campaign::{self as campaign, layout::Layout, schedule, Campaign};
use shearcell_daq::DaqError;

use crate::exit::Outcome;

// Run a simulation campaign.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The campaign (TOML).
    file: PathBuf,
    /// The output folder (resumable: finished runs in it are skipped).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Tasks run at once (default: the number of cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Write Slurm job-array scripts under DIR/slurm/ instead of running.
    #[arg(long)]
    slurm: bool,
    /// An extra #SBATCH option of the Slurm scripts (repeatable), e.g. --partition=short.
    #[arg(long, value_name = "OPTION", requires = "slurm")]
    sbatch_option: Vec<String>,
    /// A cost file of `shearcell bench campaign --out`: the Slurm scripts' --time and --mem
    /// (2× the measured cost) come from it. Default: the campaign file's [slurm] cost.
    #[arg(long, value_name = "COST.toml", requires = "slurm")]
    cost: Option<PathBuf>,
    /// Run only this task, train:K or measure:K (what a Slurm array task does).
    #[arg(long, value_name = "TASK", conflicts_with = "slurm")]
    task: Option<schedule::Task>,
    /// Run nothing: write the manifest of what is done, and fail naming the tasks that are
    /// not (what the Slurm collect job does).
    #[arg(long, conflicts_with_all = ["slurm", "task"])]
    manifest_only: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

pub(crate) fn run(args: Args) -> Outcome {
    let c = Campaign::load(&args.file)?;
    let layout = Layout::new(&args.out);
    let out = args.out.as_path();
    if args.manifest_only {
        manifest_only(&c, &layout, out, args.quiet)?;
    } else if args.slurm {
        slurm(&c, &layout, out, &args.sbatch_option, args.cost.as_deref())?;
    } else if let Some(task) = args.task {
        one_task(&c, &layout, out, task, args.quiet)?;
    } else {
        run_here(&c, &layout, args.jobs, args.quiet)?;
    }
    Ok(())
}

/// `--manifest-only`: the manifest of what is done; an error naming what is not.
fn manifest_only(c: &Campaign, layout: &Layout, out: &Path, quiet: bool) -> Outcome {
    let (_, missing) = schedule::collect(c, layout)?;
    let total = c.trajectories.len() + c.measurements.len();
    if !missing.is_empty() {
        const SHOWN: usize = 20;
        let mut named: Vec<String> = missing.iter().take(SHOWN).map(|t| t.to_string()).collect();
        if missing.len() > SHOWN {
            named.push(format!("and {} more", missing.len() - SHOWN));
        }
        return Err(DaqError::Incomplete {
            path: out.display().to_string(),
            message: format!(
                "manifest written; {} of {total} tasks are not done: {}. Resubmit them (bash {} \
                 skips what is done; a killed training resumes from its checkpoint)",
                missing.len(),
                named.join(", "),
                out.join("slurm").join("submit.sh").display()
            ),
        }
        .into());
    }
    if !quiet {
        eprintln!(
            "{}: every task done; manifest {}",
            out.display(),
            layout.manifest().display()
        );
    }
    Ok(())
}

/// `--slurm`: the job-array scripts, and how to submit them.
fn slurm(
    c: &Campaign,
    layout: &Layout,
    out: &Path,
    sbatch_options: &[String],
    cost: Option<&Path>,
) -> Outcome {
    let binary = std::env::current_exe()?;
    let s = campaign::slurm::write_scripts(c, layout, &binary, sbatch_options, cost)?;
    for w in &s.warnings {
        eprintln!("warning: {w}");
    }
    if let Some(l) = &s.limits {
        say!(
            "limits from {}: training --time={}, measurement --time={}, --mem={}M ({}× the measured cost)",
            l.source.display(),
            campaign::cost::slurm_time(l.training_minutes),
            campaign::cost::slurm_time(l.measurement_minutes),
            l.mem_mib,
            campaign::cost::SLURM_MARGIN
        );
    }
    say!(
        "wrote {}: {} training tasks, then {} measurement tasks; submit with: bash {}",
        s.submit.parent().unwrap_or(out).display(),
        s.train_tasks,
        s.measure_tasks,
        s.submit.display()
    );
    Ok(())
}

/// `--task`: one task, as a Slurm array task runs it.
fn one_task(
    c: &Campaign,
    layout: &Layout,
    out: &Path,
    task: schedule::Task,
    quiet: bool,
) -> Outcome {
    let start = schedule::run_one(c, layout, task)?;
    if !quiet {
        use campaign::task::Start;
        let how = match start {
            None => "already done".to_string(),
            Some(Start::Fresh) => "done".to_string(),
            Some(Start::Resumed { after_cycles }) => {
                format!("done, resumed from its checkpoint after {after_cycles} cycles")
            }
            Some(Start::Restarted { why }) => {
                format!("done, from the start: its checkpoint was not usable ({why})")
            }
        };
        eprintln!("{} {task}: {how}", out.display());
    }
    Ok(())
}

/// Every task not yet done, `jobs` at once, with a progress bar; the manifest.
pub(crate) fn run_here(
    c: &Campaign,
    layout: &Layout,
    jobs: Option<usize>,
    quiet: bool,
) -> Outcome<schedule::Manifest> {
    let jobs = super::default_jobs(jobs);
    let total = c.trajectories.len() + c.measurements.len();
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(total as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} tasks ({msg}), elapsed {elapsed}, ETA {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message(format!("{jobs} at once"));
    let started = std::time::Instant::now();
    let result = schedule::run_all(c, layout, jobs, &|p: schedule::Progress| {
        if p.done == p.skipped && p.skipped > 0 {
            bar.set_message(format!("{} done before, {jobs} at once", p.skipped));
            // The ETA counts only this run's tasks.
            bar.reset_eta();
        }
        bar.set_position(p.done as u64);
    });
    bar.finish_and_clear();
    let manifest = result?;
    eprintln!(
        "{}: {} training trajectories and {} measurements done in {:.1} s; manifest {}",
        layout.dir.display(),
        manifest.trajectories.len(),
        manifest.measurements.len(),
        started.elapsed().as_secs_f64(),
        layout.manifest().display()
    );
    Ok(manifest)
}
