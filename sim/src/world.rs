//! The engine: [`World::step`] reads top to bottom as the algorithm, one stage a line with its
//! timer. Physics lives in the modules the stages call (integrate, walls, contact, effects);
//! spreading them over worker threads is [`crate::parallel`]'s job.

use std::time::{Duration, Instant};

use crate::config::EngineConfig;
use crate::contact::dispatch::ContactKernel;
use crate::contact::kernel::KernelInput;
use crate::contact::neighbor::{Disks, ListGeometry};
use crate::contact::{ContactStats, NeighborList};
use crate::effects;
use crate::error::{Result, SimError};
use crate::integrate;
use crate::parallel::{self, Threads, Workers};
use crate::scene::Scene;
use crate::state::GrainChunk;
use crate::state::{State, WallRole};
use crate::walls;

/// Wall-clock time spent in each stage of the step (rapier-style counters), counted only once
/// [`World::time_stages`] asked for them.
#[derive(Debug, Clone, Copy, Default)]
pub struct StageTimers {
    /// The passes over the grains: kicks and drift with the Verlet displacement check, field
    /// forces, the contact forces summed from the list's entries (in a step loop the pass
    /// ending one step and the pass starting the next are one).
    pub grains: Duration,
    /// The walls: their advance and the glued particles placed, their load sums, the pistons.
    pub walls: Duration,
    /// Neighbour-list rebuilds.
    pub neighbors: Duration,
    /// The contact force loop.
    pub contacts: Duration,
}

/// The timer a stage counts in.
#[derive(Debug, Clone, Copy)]
enum Stage {
    Grains,
    Walls,
    Neighbors,
    Contacts,
}

impl StageTimers {
    fn of(&mut self, stage: Stage) -> &mut Duration {
        match stage {
            Stage::Grains => &mut self.grains,
            Stage::Walls => &mut self.walls,
            Stage::Neighbors => &mut self.neighbors,
            Stage::Contacts => &mut self.contacts,
        }
    }
}

/// A simulated cell: configuration, state, neighbour list, and the workers of the step.
pub struct World {
    pub(crate) config: EngineConfig,
    pub(crate) state: State,
    pub(crate) list: NeighborList,
    pub(crate) stats: ContactStats,
    threads: Threads,
    timers: StageTimers,
    /// Whether the stages are timed ([`World::time_stages`]).
    timing_stages: bool,
    /// Overlaps beyond this (half the smallest radius) are refused.
    overlap_limit: f64,
    /// Largest overlap since dt was last re-derived (`dt_from_load` scenes; see `load_dt.rs`).
    pub(crate) load_peak_overlap: f64,
}

impl World {
    /// Build the world of a validated scene and evaluate the initial forces.
    pub fn new(scene: &Scene) -> Result<World> {
        World::from_parts(
            scene.config.clone(),
            scene.state.clone(),
            NeighborList::default(),
            true,
        )
    }

    /// Assemble a world; with `evaluate` the forces of the current positions are computed.
    pub(crate) fn from_parts(
        config: EngineConfig,
        state: State,
        list: NeighborList,
        evaluate: bool,
    ) -> Result<World> {
        let overlap_limit = state.particles.largest_accepted_overlap();
        // One thread until `set_threads` starts the configured pool.
        let threads = Threads::new(1, state.particles.n_grains)?;
        let mut world = World {
            config,
            state,
            list,
            stats: ContactStats::default(),
            threads,
            timers: StageTimers::default(),
            timing_stages: false,
            overlap_limit,
            load_peak_overlap: 0.0,
        };
        world.set_threads(world.config.threads)?;
        if evaluate {
            world.zero_all_forces();
            world.evaluate_forces(true)?;
        }
        Ok(world)
    }

    /// Use `threads` workers. The run is the same bit for bit on any number of them: each disk's
    /// contact forces are summed in the single-threaded order, whichever worker sums them.
    pub fn set_threads(&mut self, threads: usize) -> Result<()> {
        self.config.threads = threads.max(1);
        let kernel = self.threads.kernel;
        self.threads = Threads::new(threads, self.state.particles.n_grains)?;
        self.threads.kernel = kernel;
        self.threads
            .balance(&self.list, self.state.particles.n_grains);
        Ok(())
    }

    /// This world's worker threads, for running a loop of many short calls to the engine
    /// inside them ([`Workers::run`]). The handle stays with the threads of now: after
    /// [`World::set_threads`] the world runs on new ones.
    pub fn workers(&self) -> Workers {
        Workers(self.threads.pool())
    }

    /// Run the contact forces through `kernel` (by default [`ContactKernel::fastest`]). Every
    /// kernel gives the same forces bit for bit: this changes the speed, never the run.
    pub fn set_contact_kernel(&mut self, kernel: ContactKernel) {
        self.threads.kernel = kernel;
    }

    /// The contact loop in use.
    pub fn contact_kernel(&self) -> ContactKernel {
        self.threads.kernel
    }

    /// Advance `steps` timesteps: the steps of [`World::step`], with the pass that ends a step
    /// (field forces and the grains' second half kick) fused with the pass that starts the next
    /// (first half kick and drift), so a step makes two passes over the grains, and hands work
    /// to the other threads twice, instead of three times. The grains see the same operations in
    /// the same order: the run is bit-identical to `steps` calls of [`World::step`]. With worker
    /// threads the whole loop runs inside the pool, so the serial stages run on a worker and no
    /// thread hand-off happens per step.
    pub fn run_steps(&mut self, steps: u64) -> Result<()> {
        if steps == 0 {
            return Ok(());
        }
        let pool = self.threads.pool();
        parallel::install(pool.as_deref(), || {
            let mut dt = self.config.dt();
            let moved = self.timed(Stage::Grains, |w| w.grains_kick_drift(dt));
            self.step_forces(dt, moved)?;
            for _ in 1..steps {
                // Step 8, then 5 fused with the next step's 1, then 6, 7 and the next step's 2–4.
                self.follow_load_if_asked();
                let next_dt = self.config.dt();
                let moved = self.timed(Stage::Grains, |w| w.kick_and_kick_drift(dt, next_dt));
                self.timed(Stage::Walls, World::wall_loads);
                walls::kick(&mut self.state, dt);
                dt = next_dt;
                self.step_forces(dt, moved)?;
            }
            self.step_end(dt);
            Ok(())
        })
    }

    /// Advance one timestep (velocity Verlet).
    pub fn step(&mut self) -> Result<()> {
        let dt = self.config.dt();
        // 1. Grains: half kick with the old forces, drift, forces zeroed; and the Verlet check.
        let grains_moved = self.timed(Stage::Grains, |w| w.grains_kick_drift(dt));
        self.step_forces(dt, grains_moved)?;
        self.step_end(dt);
        Ok(())
    }

    /// Steps 2–4 of a step of `dt`: walls advanced, the neighbour list kept, the contact forces.
    fn step_forces(&mut self, dt: f64, grains_moved: bool) -> Result<()> {
        // 2. Walls: piston half kick and drift, stage travel, shear drive; glued particles follow.
        self.timed(Stage::Walls, |w| w.walls_advance(dt));
        // 3. Neighbour list: rebuilt when a disk moved more than skin/2; history carried over.
        self.timed(Stage::Neighbors, |w| w.update_neighbors(grains_moved))?;
        // 4. Contacts: Hertz normal force, Mindlin tangential spring with Coulomb slip, torques.
        self.timed(Stage::Contacts, World::contacts)
    }

    /// Steps 5–8 of a step of `dt`.
    fn step_end(&mut self, dt: f64) {
        // 5. Field forces (the other workers' contact forces added in, then gravity and velocity
        //    damping, if the scene has them) and, in the same pass, the grains' second half kick.
        self.timed(Stage::Grains, |w| w.field_forces(Some(dt)));
        // 6. Walls: contact loads, and the piston's acceleration under its pressure and weight.
        self.timed(Stage::Walls, World::wall_loads);
        // 7. Pistons: second half kick.
        walls::kick(&mut self.state, dt);
        // 8. dt_from_load scenes only: the load's peak, and dt tightened if a contact exceeds it.
        self.follow_load_if_asked();
    }

    /// Step 8 (it reads only the contact stage's overlaps, so it may run before steps 5–7).
    fn follow_load_if_asked(&mut self) {
        if self.config.dt_from_load.is_some() {
            self.follow_load();
        }
    }

    /// Forces, torques and wall loads at the current positions (forces already zeroed): steps
    /// 3–6 without the kick.
    pub(crate) fn evaluate_forces(&mut self, grains_moved: bool) -> Result<()> {
        self.timed(Stage::Neighbors, |w| w.update_neighbors(grains_moved))?;
        self.timed(Stage::Contacts, World::contacts)?;
        self.timed(Stage::Grains, |w| w.field_forces(None));
        self.timed(Stage::Walls, World::wall_loads);
        Ok(())
    }

    /// Run `stage`, adding its wall-clock time to its timer if the stages are timed.
    fn timed<R>(&mut self, stage: Stage, run: impl FnOnce(&mut World) -> R) -> R {
        if !self.timing_stages {
            return run(self);
        }
        let started = Instant::now();
        let result = run(self);
        *self.timers.of(stage) += started.elapsed();
        result
    }

    /// Step 1: returns whether a grain moved more than skin/2 since the list was built.
    fn grains_kick_drift(&mut self, dt: f64) -> bool {
        let start = step_start(&self.config, &self.list, dt);
        let moved = self
            .threads
            .map_chunks(&mut self.state.particles, |mut c| start(&mut c));
        moved.into_iter().any(|m| m)
    }

    /// Step 5 of a step of `dt` and step 1 of the next, of `next_dt`, in one pass over each
    /// worker's grains; returns whether a grain moved more than skin/2 since the list was built.
    fn kick_and_kick_drift(&mut self, dt: f64, next_dt: f64) -> bool {
        let effects = self.config.effects;
        let period = self.config.period_x();
        let limit2 = verlet_limit2(&self.config);
        let list = &self.list;
        let moved = self
            .threads
            .with_forces_summed(&mut self.state.particles, list, |c| {
                let reference = list.reference(c.first..c.first + c.len());
                integrate::end_and_start(c, &effects, dt, next_dt, period, reference, limit2)
            });
        moved.into_iter().any(|m| m)
    }

    /// Step 2, and the clock.
    fn walls_advance(&mut self, dt: f64) {
        walls::advance(&mut self.state, dt, self.config.period_x());
        self.zero_wall_forces();
        self.state.time += dt;
        self.state.step += 1;
    }

    /// Step 3: rebuild the list when a grain (`grains_moved`) or a wall particle moved too far.
    fn update_neighbors(&mut self, grains_moved: bool) -> Result<()> {
        let geometry = self.list_geometry();
        let p = &self.state.particles;
        let walls_moved = self.list.moved_too_far(
            p.n_grains..p.len(),
            &p.x[p.n_grains..],
            &p.y[p.n_grains..],
            &geometry,
        );
        if grains_moved || walls_moved {
            self.check_positions()?;
            let p = &self.state.particles;
            let disks = Disks {
                x: &p.x,
                y: &p.y,
                radius: &p.radius,
                inv_mass: &p.inv_mass,
                n_grains: p.n_grains,
            };
            self.threads.rebuild_list(&mut self.list, &disks, &geometry);
            self.threads.balance(&self.list, p.n_grains);
        }
        Ok(())
    }

    /// Step 4: the contact loop, compiled for the scene's friction and rotation; refuses
    /// overlaps beyond half the smallest radius.
    fn contacts(&mut self) -> Result<()> {
        let friction = self.config.effects.friction;
        let rotation = self.config.effects.rotation;
        self.stats = match (friction, rotation) {
            (true, true) => self.contact_forces_with::<true, true>(),
            (true, false) => self.contact_forces_with::<true, false>(),
            (false, _) => self.contact_forces_with::<false, false>(),
        };
        if self.stats.max_overlap > self.overlap_limit {
            return Err(SimError::ExcessiveOverlap {
                t: self.state.time,
                overlap: self.stats.max_overlap,
                limit: self.overlap_limit,
            });
        }
        Ok(())
    }

    fn contact_forces_with<const FRICTION: bool, const ROTATION: bool>(&mut self) -> ContactStats {
        let p = &self.state.particles;
        let input = KernelInput {
            x: &p.x,
            y: &p.y,
            vx: &p.vx,
            vy: &p.vy,
            omega: &p.omega,
            radius: &p.radius,
            inv_mass: &p.inv_mass,
            law: self.config.law,
            period_x: self.config.period_x(),
            dt: self.config.timestep.dt,
        };
        self.threads
            .contact_forces::<FRICTION, ROTATION>(&input, &mut self.list, p.n_grains)
    }

    /// Step 5: field forces on the grains, then (with `kick_dt`) their second half kick.
    fn field_forces(&mut self, kick_dt: Option<f64>) {
        let effects = self.config.effects;
        self.threads
            .with_forces_summed(&mut self.state.particles, &self.list, |c| {
                effects::apply_field_forces(&effects, c);
                if let Some(dt) = kick_dt {
                    integrate::kick(c, dt);
                }
            });
    }

    /// Step 6: the walls' contact loads and the piston's acceleration.
    fn wall_loads(&mut self) {
        let effects = self.config.effects;
        let gravity_y = effects.gravity.map_or(0.0, |g| g[1]);
        let damping_rate = effects.damping.map_or(0.0, |d| d.rate);
        walls::collect_forces(&mut self.state, self.config.width, gravity_y, damping_rate);
    }

    fn list_geometry(&self) -> ListGeometry {
        ListGeometry {
            period_x: self.config.period_x(),
            skin: self.config.skin,
            friction: self.config.effects.friction,
            damping: [self.config.law.gamma_n, self.config.law.gamma_t],
        }
    }

    fn zero_wall_forces(&mut self) {
        let p = &mut self.state.particles;
        let walls = p.n_grains..p.len();
        p.fx[walls.clone()].fill(0.0);
        p.fy[walls.clone()].fill(0.0);
        if let Some(t) = p.torque.get_mut(walls) {
            t.fill(0.0);
        }
    }

    pub(crate) fn zero_all_forces(&mut self) {
        let p = &mut self.state.particles;
        p.fx.fill(0.0);
        p.fy.fill(0.0);
        p.torque.fill(0.0);
    }

    /// Refuse NaN and grains that left the cell (through a wall, or far out of an open side).
    fn check_positions(&self) -> Result<()> {
        let p = &self.state.particles;
        let width = self.config.width;
        let height = self.config.height;
        let bottom = self.state.body(WallRole::Bottom).map_or(-height, |b| b.y);
        let top = self.state.body(WallRole::Top).map_or(3.0 * height, |b| b.y);
        let (left, right) = match (
            self.state.body(WallRole::Left),
            self.state.body(WallRole::Right),
        ) {
            (Some(l), Some(r)) => (l.x, r.x),
            _ => (-width, 2.0 * width),
        };
        for i in 0..p.len() {
            for (value, quantity) in [
                (p.x[i], "position"),
                (p.y[i], "position"),
                (p.vx[i], "velocity"),
                (p.vy[i], "velocity"),
            ] {
                if !value.is_finite() {
                    return Err(SimError::NonFinite {
                        t: self.state.time,
                        index: i,
                        quantity,
                    });
                }
            }
        }
        for i in p.grains() {
            let out_x = !self.config.effects.periodic_x && (p.x[i] < left || p.x[i] > right);
            if out_x || p.y[i] < bottom || p.y[i] > top {
                let x_span = if self.config.effects.periodic_x {
                    "x periodic".to_string()
                } else {
                    format!("x in [{left}, {right}]")
                };
                return Err(SimError::ParticleEscaped {
                    t: self.state.time,
                    index: i,
                    x: p.x[i],
                    y: p.y[i],
                    bounds: format!("{x_span}, y in [{bottom:.4}, {top:.4}]"),
                });
            }
        }
        Ok(())
    }

    /// Pin the workers' shares of both stages (tests: a run must not depend on them).
    #[cfg(test)]
    pub(crate) fn pin_shares(&mut self, fractions: &[f64]) {
        self.threads.pin_shares(fractions);
    }

    /// The configuration.
    pub fn config(&self) -> &EngineConfig {
        &self.config
    }
    /// The state.
    pub fn state(&self) -> &State {
        &self.state
    }
    /// Simulation time.
    pub fn time(&self) -> f64 {
        self.state.time
    }
    /// The timestep.
    pub fn dt(&self) -> f64 {
        self.config.dt()
    }
    /// Number of tangential springs stored (0 in a frictionless scene).
    pub fn tangential_history_len(&self) -> usize {
        self.list.history_len()
    }
    /// Number of neighbour-list builds so far.
    pub fn neighbor_builds(&self) -> u64 {
        self.list.builds
    }
    /// Entries in the neighbour list.
    pub fn neighbor_entries(&self) -> usize {
        self.list.neighbors.len()
    }
    /// Time spent per stage since [`World::time_stages`] (zero without it).
    pub fn timers(&self) -> StageTimers {
        self.timers
    }

    /// From now on, count each stage's wall-clock time in [`World::timers`] (for benchmarks).
    /// Off by default: a step reads the clock a dozen times when timed, a measurable share of a
    /// small scene's step (docs/engine.md, "Measurements behind the code").
    pub fn time_stages(&mut self) {
        self.timing_stages = true;
    }
}

/// Step 1 of a step of `dt` on one worker's grains: half kick, drift, forces zeroed; returns
/// whether a grain moved more than skin/2 since `list` was built.
fn step_start<'a>(
    config: &EngineConfig,
    list: &'a NeighborList,
    dt: f64,
) -> impl Fn(&mut GrainChunk<'_>) -> bool + Sync + 'a {
    let period = config.period_x();
    let limit2 = verlet_limit2(config);
    move |c| {
        let range = c.first..c.first + c.len();
        let moved = integrate::kick_drift(c, dt, period, list.reference(range), limit2);
        integrate::zero_forces(c);
        moved
    }
}

/// The Verlet check's limit, (skin/2)²: a grain farther than skin/2 from where it was at the
/// list's build may have a contact the list lacks.
fn verlet_limit2(config: &EngineConfig) -> f64 {
    0.25 * config.skin * config.skin
}
