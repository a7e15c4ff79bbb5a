//! Velocity Verlet for the grains: half kick, drift, (forces), half kick. It is symplectic and
//! second order for the conservative part, and needs one force evaluation per step; forces that
//! depend on velocity (contact damping, velocity damping) see the half-step velocity, as in LAMMPS.
//!
//! The loops work on a [`GrainChunk`], a contiguous range of grains, so that each worker thread
//! integrates the grains whose forces it computed (their data stays in its core's cache).

use std::ops::Range;

use multiversion::multiversion;

use crate::contact::neighbor::displaced_beyond;
use crate::state::Particles;

/// Mutable views of one contiguous range of grains.
pub struct GrainChunk<'a> {
    /// Index of the first grain of the chunk.
    pub first: usize,
    /// Centre x.
    pub x: &'a mut [f64],
    /// Centre y.
    pub y: &'a mut [f64],
    /// Velocity x.
    pub vx: &'a mut [f64],
    /// Velocity y.
    pub vy: &'a mut [f64],
    /// Angular velocity (empty without rotation).
    pub omega: &'a mut [f64],
    /// Force x.
    pub fx: &'a mut [f64],
    /// Force y.
    pub fy: &'a mut [f64],
    /// Torque (empty without rotation).
    pub torque: &'a mut [f64],
    /// Mass.
    pub mass: &'a [f64],
    /// 1 / mass.
    pub inv_mass: &'a [f64],
    /// 1 / moment of inertia (empty without rotation).
    pub inv_inertia: &'a [f64],
}

impl GrainChunk<'_> {
    /// Number of grains in the chunk.
    pub fn len(&self) -> usize {
        self.x.len()
    }
    /// True for an empty chunk.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// Split off `len` values after skipping `skip` from the front of `rest` (fewer if it is
/// shorter), leaving it the remainder.
pub(crate) fn take<'a>(rest: &mut &'a mut [f64], skip: usize, len: usize) -> &'a mut [f64] {
    let all = std::mem::take(rest);
    let (_, tail) = all.split_at_mut(skip.min(all.len()));
    let (mine, tail) = tail.split_at_mut(len.min(tail.len()));
    *rest = tail;
    mine
}

impl Particles {
    /// Views of the grains in `ranges` (consecutive, ascending, within the grains).
    pub fn grain_chunks(&mut self, ranges: &[Range<usize>]) -> Vec<GrainChunk<'_>> {
        let rotation = !self.omega.is_empty();
        let (mass, inv_mass, inv_inertia) = (&self.mass, &self.inv_mass, &self.inv_inertia);
        let mut rest = [
            &mut self.x[..],
            &mut self.y[..],
            &mut self.vx[..],
            &mut self.vy[..],
            &mut self.fx[..],
            &mut self.fy[..],
        ];
        let mut rest_rotation = [&mut self.omega[..], &mut self.torque[..]];
        let mut at = 0;
        let mut chunks = Vec::with_capacity(ranges.len());
        for r in ranges {
            let (skip, len) = (r.start - at, r.len());
            let [x, y, vx, vy, fx, fy] = rest.each_mut().map(|v| take(v, skip, len));
            let (skip_r, len_r) = if rotation { (skip, len) } else { (0, 0) };
            let [omega, torque] = rest_rotation.each_mut().map(|v| take(v, skip_r, len_r));
            let rot = if rotation { r.clone() } else { 0..0 };
            chunks.push(GrainChunk {
                first: r.start,
                x,
                y,
                vx,
                vy,
                omega,
                fx,
                fy,
                torque,
                mass: mass.get(r.clone()).unwrap_or(&[]),
                inv_mass: inv_mass.get(r.clone()).unwrap_or(&[]),
                inv_inertia: inv_inertia.get(rot).unwrap_or(&[]),
            });
            at = r.end;
        }
        chunks
    }
}

/// First half kick and drift; x wrapped into [0, period) when periodic.
///
/// In the same pass, the Verlet check: returns whether a grain is now farther than
/// √`limit2` from its position `reference` at the last list build (or has a non-finite
/// position); without a reference (no list yet) it returns true.
pub fn kick_drift(
    c: &mut GrainChunk<'_>,
    dt: f64,
    period_x: Option<f64>,
    reference: Option<(&[f64], &[f64])>,
    limit2: f64,
) -> bool {
    let n = c.len();
    let Some((ref_x, ref_y)) = reference.filter(|(rx, ry)| rx.len() == n && ry.len() == n) else {
        drift_only(c, dt, period_x);
        return true;
    };
    let moved = kick_drift_lanes(
        c.x,
        c.y,
        c.vx,
        c.vy,
        c.fx,
        c.fy,
        c.inv_mass,
        (ref_x, ref_y),
        dt,
        period_x,
        limit2,
    );
    spin_kick(c.omega, c.torque, c.inv_inertia, 0.5 * dt);
    moved
}

/// The loop of [`kick_drift`]. Its arrays are separate `&mut` arguments, which the compiler
/// knows do not alias, so it runs the loop on SIMD lanes (8 with AVX-512, 4 with AVX2, chosen at
/// run time); each value is computed once and selected, with the values of the branches, bit
/// for bit.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq", "x86_64+avx2+fma"))]
#[allow(clippy::too_many_arguments)]
fn kick_drift_lanes(
    x: &mut [f64],
    y: &mut [f64],
    vx: &mut [f64],
    vy: &mut [f64],
    fx: &[f64],
    fy: &[f64],
    inv_mass: &[f64],
    (ref_x, ref_y): (&[f64], &[f64]),
    dt: f64,
    period_x: Option<f64>,
    limit2: f64,
) -> bool {
    let half = 0.5 * dt;
    let n = x.len();
    let (y, vx, vy, fx, fy) = (&mut y[..n], &mut vx[..n], &mut vy[..n], &fx[..n], &fy[..n]);
    let (inv_mass, ref_x, ref_y) = (&inv_mass[..n], &ref_x[..n], &ref_y[..n]);
    let l = period_x.unwrap_or(f64::INFINITY);
    let periodic = period_x.is_some();
    let mut moved = false;
    for i in 0..n {
        let vxi = vx[i] + half * fx[i] * inv_mass[i];
        let vyi = vy[i] + half * fy[i] * inv_mass[i];
        vx[i] = vxi;
        vy[i] = vyi;
        let drifted = x[i] + dt * vxi;
        // Wrap into [0, L) (never taken without a period: L = ∞).
        let xi = if drifted >= l {
            drifted - l
        } else if periodic && drifted < 0.0 {
            drifted + l
        } else {
            drifted
        };
        x[i] = xi;
        let yi = y[i] + dt * vyi;
        y[i] = yi;
        moved |= displaced_beyond(xi - ref_x[i], yi - ref_y[i], l, limit2);
    }
    moved
}

/// ω += (dt/2) τ / I for each grain (no grain without rotation: the arrays are empty).
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn spin_kick(omega: &mut [f64], torque: &[f64], inv_inertia: &[f64], half: f64) {
    for ((w, t), ii) in omega.iter_mut().zip(torque).zip(inv_inertia) {
        *w += half * t * ii;
    }
}

/// [`kick_drift`] without a Verlet reference.
fn drift_only(c: &mut GrainChunk<'_>, dt: f64, period_x: Option<f64>) {
    let half = 0.5 * dt;
    for i in 0..c.len() {
        c.vx[i] += half * c.fx[i] * c.inv_mass[i];
        c.vy[i] += half * c.fy[i] * c.inv_mass[i];
        c.x[i] += dt * c.vx[i];
        c.y[i] += dt * c.vy[i];
        if let Some(l) = period_x {
            c.x[i] = c.x[i].rem_euclid(l);
        }
    }
    spin_kick(c.omega, c.torque, c.inv_inertia, half);
}

/// Second half kick with the new forces.
pub fn kick(c: &mut GrainChunk<'_>, dt: f64) {
    let half = 0.5 * dt;
    kick_lanes(c.vx, c.vy, c.fx, c.fy, c.inv_mass, half);
    spin_kick(c.omega, c.torque, c.inv_inertia, half);
}

/// The loop of [`kick`], on SIMD lanes as [`kick_drift_lanes`].
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn kick_lanes(vx: &mut [f64], vy: &mut [f64], fx: &[f64], fy: &[f64], inv_mass: &[f64], half: f64) {
    let n = vx.len();
    let (vy, fx, fy, inv_mass) = (&mut vy[..n], &fx[..n], &fy[..n], &inv_mass[..n]);
    for i in 0..n {
        vx[i] += half * fx[i] * inv_mass[i];
        vy[i] += half * fy[i] * inv_mass[i];
    }
}

/// Zero the forces and torques of the chunk before a new evaluation.
pub fn zero_forces(c: &mut GrainChunk<'_>) {
    c.fx.fill(0.0);
    c.fy.fill(0.0);
    c.torque.fill(0.0);
}
