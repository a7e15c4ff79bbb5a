//! The worker threads of the step: which grains each worker owns and the split of the list's
//! per-entry arrays among them. The physics they run is in the modules the stages call; this
//! file only spreads it over threads.
//!
//! In the contact stage each worker computes the forces of its own grains' list entries
//! (contiguous ranges, each the worker's share of the entries) and writes nothing else. In the
//! grain stage each worker sums those into its own disks, each disk in the same order whatever
//! the split (`kernel::sum_into_disks`): runs are the same bit for bit on any number of threads.
//!
//! Since no result depends on the split, the split follows the workers' measured speed
//! ([`Shares`]): a core that a shared host slows down gets a smaller share, so that the stage
//! does not wait on it.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use crate::contact::dispatch::{entry_forces_through, ContactKernel};
use crate::contact::kernel::{sum_into_disks, DiskSums, EntryForces, KernelInput};
use crate::contact::neighbor::{Disks, EntryArrays, ListGeometry, Rebuild};
use crate::contact::{ContactStats, NeighborList};
use crate::error::{Result, SimError};
use crate::state::Particles;
use crate::state::{take, GrainChunk, PerWorker, INLINE_WORKERS};

/// Run `f` inside `pool` (so that the serial stages of a step loop run on a worker and no
/// thread hand-off happens per step), or right here without one.
///
/// While `f` runs, the pool's other workers stay awake, polling for the stages' jobs
/// ([`keep_awake`]). A step's parallel stages last tens of microseconds with serial work
/// between them; an idle rayon worker falls asleep in that gap, and waking it again costs a
/// futex call and a scheduler round trip each stage (on 2 threads a settling scene ran slower
/// than on 1; docs/engine.md, "Measurements behind the code").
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

/// Stage calls between two re-sizings of the workers' shares.
const SHARES_WINDOW: u32 = 32;
/// How far a re-sizing moves each share toward the one its window measured (the rest stays):
/// a window's times carry the host's noise, so a share follows a sustained change over a few
/// windows rather than jumping at one.
const SHARES_STEP: f64 = 0.25;
/// No worker's share falls below this fraction of an even one, whatever a window measured (a
/// worker descheduled for a whole window would otherwise be left without work, and so without
/// a measurement to recover by).
const SHARES_FLOOR: f64 = 0.25;

/// The fraction of a stage's work each worker gets, sized from the speed each share ran at.
///
/// On a shared host one core can run slower than the other for seconds (another tenant's
/// load), and a stage split evenly then waits on that core at every step: in a probe on the
/// 2-thread peer pack one worker's half of the contact stage took 898 ms over a run, the
/// other's 744 ms, and in another run they took the same. Each share is timed on its own
/// thread, from the stage's start to the share's end, so that a worker's time includes the
/// hand-off that brought it its share (the thread that starts the stage runs its own share at
/// once; the other waits for the job, about 0.6 µs on the peer pack); every
/// [`SHARES_WINDOW`] calls the fractions move toward each worker's speed (work units per
/// second in the window), so that the shares end together. Work is entries in the contact
/// stage and grains in the grain stage. The split changes no result (see the module doc), so
/// a run stays the same bit for bit.
#[derive(Debug, Clone)]
pub(crate) struct Shares {
    /// Each worker's fraction, summing to 1.
    fractions: Vec<f64>,
    /// In the current window: each share's work units and seconds.
    work: Vec<f64>,
    seconds: Vec<f64>,
    calls: u32,
    /// Fractions fixed by a test: `record` leaves them.
    pinned: bool,
}

impl Shares {
    fn even(workers: usize) -> Shares {
        let t = workers.max(1);
        Shares {
            fractions: vec![1.0 / t as f64; t],
            work: vec![0.0; t],
            seconds: vec![0.0; t],
            calls: 0,
            pinned: false,
        }
    }

    /// Record one stage call: each share's work units and seconds, in worker order (an
    /// iterator, so that the step loop allocates nothing for it). Returns whether the
    /// fractions changed (at the end of a window).
    fn record(&mut self, shares: impl IntoIterator<Item = (usize, f64)>) -> bool {
        if self.pinned {
            return false;
        }
        for (k, (w, s)) in shares.into_iter().enumerate().take(self.work.len()) {
            self.work[k] += w as f64;
            self.seconds[k] += s;
        }
        self.calls += 1;
        if self.calls < SHARES_WINDOW {
            return false;
        }
        let speeds: Vec<f64> = self
            .work
            .iter()
            .zip(&self.seconds)
            .map(|(w, s)| if *s > 0.0 { w / s } else { 0.0 })
            .collect();
        self.work.fill(0.0);
        self.seconds.fill(0.0);
        self.calls = 0;
        let measured = |v: &f64| v.is_finite() && *v > 0.0;
        let total: f64 = speeds.iter().sum();
        if !speeds.iter().all(measured) || !measured(&total) {
            // A share with no work or no time measured says nothing about its worker.
            return false;
        }
        let t = self.fractions.len() as f64;
        let floor = SHARES_FLOOR / t;
        for (f, v) in self.fractions.iter_mut().zip(&speeds) {
            *f = (1.0 - SHARES_STEP) * *f + SHARES_STEP * v / total;
        }
        // Raise the shares below the floor to it, taking the difference from the others in
        // proportion to what they hold above it (the floors sum to less than 1).
        let deficit: f64 = self.fractions.iter().map(|f| (floor - f).max(0.0)).sum();
        let above: f64 = self.fractions.iter().map(|f| (f - floor).max(0.0)).sum();
        for f in &mut self.fractions {
            *f = if *f <= floor {
                floor
            } else {
                *f - deficit * (*f - floor) / above
            };
        }
        true
    }

    /// The bounds splitting `0..total` units in these fractions: `t + 1` non-decreasing
    /// values from 0 to `total`.
    fn bounds(&self, total: usize) -> Vec<usize> {
        let mut bounds = Vec::with_capacity(self.fractions.len() + 1);
        bounds.push(0);
        let mut cumulative = 0.0;
        for f in &self.fractions[..self.fractions.len() - 1] {
            cumulative += f;
            let at = ((cumulative * total as f64).round() as usize).min(total);
            bounds.push(at.max(*bounds.last().unwrap_or(&0)));
        }
        bounds.push(total);
        bounds
    }

    /// Replace the fractions (tests: a run must not depend on them).
    #[cfg(test)]
    fn pin(&mut self, fractions: &[f64]) {
        self.fractions = fractions.to_vec();
        self.pinned = true;
    }
}

/// Scratch of the grain stage's sums (+0.0 where no sum step writes; see [`DiskSums`]): each disk's
/// running sum as a neighbour and each grain's as an owner, split among the workers as the
/// disks are.
#[derive(Default)]
struct RunningSums {
    as_neighbor: Vec<[f64; 4]>,
    as_owner: Vec<[f64; 4]>,
    /// The list's index arrays the scratch was zeroed for (`EntryArrays::generation`).
    zeroed_for: Option<u64>,
}

/// The workers of a world and the grain range each owns (one range, no pool, with one thread).
pub(crate) struct Threads {
    pool: Option<Arc<rayon::ThreadPool>>,
    /// The grain stage's scratch for the contact forces' sums.
    sums: RunningSums,
    /// Each worker's grains in the contact loop and the list rebuild: its share of the list's
    /// entries (`contact_shares`).
    ranges: Vec<Range<usize>>,
    /// Each worker's grains in the passes over the grains (kicks, drift, field forces): its
    /// share of the grains (`grain_shares`), even until measured, since their work is about
    /// the same for every grain. Each grain's arithmetic is
    /// the same whatever the split, so the split changes no result. Balanced by list entries
    /// instead, the worker with the pack's sparse top got more grains, and the 2-thread step
    /// was slower; a split weighted by each grain's entries (as owner and neighbour) made no
    /// difference (docs/engine.md, "Measurements behind the code").
    grain_ranges: Vec<Range<usize>>,
    /// The workers' shares of the contact stage (entries) and of the grain stage (grains).
    contact_shares: Shares,
    grain_shares: Shares,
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
                contact_shares: Shares::even(1),
                grain_shares: Shares::even(1),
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
            contact_shares: Shares::even(t),
            grain_shares: Shares::even(t),
            kernel: ContactKernel::fastest(),
        })
    }

    /// The pool, for running a whole step loop inside it with [`install`].
    pub fn pool(&self) -> Option<Arc<rayon::ThreadPool>> {
        self.pool.clone()
    }

    /// Split the grains among the workers so that each gets its share of the neighbour-list
    /// entries (the force loop's work; even shares until the workers' speeds are measured).
    /// Called at each rebuild.
    pub fn balance(&mut self, list: &NeighborList, n_grains: usize) {
        if self.ranges.len() == 1 || list.start.len() != n_grains + 1 {
            return;
        }
        self.cut_contact_ranges(&list.start);
    }

    /// The contact ranges from the contact shares and the list's entry offsets `start`.
    fn cut_contact_ranges(&mut self, start: &[u32]) {
        let Some(&total) = start.last() else {
            return;
        };
        let n_grains = start.len() - 1;
        let targets = self.contact_shares.bounds(total as usize);
        let mut bounds = vec![0usize];
        for &target in &targets[1..targets.len() - 1] {
            let at = start
                .partition_point(|&s| (s as usize) < target)
                .min(n_grains);
            bounds.push(at.max(*bounds.last().unwrap_or(&0)));
        }
        bounds.push(n_grains);
        self.ranges = bounds.windows(2).map(|w| w[0]..w[1]).collect();
    }

    /// The grain ranges from the grain shares.
    fn cut_grain_ranges(&mut self) {
        let n_grains = self.grain_ranges.last().map_or(0, |r| r.end);
        let bounds = self.grain_shares.bounds(n_grains);
        self.grain_ranges = bounds.windows(2).map(|w| w[0]..w[1]).collect();
    }

    /// Pin both stages' fractions (tests: a run must not depend on them). The grain ranges
    /// follow at once, the contact ranges at the next list build.
    #[cfg(test)]
    pub(crate) fn pin_shares(&mut self, fractions: &[f64]) {
        self.contact_shares.pin(fractions);
        self.grain_shares.pin(fractions);
        self.cut_grain_ranges();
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
    ) -> PerWorker<R> {
        let chunks = particles.grain_chunks(&self.grain_ranges);
        over_workers(self.pool.as_deref(), chunks, &work)
    }

    /// Sum the list's per-entry forces into the disks (each worker's grains, and the wall
    /// particles whose rows it computed, on its thread), then run `work` on each worker's
    /// grains; its results in worker order.
    pub fn with_forces_summed<R: Send>(
        &mut self,
        particles: &mut Particles,
        list: &NeighborList,
        work: impl Fn(&mut GrainChunk<'_>) -> R + Sync + Send,
    ) -> PerWorker<R> {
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
    ) -> PerWorker<R> {
        let (entries, start) = (&list.entries, &list.start[..]);
        let n_grains = particles.n_grains;
        let n = particles.len();
        let workers = self.grain_ranges.len();
        let wall_cuts = wall_cuts(entries, n_grains..n, &self.ranges, workers);
        let sums = &mut self.sums;
        if sums.zeroed_for != Some(entries.generation)
            || sums.as_neighbor.len() != n
            || sums.as_owner.len() != n_grains
        {
            // Every sum step overwrites its disk's scratch, so only a disk without steps reads
            // it, and finds +0.0 there until the steps change.
            sums.as_neighbor.clear();
            sums.as_neighbor.resize(n, [0.0; 4]);
            sums.as_owner.clear();
            sums.as_owner.resize(n_grains, [0.0; 4]);
            sums.zeroed_for = Some(entries.generation);
        }
        let (grains_as_neighbor, walls_as_neighbor) = sums.as_neighbor.split_at_mut(n_grains);
        let mut rest = [grains_as_neighbor, &mut sums.as_owner[..]];
        let (chunks, [mut wall_fx, mut wall_fy, mut wall_torque]) =
            particles.grain_chunks_and_wall_forces(&self.grain_ranges);
        let mut wall_scratch = walls_as_neighbor;
        let mut items = PerWorker::with_capacity(chunks.len());
        for (chunk, cut) in chunks.into_iter().zip(wall_cuts.windows(2)) {
            let scratch = rest.each_mut().map(|v| take(v, 0, chunk.len()));
            // The wall particles own no entries: only their shares as neighbours.
            let walls_len = cut[1] - cut[0];
            let walls = DiskSums {
                fx: take(&mut wall_fx, 0, walls_len),
                fy: take(&mut wall_fy, 0, walls_len),
                torque: take(&mut wall_torque, 0, if ROTATION { walls_len } else { 0 }),
                as_neighbor: take(&mut wall_scratch, 0, walls_len),
                as_owner: &mut [],
            };
            items.push((
                chunk,
                scratch,
                (walls, n_grains + cut[0]..n_grains + cut[1]),
            ));
        }
        // The shares' times set the next cuts; one worker has nothing to balance (no clock read).
        let stage_started = self.pool.is_some().then(Instant::now);
        type Item<'c> = (
            GrainChunk<'c>,
            [&'c mut [[f64; 4]]; 2],
            (DiskSums<'c>, Range<usize>),
        );
        let run = |(mut c, [as_neighbor, as_owner], (walls, wall_disks)): Item<'_>| {
            sum_into_disks::<ROTATION>(entries, start, wall_disks, walls);
            let disks = c.first..c.first + c.len();
            let out = DiskSums {
                fx: c.fx,
                fy: c.fy,
                torque: c.torque,
                as_neighbor,
                as_owner,
            };
            sum_into_disks::<ROTATION>(entries, start, disks, out);
            let result = work(&mut c);
            (result, c.len(), seconds_since(stage_started))
        };
        let timed = over_workers(self.pool.as_deref(), items, &run);
        if self.pool.is_some() && self.grain_shares.record(timed.iter().map(|t| (t.1, t.2))) {
            self.cut_grain_ranges();
        }
        timed.into_iter().map(|(r, _, _)| r).collect()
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
        list.prepare_entries(input.radius, ROTATION);
        let (start, neighbors, pair) = (&list.start, &list.neighbors, &list.pair);
        // Each worker owns a contiguous range of grains, so their entries' springs and forces
        // split alike.
        let mut shares = PerWorker::with_capacity(self.ranges.len());
        let mut history: &mut [f64] = &mut list.history;
        let mut rows: &mut [[f64; 4]] = &mut list.entries.rows;
        let mut force_rows: &mut [[f64; 2]] = &mut list.entries.force_rows;
        let owner = (&list.entries.owner[..], &list.entries.owner_radius[..]);
        // One worker's share of the loop: its grains, its entries' springs and forces.
        let run = |range: Range<usize>, history: &mut [f64], entry: &mut EntryForces<'_>| {
            entry_forces_through::<FRICTION, ROTATION>(
                kernel, input, start, neighbors, owner, pair, range, n_grains, history, entry,
            )
        };
        // A share timed on its thread: its stats, entries and seconds from the stage's start
        // (with workers to balance).
        let stage_started = self.pool.is_some().then(Instant::now);
        let timed = |range: Range<usize>, history: &mut [f64], entry: &mut EntryForces<'_>| {
            let entries = (start[range.end] - start[range.start]) as usize;
            let stats = run(range, history, entry);
            (stats, entries, seconds_since(stage_started))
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
        let pool = self.pool.as_deref();
        let timed_shares = over_workers(pool, shares, &|(range, history, mut entry)| {
            timed(range, history, &mut entry)
        });
        let stats = timed_shares
            .iter()
            .fold(ContactStats::default(), |stats, o| stats.merge(o.0));
        let timings = timed_shares.iter().map(|o| (o.1, o.2));
        if pool.is_some() && self.contact_shares.record(timings) {
            self.cut_contact_ranges(&list.start);
        }
        stats
    }
}

/// Offsets into the wall particles, one more than the workers (inline as [`PerWorker`] is).
type WallCuts = smallvec::SmallVec<[usize; INLINE_WORKERS + 1]>;

/// Which wall particles (of `walls`, the disks after the grains) each of the grain stage's
/// `workers` sums: a wall particle goes to the worker whose contact range (`contact_ranges`)
/// holds the owner of its first entry as a neighbour, the worker that computed its rows.
/// Summed on the other thread, the walls' rows took several times as long, since each row had
/// to come from the other core. The cuts, offsets
/// into `walls`, never go back, so a wall out of that order goes to a later worker; any cut
/// gives the same sums bit for bit, since no disk's sum depends on who takes it.
fn wall_cuts(
    entries: &EntryArrays,
    walls: Range<usize>,
    contact_ranges: &[Range<usize>],
    workers: usize,
) -> WallCuts {
    let n_walls = walls.len();
    let last_worker = workers.max(1) - 1;
    let mut cuts = WallCuts::from_elem(0, last_worker + 2);
    if last_worker == 0 {
        // One worker sums every wall particle: nothing to look up.
        cuts[1] = n_walls;
        return cuts;
    }
    let home = |d: usize| {
        let first = *entries.incoming_start.get(d)? as usize;
        let last = *entries.incoming_start.get(d + 1)? as usize;
        let owner = (first < last).then(|| entries.as_neighbor.get(first))??.row as usize;
        let owner = *entries.owner.get(owner)? as usize;
        Some(contact_ranges.partition_point(|r| r.end <= owner))
    };
    let mut worker = 0;
    for (w, d) in walls.enumerate() {
        if let Some(h) = home(d) {
            while worker < h.min(last_worker) {
                worker += 1;
                cuts[worker] = w;
            }
        }
    }
    for cut in &mut cuts[worker + 1..] {
        *cut = n_walls;
    }
    cuts
}

/// `work` on each worker's item, on its thread (here, without a pool); the results in worker
/// order.
fn over_workers<T: Send, R: Send>(
    pool: Option<&rayon::ThreadPool>,
    items: PerWorker<T>,
    work: &(impl Fn(T) -> R + Sync),
) -> PerWorker<R> {
    match pool {
        Some(p) => p.install(|| split_map(items, work)),
        None => items.into_iter().map(work).collect(),
    }
}

/// Seconds since `started`, 0 where the stage is not timed.
fn seconds_since(started: Option<Instant>) -> f64 {
    started.map_or(0.0, |t| t.elapsed().as_secs_f64())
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
fn split_map<T: Send, R: Send>(
    mut items: PerWorker<T>,
    work: &(impl Fn(T) -> R + Sync),
) -> PerWorker<R> {
    if items.len() <= 1 {
        return items.into_iter().map(work).collect();
    }
    // Two workers: no vector is allocated on the other thread and freed on this one.
    if items.len() == 2 {
        if let (Some(b), Some(a)) = (items.pop(), items.pop()) {
            let (ra, rb) = join_spinning(|| work(a), || work(b));
            return [ra, rb].into_iter().collect();
        }
    }
    let back: PerWorker<T> = items.drain(items.len() / 2..).collect();
    let (mut front, back) = join_spinning(|| split_map(items, work), || split_map(back, work));
    front.extend(back);
    front
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::neighbor::Disks;
    use crate::{Scene, World};

    #[test]
    fn each_wall_particle_goes_to_the_worker_that_computed_its_first_row() {
        // Grains 0–3, wall particles 4–7: 4 is touched by grain 0, 5 by grains 1 and 3 (its
        // first row is grain 1's), 6 by none (it stays with the wall before it), 7 by grain 2.
        let start = [0, 1, 2, 3, 4];
        let neighbors = [4, 5, 7, 5];
        let mut entries = EntryArrays::default();
        entries.prepare(&start, &neighbors, &[0.5; 8], true);
        let walls = 4..8;
        assert_eq!(
            wall_cuts(&entries, walls.clone(), &[0..2, 2..4], 2)[..],
            [0, 3, 4]
        );
        // One worker sums them all.
        let one_worker = std::iter::once(0..4).collect::<Vec<_>>();
        assert_eq!(
            wall_cuts(&entries, walls.clone(), &one_worker, 1)[..],
            [0, 4]
        );
        let three = [0..1, 1..2, 2..4];
        assert_eq!(
            wall_cuts(&entries, walls.clone(), &three, 3)[..],
            [0, 1, 3, 4]
        );
        // As many cuts as the grain stage has workers, whatever the contact ranges hold.
        assert_eq!(wall_cuts(&entries, walls, &three, 2)[..], [0, 1, 4]);
    }

    /// The peer scene at 2 × 60 disks (friction, rotation, gravity, damping, periodic x, a
    /// floor and a lid) on 2 threads, its shares pinned to `fractions` (none: measured as in a
    /// run); every disk's position, velocity and spin once the pack has landed, bit for bit.
    fn pile_on_2_threads(fractions: Option<&[f64]>) -> Vec<u64> {
        let mut spec = crate::bench_scene::peer_scene(60, Some(0.5));
        spec.integration.threads = 2;
        let mut world = World::new(&Scene::from_spec(spec).unwrap()).unwrap();
        if let Some(f) = fractions {
            world.pin_shares(f);
        }
        world.run_for(8.0).unwrap();
        assert!(world.observe().contacts > 30, "the pile must have landed");
        let p = &world.state().particles;
        [&p.x, &p.y, &p.vx, &p.vy, &p.omega]
            .iter()
            .flat_map(|v| v.iter().map(|x| x.to_bits()))
            .collect()
    }

    #[test]
    fn a_run_does_not_depend_on_the_workers_shares() {
        // The shares follow the workers' measured speed, so they differ from run to run; the
        // run must not. Against the measured shares: a leader with a tenth of the work, with
        // nine tenths, and (a floor of neither) all of it.
        let measured = pile_on_2_threads(None);
        for fractions in [[0.1, 0.9], [0.9, 0.1], [1.0, 0.0]] {
            let pinned = pile_on_2_threads(Some(&fractions));
            let differ = measured.iter().zip(&pinned).filter(|(a, b)| a != b).count();
            assert_eq!(differ, 0, "shares {fractions:?}: {differ} values differ");
        }
    }

    #[test]
    fn shares_follow_the_workers_speed_within_their_floor() {
        let mut shares = Shares::even(2);
        // Worker 1 runs at half the speed of worker 0: after enough windows the shares
        // approach 2/3 and 1/3, where both finish together.
        for _ in 0..40 * SHARES_WINDOW {
            let work = shares.bounds(3000);
            let units = [work[1] - work[0], work[2] - work[1]];
            let seconds = [units[0] as f64 * 1e-9, units[1] as f64 * 2e-9];
            shares.record(units.into_iter().zip(seconds));
        }
        assert!(
            (shares.fractions[0] - 2.0 / 3.0).abs() < 1e-3,
            "{:?}",
            shares.fractions
        );
        // A worker that measured no speed at all (descheduled for the window) keeps its floor.
        for _ in 0..40 * SHARES_WINDOW {
            shares.record([(1000, 1e-6), (1000, 1.0)]);
        }
        let floor = SHARES_FLOOR / 2.0;
        assert!(
            shares.fractions[1] >= floor - 1e-12 && shares.fractions[1] < floor + 0.01,
            "{:?}",
            shares.fractions
        );
        // A window without a measurement of some share changes nothing.
        let before = shares.fractions.clone();
        for _ in 0..SHARES_WINDOW {
            shares.record([(0, 0.0), (1000, 1e-6)]);
        }
        assert_eq!(shares.fractions, before);
    }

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
