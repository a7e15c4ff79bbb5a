//! What a campaign costs, measured here and projected (`shearcell bench campaign`), and what the
//! Slurm scripts ask for from it (`--time`, `--mem`).
//!
//! The bench ([`super::bench`]) runs, on the campaign's own scene (its first trajectory) and
//! protocol, the preparation, the first few pressure steps of training cycle 1, the compression
//! to P_w and a fraction of the shear, on one thread, within a budget of simulated time, timing
//! each on the thread's CPU clock. From those [`UnitCosts`] a [`Projection`] of any campaign of
//! the same scene size follows by arithmetic, **linear in simulated time** (which holds while
//! the pack's contact count stays what it was in the part measured):
//!
//! - a training = the preparation's time units × its CPU s per time unit + its pressure steps
//!   (counted from the plan) × the mean time units per step measured × CPU s per time unit of
//!   the steps;
//! - a measurement = (the compression to P_w's time units + the shear's whole duration) × CPU s
//!   per time unit of a measurement;
//! - the campaign = trainings × a training + measurements × a measurement.
//!
//! How long a pressure step takes to settle is physics (the relaxation of the pack), not the
//! machine: the few steps measured stand for all, and where none settled within the budget the
//! protocol's timeout stands in; the projection also gives the bound where every step runs to
//! the timeout.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::Campaign;
use shearcell_daq::error::{DaqError, Result};

/// Version of the cost file's layout.
const COST_FORMAT: u32 = 1;

/// The margin the Slurm scripts put on a measured cost: `--time` and `--mem` are this many
/// times the projection (a shared or slower node, a slower-settling realization).
pub const SLURM_MARGIN: f64 = 2.0;

/// What the bench measured: per-unit costs on this machine, one thread.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnitCosts {
    /// Particles of the scene (grains and wall particles): a cost holds for this size only.
    pub particles: usize,
    /// Which clock timed it: `thread-cpu` (the thread's CPU clock), or `wall` where there is
    /// none or the scene runs more than one thread.
    pub clock: String,
    /// CPU s per simulated time unit of the preparation.
    pub preparation_cpu_s_per_time_unit: f64,
    /// The preparation's simulated time to settle, time units (√(d/g)); absent where it did not
    /// settle within the bench's budget (the projection then takes the protocol's timeout).
    pub preparation_time_units: Option<f64>,
    /// CPU s per simulated time unit of the training steps run (the preparation's where none
    /// ran).
    pub training_cpu_s_per_time_unit: f64,
    /// Training pressure steps measured to their end.
    pub training_steps_measured: usize,
    /// Their mean simulated time to settle (or time out), time units per step; absent where
    /// none ended within the budget (the projection then takes the timeout).
    pub training_time_units_per_step: Option<f64>,
    /// A measurement's compression to P_w, time units; absent where it did not settle within
    /// the budget (the projection then takes the timeout for each of its steps).
    pub compress_to_working_time_units: Option<f64>,
    /// The shear's simulated time run, time units.
    pub shear_time_units_measured: f64,
    /// CPU s per simulated time unit of a measurement (the compression to P_w and the shear).
    pub measurement_cpu_s_per_time_unit: f64,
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
    training pressure step settles in the mean simulated time of the steps measured, or runs to \
    the protocol's timeout where none settled within the bench's budget (the bound at timeouts \
    assumes every step does); every measurement's compression to P_w takes as long as the one \
    measured";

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
    let compress_to_working_steps = protocol.plan[Campaign::branch_phase(m.n - 1)..]
        .iter()
        .map(|p| p.pressure_targets_n_per_m.len())
        .sum::<usize>() as f64;
    let steps = steps_per_training as f64;
    let rate = units.training_cpu_s_per_time_unit;
    let preparation = units.preparation_time_units.unwrap_or(timeout_time_units);
    let step = units
        .training_time_units_per_step
        .unwrap_or(timeout_time_units);
    let prep_rate = units.preparation_cpu_s_per_time_unit;
    let training_cpu_s = prep_rate * preparation + rate * steps * step;
    let training_cpu_s_at_timeouts = (prep_rate + rate * steps) * timeout_time_units;
    let compress_to_working = units
        .compress_to_working_time_units
        .unwrap_or(compress_to_working_steps * timeout_time_units);
    let measurement_cpu_s =
        units.measurement_cpu_s_per_time_unit * (compress_to_working + shear_time_units);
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
        let host = gethostname::gethostname().to_string_lossy().into_owned();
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
        shearcell_daq::output::write_atomically(path, text.as_bytes())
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
