//! The kinematic simulated rig: no physics. Commands are echoed with a first-order lag, signals
//! are synthetic (a linear elastic gap, a sinusoidal dilation while shearing). For plumbing tests:
//! it runs a whole protocol in milliseconds and produces every topic at its sampling rate.

use crate::error::Result;
use crate::run::protocol::{Criterion, Sampling};
use crate::run::rig::{DisplacementBatcher, Rig, Sample};
use shearcell_format::messages::{Pressure, StagePosition};

/// The kinematic rig's state.
#[derive(Debug, Clone)]
pub struct KinematicRig {
    sampling: Sampling,
    t_s: f64,
    pressure_n_per_m: f64,
    target_n_per_m: f64,
    /// Response time of the pressure to a new target, s.
    lag_s: f64,
    /// Gap at zero pressure, m.
    gap0_m: f64,
    /// Gap change per unit pressure, m per N/m.
    compliance_m_per_n_per_m: f64,
    clamped: bool,
    shear_speed_m_per_s: f64,
    shear_started_s: f64,
    /// Samples taken so far of each stream (their times are k / rate, so nothing drifts).
    slow_samples: u64,
    displacement_samples: u64,
    batcher: DisplacementBatcher,
}

impl KinematicRig {
    /// A rig sampling at `sampling`, with a 1 m gap at rest and a 10 µm per N/m compliance.
    pub fn new(sampling: Sampling) -> KinematicRig {
        KinematicRig {
            sampling,
            t_s: 0.0,
            pressure_n_per_m: 0.0,
            target_n_per_m: 0.0,
            lag_s: 0.01,
            gap0_m: 1.0,
            compliance_m_per_n_per_m: 1e-5,
            clamped: false,
            shear_speed_m_per_s: 0.0,
            shear_started_s: 0.0,
            slow_samples: 0,
            displacement_samples: 0,
            batcher: DisplacementBatcher::new(sampling.displacement_hz),
        }
    }

    fn displacement_at(&self, t: f64) -> f64 {
        if self.shear_speed_m_per_s == 0.0 {
            return 0.0;
        }
        // A dilation that rises to 10 µm and oscillates at 2 Hz around it.
        let s = t - self.shear_started_s;
        1e-5 * (1.0 - (-s).exp()) + 1e-6 * (2.0 * std::f64::consts::PI * 2.0 * s).sin()
    }
}

impl Rig for KinematicRig {
    fn time_s(&self) -> f64 {
        self.t_s
    }

    fn gap_m(&self) -> f64 {
        self.gap0_m - self.compliance_m_per_n_per_m * self.pressure_n_per_m
    }

    fn set_pressure_target(&mut self, pressure_n_per_m: f64) -> Result<()> {
        if !self.clamped {
            self.target_n_per_m = pressure_n_per_m;
        }
        Ok(())
    }

    fn set_clamp(&mut self, clamped: bool) -> Result<()> {
        self.clamped = clamped;
        Ok(())
    }

    fn set_shear_speed(&mut self, speed_m_per_s: f64) -> Result<()> {
        if self.shear_speed_m_per_s == 0.0 && speed_m_per_s != 0.0 {
            self.shear_started_s = self.t_s;
        }
        self.shear_speed_m_per_s = speed_m_per_s;
        Ok(())
    }

    fn advance(
        &mut self,
        duration_s: f64,
        sink: &mut dyn FnMut(&Sample) -> Result<()>,
    ) -> Result<()> {
        let end = self.t_s + duration_s.max(0.0);
        let (slow_dt, fast_dt) = (
            1.0 / self.sampling.stage_hz,
            1.0 / self.sampling.displacement_hz,
        );
        loop {
            let t_slow = self.slow_samples as f64 * slow_dt;
            let t_fast = self.displacement_samples as f64 * fast_dt;
            let t = t_slow.min(t_fast);
            if t > end {
                break;
            }
            // First-order approach of the pressure to its target.
            let relax = (-(t - self.t_s).max(0.0) / self.lag_s).exp();
            self.pressure_n_per_m =
                self.target_n_per_m + (self.pressure_n_per_m - self.target_n_per_m) * relax;
            self.t_s = t;
            if t_fast <= t_slow {
                self.displacement_samples += 1;
                if let Some(batch) = self.batcher.push(t, self.displacement_at(t)) {
                    sink(&Sample::Displacement(batch))?;
                }
            } else {
                sink(&Sample::Pressure(Pressure {
                    t_s: t,
                    pressure_n_per_m: self.pressure_n_per_m,
                }))?;
                sink(&Sample::Stage(StagePosition {
                    t_s: t,
                    position_m: self.gap_m(),
                }))?;
                self.slow_samples += 1;
            }
        }
        self.t_s = end;
        Ok(())
    }

    fn flush(&mut self, sink: &mut dyn FnMut(&Sample) -> Result<()>) -> Result<()> {
        self.batcher.flush(sink)
    }

    fn at_equilibrium(&self, criterion: &Criterion) -> bool {
        let off = (self.pressure_n_per_m - self.target_n_per_m).abs();
        match *criterion {
            Criterion::ForceStable {
                tolerance_n_per_m, ..
            } => off < tolerance_n_per_m,
            // No grains to be at rest: settled when the pressure is on target to 0.1%.
            Criterion::KineticEnergy { .. } => off <= 1e-3 * self.target_n_per_m.abs().max(1.0),
        }
    }
}
