//! Verlet neighbour list built from a cell list, with the tangential history carried across
//! rebuilds.
//!
//! The list is a half list over grains: for grain i it holds the grains j > i and every wall
//! particle within R_i + R_j + skin, sorted by j. Wall–wall pairs never appear (walls are rigid).
//! Sorting makes the order of force accumulation independent of the skin: pairs that are not in
//! contact add nothing, so two skins give bit-identical trajectories. The list is rebuilt when
//! some disk has moved more than skin/2 since the last build, which guarantees that no pair can
//! come into contact unseen.

use serde::{Deserialize, Serialize};

/// The neighbour list and its tangential history.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct NeighborList {
    /// For grain i, its entries are `start[i]..start[i + 1]` (length n_grains + 1).
    pub start: Vec<u32>,
    /// Neighbour indices, sorted within each grain's range.
    pub neighbors: Vec<u32>,
    /// [R_i + R_j, R_eff, m_eff γ_n′, m_eff γ_t′] of each entry, computed once per build
    /// (spares a gather, two divisions and two products per contact).
    pub pair: Vec<[f64; 4]>,
    /// Tangential spring ξ of each entry (along t̂ = ẑ × n); empty when the scene has no friction.
    pub history: Vec<f64>,
    /// Positions at the last build (all disks).
    ref_x: Vec<f64>,
    ref_y: Vec<f64>,
    /// How many times the list was built.
    pub builds: u64,
    /// The per-entry arrays of the contact stage and the sums of the grain stage, derived from
    /// the list at its first use after a build or a restore ([`EntryArrays`]).
    #[serde(skip)]
    pub(crate) entries: EntryArrays,
}

/// What the contact stage writes for each list entry, and the index arrays the grain stage sums
/// them with into the disks, in the scalar loop's order (`kernel::sum_into_disks`). The contact
/// stage computes every entry's force from the disks' state alone and writes nothing else, so
/// its workers share no output; each disk's sum is then taken by whichever worker owns the disk,
/// in the same order whatever the split.
#[derive(Debug, Clone, Default)]
pub(crate) struct EntryArrays {
    /// Whether the index arrays below describe the list (false after a build or a restore).
    ready: bool,
    /// Which derivation of the index arrays these are, unique in the process: the grain stage's
    /// scratch, +0.0 wherever no sum step writes, is zeroed again when it changes
    /// (`parallel::RunningSums`). 0 before the first.
    pub(crate) generation: u64,
    /// The grain owning each entry.
    pub(crate) owner: Vec<u32>,
    /// The radius of each entry's owner, so that the lanes loop streams it rather than
    /// gathering it (a gather costs more than a streamed load).
    pub(crate) owner_radius: Vec<f64>,
    /// The grain stage's sum over the entries as neighbours: for disk d, the entries naming it
    /// as the neighbour j are `as_neighbor[incoming_start[d]..incoming_start[d + 1]]`, in the
    /// list's order (length: the disks + 1), so the sums run as one flat loop.
    pub(crate) incoming_start: Vec<u32>,
    pub(crate) as_neighbor: Vec<SumStep>,
    /// The same over the entries as owners, in the list's order.
    pub(crate) as_owner: Vec<SumStep>,
    /// With rotation, each entry's [F_x, F_y, −R_i f_t, R_j f_t]: its force and torque on the
    /// owner, and R_j f_t, whose negative is j's torque (the force on j is −F); all +0.0 out of
    /// contact. One 32-byte row per entry, so that each of the grain stage's sums takes an entry
    /// in one load. Empty without rotation.
    pub(crate) rows: Vec<[f64; 4]>,
    /// Without rotation, each entry's [F_x, F_y]: half the bytes to write and read (a scene
    /// without friction pays nothing for torques). Empty with rotation.
    pub(crate) force_rows: Vec<[f64; 2]>,
}

impl EntryArrays {
    /// Derive the index arrays from the list's `start` and `neighbors` over the disks of radii
    /// `radius`, and size the force arrays (a no-op but after a build or a restore).
    pub(crate) fn prepare(
        &mut self,
        start: &[u32],
        neighbors: &[u32],
        radius: &[f64],
        rotation: bool,
    ) {
        let (entries, n_disks) = (neighbors.len(), radius.len());
        if !self.ready || self.incoming_start.len() != n_disks + 1 {
            self.owner.clear();
            self.owner_radius.clear();
            for (i, w) in start.windows(2).enumerate() {
                let count = (w[1] - w[0]) as usize;
                self.owner.extend(std::iter::repeat_n(i as u32, count));
                self.owner_radius
                    .extend(std::iter::repeat_n(radius[i], count));
            }
            // A counting sort by j: each disk's incoming entries in ascending order.
            self.incoming_start.clear();
            self.incoming_start.resize(n_disks + 1, 0);
            for &j in neighbors {
                self.incoming_start[j as usize + 1] += 1;
            }
            for d in 0..n_disks {
                self.incoming_start[d + 1] += self.incoming_start[d];
            }
            let mut fill = self.incoming_start[..n_disks].to_vec();
            self.as_neighbor.resize(entries, SumStep::default());
            for (k, &j) in neighbors.iter().enumerate() {
                let slot = fill[j as usize] as usize;
                self.as_neighbor[slot] = SumStep {
                    row: k as u32,
                    disk: j,
                    keep: 0,
                };
                fill[j as usize] += 1;
            }
            self.as_owner.clear();
            self.as_owner
                .extend(self.owner.iter().enumerate().map(|(k, &i)| SumStep {
                    row: k as u32,
                    disk: i,
                    keep: 0,
                }));
            for steps in [&mut self.as_neighbor, &mut self.as_owner] {
                let mut previous = None;
                for step in steps.iter_mut() {
                    step.keep = if previous == Some(step.disk) {
                        u64::MAX
                    } else {
                        0
                    };
                    previous = Some(step.disk);
                }
            }
            self.ready = true;
            self.generation = next_generation();
        }
        let (with, without) = if rotation { (entries, 0) } else { (0, entries) };
        self.rows.resize(with, [0.0; 4]);
        self.force_rows.resize(without, [0.0; 2]);
    }
}

/// A number no earlier call returned in this process (from 1), so that scratch zeroed for one
/// list's steps is never taken for another's, whichever world it came from.
fn next_generation() -> u64 {
    static LAST: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    LAST.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1
}

/// One step of the grain stage's running sums (`kernel::sum_into_disks`): entry `row`'s forces
/// into disk `disk`'s sum, which goes on from the previous step's where `keep` is all ones and
/// starts again from +0.0 where it is zero. Read from memory, the mask keeps the restarts free
/// of branches (a flag the compiler computes itself it turns into a branch, mispredicted at
/// most disks); the three in one 16-byte step are one stream for the loop to read.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct SumStep {
    pub(crate) row: u32,
    pub(crate) disk: u32,
    pub(crate) keep: u64,
}

/// The disks a list is built over: grains `0..n_grains`, then wall particles.
pub struct Disks<'a> {
    /// Centre x.
    pub x: &'a [f64],
    /// Centre y.
    pub y: &'a [f64],
    /// Radius.
    pub radius: &'a [f64],
    /// Inverse mass (0 for wall particles).
    pub inv_mass: &'a [f64],
    /// Mobile grains (the list's owners).
    pub n_grains: usize,
}

/// One worker's share of a rebuild: the entries of a range of grains.
pub(crate) struct ListPart {
    /// End of each grain's entries, counted from the part's first entry.
    ends: Vec<u32>,
    neighbors: Vec<u32>,
    pair: Vec<[f64; 4]>,
    history: Vec<f64>,
}

/// A rebuild in progress: the cell grid of the new positions and the old list whose springs
/// carry over. Its parts are independent, so workers can build them at once.
pub(crate) struct Rebuild<'a> {
    cells: CellGrid,
    disks: &'a Disks<'a>,
    geometry: ListGeometry,
    old: OldList<'a>,
}

impl<'a> Rebuild<'a> {
    /// Start rebuilding `list` over `disks`.
    pub(crate) fn new(
        list: &'a NeighborList,
        disks: &'a Disks<'a>,
        geometry: &ListGeometry,
    ) -> Rebuild<'a> {
        Rebuild {
            cells: CellGrid::new(disks.x, disks.y, disks.radius, geometry),
            disks,
            geometry: *geometry,
            old: OldList {
                start: &list.start,
                neighbors: &list.neighbors,
                history: &list.history,
            },
        }
    }

    /// The entries of grains `range`: every grain j > i and wall particle within the cut-off,
    /// sorted by j, with the pair constants and the carried springs.
    pub(crate) fn part(&self, range: std::ops::Range<usize>) -> ListPart {
        let Disks {
            x,
            y,
            radius,
            inv_mass,
            n_grains,
        } = *self.disks;
        let geometry = &self.geometry;
        let cells = &self.cells;
        let mut part = ListPart {
            ends: Vec::with_capacity(range.len()),
            neighbors: Vec::with_capacity(4 * range.len()),
            pair: Vec::new(),
            history: Vec::new(),
        };
        let mut candidates: Vec<u32> = Vec::with_capacity(32);
        let period = geometry.period_x.unwrap_or(0.0);
        let carry = geometry.friction && self.old.usable(n_grains);
        for i in range {
            candidates.clear();
            let (cx, cy) = cells.cell_of(x[i], y[i]);
            for (ncx, ncy) in cells.stencil(cx, cy) {
                for &p in cells.members(ncx, ncy) {
                    let j = p as usize;
                    if j == i || (j < n_grains && j < i) {
                        continue;
                    }
                    let mut dx = x[i] - x[j];
                    if geometry.period_x.is_some() {
                        dx -= period * (dx / period).round();
                    }
                    let dy = y[i] - y[j];
                    let cut = radius[i] + radius[j] + geometry.skin;
                    if dx * dx + dy * dy < cut * cut {
                        candidates.push(p);
                    }
                }
            }
            candidates.sort_unstable();
            let [gamma_n, gamma_t] = geometry.damping;
            part.pair.extend(candidates.iter().map(|&j| {
                let j = j as usize;
                let meff = 1.0 / (inv_mass[i] + inv_mass[j]);
                let rsum = radius[i] + radius[j];
                [
                    rsum,
                    radius[i] * radius[j] / rsum,
                    meff * gamma_n,
                    meff * gamma_t,
                ]
            }));
            if geometry.friction {
                let from = part.history.len();
                part.history.resize(from + candidates.len(), 0.0);
                if carry {
                    self.old
                        .carry_grain(i, &candidates, &mut part.history[from..]);
                }
            }
            part.neighbors.extend_from_slice(&candidates);
            part.ends.push(part.neighbors.len() as u32);
        }
        part
    }
}

/// The geometry the list needs: periodic length and the skin.
#[derive(Debug, Clone, Copy)]
pub struct ListGeometry {
    /// Periodic length in x, if periodic.
    pub period_x: Option<f64>,
    /// The Verlet skin.
    pub skin: f64,
    /// Whether to keep tangential history.
    pub friction: bool,
    /// The contact law's [γ_n′, γ_t′], folded into each entry's damping prefactors.
    pub damping: [f64; 2],
}

impl NeighborList {
    /// True when a disk of `range` (whose positions are `x`, `y`) moved more than skin/2 since the
    /// last build, or has a non-finite position (which the caller then reports).
    pub(crate) fn moved_too_far(
        &self,
        range: std::ops::Range<usize>,
        x: &[f64],
        y: &[f64],
        geometry: &ListGeometry,
    ) -> bool {
        let (Some(ref_x), Some(ref_y)) = (self.ref_x.get(range.clone()), self.ref_y.get(range))
        else {
            return true;
        };
        let limit2 = 0.25 * geometry.skin * geometry.skin;
        let period = geometry.period_x.unwrap_or(f64::INFINITY);
        let mut moved = false;
        // No early exit keeps the loop vectorisable.
        for (((x, y), rx), ry) in x.iter().zip(y).zip(ref_x).zip(ref_y) {
            moved |= displaced_beyond(x - rx, y - ry, period, limit2);
        }
        moved
    }

    /// Positions of disks `range` at the last build (None before the first build).
    pub fn reference(&self, range: std::ops::Range<usize>) -> Option<(&[f64], &[f64])> {
        Some((self.ref_x.get(range.clone())?, self.ref_y.get(range)?))
    }

    /// Rebuild from the current positions; history of pairs present before and after is kept.
    /// Serial; [`Rebuild`] splits the same work among workers.
    pub fn rebuild(&mut self, disks: &Disks<'_>, geometry: &ListGeometry) {
        let part = Rebuild::new(self, disks, geometry).part(0..disks.n_grains);
        self.assemble(vec![part], disks);
    }

    /// Take over the parts of a rebuild (consecutive grain ranges from grain 0, in order).
    pub(crate) fn assemble(&mut self, parts: Vec<ListPart>, disks: &Disks<'_>) {
        let entries: usize = parts.iter().map(|p| p.neighbors.len()).sum();
        let mut start = Vec::with_capacity(disks.n_grains + 1);
        let mut neighbors = Vec::with_capacity(entries);
        let mut pair = Vec::with_capacity(entries);
        let mut history = Vec::with_capacity(if parts.iter().any(|p| !p.history.is_empty()) {
            entries
        } else {
            0
        });
        start.push(0u32);
        for part in parts {
            let base = neighbors.len() as u32;
            start.extend(part.ends.iter().map(|&e| base + e));
            neighbors.extend_from_slice(&part.neighbors);
            pair.extend_from_slice(&part.pair);
            history.extend_from_slice(&part.history);
        }
        self.start = start;
        self.neighbors = neighbors;
        self.pair = pair;
        self.history = history;
        self.entries.ready = false;
        self.ref_x = disks.x.to_vec();
        self.ref_y = disks.y.to_vec();
        self.builds += 1;
    }

    /// Make the per-entry arrays ready for a contact stage over the disks of radii `radius` (a
    /// no-op but after a build or a restore).
    pub(crate) fn prepare_entries(&mut self, radius: &[f64], rotation: bool) {
        self.entries
            .prepare(&self.start, &self.neighbors, radius, rotation);
    }

    /// Force a rebuild at the next check (history is still carried).
    #[cfg(any(test, feature = "peer-bench"))]
    pub(crate) fn invalidate(&mut self) {
        self.ref_x.clear();
        self.ref_y.clear();
    }

    /// Number of tangential springs stored (0 without friction).
    pub(crate) fn history_len(&self) -> usize {
        self.history.len()
    }
}

/// Whether a displacement (dx, dy) since the last build, dx taken to its minimum image for the
/// period (∞ when not periodic), is longer than √`limit2`. NaN counts as displaced: the rebuild
/// that follows reports it.
#[inline(always)]
pub(crate) fn displaced_beyond(dx: f64, dy: f64, period: f64, limit2: f64) -> bool {
    let dx = if dx > 0.5 * period {
        dx - period
    } else if dx < -0.5 * period {
        dx + period
    } else {
        dx
    };
    let d2 = dx * dx + dy * dy;
    d2 > limit2 || d2.is_nan()
}

/// The list before a rebuild, whose springs the new one takes over.
struct OldList<'a> {
    start: &'a [u32],
    neighbors: &'a [u32],
    history: &'a [f64],
}

impl OldList<'_> {
    /// Whether the springs line up with a list over `n_grains` grains.
    fn usable(&self, n_grains: usize) -> bool {
        self.history.len() == self.neighbors.len() && self.start.len() == n_grains + 1
    }
}

impl OldList<'_> {
    /// The springs of grain i's new entries `new_neighbors` (sorted), from the same pairs in
    /// the old list (the same grain order): a merge of two sorted lists.
    fn carry_grain(&self, i: usize, new_neighbors: &[u32], springs: &mut [f64]) {
        let (mut a, a_end) = (self.start[i] as usize, self.start[i + 1] as usize);
        let mut b = 0;
        while a < a_end && b < new_neighbors.len() {
            match self.neighbors[a].cmp(&new_neighbors[b]) {
                std::cmp::Ordering::Less => a += 1,
                std::cmp::Ordering::Greater => b += 1,
                std::cmp::Ordering::Equal => {
                    springs[b] = self.history[a];
                    a += 1;
                    b += 1;
                }
            }
        }
    }
}

/// A uniform cell grid over all disks, cells at least as wide as the largest cut-off.
struct CellGrid {
    x0: f64,
    y0: f64,
    width: f64,
    height: f64,
    nx: usize,
    ny: usize,
    periodic: bool,
    cell_start: Vec<u32>,
    items: Vec<u32>,
}

impl CellGrid {
    fn new(x: &[f64], y: &[f64], radius: &[f64], geometry: &ListGeometry) -> CellGrid {
        let r_max = radius.iter().copied().fold(0.0_f64, f64::max);
        let (y_lo, y_hi) = min_max(y);
        let (x_lo, x_hi) = match geometry.period_x {
            Some(l) => (0.0, l),
            None => min_max(x),
        };
        let periodic = geometry.period_x.is_some();
        // Cells as wide as the cut-off, unless disks spread so far apart (grains flying off in
        // an open cell) that the grid would outgrow the disks: then wider cells, which find the
        // same pairs among more candidates, so that memory stays proportional to the disks.
        let max_cells = (4 * x.len()).max(1 << 16) as f64;
        let mut size = (2.0 * r_max + geometry.skin).max(1e-9);
        while ((y_hi - y_lo) / size + 1.0) * ((x_hi - x_lo) / size + 1.0) > max_cells {
            size *= 2.0;
        }
        let ny = (((y_hi - y_lo) / size).floor() as usize + 1).max(1);
        // Periodic: columns tile the period exactly, and the 3×3 stencil needs three distinct
        // ones (fewer means a single column). Open: columns of the cut-off's width over the span.
        let (nx, width) = if periodic {
            let span = x_hi - x_lo;
            let nx = (span / size).floor().max(1.0) as usize;
            let nx = if nx < 3 { 1 } else { nx };
            (nx, span / nx as f64)
        } else {
            (((x_hi - x_lo) / size).floor() as usize + 1, size)
        };
        let mut grid = CellGrid {
            x0: x_lo,
            y0: y_lo,
            width,
            height: size,
            nx,
            ny,
            periodic,
            cell_start: vec![0; nx * ny + 1],
            items: vec![0; x.len()],
        };
        let cell_index: Vec<usize> = (0..x.len())
            .map(|p| {
                let (cx, cy) = grid.cell_of(x[p], y[p]);
                cy * nx + cx
            })
            .collect();
        for &c in &cell_index {
            grid.cell_start[c + 1] += 1;
        }
        for c in 0..nx * ny {
            grid.cell_start[c + 1] += grid.cell_start[c];
        }
        let mut fill = grid.cell_start.clone();
        for (p, &c) in cell_index.iter().enumerate() {
            grid.items[fill[c] as usize] = p as u32;
            fill[c] += 1;
        }
        grid
    }

    fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        let cx = ((x - self.x0) / self.width).floor();
        let cy = ((y - self.y0) / self.height).floor();
        // Clamping keeps wrapped round-off (x == L_x) and NaN in range; NaN is reported elsewhere.
        let cx = if cx.is_nan() {
            0.0
        } else {
            cx.clamp(0.0, (self.nx - 1) as f64)
        };
        let cy = if cy.is_nan() {
            0.0
        } else {
            cy.clamp(0.0, (self.ny - 1) as f64)
        };
        (cx as usize, cy as usize)
    }

    /// The distinct cells of the 3×3 block around (cx, cy).
    fn stencil(&self, cx: usize, cy: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let ys = cy.saturating_sub(1)..=(cy + 1).min(self.ny - 1);
        ys.flat_map(move |ny| {
            let xs: [Option<usize>; 3] = if self.periodic {
                if self.nx == 1 {
                    [Some(0), None, None]
                } else {
                    [
                        Some((cx + self.nx - 1) % self.nx),
                        Some(cx),
                        Some((cx + 1) % self.nx),
                    ]
                }
            } else {
                [
                    cx.checked_sub(1),
                    Some(cx),
                    (cx + 1 < self.nx).then_some(cx + 1),
                ]
            };
            xs.into_iter().flatten().map(move |nx| (nx, ny))
        })
    }

    fn members(&self, cx: usize, cy: usize) -> &[u32] {
        let c = cy * self.nx + cx;
        &self.items[self.cell_start[c] as usize..self.cell_start[c + 1] as usize]
    }
}

fn min_max(v: &[f64]) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for &a in v {
        if a.is_finite() {
            lo = lo.min(a);
            hi = hi.max(a);
        }
    }
    if lo > hi {
        (0.0, 1.0)
    } else {
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The springs the new list (`new_start`, `new_nb`) takes over from `old`.
    fn carried(old: &OldList<'_>, new_start: &[u32], new_nb: &[u32]) -> Vec<f64> {
        let mut h = vec![0.0; new_nb.len()];
        for i in 0..new_start.len() - 1 {
            let r = new_start[i] as usize..new_start[i + 1] as usize;
            old.carry_grain(i, &new_nb[r.clone()], &mut h[r]);
        }
        h
    }

    #[test]
    fn history_follows_pairs_across_rebuilds() {
        let old = OldList {
            start: &[0, 2, 3],
            neighbors: &[1, 5, 7],
            history: &[1.0, 2.0, 3.0],
        };
        let h = carried(&old, &[0, 3, 4], &[1, 4, 5, 7]);
        assert_eq!(h, vec![1.0, 0.0, 2.0, 3.0]);
    }

    #[test]
    fn finds_every_pair_within_the_cutoff_brute_force() {
        // 60 disks in a periodic strip; compare with an O(N²) search.
        let n = 60;
        let x: Vec<f64> = (0..n).map(|k| (k as f64 * 7.31) % 10.0).collect();
        let y: Vec<f64> = (0..n).map(|k| (k as f64 * 3.17) % 12.0).collect();
        let r = vec![0.5; n];
        let geom = ListGeometry {
            period_x: Some(10.0),
            skin: 0.3,
            friction: false,
            damping: [0.0, 0.0],
        };
        let mut list = NeighborList::default();
        let inv_mass = vec![1.0; n];
        let disks = Disks {
            x: &x,
            y: &y,
            radius: &r,
            inv_mass: &inv_mass,
            n_grains: n,
        };
        list.rebuild(&disks, &geom);
        for i in 0..n {
            let mut expect = Vec::new();
            for j in i + 1..n {
                let mut dx = x[i] - x[j];
                dx -= 10.0 * (dx / 10.0).round();
                let dy = y[i] - y[j];
                if (dx * dx + dy * dy).sqrt() < 1.3 {
                    expect.push(j as u32);
                }
            }
            let got = &list.neighbors[list.start[i] as usize..list.start[i + 1] as usize];
            assert_eq!(got, &expect[..], "grain {i}");
        }
    }

    #[test]
    fn disks_flown_far_apart_keep_the_grid_small_and_the_pairs_found() {
        // Two touching pairs 1e12 d apart in both directions (grains flying off in an open
        // cell): a grid at the cut-off would need 1e24 cells.
        let x = [0.0, 0.9, 1e12, 1e12 + 0.9];
        let y = [0.0, 0.0, 1e12, 1e12];
        let r = [0.5; 4];
        let geom = ListGeometry {
            period_x: None,
            skin: 0.3,
            friction: false,
            damping: [0.0, 0.0],
        };
        let grid = CellGrid::new(&x, &y, &r, &geom);
        assert!(
            grid.nx * grid.ny <= 1 << 16,
            "{} × {} cells",
            grid.nx,
            grid.ny
        );
        let mut list = NeighborList::default();
        let disks = Disks {
            x: &x,
            y: &y,
            radius: &r,
            inv_mass: &[1.0; 4],
            n_grains: 4,
        };
        list.rebuild(&disks, &geom);
        assert_eq!(&list.neighbors[..], &[1, 3]);
    }
}
