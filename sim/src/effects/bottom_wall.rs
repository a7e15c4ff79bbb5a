//! The bottom wall: a fixed row of glued particles along y = 0.

use serde::{Deserialize, Serialize};

use super::{Effect, Plan};
use crate::cell::{CellSpec, RowSpec};
use crate::check::Checker;
use crate::error::Result;

/// `kind = "bottom_wall"`: the fixed bottom wall of glued particles, centre line y = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BottomWall {
    /// The row's particles. Default: diameters in [1, 2], touching.
    #[serde(default)]
    pub row: RowSpec,
}

impl Effect for BottomWall {
    fn check(&self, c: &Checker<'_>, field: &str) -> Result<()> {
        self.row.check(c, field)
    }
    fn build(&self, plan: &mut Plan) {
        plan.bottom = Some(self.row);
    }
    fn wall_row(&self, cell: &CellSpec) -> Option<(RowSpec, f64)> {
        Some((self.row, cell.width))
    }
}
