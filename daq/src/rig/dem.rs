//! The simulated rig over the DEM engine: the protocol's pressure targets become the piston's
//! pressure, the shear drive the top wall's speed, and the devices are sampled on the simulated
//! clock (the displacement sensor at its 10 kHz of simulated time), in SI through the scene's
//! units. A run of this rig produces the same topics as the cell.

use shearcell_sim::{Scene, WallRole, World};

use super::{DisplacementBatcher, Rig, Sample};
use crate::error::{DaqError, Result};
use crate::protocol::{Criterion, Sampling};
use crate::schema::{Pressure, StagePosition};

/// Diagnostics rate, Hz of simulated time.
const DIAGNOSTICS_HZ: f64 = 10.0;

/// The DEM rig.
pub struct DemRig {
    world: World,
    scene: Scene,
    sampling: Sampling,
    /// The top wall's centre line at the start: the displacement sensor's zero, in d.
    sensor_zero: f64,
    target_n_per_m: f64,
    next: [u64; 3],
    batcher: DisplacementBatcher,
}

fn rig_error(message: String) -> DaqError {
    DaqError::Invalid {
        file: "<rig>".to_string(),
        field: "rig".to_string(),
        message,
    }
}

impl DemRig {
    /// Build the rig of a scene; it needs a piston (pressure control) as its top wall.
    pub fn new(scene: Scene, sampling: Sampling) -> Result<DemRig> {
        let world = World::new(&scene).map_err(|e| rig_error(e.to_string()))?;
        let Some(top) = world.state().body(WallRole::Top) else {
            return Err(rig_error(format!(
                "{}: the DEM rig needs a top wall (a piston)",
                scene.source
            )));
        };
        let sensor_zero = top.y;
        Ok(DemRig {
            world,
            scene,
            sampling,
            sensor_zero,
            target_n_per_m: 0.0,
            next: [0; 3],
            batcher: DisplacementBatcher::new(sampling.displacement_hz),
        })
    }

    fn sample_times(&self, k: usize) -> f64 {
        let rate = [
            self.sampling.displacement_hz,
            self.sampling.stage_hz,
            DIAGNOSTICS_HZ,
        ][k];
        self.next[k] as f64 / rate
    }

    fn emit(
        &mut self,
        k: usize,
        t_s: f64,
        sink: &mut dyn FnMut(&Sample) -> Result<()>,
    ) -> Result<()> {
        let u = self.scene.spec.units;
        let top_y = self
            .world
            .state()
            .body(WallRole::Top)
            .map_or(self.sensor_zero, |b| b.y);
        match k {
            0 => {
                if let Some(batch) = self.batcher.push(t_s, u.length_m(top_y - self.sensor_zero)) {
                    sink(&Sample::Displacement(batch))?;
                }
            }
            1 => {
                let o = self.world.observe();
                sink(&Sample::Pressure(Pressure {
                    t_s,
                    pressure_n_per_m: u.pressure_n_per_m(o.top_pressure.unwrap_or(0.0)),
                }))?;
                sink(&Sample::Stage(StagePosition {
                    t_s,
                    position_m: u.length_m(o.wall_gap.unwrap_or(0.0)),
                }))?;
            }
            _ => {
                let mut d = crate::sim_record::diagnostics(&self.scene, &self.world.observe());
                d.t_s = t_s;
                sink(&Sample::Diagnostics(d))?;
            }
        }
        self.next[k] += 1;
        Ok(())
    }
}

impl Rig for DemRig {
    fn time_s(&self) -> f64 {
        self.scene.spec.units.t_s(self.world.time())
    }

    fn gap_m(&self) -> f64 {
        self.scene
            .spec
            .units
            .length_m(self.world.observe().wall_gap.unwrap_or(0.0))
    }

    fn set_pressure_target(&mut self, pressure_n_per_m: f64) -> Result<()> {
        self.target_n_per_m = pressure_n_per_m;
        let p = self
            .scene
            .spec
            .units
            .pressure_from_n_per_m(pressure_n_per_m);
        self.world
            .set_piston_pressure(p)
            .map_err(|e| rig_error(format!("{}: {e}", self.scene.source)))
    }

    fn set_clamp(&mut self, clamped: bool) -> Result<()> {
        if clamped {
            return Err(rig_error(
                "the DEM rig's piston cannot be clamped (the lab's clamps are not modelled)"
                    .to_string(),
            ));
        }
        Ok(())
    }

    fn set_shear_speed(&mut self, speed_m_per_s: f64) -> Result<()> {
        let v = speed_m_per_s / self.scene.spec.units.velocity_m_per_s(1.0);
        self.world
            .set_shear_velocity(WallRole::Top, v)
            .map_err(|e| rig_error(e.to_string()))
    }

    fn advance(
        &mut self,
        duration_s: f64,
        sink: &mut dyn FnMut(&Sample) -> Result<()>,
    ) -> Result<()> {
        let end = self.time_s() + duration_s.max(0.0);
        loop {
            // Every device whose next sample is due now takes it, on the simulated clock.
            let now = self.time_s();
            for k in 0..3 {
                while self.sample_times(k) <= now {
                    let t = self.sample_times(k);
                    self.emit(k, t, sink)?;
                }
            }
            if now >= end {
                return Ok(());
            }
            self.world
                .step()
                .map_err(|e| rig_error(format!("{}: {e}", self.scene.source)))?;
        }
    }

    fn at_equilibrium(&self, criterion: &Criterion) -> bool {
        let u = self.scene.spec.units;
        match *criterion {
            Criterion::KineticEnergy { per_grain_j } => {
                let n = self.world.state().particles.n_grains.max(1) as f64;
                let ke = self.world.observe().kinetic_energy + self.world.wall_kinetic_energy();
                u.energy_j(ke) / n < per_grain_j
            }
            Criterion::ForceStable {
                tolerance_n_per_m, ..
            } => {
                let p = u.pressure_n_per_m(self.world.observe().top_pressure.unwrap_or(0.0));
                (p - self.target_n_per_m).abs() < tolerance_n_per_m
            }
        }
    }
}
