//! Rotation: the grains' spins, torques and moments of inertia, which exist only in a scene with
//! rotation (the arrays are empty otherwise).

use serde::{Deserialize, Serialize};

use super::{Effect, Plan};
use crate::check::Checker;
use crate::error::Result;

/// `kind = "rotation"`: disk rotation (angular velocity and torques). Needs friction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rotation {}

impl Effect for Rotation {
    fn build(&self, plan: &mut Plan) {
        plan.set.rotation = true;
    }
    fn check_with(&self, plan: &Plan, c: &Checker<'_>, field: &str) -> Result<()> {
        if plan.set.friction {
            return Ok(());
        }
        Err(c.err(
            field,
            "`rotation` needs `friction` with coefficient > 0: without tangential forces no torque acts",
        ))
    }
}

/// The inverse moment of inertia of a disc of mass `mass` and radius `radius`, 1 / (½ m r²).
pub fn inverse_inertia(mass: f64, radius: f64) -> f64 {
    2.0 / (mass * radius * radius)
}
