//! The engine: [`World::step`] reads top to bottom as the algorithm. Physics lives in the
//! modules it calls (integrate, walls, contact, effects); this file only sequences them and
//! spreads them over worker threads.

use std::ops::Range;
use std::sync::Arc;
use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::config::EngineConfig;
use crate::contact::kernel::{accumulate, KernelInput, KernelOutput};
use crate::contact::neighbor::ListGeometry;
use crate::contact::{ContactStats, NeighborList};
use crate::effects;
use crate::error::{Result, SimError};
use crate::integrate::{self, GrainChunk};
use crate::scene::Scene;
use crate::state::{State, WallRole};
use crate::walls;

/// Wall-clock time spent in each stage of the step (rapier-style counters).
#[derive(Debug, Clone, Copy, Default)]
pub struct StageTimers {
    /// Kicks and drifts of grains and walls, and the Verlet displacement check.
    pub integrate: Duration,
    /// Neighbour-list rebuilds.
    pub neighbors: Duration,
    /// The contact force loop.
    pub contacts: Duration,
    /// Reduction of worker buffers, gravity, damping, wall force sums.
    pub fields: Duration,
}

/// A force buffer of one worker beyond the first, indexed by disk. A worker writes forces only
/// on its own grains, on grains after them (the half list holds j > i) and on wall particles, so
/// only the disks from `first` on are zeroed and read.
#[derive(Default)]
struct ForceBuffer {
    first: usize,
    fx: Vec<f64>,
    fy: Vec<f64>,
    torque: Vec<f64>,
}

/// The worker pool, the grain range each worker owns, and the buffers of workers 1.. .
struct Workers {
    pool: Arc<rayon::ThreadPool>,
    buffers: Vec<ForceBuffer>,
}

/// A simulated cell: configuration, state, neighbour list, and the workers of the force loop.
pub struct World {
    pub(crate) config: EngineConfig,
    pub(crate) state: State,
    pub(crate) list: NeighborList,
    pub(crate) stats: ContactStats,
    workers: Option<Workers>,
    /// The grain range of each worker (one range without workers).
    ranges: Vec<Range<usize>>,
    timers: StageTimers,
    /// Smallest radius of any disk: overlaps beyond half of it are refused.
    r_min: f64,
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
        let r_min = state
            .particles
            .radius
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let n_grains = state.particles.n_grains;
        let mut world = World {
            config,
            state,
            list,
            stats: ContactStats::default(),
            workers: None,
            ranges: std::iter::once(0..n_grains).collect(),
            timers: StageTimers::default(),
            r_min,
        };
        world.set_threads(world.config.threads)?;
        if evaluate {
            world.zero_all_forces();
            world.evaluate_forces(true, None)?;
        }
        Ok(world)
    }

    /// Use `threads` workers. Results are bit-identical run to run for a given thread count;
    /// different counts sum forces in a different order (round-off differences only).
    pub fn set_threads(&mut self, threads: usize) -> Result<()> {
        let t = threads.max(1);
        self.config.threads = t;
        let n = self.state.particles.n_grains;
        self.ranges = (0..t).map(|k| (k * n / t)..((k + 1) * n / t)).collect();
        if t == 1 {
            self.workers = None;
            return Ok(());
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .map_err(|e| {
                SimError::invalid(
                    "<engine>",
                    "integration.threads",
                    format!("cannot start {t} worker threads: {e}"),
                )
            })?;
        let buffers = (1..t).map(|_| ForceBuffer::default()).collect();
        self.workers = Some(Workers {
            pool: Arc::new(pool),
            buffers,
        });
        self.balance_ranges();
        Ok(())
    }

    /// Advance `steps` timesteps. With worker threads the whole loop runs inside the pool, so
    /// the serial stages run on a worker and no thread hand-off happens per step.
    pub fn run_steps(&mut self, steps: u64) -> Result<()> {
        match self.workers.as_ref().map(|w| w.pool.clone()) {
            Some(pool) => pool.install(|| (0..steps).try_for_each(|_| self.step())),
            None => (0..steps).try_for_each(|_| self.step()),
        }
    }

    /// Advance one timestep (velocity Verlet).
    pub fn step(&mut self) -> Result<()> {
        let dt = self.config.dt();
        let period = self.config.period_x();
        let started = Instant::now();
        // 1. Grains: half kick with the old forces, drift, forces zeroed for the new evaluation;
        //    and the Verlet check: did any grain move more than skin/2 since the list was built?
        let limit2 = 0.25 * self.config.skin * self.config.skin;
        let list = &self.list;
        let moved = par_chunks(
            &mut self.state.particles,
            &self.ranges,
            self.workers.as_ref(),
            |mut c| {
                let range = c.first..c.first + c.len();
                let moved =
                    integrate::kick_drift(&mut c, dt, period, list.reference(range), limit2);
                integrate::zero_forces(&mut c);
                moved
            },
        );
        // 2. Walls: piston half kick and drift, stage travel, shear drive; glued particles follow.
        walls::advance(&mut self.state, dt, period);
        self.zero_wall_forces();
        self.state.time += dt;
        self.state.step += 1;
        self.timers.integrate += started.elapsed();
        // 3. Forces at the new positions; 4. then, in the same pass over the grains, their second
        //    half kick with the new forces.
        self.evaluate_forces(moved.into_iter().any(|m| m), Some(dt))?;
        // 4'. Pistons: second half kick.
        walls::kick(&mut self.state, dt);
        Ok(())
    }

    /// Forces, torques and wall loads at the current positions (forces already zeroed). With
    /// `kick_dt`, the grains then get their second half kick of a step of that length.
    pub(crate) fn evaluate_forces(
        &mut self,
        grains_moved: bool,
        kick_dt: Option<f64>,
    ) -> Result<()> {
        // a. Neighbour list: rebuild when a disk moved more than skin/2; history is carried over.
        let started = Instant::now();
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
            self.list
                .rebuild(&p.x, &p.y, &p.radius, &p.inv_mass, p.n_grains, &geometry);
            self.balance_ranges();
        }
        self.timers.neighbors += started.elapsed();
        // b. Contacts: Hertz normal force, Mindlin tangential spring with Coulomb slip, torques.
        let started = Instant::now();
        self.stats = self.contact_forces();
        self.timers.contacts += started.elapsed();
        if self.stats.max_overlap > 0.5 * self.r_min {
            return Err(SimError::ExcessiveOverlap {
                t: self.state.time,
                overlap: self.stats.max_overlap,
                limit: 0.5 * self.r_min,
            });
        }
        // c. Field forces: the other workers' contact forces added in, then gravity and velocity
        //    damping, only if the scene has them.
        let started = Instant::now();
        let effects = self.config.effects;
        let buffers = self.workers.as_ref().map(|w| &w.buffers[..]).unwrap_or(&[]);
        let p = &mut self.state.particles;
        let n_grains = p.n_grains;
        // The wall particles' share of the other workers' forces (grains follow, per chunk).
        let n = p.len();
        let wall_torque: &mut [f64] = if p.torque.is_empty() {
            &mut []
        } else {
            &mut p.torque[n_grains..]
        };
        add_buffers(
            buffers,
            n_grains..n,
            &mut p.fx[n_grains..],
            &mut p.fy[n_grains..],
            wall_torque,
        );
        let ranges = self.ranges.clone();
        let chunks = p.grain_chunks(&ranges);
        let work = |mut c: GrainChunk<'_>| {
            let first = c.first;
            add_buffers(buffers, first..first + c.len(), c.fx, c.fy, c.torque);
            effects::apply_field_forces(&effects, &mut c);
            if let Some(dt) = kick_dt {
                integrate::kick(&mut c, dt);
            }
        };
        match self.workers.as_ref() {
            Some(w) => w.pool.install(|| chunks.into_par_iter().for_each(work)),
            None => chunks.into_iter().for_each(work),
        }
        // d. Walls: contact loads, and the piston's acceleration under its pressure and weight.
        let gravity_y = effects.gravity.map_or(0.0, |g| g[1]);
        let damping_rate = effects.damping.map_or(0.0, |d| d.rate);
        walls::collect_forces(&mut self.state, self.config.width, gravity_y, damping_rate);
        self.timers.fields += started.elapsed();
        Ok(())
    }

    /// Split the grains among the workers so that each gets about the same number of
    /// neighbour-list entries (the force loop's work). Called at each rebuild: the split, and so
    /// the order in which forces are summed, depends only on the list.
    fn balance_ranges(&mut self) {
        let t = self.ranges.len();
        let n = self.state.particles.n_grains;
        if t == 1 || self.list.start.len() != n + 1 {
            return;
        }
        let total = self.list.start[n] as usize;
        let mut bounds = vec![0usize];
        for k in 1..t {
            let target = (total * k / t) as u32;
            let at = self.list.start.partition_point(|&s| s < target).min(n);
            bounds.push(at.max(*bounds.last().unwrap_or(&0)));
        }
        bounds.push(n);
        self.ranges = bounds.windows(2).map(|w| w[0]..w[1]).collect();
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

    fn contact_forces(&mut self) -> ContactStats {
        let friction = self.config.effects.friction;
        let rotation = self.config.effects.rotation;
        match (friction, rotation) {
            (true, true) => self.contact_forces_with::<true, true>(),
            (true, false) => self.contact_forces_with::<true, false>(),
            (false, _) => self.contact_forces_with::<false, false>(),
        }
    }

    /// The force loop. Worker 0 accumulates straight into the particles' arrays, workers 1..
    /// into their buffers, which step c adds in worker order (deterministic for a thread count).
    fn contact_forces_with<const FRICTION: bool, const ROTATION: bool>(&mut self) -> ContactStats {
        let p = &mut self.state.particles;
        let n = p.len();
        let n_grains = p.n_grains;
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
        let (start, neighbors, pair) = (&self.list.start, &self.list.neighbors, &self.list.pair);
        let mut main_out = KernelOutput {
            fx: &mut p.fx,
            fy: &mut p.fy,
            torque: &mut p.torque,
        };
        let Some(workers) = self.workers.as_mut() else {
            return accumulate::<FRICTION, ROTATION>(
                &input,
                start,
                neighbors,
                pair,
                0..n_grains,
                n_grains,
                &mut self.list.history,
                &mut main_out,
            );
        };
        // Each worker owns a contiguous range of grains and the history entries of their pairs.
        let mut histories = Vec::with_capacity(self.ranges.len());
        let mut rest: &mut [f64] = &mut self.list.history;
        for range in &self.ranges {
            let len = if FRICTION {
                (start[range.end] - start[range.start]) as usize
            } else {
                0
            };
            let (mine, tail) = rest.split_at_mut(len);
            histories.push(mine);
            rest = tail;
        }
        let first_history = histories.remove(0);
        let first_range = self.ranges[0].clone();
        let other_ranges = &self.ranges[1..];
        let buffers = &mut workers.buffers;
        let (first, others) = workers.pool.install(|| {
            rayon::join(
                || {
                    accumulate::<FRICTION, ROTATION>(
                        &input,
                        start,
                        neighbors,
                        pair,
                        first_range,
                        n_grains,
                        first_history,
                        &mut main_out,
                    )
                },
                || {
                    buffers
                        .par_iter_mut()
                        .zip(histories.into_par_iter())
                        .zip(other_ranges.par_iter())
                        .map(|((buf, history), range)| {
                            // Only disks from the worker's first grain on are written: zero those.
                            buf.first = range.start;
                            for v in [&mut buf.fx, &mut buf.fy] {
                                v.resize(n, 0.0);
                                v[range.start..].fill(0.0);
                            }
                            if ROTATION {
                                buf.torque.resize(n, 0.0);
                                buf.torque[range.start..].fill(0.0);
                            }
                            let mut out = KernelOutput {
                                fx: &mut buf.fx,
                                fy: &mut buf.fy,
                                torque: &mut buf.torque,
                            };
                            accumulate::<FRICTION, ROTATION>(
                                &input,
                                start,
                                neighbors,
                                pair,
                                range.clone(),
                                n_grains,
                                history,
                                &mut out,
                            )
                        })
                        .reduce(ContactStats::default, ContactStats::merge)
                },
            )
        });
        first.merge(others)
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
    /// Time spent per stage since the world was built.
    pub fn timers(&self) -> StageTimers {
        self.timers
    }
}

/// Run `work` on the chunks of `ranges`, on the workers' pool if there is one.
fn par_chunks<R: Send>(
    particles: &mut crate::state::Particles,
    ranges: &[Range<usize>],
    workers: Option<&Workers>,
    work: impl Fn(GrainChunk<'_>) -> R + Sync + Send,
) -> Vec<R> {
    let chunks = particles.grain_chunks(ranges);
    match workers {
        Some(w) => w
            .pool
            .install(|| chunks.into_par_iter().map(work).collect()),
        None => chunks.into_iter().map(work).collect(),
    }
}

/// Add the workers' buffers over the disks `range` into the given force arrays of those disks
/// (torque may be empty).
fn add_buffers(
    buffers: &[ForceBuffer],
    range: Range<usize>,
    fx: &mut [f64],
    fy: &mut [f64],
    torque: &mut [f64],
) {
    for buf in buffers {
        // The part of `range` the buffer covers, as offsets into the arrays and into the buffer.
        let from = range.start.max(buf.first);
        if from >= range.end {
            continue;
        }
        let (dst, src) = (from - range.start..range.end - range.start, from..range.end);
        for (f, b) in fx[dst.clone()].iter_mut().zip(&buf.fx[src.clone()]) {
            *f += b;
        }
        for (f, b) in fy[dst.clone()].iter_mut().zip(&buf.fy[src.clone()]) {
            *f += b;
        }
        if let (Some(t), Some(bt)) = (torque.get_mut(dst), buf.torque.get(src)) {
            for (f, b) in t.iter_mut().zip(bt) {
                *f += b;
            }
        }
    }
}
