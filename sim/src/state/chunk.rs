//! A [`GrainChunk`]: mutable views of one contiguous range of grains, which the integrator, the
//! field forces and the worker threads share (each thread integrates the grains whose forces it
//! computed, so their data stays in its core's cache).

use std::ops::Range;

use smallvec::SmallVec;

use super::Particles;

/// One value per worker of the step, inline up to 4 workers: the step splits its stages into
/// these several times a step, and on a small scene a heap vector each time was a measurable
/// part of the step (docs/engine.md, "Where a small scene's step goes").
pub type PerWorker<T> = SmallVec<[T; INLINE_WORKERS]>;

/// Workers whose per-worker values [`PerWorker`] keeps inline (more spill to the heap).
pub const INLINE_WORKERS: usize = 4;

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
pub(crate) fn take<'a, T>(rest: &mut &'a mut [T], skip: usize, len: usize) -> &'a mut [T] {
    let all = std::mem::take(rest);
    let (_, tail) = all.split_at_mut(skip.min(all.len()));
    let (mine, tail) = tail.split_at_mut(len.min(tail.len()));
    *rest = tail;
    mine
}

impl Particles {
    /// Views of the grains in `ranges` (consecutive, ascending, within the grains).
    pub fn grain_chunks(&mut self, ranges: &[Range<usize>]) -> PerWorker<GrainChunk<'_>> {
        self.grain_chunks_and_wall_forces(ranges).0
    }

    /// [`Particles::grain_chunks`], and beside them the wall particles' force x, force y and
    /// torque (empty without rotation), for summing their contact forces in the same pass.
    pub(crate) fn grain_chunks_and_wall_forces(
        &mut self,
        ranges: &[Range<usize>],
    ) -> (PerWorker<GrainChunk<'_>>, [&mut [f64]; 3]) {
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
        let mut chunks = PerWorker::with_capacity(ranges.len());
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
        let to_walls = self.n_grains.saturating_sub(at);
        let [.., fx, fy] = rest;
        let [_, torque] = rest_rotation;
        let walls = [fx, fy, torque].map(|mut v| take(&mut v, to_walls, usize::MAX));
        (chunks, walls)
    }
}
