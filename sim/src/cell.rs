//! The cell's geometry as a scene declares it: its size ([`CellSpec`]) and the rows of glued
//! particles its walls are made of ([`RowSpec`]). The scene's file and the effects that make
//! walls both read these, so they sit below both.

use serde::{Deserialize, Serialize};

use crate::check::Checker;
use crate::error::Result;

/// The cell: x ∈ [0, width), y from the bottom wall's centre line (y = 0) to `height`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellSpec {
    /// Horizontal extent L_x, in d (periodic length, or distance between side walls).
    pub width: f64,
    /// Height of the region grains are placed in, and the top wall's initial centre line, in d.
    pub height: f64,
}

/// A row of glued particles (a wall): diameters uniform in [diameter_min, diameter_max], centres on
/// a line, neighbours `spacing` × the touching distance apart (1 = touching, < 1 overlapping and
/// smoother).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RowSpec {
    /// Smallest wall-particle diameter, in d. Default 1 (the paper).
    #[serde(default = "one")]
    pub diameter_min: f64,
    /// Largest wall-particle diameter, in d. Default 2 (the paper).
    #[serde(default = "two")]
    pub diameter_max: f64,
    /// Centre spacing as a fraction of the touching distance. Default 1.
    #[serde(default = "one")]
    pub spacing: f64,
}

fn one() -> f64 {
    1.0
}

fn two() -> f64 {
    2.0
}

impl Default for RowSpec {
    fn default() -> Self {
        RowSpec {
            diameter_min: 1.0,
            diameter_max: 2.0,
            spacing: 1.0,
        }
    }
}

impl RowSpec {
    /// A row of glued particles: positive diameters in order, a spacing in (0, 1].
    pub(crate) fn check(&self, c: &Checker<'_>, field: &str) -> Result<()> {
        c.positive(&format!("{field}.self.diameter_min"), self.diameter_min)?;
        c.positive(&format!("{field}.self.diameter_max"), self.diameter_max)?;
        if self.diameter_max < self.diameter_min {
            return Err(c.err(
                format!("{field}.self.diameter_max"),
                format!(
                    "expected ≥ diameter_min = {}, got {}",
                    self.diameter_min, self.diameter_max
                ),
            ));
        }
        if !(self.spacing > 0.0 && self.spacing <= 1.0) {
            return Err(c.err(
                format!("{field}.self.spacing"),
                format!(
                    "expected a fraction of the touching distance in (0, 1], got {}",
                    self.spacing
                ),
            ));
        }
        Ok(())
    }
}
