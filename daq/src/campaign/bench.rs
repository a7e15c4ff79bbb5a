//! `shearcell bench campaign`: what a campaign's tasks cost on this machine, measured on its own
//! scene (its first trajectory) and protocol: the preparation, the first few pressure steps of
//! training cycle 1, the compression to P_w and a fraction of the shear, on the calling thread,
//! each timed on the thread's CPU clock. [`super::cost`] projects the campaign from them.

use std::path::Path;
use std::time::Instant;

use super::cost::UnitCosts;
use super::{task, Campaign};
use crate::error::{DaqError, Result};
use crate::run::executor::{execute_phases, Execution};
use crate::run::protocol::{Phase, PhaseKind};
use crate::run::rig::Rig;
use crate::simulated::dem::DemRig;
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
