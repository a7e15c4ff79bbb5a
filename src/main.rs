//! The `shearcell` command line. Parses arguments and calls into the crates; no logic of its own.
//! Exit status: 0 success, 1 runtime failure, 2 bad input or usage.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use std::io::Write;

use shearcell_daq::campaign::{self, layout::Layout, schedule, Campaign};
use shearcell_daq::log::{export, read_log};
use shearcell_daq::rig::dem::DemRig;
use shearcell_daq::rig::Rig;
use shearcell_daq::serial::config::RigConfig;
use shearcell_daq::serial::station::SerialRig;
use shearcell_daq::sim_record::CsvSink;
use shearcell_daq::{executor, protocol, sim_record, DaqError};
use shearcell_format::LogError;
use shearcell_sim::{bench_scene, Scene, SimError};

#[derive(Parser)]
#[command(
    name = "shearcell",
    version,
    about = "Granular shear-cell station and its digital twin"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a scene file without running it.
    Check {
        /// The scene (TOML).
        file: PathBuf,
    },
    /// Run one scene on the DEM engine.
    Sim {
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
    },
    /// Run a protocol on a rig and record it.
    Run {
        /// Which rig: the simulated one (in process) or the cell over serial ports.
        #[arg(long, value_enum)]
        rig: RigKind,
        /// The scene of the simulated rig (its `[rig] fidelity` picks kinematic, analytic or dem).
        #[arg(long, value_name = "SCENE.toml")]
        scene: Option<PathBuf>,
        /// The serial rig's ports, interlocks and sample (docs/rig-protocol.md).
        #[arg(long, value_name = "rig.toml")]
        config: Option<PathBuf>,
        /// The serial rig on one port (a multiplexing controller, or `shearcell simrig`'s
        /// link), with rig.toml's defaults or overriding its ports.
        #[arg(long, value_name = "PATH")]
        port: Option<String>,
        /// The protocol.
        #[arg(long, value_name = "P.toml")]
        protocol: PathBuf,
        /// The log to write (an existing one is refused without --force).
        #[arg(long, value_name = "RUN.mcap")]
        out: PathBuf,
        /// Replace an existing --out log.
        #[arg(long)]
        force: bool,
        /// Show the live dashboard while the run records (q closes it, e is the e-stop).
        #[arg(long)]
        dashboard: bool,
    },
    /// Serve the simulated rig on a pseudo-terminal, speaking the rig protocol, until stopped:
    /// `shearcell run --rig serial --port PATH ...` drives it.
    Simrig {
        /// The scene of the simulated rig (its `[rig] fidelity` picks kinematic, analytic or dem).
        #[arg(long, value_name = "SCENE.toml")]
        scene: PathBuf,
        /// Where the pseudo-terminal appears (a symlink to it); with --per-device, a folder
        /// where one appears per device (stage, gauge, sensor, clamps, drive).
        #[arg(long, value_name = "PATH")]
        link: PathBuf,
        /// One port per device instead of one multiplexing controller.
        #[arg(long)]
        per_device: bool,
        /// Faults on a schedule of the rig's clock, e.g.
        /// garbage@0.5:64,corrupt@1:2,drop@1.5:3,freeze@2:0.8,hangup@3:0.2,range@4,overpressure@5,mute@6,silent
        #[arg(long, value_name = "SCHEDULE")]
        faults: Option<String>,
        /// Rig time per wall time: 1 real time, 10 ten times faster, 0 as fast as it goes.
        #[arg(long, default_value_t = 1.0)]
        pace: f64,
        /// Stop when the rig's clock reaches this, s (default: when stopped, ctrl-c).
        #[arg(long, value_name = "SECONDS")]
        until: Option<f64>,
    },
    /// Run a simulation campaign: realizations × n × γ̇ × μ × P_w on the DEM rig.
    Campaign {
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
        /// Run only this task, train:K or measure:K (what a Slurm array task does).
        #[arg(long, value_name = "TASK", conflicts_with = "slurm")]
        task: Option<campaign::schedule::Task>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// The embedded default: a small campaign run end to end, and its summary.
    Demo {
        /// The output folder.
        #[arg(long, value_name = "DIR", default_value = "out/demo")]
        out: PathBuf,
        /// Tasks run at once (default: the number of cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Analyse recorded runs (lab or simulation): Φ_n, X_n, C, ⟨δ⟩, S(f), D_n, A and the fits.
    Analyze {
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
    },
    /// Play a recorded log (or one still being written) through the terminal dashboard.
    Replay {
        /// The log.
        file: PathBuf,
        /// Playback speed, × the recording's clock.
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
    },
    /// Write a valid, indexed log from a truncated one.
    Recover {
        /// The broken log.
        broken: PathBuf,
        /// Where the whole one goes (never BROKEN itself; an existing file needs --force).
        fixed: PathBuf,
        /// Replace an existing FIXED.
        #[arg(long)]
        force: bool,
    },
    /// Print one topic of a log as CSV or JSON lines.
    Export {
        /// The log.
        file: PathBuf,
        /// The topic, e.g. /sensor/pressure.
        #[arg(long)]
        topic: String,
        /// Output format.
        #[arg(long, value_enum, default_value = "csv")]
        format: ExportFormat,
    },
    /// Studies of the digital twin.
    Study {
        #[command(subcommand)]
        what: StudyCommand,
    },
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

#[derive(Subcommand)]
enum StudyCommand {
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
        /// Runs at once (default 1: each run's wall time is its own).
        #[arg(long, default_value_t = 1)]
        jobs: usize,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// The DEM step on the LAMMPS peer scene; last line ns_per_particle_step=<float>.
    Step {
        /// Worker threads of the force loop.
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Steps per timed segment.
        #[arg(long, default_value_t = 5000)]
        steps: u64,
        /// Timed segments (the median is reported).
        #[arg(long, default_value_t = 5)]
        segments: usize,
        /// Grains per size (2000 for the peer scene).
        #[arg(long, default_value_t = 2000)]
        grains_per_species: usize,
        /// Settled pack cache (settling takes a while); created if missing.
        /// Default: target/bench-cache/peer-settled-<grains>.snap.
        #[arg(long)]
        cache: Option<PathBuf>,
    },
}

/// Rigs of `run`.
#[derive(Clone, Copy, clap::ValueEnum)]
enum RigKind {
    /// The simulated rig, in process.
    Sim,
    /// The physical cell over serial ports.
    Serial,
}

/// Formats of `export`.
#[derive(Clone, Copy, clap::ValueEnum)]
enum ExportFormat {
    /// Comma-separated, with a header.
    Csv,
    /// One JSON object per line.
    Json,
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
        let sim_bad_input = |e: &SimError| {
            matches!(
                e,
                SimError::Io { .. } | SimError::Parse { .. } | SimError::Invalid { .. }
            )
        };
        // An input that is missing, a folder, or not text.
        let bad_file = |source: &std::io::Error| {
            matches!(
                source.kind(),
                std::io::ErrorKind::NotFound
                    | std::io::ErrorKind::IsADirectory
                    | std::io::ErrorKind::InvalidData
            )
        };
        let log_bad_input = |e: &LogError| match e {
            LogError::NotALog { .. } | LogError::NoSuchTopic { .. } => true,
            LogError::Io { source, .. } => bad_file(source),
            _ => false,
        };
        let bad_input = error.downcast_ref::<SimError>().is_some_and(sim_bad_input)
            || error.downcast_ref::<LogError>().is_some_and(log_bad_input)
            || match error.downcast_ref::<DaqError>() {
                Some(DaqError::Invalid { .. }) => true,
                Some(DaqError::Log(e)) => log_bad_input(e),
                Some(DaqError::Engine { source, .. }) => sim_bad_input(source),
                Some(DaqError::Io { source, .. }) => bad_file(source),
                _ => false,
            };
        let code = if bad_input || error.downcast_ref::<UsageError>().is_some() {
            2
        } else {
            1
        };
        Failure { error, code }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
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
            &RigChoice {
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
            task,
            quiet,
        } => run_campaign(&file, &out, jobs, slurm, &sbatch_option, task, quiet).map(|_| ()),
        Command::Demo { out, jobs } => demo(&out, jobs),
        Command::Analyze {
            runs,
            out,
            json,
            window,
        } => analyze(&runs, &out, json, window).map(|_| ()),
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
        Command::Bench {
            what:
                BenchCommand::Step {
                    threads,
                    steps,
                    segments,
                    grains_per_species,
                    cache,
                },
        } => bench_step(
            threads,
            steps,
            segments,
            grains_per_species,
            cache.as_deref(),
        ),
    };
    result.map_err(Failure::from)
}

fn check(file: &Path) -> anyhow::Result<()> {
    let name = file.display().to_string();
    let text = std::fs::read_to_string(file).map_err(|source| SimError::Io {
        file: file.to_path_buf(),
        source,
    })?;
    let table: toml::Table = match text.parse() {
        Ok(t) => t,
        // Not TOML at all: the scene parser says where, with the line.
        Err(_) => {
            return Err(Scene::from_toml(&text, &name).err().map_or_else(
                || anyhow::anyhow!("{name}: not valid TOML"),
                anyhow::Error::from,
            ))
        }
    };
    // Which kind of file this is, from the one table that tells them apart.
    let kinds = [
        ("axes", "a campaign"),
        ("link", "a rig.toml"),
        ("training", "a protocol"),
        ("cell", "a scene"),
    ];
    if !kinds.iter().any(|(key, _)| table.contains_key(*key)) {
        return Err(UsageError(format!(
            "{name}: not a file `check` knows: expected a scene (with a [cell] table), a protocol ([training]), \
             a campaign ([axes]) or a rig.toml ([link]); found {}",
            if table.is_empty() {
                "no table at all".to_string()
            } else {
                table.keys().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ")
            }
        ))
        .into());
    }
    if table.contains_key("axes") {
        let c = Campaign::load(file)?;
        println!(
            "{name}: ok — campaign: {} training trajectories, {} shear measurements",
            c.trajectories.len(),
            c.measurements.len()
        );
        return Ok(());
    }
    if table.contains_key("link") {
        let c = RigConfig::parse(&text, &name)?;
        let ports = c.ports();
        println!(
            "{name}: ok — rig: {} port{} ({}), watchdog {} ms, over-pressure margin {} N/m{}",
            ports.len(),
            if ports.len() == 1 { "" } else { "s" },
            ports
                .iter()
                .map(|p| p.path.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            c.safety.watchdog_ms,
            c.safety.over_pressure_margin_n_per_m,
            if c.sample.is_some() {
                ", sample geometry for Φ"
            } else {
                ", no sample geometry (no Φ)"
            }
        );
        return Ok(());
    }
    if table.contains_key("training") {
        let p = protocol::parse(&text, &name)?;
        let steps = p.bounds.steps;
        println!(
            "{name}: ok — protocol: {} training cycles to P_max = {} N/m, then shear at P_w = {} N/m for {} s; {} phases, {steps} pressure steps; \
             at most {:.0} s of rig time (every step to its time-out) and a log of at most {:.1} MB (limit sampling.max_log_gb = {} GB)",
            p.spec.training.cycles,
            p.spec.training.max_pressure_n_per_m,
            p.spec.shear.working_pressure_n_per_m,
            p.spec.shear.duration_s,
            p.plan.len(),
            p.bounds.rig_time_s,
            p.bounds.log_bytes / 1e6,
            p.spec.sampling.max_log_gb
        );
        return Ok(());
    }
    let scene = Scene::from_toml(&text, &name)?;
    let t = scene.config.timestep;
    println!(
        "{}: ok — {} grains, {} wall particles; dt = {:.4e} (collision time {:.4e}, stable bound {:.4e}, F_max = {:.4e} m g); \
         `sim` runs {:.3e} steps",
        file.display(),
        scene.state.particles.n_grains,
        scene.state.particles.len() - scene.state.particles.n_grains,
        t.dt,
        t.collision_time,
        t.stable_dt,
        t.max_force,
        scene.spec.run.duration / t.dt
    );
    Ok(())
}

fn sim(
    path: &Path,
    csv: Option<&Path>,
    out: Option<&Path>,
    force: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    if let Some(out) = out {
        check_output(out, &[path], force)?;
    }
    if let Some(dir) = csv {
        check_output(&dir.join(CsvSink::FILE_NAME), &[path], force)?;
    }
    let text = std::fs::read_to_string(path).map_err(|source| SimError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    let scene = Scene::from_toml(&text, &path.display().to_string())?;
    // The run goes through the simulated rig: the log gets the cell's devices at their rates.
    let mut rig = DemRig::free(scene.clone(), protocol::Sampling::default())?;
    let mut csv_sink = csv.map(CsvSink::create).transpose()?;
    let mut log = match out {
        Some(file) => Some((file, sim_record::create_run_log(file, &scene, &text, None)?)),
        None => None,
    };
    let units = scene.spec.units;
    let duration = scene.spec.run.duration;
    let interval = scene.spec.run.sample_interval;
    let bar = progress_bar(duration, quiet);
    let mut sink_error: Option<anyhow::Error> = None;
    let mut last = rig.observe();
    let mut write_csv = |obs: &shearcell_sim::Observables| {
        if let Some(c) = csv_sink.as_mut() {
            if let Err(e) = c.write(obs) {
                sink_error.get_or_insert(e.into());
            }
        }
    };
    write_csv(&last);
    let result = (|| {
        let mut record = |s: &shearcell_daq::rig::Sample| match log.as_mut() {
            Some((_, w)) => executor::record(w, s),
            None => Ok(()),
        };
        // Samples on the grid k × interval (nothing drifts), the last at `duration`; counted
        // ahead, so that a run too short for one step still ends.
        let samples = if duration <= 0.0 {
            0
        } else if interval >= duration {
            1
        } else {
            (duration / interval + 0.5).ceil() as u64 - 1
        };
        for k in 1..=samples {
            let next = (k as f64 * interval).min(duration);
            rig.advance(units.t_s(next - last.t), &mut record)?;
            last = rig.observe();
            write_csv(&last);
            bar.set_position((last.t / duration.max(f64::MIN_POSITIVE) * 1000.0) as u64);
        }
        // The last partial batch of the displacement sensor.
        rig.flush(&mut record)
    })();
    bar.finish_and_clear();
    // Whatever happened, close both sinks: every sample taken so far stays readable. Then report
    // the run's own failure first, then the sinks'; the others are printed, not lost.
    let mut errors: Vec<anyhow::Error> = Vec::new();
    if let Err(e) = result {
        errors.push(anyhow::Error::from(e).context(format!("running {}", path.display())));
    }
    errors.extend(sink_error);
    if let Some(c) = csv_sink {
        match c.finish() {
            Ok(file) => eprintln!("wrote {}", file.display()),
            Err(e) => errors.push(e.into()),
        }
    }
    if let Some((file, w)) = log {
        match w.finish() {
            Ok(summary) => eprintln!("wrote {} ({} messages)", file.display(), summary.messages),
            Err(e) => errors.push(e.into()),
        }
    }
    let mut errors = errors.into_iter();
    if let Some(first) = errors.next() {
        for other in errors {
            eprintln!("error: {other:#}");
        }
        return Err(first);
    }
    println!("{}", last.summary(&units));
    Ok(())
}

/// Refuse to write `out` over one of `inputs` (ever), over a folder, or over an existing file
/// unless `force`: a previous run's log is never replaced without a word.
fn check_output(out: &Path, inputs: &[&Path], force: bool) -> Result<(), UsageError> {
    use std::os::unix::fs::MetadataExt;
    let Ok(existing) = std::fs::metadata(out) else {
        return Ok(());
    };
    for input in inputs {
        if let Ok(m) = std::fs::metadata(input) {
            if m.dev() == existing.dev() && m.ino() == existing.ino() {
                return Err(UsageError(format!(
                    "{}: is the input {}; an output never replaces an input",
                    out.display(),
                    input.display()
                )));
            }
        }
    }
    if existing.is_dir() {
        return Err(UsageError(format!(
            "{}: is a folder; expected the name of a file to write",
            out.display()
        )));
    }
    if !force {
        return Err(UsageError(format!(
            "{}: exists; give --force to replace it",
            out.display()
        )));
    }
    Ok(())
}

/// Which rig `run` drives, as the command line says.
struct RigChoice<'a> {
    kind: RigKind,
    scene: Option<&'a Path>,
    config: Option<&'a Path>,
    port: Option<&'a str>,
}

fn read_text(path: &Path) -> Result<String, DaqError> {
    std::fs::read_to_string(path).map_err(|source| DaqError::Io {
        path: path.display().to_string(),
        source,
    })
}

fn run_protocol(
    choice: &RigChoice<'_>,
    protocol_file: &Path,
    out: &Path,
    force: bool,
    dashboard: bool,
) -> anyhow::Result<()> {
    let inputs: Vec<&Path> = [Some(protocol_file), choice.scene, choice.config]
        .into_iter()
        .flatten()
        .chain(choice.port.map(Path::new))
        .collect();
    check_output(out, &inputs, force)?;
    if dashboard {
        shearcell_replay::require_terminal()
            .map_err(|e| UsageError(format!("--dashboard: {e}; nothing was started")))?;
    }
    let protocol_text = read_text(protocol_file)?;
    let protocol_name = protocol_file.display().to_string();
    let protocol = protocol::parse(&protocol_text, &protocol_name)?;
    let source = sim_record::ProtocolSource {
        source: &protocol_name,
        text: &protocol_text,
    };
    let mut live_meta = shearcell_replay::live::LiveMeta {
        source: out.display().to_string(),
        cycles: Some(protocol.spec.training.cycles),
        shear_duration_s: Some(protocol.spec.shear.duration_s),
        phi: None,
    };
    // The serial rig's displacement samples, judged after the run.
    let mut sensor = None;
    let (mut rig, mut log): (Box<dyn Rig>, _) = match choice.kind {
        RigKind::Sim => {
            let Some(scene_file) = choice.scene else {
                return Err(UsageError("--rig sim needs --scene SCENE.toml".to_string()).into());
            };
            if choice.config.is_some() || choice.port.is_some() {
                return Err(
                    UsageError("--config and --port are for --rig serial".to_string()).into(),
                );
            }
            let scene_text =
                std::fs::read_to_string(scene_file).map_err(|source| SimError::Io {
                    file: scene_file.to_path_buf(),
                    source,
                })?;
            let scene = Scene::from_toml(&scene_text, &scene_file.display().to_string())?;
            shearcell_daq::rig::check_run_length(&scene, &protocol, &protocol_name)?;
            let log = sim_record::create_run_log(out, &scene, &scene_text, Some(&source))?;
            live_meta.phi = Some(sim_record::phi_geometry(&scene));
            let rig = shearcell_daq::rig::for_scene(
                scene,
                protocol.spec.sampling,
                Some(protocol.spec.training.control),
            )?;
            (rig, log)
        }
        RigKind::Serial => {
            if choice.scene.is_some() {
                return Err(UsageError(
                    "--scene is for --rig sim; the serial rig's scene is served by `shearcell simrig`"
                        .to_string(),
                )
                .into());
            }
            let (mut config, config_text) = match choice.config {
                Some(path) => (RigConfig::load(path)?, read_text(path)?),
                None => match choice.port {
                    Some(port) => (RigConfig::on_port(port), String::new()),
                    None => {
                        return Err(UsageError(
                            "--rig serial needs --config rig.toml or --port PATH".to_string(),
                        )
                        .into())
                    }
                },
            };
            if let Some(port) = choice.port {
                config.link.port = Some(port.to_string());
                config.link.ports.clear();
            }
            live_meta.phi = config.sample.map(|s| s.phi_geometry());
            let rig = SerialRig::connect(config.clone(), &protocol, &protocol_name)?;
            for warning in rig.warnings() {
                eprintln!("warning: {warning}");
            }
            sensor = Some(rig.sensor_tally());
            let log = shearcell_daq::serial::station::create_cell_log(
                out,
                &config,
                &config_text,
                &source,
            )?;
            (Box::new(rig), log)
        }
    };
    let live = dashboard.then(|| {
        let (tap, live) = shearcell_replay::live::Live::start(live_meta);
        log.set_tap(tap);
        live
    });
    // Whatever ends the run stops the cell, and the log says why.
    let result = executor::execute_safely(&protocol, rig.as_mut(), &mut log);
    // The log is finished whatever happened: every sample recorded so far stays readable.
    let summary = log.finish();
    // The dashboard says the run is over and waits for q.
    if let Some(live) = live {
        live.wait().map_err(|e| anyhow::anyhow!("dashboard: {e}"))?;
    }
    if let Some(line) = rig.link_summary() {
        eprintln!("{line}");
    }
    let run = result?;
    let summary = summary?;
    // A sensor mostly out of range fails the run (exit 1), its log whole; a few are a warning.
    if let Some(warning) = sensor.map_or(Ok(None), |s| s.verdict())? {
        eprintln!("warning: {warning}");
    }
    println!(
        "{}: {} phases, {} pressure steps ({} unsettled), shear from L_y(0) = {:.6} m, {:.3} s of rig time; {} messages",
        out.display(),
        run.phases,
        run.steps,
        run.unsettled_steps,
        run.shear_gap_m,
        run.end_t_s,
        summary.messages
    );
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
    let scene = Scene::load(scene_file)?;
    // Announced to the station (`describe`), which compares it with rig.toml's [sample].
    let sample = shearcell_daq::serial::config::SampleConfig::of_scene(&scene);
    let rig = shearcell_daq::rig::for_scene(scene, protocol::Sampling::default(), None)?;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    // Ctrl-C (or SIGTERM from a test) ends serving; the link is removed on the way out.
    let _ = ctrlc_flag(flag);
    use shearcell_daq::serial::config::PortPlan;
    use shearcell_daq::serial::payload::device;
    let links: Vec<PortPlan> = if per_device {
        std::fs::create_dir_all(link).map_err(|source| DaqError::Io {
            path: link.display().to_string(),
            source,
        })?;
        device::ALL
            .iter()
            .map(|&d| PortPlan {
                path: link.join(device::name(d)).display().to_string(),
                devices: vec![d],
            })
            .collect()
    } else {
        vec![PortPlan {
            path: link.display().to_string(),
            devices: device::ALL.to_vec(),
        }]
    };
    if per_device {
        let ports: Vec<String> = links
            .iter()
            .map(|l| format!("{} = \"{}\"", device::name(l.devices[0]), l.path))
            .collect();
        eprintln!(
            "simrig: serving {} on one port per device (pace {pace}); rig.toml:\n[link]\nports = {{ {} }}",
            scene_file.display(),
            ports.join(", ")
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
            sample: Some(sample),
        },
    )?;
    eprintln!(
        "simrig: {} handshakes, {} commands ({} e-stop or stop commands), {} motion stops, {} watchdog trips, {} frames, {:.3} s of rig time",
        summary.handshakes,
        summary.commands,
        summary.stop_commands,
        summary.motion_stops,
        summary.watchdog_trips,
        summary.frames,
        summary.end_t_s
    );
    Ok(())
}

fn study_accuracy(out: &Path, quick: bool, jobs: usize) -> anyhow::Result<()> {
    let study = shearcell_study::accuracy::run(
        out,
        shearcell_study::accuracy::StudyOptions { quick, jobs },
    )
    .map_err(|e| anyhow::anyhow!("study accuracy: {e}"))?;
    let table = std::fs::read_to_string(out.join("accuracy.md")).unwrap_or_default();
    println!("{table}");
    for f in &study.files {
        println!("wrote {}", f.display());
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

fn run_campaign(
    file: &Path,
    out: &Path,
    jobs: Option<usize>,
    slurm: bool,
    sbatch_options: &[String],
    task: Option<schedule::Task>,
    quiet: bool,
) -> anyhow::Result<Option<schedule::Manifest>> {
    let c = Campaign::load(file)?;
    let layout = Layout::new(out);
    if slurm {
        let binary = std::env::current_exe()?;
        let s = campaign::slurm::write_scripts(&c, &layout, &binary, sbatch_options)?;
        println!(
            "wrote {}: {} training tasks, then {} measurement tasks; submit with: bash {}",
            s.submit.parent().unwrap_or(out).display(),
            s.train_tasks,
            s.measure_tasks,
            s.submit.display()
        );
        return Ok(None);
    }
    if let Some(task) = task {
        let ran = schedule::run_one(&c, &layout, task)?;
        if !quiet {
            eprintln!(
                "{}: {}",
                out.display(),
                if ran { "done" } else { "already done" }
            );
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

/// The demo campaign, embedded: written to DIR/inputs/ and run from there.
const DEMO_FILES: [(&str, &str); 3] = [
    (
        "campaign.toml",
        include_str!("../campaigns/demo/campaign.toml"),
    ),
    ("scene.toml", include_str!("../campaigns/demo/scene.toml")),
    (
        "protocol.toml",
        include_str!("../campaigns/demo/protocol.toml"),
    ),
];

fn demo(out: &Path, jobs: Option<usize>) -> anyhow::Result<()> {
    let inputs = out.join("inputs");
    std::fs::create_dir_all(&inputs).map_err(|source| DaqError::Io {
        path: inputs.display().to_string(),
        source,
    })?;
    for (name, text) in DEMO_FILES {
        let path = inputs.join(name);
        std::fs::write(&path, text).map_err(|source| DaqError::Io {
            path: path.display().to_string(),
            source,
        })?;
    }
    let campaign_file = inputs.join("campaign.toml");
    eprintln!(
        "demo: the campaign {} (rerun to resume)",
        campaign_file.display()
    );
    let Some(manifest) = run_campaign(&campaign_file, out, jobs, false, &[], None, false)? else {
        return Ok(());
    };
    let runs = [out.join("training"), out.join("runs")];
    eprintln!(
        "{}: analysing {} runs",
        out.display(),
        manifest.trajectories.len() + manifest.measurements.len()
    );
    let analysis_dir = out.join("analysis");
    let analysis = analyze(&runs, &analysis_dir, false, None)?;
    print!("\n{}", shearcell_analysis::report::laws_summary(&analysis));
    println!(
        "  figures: {}, {}",
        analysis_dir.join("x_n.png").display(),
        analysis_dir.join("scaling.png").display()
    );
    Ok(())
}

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

/// Load every run under `paths` and analyse them.
fn analyze_runs(
    paths: &[PathBuf],
    window: Option<[f64; 2]>,
) -> anyhow::Result<(
    shearcell_analysis::Analysis,
    Vec<shearcell_analysis::RecordedRun>,
)> {
    let logs = shearcell_analysis::find_logs(paths)?;
    if logs.is_empty() {
        return Err(UsageError(format!("no .mcap log under {paths:?}")).into());
    }
    let mut runs = Vec::with_capacity(logs.len());
    for log in &logs {
        let loaded = shearcell_analysis::load_run(log, window).map_err(|e| match e {
            shearcell_analysis::LoadError::Log(e) => anyhow::Error::from(e),
            shearcell_analysis::LoadError::Analysis(e) => UsageError(e.to_string()).into(),
        })?;
        if let Some(why) = &loaded.truncated {
            eprintln!(
                "warning: {}: {why}; analysed as far as it goes",
                log.display()
            );
        }
        runs.push(loaded.run);
    }
    let analysis = shearcell_analysis::analyze(&runs);
    if analysis.training.is_empty() && analysis.shear.is_empty() {
        return Err(UsageError(format!(
            "{} runs, but neither training cycles nor a shear to analyse",
            runs.len()
        ))
        .into());
    }
    Ok((analysis, runs))
}

fn analyze(
    paths: &[PathBuf],
    out: &Path,
    json: bool,
    window: Option<[f64; 2]>,
) -> anyhow::Result<shearcell_analysis::Analysis> {
    let (analysis, runs) = analyze_runs(paths, window)?;
    let mut files =
        shearcell_analysis::report::write_files(&analysis, out).map_err(|source| DaqError::Io {
            path: out.display().to_string(),
            source,
        })?;
    let plots = shearcell_analysis::plot::write_plots(&analysis, &runs, out);
    if json {
        println!("{}", serde_json::to_string_pretty(&analysis)?);
    } else {
        print!("{}", shearcell_analysis::report::table(&analysis));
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
    shearcell_daq::log::read_log(file)?;
    shearcell_replay::require_terminal().map_err(|e| UsageError(e.to_string()))?;
    shearcell_replay::app::replay(file, speed).map_err(|e| anyhow::anyhow!("{e}"))
}

fn recover(broken: &Path, fixed: &Path, force: bool) -> anyhow::Result<()> {
    check_output(fixed, &[broken], force)?;
    let saved = shearcell_daq::log::recover(broken, fixed)?;
    let of = match saved.claimed {
        Some(total) => total.to_string(),
        None => "an unknown total".to_string(),
    };
    let recovered = saved.log.messages.len();
    println!(
        "{}: {recovered} of {of} messages recovered into {}",
        broken.display(),
        fixed.display()
    );
    for s in &saved.skipped {
        println!("  bytes {}..{} skipped: {}", s.start, s.end, s.why);
    }
    match &saved.log.truncated {
        Some(why) if saved.skipped.is_empty() => println!("  ({why})"),
        _ => {}
    }
    if recovered == 0 {
        anyhow::bail!("{}: no message could be recovered", broken.display());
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

fn progress_bar(duration: f64, quiet: bool) -> indicatif::ProgressBar {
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
    bar.set_message(format!("{duration}"));
    bar
}

fn bench_step(
    threads: usize,
    steps: u64,
    segments: usize,
    grains_per_species: usize,
    cache: Option<&Path>,
) -> anyhow::Result<()> {
    let cache = cache.map_or_else(
        || bench_scene::default_cache(grains_per_species),
        Path::to_path_buf,
    );
    eprintln!(
        "settling the peer pack ({} grains; cached at {})…",
        2 * grains_per_species,
        cache.display()
    );
    let mut world = bench_scene::settled_world(grains_per_species, threads, Some(&cache))?;
    let o = world.observe();
    println!(
        "scene: {} particles ({} grains), contacts {}, Z = {:.3}, KE/grain = {:.3e}, dt = {}, skin = {}, threads = {}",
        world.state().particles.len(),
        world.state().particles.n_grains,
        o.contacts,
        o.coordination,
        o.kinetic_energy / world.state().particles.n_grains as f64,
        world.dt(),
        world.config().skin,
        threads
    );
    let timing = bench_scene::time_steps(&mut world, steps, segments)?;
    for (k, ns) in timing.segments_ns_per_particle_step.iter().enumerate() {
        println!("segment {k}: {ns:.2} ns per particle-step");
    }
    let t = world.timers();
    println!(
        "stages (s): integrate {:.3}, neighbours {:.3} ({} builds), contacts {:.3}, fields {:.3}",
        t.integrate.as_secs_f64(),
        t.neighbors.as_secs_f64(),
        world.neighbor_builds(),
        t.contacts.as_secs_f64(),
        t.fields.as_secs_f64()
    );
    println!("ns_per_particle_step={:.3}", timing.ns_per_particle_step);
    Ok(())
}
