//! The piston: the top wall as a rigid row of glued particles, free vertically, pushed down by a
//! pressure (the paper's boundary). Its vertical motion is its own velocity Verlet step.

use serde::{Deserialize, Serialize};

use super::{Effect, Plan, TopWall};
use crate::cell::{CellSpec, RowSpec};
use crate::check::Checker;
use crate::error::Result;
use crate::state::{Body, BodyMotion};

/// `kind = "piston"`: the top wall as a rigid piston of glued particles: free vertically, mass
/// `mass`, pushed down by `pressure` × width.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Piston {
    /// Mass M, in m (the paper: 100).
    pub mass: f64,
    /// Applied pressure P, force per length in m g / d.
    pub pressure: f64,
    /// The row's particles.
    #[serde(default)]
    pub row: RowSpec,
}

impl Effect for Piston {
    fn check(&self, c: &Checker<'_>, field: &str) -> Result<()> {
        c.positive(&format!("{field}.mass"), self.mass)?;
        c.non_negative(&format!("{field}.pressure"), self.pressure)?;
        self.row.check(c, field)
    }
    fn build(&self, plan: &mut Plan) {
        plan.top = Some(TopWall {
            row: self.row,
            motion: BodyMotion::Piston {
                mass: self.mass,
                pressure: self.pressure,
            },
        });
    }
    fn wall_row(&self, cell: &CellSpec) -> Option<(RowSpec, f64)> {
        Some((self.row, cell.width))
    }
    fn is_top_wall(&self) -> bool {
        true
    }
}

/// Stage hook (walls move): the first half kick and the drift of the piston.
pub fn kick_drift(body: &mut Body, dt: f64) {
    body.vy += 0.5 * dt * body.ay;
    body.y += dt * body.vy;
}

/// Stage hook (wall loads): the piston's acceleration under its contact load `contact_fy`,
/// a = (F_contact,y − P L_x − M g) / M − η v_y, where η is the scene's velocity damping rate (the
/// piston is made of disks too; without it a heavy piston would ring on the pack for long).
pub fn acceleration(
    body: &Body,
    mass: f64,
    pressure: f64,
    contact_fy: f64,
    width: f64,
    gravity_y: f64,
    damping_rate: f64,
) -> f64 {
    (contact_fy - pressure * width + mass * gravity_y) / mass - damping_rate * body.vy
}

/// Stage hook (after the forces): the second half kick of the piston.
pub fn kick(body: &mut Body, dt: f64) {
    body.vy += 0.5 * dt * body.ay;
}
