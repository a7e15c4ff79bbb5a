//! The simulated rig over the DEM engine: the protocol's pressure targets become the piston's
//! pressure, the shear drive the top wall's speed, and the devices are sampled on the simulated
//! clock (the displacement sensor at its 10 kHz of simulated time), in SI through the scene's
//! units. A run of this rig produces the same topics as the cell.
//!
//! The top wall is the one moving boundary, compressing and shearing as in the paper's
//! simulations. A piston takes the pressure target directly; a stage (the lab's compression
//! boundary) moves in the protocol's steps under force feedback until the gauge reaches the
//! target, then holds. Clamping holds the top wall rigid (the lab's two-boundary geometry, with the
//! shear boundary on soft springs, is not modelled: a clamped DEM cell shears at constant volume).
//! The displacement sensor reads the top wall's travel from where it was when the rig started
//! (a campaign's measurement starts at its branch point).

use shearcell_sim::state::BodyMotion;
use shearcell_sim::{Scene, Snapshot, WallRole, World};

use super::{DisplacementBatcher, Rig, Sample};
use crate::error::{DaqError, Result};
use crate::protocol::{Control, Criterion, Sampling};
use crate::schema::{Pressure, SimParticles, StagePosition};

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
    next: [u64; 4],
    batcher: DisplacementBatcher,
    /// Stage step under force feedback, d (stage scenes).
    stage_step: f64,
    /// Where the stage is heading: −1 compressing, +1 releasing, 0 holding.
    stage_direction: f64,
    /// The top wall's motion before it was clamped.
    unclamped: Option<BodyMotion>,
}

fn rig_error(message: String) -> DaqError {
    DaqError::Invalid {
        file: "<rig>".to_string(),
        field: "rig".to_string(),
        message,
    }
}

impl DemRig {
    /// Build the rig of a scene; its top wall must be a piston or a stage. `control` is the
    /// protocol's: a stage scene needs stage steps, a piston scene pressure steps.
    pub fn new(scene: Scene, sampling: Sampling, control: Control) -> Result<DemRig> {
        let world = World::new(&scene).map_err(|e| rig_error(e.to_string()))?;
        DemRig::over(scene, world, sampling, control)
    }

    /// A rig continuing from a snapshot of a world built from `scene` (a campaign's branch).
    pub fn resume(
        scene: Scene,
        snapshot: Snapshot,
        sampling: Sampling,
        control: Control,
    ) -> Result<DemRig> {
        let world = World::restore(snapshot).map_err(|e| rig_error(e.to_string()))?;
        DemRig::over(scene, world, sampling, control)
    }

    fn over(scene: Scene, world: World, sampling: Sampling, control: Control) -> Result<DemRig> {
        let Some(top) = world.state().body(WallRole::Top) else {
            return Err(rig_error(format!(
                "{}: the DEM rig needs a top wall (a piston or a stage)",
                scene.source
            )));
        };
        let stage_step = match (top.motion, control) {
            (BodyMotion::Piston { .. }, Control::PressureSteps { .. }) => 0.0,
            (BodyMotion::Stage { .. }, Control::StageSteps { step_m, .. }) => {
                step_m / scene.spec.units.length_m(1.0)
            }
            (motion, _) => {
                return Err(rig_error(format!(
                    "{}: the scene's top wall ({}) does not match the protocol's training.control \
                     (pressure_steps needs a piston, stage_steps a stage)",
                    scene.source,
                    match motion {
                        BodyMotion::Piston { .. } => "a piston",
                        BodyMotion::Stage { .. } => "a stage",
                        BodyMotion::Fixed => "a fixed lid",
                    }
                )))
            }
        };
        let sensor_zero = top.y;
        // Samples continue on the grid of the rig's clock from where the world is.
        let t_s = scene.spec.units.t_s(world.time());
        let next = DemRig::rates(&sampling).map(|r| (t_s * r).ceil() as u64);
        Ok(DemRig {
            world,
            scene,
            sampling,
            sensor_zero,
            target_n_per_m: 0.0,
            next,
            batcher: DisplacementBatcher::new(sampling.displacement_hz),
            stage_step,
            stage_direction: 0.0,
            unclamped: None,
        })
    }

    /// The whole state now, to branch measurements from.
    pub fn snapshot(&self) -> Snapshot {
        self.world.snapshot()
    }

    /// The engine's observables now.
    pub fn observe(&self) -> shearcell_sim::Observables {
        self.world.observe()
    }

    /// The gauge: force per length on the top wall, m g / d.
    fn gauge(&self) -> f64 {
        self.world
            .state()
            .body(WallRole::Top)
            .map_or(0.0, |b| b.contact_fy / self.scene.config.width)
    }

    /// Force feedback: when the stage has arrived, stop if the gauge has reached the target,
    /// else take the next step.
    fn stage_feedback(&mut self) -> Result<()> {
        let Some(top) = self.world.state().body(WallRole::Top) else {
            return Ok(());
        };
        let BodyMotion::Stage { target_y, .. } = top.motion else {
            return Ok(());
        };
        if self.stage_direction == 0.0 || top.y != target_y {
            return Ok(());
        }
        let target = self
            .scene
            .spec
            .units
            .pressure_from_n_per_m(self.target_n_per_m);
        let p = self.gauge();
        let reached = if self.stage_direction < 0.0 {
            p >= target
        } else {
            p <= target
        };
        if reached {
            self.stage_direction = 0.0;
            return Ok(());
        }
        self.world
            .set_stage_target(target_y + self.stage_direction * self.stage_step)
            .map_err(|e| rig_error(e.to_string()))
    }

    /// The rates of the rig's streams, Hz: displacement, stage and gauge, diagnostics,
    /// particles (0: not recorded).
    fn rates(sampling: &Sampling) -> [f64; 4] {
        [
            sampling.displacement_hz,
            sampling.stage_hz,
            DIAGNOSTICS_HZ,
            sampling.particles_interval_s.map_or(0.0, |s| 1.0 / s),
        ]
    }

    fn sample_times(&self, k: usize) -> f64 {
        let rate = DemRig::rates(&self.sampling)[k];
        if rate > 0.0 {
            self.next[k] as f64 / rate
        } else {
            f64::INFINITY
        }
    }

    /// Every particle now, in SI.
    fn particles(&self, t_s: f64) -> SimParticles {
        let u = self.scene.spec.units;
        let p = &self.world.state().particles;
        let si = |v: &[f64]| v.iter().map(|&x| u.length_m(x)).collect::<Vec<f64>>();
        SimParticles {
            t_s,
            x_m: si(&p.x),
            y_m: si(&p.y),
            radius_m: si(&p.radius),
            kind: (0..p.len()).map(|i| u8::from(i >= p.n_grains)).collect(),
        }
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
            2 => {
                let mut d = crate::sim_record::diagnostics(&self.scene, &self.world.observe());
                d.t_s = t_s;
                sink(&Sample::Diagnostics(d))?;
            }
            _ => sink(&Sample::Particles(self.particles(t_s)))?,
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
        if self.unclamped.is_some() {
            return Err(rig_error(
                "a pressure target was set while the compression boundary is clamped".to_string(),
            ));
        }
        self.target_n_per_m = pressure_n_per_m;
        let p = self
            .scene
            .spec
            .units
            .pressure_from_n_per_m(pressure_n_per_m);
        if self.stage_step > 0.0 {
            let gauge = self.gauge();
            self.stage_direction = if gauge < p {
                -1.0
            } else if gauge > p {
                1.0
            } else {
                0.0
            };
            return Ok(());
        }
        self.world
            .set_piston_pressure(p)
            .map_err(|e| rig_error(format!("{}: {e}", self.scene.source)))
    }

    fn set_clamp(&mut self, clamped: bool) -> Result<()> {
        let motion = match (clamped, self.unclamped.take()) {
            (true, None) => BodyMotion::Fixed,
            (false, Some(released)) => released,
            // Already in the state asked for.
            (_, already) => {
                self.unclamped = already;
                return Ok(());
            }
        };
        let before = self
            .world
            .set_wall_motion(WallRole::Top, motion)
            .map_err(|e| rig_error(e.to_string()))?;
        if clamped {
            self.stage_direction = 0.0;
            self.unclamped = Some(before);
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
            for k in 0..4 {
                while self.sample_times(k) <= now {
                    let t = self.sample_times(k);
                    self.emit(k, t, sink)?;
                }
            }
            if now >= end {
                return Ok(());
            }
            if self.stage_step > 0.0 {
                self.stage_feedback()?;
            }
            self.world
                .step()
                .map_err(|e| rig_error(format!("{}: {e}", self.scene.source)))?;
        }
    }

    fn packing_fraction(&self) -> Option<f64> {
        Some(self.world.observe().packing_fraction)
    }

    fn at_equilibrium(&self, criterion: &Criterion) -> bool {
        if self.stage_direction != 0.0 {
            // The stage is still stepping towards its target.
            return false;
        }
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
