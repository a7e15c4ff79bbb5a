//! Periodic x: the cell wraps at x = 0 and x = `cell.width` (positions wrap in the drift, the
//! contact loop takes the nearest image).

use serde::{Deserialize, Serialize};

use super::{Effect, Plan};

/// `kind = "periodic_x"`: periodic boundary in x with period `cell.width`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeriodicX {}

impl Effect for PeriodicX {
    fn build(&self, plan: &mut Plan) {
        plan.set.periodic_x = true;
    }
}
