//! The protocol executor: drives a [`Rig`] through a protocol's plan on the rig's clock,
//! records every sample and a `/protocol/phase` event at each phase start, step and end (the
//! end with its reason: `completed`, or whatever ended the run there).

use crate::error::Result;
use crate::run::protocol::{Phase, PhaseKind, Protocol};
use crate::run::rig::{Rig, Sample};
use shearcell_format::messages::{PhaseEvent, ProtocolPhase, RigState, ShearDrive};
use shearcell_format::LogWriter;

/// One pressure step as it ended: what the boundary held and where it was.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepRecord {
    /// The phase the step belongs to.
    pub kind: PhaseKind,
    /// Its training cycle (0 outside training).
    pub cycle: u32,
    /// The pressure target held, N/m.
    pub target_n_per_m: f64,
    /// The gap L_y when the step ended, m.
    pub gap_m: f64,
    /// The packing fraction then, where the rig knows it (simulated rigs).
    pub packing_fraction: Option<f64>,
    /// Whether the equilibrium criterion held.
    pub settled: bool,
    /// How long the step held, s of the rig's clock.
    pub rig_time_s: f64,
    /// Wall time the step took, s (measured, so never the same twice: compare the others).
    pub wall_time_s: f64,
}

/// How a protocol run went (kept in a training's checkpoint, so that a resumed training's
/// summary is the uninterrupted one's).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Execution {
    /// Phases run.
    pub phases: usize,
    /// Pressure steps held.
    pub steps: usize,
    /// Steps whose equilibrium criterion timed out.
    pub unsettled_steps: usize,
    /// The gap when shear started, L_y(0), m (0 if the phases run had no shear).
    pub shear_gap_m: f64,
    /// The rig's clock when shear started, s (0 if the phases run had no shear).
    pub shear_start_t_s: f64,
    /// Every pressure step in order.
    pub step_records: Vec<StepRecord>,
    /// The rig's clock at the end, s.
    pub end_t_s: f64,
}

/// Record one sample of the rig on its topic.
pub fn record(log: &mut LogWriter, sample: &Sample) -> Result<()> {
    match sample {
        Sample::Displacement(m) => log.log(m),
        Sample::Stage(m) => log.log(m),
        Sample::Pressure(m) => log.log(m),
        Sample::Diagnostics(m) => log.log(m),
        Sample::Particles(m) => log.log_particles(m),
        Sample::State(m) => log.log(m),
    }?;
    Ok(())
}

/// What a phase's `end` event gives as its reason when the phase ran to its end.
pub const COMPLETED: &str = "completed";

/// Log a `/protocol/phase` event now.
fn event(
    log: &mut LogWriter,
    rig: &dyn Rig,
    phase: &Phase,
    what: PhaseEvent,
    target: f64,
    settled: bool,
    reason: &str,
) -> Result<()> {
    Ok(log.log(&ProtocolPhase {
        t_s: rig.time_s(),
        cycle: phase.cycle,
        phase: phase.kind,
        event: what,
        target_pressure_n_per_m: target,
        settled,
        reason: reason.to_string(),
    })?)
}

/// Run `protocol` on `rig`, recording into `log`. Each pressure step is held until the
/// protocol's equilibrium criterion holds (checked every `check_interval_s` of the rig's clock)
/// or `timeout_s` passes; a step that times out is logged as unsettled and the protocol goes on.
pub fn execute(protocol: &Protocol, rig: &mut dyn Rig, log: &mut LogWriter) -> Result<Execution> {
    let mut run = Execution::default();
    execute_phases(protocol, &protocol.plan, rig, log, &mut run)?;
    Ok(run)
}

/// Run `protocol` as a whole run on `rig`: on any error (an interlock, an e-stop, a failed
/// device) every motion is stopped, `/shear/drive` records the drive's stop (speed 0) and
/// `/rig/state` the cause before the error is returned; the caller then finishes the log.
pub fn execute_safely(
    protocol: &Protocol,
    rig: &mut dyn Rig,
    log: &mut LogWriter,
) -> Result<Execution> {
    let result = execute(protocol, rig, log);
    if let Err(e) = &result {
        let cause = e.to_string();
        // Best effort: the error being reported matters more than a failure to report it.
        let _ = rig.stop_all(&cause);
        // What stop_all commanded, as the run's own commands are recorded.
        let _ = log.log(&ShearDrive {
            t_s: rig.time_s(),
            speed_m_per_s: 0.0,
        });
        let _ = log.log(&RigState {
            interlock: cause,
            note: "every motion stopped: the drive at 0 m/s, the stage held where it is"
                .to_string(),
            ..rig.rig_state()
        });
    }
    result
}

/// Run some of a protocol's phases (campaigns run the training and each measurement apart,
/// branching from snapshots in between), adding to `run`.
pub fn execute_phases(
    protocol: &Protocol,
    phases: &[Phase],
    rig: &mut dyn Rig,
    log: &mut LogWriter,
    run: &mut Execution,
) -> Result<()> {
    for phase in phases {
        // A stop can come with any message, the start event and the phase's last samples
        // included: whatever was recorded of the phase, it ends in the log, saying why.
        let ran = event(log, rig, phase, PhaseEvent::Start, 0.0, false, "")
            .and_then(|()| execute_phase(protocol, phase, rig, log, run))
            .and_then(|()| rig.flush(&mut |s| record(log, s)));
        if let Err(e) = ran {
            // Best effort, as the error matters more.
            let _ = rig.flush(&mut |s| record(log, s));
            let _ = event(log, rig, phase, PhaseEvent::End, 0.0, false, &e.to_string());
            return Err(e);
        }
        // A stop that comes with this event finds the phase completed: the log says so, and
        // the rig's state after it gives the stop.
        event(log, rig, phase, PhaseEvent::End, 0.0, false, COMPLETED)?;
        run.phases += 1;
    }
    run.end_t_s = rig.time_s();
    Ok(())
}

/// One phase, from its start event to its end (not included).
fn execute_phase(
    protocol: &Protocol,
    phase: &Phase,
    rig: &mut dyn Rig,
    log: &mut LogWriter,
    run: &mut Execution,
) -> Result<()> {
    let eq = protocol.spec.equilibrium;
    match phase.kind {
        PhaseKind::Clamp => {
            rig.set_clamp(true)?;
            log.log(&RigState {
                compression_clamped: true,
                ..rig.rig_state()
            })?;
        }
        PhaseKind::Shear => {
            run.shear_gap_m = rig.gap_m();
            run.shear_start_t_s = rig.time_s();
            let speed = protocol.spec.shear.rate_per_s * run.shear_gap_m;
            rig.set_shear_speed(speed)?;
            log.log(&ShearDrive {
                t_s: rig.time_s(),
                speed_m_per_s: speed,
            })?;
            rig.advance(phase.duration_s.unwrap_or(0.0), &mut |s| record(log, s))?;
            rig.set_shear_speed(0.0)?;
            log.log(&ShearDrive {
                t_s: rig.time_s(),
                speed_m_per_s: 0.0,
            })?;
        }
        PhaseKind::Prepare
        | PhaseKind::Compress
        | PhaseKind::Decompress
        | PhaseKind::CompressToWorking => {
            for &target in &phase.pressure_targets_n_per_m {
                let wall_started = std::time::Instant::now();
                rig.set_pressure_target(target)?;
                let started = rig.time_s();
                let settled = loop {
                    rig.advance(eq.check_interval_s, &mut |s| record(log, s))?;
                    if rig.at_equilibrium(&eq.criterion) {
                        break true;
                    }
                    if rig.time_s() - started >= eq.timeout_s {
                        break false;
                    }
                };
                run.steps += 1;
                run.unsettled_steps += usize::from(!settled);
                run.step_records.push(StepRecord {
                    kind: phase.kind,
                    cycle: phase.cycle,
                    target_n_per_m: target,
                    gap_m: rig.gap_m(),
                    packing_fraction: rig.packing_fraction(),
                    settled,
                    rig_time_s: rig.time_s() - started,
                    wall_time_s: wall_started.elapsed().as_secs_f64(),
                });
                event(log, rig, phase, PhaseEvent::Step, target, settled, "")?;
            }
        }
    }
    Ok(())
}
