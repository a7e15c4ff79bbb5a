//! The simulated state as struct-of-arrays: grains first (indices `0..n_grains`), then the glued
//! particles of the walls. Rotation arrays are empty unless the scene has `rotation`.

use serde::{Deserialize, Serialize};
use std::ops::Range;

mod chunk;
pub(crate) use chunk::take;
pub use chunk::{GrainChunk, PerWorker, INLINE_WORKERS};

/// Index of a wall body in [`State::bodies`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct BodyHandle(pub u16);

/// All disks, as struct-of-arrays.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Particles {
    /// Number of mobile grains; wall particles follow them.
    pub n_grains: usize,
    /// Centre x (wrapped into [0, L_x) when periodic).
    pub x: Vec<f64>,
    /// Centre y.
    pub y: Vec<f64>,
    /// Velocity x.
    pub vx: Vec<f64>,
    /// Velocity y.
    pub vy: Vec<f64>,
    /// Force x of the last force evaluation.
    pub fx: Vec<f64>,
    /// Force y of the last force evaluation.
    pub fy: Vec<f64>,
    /// Angular velocity (counter-clockwise positive); empty without rotation.
    pub omega: Vec<f64>,
    /// Torque of the last force evaluation; empty without rotation.
    pub torque: Vec<f64>,
    /// Radius.
    pub radius: Vec<f64>,
    /// Mass of grains; for wall particles the mass is irrelevant (they move with their body).
    pub mass: Vec<f64>,
    /// 1 / mass; 0 for wall particles, so that a grain–wall contact's reduced mass is the grain's.
    pub inv_mass: Vec<f64>,
    /// 1 / (½ m r²), the disc's inverse moment of inertia; empty without rotation.
    pub inv_inertia: Vec<f64>,
    /// For wall particle `n_grains + k`: the body it is glued to.
    pub wall_body: Vec<BodyHandle>,
    /// For wall particle `n_grains + k`: position relative to its body's reference point.
    pub wall_offset: Vec<[f64; 2]>,
}

impl Particles {
    /// Total number of disks, grains and wall particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }
    /// True when there are no disks at all.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    /// Indices of the mobile grains.
    pub fn grains(&self) -> Range<usize> {
        0..self.n_grains
    }
    /// The largest overlap a run accepts: half the smallest radius of any disk (beyond it the
    /// engine stops with `ExcessiveOverlap`; it also bounds the force, and so dt, under load).
    pub(crate) fn largest_accepted_overlap(&self) -> f64 {
        0.5 * self.radius.iter().copied().fold(f64::INFINITY, f64::min)
    }
}

/// How a wall moves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum BodyMotion {
    /// Never moves vertically (bottom wall, side walls, lid).
    Fixed,
    /// Free vertically with mass `mass`, pushed down by `pressure` × L_x (force per length).
    Piston {
        /// Mass M.
        mass: f64,
        /// Applied pressure P, m g / d.
        pressure: f64,
    },
    /// Moves at `speed` towards `target_y`, then holds (the lab's stage).
    Stage {
        /// Target centre-line position.
        target_y: f64,
        /// Travel speed.
        speed: f64,
    },
}

/// Which wall a body is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum WallRole {
    /// The bottom row, y = 0.
    Bottom,
    /// The top row: piston, stage or lid.
    Top,
    /// The column at x = 0.
    Left,
    /// The column at x = L_x.
    Right,
}

/// A rigid wall of glued particles.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Body {
    /// Which wall.
    pub role: WallRole,
    /// How it moves.
    pub motion: BodyMotion,
    /// Reference point x: moves with the shear drive (wrapped into [0, L_x) when periodic).
    pub x: f64,
    /// Reference point y (the centre line of a row).
    pub y: f64,
    /// Velocity x (prescribed: the shear drive).
    pub vx: f64,
    /// Velocity y.
    pub vy: f64,
    /// Acceleration y at the last force evaluation (pistons).
    pub ay: f64,
    /// Contact force the grains exert on the wall, x.
    pub contact_fx: f64,
    /// Contact force the grains exert on the wall, y.
    pub contact_fy: f64,
    /// Its particles' indices in [`Particles`].
    pub particles: Range<usize>,
    /// Mean radius of its particles (for the free height between walls).
    pub mean_radius: f64,
}

/// Everything that evolves: particles, walls, time.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct State {
    /// The disks.
    pub particles: Particles,
    /// The walls.
    pub bodies: Vec<Body>,
    /// Simulation time.
    pub time: f64,
    /// Steps taken.
    pub step: u64,
}

impl State {
    /// The first body with `role`.
    pub fn body(&self, role: WallRole) -> Option<&Body> {
        self.bodies.iter().find(|b| b.role == role)
    }
    /// The first body with `role`, mutably.
    pub(crate) fn body_mut(&mut self, role: WallRole) -> Option<&mut Body> {
        self.bodies.iter_mut().find(|b| b.role == role)
    }
}
