//! The `shearcell` command line. Parses arguments and calls into the crates; no logic of its own.
//! Exit status: 0 success, 1 runtime failure, 2 bad input or usage.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;

mod cli;
use cli::{BenchCommand, Cli, Command, ExportFormat, KernelChoice, RigKind, StudyCommand};
use std::io::Write;

use shearcell_daq::campaign::{self, layout::Layout, schedule, Campaign};
use shearcell_daq::run::{protocol, session};
use shearcell_daq::simulated::scene_run;
use shearcell_daq::DaqError;
use shearcell_format::LogError;
use shearcell_format::{export, read_log};
use shearcell_sim::contact::ContactKernel;
use shearcell_sim::{bench_scene, SimError};
use shearcell_study::StudyError;

/// `println!` for the commands' results, except that a reader who stopped reading (`| head`)
/// is not an error: the rest of the output is dropped and the command finishes its work (a
/// campaign or a recording keeps going and keeps what it writes). `println!` panics there.
macro_rules! say {
    ($($arg:tt)*) => {
        print_line(format_args!($($arg)*))
    };
}

/// Set when standard output failed other than by its reader leaving (a full disk): the command
/// then exits 1 once its files are written, since results it was to print were lost.
static STDOUT_FAILED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Write one line of results to standard output (see [`say!`]); other write errors are
/// reported once on standard error. A reader that stopped reading (`| head`) is not an error;
/// any other failure makes the exit status 1 ([`STDOUT_FAILED`]).
fn print_line(line: std::fmt::Arguments<'_>) {
    use std::sync::atomic::{AtomicBool, Ordering};
    static GONE: AtomicBool = AtomicBool::new(false);
    if GONE.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(line).and_then(|()| out.write_all(b"\n")) {
        GONE.store(true, Ordering::Relaxed);
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            STDOUT_FAILED.store(true, Ordering::Relaxed);
            eprintln!("warning: standard output: {e}; the rest of the results are not printed");
        }
    }
}

/// An error and the exit status it maps to.
struct Failure {
    error: anyhow::Error,
    code: u8,
}

/// A command line that parses but does not make sense (exit status 2).
#[derive(Debug)]
struct UsageError(String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

impl From<anyhow::Error> for Failure {
    fn from(error: anyhow::Error) -> Self {
        // A study reads only its output folder from the user: its other errors, a DAQ error
        // among them, are failures while running (exit 1), not the user's input.
        let bad_input = error.downcast_ref::<UsageError>().is_some()
            || error
                .downcast_ref::<SimError>()
                .is_some_and(SimError::is_bad_input)
            || error
                .downcast_ref::<DaqError>()
                .is_some_and(DaqError::is_bad_input)
            || error
                .downcast_ref::<LogError>()
                .is_some_and(LogError::is_bad_input)
            || error
                .downcast_ref::<shearcell_analysis::LoadError>()
                .is_some_and(shearcell_analysis::LoadError::is_bad_input)
            || error
                .downcast_ref::<StudyError>()
                .is_some_and(StudyError::is_bad_input);
        Failure {
            error,
            code: if bad_input { 2 } else { 1 },
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(()) if STDOUT_FAILED.load(std::sync::atomic::Ordering::Relaxed) => {
            eprintln!("error: standard output could not be written: results were lost");
            ExitCode::from(1)
        }
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {:#}", f.error);
            ExitCode::from(f.code)
        }
    }
}

fn run(command: Command) -> Result<(), Failure> {
    let result = match command {
        Command::Check { file } => check(&file),
        Command::Sim {
            scene,
            csv,
            out,
            force,
            quiet,
        } => sim(&scene, csv.as_deref(), out.as_deref(), force, quiet),
        Command::Run {
            rig,
            scene,
            config,
            port,
            protocol,
            out,
            force,
            dashboard,
        } => run_protocol(
            &RigArgs {
                kind: rig,
                scene: scene.as_deref(),
                config: config.as_deref(),
                port: port.as_deref(),
            },
            &protocol,
            &out,
            force,
            dashboard,
        ),
        Command::Simrig {
            scene,
            link,
            per_device,
            faults,
            pace,
            until,
        } => simrig(
            &scene,
            &link,
            per_device,
            faults.as_deref().unwrap_or(""),
            pace,
            until,
        ),
        Command::Campaign {
            file,
            out,
            jobs,
            slurm,
            sbatch_option,
            cost,
            task,
            manifest_only,
            quiet,
        } => run_campaign(
            &file,
            &out,
            jobs,
            slurm.then_some(SlurmArgs {
                sbatch_options: &sbatch_option,
                cost: cost.as_deref(),
            }),
            task,
            manifest_only,
            quiet,
        )
        .map(|_| ()),
        Command::Demo { out, jobs } => demo(&out, jobs),
        Command::Analyze {
            runs,
            out,
            json,
            window,
            force,
        } => analyze(&runs, &out, json, window, force).map(|_| ()),
        Command::Replay { file, speed } => replay(&file, speed),
        Command::Recover {
            broken,
            fixed,
            force,
        } => recover(&broken, &fixed, force),
        Command::Export {
            file,
            topic,
            format,
        } => export(&file, &topic, format),
        Command::Study {
            what: StudyCommand::Accuracy { out, quick, jobs },
        } => study_accuracy(&out, quick, jobs),
        Command::Study {
            what:
                StudyCommand::Convergence {
                    campaigns,
                    out,
                    resamples,
                },
        } => study_convergence(&campaigns, &out, resamples),
        Command::Bench {
            what:
                BenchCommand::Campaign {
                    file,
                    training_steps,
                    time_units,
                    shear_fraction,
                    out,
                },
        } => bench_campaign(
            &file,
            campaign::bench::BenchOptions {
                training_steps,
                time_units,
                shear_fraction,
            },
            out.as_deref(),
        ),
        Command::Bench {
            what:
                BenchCommand::Step {
                    threads,
                    steps,
                    segments,
                    grains_per_species,
                    cache,
                    kernel,
                    speedup,
                },
        } => bench_step(
            threads,
            steps,
            segments,
            grains_per_species,
            cache.as_deref(),
            kernel,
            speedup,
        ),
    };
    result.map_err(Failure::from)
}

fn check(file: &Path) -> anyhow::Result<()> {
    let checked = shearcell_daq::inspect::check_file(file)?;
    say!("{}: ok — {checked}", file.display());
    Ok(())
}

fn sim(
    path: &Path,
    csv: Option<&Path>,
    out: Option<&Path>,
    force: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    let bar = progress_bar(quiet);
    let outputs = scene_run::Outputs {
        log: out,
        csv_dir: csv,
        force,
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
                || anyhow::anyhow!("{}: failed", path.display()),
                anyhow::Error::from,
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

/// Which rig `run` drives, as the command line says.
struct RigArgs<'a> {
    kind: RigKind,
    scene: Option<&'a Path>,
    config: Option<&'a Path>,
    port: Option<&'a str>,
}

impl<'a> RigArgs<'a> {
    /// The rig, or which arguments do not go together.
    fn choice(&self) -> Result<session::RigChoice<'a>, UsageError> {
        let usage = |m: &str| Err(UsageError(m.to_string()));
        match self.kind {
            RigKind::Sim => match self.scene {
                _ if self.config.is_some() || self.port.is_some() => {
                    usage("--config and --port are for --rig serial")
                }
                Some(scene) => Ok(session::RigChoice::Sim { scene }),
                None => usage("--rig sim needs --scene SCENE.toml"),
            },
            RigKind::Serial => match (self.scene, self.config, self.port) {
                (Some(_), _, _) => usage(
                    "--scene is for --rig sim; the serial rig's scene is served by `shearcell simrig`",
                ),
                (None, None, None) => usage("--rig serial needs --config rig.toml or --port PATH"),
                (None, config, port) => Ok(session::RigChoice::Serial { config, port }),
            },
        }
    }
}

fn run_protocol(
    rig: &RigArgs<'_>,
    protocol_file: &Path,
    out: &Path,
    force: bool,
    dashboard: bool,
) -> anyhow::Result<()> {
    let choice = rig.choice()?;
    if dashboard {
        shearcell_replay::require_terminal()
            .map_err(|e| UsageError(format!("--dashboard: {e}; nothing was started")))?;
    }
    let mut session = session::Session::open(choice, protocol_file, out, force)?;
    for warning in &session.info.warnings {
        eprintln!("warning: {warning}");
    }
    let live = dashboard.then(|| {
        let info = &session.info;
        let (tap, live) = shearcell_replay::live::Live::start(shearcell_replay::live::LiveMeta {
            source: info.out.display().to_string(),
            cycles: Some(info.cycles),
            shear_duration_s: Some(info.shear_duration_s),
            phi: info.phi,
        });
        session.set_tap(tap);
        live
    });
    let finished = session.run();
    // The dashboard says the run is over and waits for q.
    if let Some(live) = live {
        live.wait().map_err(|e| anyhow::anyhow!("dashboard: {e}"))?;
    }
    if let Some(line) = &finished.link_summary {
        eprintln!("{line}");
    }
    let report = finished.report()?;
    for warning in &report.warnings {
        eprintln!("warning: {warning}");
    }
    say!("{}", report.line);
    Ok(())
}

fn simrig(
    scene_file: &Path,
    link: &Path,
    per_device: bool,
    faults: &str,
    pace: f64,
    until_s: Option<f64>,
) -> anyhow::Result<()> {
    use shearcell_daq::serial::simrig;
    let faults = simrig::parse_faults(faults).map_err(|e| UsageError(format!("--faults: {e}")))?;
    if !(pace.is_finite() && pace >= 0.0) {
        return Err(UsageError(format!("--pace {pace}: expected a number ≥ 0")).into());
    }
    let cell = shearcell_daq::simulated::cell::load(scene_file)?;
    // Announced to the station (`describe`), which compares it with rig.toml's [sample]; the
    // kinematic rig simulates no pack and announces none.
    let sample = cell
        .scene()
        .map(shearcell_daq::serial::config::SampleConfig::of_scene);
    let rig = shearcell_daq::simulated::for_cell(cell, protocol::Sampling::default(), None)?;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    // Ctrl-C (or SIGTERM from a test) ends serving; the link is removed on the way out.
    let _ = ctrlc_flag(flag);
    let links = simrig::plan_links(link, per_device)?;
    if per_device {
        eprintln!(
            "simrig: serving {} on one port per device (pace {pace}); rig.toml:\n{}",
            scene_file.display(),
            simrig::rig_toml_link(&links)
        );
    } else {
        eprintln!(
            "simrig: serving {} on {} (pace {pace}); try: shearcell run --rig serial --port {} --protocol P.toml --out RUN.mcap",
            scene_file.display(),
            link.display(),
            link.display()
        );
    }
    let summary = simrig::serve_links(
        rig,
        &links,
        simrig::ServeOptions {
            pace,
            faults,
            stop,
            until_s,
            sample,
        },
    )?;
    eprintln!(
        "simrig: {} handshakes, {} commands ({} e-stop or stop commands), {} motion stops, {} watchdog trips, {} frames, {} received frames dropped (receive queue full), {:.3} s of rig time",
        summary.handshakes,
        summary.commands,
        summary.stop_commands,
        summary.motion_stops,
        summary.watchdog_trips,
        summary.frames,
        summary.received_dropped,
        summary.end_t_s
    );
    Ok(())
}

fn study_accuracy(out: &Path, quick: bool, jobs: usize) -> anyhow::Result<()> {
    let study = shearcell_study::accuracy::run(
        out,
        shearcell_study::accuracy::StudyOptions { quick, jobs },
    )
    .map_err(|e| anyhow::Error::from(e).context("study accuracy"))?;
    let table = std::fs::read_to_string(out.join("accuracy.md")).unwrap_or_default();
    say!("{table}");
    for f in &study.files {
        say!("wrote {}", f.display());
    }
    Ok(())
}

fn study_convergence(
    campaigns: &[shearcell_study::convergence::Input],
    out: &Path,
    resamples: usize,
) -> anyhow::Result<()> {
    if resamples < 2 {
        return Err(UsageError(format!("--resamples {resamples}: at least 2")).into());
    }
    let options = shearcell_analysis::bootstrap::Options {
        resamples,
        ..Default::default()
    };
    let report = shearcell_study::convergence::run(campaigns, out, options)
        .map_err(|e| anyhow::Error::from(e).context("study convergence"))?;
    say!(
        "{}",
        shearcell_study::convergence::markdown(&report.convergence, campaigns).trim_end()
    );
    for f in &report.files {
        eprintln!("wrote {}", f.display());
    }
    Ok(())
}

/// Set `flag` on SIGINT or SIGTERM.
fn ctrlc_flag(flag: std::sync::Arc<std::sync::atomic::AtomicBool>) -> std::io::Result<()> {
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, flag.clone())?;
    }
    Ok(())
}

fn default_jobs(jobs: Option<usize>) -> usize {
    jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// `campaign --slurm`'s arguments.
struct SlurmArgs<'a> {
    sbatch_options: &'a [String],
    cost: Option<&'a Path>,
}

fn run_campaign(
    file: &Path,
    out: &Path,
    jobs: Option<usize>,
    slurm: Option<SlurmArgs<'_>>,
    task: Option<schedule::Task>,
    manifest_only: bool,
    quiet: bool,
) -> anyhow::Result<Option<schedule::Manifest>> {
    let c = Campaign::load(file)?;
    let layout = Layout::new(out);
    if manifest_only {
        let (manifest, missing) = schedule::collect(&c, &layout)?;
        let total = c.trajectories.len() + c.measurements.len();
        if !missing.is_empty() {
            const SHOWN: usize = 20;
            let mut named: Vec<String> =
                missing.iter().take(SHOWN).map(|t| t.to_string()).collect();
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
        return Ok(Some(manifest));
    }
    if let Some(slurm) = slurm {
        let binary = std::env::current_exe()?;
        let s =
            campaign::slurm::write_scripts(&c, &layout, &binary, slurm.sbatch_options, slurm.cost)?;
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
        return Ok(None);
    }
    if let Some(task) = task {
        let start = schedule::run_one(&c, &layout, task)?;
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
        return Ok(None);
    }
    let jobs = default_jobs(jobs);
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
    let result = schedule::run_all(&c, &layout, jobs, &|p: schedule::Progress| {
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
        out.display(),
        manifest.trajectories.len(),
        manifest.measurements.len(),
        started.elapsed().as_secs_f64(),
        layout.manifest().display()
    );
    Ok(Some(manifest))
}

fn demo(out: &Path, jobs: Option<usize>) -> anyhow::Result<()> {
    let campaign_file = campaign::demo::write_inputs(out)?;
    eprintln!(
        "demo: the campaign {} (rerun to resume)",
        campaign_file.display()
    );
    let Some(manifest) = run_campaign(&campaign_file, out, jobs, None, None, false, false)? else {
        return Ok(());
    };
    let runs = [out.join("training"), out.join("runs")];
    eprintln!(
        "{}: analysing {} runs",
        out.display(),
        manifest.trajectories.len() + manifest.measurements.len()
    );
    let analysis_dir = out.join("analysis");
    // The demo's own analysis folder: replaced on every rerun, as its summary is.
    let analysis = analyze(&runs, &analysis_dir, false, None, true)?;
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

fn analyze(
    paths: &[PathBuf],
    out: &Path,
    json: bool,
    window: Option<[f64; 2]>,
    force: bool,
) -> anyhow::Result<shearcell_analysis::Analysis> {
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
        Some(e) => anyhow::bail!("{}: plots: {e}", out.display()),
        None => Ok(analysis),
    }
}

fn replay(file: &Path, speed: f64) -> anyhow::Result<()> {
    if !(speed.is_finite() && speed > 0.0) {
        return Err(UsageError(format!("--speed: expected a number > 0, got {speed}")).into());
    }
    // Read (and refuse a bad log) before the terminal is taken over.
    shearcell_format::read_log(file)?;
    shearcell_replay::require_terminal().map_err(|e| UsageError(e.to_string()))?;
    shearcell_replay::app::replay(file, speed).map_err(|e| anyhow::anyhow!("{e}"))
}

fn recover(broken: &Path, fixed: &Path, force: bool) -> anyhow::Result<()> {
    shearcell_daq::output::check_output(fixed, &[broken], force)?;
    let saved = shearcell_format::recover(broken, fixed)?;
    let of = match saved.claimed {
        Some(total) => total.to_string(),
        None => "an unknown total".to_string(),
    };
    let recovered = saved.log.messages.len();
    if recovered == 0 {
        say!("{}: 0 of {of} messages recovered", broken.display());
    } else {
        say!(
            "{}: {recovered} of {of} messages recovered into {}",
            broken.display(),
            fixed.display()
        );
    }
    for s in &saved.skipped {
        say!("  bytes {}..{} skipped: {}", s.start, s.end, s.why);
    }
    match &saved.log.truncated {
        Some(why) if saved.skipped.is_empty() => say!("  ({why})"),
        _ => {}
    }
    if recovered == 0 {
        anyhow::bail!(
            "{}: no message could be recovered; nothing was written",
            broken.display()
        );
    }
    Ok(())
}

fn export(file: &Path, topic: &str, format: ExportFormat) -> anyhow::Result<()> {
    let log = read_log(file)?;
    if let Some(why) = &log.truncated {
        eprintln!("warning: {}: {why}", file.display());
    }
    let format = match format {
        ExportFormat::Csv => export::Format::Csv,
        ExportFormat::Json => export::Format::Json,
    };
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let written =
        export::export(&log, &file.display().to_string(), topic, format, &mut out).map(|_| ());
    let flushed = written.and_then(|()| {
        out.flush().map_err(|source| LogError::Io {
            path: "<output>".to_string(),
            source,
        })
    });
    match flushed {
        // A reader that stopped early (`| head`) is not a failure.
        Err(LogError::Io { source, .. }) if source.kind() == std::io::ErrorKind::BrokenPipe => {
            Ok(())
        }
        other => Ok(other?),
    }
}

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

fn bench_campaign(
    file: &Path,
    options: campaign::bench::BenchOptions,
    out: Option<&Path>,
) -> anyhow::Result<()> {
    use campaign::cost::CostFile;
    let c = Campaign::load(file)?;
    let work = std::env::temp_dir().join("shearcell-bench-campaign");
    let started = std::time::Instant::now();
    let units = campaign::bench::measure(&c, options, &work, &|what| {
        eprintln!(
            "[{:6.1} s] measuring {what}…",
            started.elapsed().as_secs_f64()
        );
    })?;
    let cost = CostFile::new(&c, units)?;
    let (u, p) = (&cost.units, &cost.projection);
    say!(
        "measured on {} ({} particles, one thread, {} clock, {:.0} s of wall time):",
        cost.machine,
        u.particles,
        u.clock,
        started.elapsed().as_secs_f64()
    );
    let settled = |t: Option<f64>| {
        t.map_or(
            "not settled within the budget: the timeout stands in".to_string(),
            |t| format!("{t:.1} time units"),
        )
    };
    say!(
        "  training: the preparation {} at {:.3} CPU s per time unit; {} steps measured, {} at {:.3} CPU s per time unit",
        settled(u.preparation_time_units),
        u.preparation_cpu_s_per_time_unit,
        u.training_steps_measured,
        settled(u.training_time_units_per_step).replace("units", "units per step"),
        u.training_cpu_s_per_time_unit
    );
    say!(
        "  measurement: {:.3} CPU s per time unit; the compression to P_w {}; {:.2} time units of shear run",
        u.measurement_cpu_s_per_time_unit,
        settled(u.compress_to_working_time_units),
        u.shear_time_units_measured
    );
    say!(
        "  peak resident memory: {:.0} MiB",
        u.peak_rss_bytes as f64 / f64::from(1 << 20)
    );
    say!("projected (assumption: {}):", cost.assumption);
    say!(
        "  a training ({} cycles, {} steps after the preparation): {:.0} CPU s = {:.3} CPU-hours ({:.3} if every step timed out)",
        p.cycles_per_training,
        p.steps_per_training,
        p.training_cpu_s,
        p.training_cpu_s / 3600.0,
        p.training_cpu_s_at_timeouts / 3600.0
    );
    say!(
        "  a measurement ({:.0} time units of shear): {:.0} CPU s = {:.3} CPU-hours",
        p.shear_time_units,
        p.measurement_cpu_s,
        p.measurement_cpu_s / 3600.0
    );
    say!(
        "  the campaign: {} trainings + {} measurements = {:.1} CPU-hours ({:.1} if every training step timed out)",
        p.trainings, p.measurements, p.total_cpu_hours, p.total_cpu_hours_at_timeouts
    );
    if let Some(out) = out {
        cost.save(out)?;
        say!("cost file: {}", out.display());
    }
    // Full precision: a machine reads this line, and a tiny campaign rounds to 0 at 3 places.
    say!("cpu_hours={}", p.total_cpu_hours);
    Ok(())
}

fn bench_step(
    threads: usize,
    steps: u64,
    segments: usize,
    grains_per_species: usize,
    cache: Option<&Path>,
    kernel: KernelChoice,
    speedup: bool,
) -> anyhow::Result<()> {
    if speedup && threads < 2 {
        return Err(UsageError(format!(
            "--speedup compares one thread with --threads N > 1; got --threads {threads}"
        ))
        .into());
    }
    let cache = cache.map_or_else(
        || bench_scene::default_cache(grains_per_species),
        Path::to_path_buf,
    );
    if !cache.exists() {
        eprintln!(
            "settling the peer pack ({} grains; cached at {})…",
            2 * grains_per_species,
            cache.display()
        );
    }
    let mut world = bench_scene::settled_world(grains_per_species, threads, Some(&cache))?;
    match kernel {
        KernelChoice::Fastest => {}
        KernelChoice::Scalar => world.set_contact_kernel(ContactKernel::Scalar),
        KernelChoice::Lanes => world.set_contact_kernel(ContactKernel::Lanes),
        KernelChoice::Lanes4 => world.set_contact_kernel(ContactKernel::Lanes4),
        KernelChoice::Avx512 => world.set_contact_kernel(ContactKernel::Avx512),
    }
    let o = world.observe();
    say!(
        "scene: {} particles ({} grains), contacts {} of {} list entries, Z = {:.3}, KE/grain = {:.3e}, dt = {}, skin = {}, threads = {}, kernel = {:?}",
        world.state().particles.len(),
        world.state().particles.n_grains,
        o.contacts,
        world.neighbor_entries(),
        o.coordination,
        o.kinetic_energy / world.state().particles.n_grains as f64,
        world.dt(),
        world.config().skin,
        threads,
        world.contact_kernel(),
    );
    // The list's build count comes with the cached pack (its settling's builds): count only
    // the timed steps'.
    let builds_before = world.neighbor_builds();
    let timing = bench_scene::time_steps(&mut world, steps, segments)?;
    for (k, ns) in timing.segments_ns_per_particle_step.iter().enumerate() {
        say!("segment {k}: {ns:.2} ns per particle-step");
    }
    let t = world.timers();
    say!(
        "stages (s): grains {:.3}, walls {:.3}, neighbours {:.3} ({} builds), contacts {:.3}",
        t.grains.as_secs_f64(),
        t.walls.as_secs_f64(),
        t.neighbors.as_secs_f64(),
        world.neighbor_builds() - builds_before,
        t.contacts.as_secs_f64(),
    );
    if speedup {
        let stages = bench_scene::thread_speedup(&world, threads, steps, segments)?;
        say!(
            "speed-up on {threads} threads over 1 ({segments} alternated pairs of {steps} steps; \
             median [quartiles] of the pairs; seconds on 1 and on {threads}):"
        );
        for s in stages {
            let [q1, median, q3] = s.speedup;
            say!(
                "  {:<10} {median:.2}x [{q1:.2}, {q3:.2}]  ({:.3} s, {:.3} s)",
                s.stage,
                s.one_thread_s,
                s.threads_s
            );
        }
    }
    say!("ns_per_particle_step={:.3}", timing.ns_per_particle_step);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn code(error: impl Into<anyhow::Error>) -> u8 {
        Failure::from(error.into().context("while testing")).code
    }

    #[test]
    fn runtime_failures_exit_1_and_bad_input_exits_2() {
        let invalid = || DaqError::invalid("p.toml", "training.cycles", "expected at least 1");
        assert_eq!(code(invalid()), 2);
        // A command the rig cannot carry out mid-run is not the user's input.
        let refused = DaqError::Rig {
            message: "a pressure target was set while clamped".to_string(),
        };
        assert_eq!(code(refused), 1);
        let runtime = DaqError::Runtime {
            what: "the serial link's tokio runtime",
            source: std::io::Error::from(std::io::ErrorKind::NotFound),
        };
        assert_eq!(code(runtime), 1);
        // A study's embedded inputs failing are its failure, whatever the DAQ called them; only
        // its output folder is the user's.
        let study = StudyError::Daq {
            run: "dt0.0200".to_string(),
            source: Box::new(invalid()),
        };
        assert_eq!(code(study), 1);
        let folder = StudyError::OutputFolder {
            path: PathBuf::from("out"),
            source: std::io::Error::from(std::io::ErrorKind::AlreadyExists),
        };
        assert_eq!(code(folder), 2);
    }
}
