//! Velocity Verlet for the grains: half kick, drift, (forces), half kick. It is symplectic and
//! second order for the conservative part, and needs one force evaluation per step; forces that
//! depend on velocity (contact damping, velocity damping) see the half-step velocity, as in LAMMPS.
//!
//! The loops work on a [`GrainChunk`], a contiguous range of grains, so that each worker thread
//! integrates the grains whose forces it computed (their data stays in its core's cache).

use std::ops::Range;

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

/// Split off `len` values after skipping `skip` from the front of `rest`.
fn take<'a>(rest: &mut &'a mut [f64], skip: usize, len: usize) -> &'a mut [f64] {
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
    let half = 0.5 * dt;
    let n = c.len();
    let Some((ref_x, ref_y)) = reference.filter(|(rx, ry)| rx.len() == n && ry.len() == n) else {
        drift_only(c, dt, period_x);
        return true;
    };
    let (fx, fy, inv_mass) = (&c.fx[..n], &c.fy[..n], &c.inv_mass[..n]);
    let (vx, vy, x, y) = (&mut c.vx[..n], &mut c.vy[..n], &mut c.x[..n], &mut c.y[..n]);
    let (ref_x, ref_y) = (&ref_x[..n], &ref_y[..n]);
    let l = period_x.unwrap_or(f64::INFINITY);
    let periodic = period_x.is_some();
    let mut moved = false;
    // Each value is computed once and selected, not updated in place under branches (the loop
    // is a tenth of a step on one thread); the values are those of the branches, bit for bit.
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
    for ((w, t), ii) in c.omega.iter_mut().zip(c.torque.iter()).zip(c.inv_inertia) {
        *w += half * t * ii;
    }
    moved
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
    for ((w, t), ii) in c.omega.iter_mut().zip(c.torque.iter()).zip(c.inv_inertia) {
        *w += half * t * ii;
    }
}

/// Second half kick with the new forces.
pub fn kick(c: &mut GrainChunk<'_>, dt: f64) {
    let half = 0.5 * dt;
    let n = c.len();
    let (fx, fy, inv_mass) = (&c.fx[..n], &c.fy[..n], &c.inv_mass[..n]);
    for i in 0..n {
        c.vx[i] += half * fx[i] * inv_mass[i];
        c.vy[i] += half * fy[i] * inv_mass[i];
    }
    for ((w, t), ii) in c.omega.iter_mut().zip(c.torque.iter()).zip(c.inv_inertia) {
        *w += half * t * ii;
    }
}

/// Zero the forces and torques of the chunk before a new evaluation.
pub fn zero_forces(c: &mut GrainChunk<'_>) {
    c.fx.fill(0.0);
    c.fy.fill(0.0);
    c.torque.fill(0.0);
}
