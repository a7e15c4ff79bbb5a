//! The rig: the devices of the cell as the protocol executor sees them (compression boundary
//! under a pressure target, clamps, shear drive) and the samples they produce. Backends: the
//! simulated rig's fidelities ([`crate::simulated`]) in process, and the cell (or the simulated
//! rig behind a pseudo-terminal) over serial ports ([`crate::serial`]).

use crate::error::Result;
use crate::run::protocol::Criterion;
use shearcell_format::messages::{
    DisplacementBatch, Pressure, RigState, SimDiagnostics, SimParticles, StagePosition,
};

/// The stage's force-feedback dead band, as a fraction of the protocol's pressure step: it holds
/// once the gauge is within ±5% of a step of the target.
pub const STAGE_BAND: f64 = 0.05;

/// Gauge readings kept for the force-stable criterion (10 s at 100 Hz).
const GAUGE_HISTORY: usize = 1000;

/// The gauge's recent readings, for the force-stable criterion.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct GaugeHistory {
    readings: std::collections::VecDeque<(f64, f64)>,
}

impl GaugeHistory {
    /// Add the reading taken at `t_s`.
    pub fn push(&mut self, t_s: f64, pressure_n_per_m: f64) {
        self.readings.push_back((t_s, pressure_n_per_m));
        while self.readings.len() > GAUGE_HISTORY {
            self.readings.pop_front();
        }
    }

    /// The latest reading.
    pub fn last(&self) -> Option<f64> {
        self.readings.back().map(|&(_, p)| p)
    }

    /// Whether every reading of the last `window_s` before `now_s` is within `tolerance` of
    /// `target`, and the readings cover the whole window.
    pub fn stable(&self, now_s: f64, target: f64, tolerance: f64, window_s: f64) -> bool {
        let mut recent = self
            .readings
            .iter()
            .rev()
            .take_while(|(t, _)| *t >= now_s - window_s);
        let covered = self
            .readings
            .iter()
            .rev()
            .nth(recent.clone().count())
            .is_some_and(|(t, _)| *t < now_s - window_s);
        covered && recent.all(|(_, p)| (p - target).abs() < tolerance)
    }
}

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
    /// The rig's state: clamps, interlocks and the link's counters (the serial rig).
    State(RigState),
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
    /// The rig's state now for `/rig/state` (the serial rig fills in its link's counters).
    fn rig_state(&self) -> RigState {
        RigState {
            t_s: self.time_s(),
            ..RigState::default()
        }
    }
    /// The stage's force feedback (a stage rig's): steps of `step_m` at most one per
    /// `step_m / speed_m_per_s`, holding the gauge within `band_n_per_m` of the target. Rigs
    /// whose boundary takes the pressure directly ignore it.
    fn configure_stage(
        &mut self,
        _step_m: f64,
        _band_n_per_m: f64,
        _speed_m_per_s: f64,
    ) -> Result<()> {
        Ok(())
    }
    /// How the rig's link did, in a line for the end of a run (the serial rig; `None` in
    /// process).
    fn link_summary(&self) -> Option<String> {
        None
    }
    /// Stop every motion now, because of `cause` (an interlock, an e-stop, an error): the run
    /// is ending. The simulated rigs stop the shear drive; the serial rig sends the e-stop.
    fn stop_all(&mut self, _cause: &str) -> Result<()> {
        self.set_shear_speed(0.0)
    }
}
