//! The simulated rig over the DEM engine: the protocol's pressure targets become the piston's
//! pressure, the shear drive the top wall's speed, and the devices are sampled on the simulated
//! clock (the displacement sensor at its 10 kHz of simulated time), in SI through the scene's
//! units. A run of this rig produces the same topics as the cell.
//!
//! The top wall is the one moving boundary, compressing and shearing as in the paper's
//! simulations. A piston takes the pressure target directly; a stage (the lab's compression
//! boundary) moves in the protocol's steps under force feedback, holding the gauge within a dead
//! band of the target. The stage travels at the scene's speed (the protocol's stage speed is the
//! cell's). Clamping holds the top wall rigid (the lab's two-boundary geometry, with the
//! shear boundary on soft springs, is not modelled: a clamped DEM cell shears at constant volume).
//! The displacement sensor reads the top wall's travel from where it was when the rig started
//! (a campaign's measurement starts at its branch point).

use shearcell_sim::state::BodyMotion;
use shearcell_sim::{Scene, Snapshot, WallRole, World};

use crate::error::{DaqError, Result};
use crate::run::protocol::{Control, Criterion, Sampling};
use crate::run::rig::{DisplacementBatcher, GaugeHistory, Rig, Sample, STAGE_BAND};
use shearcell_format::messages::{Pressure, SimParticles, StagePosition};

/// The most the shear drive may move the top wall in one time step, in small-grain diameters d.
/// Beyond it a wall particle crosses a sizeable part of a contact's overlap range (≈ 10⁻³ d at
/// the paper's pressures) in a step or two, so the contacts are not resolved and the run blows
/// up mid-shear ("escaped the cell"). The paper's shear moves the wall about 10⁻⁵ d a step, a
/// thousand times less.
pub const MAX_WALL_STEP_D: f64 = 0.01;

/// Refuse a shear whose wall, driven at `speed_m_per_s`, would move more than
/// [`MAX_WALL_STEP_D`] (or not a number) in a time step `dt` (engine units) of the scene
/// `scene` on its `units`, naming the field of the protocol `protocol_file`.
pub(crate) fn check_wall_step(
    speed_m_per_s: f64,
    units: &shearcell_sim::units::Scales,
    dt: f64,
    protocol_file: &str,
    scene: &str,
) -> Result<()> {
    let step_d = speed_m_per_s.abs() / units.velocity_m_per_s(1.0) * dt;
    if step_d <= MAX_WALL_STEP_D {
        return Ok(());
    }
    Err(DaqError::invalid(
        protocol_file,
        "shear.rate_per_s",
        format!(
            "the shear drive's speed V = γ̇ L_y = {speed_m_per_s:.3e} m/s would move the top wall \
             {step_d:.3e} d a time step on {scene}, more than the {MAX_WALL_STEP_D} d a step its \
             contacts are resolved at; lower the rate"
        ),
    ))
}

/// Diagnostics rate, Hz of simulated time.
const DIAGNOSTICS_HZ: f64 = 10.0;

/// With worker threads, the engine steps a rig runs on them at a stretch, its samples held
/// until the stretch ends. Each entry into the workers from this thread is a hand-off and a
/// wake-up (futex calls, and idle workers yielding to the OS while they wait), which the rig paid
/// at every device sample (17 steps apart at 10 kHz in the paper's scene); 2 048 steps are
/// about 0.1 s of wall time for 4 000 disks, so a live dashboard still sees the run move.
const HANDOFF_STEPS: u64 = 2048;

/// The most steps [`DemRig::steps_to`] counts ahead for one batch (a run with no sample due for
/// longer takes several batches): the count costs an add and a compare a step.
const MAX_BATCH_STEPS: u64 = 1 << 16;

/// The stage's force feedback, in the engine's units (all zero for a piston).
#[derive(Debug, Clone, Copy, Default)]
struct StageControl {
    /// Step, d.
    step: f64,
    /// Dead band half-width, m g/d.
    band: f64,
    /// Shortest time between steps in contact, √(d/g).
    period: f64,
}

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
    /// Stage step under force feedback, d (stage scenes; 0 for a piston).
    stage_step: f64,
    /// Half-width of the feedback's dead band around the target, m g/d.
    stage_band: f64,
    /// Shortest time between steps in contact (the protocol's stage speed), √(d/g).
    stage_period: f64,
    /// When the last step was taken.
    last_step_t: f64,
    /// Whether the feedback holds the gauge at the target (off until a target is set, and
    /// while clamped).
    feedback: bool,
    /// The top wall's motion before it was clamped.
    unclamped: Option<BodyMotion>,
    /// The gauge's recent readings, for the force-stable criterion.
    gauge_history: GaugeHistory,
}

/// Everything a DEM rig needs to continue exactly where it was, between two phases: the engine's
/// snapshot and what the rig itself holds beyond it (the displacement sensor's zero, the next
/// sample of each stream, the gauge's history and the stage's feedback). A campaign's training
/// checkpoints this; a measurement, which starts a new log, branches from the snapshot alone.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct RigCheckpoint {
    /// The engine's whole state.
    pub snapshot: Snapshot,
    sensor_zero: f64,
    next: [u64; 4],
    target_n_per_m: f64,
    last_step_t: f64,
    feedback: bool,
    gauge_history: GaugeHistory,
}

/// A command the rig cannot carry out in its present state: a failure while running (exit 1).
fn refused(message: String) -> DaqError {
    DaqError::Rig { message }
}

impl DemRig {
    /// Build the rig of a scene; its top wall must be a piston or a stage. `control` is the
    /// protocol's: a stage scene needs stage steps, a piston scene pressure steps.
    pub fn new(scene: Scene, sampling: Sampling, control: Control) -> Result<DemRig> {
        let world = World::new(&scene).map_err(DaqError::engine(&scene.source))?;
        DemRig::over(scene, world, sampling, Some(control))
    }

    /// The rig a protocol runs on: [`DemRig::new`] with the protocol's sampling and training
    /// control (a recorded run starts it through [`super::recording::rig_for`]).
    pub fn for_protocol(scene: Scene, protocol: &crate::run::protocol::Protocol) -> Result<DemRig> {
        DemRig::new(
            scene,
            protocol.spec.sampling,
            protocol.spec.training.control,
        )
    }

    /// A rig that only runs and samples (`shearcell sim`): no protocol drives it, so any scene
    /// will do; without a top wall it has no gauge, stage or displacement sensor to read.
    pub fn free(scene: Scene, sampling: Sampling) -> Result<DemRig> {
        let world = World::new(&scene).map_err(DaqError::engine(&scene.source))?;
        DemRig::over(scene, world, sampling, None)
    }

    /// A rig continuing from a snapshot of a world built from `scene` (a campaign's branch).
    pub fn resume(
        scene: Scene,
        snapshot: Snapshot,
        sampling: Sampling,
        control: Control,
    ) -> Result<DemRig> {
        let world = World::restore(snapshot).map_err(DaqError::engine(&scene.source))?;
        DemRig::over(scene, world, sampling, Some(control))
    }

    fn over(
        scene: Scene,
        world: World,
        sampling: Sampling,
        control: Option<Control>,
    ) -> Result<DemRig> {
        let top = world.state().body(WallRole::Top);
        let Some(control) = control else {
            return DemRig::with(scene, world, sampling, StageControl::default());
        };
        let Some(top) = top else {
            return Err(DaqError::invalid(
                &scene.source,
                "effects",
                "the DEM rig needs a top wall (a piston or a stage)",
            ));
        };
        let u = scene.spec.units;
        let stage = match (top.motion, control) {
            (BodyMotion::Piston { .. }, Control::PressureSteps { .. }) => StageControl::default(),
            (
                BodyMotion::Stage { .. },
                Control::StageSteps {
                    step_m,
                    speed_m_per_s,
                    pressure_step_n_per_m,
                },
            ) => StageControl {
                step: step_m / u.length_m(1.0),
                band: STAGE_BAND * u.pressure_from_n_per_m(pressure_step_n_per_m),
                period: step_m / speed_m_per_s / u.time_s(),
            },
            (motion, _) => {
                return Err(DaqError::invalid(
                    &scene.source,
                    "effects",
                    format!(
                        "the scene's top wall ({}) does not match the protocol's training.control \
                         (pressure_steps needs a piston, stage_steps a stage)",
                        match motion {
                            BodyMotion::Piston { .. } => "a piston",
                            BodyMotion::Stage { .. } => "a stage",
                            BodyMotion::Fixed => "a fixed lid",
                        }
                    ),
                ))
            }
        };
        DemRig::with(scene, world, sampling, stage)
    }

    fn with(scene: Scene, world: World, sampling: Sampling, stage: StageControl) -> Result<DemRig> {
        let sensor_zero = world.state().body(WallRole::Top).map_or(0.0, |b| b.y);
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
            stage_step: stage.step,
            stage_band: stage.band,
            stage_period: stage.period,
            last_step_t: f64::NEG_INFINITY,
            feedback: false,
            unclamped: None,
            gauge_history: GaugeHistory::default(),
        })
    }

    /// The whole state now, to branch measurements from.
    pub fn snapshot(&self) -> Snapshot {
        self.world.snapshot()
    }

    /// The rig's whole state now, between two phases (its displacement batch flushed, not
    /// clamped): [`DemRig::continue_from`] goes on from it as if never stopped.
    pub fn checkpoint(&self) -> Result<RigCheckpoint> {
        if self.unclamped.is_some() {
            return Err(refused(
                "a checkpoint of a clamped rig (campaigns checkpoint their training only)"
                    .to_string(),
            ));
        }
        Ok(RigCheckpoint {
            snapshot: self.world.snapshot(),
            sensor_zero: self.sensor_zero,
            next: self.next,
            target_n_per_m: self.target_n_per_m,
            last_step_t: self.last_step_t,
            feedback: self.feedback,
            gauge_history: self.gauge_history.clone(),
        })
    }

    /// The rig of `scene` continuing from `checkpoint` exactly: the same samples at the same
    /// times as the rig that took it would have produced.
    pub fn continue_from(
        scene: Scene,
        checkpoint: RigCheckpoint,
        sampling: Sampling,
        control: Control,
    ) -> Result<DemRig> {
        let mut rig = DemRig::resume(scene, checkpoint.snapshot, sampling, control)?;
        rig.sensor_zero = checkpoint.sensor_zero;
        rig.next = checkpoint.next;
        rig.target_n_per_m = checkpoint.target_n_per_m;
        rig.last_step_t = checkpoint.last_step_t;
        rig.feedback = checkpoint.feedback;
        rig.gauge_history = checkpoint.gauge_history;
        Ok(rig)
    }

    /// The scene the rig runs.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The engine's time step now (engine units; with `dt_from_load` it follows the load).
    pub fn dt(&self) -> f64 {
        self.world.dt()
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

    /// Force feedback: whenever the stage is at rest, a step down if the gauge reads below the
    /// target's dead band, a step up if above, else hold. In contact, steps are at least the
    /// protocol's step time apart (step over stage speed: quasi-static steps, the pack answering
    /// each before the next); out of contact (no load at all) the stage closes in freely.
    fn stage_feedback(&mut self) -> Result<()> {
        let Some(top) = self.world.state().body(WallRole::Top) else {
            return Ok(());
        };
        let BodyMotion::Stage { target_y, .. } = top.motion else {
            return Ok(());
        };
        if !self.feedback || top.y != target_y {
            return Ok(());
        }
        let target = self
            .scene
            .spec
            .units
            .pressure_from_n_per_m(self.target_n_per_m);
        let gauge = self.gauge();
        let now = self.world.time();
        if gauge > 0.0 && now < self.last_step_t + self.stage_period {
            return Ok(());
        }
        let off = gauge - target;
        let step = if off < -self.stage_band {
            -self.stage_step
        } else if off > self.stage_band {
            self.stage_step
        } else {
            return Ok(());
        };
        self.last_step_t = now;
        self.world
            .set_stage_target(target_y + step)
            .map_err(DaqError::engine(&self.scene.source))
    }

    /// Whether the stage is at rest at its target (a piston always counts as at rest).
    fn stage_at_rest(&self) -> bool {
        match self.world.state().body(WallRole::Top) {
            Some(top) => match top.motion {
                BodyMotion::Stage { target_y, .. } => top.y == target_y,
                _ => true,
            },
            None => true,
        }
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

    /// Run until the rig's clock reaches `end_s` (true), or until at least `max_steps` engine
    /// steps ran (false), passing every sample due on the way to `sink`.
    fn advance_until(
        &mut self,
        end_s: f64,
        max_steps: u64,
        sink: &mut dyn FnMut(&Sample) -> Result<()>,
    ) -> Result<bool> {
        let mut ran = 0u64;
        loop {
            // Every device whose next sample is due now takes it, on the simulated clock.
            let now = self.time_s();
            for k in 0..4 {
                while self.sample_times(k) <= now {
                    let t = self.sample_times(k);
                    self.emit(k, t, sink)?;
                }
            }
            if now >= end_s {
                return Ok(true);
            }
            if ran >= max_steps {
                return Ok(false);
            }
            if self.stage_step > 0.0 {
                // The stage's feedback looks at the gauge every step.
                self.stage_feedback()?;
                self.world
                    .step()
                    .map_err(DaqError::engine(&self.scene.source))?;
                ran += 1;
                continue;
            }
            let next_due = (0..4).map(|k| self.sample_times(k)).fold(end_s, f64::min);
            let steps = self.steps_to(next_due, max_steps.saturating_sub(ran));
            self.world
                .run_steps(steps)
                .map_err(DaqError::engine(&self.scene.source))?;
            ran += steps;
        }
    }

    /// How many steps to run in one batch so that it ends at the first step whose clock reaches
    /// `due_s`, where single steps would stop for the sample: counted on the engine's own clock
    /// (each step adds its dt to the time in engine units), so the count carries the same
    /// round-off and a batch never passes a sample. (A dt that tightens within the batch, with
    /// `dt_from_load`, ends it early, never late.) Counted up to `at_most` (at least one);
    /// the steps are the same whether run one by one or in a batch.
    ///
    /// A batch runs inside the worker pool once and fuses each step's last pass with the next
    /// one's first. Batches one step short of the estimate, then single steps up to the
    /// sample, had cut the paper's shear (about 11 steps between 10 kHz samples) into 3 calls a
    /// sample, each with a pass and a hand-off to the workers more.
    fn steps_to(&self, due_s: f64, at_most: u64) -> u64 {
        let units = self.scene.spec.units;
        let dt = self.world.dt();
        let mut t = self.world.time();
        let mut steps = 0u64;
        while steps < at_most.min(MAX_BATCH_STEPS) && units.t_s(t) < due_s {
            t += dt;
            steps += 1;
        }
        steps.max(1)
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
        let top_y = self.world.state().body(WallRole::Top).map(|b| b.y);
        match k {
            0 => {
                let batch =
                    top_y.and_then(|y| self.batcher.push(t_s, u.length_m(y - self.sensor_zero)));
                if let Some(batch) = batch {
                    sink(&Sample::Displacement(batch))?;
                }
            }
            1 => {
                let o = self.world.observe();
                if let Some(p) = o.top_pressure {
                    let pressure_n_per_m = u.pressure_n_per_m(p);
                    self.gauge_history.push(t_s, pressure_n_per_m);
                    sink(&Sample::Pressure(Pressure {
                        t_s,
                        pressure_n_per_m,
                    }))?;
                }
                if let Some(gap) = o.wall_gap {
                    sink(&Sample::Stage(StagePosition {
                        t_s,
                        position_m: u.length_m(gap),
                    }))?;
                }
            }
            2 => {
                let mut d = crate::simulated::record::diagnostics(
                    &self.scene,
                    &self.world.observe(),
                    self.world.dt(),
                );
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
            return Err(refused(
                "a pressure target was set while the compression boundary is clamped".to_string(),
            ));
        }
        self.target_n_per_m = pressure_n_per_m;
        let p = self
            .scene
            .spec
            .units
            .pressure_from_n_per_m(pressure_n_per_m);
        // A new protocol step: a `dt_from_load` scene re-derives its dt for it.
        self.world.retime(p);
        if self.stage_step > 0.0 {
            self.feedback = true;
            return Ok(());
        }
        self.world
            .set_piston_pressure(p)
            .map_err(DaqError::engine(&self.scene.source))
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
            .map_err(DaqError::engine(&self.scene.source))?;
        if clamped {
            self.feedback = false;
            self.unclamped = Some(before);
        }
        Ok(())
    }

    fn set_shear_speed(&mut self, speed_m_per_s: f64) -> Result<()> {
        let u = self.scene.spec.units;
        let v = speed_m_per_s / u.velocity_m_per_s(1.0);
        if v != 0.0 {
            // The shear starts (a protocol step): a `dt_from_load` scene re-derives its dt.
            self.world
                .retime(u.pressure_from_n_per_m(self.target_n_per_m));
        }
        // On the dt the shear runs with: the retime may have lengthened it.
        check_wall_step(
            speed_m_per_s,
            &u,
            self.world.dt(),
            "the protocol",
            &self.scene.source,
        )?;
        self.world
            .set_shear_velocity(WallRole::Top, v)
            .map_err(DaqError::engine(&self.scene.source))
    }

    fn advance(
        &mut self,
        duration_s: f64,
        sink: &mut dyn FnMut(&Sample) -> Result<()>,
    ) -> Result<()> {
        let end = self.time_s() + duration_s.max(0.0);
        let workers = self.world.workers();
        if !workers.parallel() {
            return self.advance_until(end, u64::MAX, sink).map(|_| ());
        }
        // With worker threads the rig runs its loop on them, a stretch of at most
        // HANDOFF_STEPS at a time, holding the stretch's samples for the sink (which stays on
        // this thread); see `HANDOFF_STEPS`.
        loop {
            let mut held: Vec<Sample> = Vec::new();
            let mut hold = |s: &Sample| {
                held.push(s.clone());
                Ok(())
            };
            let reached = workers.run(|| self.advance_until(end, HANDOFF_STEPS, &mut hold));
            // Every sample taken is handed over, also when the engine stopped the stretch.
            for s in &held {
                sink(s)?;
            }
            if reached? {
                return Ok(());
            }
        }
    }

    fn packing_fraction(&self) -> Option<f64> {
        Some(self.world.observe().packing_fraction)
    }

    fn configure_stage(
        &mut self,
        step_m: f64,
        band_n_per_m: f64,
        speed_m_per_s: f64,
    ) -> Result<()> {
        if self.stage_step == 0.0 {
            // A piston takes the pressure target directly.
            return Ok(());
        }
        if !(step_m > 0.0 && speed_m_per_s > 0.0 && band_n_per_m >= 0.0) {
            return Err(refused(format!(
                "stage feedback: step {step_m} m, band {band_n_per_m} N/m, speed {speed_m_per_s} m/s: expected a step and a speed above 0"
            )));
        }
        let u = self.scene.spec.units;
        self.stage_step = step_m / u.length_m(1.0);
        self.stage_band = u.pressure_from_n_per_m(band_n_per_m);
        self.stage_period = step_m / speed_m_per_s / u.time_s();
        Ok(())
    }

    fn flush(&mut self, sink: &mut dyn FnMut(&Sample) -> Result<()>) -> Result<()> {
        self.batcher.flush(sink)
    }

    fn at_equilibrium(&self, criterion: &Criterion) -> bool {
        if !self.stage_at_rest() {
            // The stage is still taking a step.
            return false;
        }
        let u = self.scene.spec.units;
        match *criterion {
            Criterion::KineticEnergy { per_grain_j } => {
                let n = self.world.state().particles.n_grains.max(1) as f64;
                let ke = self.world.total_kinetic_energy();
                u.energy_j(ke) / n < per_grain_j
            }
            Criterion::ForceStable {
                tolerance_n_per_m,
                window_s,
            } => self.gauge_history.stable(
                self.time_s(),
                self.target_n_per_m,
                tolerance_n_per_m,
                window_s,
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_ends_at_the_first_step_that_reaches_the_sample() {
        // Step by step, the rig stops for a sample at the first step whose clock reaches its
        // time; a batch of `steps_to` steps must end exactly there: not one step before (a
        // wasted call), not one after (a sample taken late). Due times at and between steps,
        // far and near, including one that falls on a step's clock exactly.
        let scene = Scene::from_toml(
            include_str!("../../../tests/data/dem-rig-small.toml"),
            "dem-rig-small.toml",
        )
        .unwrap();
        let mut rig = DemRig::free(scene, Sampling::default()).unwrap();
        let dt_s = rig.scene.spec.units.t_s(rig.world.dt());
        for (k, ahead) in [0.3, 1.0, 1.5, 11.4, 17.0, 40.99].into_iter().enumerate() {
            let mut due = rig.time_s() + ahead * dt_s;
            if k == 1 {
                // Exactly the clock of the step after next, as the engine will sum it.
                let t = rig.world.time() + rig.world.dt();
                due = rig.scene.spec.units.t_s(t + rig.world.dt());
            }
            let batch = rig.steps_to(due, u64::MAX);
            let mut single = 0;
            while rig.time_s() < due {
                rig.world.step().unwrap();
                single += 1;
            }
            assert_eq!(batch, single, "due {ahead} steps ahead");
            assert_eq!(rig.steps_to(due, 3), 1, "a sample due now still steps once");
        }
        assert_eq!(rig.steps_to(f64::INFINITY, 5), 5, "at most the cap");
    }
}
