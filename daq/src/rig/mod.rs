//! The rig: the devices of the cell as the protocol executor sees them (compression boundary
//! under a pressure target, clamps, shear drive) and the samples they produce. Backends: the
//! simulated rig's fidelities ([`kinematic`], [`analytic`], [`dem`]); the serial rig comes with
//! its issue.

pub mod analytic;
pub mod dem;
pub mod kinematic;

use crate::error::Result;
use crate::protocol::Criterion;
use crate::schema::{DisplacementBatch, Pressure, SimDiagnostics, SimParticles, StagePosition};

/// Samples per displacement message (docs/log-format.md: chosen by measurement).
pub const DISPLACEMENT_BATCH: usize = 100;

/// Gathers the displacement sensor's samples into messages of [`DISPLACEMENT_BATCH`].
#[derive(Debug, Clone)]
pub struct DisplacementBatcher {
    rate_hz: f64,
    t0_s: f64,
    samples: Vec<f64>,
}

impl DisplacementBatcher {
    /// A batcher for a sensor sampled at `rate_hz`.
    pub fn new(rate_hz: f64) -> DisplacementBatcher {
        DisplacementBatcher {
            rate_hz,
            t0_s: 0.0,
            samples: Vec::with_capacity(DISPLACEMENT_BATCH),
        }
    }

    /// The samples held back, as a (short) batch: at the end of a phase nothing may wait for
    /// the batch to fill.
    pub fn take(&mut self) -> Option<DisplacementBatch> {
        (!self.samples.is_empty()).then(|| DisplacementBatch {
            t_s: self.t0_s,
            sample_rate_hz: self.rate_hz,
            displacement_m: std::mem::replace(
                &mut self.samples,
                Vec::with_capacity(DISPLACEMENT_BATCH),
            ),
        })
    }

    /// Hand the samples held back to `sink`, as a displacement sample (a rig's [`Rig::flush`]).
    pub fn flush(&mut self, sink: &mut dyn FnMut(&Sample) -> Result<()>) -> Result<()> {
        match self.take() {
            Some(batch) => sink(&Sample::Displacement(batch)),
            None => Ok(()),
        }
    }

    /// Add the sample taken at `t_s`; returns the batch it completes, if it does.
    pub fn push(&mut self, t_s: f64, displacement_m: f64) -> Option<DisplacementBatch> {
        if self.samples.is_empty() {
            self.t0_s = t_s;
        }
        self.samples.push(displacement_m);
        if self.samples.len() == DISPLACEMENT_BATCH {
            self.take()
        } else {
            None
        }
    }
}

/// One sample from the rig.
#[derive(Debug, Clone, PartialEq)]
pub enum Sample {
    /// Displacement sensor batch.
    Displacement(DisplacementBatch),
    /// Stage position.
    Stage(StagePosition),
    /// Force gauge.
    Pressure(Pressure),
    /// Simulated rigs: engine diagnostics.
    Diagnostics(SimDiagnostics),
    /// Simulated rigs: every particle (on request).
    Particles(SimParticles),
}

/// The cell, whatever drives it. All times are the rig's clock (real time on the cell, simulated
/// time on the simulated rig): the executor never waits on the wall clock.
pub trait Rig {
    /// The rig's clock, s since the run started.
    fn time_s(&self) -> f64;
    /// The gap between the boundaries L_y, m.
    fn gap_m(&self) -> f64;
    /// Hold the compression boundary at this line pressure (a piston's pressure, or the stage's
    /// force-feedback target).
    fn set_pressure_target(&mut self, pressure_n_per_m: f64) -> Result<()>;
    /// Clamp or release the compression boundary.
    fn set_clamp(&mut self, clamped: bool) -> Result<()>;
    /// Drive the shear boundary at this speed.
    fn set_shear_speed(&mut self, speed_m_per_s: f64) -> Result<()>;
    /// Run for `duration_s` of the rig's clock, passing every sample to `sink`.
    fn advance(
        &mut self,
        duration_s: f64,
        sink: &mut dyn FnMut(&Sample) -> Result<()>,
    ) -> Result<()>;
    /// Hand over every sample held back (a partial displacement batch); the executor calls it
    /// at the end of each phase, so a run's last samples are never left behind.
    fn flush(&mut self, sink: &mut dyn FnMut(&Sample) -> Result<()>) -> Result<()>;
    /// Whether the cell is at rest by `criterion` now.
    fn at_equilibrium(&self, criterion: &Criterion) -> bool;
    /// The packing fraction now, where the rig knows it (simulated rigs; the cell's comes from
    /// the analysis of the gap and the sample metadata).
    fn packing_fraction(&self) -> Option<f64> {
        None
    }
}
