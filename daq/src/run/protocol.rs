//! The experiment as data: a protocol file (TOML, SI units; the same file runs on the cell and on
//! the simulated rig) and its plan, the sequence of phases the executor will drive.
//!
//! A protocol: preparation (a small initial pressure, then settling); `training.cycles` cycles of
//! quasi-static compression to P_max and decompression to 0 in steps, each step relaxed to
//! mechanical equilibrium; compression to the working pressure P_w; shear at rate γ̇ (the wall
//! speed is V = γ̇ L_y(0), L_y(0) the gap when shear starts) for a duration. The measurement the
//! paper labels n is the shear after n − 1 training cycles: `training.cycles = n − 1`.

use serde::{Deserialize, Serialize};

use crate::error::{DaqError, Result};
use shearcell_sim::scene::limits::at_most;
use shearcell_sim::toml_input::number;

/// The protocol file's schema: one type, in the format crate, since every reader of a log reads
/// its `protocol` record back into it.
pub use shearcell_format::protocol::{
    Control, Criterion, Equilibrium, Preparation, ProtocolSpec, Sampling, Shear, Training,
};

/// Sampling rates accepted, Hz: from one sample in 1000 s to the sensor's 10 kHz × 100.
pub const RATE_RANGE_HZ: [f64; 2] = [1e-3, 1e6];
/// Longest rig time a protocol may take, s (30 days).
pub const MAX_RIG_TIME_S: f64 = 30.0 * 86_400.0;
/// Most equilibrium checks within one step's timeout.
pub const MAX_CHECKS_PER_STEP: f64 = 1e6;
/// Most pressure steps in one leg (training or the compression to P_w).
pub const MAX_STEPS_PER_LEG: f64 = 100_000.0;
/// Most `/sim/particles` pictures in one run.
pub const MAX_PARTICLE_PICTURES: f64 = 10_000.0;
/// Bytes a displacement sample takes in the log at most: a full-precision f64 in a compressed
/// batch (5.75 B measured on the kinematic rig's synthetic signal; a real sensor's 10 nm
/// quantisation gives 1.2 B).
const DISPLACEMENT_BYTES_MAX: f64 = 8.0;
/// Bytes a slow sample (stage, gauge) takes at most: one JSON message, uncompressed.
const SLOW_SAMPLE_BYTES_MAX: f64 = 100.0;

/// What a protocol can cost at most, from its rates and time-outs alone: every step waits its
/// whole time-out, the shear lasts its duration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Pressure steps held, each up to `equilibrium.timeout_s`.
    pub steps: usize,
    /// The longest rig time, s.
    pub rig_time_s: f64,
    /// The largest log, bytes (without `/sim/particles`).
    pub log_bytes: f64,
}

impl Bounds {
    /// The bounds of a spec (its plan's step count from `steps`).
    fn of(spec: &ProtocolSpec, steps: usize) -> Bounds {
        let rig_time_s = steps as f64 * spec.equilibrium.timeout_s + spec.shear.duration_s;
        let s = &spec.sampling;
        let log_bytes = rig_time_s
            * (s.displacement_hz * DISPLACEMENT_BYTES_MAX
                + (s.stage_hz + s.pressure_hz) * SLOW_SAMPLE_BYTES_MAX);
        Bounds {
            steps,
            rig_time_s,
            log_bytes,
        }
    }
}

/// What a phase does (the format crate's: the names `/protocol/phase` records).
pub use shearcell_format::PhaseKind;

/// One phase of the plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Phase {
    /// What it does.
    pub kind: PhaseKind,
    /// Training cycle it belongs to (1-based; 0 before and after training).
    pub cycle: u32,
    /// The pressure targets held in turn, each relaxed to equilibrium, N/m.
    pub pressure_targets_n_per_m: Vec<f64>,
    /// Fixed duration (the shear), s.
    pub duration_s: Option<f64>,
}

/// A validated protocol.
#[derive(Debug, Clone)]
pub struct Protocol {
    /// As written.
    pub spec: ProtocolSpec,
    /// The phases in order.
    pub plan: Vec<Phase>,
    /// What it can cost at most.
    pub bounds: Bounds,
}

/// Parse and validate protocol text; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<Protocol> {
    let spec: ProtocolSpec = shearcell_sim::toml_input::parse_toml(text)
        .map_err(|e| DaqError::invalid(file, e.field, e.message))?;
    from_spec(spec, file)
}

/// Validate a spec (one read from `file`, perhaps edited: a campaign sets the cycles, the rate
/// and P_w of each run) and plan it.
pub fn from_spec(spec: ProtocolSpec, file: &str) -> Result<Protocol> {
    validate(&spec, file)?;
    let plan = plan(&spec);
    let steps = plan.iter().map(|p| p.pressure_targets_n_per_m.len()).sum();
    let bounds = Bounds::of(&spec, steps);
    check_bounds(&spec, &bounds, file)?;
    Ok(Protocol { spec, plan, bounds })
}

/// Read, parse and validate a protocol file.
pub fn load(path: &std::path::Path) -> Result<Protocol> {
    let name = path.display().to_string();
    let text = shearcell_sim::toml_input::read_text(path).map_err(|source| DaqError::Io {
        path: name.clone(),
        source,
    })?;
    parse(&text, &name)
}

fn validate(s: &ProtocolSpec, file: &str) -> Result<()> {
    let positive = |field: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(DaqError::invalid(
                file,
                field,
                format!("expected a finite number > 0, got {}", number(v)),
            ))
        }
    };
    let non_negative = |field: &str, v: f64| {
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(DaqError::invalid(
                file,
                field,
                format!("expected a finite number ≥ 0, got {}", number(v)),
            ))
        }
    };
    non_negative(
        "preparation.initial_pressure_n_per_m",
        s.preparation.initial_pressure_n_per_m,
    )?;
    positive(
        "training.max_pressure_n_per_m",
        s.training.max_pressure_n_per_m,
    )?;
    if s.training.cycles > 10_000 {
        return Err(DaqError::invalid(
            file,
            "training.cycles",
            format!("expected at most 10000, got {}", s.training.cycles),
        ));
    }
    let step = match s.training.control {
        Control::PressureSteps { step_n_per_m } => {
            positive("training.control.step_n_per_m", step_n_per_m)?;
            step_n_per_m
        }
        Control::StageSteps {
            step_m,
            speed_m_per_s,
            pressure_step_n_per_m,
        } => {
            positive("training.control.step_m", step_m)?;
            positive("training.control.speed_m_per_s", speed_m_per_s)?;
            positive(
                "training.control.pressure_step_n_per_m",
                pressure_step_n_per_m,
            )?;
            pressure_step_n_per_m
        }
    };
    if step > s.training.max_pressure_n_per_m {
        return Err(DaqError::invalid(
            file,
            "training.control",
            format!(
                "the pressure step {step} exceeds P_max = {}",
                s.training.max_pressure_n_per_m
            ),
        ));
    }
    for (field, pressure) in [
        (
            "training.max_pressure_n_per_m",
            s.training.max_pressure_n_per_m,
        ),
        (
            "shear.working_pressure_n_per_m",
            s.shear.working_pressure_n_per_m,
        ),
    ] {
        positive(field, pressure)?;
        if !at_most(pressure / step, MAX_STEPS_PER_LEG) {
            return Err(DaqError::invalid(
                file,
                field,
                format!(
                    "{} N/m in steps of {} N/m is {:.3e} steps in one leg; at most {MAX_STEPS_PER_LEG} are accepted",
                    number(pressure),
                    number(step),
                    pressure / step
                ),
            ));
        }
    }
    if s.preparation.initial_pressure_n_per_m > s.training.max_pressure_n_per_m {
        return Err(DaqError::invalid(
            file,
            "preparation.initial_pressure_n_per_m",
            "exceeds training.max_pressure_n_per_m",
        ));
    }
    match s.equilibrium.criterion {
        Criterion::KineticEnergy { per_grain_j } => {
            positive("equilibrium.criterion.per_grain_j", per_grain_j)?
        }
        Criterion::ForceStable {
            tolerance_n_per_m,
            window_s,
        } => {
            positive("equilibrium.criterion.tolerance_n_per_m", tolerance_n_per_m)?;
            positive("equilibrium.criterion.window_s", window_s)?;
        }
    }
    positive(
        "equilibrium.check_interval_s",
        s.equilibrium.check_interval_s,
    )?;
    positive("equilibrium.timeout_s", s.equilibrium.timeout_s)?;
    if s.equilibrium.timeout_s < s.equilibrium.check_interval_s {
        return Err(DaqError::invalid(
            file,
            "equilibrium.timeout_s",
            "shorter than equilibrium.check_interval_s",
        ));
    }
    positive(
        "shear.working_pressure_n_per_m",
        s.shear.working_pressure_n_per_m,
    )?;
    non_negative("shear.rate_per_s", s.shear.rate_per_s)?;
    positive("shear.duration_s", s.shear.duration_s)?;
    let [w0, w1] = s.shear.averaging_window_s;
    if !(w0.is_finite() && w1.is_finite() && 0.0 <= w0 && w0 < w1 && w1 <= s.shear.duration_s) {
        return Err(DaqError::invalid(
            file,
            "shear.averaging_window_s",
            format!(
                "expected 0 ≤ start < end ≤ shear.duration_s = {}, got [{w0}, {w1}]",
                s.shear.duration_s
            ),
        ));
    }
    if !at_most(
        s.equilibrium.timeout_s / s.equilibrium.check_interval_s,
        MAX_CHECKS_PER_STEP,
    ) {
        return Err(DaqError::invalid(
            file,
            "equilibrium.check_interval_s",
            format!(
                "{} s is {:.3e} checks within timeout_s = {} s; at most {MAX_CHECKS_PER_STEP} are accepted",
                number(s.equilibrium.check_interval_s),
                s.equilibrium.timeout_s / s.equilibrium.check_interval_s,
                number(s.equilibrium.timeout_s)
            ),
        ));
    }
    let [lo, hi] = RATE_RANGE_HZ;
    for (field, hz) in [
        ("sampling.displacement_hz", s.sampling.displacement_hz),
        ("sampling.stage_hz", s.sampling.stage_hz),
        ("sampling.pressure_hz", s.sampling.pressure_hz),
    ] {
        if !(lo..=hi).contains(&hz) {
            return Err(DaqError::invalid(
                file,
                field,
                format!(
                    "expected a rate from {lo:e} to {hi:e} Hz, got {}",
                    number(hz)
                ),
            ));
        }
    }
    positive("sampling.max_log_gb", s.sampling.max_log_gb)?;
    match s.sampling.particles_interval_s {
        Some(interval) => positive("sampling.particles_interval_s", interval),
        None => Ok(()),
    }
}

/// Refuse a protocol whose longest run, or largest log, is beyond what a run may take.
fn check_bounds(s: &ProtocolSpec, b: &Bounds, file: &str) -> Result<()> {
    if !at_most(b.rig_time_s, MAX_RIG_TIME_S) {
        return Err(DaqError::invalid(
            file,
            if s.shear.duration_s > 0.5 * MAX_RIG_TIME_S {
                "shear.duration_s"
            } else {
                "equilibrium.timeout_s"
            },
            format!(
                "the run could take {:.3e} s of rig time ({} steps of up to timeout_s = {} s, then a shear of {} s); at most {MAX_RIG_TIME_S} s (30 days) are accepted",
                b.rig_time_s,
                b.steps,
                number(s.equilibrium.timeout_s),
                number(s.shear.duration_s)
            ),
        ));
    }
    let max_bytes = s.sampling.max_log_gb * 1e9;
    if !at_most(b.log_bytes, max_bytes) {
        return Err(DaqError::invalid(
            file,
            "sampling",
            format!(
                "the log could reach {:.1} GB ({:.3e} s of rig time at {} Hz of displacement, {} Hz of stage and {} Hz of gauge); \
                 at most sampling.max_log_gb = {} GB: lower the rates or the durations, or raise max_log_gb",
                b.log_bytes / 1e9,
                b.rig_time_s,
                s.sampling.displacement_hz,
                s.sampling.stage_hz,
                s.sampling.pressure_hz,
                s.sampling.max_log_gb
            ),
        ));
    }
    if let Some(interval) = s.sampling.particles_interval_s {
        if !at_most(b.rig_time_s / interval, MAX_PARTICLE_PICTURES) {
            return Err(DaqError::invalid(
                file,
                "sampling.particles_interval_s",
                format!(
                    "{} s over up to {:.3e} s of rig time is {:.3e} pictures of every particle; at most {MAX_PARTICLE_PICTURES} are accepted",
                    number(interval),
                    b.rig_time_s,
                    b.rig_time_s / interval
                ),
            ));
        }
    }
    Ok(())
}

/// Pressure targets from `from` to `to` (exclusive of `from`, inclusive of `to`) in steps.
fn ramp(from: f64, to: f64, step: f64) -> Vec<f64> {
    let n = ((to - from).abs() / step).ceil().max(1.0) as usize;
    (1..=n)
        .map(|k| {
            if k == n {
                to
            } else {
                from + (to - from) * k as f64 / n as f64
            }
        })
        .collect()
}

/// The phases of a validated protocol.
fn plan(s: &ProtocolSpec) -> Vec<Phase> {
    let step = match s.training.control {
        Control::PressureSteps { step_n_per_m } => step_n_per_m,
        Control::StageSteps {
            pressure_step_n_per_m,
            ..
        } => pressure_step_n_per_m,
    };
    let p0 = s.preparation.initial_pressure_n_per_m;
    let p_max = s.training.max_pressure_n_per_m;
    let phase = |kind, cycle, targets: Vec<f64>| Phase {
        kind,
        cycle,
        pressure_targets_n_per_m: targets,
        duration_s: None,
    };
    let mut phases = vec![phase(PhaseKind::Prepare, 0, vec![p0])];
    let mut p = p0;
    for cycle in 1..=s.training.cycles {
        phases.push(phase(PhaseKind::Compress, cycle, ramp(p, p_max, step)));
        phases.push(phase(PhaseKind::Decompress, cycle, ramp(p_max, 0.0, step)));
        p = 0.0;
    }
    phases.push(phase(
        PhaseKind::CompressToWorking,
        0,
        ramp(p, s.shear.working_pressure_n_per_m, step),
    ));
    if s.shear.clamp_compression_boundary {
        phases.push(phase(PhaseKind::Clamp, 0, vec![]));
    }
    phases.push(Phase {
        kind: PhaseKind::Shear,
        cycle: 0,
        pressure_targets_n_per_m: vec![],
        duration_s: Some(s.shear.duration_s),
    });
    phases
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramps_end_exactly_on_their_target() {
        assert_eq!(ramp(0.0, 10.0, 2.5), vec![2.5, 5.0, 7.5, 10.0]);
        assert_eq!(ramp(10.0, 0.0, 3.0), vec![7.5, 5.0, 2.5, 0.0]);
        assert_eq!(ramp(1.0, 1.0, 3.0), vec![1.0]);
    }
}
