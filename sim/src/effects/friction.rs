//! Friction: Coulomb friction with Mindlin tangential springs, whose history (one spring a
//! neighbour-list entry) lives only in a scene that has friction with μ > 0.

use serde::{Deserialize, Serialize};

use super::{Effect, Plan};
use crate::contact::ContactLaw;
use crate::error::Result;
use crate::scene::check::Checker;

/// `kind = "friction"`: Coulomb friction with Mindlin tangential springs (history from first
/// contact).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// μ. 0 switches friction off (no tangential history is stored).
    pub coefficient: f64,
}

impl Effect for Friction {
    fn check(&self, c: &Checker<'_>, field: &str) -> Result<()> {
        c.non_negative(&format!("{field}.coefficient"), self.coefficient)
    }
    fn build(&self, plan: &mut Plan) {
        plan.mu = self.coefficient;
        plan.set.friction = self.coefficient > 0.0;
    }
}

/// Stage hook (the contact loop, with friction only): the tangential force along t̂ of a contact
/// whose spring is `spring`, tangential contact-point velocity `vt`, √(Δ R_eff) = `sq`, damping
/// prefactor m_eff γ_t′ = `damp_t` and normal force `fn_mag`; the spring integrates v_t dt.
///
/// Mindlin: F_t = −√(Δ R_eff)(k_t′ ξ + m_eff γ_t′ v_t). Coulomb slip: where |F_t| > μ F_n the
/// force is μ F_n and the spring is reset to give exactly that.
#[inline(always)]
pub fn tangential_force(
    law: &ContactLaw,
    spring: &mut f64,
    vt: f64,
    dt: f64,
    sq: f64,
    damp_t: f64,
    fn_mag: f64,
) -> f64 {
    let mut xi_t = *spring + vt * dt;
    let kt = law.kt * sq;
    let gt = damp_t * sq;
    let mut ft = -(kt * xi_t + gt * vt);
    let limit = law.mu * fn_mag;
    if ft.abs() > limit {
        ft = limit.copysign(ft);
        xi_t = if kt > 0.0 { -(ft + gt * vt) / kt } else { 0.0 };
    }
    *spring = xi_t;
    ft
}
