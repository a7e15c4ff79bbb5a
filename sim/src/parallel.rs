//! The worker threads of the step: which grains each worker owns, the force buffers of workers
//! beyond the first, and the split of the tangential history among them. The physics they run
//! is in the modules the stages call; this file only spreads it over threads.
//!
//! Each worker owns a contiguous range of grains, balanced by neighbour-list entries at each
//! rebuild. In the contact loop worker 0 accumulates straight into the particles' arrays and
//! workers 1.. into their buffers, which the field-force stage adds in worker order: runs are
//! bit-identical for a given thread count, and agree with other counts to round-off.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use rayon::prelude::*;

use crate::contact::kernel::{
    accumulate, accumulate_in_passes, ContactKernel, EntryForces, KernelInput, KernelOutput,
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

/// The worker pool and the buffers of workers 1.. (none with one thread).
struct Pool {
    pool: Arc<rayon::ThreadPool>,
    buffers: Vec<ForceBuffer>,
}

/// The workers of a world and the grain range each owns (one range, no pool, with one thread).
pub(crate) struct Threads {
    pool: Option<Pool>,
    /// Each worker's grains in the contact loop and the list rebuild: balanced by list entries.
    ranges: Vec<Range<usize>>,
    /// Each worker's grains in the passes over the grains (kicks, drift, field forces): an
    /// even split, since their work is the same for every grain. Each grain's arithmetic is
    /// the same whatever the split, so the split changes no result. Balanced by list entries
    /// instead, the worker with the pack's sparse top got more grains, and the 2-thread step
    /// was 13% slower (paired median of 15 interleaved runs on the peer pack).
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
            pool: Some(Pool {
                pool: Arc::new(pool),
                buffers: (1..t).map(|_| ForceBuffer::default()).collect(),
            }),
            ranges,
            grain_ranges,
            kernel: ContactKernel::fastest(),
        })
    }

    /// The pool, for running a whole step loop inside it with [`install`].
    pub fn pool(&self) -> Option<Arc<rayon::ThreadPool>> {
        self.pool.as_ref().map(|p| p.pool.clone())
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
                Some(p) => p.pool.install(|| {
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
        match &self.pool {
            Some(p) => p.pool.install(|| split_map(chunks, &work)),
            None => chunks.into_iter().map(work).collect(),
        }
    }

    /// Add the other workers' contact forces into the particles' arrays, then run `work` on each
    /// worker's grains (each worker sums the buffers over its own grains first); its results in
    /// worker order.
    pub fn with_forces_summed<R: Send>(
        &self,
        particles: &mut Particles,
        work: impl Fn(&mut GrainChunk<'_>) -> R + Sync + Send,
    ) -> Vec<R> {
        let buffers = self.pool.as_ref().map_or(&[][..], |p| &p.buffers[..]);
        let n_grains = particles.n_grains;
        let n = particles.len();
        // The wall particles' share (grains follow, per chunk).
        let wall_torque: &mut [f64] = if particles.torque.is_empty() {
            &mut []
        } else {
            &mut particles.torque[n_grains..]
        };
        add_buffers(
            buffers,
            n_grains..n,
            &mut particles.fx[n_grains..],
            &mut particles.fy[n_grains..],
            wall_torque,
        );
        self.map_chunks(particles, |mut c| {
            let first = c.first;
            add_buffers(buffers, first..first + c.len(), c.fx, c.fy, c.torque);
            work(&mut c)
        })
    }

    /// The contact force loop over the workers: worker 0 into `out`, workers 1.. into their
    /// buffers, each with the tangential springs of its own grains' list entries.
    pub fn contact_forces<const FRICTION: bool, const ROTATION: bool>(
        &mut self,
        input: &KernelInput<'_>,
        list: &mut NeighborList,
        out: &mut KernelOutput<'_>,
        n_grains: usize,
    ) -> ContactStats {
        let n = input.x.len();
        let kernel = self.kernel;
        if kernel.on_lanes() {
            list.prepare_passes(FRICTION);
        }
        let (start, neighbors, pair, owner) =
            (&list.start, &list.neighbors, &list.pair, &list.owner);
        // One worker's share of the loop: its grains, its entries' springs and scratch.
        let run = |range: Range<usize>,
                   history: &mut [f64],
                   entry: &mut EntryForces<'_>,
                   out: &mut KernelOutput<'_>| match kernel {
            ContactKernel::Lanes | ContactKernel::Lanes4 => {
                accumulate_in_passes::<FRICTION, ROTATION>(
                    kernel, input, start, neighbors, owner, pair, range, n_grains, history, entry,
                    out,
                )
            }
            ContactKernel::Scalar => accumulate::<FRICTION, ROTATION>(
                input, start, neighbors, pair, range, n_grains, history, out,
            ),
        };
        // Each worker owns a contiguous range of grains, so the springs of their entries and
        // the lanes' scratch split alike (the scratch is empty for the scalar loop).
        let mut shares = Vec::with_capacity(self.ranges.len());
        let mut history: &mut [f64] = &mut list.history;
        let mut scratch = [
            &mut list.entry_fx[..],
            &mut list.entry_fy[..],
            &mut list.entry_ft[..],
        ];
        let mut owner_scratch = [
            &mut list.owner_fx[..],
            &mut list.owner_fy[..],
            &mut list.owner_torque[..],
        ];
        for range in &self.ranges {
            let entries = (start[range.end] - start[range.start]) as usize;
            let springs = if FRICTION { entries } else { 0 };
            let [fx, fy, ft] = scratch.each_mut().map(|v| take(v, 0, entries));
            let [owner_fx, owner_fy, owner_torque] =
                owner_scratch.each_mut().map(|v| take(v, 0, range.len()));
            let entry = EntryForces {
                fx,
                fy,
                ft,
                owner_fx,
                owner_fy,
                owner_torque,
            };
            shares.push((take(&mut history, 0, springs), entry));
        }
        let Some(pool) = self.pool.as_mut() else {
            let (history, mut entry) = shares.remove(0);
            return run(0..n_grains, history, &mut entry, out);
        };
        let (first_history, mut first_entry) = shares.remove(0);
        let first_range = self.ranges[0].clone();
        let other_ranges = &self.ranges[1..];
        let buffers = &mut pool.buffers;
        let (first, others) = pool.pool.install(|| {
            join_spinning(
                || run(first_range, first_history, &mut first_entry, out),
                || {
                    buffers
                        .par_iter_mut()
                        .zip(shares.into_par_iter())
                        .zip(other_ranges.par_iter())
                        .map(|((buf, (history, mut entry)), range)| {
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
                            run(range.clone(), history, &mut entry, &mut out)
                        })
                        .reduce(ContactStats::default, ContactStats::merge)
                },
            )
        });
        first.merge(others)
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
