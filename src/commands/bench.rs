//! `shearcell bench campaign` (what a campaign costs here, projected to CPU-hours) and
//! `shearcell bench step` (the DEM step on the LAMMPS peer scene).

use std::path::{Path, PathBuf};

use shearcell_campaign::{self as campaign, cost::CostFile, Campaign};
use shearcell_sim::bench_scene;
use shearcell_sim::contact::ContactKernel;

use crate::exit::{Failure, Outcome};

#[derive(clap::Subcommand)]
pub(crate) enum Command {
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
    Step(StepArgs),
}

#[derive(clap::Args)]
pub(crate) struct StepArgs {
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
}

/// Contact loops of `bench step`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum KernelChoice {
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

pub(crate) fn run(command: Command) -> Outcome {
    match command {
        Command::Campaign {
            file,
            training_steps,
            time_units,
            shear_fraction,
            out,
        } => bench_campaign(
            &file,
            campaign::bench::BenchOptions {
                training_steps,
                time_units,
                shear_fraction,
            },
            out.as_deref(),
        ),
        Command::Step(args) => bench_step(args),
    }
}

fn bench_campaign(
    file: &Path,
    options: campaign::bench::BenchOptions,
    out: Option<&Path>,
) -> Outcome {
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

fn bench_step(args: StepArgs) -> Outcome {
    let StepArgs {
        threads,
        steps,
        segments,
        grains_per_species,
        cache,
        kernel,
        speedup,
    } = args;
    if speedup && threads < 2 {
        return Err(Failure::usage(format!(
            "--speedup compares one thread with --threads N > 1; got --threads {threads}"
        )));
    }
    let cache = cache.unwrap_or_else(|| bench_scene::default_cache(grains_per_species));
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
