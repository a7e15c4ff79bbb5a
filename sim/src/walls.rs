//! The walls as rigid bodies of glued particles: each step moves every body by its motion (the
//! piston's, stage's and shear drive's hooks in `effects/`), puts its particles after it, and
//! sums the grains' forces on it.

use crate::effects::{piston, shear, stage};
use crate::state::{BodyMotion, State};

/// First half of the walls' Verlet step: piston half kick and drift, stage travel, shear drift;
/// then the glued particles follow their body.
pub fn advance(state: &mut State, dt: f64, period_x: Option<f64>) {
    for b in 0..state.bodies.len() {
        let body = &mut state.bodies[b];
        let before = (body.x, body.y, body.vx, body.vy);
        match body.motion {
            BodyMotion::Fixed => {}
            BodyMotion::Piston { .. } => piston::kick_drift(body, dt),
            BodyMotion::Stage { target_y, speed } => stage::travel(body, target_y, speed, dt),
        }
        shear::drift(body, dt, period_x);
        // A wall at rest (the bottom, the side walls, a lid, a stage holding) keeps its particles.
        if (body.x, body.y, body.vx, body.vy) != before {
            place_body(state, b, period_x);
        }
    }
}

/// Put every glued particle at its body's position plus its offset, with its body's velocity.
pub fn place_wall_particles(state: &mut State, period_x: Option<f64>) {
    for b in 0..state.bodies.len() {
        place_body(state, b, period_x);
    }
}

/// Place the glued particles of body `b`.
fn place_body(state: &mut State, b: usize, period_x: Option<f64>) {
    let p = &mut state.particles;
    let body = &state.bodies[b];
    for k in body.particles.clone() {
        let [ox, oy] = p.wall_offset[k - p.n_grains];
        let mut x = body.x + ox;
        if let Some(l) = period_x {
            // Offsets lie in [0, L) and the body's x too, so one shift wraps.
            if x >= l {
                x -= l;
            }
            if x >= l || x < 0.0 {
                x = x.rem_euclid(l);
            }
        }
        p.x[k] = x;
        p.y[k] = body.y + oy;
        p.vx[k] = body.vx;
        p.vy[k] = body.vy;
    }
}

/// Sum the contact forces on each wall; set the piston's acceleration ([`piston::acceleration`]).
pub fn collect_forces(state: &mut State, width: f64, gravity_y: f64, damping_rate: f64) {
    let p = &state.particles;
    for body in &mut state.bodies {
        let (mut fx, mut fy) = (0.0, 0.0);
        for k in body.particles.clone() {
            fx += p.fx[k];
            fy += p.fy[k];
        }
        body.contact_fx = fx;
        body.contact_fy = fy;
        if let BodyMotion::Piston { mass, pressure } = body.motion {
            body.ay =
                piston::acceleration(body, mass, pressure, fy, width, gravity_y, damping_rate);
        }
    }
}

/// Second half kick of the pistons.
pub fn kick(state: &mut State, dt: f64) {
    for body in &mut state.bodies {
        if let BodyMotion::Piston { .. } = body.motion {
            piston::kick(body, dt);
        }
    }
}
