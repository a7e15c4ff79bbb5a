//! `shearcell bench campaign`: what a campaign's tasks cost on this machine, measured on its own
//! scene (its first trajectory) and protocol: the preparation, the first few pressure steps of
//! training cycle 1, the compression to P_w and a fraction of the shear, on the calling thread,
//! each timed on the thread's CPU clock. [`super::cost`] projects the campaign from them.

use shearcell_daq::clock::Clock;
use std::path::Path;

use super::cost::UnitCosts;
use super::{task, Campaign};
use shearcell_daq::error::{DaqError, Result};
use shearcell_daq::run::executor::{execute_phases, Execution};
use shearcell_daq::run::protocol::{Criterion, Phase, PhaseKind, Protocol};
use shearcell_daq::run::rig::{Rig, Sample};
use shearcell_daq::simulated::dem::DemRig;
use shearcell_daq::simulated::recording::{Recording, RigStart};
/// How much of the campaign the bench runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchOptions {
    /// Pressure steps of training cycle 1 measured after the preparation (≥ 1 where the
    /// campaign trains).
    pub training_steps: usize,
    /// The most simulated time the bench runs before the shear (the preparation, the steps and
    /// the compression to P_w), time units: what bounds its duration. The default leaves room
    /// for the paper campaign's (its preparation and 2 steps took 113, measured).
    pub time_units: f64,
    /// Fraction of the shear's duration run, in (0, 1].
    pub shear_fraction: f64,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            training_steps: 2,
            time_units: 200.0,
            shear_fraction: 0.02,
        }
    }
}

/// A rig whose clock stops at `until_s`: [`Capped::advance`] beyond it fails, and `reached`
/// says that was the budget, not the run.
struct Capped<'a> {
    rig: &'a mut DemRig,
    until_s: f64,
    reached: bool,
}

impl Rig for Capped<'_> {
    fn time_s(&self) -> f64 {
        self.rig.time_s()
    }
    fn gap_m(&self) -> f64 {
        self.rig.gap_m()
    }
    fn set_pressure_target(&mut self, pressure_n_per_m: f64) -> Result<()> {
        self.rig.set_pressure_target(pressure_n_per_m)
    }
    fn set_clamp(&mut self, clamped: bool) -> Result<()> {
        self.rig.set_clamp(clamped)
    }
    fn set_shear_speed(&mut self, speed_m_per_s: f64) -> Result<()> {
        self.rig.set_shear_speed(speed_m_per_s)
    }
    fn advance(
        &mut self,
        duration_s: f64,
        sink: &mut dyn FnMut(&Sample) -> Result<()>,
    ) -> Result<()> {
        let left_s = self.until_s - self.rig.time_s();
        if duration_s > left_s {
            self.rig.advance(left_s.max(0.0), sink)?;
            self.reached = true;
            return Err(DaqError::Rig {
                message: "the bench's budget of simulated time is spent".to_string(),
            });
        }
        self.rig.advance(duration_s, sink)
    }
    fn flush(&mut self, sink: &mut dyn FnMut(&Sample) -> Result<()>) -> Result<()> {
        self.rig.flush(sink)
    }
    fn at_equilibrium(&self, criterion: &Criterion) -> bool {
        self.rig.at_equilibrium(criterion)
    }
    fn packing_fraction(&self) -> Option<f64> {
        self.rig.packing_fraction()
    }
}

/// What one timed phase did.
struct Timed {
    cpu_s: f64,
    time_units: f64,
    /// Whether it ran to its end within the budget.
    completed: bool,
}

/// The process's peak resident set (VmHWM of /proc/self/status), bytes.
fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Run `phase` on the rig, its clock stopping at `until_s`.
fn timed(
    c: &Campaign,
    protocol: &Protocol,
    phase: &Phase,
    rig: &mut DemRig,
    until_s: f64,
    log: &mut shearcell_format::LogWriter,
) -> Result<Timed> {
    let time_unit_s = c.scene_spec.units.time_s();
    let mut run = Execution::default();
    let t0 = rig.time_s();
    let clock = Clock::start(c.scene_spec.integration.threads);
    let mut capped = Capped {
        rig,
        until_s,
        reached: false,
    };
    let result = execute_phases(
        protocol,
        std::slice::from_ref(phase),
        &mut capped,
        log,
        &mut run,
    );
    let reached = capped.reached;
    match result {
        Ok(()) => {}
        Err(_) if reached => {}
        Err(e) => return Err(e),
    }
    Ok(Timed {
        cpu_s: clock.elapsed_s(),
        time_units: (rig.time_s() - t0) / time_unit_s,
        completed: !reached,
    })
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
    if !(options.time_units > 0.0 && options.time_units.is_finite()) {
        return Err(DaqError::invalid(
            &file,
            "--time-units",
            format!(
                "expected a number of time units above 0, got {}",
                options.time_units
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
    let Recording {
        mut rig, mut log, ..
    } = task::open_recording(c, t, training.clone(), &log_path, None, RigStart::Fresh)?;
    let particles = rig.scene().state.particles.len();
    let budget_s = options.time_units * c.scene_spec.units.time_s();
    let result = (|| -> Result<UnitCosts> {
        let [prepare, ..] = training.plan.as_slice() else {
            return Err(DaqError::invalid(&file, "protocol", "an empty plan"));
        };
        // The training's part: the preparation, then steps one at a time, within the budget.
        let until_s = rig.time_s() + budget_s;
        progress("the preparation");
        let prep = timed(c, &training, prepare, &mut rig, until_s, &mut log)?;
        let preparation_cpu_s_per_time_unit = per(prep.cpu_s, prep.time_units);
        let (mut cpu_s, mut time_units) = (0.0, 0.0);
        let mut steps: Vec<f64> = Vec::new();
        if prep.completed {
            for (k, &target) in cycle_steps.iter().take(options.training_steps).enumerate() {
                progress(&format!("pressure step {} of training cycle 1", k + 1));
                let phase = Phase {
                    kind: PhaseKind::Compress,
                    cycle: 1,
                    pressure_targets_n_per_m: vec![target],
                    duration_s: None,
                };
                let step = timed(c, &training, &phase, &mut rig, until_s, &mut log)?;
                cpu_s += step.cpu_s;
                time_units += step.time_units;
                if !step.completed {
                    break;
                }
                steps.push(step.time_units);
            }
        }
        // Over the steps run (the preparation's pack, still loose, is cheaper per time unit).
        let training_cpu_s_per_time_unit = if time_units > 0.0 {
            per(cpu_s, time_units)
        } else {
            preparation_cpu_s_per_time_unit
        };
        // The measurement's part: the compression to P_w within the budget, then the shear.
        let (mut cpu_s, mut time_units) = (0.0, 0.0);
        let mut compress_to_working_time_units = Some(0.0);
        let mut shear_time_units_measured = 0.0;
        for phase in &measurement.plan[Campaign::branch_phase(m.n - 1)..] {
            let mut phase = phase.clone();
            let until_s = if phase.kind == PhaseKind::Shear {
                phase.duration_s = phase.duration_s.map(|d| d * options.shear_fraction);
                progress(&format!(
                    "{:.1} % of the shear",
                    100.0 * options.shear_fraction
                ));
                f64::INFINITY
            } else {
                progress(&format!("the measurement's {} phase", phase.kind.as_str()));
                until_s
            };
            let run = timed(c, &measurement, &phase, &mut rig, until_s, &mut log)?;
            cpu_s += run.cpu_s;
            time_units += run.time_units;
            match phase.kind {
                PhaseKind::Shear => shear_time_units_measured += run.time_units,
                _ if run.completed => {
                    compress_to_working_time_units =
                        compress_to_working_time_units.map(|t| t + run.time_units);
                }
                _ => compress_to_working_time_units = None,
            }
        }
        Ok(UnitCosts {
            particles,
            clock: Clock::name(c.scene_spec.integration.threads).to_string(),
            preparation_cpu_s_per_time_unit,
            preparation_time_units: prep.completed.then_some(prep.time_units),
            training_cpu_s_per_time_unit,
            training_steps_measured: steps.len(),
            training_time_units_per_step: (!steps.is_empty())
                .then(|| steps.iter().sum::<f64>() / steps.len() as f64),
            compress_to_working_time_units,
            shear_time_units_measured,
            measurement_cpu_s_per_time_unit: per(cpu_s, time_units),
            peak_rss_bytes: peak_rss_bytes().unwrap_or(0),
        })
    })();
    let finished = log.finish();
    let _ = std::fs::remove_file(shearcell_daq::output::partial(&log_path));
    let units = result?;
    finished?;
    Ok(units)
}

/// CPU s per time unit (0 where nothing ran).
fn per(cpu_s: f64, time_units: f64) -> f64 {
    if time_units > 0.0 {
        cpu_s / time_units
    } else {
        0.0
    }
}
