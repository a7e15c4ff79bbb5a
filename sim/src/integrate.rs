//! Velocity Verlet for the grains: half kick, drift, (forces), half kick. It is symplectic and
//! second order for the conservative part, and needs one force evaluation per step; forces that
//! depend on velocity (contact damping, velocity damping) see the half-step velocity, as in LAMMPS.
//!
//! The loops work on a [`GrainChunk`] (the state's view of a contiguous range of grains), so that each worker
//! thread integrates the grains whose forces it computed (their data stays in its core's cache).

use multiversion::multiversion;

use crate::contact::neighbor::displaced_beyond;
use crate::effects::{apply_field_forces, damping, gravity, EffectSet};
use crate::state::GrainChunk;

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
    let Some((ref_x, ref_y)) = whole_reference(reference, c.len()) else {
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

/// The Verlet reference of a chunk of `n` grains, if the list has one for each of them.
fn whole_reference<'r>(
    reference: Option<(&'r [f64], &'r [f64])>,
    n: usize,
) -> Option<(&'r [f64], &'r [f64])> {
    reference.filter(|(rx, ry)| rx.len() == n && ry.len() == n)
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
        let (vxi, vyi, xi, yi, beyond) = start_one(
            [vx[i], vy[i], x[i], y[i]],
            [fx[i], fy[i], inv_mass[i]],
            [ref_x[i], ref_y[i]],
            (half, dt, l, periodic, limit2),
        );
        (vx[i], vy[i], x[i], y[i]) = (vxi, vyi, xi, yi);
        moved |= beyond;
    }
    moved
}

/// One grain's first half kick and drift and its Verlet check, for the loops on lanes: the new
/// v_x, v_y, x, y and whether the grain is beyond the limit. `l` is the period (∞ without).
#[inline(always)]
fn start_one(
    [vx, vy, x, y]: [f64; 4],
    [fx, fy, inv_mass]: [f64; 3],
    [ref_x, ref_y]: [f64; 2],
    (half, dt, l, periodic, limit2): (f64, f64, f64, bool, f64),
) -> (f64, f64, f64, f64, bool) {
    let [vxi, vyi] = kicked([vx, vy], [fx, fy], inv_mass, half);
    let drifted = x + dt * vxi;
    // Wrap into [0, L) (never taken without a period: L = ∞).
    let xi = if drifted >= l {
        drifted - l
    } else if periodic && drifted < 0.0 {
        drifted + l
    } else {
        drifted
    };
    let yi = y + dt * vyi;
    let beyond = displaced_beyond(xi - ref_x, yi - ref_y, l, limit2);
    (vxi, vyi, xi, yi, beyond)
}

/// ω += (dt/2) τ / I for each grain (no grain without rotation: the arrays are empty).
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn spin_kick(omega: &mut [f64], torque: &[f64], inv_inertia: &[f64], half: f64) {
    for ((w, t), ii) in omega.iter_mut().zip(torque).zip(inv_inertia) {
        *w = spun(*w, *t, *ii, half);
    }
}

/// [`kick_drift`] without a Verlet reference.
fn drift_only(c: &mut GrainChunk<'_>, dt: f64, period_x: Option<f64>) {
    let half = 0.5 * dt;
    for i in 0..c.len() {
        [c.vx[i], c.vy[i]] = kicked([c.vx[i], c.vy[i]], [c.fx[i], c.fy[i]], c.inv_mass[i], half);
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
        [vx[i], vy[i]] = kicked([vx[i], vy[i]], [fx[i], fy[i]], inv_mass[i], half);
    }
}

/// A grain's velocity after a half kick of `half` = dt/2 (every loop kicking runs this).
#[inline(always)]
fn kicked([vx, vy]: [f64; 2], [fx, fy]: [f64; 2], inv_mass: f64, half: f64) -> [f64; 2] {
    [vx + half * fx * inv_mass, vy + half * fy * inv_mass]
}

/// Step 5 of a step of `dt` (the field forces, then the second half kick) and step 1 of the
/// next, of `next_dt` (its first half kick, the drift, the Verlet check, the forces zeroed), in
/// one pass over the chunk's grains instead of some nine (each field force, each kick, the
/// spins, the zeroing): each grain sees the operations of [`apply_field_forces`], [`kick`],
/// [`kick_drift`] and [`zero_forces`] in their order, so the run is the same bit for bit, and
/// its arrays are read and written once. Returns [`kick_drift`]'s answer.
#[allow(clippy::too_many_arguments)]
pub fn end_and_start(
    c: &mut GrainChunk<'_>,
    effects: &EffectSet,
    dt: f64,
    next_dt: f64,
    period_x: Option<f64>,
    reference: Option<(&[f64], &[f64])>,
    limit2: f64,
) -> bool {
    let Some(reference) = whole_reference(reference, c.len()) else {
        // No list yet: the passes one by one.
        apply_field_forces(effects, c);
        kick(c, dt);
        let moved = kick_drift(c, next_dt, period_x, None, limit2);
        zero_forces(c);
        return moved;
    };
    let gravity = effects.gravity.unwrap_or([0.0; 2]);
    let rate = effects.damping.map_or(0.0, |d| d.rate);
    let steps = (dt, next_dt);
    let (x, y, vx, vy, fx, fy) = (
        &mut *c.x, &mut *c.y, &mut *c.vx, &mut *c.vy, &mut *c.fx, &mut *c.fy,
    );
    let (m, im) = (c.mass, c.inv_mass);
    let moved = match (effects.gravity.is_some(), effects.damping.is_some()) {
        (true, true) => end_and_start_lanes::<true, true>(
            x, y, vx, vy, fx, fy, m, im, reference, gravity, rate, steps, period_x, limit2,
        ),
        (true, false) => end_and_start_lanes::<true, false>(
            x, y, vx, vy, fx, fy, m, im, reference, gravity, rate, steps, period_x, limit2,
        ),
        (false, true) => end_and_start_lanes::<false, true>(
            x, y, vx, vy, fx, fy, m, im, reference, gravity, rate, steps, period_x, limit2,
        ),
        (false, false) => end_and_start_lanes::<false, false>(
            x, y, vx, vy, fx, fy, m, im, reference, gravity, rate, steps, period_x, limit2,
        ),
    };
    // The spins (no grain without rotation: the arrays are empty).
    let angular_rate = effects.damping.map_or(0.0, |d| d.angular_rate);
    let (omega, torque, ii) = (&mut *c.omega, &mut *c.torque, c.inv_inertia);
    if angular_rate > 0.0 {
        spin_end_and_start_lanes::<true>(omega, torque, ii, angular_rate, steps);
    } else {
        spin_end_and_start_lanes::<false>(omega, torque, ii, angular_rate, steps);
    }
    moved
}

/// The translational loop of [`end_and_start`], with the weight (`GRAVITY`) and the linear drag
/// (`DRAG`) where the scene has them, on SIMD lanes as [`kick_drift_lanes`].
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq", "x86_64+avx2+fma"))]
#[allow(clippy::too_many_arguments)]
fn end_and_start_lanes<const GRAVITY: bool, const DRAG: bool>(
    x: &mut [f64],
    y: &mut [f64],
    vx: &mut [f64],
    vy: &mut [f64],
    fx: &mut [f64],
    fy: &mut [f64],
    mass: &[f64],
    inv_mass: &[f64],
    (ref_x, ref_y): (&[f64], &[f64]),
    gravity: [f64; 2],
    drag_rate: f64,
    (dt, next_dt): (f64, f64),
    period_x: Option<f64>,
    limit2: f64,
) -> bool {
    let n = x.len();
    let (y, vx, vy, fx, fy) = (
        &mut y[..n],
        &mut vx[..n],
        &mut vy[..n],
        &mut fx[..n],
        &mut fy[..n],
    );
    let (mass, inv_mass, ref_x, ref_y) = (&mass[..n], &inv_mass[..n], &ref_x[..n], &ref_y[..n]);
    let (half, next_half) = (0.5 * dt, 0.5 * next_dt);
    let l = period_x.unwrap_or(f64::INFINITY);
    let periodic = period_x.is_some();
    let mut moved = false;
    for i in 0..n {
        let mut f = [fx[i], fy[i]];
        if GRAVITY {
            f = gravity::weight_added(f, mass[i], gravity);
        }
        if DRAG {
            f = damping::drag_added(f, drag_rate, mass[i], [vx[i], vy[i]]);
        }
        let [vxi, vyi] = kicked([vx[i], vy[i]], f, inv_mass[i], half);
        let (vxi, vyi, xi, yi, beyond) = start_one(
            [vxi, vyi, x[i], y[i]],
            [f[0], f[1], inv_mass[i]],
            [ref_x[i], ref_y[i]],
            (next_half, next_dt, l, periodic, limit2),
        );
        (vx[i], vy[i], x[i], y[i]) = (vxi, vyi, xi, yi);
        (fx[i], fy[i]) = (0.0, 0.0);
        moved |= beyond;
    }
    moved
}

/// The spins' loop of [`end_and_start`]: the angular drag (`DRAG`), both half kicks, the torque
/// zeroed.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn spin_end_and_start_lanes<const DRAG: bool>(
    omega: &mut [f64],
    torque: &mut [f64],
    inv_inertia: &[f64],
    angular_rate: f64,
    (dt, next_dt): (f64, f64),
) {
    let n = omega.len();
    let (torque, inv_inertia) = (&mut torque[..n], &inv_inertia[..n]);
    let (half, next_half) = (0.5 * dt, 0.5 * next_dt);
    for i in 0..n {
        let mut t = torque[i];
        if DRAG {
            t = damping::angular_drag_added(t, angular_rate, omega[i], inv_inertia[i]);
        }
        let w = spun(omega[i], t, inv_inertia[i], half);
        omega[i] = spun(w, t, inv_inertia[i], next_half);
        torque[i] = 0.0;
    }
}

/// A grain's spin after a half kick of `half` = dt/2.
#[inline(always)]
fn spun(omega: f64, torque: f64, inv_inertia: f64, half: f64) -> f64 {
    omega + half * torque * inv_inertia
}

/// Zero the forces and torques of the chunk before a new evaluation.
pub fn zero_forces(c: &mut GrainChunk<'_>) {
    c.fx.fill(0.0);
    c.fy.fill(0.0);
    c.torque.fill(0.0);
}
