//! The shear drive: a prescribed horizontal speed of the top or bottom wall.

use serde::{Deserialize, Serialize};

use super::{Effect, Plan};
use crate::check::Checker;
use crate::error::Result;
use crate::state::Body;

/// Which wall a shear drive moves.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum WallSide {
    /// The top wall (piston, stage or lid).
    Top,
    /// The bottom wall.
    Bottom,
}

/// `kind = "shear"`: a prescribed horizontal speed of one wall (the shear drive).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shear {
    /// Which wall moves.
    pub wall: WallSide,
    /// Its speed, in √(dg).
    pub velocity: f64,
}

impl Effect for Shear {
    fn check(&self, c: &Checker<'_>, field: &str) -> Result<()> {
        c.finite(&format!("{field}.velocity"), self.velocity)
    }
    fn build(&self, plan: &mut Plan) {
        plan.shear.push((self.wall, self.velocity));
    }
    fn check_with(&self, plan: &Plan, c: &Checker<'_>, field: &str) -> Result<()> {
        let exists = match self.wall {
            WallSide::Top => plan.top.is_some(),
            WallSide::Bottom => plan.bottom.is_some(),
        };
        if exists {
            return Ok(());
        }
        Err(c.err(
            format!("{field}.wall"),
            format!(
                "shear drives the {:?} wall, but the scene has none",
                self.wall
            ),
        ))
    }
}

/// Stage hook (walls move): drift the wall's reference point at its horizontal speed (the shear
/// drive's, or what a protocol set), wrapped into [0, L) when periodic.
pub fn drift(body: &mut Body, dt: f64, period_x: Option<f64>) {
    body.x += dt * body.vx;
    if let Some(l) = period_x {
        body.x = body.x.rem_euclid(l);
    }
}
