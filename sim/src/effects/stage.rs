//! The stage: the top wall as a row of glued particles that travels at a set speed to the
//! positions a protocol prescribes (the lab's compression boundary).

use serde::{Deserialize, Serialize};

use super::{Effect, Plan, TopWall};
use crate::cell::{CellSpec, RowSpec};
use crate::check::Checker;
use crate::error::Result;
use crate::state::{Body, BodyMotion};

/// `kind = "stage"`: the top wall as a stage that moves at `speed` to prescribed positions.
/// Starts at `cell.height` at rest.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stage {
    /// Travel speed, in √(dg).
    pub speed: f64,
    /// The row's particles.
    #[serde(default)]
    pub row: RowSpec,
}

impl Effect for Stage {
    fn check(&self, c: &Checker<'_>, field: &str) -> Result<()> {
        c.positive(&format!("{field}.speed"), self.speed)?;
        self.row.check(c, field)
    }
    fn build(&self, plan: &mut Plan) {
        plan.top = Some(TopWall {
            row: self.row,
            motion: BodyMotion::Stage {
                target_y: plan.cell.height,
                speed: self.speed,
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

/// Stage hook (walls move): travel at `speed` towards `target_y`, landing on it exactly.
pub fn travel(body: &mut Body, target_y: f64, speed: f64, dt: f64) {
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
