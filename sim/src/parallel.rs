//! The worker threads of the step: which grains each worker owns, the force buffers of workers
//! beyond the first, and the split of the tangential history among them. The physics they run
//! is in the modules the stages call; this file only spreads it over threads.
//!
//! Each worker owns a contiguous range of grains, balanced by neighbour-list entries at each
//! rebuild. In the contact loop worker 0 accumulates straight into the particles' arrays and
//! workers 1.. into their buffers, which the field-force stage adds in worker order: runs are
//! bit-identical for a given thread count, and agree with other counts to round-off.

use std::ops::Range;
use std::sync::Arc;

use rayon::prelude::*;

use crate::contact::kernel::{accumulate, KernelInput, KernelOutput};
use crate::contact::{ContactStats, NeighborList};
use crate::error::{Result, SimError};
use crate::integrate::GrainChunk;
use crate::state::Particles;

/// Run `f` inside `pool` (so that the serial stages of a step loop run on a worker and no
/// thread hand-off happens per step), or right here without one.
pub(crate) fn install<R: Send>(
    pool: Option<&rayon::ThreadPool>,
    f: impl FnOnce() -> R + Send,
) -> R {
    match pool {
        Some(pool) => pool.install(f),
        None => f(),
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
    ranges: Vec<Range<usize>>,
}

impl Threads {
    /// `threads` workers (at least one) over `n_grains` grains, split evenly until the first
    /// neighbour list balances them.
    pub fn new(threads: usize, n_grains: usize) -> Result<Threads> {
        let t = threads.max(1);
        let ranges = (0..t)
            .map(|k| (k * n_grains / t)..((k + 1) * n_grains / t))
            .collect();
        if t == 1 {
            return Ok(Threads { pool: None, ranges });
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

    /// Run `work` on each worker's grains, on its thread; the results in worker order.
    pub fn map_chunks<R: Send>(
        &self,
        particles: &mut Particles,
        work: impl Fn(GrainChunk<'_>) -> R + Sync + Send,
    ) -> Vec<R> {
        let chunks = particles.grain_chunks(&self.ranges);
        match &self.pool {
            Some(p) => p
                .pool
                .install(|| chunks.into_par_iter().map(work).collect()),
            None => chunks.into_iter().map(work).collect(),
        }
    }

    /// Add the other workers' contact forces into the particles' arrays, then run `work` on each
    /// worker's grains (each worker sums the buffers over its own grains first).
    pub fn with_forces_summed(
        &self,
        particles: &mut Particles,
        work: impl Fn(&mut GrainChunk<'_>) + Sync + Send,
    ) {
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
            work(&mut c);
        });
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
        let (start, neighbors, pair) = (&list.start, &list.neighbors, &list.pair);
        let Some(pool) = self.pool.as_mut() else {
            return accumulate::<FRICTION, ROTATION>(
                input,
                start,
                neighbors,
                pair,
                0..n_grains,
                n_grains,
                &mut list.history,
                out,
            );
        };
        // Each worker owns a contiguous range of grains and the history entries of their pairs.
        let mut histories = Vec::with_capacity(self.ranges.len());
        let mut rest: &mut [f64] = &mut list.history;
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
        let buffers = &mut pool.buffers;
        let (first, others) = pool.pool.install(|| {
            rayon::join(
                || {
                    accumulate::<FRICTION, ROTATION>(
                        input,
                        start,
                        neighbors,
                        pair,
                        first_range,
                        n_grains,
                        first_history,
                        out,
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
                                input,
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
