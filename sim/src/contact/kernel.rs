//! The contact force loop over the Verlet list. It is generic over which effects exist, so a
//! frictionless scene compiles to a loop with no tangential code and no history (the tangential
//! force is the friction effect's hook, `effects/friction.rs`), and a scene without rotation has
//! no torque code.
//!
//! Two loops run the same arithmetic ([`pair_force`]) and give the same forces bit for bit:
//! - [`accumulate_in_passes`] (the default on x86-64 with AVX2): every list entry's force at
//!   once in a branch-free loop that the compiler turns into SIMD lanes (8 f64 lanes with
//!   gathers on AVX-512, 4 on AVX2, chosen at run time), then the sums into the disks in the
//!   list's order. An entry out of contact costs as much as a contact there.
//! - [`accumulate`] (the scalar loop, elsewhere): one entry at a time, skipping an entry out of
//!   contact after its distance test. Compiled for SSE2 alone, the lanes loop is 7% slower
//!   than it (`docs/engine.md`).

use multiversion::multiversion;

use super::law::ContactLaw;
use crate::effects::friction;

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

/// Where the force loop accumulates: one set per worker.
pub struct KernelOutput<'a> {
    /// Force x.
    pub fx: &'a mut [f64],
    /// Force y.
    pub fy: &'a mut [f64],
    /// Torque (empty without rotation).
    pub torque: &'a mut [f64],
}

impl KernelOutput<'_> {
    /// The same output with each array sliced to `n` disks (torque only with rotation), so that
    /// the compiler checks an index once for all three.
    #[inline(always)]
    fn trimmed<const ROTATION: bool>(&mut self, n: usize) -> KernelOutput<'_> {
        KernelOutput {
            fx: &mut self.fx[..n],
            fy: &mut self.fy[..n],
            torque: if ROTATION {
                &mut self.torque[..n]
            } else {
                &mut []
            },
        }
    }
}

/// Which loop computes the contact forces. All give the same forces bit for bit; they differ
/// only in speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactKernel {
    /// [`accumulate`]: one entry at a time.
    Scalar,
    /// [`accumulate_in_passes`]: all entries on the widest SIMD lanes the CPU has (8 f64 with
    /// AVX-512, 4 with AVX2), then the sums.
    Lanes,
    /// The same on at most 4 lanes (AVX2), also where AVX-512 is present.
    Lanes4,
}

impl ContactKernel {
    /// The fastest loop on this CPU, as measured on the peer pack (one thread, interleaved
    /// pairs): the lanes where AVX2 is present, else the scalar loop (on an Intel Xeon with
    /// AVX-512: 0.66× the scalar loop's step time on 8 lanes, 0.78× on 4; built for SSE2 alone
    /// the lanes were 1.07× slower). 8 lanes only on Intel: on an AMD EPYC with AVX-512 the
    /// contact stage took 0.85× as long on 4 lanes as on 8 (its 512-bit gathers are slow), which
    /// no feature flag tells, so the vendor decides.
    pub fn fastest() -> ContactKernel {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return if std::arch::is_x86_feature_detected!("avx512f") && cpu_vendor_is_intel() {
                ContactKernel::Lanes
            } else {
                ContactKernel::Lanes4
            };
        }
        ContactKernel::Scalar
    }

    /// Whether this loop runs on lanes (and so needs the list's scratch for its passes).
    pub fn on_lanes(self) -> bool {
        self != ContactKernel::Scalar
    }
}

/// Whether the CPU is an Intel one, from the kernel's `/proc/cpuinfo` (read once; false where
/// it cannot be read). The standard library offers `cpuid` safely only from Rust 1.9x on, later
/// than the workspace's `rust-version`, and the workspace has no `unsafe`.
fn cpu_vendor_is_intel() -> bool {
    static INTEL: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *INTEL.get_or_init(|| {
        std::fs::read_to_string("/proc/cpuinfo").is_ok_and(|info| {
            info.lines()
                .find(|l| l.starts_with("vendor_id"))
                .is_some_and(|l| l.contains("GenuineIntel"))
        })
    })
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
    let inv_r = 1.0 / r;
    let (nx, ny) = (dx * inv_r, dy * inv_r);
    let overlap = rsum - r;
    // R_j from the stored sum: spares a gather per entry (round-off of R_i only).
    let rj = rsum - ri;
    let sq = (overlap * reff).sqrt();
    let vn = dvx * nx + dvy * ny;
    let fn_mag = law.normal_force(overlap, sq, damp_n, vn);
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
        let ft = friction::tangential_force(law, &mut force.spring, vt, dt, sq, damp_t, fn_mag);
        force.fx -= ft * ny;
        force.fy += ft * nx;
        force.ft = ft;
    }
    force
}

/// Add one entry's force into the owner's running sums and into disk j, as both loops do: the
/// owner's sums go into its disk after its last entry ([`close_owner`]).
#[inline(always)]
fn add_to_disks<const ROTATION: bool>(
    owner_sums: &mut [f64; 3],
    out: &mut KernelOutput<'_>,
    j: usize,
    (fpx, fpy, ft): (f64, f64, f64),
    ri: f64,
    rj: f64,
) {
    owner_sums[0] += fpx;
    owner_sums[1] += fpy;
    out.fx[j] -= fpx;
    out.fy[j] -= fpy;
    if ROTATION {
        // τ = −R n × F_t, and n × (ft t̂) = ft.
        owner_sums[2] -= ri * ft;
        out.torque[j] -= rj * ft;
    }
}

/// The owner's sums into its disk.
#[inline(always)]
fn close_owner<const ROTATION: bool>(owner_sums: [f64; 3], out: &mut KernelOutput<'_>, i: usize) {
    out.fx[i] += owner_sums[0];
    out.fy[i] += owner_sums[1];
    if ROTATION {
        out.torque[i] += owner_sums[2];
    }
}

/// Accumulate contact forces of grains `grains` (their list entries `start[i]..start[i+1]`, with
/// `pair[k]` = [R_i + R_j, R_eff, m_eff γ_n′, m_eff γ_t′] of entry k) into `out`, one entry at a
/// time. `history` holds the tangential springs of exactly those entries (empty without
/// friction); `n_grains` tells grains from wall particles for the stats.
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
    out: &mut KernelOutput<'_>,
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
    let out = &mut out.trimmed::<ROTATION>(x.len());
    let period = Period::of(period_x);
    let history_base = start[grains.start] as usize;
    let mut stats = ContactStats::default();
    for i in grains {
        let (xi, yi, vxi, vyi, ri) = (x[i], y[i], vx[i], vy[i], radius[i]);
        let wi = if ROTATION { omega[i] } else { 0.0 };
        let mut owner_sums = [0.0; 3];
        // This grain's entries, sliced once so that the loop indexes them without checks.
        let (s, e) = (start[i] as usize, start[i + 1] as usize);
        let len = e - s;
        let nb = &neighbors[s..e];
        let pr = &pair[s..s + len];
        let hs: &mut [f64] = if FRICTION {
            &mut history[s - history_base..e - history_base]
        } else {
            &mut []
        };
        for m in 0..len {
            let j = nb[m] as usize;
            let dx = period.wrap(xi - x[j]);
            let dy = yi - y[j];
            let r2 = dx * dx + dy * dy;
            let rsum = pr[m][0];
            if r2 >= rsum * rsum {
                if FRICTION {
                    // The contact (if any) broke: the spring starts from zero at the next one.
                    hs[m] = 0.0;
                }
                continue;
            }
            let wj = if ROTATION { omega[j] } else { 0.0 };
            let spring = if FRICTION { hs[m] } else { 0.0 };
            let f = pair_force::<FRICTION, ROTATION>(
                &law,
                dt,
                (dx, dy),
                r2,
                (vxi - vx[j], vyi - vy[j]),
                pr[m],
                (ri, wi, wj),
                spring,
            );
            if FRICTION {
                hs[m] = f.spring;
            }
            add_to_disks::<ROTATION>(&mut owner_sums, out, j, (f.fx, f.fy, f.ft), ri, rsum - ri);
            let with_wall = usize::from(j >= n_grains);
            stats.grain_wall += with_wall;
            stats.grain_grain += 1 - with_wall;
            if f.overlap > stats.max_overlap {
                stats.max_overlap = f.overlap;
            }
        }
        close_owner::<ROTATION>(owner_sums, out, i);
    }
    stats
}

/// Where the first pass of [`accumulate_in_passes`] writes each list entry's force on its
/// owner (F_x, F_y) and its tangential force f_t: +0.0 for an entry out of contact, which
/// leaves every sum it is added to unchanged. The second pass sums each owner's entries into
/// `owner_*` (one value a grain of the worker's range, all +0.0 between calls).
pub(crate) struct EntryForces<'a> {
    /// F_x on the owner.
    pub fx: &'a mut [f64],
    /// F_y on the owner.
    pub fy: &'a mut [f64],
    /// f_t (empty without friction).
    pub ft: &'a mut [f64],
    /// The owner's sums of F_x, F_y and of the torques −R_i f_t (empty without rotation).
    pub owner_fx: &'a mut [f64],
    pub owner_fy: &'a mut [f64],
    pub owner_torque: &'a mut [f64],
}

/// [`accumulate`]'s result, in two passes: [`entry_forces`] on SIMD lanes, then the sums into
/// the disks in the list's order. `owner[k]` is entry k's grain; `entry` is scratch of the
/// entries' length.
///
/// The second pass runs over the entries in one flat loop, with no branch on how many entries
/// a grain has (a loop per grain mispredicts its exit at almost every grain of a loose pack):
/// disk j's sum is taken in the list's order as in `accumulate`, the owner's in `owner_*`,
/// added to its disk at the end. Every entry adding into grain i as a neighbour belongs to a
/// grain before i (the list holds j > i), so `accumulate` also added the owner's sum after
/// all of them: the same operations in the same order, the same forces bit for bit.
#[allow(clippy::too_many_arguments)]
pub(crate) fn accumulate_in_passes<const FRICTION: bool, const ROTATION: bool>(
    lanes: ContactKernel,
    input: &KernelInput<'_>,
    start: &[u32],
    neighbors: &[u32],
    owner: &[u32],
    pair: &[[f64; 4]],
    grains: std::ops::Range<usize>,
    n_grains: usize,
    history: &mut [f64],
    entry: &mut EntryForces<'_>,
    out: &mut KernelOutput<'_>,
) -> ContactStats {
    let (k0, k1) = (start[grains.start] as usize, start[grains.end] as usize);
    let (nb, own, pr) = (&neighbors[k0..k1], &owner[k0..k1], &pair[k0..k1]);
    let stats = if lanes == ContactKernel::Lanes4 {
        entry_forces_on_4_lanes::<FRICTION, ROTATION>(
            input, nb, own, pr, n_grains, history, entry.fx, entry.fy, entry.ft,
        )
    } else {
        entry_forces_on_widest_lanes::<FRICTION, ROTATION>(
            input, nb, own, pr, n_grains, history, entry.fx, entry.fy, entry.ft,
        )
    };
    let radius = input.radius;
    let out = &mut out.trimmed::<ROTATION>(radius.len());
    let g0 = grains.start;
    let n_own = grains.len();
    let (sx, sy) = (&mut entry.owner_fx[..n_own], &mut entry.owner_fy[..n_own]);
    let st: &mut [f64] = if ROTATION {
        &mut entry.owner_torque[..n_own]
    } else {
        &mut []
    };
    let (efx, efy) = (&entry.fx[..nb.len()], &entry.fy[..nb.len()]);
    let eft: &[f64] = if ROTATION { &entry.ft[..nb.len()] } else { &[] };
    for k in 0..nb.len() {
        let i = own[k] as usize;
        let j = nb[k] as usize;
        let o = i.wrapping_sub(g0).min(n_own.saturating_sub(1));
        // An entry out of contact adds +0.0 everywhere.
        let mut sums = [sx[o], sy[o], if ROTATION { st[o] } else { 0.0 }];
        let (ri, ft) = (radius[i], if ROTATION { eft[k] } else { 0.0 });
        add_to_disks::<ROTATION>(&mut sums, out, j, (efx[k], efy[k], ft), ri, pr[k][0] - ri);
        [sx[o], sy[o]] = [sums[0], sums[1]];
        if ROTATION {
            st[o] = sums[2];
        }
    }
    for (o, i) in grains.enumerate() {
        close_owner::<ROTATION>([sx[o], sy[o], if ROTATION { st[o] } else { 0.0 }], out, i);
        sx[o] = 0.0;
        sy[o] = 0.0;
        if ROTATION {
            st[o] = 0.0;
        }
    }
    stats
}

/// A function running [`entry_forces`] compiled for the given instruction sets, the best the
/// CPU has chosen at run time (the `multiversion` crate; without any, the baseline x86-64).
macro_rules! entry_forces_compiled_for {
    ($(#[$doc:meta])* $name:ident, $($target:literal),+) => {
        $(#[$doc])*
        #[multiversion(targets($($target),+))]
        #[allow(clippy::too_many_arguments)]
        fn $name<const FRICTION: bool, const ROTATION: bool>(
            input: &KernelInput<'_>,
            neighbors: &[u32],
            owner: &[u32],
            pair: &[[f64; 4]],
            n_grains: usize,
            history: &mut [f64],
            entry_fx: &mut [f64],
            entry_fy: &mut [f64],
            entry_ft: &mut [f64],
        ) -> ContactStats {
            entry_forces::<FRICTION, ROTATION>(
                input, neighbors, owner, pair, n_grains, history, entry_fx, entry_fy, entry_ft,
            )
        }
    };
}

entry_forces_compiled_for!(
    /// [`entry_forces`] on the widest lanes the CPU has: 8 with AVX-512, 4 with AVX2.
    entry_forces_on_widest_lanes,
    "x86_64+avx512f+avx512vl+avx512dq",
    "x86_64+avx2+fma"
);
entry_forces_compiled_for!(
    /// [`entry_forces`] on AVX2's 4 lanes at most.
    entry_forces_on_4_lanes,
    "x86_64+avx2+fma"
);

/// The first pass: each entry's forces, [`pair_force`] on every entry with selects in place of
/// the scalar loop's branches, so that the compiler runs it on SIMD lanes. The outputs are
/// separate `&mut` arguments: through a struct the compiler cannot tell that they do not alias
/// the inputs, and does not vectorise.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn entry_forces<const FRICTION: bool, const ROTATION: bool>(
    input: &KernelInput<'_>,
    neighbors: &[u32],
    owner: &[u32],
    pair: &[[f64; 4]],
    n_grains: usize,
    history: &mut [f64],
    entry_fx: &mut [f64],
    entry_fy: &mut [f64],
    entry_ft: &mut [f64],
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
    let n = x.len();
    let len = neighbors.len();
    if n == 0 || len == 0 {
        return ContactStats::default();
    }
    let (owner, pair) = (&owner[..len], &pair[..len]);
    let (efx, efy) = (&mut entry_fx[..len], &mut entry_fy[..len]);
    let eft: &mut [f64] = if FRICTION {
        &mut entry_ft[..len]
    } else {
        &mut []
    };
    let hs: &mut [f64] = if FRICTION {
        &mut history[..len]
    } else {
        &mut []
    };
    let period = Period::of(period_x);
    let (mut touching, mut touching_walls) = (0usize, 0usize);
    // The largest overlap as the largest bit pattern: for non-negative f64 the two orders
    // agree, and an integer maximum vectorises where a float one (NaN rules) does not.
    let mut max_overlap_bits = 0u64;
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
            (radius[i], wi, wj),
            spring,
        );
        efx[k] = if contact { f.fx } else { 0.0 };
        efy[k] = if contact { f.fy } else { 0.0 };
        if FRICTION {
            // The contact (if any) broke: the spring starts from zero at the next one.
            hs[k] = if contact { f.spring } else { 0.0 };
            eft[k] = if contact { f.ft } else { 0.0 };
        }
        let c = usize::from(contact);
        touching += c;
        touching_walls += c & usize::from(j >= n_grains);
        let overlap = if contact { f.overlap } else { 0.0 };
        max_overlap_bits = max_overlap_bits.max(overlap.to_bits());
    }
    ContactStats {
        grain_grain: touching - touching_walls,
        grain_wall: touching_walls,
        max_overlap: f64::from_bits(max_overlap_bits),
    }
}
