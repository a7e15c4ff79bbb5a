//! The contact force loop over the Verlet list. It is generic over which effects exist, so a
//! frictionless scene compiles to a loop with no tangential code and no history (the tangential
//! force is the friction effect's hook, `effects/friction.rs`), and a scene without rotation has
//! no torque code.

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

/// Where the force loop accumulates: one set per worker.
pub struct KernelOutput<'a> {
    /// Force x.
    pub fx: &'a mut [f64],
    /// Force y.
    pub fy: &'a mut [f64],
    /// Torque (empty without rotation).
    pub torque: &'a mut [f64],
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

/// Accumulate contact forces of grains `grains` (their list entries `start[i]..start[i+1]`, with
/// `pair[k]` = [R_i + R_j, R_eff, m_eff γ_n′, m_eff γ_t′] of entry k) into `out`. `history` holds the tangential springs of
/// exactly those entries (empty without friction); `n_grains` tells grains from wall particles for
/// the stats.
///
/// In 2D the tangent plane is a line, t̂ = ẑ × n, so the spring is the scalar ξ along t̂. Storing
/// ξ is the same as keeping the spring vector in the current tangent plane by rigid rotation
/// (its length is preserved exactly), and costs no projection at all.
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
    } = *input;
    // Slicing every array to one length lets the compiler check an index once for all of them.
    let n = x.len();
    let (y, vx, vy, radius) = (&y[..n], &vx[..n], &vy[..n], &radius[..n]);
    let omega = if ROTATION { &omega[..n] } else { omega };
    let fx = &mut out.fx[..n];
    let fy = &mut out.fy[..n];
    let torque: &mut [f64] = if ROTATION {
        &mut out.torque[..n]
    } else {
        &mut out.torque[..]
    };
    let periodic = period_x.is_some();
    let period = period_x.unwrap_or(0.0);
    let half_period = 0.5 * period;
    let history_base = start[grains.start] as usize;
    let mut stats = ContactStats::default();
    for i in grains {
        let (xi, yi, vxi, vyi, ri) = (x[i], y[i], vx[i], vy[i], radius[i]);
        let wi = if ROTATION { omega[i] } else { 0.0 };
        let (mut fxi, mut fyi, mut ti) = (0.0, 0.0, 0.0);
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
            let mut dx = xi - x[j];
            if periodic {
                if dx > half_period {
                    dx -= period;
                } else if dx < -half_period {
                    dx += period;
                }
            }
            let dy = yi - y[j];
            let [rsum, reff, damp_n, damp_t] = pr[m];
            let r2 = dx * dx + dy * dy;
            if r2 >= rsum * rsum {
                if FRICTION {
                    // The contact (if any) broke: the spring starts from zero at the next one.
                    hs[m] = 0.0;
                }
                continue;
            }
            let r = r2.sqrt();
            // Coincident centres (r = 0) would give a NaN normal; they cannot occur: an overlap
            // beyond half the smallest radius stops the run first (`ExcessiveOverlap`).
            let inv_r = 1.0 / r;
            let (nx, ny) = (dx * inv_r, dy * inv_r);
            let overlap = rsum - r;
            // R_j from the stored sum: spares a gather per entry (round-off of R_i only).
            let rj = rsum - ri;
            let sq = (overlap * reff).sqrt();
            let dvx = vxi - vx[j];
            let dvy = vyi - vy[j];
            let vn = dvx * nx + dvy * ny;
            let fn_mag = law.normal_force(overlap, sq, damp_n, vn);
            let mut fpx = fn_mag * nx;
            let mut fpy = fn_mag * ny;
            if FRICTION {
                // Tangential velocity of the contact point along t̂ = (−n_y, n_x).
                let wsum = if ROTATION {
                    ri * wi + rj * omega[j]
                } else {
                    0.0
                };
                let vt = dvy * nx - dvx * ny - wsum;
                let ft = friction::tangential_force(&law, &mut hs[m], vt, dt, sq, damp_t, fn_mag);
                fpx -= ft * ny;
                fpy += ft * nx;
                if ROTATION {
                    // τ = −R n × F_t, and n × (ft t̂) = ft.
                    ti -= ri * ft;
                    torque[j] -= rj * ft;
                }
            }
            fxi += fpx;
            fyi += fpy;
            fx[j] -= fpx;
            fy[j] -= fpy;
            let with_wall = (j >= n_grains) as usize;
            stats.grain_wall += with_wall;
            stats.grain_grain += 1 - with_wall;
            if overlap > stats.max_overlap {
                stats.max_overlap = overlap;
            }
        }
        fx[i] += fxi;
        fy[i] += fyi;
        if ROTATION {
            torque[i] += ti;
        }
    }
    stats
}
