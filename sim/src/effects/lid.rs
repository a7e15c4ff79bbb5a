//! The lid: the top wall as a fixed row of glued particles at `cell.height`.

use serde::{Deserialize, Serialize};

use super::{Effect, Plan, TopWall};
use crate::cell::{CellSpec, RowSpec};
use crate::check::Checker;
use crate::error::Result;
use crate::state::BodyMotion;

/// `kind = "lid"`: the top wall as a fixed lid of glued particles at `cell.height`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lid {
    /// The row's particles.
    #[serde(default)]
    pub row: RowSpec,
}

impl Effect for Lid {
    fn check(&self, c: &Checker<'_>, field: &str) -> Result<()> {
        self.row.check(c, field)
    }
    fn build(&self, plan: &mut Plan) {
        plan.top = Some(TopWall {
            row: self.row,
            motion: BodyMotion::Fixed,
        });
    }
    fn wall_row(&self, cell: &CellSpec) -> Option<(RowSpec, f64)> {
        Some((self.row, cell.width))
    }
    fn is_top_wall(&self) -> bool {
        true
    }
}
