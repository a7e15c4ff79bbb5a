//! Gravity: a uniform acceleration on every grain (and the piston), pointing down, optionally
//! tilted, which is the same as tilting the whole cell (an incline).

use multiversion::multiversion;
use serde::{Deserialize, Serialize};

use super::{Effect, Plan};
use crate::check::Checker;
use crate::error::Result;
use crate::state::GrainChunk;

/// `kind = "gravity"`: uniform gravity, `accel` in g (1 for the paper), pointing down; `tilt_deg`
/// rotates it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gravity {
    /// Magnitude, in g.
    pub accel: f64,
    /// Tilt of the cell, degrees; gravity gains a +x component g sin(tilt). Default 0.
    #[serde(default)]
    pub tilt_deg: f64,
}

impl Effect for Gravity {
    fn check(&self, c: &Checker<'_>, field: &str) -> Result<()> {
        c.non_negative(&format!("{field}.accel"), self.accel)?;
        c.finite(&format!("{field}.tilt_deg"), self.tilt_deg)
    }
    fn build(&self, plan: &mut Plan) {
        let tilt = self.tilt_deg.to_radians();
        plan.set.gravity = Some([self.accel * tilt.sin(), -self.accel * tilt.cos()]);
    }
}

/// Stage hook (field forces): add each grain's weight m g.
pub fn add_weight(g: [f64; 2], c: &mut GrainChunk<'_>) {
    add_weight_lanes(g, c.fx, c.fy, c.mass);
}

/// The loop of [`add_weight`], its arrays separate arguments so that it runs on SIMD lanes.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn add_weight_lanes([gx, gy]: [f64; 2], fx: &mut [f64], fy: &mut [f64], mass: &[f64]) {
    for ((fx, fy), m) in fx.iter_mut().zip(fy.iter_mut()).zip(mass) {
        [*fx, *fy] = weight_added([*fx, *fy], *m, [gx, gy]);
    }
}

/// A grain's force with its weight m g added (every loop adding weights runs this).
#[inline(always)]
pub(crate) fn weight_added([fx, fy]: [f64; 2], m: f64, [gx, gy]: [f64; 2]) -> [f64; 2] {
    [fx + m * gx, fy + m * gy]
}
