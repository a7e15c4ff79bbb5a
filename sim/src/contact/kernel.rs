//! The contact force loop over the Verlet list. It is generic over which effects exist, so a
//! frictionless scene compiles to a loop with no tangential code and no history (the tangential
//! force, [`ContactLaw::tangential_force`], runs only with the friction effect), and a scene without rotation has
//! no torque code.
//!
//! The loops compute each list entry's force from the disks' state alone into per-entry arrays
//! ([`EntryForces`]); [`sum_into_disks`] then sums them into each disk in the order the scalar
//! loop of one thread always used (j's share in the list's order, then the owner's sum), so the
//! forces are the same bit for bit whichever loop ran them and whichever worker sums a disk.
//! Four loops run the same arithmetic ([`pair_force`]):
//! - `entry_forces_on_widest_lanes` and `entry_forces_on_4_lanes` (the default on x86-64 with
//!   AVX2): a branch-free loop that the compiler turns into SIMD lanes (8 f64 lanes with gathers
//!   on AVX-512, 4 on AVX2, chosen at run time). An entry out of contact costs as much as a
//!   contact there.
//! - `contact::avx512` ([`ContactKernel::Avx512`], the default where 8 lanes pay): the same
//!   loop written out on AVX-512's lanes, loading the disks' values without gathers.
//! - [`accumulate`] (the scalar loop, elsewhere): one entry at a time, skipping the force of an
//!   entry out of contact after its distance test. Compiled for SSE2 alone, the lanes loop is 7%
//!   slower than it (`docs/engine.md`).

use multiversion::multiversion;

use super::law::ContactLaw;
use super::neighbor::{EntryArrays, SumStep};

/// Read-only inputs of the force loop: positions, velocities and properties of all disks.
pub struct KernelInput<'a> {
    /// Centre x.
    pub x: &'a [f64],
    /// Centre y.
    pub y: &'a [f64],
    /// Velocity x.
    pub vx: &'a [f64],
    /// Velocity y.
    pub vy: &'a [f64],
    /// Angular velocity (empty without rotation).
    pub omega: &'a [f64],
    /// Radius.
    pub radius: &'a [f64],
    /// Inverse mass (0 for wall particles).
    pub inv_mass: &'a [f64],
    /// The contact law.
    pub law: ContactLaw,
    /// Periodic length in x, if periodic.
    pub period_x: Option<f64>,
    /// Timestep (the tangential spring integrates v_t dt).
    pub dt: f64,
}

impl<'a> KernelInput<'a> {
    /// The same input with every disk array sliced to the disks' count (ω only with rotation),
    /// so that the compiler checks an index once for all of them.
    #[inline(always)]
    fn trimmed<const ROTATION: bool>(&self) -> KernelInput<'a> {
        let n = self.x.len();
        KernelInput {
            y: &self.y[..n],
            vx: &self.vx[..n],
            vy: &self.vy[..n],
            omega: if ROTATION {
                &self.omega[..n]
            } else {
                self.omega
            },
            radius: &self.radius[..n],
            ..*self
        }
    }
}

/// What the force loop saw, for observables and checks.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactStats {
    /// Contacts between two grains.
    pub grain_grain: usize,
    /// Contacts between a grain and a wall particle.
    pub grain_wall: usize,
    /// Largest overlap Δ.
    pub max_overlap: f64,
}

impl ContactStats {
    /// Combine the stats of two workers.
    pub(crate) fn merge(self, other: ContactStats) -> ContactStats {
        ContactStats {
            grain_grain: self.grain_grain + other.grain_grain,
            grain_wall: self.grain_wall + other.grain_wall,
            max_overlap: self.max_overlap.max(other.max_overlap),
        }
    }
}

/// The periodic cell's x extent as both loops use it.
#[derive(Clone, Copy)]
struct Period {
    periodic: bool,
    length: f64,
    half: f64,
}

impl Period {
    fn of(period_x: Option<f64>) -> Period {
        let length = period_x.unwrap_or(0.0);
        Period {
            periodic: period_x.is_some(),
            length,
            half: 0.5 * length,
        }
    }

    /// `dx` taken to its minimum image (the lanes loop's compiler turns the branches into
    /// selects).
    #[inline(always)]
    fn wrap(self, dx: f64) -> f64 {
        if !self.periodic {
            dx
        } else if dx > self.half {
            dx - self.length
        } else if dx < -self.half {
            dx + self.length
        } else {
            dx
        }
    }
}

/// One list entry's forces, from the entry's own data only.
struct PairForce {
    /// Force on the owner i (−F on j).
    fx: f64,
    fy: f64,
    /// Tangential force along t̂ (0 without friction); torques are −R f_t on each disk.
    ft: f64,
    /// The spring after this step.
    spring: f64,
    /// Δ = R_i + R_j − r (negative out of contact, where the forces are meaningless).
    overlap: f64,
}

/// The contact law on one entry: branch-vector Δ `(dx, dy)` from j to i, relative velocity
/// `(dvx, dvy)` = v_i − v_j, `pair` = [R_i + R_j, R_eff, m_eff γ_n′, m_eff γ_t′], radius and
/// spin of i, spin of j, and the entry's spring. Valid only when the disks touch; out of
/// contact it returns garbage (NaN from √ of a negative Δ) that the lanes loop masks.
///
/// In 2D the tangent plane is a line, t̂ = ẑ × n, so the spring is the scalar ξ along t̂. Storing
/// ξ is the same as keeping the spring vector in the current tangent plane by rigid rotation
/// (its length is preserved exactly), and costs no projection at all.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_force<const FRICTION: bool, const ROTATION: bool>(
    law: &ContactLaw,
    dt: f64,
    (dx, dy): (f64, f64),
    r2: f64,
    (dvx, dvy): (f64, f64),
    [rsum, reff, damp_n, damp_t]: [f64; 4],
    (ri, wi, wj): (f64, f64, f64),
    spring: f64,
) -> PairForce {
    let r = r2.sqrt();
    // Coincident centres (r = 0) would give a NaN normal; they cannot occur: an overlap
    // beyond half the smallest radius stops the run first (`ExcessiveOverlap`).
    // 1/r as r/r² rather than 1/√(r²): the division then runs beside the square root rather
    // than after it, which shortens the loop's longest chain of waits by a division.
    let inv_r = r * (1.0 / r2);
    let (nx, ny) = (dx * inv_r, dy * inv_r);
    let overlap = rsum - r;
    // R_j from the stored sum: spares a gather per entry (round-off of R_i only).
    let rj = rsum - ri;
    let sq = (overlap * reff).sqrt();
    let vn = dvx * nx + dvy * ny;
    let fn_per_sq = law.normal_force_per_sqrt(overlap, damp_n, vn);
    let fn_mag = sq * fn_per_sq;
    let mut force = PairForce {
        fx: fn_mag * nx,
        fy: fn_mag * ny,
        ft: 0.0,
        spring,
        overlap,
    };
    if FRICTION {
        // Tangential velocity of the contact point along t̂ = (−n_y, n_x).
        let wsum = if ROTATION { ri * wi + rj * wj } else { 0.0 };
        let vt = dvy * nx - dvx * ny - wsum;
        let ft = law.tangential_force(&mut force.spring, vt, dt, sq, damp_t, fn_per_sq);
        force.fx -= ft * ny;
        force.fy += ft * nx;
        force.ft = ft;
    }
    force
}

/// One worker's share of the per-entry arrays (`NeighborList`'s [`EntryArrays`]): each entry's
/// [F_x, F_y, −R_i f_t, R_j f_t] with rotation, [F_x, F_y] without (the other empty), all +0.0
/// for an entry out of contact, which leaves every sum it is added to unchanged.
pub(crate) struct EntryForces<'a> {
    pub rows: &'a mut [[f64; 4]],
    pub force_rows: &'a mut [[f64; 2]],
}

impl EntryForces<'_> {
    /// Entry `k`'s forces: F on the owner and the tangential force f_t, with the radii the
    /// torques take (R_j as R_i + R_j − R_i, from the stored sum, as both loops always took it).
    #[inline(always)]
    fn set<const ROTATION: bool>(
        &mut self,
        k: usize,
        (fx, fy, ft): (f64, f64, f64),
        ri: f64,
        rsum: f64,
    ) {
        if ROTATION {
            self.rows[k] = entry_row(fx, fy, ft, ri, rsum);
        } else {
            self.force_rows[k] = [fx, fy];
        }
    }
}

/// An entry's row of [`EntryArrays::rows`]: [F_x, F_y, −R_i f_t, R_j f_t], the same in every
/// loop.
#[inline(always)]
fn entry_row(fx: f64, fy: f64, ft: f64, ri: f64, rsum: f64) -> [f64; 4] {
    [fx, fy, -(ri * ft), (rsum - ri) * ft]
}

/// The entries of grains `grains` (their list entries `start[i]..start[i+1]`, with `pair[k]` =
/// [R_i + R_j, R_eff, m_eff γ_n′, m_eff γ_t′] of entry k) into `entry`, one entry at a time,
/// counted from the range's first entry. `history` holds the tangential springs of exactly
/// those entries (empty without friction); `n_grains` tells grains from wall particles for the
/// stats.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn accumulate<const FRICTION: bool, const ROTATION: bool>(
    input: &KernelInput<'_>,
    start: &[u32],
    neighbors: &[u32],
    pair: &[[f64; 4]],
    grains: std::ops::Range<usize>,
    n_grains: usize,
    history: &mut [f64],
    entry: &mut EntryForces<'_>,
) -> ContactStats {
    let KernelInput {
        x,
        y,
        vx,
        vy,
        omega,
        radius,
        law,
        period_x,
        dt,
        ..
    } = input.trimmed::<ROTATION>();
    let period = Period::of(period_x);
    let base = start[grains.start] as usize;
    let mut stats = ContactStats::default();
    for i in grains {
        let (xi, yi, vxi, vyi, ri) = (x[i], y[i], vx[i], vy[i], radius[i]);
        let wi = if ROTATION { omega[i] } else { 0.0 };
        let (s, e) = (start[i] as usize, start[i + 1] as usize);
        for k in s - base..e - base {
            let j = neighbors[k + base] as usize;
            let dx = period.wrap(xi - x[j]);
            let dy = yi - y[j];
            let r2 = dx * dx + dy * dy;
            let rsum = pair[k + base][0];
            if r2 >= rsum * rsum {
                if FRICTION {
                    // The contact (if any) broke: the spring starts from zero at the next one.
                    history[k] = 0.0;
                }
                entry.set::<ROTATION>(k, (0.0, 0.0, 0.0), ri, rsum);
                continue;
            }
            let wj = if ROTATION { omega[j] } else { 0.0 };
            let spring = if FRICTION { history[k] } else { 0.0 };
            let f = pair_force::<FRICTION, ROTATION>(
                &law,
                dt,
                (dx, dy),
                r2,
                (vxi - vx[j], vyi - vy[j]),
                pair[k + base],
                (ri, wi, wj),
                spring,
            );
            if FRICTION {
                history[k] = f.spring;
            }
            entry.set::<ROTATION>(k, (f.fx, f.fy, f.ft), ri, rsum);
            let with_wall = usize::from(j >= n_grains);
            stats.grain_wall += with_wall;
            stats.grain_grain += 1 - with_wall;
            if f.overlap > stats.max_overlap {
                stats.max_overlap = f.overlap;
            }
        }
    }
    stats
}

/// Where [`sum_into_disks`] adds: the force arrays of a range of disks, and scratch for their
/// running sums (+0.0 for each disk no sum step names, and left so; the steps overwrite the
/// rest, so the scratch is zeroed only when the steps change, not every step).
pub(crate) struct DiskSums<'a> {
    /// Force x of the disks.
    pub fx: &'a mut [f64],
    /// Force y.
    pub fy: &'a mut [f64],
    /// Torque (empty without rotation).
    pub torque: &'a mut [f64],
    /// Each disk's running sum as the neighbour j, −[F_x, F_y, ·, R_j f_t] (as long as the
    /// disks).
    pub as_neighbor: &'a mut [[f64; 4]],
    /// Each grain's running sum as the owner, [F_x, F_y, −R_i f_t, ·] (as long as the range's
    /// grains; empty for wall particles, which own no entries).
    pub as_owner: &'a mut [[f64; 4]],
}

/// The contact forces of disks `disks` (grains, wall particles or both) from the list's
/// per-entry rows, in the order the scalar loop of one thread takes them: first disk d's
/// share as the neighbour j of earlier grains' entries, in the list's order (the list holds
/// j > i, so the scalar loop reached those entries before grain d's own), then the sum of d's
/// own entries added at once. Each disk's sum depends on no other disk's, so any split of the
/// disks among workers gives the same forces bit for bit. Both parts are flat loops over
/// entries, each running sum a 4-lane row kept in registers, restarted from +0.0 at a new disk
/// without a branch (a loop per disk mispredicts its exit at almost every disk of a loose
/// pack), and stored into the scratch at every entry, so that no load waits on a store; a
/// last loop over the disks adds the two.
#[multiversion(targets("x86_64+avx2+fma"))]
pub(crate) fn sum_into_disks<const ROTATION: bool>(
    entries: &EntryArrays,
    start: &[u32],
    disks: std::ops::Range<usize>,
    out: DiskSums<'_>,
) {
    let n_out = disks.len();
    let len = entries.as_owner.len();
    if n_out == 0 || len == 0 {
        return;
    }
    let d0 = disks.start;
    let as_neighbor = &mut out.as_neighbor[..n_out];
    // The steps as the neighbour j: −F, −R_j f_t (lane 2, −(−R_i f_t), is not used).
    let (s0, s1) = (
        entries.incoming_start[d0] as usize,
        entries.incoming_start[disks.end] as usize,
    );
    let as_j = &entries.as_neighbor[s0..s1];
    // As the owner i: F, −R_i f_t (lane 3, R_j f_t, is not used).
    let n_grains = start.len().saturating_sub(1);
    let owners = d0.min(n_grains)..disks.end.min(n_grains);
    let n_own = owners.len().min(out.as_owner.len());
    let as_owner = &mut out.as_owner[..n_own];
    let as_i = if n_own > 0 {
        let (k0, k1) = (
            (start[owners.start] as usize).min(len),
            (start[owners.start + n_own] as usize).min(len),
        );
        &entries.as_owner[k0..k1]
    } else {
        &[]
    };
    if ROTATION {
        running_sums::<false, 4>(&entries.rows, as_j, d0, as_neighbor);
        running_sums::<true, 4>(&entries.rows, as_i, d0, as_owner);
    } else {
        running_sums::<false, 2>(&entries.force_rows, as_j, d0, as_neighbor);
        running_sums::<true, 2>(&entries.force_rows, as_i, d0, as_owner);
    }
    // Into the disks: the share as j, plus the owner's sum where the disk owns entries (the
    // forces are +0.0 before, as the scratch is, so a disk without either gets +0.0).
    let (fx, fy) = (&mut out.fx[..n_out], &mut out.fy[..n_out]);
    let torque: &mut [f64] = if ROTATION {
        &mut out.torque[..n_out]
    } else {
        &mut []
    };
    for (o, (j, i)) in as_neighbor[..n_own].iter().zip(as_owner.iter()).enumerate() {
        fx[o] = j[0] + i[0];
        fy[o] = j[1] + i[1];
        if ROTATION {
            torque[o] = j[3] + i[2];
        }
    }
    for (o, j) in as_neighbor.iter().enumerate().skip(n_own) {
        fx[o] = j[0];
        fy[o] = j[1];
        if ROTATION {
            torque[o] = j[3];
        }
    }
}

/// How many disks' running sums [`running_sums`] keeps going at once. Its side-by-side loop is
/// written out for four (four zipped slices: a version indexing an array of runs kept them on
/// the stack, and was slower), so this is the count it reads, not a knob.
const SUM_STREAMS: usize = 4;

/// The running sums of `steps` (see [`SumStep`]) into the first `W` lanes of
/// `out[disk − first_disk]`: each disk's rows so far, added (`ADD`) or subtracted in step
/// order. Each step of a running sum waits on the one before (an and and an add: 4 cycles), so
/// one sum at a time leaves the core idle; the steps are cut at disk boundaries into
/// [`SUM_STREAMS`] runs summed side by side. Each disk's sum is the same, bit for bit, as one
/// run would give.
#[inline(always)]
fn running_sums<const ADD: bool, const W: usize>(
    rows: &[[f64; W]],
    steps: &[SumStep],
    first_disk: usize,
    out: &mut [[f64; 4]],
) {
    let (n, n_rows, n_out) = (steps.len(), rows.len(), out.len());
    if n == 0 || n_rows == 0 || n_out == 0 {
        return;
    }
    // Each run starts at the first disk boundary at or after its share's start.
    let mut starts = [n; SUM_STREAMS + 1];
    starts[0] = 0;
    for (q, s) in starts.iter_mut().enumerate().take(SUM_STREAMS).skip(1) {
        *s = (q * n / SUM_STREAMS..n)
            .find(|&e| steps[e].keep == 0)
            .unwrap_or(n);
    }
    let mut add = |sum: &mut [f64; W], step: &SumStep| {
        let row = rows[(step.row as usize).min(n_rows - 1)];
        for (s, r) in sum.iter_mut().zip(row) {
            *s = if ADD {
                kept(*s, step.keep) + r
            } else {
                kept(*s, step.keep) - r
            };
        }
        out[(step.disk as usize).wrapping_sub(first_disk).min(n_out - 1)][..W].copy_from_slice(sum);
    };
    let side_by_side = (0..SUM_STREAMS)
        .map(|q| starts[q + 1] - starts[q])
        .min()
        .unwrap_or(0);
    let [r0, r1, r2, r3] = [0, 1, 2, 3].map(|q| &steps[starts[q]..starts[q + 1]]);
    let mut sums = [[0.0; W]; SUM_STREAMS];
    for (((a, b), c), d) in r0.iter().zip(r1).zip(r2).zip(r3) {
        add(&mut sums[0], a);
        add(&mut sums[1], b);
        add(&mut sums[2], c);
        add(&mut sums[3], d);
    }
    // The rest of each run.
    for (sum, run) in sums.iter_mut().zip([r0, r1, r2, r3]) {
        for step in &run[side_by_side..] {
            add(sum, step);
        }
    }
}

/// `sum` where `keep` is all ones, +0.0 (exactly) where it is zero.
#[inline(always)]
fn kept(sum: f64, keep: u64) -> f64 {
    f64::from_bits(sum.to_bits() & keep)
}

/// A function running [`entry_forces`] compiled for the given instruction sets, the best the
/// CPU has chosen at run time (the `multiversion` crate; without any, the baseline x86-64).
macro_rules! entry_forces_compiled_for {
    ($(#[$doc:meta])* $vis:vis $name:ident, $($target:literal),+) => {
        $(#[$doc])*
        #[multiversion(targets($($target),+))]
        #[allow(clippy::too_many_arguments)]
        $vis fn $name<const FRICTION: bool, const ROTATION: bool>(
            input: &KernelInput<'_>,
            neighbors: &[u32],
            owner: &[u32],
            owner_radius: &[f64],
            pair: &[[f64; 4]],
            n_grains: usize,
            history: &mut [f64],
            rows: &mut [[f64; 4]],
            force_rows: &mut [[f64; 2]],
        ) -> ContactStats {
            entry_forces::<FRICTION, ROTATION>(
                input, neighbors, owner, owner_radius, pair, n_grains, history, rows, force_rows,
            )
        }
    };
}

entry_forces_compiled_for!(
    /// [`entry_forces`] on the widest lanes the CPU has: 8 with AVX-512, 4 with AVX2.
    pub(crate) entry_forces_on_widest_lanes,
    "x86_64+avx512f+avx512vl+avx512dq",
    "x86_64+avx2+fma"
);
entry_forces_compiled_for!(
    /// [`entry_forces`] on AVX2's 4 lanes at most.
    pub(crate) entry_forces_on_4_lanes,
    "x86_64+avx2+fma"
);

/// The first pass: each entry's forces, [`pair_force`] on every entry with selects in place of
/// the scalar loop's branches, so that the compiler runs it on SIMD lanes. The outputs are
/// separate `&mut` arguments: through a struct the compiler cannot tell that they do not alias
/// the inputs, and does not vectorise.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn entry_forces<const FRICTION: bool, const ROTATION: bool>(
    input: &KernelInput<'_>,
    neighbors: &[u32],
    owner: &[u32],
    owner_radius: &[f64],
    pair: &[[f64; 4]],
    n_grains: usize,
    history: &mut [f64],
    rows: &mut [[f64; 4]],
    force_rows: &mut [[f64; 2]],
) -> ContactStats {
    let KernelInput {
        x,
        y,
        vx,
        vy,
        omega,
        law,
        period_x,
        dt,
        ..
    } = input.trimmed::<ROTATION>();
    let n = x.len();
    let len = neighbors.len();
    if n == 0 || len == 0 {
        return ContactStats::default();
    }
    let (owner, owner_radius, pair) = (&owner[..len], &owner_radius[..len], &pair[..len]);
    let (rows, force_rows): (&mut [[f64; 4]], &mut [[f64; 2]]) = if ROTATION {
        (&mut rows[..len], &mut [])
    } else {
        (&mut [], &mut force_rows[..len])
    };
    let hs: &mut [f64] = if FRICTION {
        &mut history[..len]
    } else {
        &mut []
    };
    let period = Period::of(period_x);
    let (mut touching, mut touching_walls) = (0usize, 0usize);
    // The largest overlap as the largest bit pattern: for non-negative f64 the two orders
    // agree, and an integer maximum vectorises where a float one (NaN rules) does not. Signed,
    // since AVX2 compares only signed integers (an unsigned maximum costs two sign flips more).
    let mut max_overlap_bits = 0i64;
    for k in 0..len {
        // Clamped so that the compiler sees every index in bounds (a list index always is).
        let i = (owner[k] as usize).min(n - 1);
        let j = (neighbors[k] as usize).min(n - 1);
        let dx = period.wrap(x[i] - x[j]);
        let dy = y[i] - y[j];
        let r2 = dx * dx + dy * dy;
        let contact = r2 < pair[k][0] * pair[k][0];
        let (wi, wj) = if ROTATION {
            (omega[i], omega[j])
        } else {
            (0.0, 0.0)
        };
        let spring = if FRICTION { hs[k] } else { 0.0 };
        let f = pair_force::<FRICTION, ROTATION>(
            &law,
            dt,
            (dx, dy),
            r2,
            (vx[i] - vx[j], vy[i] - vy[j]),
            pair[k],
            (owner_radius[k], wi, wj),
            spring,
        );
        if FRICTION {
            // The contact (if any) broke: the spring starts from zero at the next one.
            hs[k] = if contact { f.spring } else { 0.0 };
        }
        // The row `EntryForces::set` writes, written out here: through a shared helper taking
        // the two slices the loop ran slower (docs/engine.md, "Measurements behind the code").
        let (fx, fy) = (
            if contact { f.fx } else { 0.0 },
            if contact { f.fy } else { 0.0 },
        );
        if ROTATION {
            // The torques' R f_t, with R_j from the stored sum as the scalar loop takes it.
            let ft = if contact { f.ft } else { 0.0 };
            rows[k] = entry_row(fx, fy, ft, owner_radius[k], pair[k][0]);
        } else {
            force_rows[k] = [fx, fy];
        }
        let c = usize::from(contact);
        touching += c;
        touching_walls += c & usize::from(j >= n_grains);
        let overlap = if contact { f.overlap } else { 0.0 };
        max_overlap_bits = max_overlap_bits.max(overlap.to_bits() as i64);
    }
    ContactStats {
        grain_grain: touching - touching_walls,
        grain_wall: touching_walls,
        max_overlap: f64::from_bits(max_overlap_bits as u64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A random list of 300 grains (0 to 7 entries each, so that runs have tails of every
    /// length) and 40 wall particles, with random rows: `start`, `neighbors`, the arrays.
    fn random_list(rotation: bool) -> (Vec<u32>, Vec<u32>, EntryArrays) {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (n_grains, n) = (300, 340);
        let mut start = vec![0u32];
        let mut neighbors = Vec::new();
        for i in 0..n_grains {
            let mut js: Vec<u32> = (0..rng.gen_range(0..8))
                .map(|_| rng.gen_range(i + 1..n) as u32)
                .collect();
            js.sort_unstable();
            js.dedup();
            neighbors.extend(js);
            start.push(neighbors.len() as u32);
        }
        let mut entries = EntryArrays::default();
        entries.prepare(&start, &neighbors, &vec![0.5; n], rotation);
        for row in &mut entries.rows {
            *row = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        }
        for row in &mut entries.force_rows {
            *row = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        }
        (start, neighbors, entries)
    }

    /// The running sums, cut into side-by-side runs and the disks split among workers anyhow,
    /// give each disk exactly the sum of one plain loop over its entries in the list's order:
    /// −(rows naming it as j), then + its own rows, each from +0.0; with rotation (rows of 4)
    /// and without (rows of 2, the torques left alone).
    #[test]
    fn running_sums_equal_a_plain_loop_bit_for_bit() {
        for rotation in [true, false] {
            check_sums(rotation);
        }
    }

    fn check_sums(rotation: bool) {
        let (n_grains, n) = (300, 340);
        let (start, neighbors, entries) = random_list(rotation);
        let row = |k: usize| -> [f64; 4] {
            if rotation {
                entries.rows[k]
            } else {
                let [x, y] = entries.force_rows[k];
                [x, y, 0.0, 0.0]
            }
        };
        let mut expect = vec![[0.0f64; 3]; n];
        for (d, e) in expect.iter_mut().enumerate() {
            let (mut j_sum, mut own) = ([0.0f64; 4], [0.0f64; 4]);
            for (k, _) in neighbors
                .iter()
                .enumerate()
                .filter(|(_, &j)| j as usize == d)
            {
                for (s, r) in j_sum.iter_mut().zip(row(k)) {
                    *s -= r;
                }
            }
            if d < n_grains {
                for k in start[d] as usize..start[d + 1] as usize {
                    for (s, r) in own.iter_mut().zip(row(k)) {
                        *s += r;
                    }
                }
                *e = [j_sum[0] + own[0], j_sum[1] + own[1], j_sum[3] + own[2]];
            } else {
                *e = [j_sum[0], j_sum[1], j_sum[3]];
            }
            if !rotation {
                e[2] = 0.0;
            }
        }
        for cuts in [
            vec![0, n_grains, n],
            vec![0, 1, 97, 98, 250, n_grains, 320, n],
        ] {
            let (mut fx, mut fy) = (vec![0.0; n], vec![0.0; n]);
            let mut torque = vec![0.0; if rotation { n } else { 0 }];
            // The scratch as a step before left it: +0.0 for a disk without sum steps, anything
            // (here NaN) where steps write, since each step overwrites its disk's sum.
            let stale = |has_steps: bool| if has_steps { [f64::NAN; 4] } else { [0.0; 4] };
            let mut as_neighbor: Vec<[f64; 4]> = (0..n)
                .map(|d| stale(neighbors.contains(&(d as u32))))
                .collect();
            let mut as_owner: Vec<[f64; 4]> = (0..n_grains)
                .map(|d| stale(start[d] < start[d + 1]))
                .collect();
            for w in cuts.windows(2) {
                let owners = w[0].min(n_grains)..w[1].min(n_grains);
                let out = DiskSums {
                    fx: &mut fx[w[0]..w[1]],
                    fy: &mut fy[w[0]..w[1]],
                    torque: if rotation {
                        &mut torque[w[0]..w[1]]
                    } else {
                        &mut []
                    },
                    as_neighbor: &mut as_neighbor[w[0]..w[1]],
                    as_owner: &mut as_owner[owners],
                };
                if rotation {
                    sum_into_disks::<true>(&entries, &start, w[0]..w[1], out);
                } else {
                    sum_into_disks::<false>(&entries, &start, w[0]..w[1], out);
                }
            }
            for d in 0..n {
                let got = [fx[d], fy[d], torque.get(d).copied().unwrap_or(0.0)];
                assert_eq!(
                    got.map(f64::to_bits),
                    expect[d].map(f64::to_bits),
                    "disk {d}, rotation {rotation}"
                );
            }
            // The scratch of a disk without steps is still +0.0 for the next step.
            for (d, sum) in as_neighbor.iter().enumerate() {
                if !neighbors.contains(&(d as u32)) {
                    assert!(sum.iter().all(|v| v.to_bits() == 0), "disk {d} as j");
                }
            }
            for (d, sum) in as_owner.iter().enumerate() {
                if start[d] == start[d + 1] {
                    assert!(sum.iter().all(|v| v.to_bits() == 0), "grain {d} as owner");
                }
            }
        }
    }
}
