//! The scene between its check and its state: each grain and each wall as planned (positions,
//! masses, motions), which the checks ([`super::validate`]), the timestep ([`super::dt`]) and
//! the build ([`super::build`]) all read.

use super::placement::Placed;
use crate::state::{BodyMotion, WallRole};

/// A wall before it becomes a body.
pub(crate) struct WallPlan {
    /// Which wall.
    pub role: WallRole,
    /// How it moves.
    pub motion: BodyMotion,
    /// Its reference point.
    pub origin: [f64; 2],
    /// Its shear speed.
    pub vx: f64,
    /// Its particles, relative to the reference point.
    pub particles: Vec<Placed>,
}

/// Every wall particle, in cell coordinates.
pub(crate) fn wall_disks(walls: &[WallPlan]) -> Vec<Placed> {
    walls
        .iter()
        .flat_map(|w| {
            w.particles.iter().map(move |p| Placed {
                x: p.x + w.origin[0],
                y: p.y + w.origin[1],
                radius: p.radius,
            })
        })
        .collect()
}

/// A grain before it becomes state.
pub(crate) struct GrainPlan {
    /// Position and radius.
    pub placed: Placed,
    /// Mass.
    pub mass: f64,
    /// Initial (v_x, v_y, ω).
    pub velocity: [f64; 3],
}
