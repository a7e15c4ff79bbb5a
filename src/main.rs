//! The `shearcell` command line. Parses arguments and calls into the crates; no logic of its own.
//! Exit status: 0 success, 1 runtime failure, 2 bad input or usage.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use shearcell_sim::{bench_scene, Observables, Scene, SimError, World};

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
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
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

/// An error and the exit status it maps to.
struct Failure {
    error: anyhow::Error,
    code: u8,
}

impl From<anyhow::Error> for Failure {
    fn from(error: anyhow::Error) -> Self {
        let code = match error.downcast_ref::<SimError>() {
            Some(SimError::Io { .. } | SimError::Parse { .. } | SimError::Invalid { .. }) => 2,
            _ => 1,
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
        Command::Sim { scene, csv, quiet } => sim(&scene, csv.as_deref(), quiet),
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
    let scene = Scene::load(file)?;
    let t = scene.config.timestep;
    println!(
        "{}: ok — {} grains, {} wall particles; dt = {:.4e} (collision time {:.4e}, stable bound {:.4e}, F_max = {:.4e} m g)",
        file.display(),
        scene.state.particles.n_grains,
        scene.state.particles.len() - scene.state.particles.n_grains,
        t.dt,
        t.collision_time,
        t.stable_dt,
        t.max_force
    );
    Ok(())
}

fn sim(path: &Path, csv: Option<&Path>, quiet: bool) -> anyhow::Result<()> {
    let scene = Scene::load(path)?;
    let mut world = World::new(&scene)?;
    let mut writer = match csv {
        Some(dir) => {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            let file = dir.join("observables.csv");
            // Line-buffered: every sample is on disk as soon as it is taken, so a run that is
            // killed keeps all samples up to then.
            let mut w = std::io::LineWriter::new(
                std::fs::File::create(&file)
                    .with_context(|| format!("creating {}", file.display()))?,
            );
            use std::io::Write;
            writeln!(w, "{}", Observables::CSV_HEADER).context("writing observables.csv")?;
            Some((file, w))
        }
        None => None,
    };
    let duration = scene.spec.run.duration;
    let bar = progress_bar(duration, quiet);
    let mut write_error = None;
    let mut last = None;
    let result = world.run_sampled(duration, scene.spec.run.sample_interval, |obs| {
        bar.set_position((obs.t / duration.max(f64::MIN_POSITIVE) * 1000.0) as u64);
        if let Some((_, w)) = writer.as_mut() {
            use std::io::Write;
            if let Err(e) = writeln!(w, "{}", obs.csv_row()) {
                write_error.get_or_insert(e);
            }
        }
        last = Some(*obs);
    });
    bar.finish_and_clear();
    // Whatever happened, keep every sample taken so far.
    if let Some((file, mut w)) = writer {
        use std::io::Write;
        w.flush()
            .with_context(|| format!("writing {}", file.display()))?;
        if let Some(e) = write_error {
            return Err(anyhow::Error::from(e).context(format!("writing {}", file.display())));
        }
        eprintln!("wrote {}", file.display());
    }
    result.with_context(|| format!("running {}", path.display()))?;
    if let Some(o) = last {
        println!("{}", o.summary(&scene.spec.units));
    }
    Ok(())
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
