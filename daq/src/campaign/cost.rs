//! What a campaign costs, measured here and projected (`shearcell bench campaign`), and what the
//! Slurm scripts ask for from it (`--time`, `--mem`).
//!
//! The bench runs, on the campaign's own scene (its first trajectory) and protocol, the
//! preparation, the first few pressure steps of training cycle 1, the compression to P_w and a
//! fraction of the shear, on one thread, timing each on the thread's CPU clock. From those
//! [`UnitCosts`] a [`Projection`] of any campaign of the same scene size follows by arithmetic:
//!
//! - a training = the preparation + (its pressure steps, counted from the plan) × (simulated time
//!   per step, the mean over the steps measured) × (CPU time per simulated time unit);
//! - a measurement = the compression to P_w as measured + the shear's whole duration × (CPU time
//!   per simulated time unit of shear): **linear in simulated time**, which holds while the
//!   pack's contact count stays what it was in the part measured;
//! - the campaign = trainings × a training + measurements × a measurement.
//!
//! How long a pressure step takes to settle is physics (the relaxation of the pack), not the
//! machine: the few steps measured stand for all, so the projection also gives the bound where
//! every step runs to the protocol's timeout.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{task, Campaign};
use crate::error::{DaqError, Result};
use crate::run::executor::{execute_phases, Execution};
use crate::run::protocol::{Phase, PhaseKind};
use crate::run::rig::Rig;
use crate::simulated::dem::DemRig;

/// Version of the cost file's layout.
const COST_FORMAT: u32 = 1;

/// The margin the Slurm scripts put on a measured cost: `--time` and `--mem` are this many
/// times the projection (a shared or slower node, a slower-settling realization).
pub const SLURM_MARGIN: f64 = 2.0;

/// How much of the campaign the bench runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchOptions {
    /// Pressure steps of training cycle 1 measured (≥ 1 where the campaign trains).
    pub training_steps: usize,
    /// Fraction of the shear's duration run, in (0, 1].
    pub shear_fraction: f64,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            training_steps: 2,
            shear_fraction: 0.02,
        }
    }
}

/// What the bench measured: per-unit costs on this machine, one thread.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnitCosts {
    /// Particles of the scene (grains and wall particles): a cost holds for this size only.
    pub particles: usize,
    /// Which clock timed it: `thread-cpu` (/proc/thread-self/schedstat), or `wall` where there
    /// is no such file or the scene runs more than one thread.
    pub clock: String,
    /// The preparation (settling under the initial pressure): CPU s.
    pub preparation_cpu_s: f64,
    /// Its simulated time, time units (√(d/g)).
    pub preparation_time_units: f64,
    /// Training pressure steps measured.
    pub training_steps_measured: usize,
    /// Their mean simulated time to settle (or time out), time units per step.
    pub training_time_units_per_step: f64,
    /// CPU s per simulated time unit over those steps.
    pub training_cpu_s_per_time_unit: f64,
    /// The compression to P_w of a measurement, as measured: CPU s.
    pub compress_to_working_cpu_s: f64,
    /// The shear's simulated time run, time units.
    pub shear_time_units_measured: f64,
    /// CPU s per simulated time unit of shear.
    pub shear_cpu_s_per_time_unit: f64,
    /// The process's peak resident memory while measuring (VmHWM), bytes; 0 if unknown.
    pub peak_rss_bytes: u64,
}

/// A campaign's cost from [`UnitCosts`]: per task and in all.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Projection {
    /// Training tasks.
    pub trainings: usize,
    /// Training cycles of each.
    pub cycles_per_training: u32,
    /// Pressure steps of each training after the preparation (from the protocol's plan).
    pub steps_per_training: usize,
    /// Measurement tasks.
    pub measurements: usize,
    /// The shear's whole duration, time units.
    pub shear_time_units: f64,
    /// One training, CPU s.
    pub training_cpu_s: f64,
    /// One training if every step ran to the protocol's timeout, CPU s.
    pub training_cpu_s_at_timeouts: f64,
    /// One measurement, CPU s.
    pub measurement_cpu_s: f64,
    /// The whole campaign, CPU-hours.
    pub total_cpu_hours: f64,
    /// The whole campaign if every training step timed out, CPU-hours.
    pub total_cpu_hours_at_timeouts: f64,
}

/// The cost file `shearcell bench campaign --out` writes and `--cost` reads (TOML).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostFile {
    /// Layout version ([`COST_FORMAT`]).
    pub format: u32,
    /// The campaign measured, as named.
    pub campaign: String,
    /// The machine (host name).
    pub machine: String,
    /// When it was measured, s since 1970.
    pub measured_unix_s: u64,
    /// How the projection extrapolates (said in the file, not only in the docs).
    pub assumption: String,
    /// What was measured.
    pub units: UnitCosts,
    /// The campaign measured, projected.
    pub projection: Projection,
}

/// The extrapolation, as the cost file and the bench's output state it.
pub const ASSUMPTION: &str = "CPU time is linear in simulated time at a given pack size; every \
    training pressure step settles in the mean simulated time of the steps measured (the bound \
    at timeouts assumes every step runs to the protocol's timeout); every measurement's \
    compression to P_w costs what the one measured did";

/// CPU time of the calling thread, s, and the clock's name; the wall clock where Linux's
/// per-thread scheduler statistics are missing.
struct Clock {
    wall: Instant,
    thread_cpu: Option<f64>,
}

fn thread_cpu_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

impl Clock {
    /// A clock for an engine of `threads` force-loop threads: the thread's CPU clock counts one
    /// thread only, so more than one are timed on the wall clock.
    fn start(threads: usize) -> Clock {
        Clock {
            wall: Instant::now(),
            thread_cpu: if threads > 1 { None } else { thread_cpu_s() },
        }
    }

    /// Seconds since `start`, on the thread's CPU clock if it has one.
    fn elapsed_s(&self) -> f64 {
        match (self.thread_cpu, thread_cpu_s()) {
            (Some(a), Some(b)) => b - a,
            _ => self.wall.elapsed().as_secs_f64(),
        }
    }

    fn name(threads: usize) -> &'static str {
        if threads <= 1 && thread_cpu_s().is_some() {
            "thread-cpu"
        } else {
            "wall"
        }
    }
}

/// The process's peak resident set (VmHWM of /proc/self/status), bytes.
fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Run `phase` on the rig and return (CPU s, simulated time units, the steps it held).
fn timed(
    c: &Campaign,
    protocol: &crate::run::protocol::Protocol,
    phase: &Phase,
    rig: &mut DemRig,
    log: &mut crate::log::LogWriter,
) -> Result<(f64, f64, Execution)> {
    let time_unit_s = c.scene_spec.units.time_s();
    let mut run = Execution::default();
    let t0 = rig.time_s();
    let clock = Clock::start(c.scene_spec.integration.threads);
    execute_phases(protocol, std::slice::from_ref(phase), rig, log, &mut run)?;
    Ok((clock.elapsed_s(), (rig.time_s() - t0) / time_unit_s, run))
}

/// Measure the per-unit costs of campaign `c` on this machine (see the module's doc), writing
/// the logs of the runs it makes under `work` (removed after). `progress` hears what runs.
pub fn measure(
    c: &Campaign,
    options: BenchOptions,
    work: &Path,
    progress: &dyn Fn(&str),
) -> Result<UnitCosts> {
    let file = c.file.display().to_string();
    if !(options.shear_fraction > 0.0 && options.shear_fraction <= 1.0) {
        return Err(DaqError::invalid(
            &file,
            "--shear-fraction",
            format!(
                "expected a fraction in (0, 1], got {}",
                options.shear_fraction
            ),
        ));
    }
    let (Some(t), Some(m)) = (c.trajectories.first(), c.measurements.first()) else {
        return Err(DaqError::invalid(&file, "axes", "the campaign has no task"));
    };
    let training = c.training_protocol(t)?;
    let measurement = c.measurement_protocol(m)?;
    let cycle_steps: Vec<f64> = training
        .plan
        .iter()
        .find(|p| p.kind == PhaseKind::Compress)
        .map(|p| p.pressure_targets_n_per_m.clone())
        .unwrap_or_default();
    if !cycle_steps.is_empty() && options.training_steps == 0 {
        return Err(DaqError::invalid(
            &file,
            "--training-steps",
            "expected at least 1: the campaign trains, and a step's cost is measured on one",
        ));
    }
    std::fs::create_dir_all(work).map_err(|source| DaqError::Io {
        path: work.display().to_string(),
        source,
    })?;
    let log_path = work.join(format!("bench-{}.mcap", std::process::id()));
    let mut log = task::open_log(c, t, &training, &log_path, None)?;
    let mut rig = DemRig::new(
        c.scene(t)?,
        training.spec.sampling,
        training.spec.training.control,
    )?;
    let particles = c.scene(t)?.state.particles.len();
    let result = (|| -> Result<UnitCosts> {
        let [prepare, ..] = training.plan.as_slice() else {
            return Err(DaqError::invalid(&file, "protocol", "an empty plan"));
        };
        progress("the preparation");
        let (preparation_cpu_s, preparation_time_units, _) =
            timed(c, &training, prepare, &mut rig, &mut log)?;
        let steps = options.training_steps.min(cycle_steps.len());
        let (mut training_cpu_s, mut training_time_units) = (0.0, 0.0);
        if steps > 0 {
            progress(&format!("{steps} pressure steps of training cycle 1"));
            let phase = Phase {
                kind: PhaseKind::Compress,
                cycle: 1,
                pressure_targets_n_per_m: cycle_steps[..steps].to_vec(),
                duration_s: None,
            };
            (training_cpu_s, training_time_units, _) =
                timed(c, &training, &phase, &mut rig, &mut log)?;
        }
        let (mut compress_to_working_cpu_s, mut shear_cpu_s, mut shear_time_units) =
            (0.0, 0.0, 0.0);
        for phase in &measurement.plan[Campaign::branch_phase(m.n - 1)..] {
            let mut phase = phase.clone();
            if phase.kind == PhaseKind::Shear {
                phase.duration_s = phase.duration_s.map(|d| d * options.shear_fraction);
                progress(&format!(
                    "{:.1} % of the shear",
                    100.0 * options.shear_fraction
                ));
            } else {
                progress(&format!("the measurement's {:?} phase", phase.kind));
            }
            let (cpu_s, time_units, _) = timed(c, &measurement, &phase, &mut rig, &mut log)?;
            if phase.kind == PhaseKind::Shear {
                shear_cpu_s += cpu_s;
                shear_time_units += time_units;
            } else {
                compress_to_working_cpu_s += cpu_s;
            }
        }
        let per = |cpu_s: f64, time_units: f64| {
            if time_units > 0.0 {
                cpu_s / time_units
            } else {
                0.0
            }
        };
        Ok(UnitCosts {
            particles,
            clock: Clock::name(c.scene_spec.integration.threads).to_string(),
            preparation_cpu_s,
            preparation_time_units,
            training_steps_measured: steps,
            training_time_units_per_step: if steps > 0 {
                training_time_units / steps as f64
            } else {
                0.0
            },
            training_cpu_s_per_time_unit: per(training_cpu_s, training_time_units),
            compress_to_working_cpu_s,
            shear_time_units_measured: shear_time_units,
            shear_cpu_s_per_time_unit: per(shear_cpu_s, shear_time_units),
            peak_rss_bytes: peak_rss_bytes().unwrap_or(0),
        })
    })();
    let finished = log.finish();
    let _ = std::fs::remove_file(crate::output::partial(&log_path));
    let units = result?;
    finished?;
    Ok(units)
}

/// Campaign `c`'s cost from `units` (measured on a scene of the same size: checked).
pub fn project(c: &Campaign, units: &UnitCosts, cost_file: &str) -> Result<Projection> {
    let file = c.file.display().to_string();
    let (Some(t), Some(m)) = (c.trajectories.first(), c.measurements.first()) else {
        return Err(DaqError::invalid(&file, "axes", "the campaign has no task"));
    };
    let particles = c.scene(t)?.state.particles.len();
    if particles != units.particles {
        return Err(DaqError::invalid(
            cost_file,
            "units.particles",
            format!(
                "measured on {} particles; the campaign {file}'s scene has {particles}: \
                 measure it with `shearcell bench campaign {file}`",
                units.particles
            ),
        ));
    }
    let training = c.training_protocol(t)?;
    let end = Campaign::branch_phase(t.cycles);
    let steps_per_training: usize = training.plan[1..end]
        .iter()
        .map(|p| p.pressure_targets_n_per_m.len())
        .sum();
    let time_unit_s = c.scene_spec.units.time_s();
    let timeout_time_units = training.spec.equilibrium.timeout_s / time_unit_s;
    let protocol = c.measurement_protocol(m)?;
    let shear_time_units = protocol.spec.shear.duration_s / time_unit_s;
    let steps = steps_per_training as f64;
    let training_cpu_s = units.preparation_cpu_s
        + steps * units.training_time_units_per_step * units.training_cpu_s_per_time_unit;
    let training_cpu_s_at_timeouts =
        units.preparation_cpu_s + steps * timeout_time_units * units.training_cpu_s_per_time_unit;
    let measurement_cpu_s =
        units.compress_to_working_cpu_s + shear_time_units * units.shear_cpu_s_per_time_unit;
    let trainings = c.trajectories.len();
    let measurements = c.measurements.len();
    let hours = |training_s: f64| {
        (trainings as f64 * training_s + measurements as f64 * measurement_cpu_s) / 3600.0
    };
    Ok(Projection {
        trainings,
        cycles_per_training: t.cycles,
        steps_per_training,
        measurements,
        shear_time_units,
        training_cpu_s,
        training_cpu_s_at_timeouts,
        measurement_cpu_s,
        total_cpu_hours: hours(training_cpu_s),
        total_cpu_hours_at_timeouts: hours(training_cpu_s_at_timeouts),
    })
}

impl CostFile {
    /// The cost file of campaign `c` measured as `units`.
    pub fn new(c: &Campaign, units: UnitCosts) -> Result<CostFile> {
        let projection = project(c, &units, &c.file.display().to_string())?;
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
        Ok(CostFile {
            format: COST_FORMAT,
            campaign: c.file.display().to_string(),
            machine: host.trim().to_string(),
            measured_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            assumption: ASSUMPTION.to_string(),
            units,
            projection,
        })
    }

    /// Write it as TOML (through its `.partial`).
    pub fn save(&self, path: &Path) -> Result<()> {
        let text = toml::to_string(self)
            .map_err(|e| DaqError::invalid(&path.display().to_string(), "cost", e.to_string()))?;
        crate::output::write_atomically(path, text.as_bytes())
    }

    /// Read a cost file.
    pub fn load(path: &Path) -> Result<CostFile> {
        let name = path.display().to_string();
        let cost: CostFile = super::read_toml(path)?;
        if cost.format != COST_FORMAT {
            return Err(DaqError::invalid(
                &name,
                "format",
                format!("expected {COST_FORMAT}, got {}", cost.format),
            ));
        }
        Ok(cost)
    }
}

/// What the Slurm scripts ask for, from a cost: `--time` of a training and of a measurement
/// task, and `--mem` of each, with [`SLURM_MARGIN`].
#[derive(Debug, Clone, PartialEq)]
pub struct TaskLimits {
    /// A training task's `--time`, minutes.
    pub training_minutes: u64,
    /// A measurement task's `--time`, minutes.
    pub measurement_minutes: u64,
    /// Either task's `--mem`, MiB.
    pub mem_mib: u64,
    /// The cost file they come from.
    pub source: PathBuf,
}

impl TaskLimits {
    /// The limits of campaign `c`'s tasks from the cost file `path`: the projected CPU time ×
    /// [`SLURM_MARGIN`], rounded up to whole minutes; the measured peak memory × the margin,
    /// rounded up to MiB (at least 256).
    pub fn from_cost(c: &Campaign, path: &Path) -> Result<TaskLimits> {
        let cost = CostFile::load(path)?;
        let p = project(c, &cost.units, &path.display().to_string())?;
        let minutes = |cpu_s: f64| ((cpu_s * SLURM_MARGIN / 60.0).ceil() as u64).max(1);
        let mib = (cost.units.peak_rss_bytes as f64 * SLURM_MARGIN / f64::from(1 << 20)).ceil();
        Ok(TaskLimits {
            training_minutes: minutes(p.training_cpu_s),
            measurement_minutes: minutes(p.measurement_cpu_s),
            mem_mib: (mib as u64).max(256),
            source: path.to_path_buf(),
        })
    }
}

/// Minutes as Slurm's `--time` reads them: `D-HH:MM:00`, or `HH:MM:00` under a day.
pub fn slurm_time(minutes: u64) -> String {
    let (days, rest) = (minutes / (24 * 60), minutes % (24 * 60));
    if days > 0 {
        format!("{days}-{:02}:{:02}:00", rest / 60, rest % 60)
    } else {
        format!("{:02}:{:02}:00", rest / 60, rest % 60)
    }
}

#[cfg(test)]
mod tests {
    use super::slurm_time;

    #[test]
    fn slurm_times_read_as_days_hours_minutes() {
        assert_eq!(slurm_time(1), "00:01:00");
        assert_eq!(slurm_time(125), "02:05:00");
        assert_eq!(slurm_time(24 * 60 + 61), "1-01:01:00");
    }
}
