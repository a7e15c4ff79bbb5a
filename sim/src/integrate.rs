//! Velocity Verlet for the grains: half kick, drift, (forces), half kick. It is symplectic and
//! second order for the conservative part, and needs one force evaluation per step; forces that
//! depend on velocity (contact damping, velocity damping) see the half-step velocity, as in LAMMPS.
//!
//! The loops work on a [`GrainChunk`], a contiguous range of grains, so that each worker thread
//! integrates the grains whose forces it computed (their data stays in its core's cache).

use std::ops::Range;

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

/// Split `v[..]` into consecutive pieces of the given ranges (which tile a prefix of `v`).
fn split_mut<'a>(mut v: &'a mut [f64], ranges: &[Range<usize>]) -> Vec<&'a mut [f64]> {
    let mut out = Vec::with_capacity(ranges.len());
    let mut at = 0;
    for r in ranges {
        let tail = std::mem::take(&mut v);
        let (_, tail) = tail.split_at_mut(r.start - at);
        let (mine, rest) = tail.split_at_mut(r.len());
        out.push(mine);
        v = rest;
        at = r.end;
    }
    out
}

fn split<'a>(v: &'a [f64], ranges: &[Range<usize>]) -> Vec<&'a [f64]> {
    ranges
        .iter()
        .map(|r| v.get(r.clone()).unwrap_or(&[]))
        .collect()
}

impl Particles {
    /// Views of the grains in `ranges` (consecutive, ascending, within the grains).
    pub fn grain_chunks(&mut self, ranges: &[Range<usize>]) -> Vec<GrainChunk<'_>> {
        let rotation = !self.omega.is_empty();
        let empty_ranges: Vec<Range<usize>> = ranges.iter().map(|_| 0..0).collect();
        let rot_ranges = if rotation { ranges } else { &empty_ranges[..] };
        let mut x = split_mut(&mut self.x, ranges).into_iter();
        let mut y = split_mut(&mut self.y, ranges).into_iter();
        let mut vx = split_mut(&mut self.vx, ranges).into_iter();
        let mut vy = split_mut(&mut self.vy, ranges).into_iter();
        let mut omega = split_mut(&mut self.omega, rot_ranges).into_iter();
        let mut fx = split_mut(&mut self.fx, ranges).into_iter();
        let mut fy = split_mut(&mut self.fy, ranges).into_iter();
        let mut torque = split_mut(&mut self.torque, rot_ranges).into_iter();
        let mut mass = split(&self.mass, ranges).into_iter();
        let mut inv_mass = split(&self.inv_mass, ranges).into_iter();
        let mut inv_inertia = split(&self.inv_inertia, rot_ranges).into_iter();
        let mut chunks = Vec::with_capacity(ranges.len());
        for r in ranges {
            let (
                Some(x),
                Some(y),
                Some(vx),
                Some(vy),
                Some(omega),
                Some(fx),
                Some(fy),
                Some(torque),
            ) = (
                x.next(),
                y.next(),
                vx.next(),
                vy.next(),
                omega.next(),
                fx.next(),
                fy.next(),
                torque.next(),
            )
            else {
                break;
            };
            let (Some(mass), Some(inv_mass), Some(inv_inertia)) =
                (mass.next(), inv_mass.next(), inv_inertia.next())
            else {
                break;
            };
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
                mass,
                inv_mass,
                inv_inertia,
            });
        }
        chunks
    }
}

/// First half kick and drift; x wrapped into [0, period) when periodic.
pub fn kick_drift(c: &mut GrainChunk<'_>, dt: f64, period_x: Option<f64>) {
    let half = 0.5 * dt;
    let n = c.len();
    let (fx, fy, inv_mass) = (&c.fx[..n], &c.fy[..n], &c.inv_mass[..n]);
    let (vx, vy, x, y) = (&mut c.vx[..n], &mut c.vy[..n], &mut c.x[..n], &mut c.y[..n]);
    let l = period_x.unwrap_or(f64::INFINITY);
    for i in 0..n {
        vx[i] += half * fx[i] * inv_mass[i];
        vy[i] += half * fy[i] * inv_mass[i];
        let mut xi = x[i] + dt * vx[i];
        // Wrap into [0, L) (never taken without a period: L = ∞).
        if xi >= l {
            xi -= l;
        } else if xi < 0.0 && period_x.is_some() {
            xi += l;
        }
        x[i] = xi;
        y[i] += dt * vy[i];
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
