//! The worker threads of the step: which grains each worker owns and the split of the list's
//! per-entry arrays among them. The physics they run is in the modules the stages call; this
//! file only spreads it over threads.
//!
//! In the contact stage each worker computes the forces of its own grains' list entries
//! (contiguous ranges, balanced by entries at each rebuild) and writes nothing else. In the
//! grain stage each worker sums those into its own disks, each disk in the same order whatever
//! the split (`kernel::sum_into_disks`): runs are the same bit for bit on any number of threads.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use rayon::prelude::*;

use crate::contact::kernel::{
    entry_forces_through, sum_into_disks, ContactKernel, DiskSums, EntryForces, KernelInput,
};
use crate::contact::neighbor::{Disks, ListGeometry, Rebuild};
use crate::contact::{ContactStats, NeighborList};
use crate::error::{Result, SimError};
use crate::integrate::{take, GrainChunk};
use crate::state::Particles;

/// Run `f` inside `pool` (so that the serial stages of a step loop run on a worker and no
/// thread hand-off happens per step), or right here without one.
///
/// While `f` runs, the pool's other workers stay awake, polling for the stages' jobs
/// ([`keep_awake`]). A step's parallel stages last tens of microseconds with serial work
/// between them; an idle rayon worker falls asleep in that gap, and waking it again costs a
/// futex call and a scheduler round trip each stage (on 2 threads this made a settling scene
/// 2.4× slower than on 1, a third of it system time).
pub(crate) fn install<R: Send>(
    pool: Option<&rayon::ThreadPool>,
    f: impl FnOnce() -> R + Send,
) -> R {
    let Some(pool) = pool else {
        return f();
    };
    if pool.current_thread_index().is_some() {
        // Already inside: the `install` this runs under keeps the other workers awake.
        return f();
    }
    pool.install(|| {
        let done = Arc::new(AtomicBool::new(false));
        let runner = rayon::current_thread_index();
        let flag = done.clone();
        // The thread running `f` must not take its own copy: `f` would wait under it forever.
        rayon::spawn_broadcast(move |ctx| {
            if Some(ctx.index()) != runner {
                keep_awake(&flag);
            }
        });
        let result = f();
        done.store(true, Ordering::Release);
        result
    })
}

/// A handle on a world's worker threads ([`crate::World::workers`]), for running a caller's
/// loop of many short engine calls inside them: [`Workers::run`].
#[derive(Clone, Default)]
pub struct Workers(pub(crate) Option<Arc<rayon::ThreadPool>>);

impl Workers {
    /// Whether there are worker threads to run on (a world of one thread has none).
    pub fn parallel(&self) -> bool {
        self.0.is_some()
    }

    /// Run `f` on one of the workers, the others kept awake for the stages' jobs until it
    /// returns (without workers, right here). Each `run_steps` entered from outside the pool
    /// hands the loop to a worker and back, and the workers fall asleep between calls: a rig
    /// that samples its devices every few steps would pay that at every sample. Inside `f`
    /// the engine's calls run where they are.
    pub fn run<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        install(self.0.as_deref(), f)
    }
}

/// Run the pool's pending jobs as they appear, spinning in between, until `done`.
fn keep_awake(done: &AtomicBool) {
    while !done.load(Ordering::Acquire) {
        if rayon::yield_now() != Some(rayon::Yield::Executed) {
            std::hint::spin_loop();
        }
    }
}

/// Scratch of the grain stage's sums (+0.0 between steps; see [`DiskSums`]): each disk's
/// running sum as a neighbour and each grain's as an owner, split among the workers as the
/// disks are.
#[derive(Default)]
struct RunningSums {
    as_neighbor: Vec<[f64; 4]>,
    as_owner: Vec<[f64; 4]>,
}

/// The workers of a world and the grain range each owns (one range, no pool, with one thread).
pub(crate) struct Threads {
    pool: Option<Arc<rayon::ThreadPool>>,
    /// The grain stage's scratch for the contact forces' sums.
    sums: RunningSums,
    /// Each worker's grains in the contact loop and the list rebuild: balanced by list entries.
    ranges: Vec<Range<usize>>,
    /// Each worker's grains in the passes over the grains (kicks, drift, field forces): an
    /// even split, since their work is the same for every grain. Each grain's arithmetic is
    /// the same whatever the split, so the split changes no result. Balanced by list entries
    /// instead, the worker with the pack's sparse top got more grains, and the 2-thread step
    /// was 13% slower (paired median of 15 interleaved runs on the peer pack). With the contact
    /// sums in this stage, a split weighted by each grain's entries (as owner and neighbour)
    /// made no difference in 6 interleaved pairs (2026-12-21, AMD EPYC).
    grain_ranges: Vec<Range<usize>>,
    /// Which contact loop the workers run (the same forces either way).
    pub(crate) kernel: ContactKernel,
}

impl Threads {
    /// `threads` workers (at least one) over `n_grains` grains, split evenly until the first
    /// neighbour list balances them.
    pub fn new(threads: usize, n_grains: usize) -> Result<Threads> {
        let t = threads.max(1);
        let ranges: Vec<Range<usize>> = (0..t)
            .map(|k| (k * n_grains / t)..((k + 1) * n_grains / t))
            .collect();
        let grain_ranges = ranges.clone();
        if t == 1 {
            return Ok(Threads {
                pool: None,
                sums: RunningSums::default(),
                ranges,
                grain_ranges,
                kernel: ContactKernel::fastest(),
            });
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
        Ok(Threads {
            pool: Some(Arc::new(pool)),
            sums: RunningSums::default(),
            ranges,
            grain_ranges,
            kernel: ContactKernel::fastest(),
        })
    }

    /// The pool, for running a whole step loop inside it with [`install`].
    pub fn pool(&self) -> Option<Arc<rayon::ThreadPool>> {
        self.pool.clone()
    }

    /// Split the grains among the workers so that each gets about the same number of
    /// neighbour-list entries (the force loop's work). Called at each rebuild: the split, and so
    /// the order in which forces are summed, depends only on the list.
    pub fn balance(&mut self, list: &NeighborList, n_grains: usize) {
        let t = self.ranges.len();
        if t == 1 || list.start.len() != n_grains + 1 {
            return;
        }
        let total = list.start[n_grains] as usize;
        let mut bounds = vec![0usize];
        for k in 1..t {
            let target = (total * k / t) as u32;
            let at = list.start.partition_point(|&s| s < target).min(n_grains);
            bounds.push(at.max(*bounds.last().unwrap_or(&0)));
        }
        bounds.push(n_grains);
        self.ranges = bounds.windows(2).map(|w| w[0]..w[1]).collect();
    }

    /// Rebuild `list` over `disks`, each worker building the entries of its own grains; the
    /// parts are joined in grain order, so the list is the serial rebuild's exactly.
    pub fn rebuild_list(
        &self,
        list: &mut NeighborList,
        disks: &Disks<'_>,
        geometry: &ListGeometry,
    ) {
        let parts = {
            let rebuild = Rebuild::new(list, disks, geometry);
            match &self.pool {
                None => vec![rebuild.part(0..disks.n_grains)],
                Some(p) => p.install(|| {
                    self.ranges
                        .par_iter()
                        .map(|r| rebuild.part(r.clone()))
                        .collect()
                }),
            }
        };
        list.assemble(parts, disks);
    }

    /// Run `work` on each worker's grains (its even share), on its thread; the results in
    /// worker order.
    pub fn map_chunks<R: Send>(
        &self,
        particles: &mut Particles,
        work: impl Fn(GrainChunk<'_>) -> R + Sync + Send,
    ) -> Vec<R> {
        let chunks = particles.grain_chunks(&self.grain_ranges);
        over_workers(self.pool.as_deref(), chunks, &work)
    }

    /// Sum the list's per-entry forces into the disks (the wall particles here, each worker's
    /// grains on its thread), then run `work` on each worker's grains; its results in worker
    /// order.
    pub fn with_forces_summed<R: Send>(
        &mut self,
        particles: &mut Particles,
        list: &NeighborList,
        work: impl Fn(&mut GrainChunk<'_>) -> R + Sync + Send,
    ) -> Vec<R> {
        if particles.torque.is_empty() {
            self.sum_then::<false, R>(particles, list, work)
        } else {
            self.sum_then::<true, R>(particles, list, work)
        }
    }

    fn sum_then<const ROTATION: bool, R: Send>(
        &mut self,
        particles: &mut Particles,
        list: &NeighborList,
        work: impl Fn(&mut GrainChunk<'_>) -> R + Sync + Send,
    ) -> Vec<R> {
        let (entries, start) = (&list.entries, &list.start[..]);
        let n_grains = particles.n_grains;
        let n = particles.len();
        let sums = &mut self.sums;
        sums.as_neighbor.resize(n, [0.0; 4]);
        sums.as_owner.resize(n_grains, [0.0; 4]);
        let (grains_as_neighbor, walls_as_neighbor) = sums.as_neighbor.split_at_mut(n_grains);
        // The wall particles own no entries: only their shares as neighbours.
        let wall_torque: &mut [f64] = if ROTATION {
            &mut particles.torque[n_grains..]
        } else {
            &mut []
        };
        let walls = DiskSums {
            fx: &mut particles.fx[n_grains..],
            fy: &mut particles.fy[n_grains..],
            torque: wall_torque,
            as_neighbor: walls_as_neighbor,
            as_owner: &mut [],
        };
        sum_into_disks::<ROTATION>(entries, start, n_grains..n, walls);
        let mut rest = [grains_as_neighbor, &mut sums.as_owner[..]];
        let mut items = Vec::with_capacity(self.grain_ranges.len());
        for chunk in particles.grain_chunks(&self.grain_ranges) {
            let scratch = rest.each_mut().map(|v| take(v, 0, chunk.len()));
            items.push((chunk, scratch));
        }
        let run = |(mut c, [as_neighbor, as_owner]): (GrainChunk<'_>, [&mut [[f64; 4]]; 2])| {
            let disks = c.first..c.first + c.len();
            let out = DiskSums {
                fx: c.fx,
                fy: c.fy,
                torque: c.torque,
                as_neighbor,
                as_owner,
            };
            sum_into_disks::<ROTATION>(entries, start, disks, out);
            work(&mut c)
        };
        over_workers(self.pool.as_deref(), items, &run)
    }

    /// The contact stage over the workers: each computes the forces of its own grains' list
    /// entries into its share of the list's per-entry arrays, with its entries' springs.
    pub fn contact_forces<const FRICTION: bool, const ROTATION: bool>(
        &mut self,
        input: &KernelInput<'_>,
        list: &mut NeighborList,
        n_grains: usize,
    ) -> ContactStats {
        let kernel = self.kernel;
        list.prepare_entries(input.x.len(), ROTATION);
        let (start, neighbors, pair) = (&list.start, &list.neighbors, &list.pair);
        // Each worker owns a contiguous range of grains, so their entries' springs and forces
        // split alike.
        let mut shares = Vec::with_capacity(self.ranges.len());
        let mut history: &mut [f64] = &mut list.history;
        let mut rows: &mut [[f64; 4]] = &mut list.entries.rows;
        let mut force_rows: &mut [[f64; 2]] = &mut list.entries.force_rows;
        let owner = &list.entries.owner;
        // One worker's share of the loop: its grains, its entries' springs and forces.
        let run = |range: Range<usize>, history: &mut [f64], entry: &mut EntryForces<'_>| {
            entry_forces_through::<FRICTION, ROTATION>(
                kernel, input, start, neighbors, owner, pair, range, n_grains, history, entry,
            )
        };
        for range in &self.ranges {
            let entries = (start[range.end] - start[range.start]) as usize;
            let springs = if FRICTION { entries } else { 0 };
            let (with, without) = if ROTATION { (entries, 0) } else { (0, entries) };
            let entry = EntryForces {
                rows: take(&mut rows, 0, with),
                force_rows: take(&mut force_rows, 0, without),
            };
            shares.push((range.clone(), take(&mut history, 0, springs), entry));
        }
        let Some(pool) = self.pool.as_ref() else {
            let (_, history, mut entry) = shares.remove(0);
            return run(0..n_grains, history, &mut entry);
        };
        let (first_range, first_history, mut first_entry) = shares.remove(0);
        let (first, others) = pool.install(|| {
            join_spinning(
                || run(first_range, first_history, &mut first_entry),
                || {
                    shares
                        .into_par_iter()
                        .map(|(range, history, mut entry)| run(range, history, &mut entry))
                        .reduce(ContactStats::default, ContactStats::merge)
                },
            )
        });
        first.merge(others)
    }
}

/// `work` on each worker's item, on its thread (here, without a pool); the results in worker
/// order.
fn over_workers<T: Send, R: Send>(
    pool: Option<&rayon::ThreadPool>,
    items: Vec<T>,
    work: &(impl Fn(T) -> R + Sync),
) -> Vec<R> {
    match pool {
        Some(p) => p.install(|| split_map(items, work)),
        None => items.into_iter().map(work).collect(),
    }
}

/// `rayon::join(a, b)`, with the calling thread spinning (and running `b` itself if no other
/// thread took it) until `b` is done, before join waits for it. Join's own wait yields to the
/// operating system each round (a `sched_yield` system call, about a microsecond here, then
/// sleep): on the 2-thread peer pack that was 1.7 calls a step, whenever the other half
/// finished last.
fn join_spinning<RA: Send, RB: Send>(
    a: impl FnOnce() -> RA + Send,
    b: impl FnOnce() -> RB + Send,
) -> (RA, RB) {
    let b_done = AtomicBool::new(false);
    rayon::join(
        || {
            let ra = a();
            while !b_done.load(Ordering::Acquire) {
                if rayon::yield_local() != Some(rayon::Yield::Executed) {
                    std::hint::spin_loop();
                }
            }
            ra
        },
        || {
            let rb = b();
            b_done.store(true, Ordering::Release);
            rb
        },
    )
}

/// `work` on every item, the halves in parallel by `join_spinning` (a step's stages are tens of
/// microseconds: a parallel iterator's splitting and collecting cost a measurable part of that,
/// a join of two closures almost nothing). Results in the items' order.
fn split_map<T: Send, R: Send>(mut items: Vec<T>, work: &(impl Fn(T) -> R + Sync)) -> Vec<R> {
    if items.len() <= 1 {
        return items.into_iter().map(work).collect();
    }
    let back = items.split_off(items.len() / 2);
    let (mut front, back) = join_spinning(|| split_map(items, work), || split_map(back, work));
    front.extend(back);
    front
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::neighbor::Disks;

    #[test]
    fn a_rebuild_split_among_workers_is_the_serial_rebuild() {
        // 300 grains and 20 wall particles scattered in a periodic strip, rebuilt twice (the
        // second carries springs): the parts joined equal the serial list entry for entry.
        let n_grains = 300;
        let n = n_grains + 20;
        let x: Vec<f64> = (0..n).map(|k| (k as f64 * 7.31) % 20.0).collect();
        let mut y: Vec<f64> = (0..n).map(|k| (k as f64 * 3.17) % 25.0).collect();
        let radius: Vec<f64> = (0..n).map(|k| if k % 2 == 0 { 0.5 } else { 0.7 }).collect();
        let inv_mass: Vec<f64> = (0..n)
            .map(|k| if k < n_grains { 1.0 } else { 0.0 })
            .collect();
        let geometry = ListGeometry {
            period_x: Some(20.0),
            skin: 0.3,
            friction: true,
            damping: [50.0, 50.0],
        };
        let threads = Threads::new(3, n_grains).unwrap();
        let (mut serial, mut split) = (NeighborList::default(), NeighborList::default());
        for round in 0..2 {
            let disks = Disks {
                x: &x,
                y: &y,
                radius: &radius,
                inv_mass: &inv_mass,
                n_grains,
            };
            serial.rebuild(&disks, &geometry);
            threads.rebuild_list(&mut split, &disks, &geometry);
            assert_eq!(serial.start, split.start, "round {round}");
            assert_eq!(serial.neighbors, split.neighbors);
            assert_eq!(serial.pair, split.pair);
            assert_eq!(serial.history, split.history);
            // Springs to carry into the second round, and a small move.
            for (k, h) in serial.history.iter_mut().enumerate() {
                *h = k as f64;
            }
            split.history.clone_from(&serial.history);
            for v in &mut y {
                *v += 0.05;
            }
        }
        assert!(
            serial.neighbors.len() > 300,
            "{} entries",
            serial.neighbors.len()
        );
        assert!(serial.history.iter().any(|&h| h > 0.0), "no spring carried");
    }
}
