//! Side walls: fixed columns of glued particles at x = 0 and x = `cell.width` (the lab's cell).

use serde::{Deserialize, Serialize};

use super::{Effect, Plan};
use crate::cell::{CellSpec, RowSpec};
use crate::check::Checker;
use crate::error::Result;

/// `kind = "side_walls"`: fixed columns of glued particles at x = 0 and x = width.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SideWalls {
    /// The columns' particles. Default: diameters in [1, 2], touching.
    #[serde(default)]
    pub row: RowSpec,
}

impl Effect for SideWalls {
    fn check(&self, c: &Checker<'_>, field: &str) -> Result<()> {
        self.row.check(c, field)
    }
    fn build(&self, plan: &mut Plan) {
        plan.sides = Some(self.row);
    }
    fn check_with(&self, plan: &Plan, c: &Checker<'_>, field: &str) -> Result<()> {
        if plan.set.periodic_x {
            return Err(c.err(field, "`side_walls` and `periodic_x` exclude each other"));
        }
        Ok(())
    }
    fn wall_row(&self, cell: &CellSpec) -> Option<(RowSpec, f64)> {
        // Two columns, one each side.
        Some((self.row, 2.0 * cell.height))
    }
}
