//! Velocity damping, the paper's equilibration aid: a drag proportional to each grain's velocity
//! (and spin), and the same rate on the piston's vertical motion.

use multiversion::multiversion;
use serde::{Deserialize, Serialize};

use super::{Effect, Plan};
use crate::check::Checker;
use crate::error::Result;
use crate::state::GrainChunk;

/// `kind = "damping"`: linear velocity damping, a = −rate·v (and dω/dt = −angular_rate·ω).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Damping {
    /// Rate, in √(g/d).
    pub rate: f64,
    /// Rate for the angular velocity. Default: `rate`.
    #[serde(default)]
    pub angular_rate: Option<f64>,
}

/// The damping rates in force while the engine runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DampingRates {
    /// a = −rate · v.
    pub rate: f64,
    /// dω/dt = −angular_rate · ω.
    pub angular_rate: f64,
}

impl Effect for Damping {
    fn check(&self, c: &Checker<'_>, field: &str) -> Result<()> {
        c.non_negative(&format!("{field}.rate"), self.rate)?;
        c.non_negative(&format!("{field}.angular_rate"), self.angular_rate())
    }
    fn build(&self, plan: &mut Plan) {
        plan.set.damping = Some(DampingRates {
            rate: self.rate,
            angular_rate: self.angular_rate(),
        });
    }
}

impl Damping {
    /// The angular rate, `rate` unless given.
    pub(crate) fn angular_rate(&self) -> f64 {
        self.angular_rate.unwrap_or(self.rate)
    }
}

/// Stage hook (field forces): the drag −rate m v on each grain, and −angular_rate ω I on its spin.
pub fn add_drag(d: &DampingRates, c: &mut GrainChunk<'_>) {
    add_linear_drag(d.rate, c.fx, c.fy, c.mass, c.vx, c.vy);
    if d.angular_rate > 0.0 {
        for ((t, w), ii) in c.torque.iter_mut().zip(c.omega.iter()).zip(c.inv_inertia) {
            *t = angular_drag_added(*t, d.angular_rate, *w, *ii);
        }
    }
}

/// The translational part of [`add_drag`], its arrays separate arguments so that the compiler
/// knows they do not alias and runs it on SIMD lanes.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn add_linear_drag(
    rate: f64,
    fx: &mut [f64],
    fy: &mut [f64],
    mass: &[f64],
    vx: &[f64],
    vy: &[f64],
) {
    let n = fx.len();
    let (fy, mass, vx, vy) = (&mut fy[..n], &mass[..n], &vx[..n], &vy[..n]);
    for i in 0..n {
        [fx[i], fy[i]] = drag_added([fx[i], fy[i]], rate, mass[i], [vx[i], vy[i]]);
    }
}

/// A grain's force with the drag −rate m v added (every loop adding drag runs this).
#[inline(always)]
pub(crate) fn drag_added([fx, fy]: [f64; 2], rate: f64, m: f64, [vx, vy]: [f64; 2]) -> [f64; 2] {
    [fx - rate * m * vx, fy - rate * m * vy]
}

/// A grain's torque with the angular drag −angular_rate ω I added (`inv_inertia` = 1/I).
#[inline(always)]
pub(crate) fn angular_drag_added(
    torque: f64,
    angular_rate: f64,
    omega: f64,
    inv_inertia: f64,
) -> f64 {
    torque - angular_rate * omega / inv_inertia
}
