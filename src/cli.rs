//! The `shearcell` command line as clap reads it: every command, its arguments and their help.
//! DESIGN.md's command-line contract; `main` dispatches what this parses.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use shearcell_daq::campaign;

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
        /// The simulated rig's file: a scene, whose `[rig] fidelity` picks analytic or dem (the
        /// default), or `[rig] fidelity = "kinematic"` alone (no pack; scenes/kinematic-rig.toml).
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
        /// The simulated rig's file: a scene, whose `[rig] fidelity` picks analytic or dem (the
        /// default), or `[rig] fidelity = "kinematic"` alone (no pack; scenes/kinematic-rig.toml).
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
        /// A cost file of `shearcell bench campaign --out`: the Slurm scripts' --time and --mem
        /// (2× the measured cost) come from it. Default: the campaign file's [slurm] cost.
        #[arg(long, value_name = "COST.toml", requires = "slurm")]
        cost: Option<PathBuf>,
        /// Run only this task, train:K or measure:K (what a Slurm array task does).
        #[arg(long, value_name = "TASK", conflicts_with = "slurm")]
        task: Option<campaign::schedule::Task>,
        /// Run nothing: write the manifest of what is done, and fail naming the tasks that are
        /// not (what the Slurm collect job does).
        #[arg(long, conflicts_with_all = ["slurm", "task"])]
        manifest_only: bool,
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
        /// Replace an earlier analysis in DIR (its results.json and tables).
        #[arg(long)]
        force: bool,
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
pub(crate) enum StudyCommand {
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

#[derive(Subcommand)]
pub(crate) enum BenchCommand {
    /// What a campaign costs on this machine: the preparation, a few training steps, the
    /// compression to P_w and a fraction of the shear of its first trajectory on one thread,
    /// projected (linear in simulated time) to CPU-hours of the whole campaign.
    Campaign {
        /// The campaign (TOML).
        #[arg(default_value = "campaigns/paper/campaign.toml")]
        file: PathBuf,
        /// Pressure steps of training cycle 1 measured (their mean settling time stands for
        /// every step's).
        #[arg(long, default_value_t = 2)]
        training_steps: usize,
        /// The most simulated time run before the shear (the preparation, the steps, the
        /// compression to P_w), time units (√(d/g)): what bounds the bench's duration. A part
        /// cut short is projected at the protocol's timeout.
        #[arg(long, default_value_t = 200.0)]
        time_units: f64,
        /// Fraction of the shear's duration run (the rest is extrapolated linearly).
        #[arg(long, default_value_t = 0.02)]
        shear_fraction: f64,
        /// Write the cost file (TOML) here: `shearcell campaign --slurm --cost` reads it.
        #[arg(long, value_name = "COST.toml")]
        out: Option<PathBuf>,
    },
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
        /// The contact loop (the same forces bit for bit; only the speed differs): `fastest`
        /// picks the loop written out on AVX-512 where 8 lanes pay, else SIMD lanes where the
        /// CPU has AVX2; `scalar` one entry at a time.
        #[arg(long, value_enum, default_value_t = KernelChoice::Fastest)]
        kernel: KernelChoice,
        /// With --threads N > 1: also run the pack on one thread, segment by segment
        /// alternated with N, and print each stage's speed-up on N threads.
        #[arg(long)]
        speedup: bool,
    },
}

/// Contact loops of `bench step`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum KernelChoice {
    /// The engine's choice for this CPU.
    Fastest,
    /// One list entry at a time.
    Scalar,
    /// The widest SIMD lanes present (AVX-512, else AVX2, else SSE2).
    Lanes,
    /// SIMD lanes, at most AVX2's 4.
    Lanes4,
    /// The loop written out on AVX-512 (else as `lanes`).
    Avx512,
}

/// Rigs of `run`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum RigKind {
    /// The simulated rig, in process.
    Sim,
    /// The physical cell over serial ports.
    Serial,
}

/// Formats of `export`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum ExportFormat {
    /// Comma-separated, with a header.
    Csv,
    /// One JSON object per line.
    Json,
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
