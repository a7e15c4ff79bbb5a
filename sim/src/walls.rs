//! The walls' motion: fixed rows and columns, the free piston under pressure, the stage moving to
//! prescribed positions, and the shear drive (a prescribed horizontal speed).

use crate::state::{BodyMotion, State};

/// First half of the walls' Verlet step: piston half kick and drift, stage travel, shear drift;
/// then the glued particles follow their body.
pub fn advance(state: &mut State, dt: f64, period_x: Option<f64>) {
    for b in 0..state.bodies.len() {
        let body = &mut state.bodies[b];
        let before = (body.x, body.y, body.vx, body.vy);
        match body.motion {
            BodyMotion::Fixed => {}
            BodyMotion::Piston { .. } => {
                body.vy += 0.5 * dt * body.ay;
                body.y += dt * body.vy;
            }
            BodyMotion::Stage { target_y, speed } => {
                let gap = target_y - body.y;
                let travel = speed * dt;
                if gap.abs() <= travel {
                    body.vy = gap / dt;
                    body.y = target_y;
                } else {
                    body.vy = speed * gap.signum();
                    body.y += body.vy * dt;
                }
            }
        }
        body.x += dt * body.vx;
        if let Some(l) = period_x {
            body.x = body.x.rem_euclid(l);
        }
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

/// Sum the contact forces on each wall; set the piston's acceleration
/// a = (F_contact,y − P L_x − M g) / M − η v_y, where η is the scene's velocity damping rate (the
/// piston is made of disks too; without it a heavy piston would ring on the pack for long).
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
            body.ay = (fy - pressure * width + mass * gravity_y) / mass - damping_rate * body.vy;
        }
    }
}

/// Second half kick of the pistons.
pub fn kick(state: &mut State, dt: f64) {
    for body in &mut state.bodies {
        if let BodyMotion::Piston { .. } = body.motion {
            body.vy += 0.5 * dt * body.ay;
        }
    }
}
