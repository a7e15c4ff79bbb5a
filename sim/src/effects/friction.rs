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
/// prefactor m_eff γ_t′ = `damp_t` and normal force F_n = √(Δ R_eff) `fn_per_sq` (the normal
/// law's bracket, `ContactLaw::normal_force_per_sqrt`); the spring integrates v_t dt.
///
/// Mindlin: F_t = −√(Δ R_eff)(k_t′ ξ + m_eff γ_t′ v_t). Coulomb slip: where |F_t| > μ F_n the
/// force is μ F_n and the spring is reset to give exactly that, ξ = −(±μ F_n / √(Δ R_eff) +
/// m_eff γ_t′ v_t) / k_t′: √(Δ R_eff) cancels, so the reset multiplies by the law's constant
/// 1 / k_t′ (hoisted out of the loop) where dividing by √(Δ R_eff) k_t′ cost a division per
/// contact, the lanes loop's most expensive instruction after the square roots.
#[inline(always)]
pub fn tangential_force(
    law: &ContactLaw,
    spring: &mut f64,
    vt: f64,
    dt: f64,
    sq: f64,
    damp_t: f64,
    fn_per_sq: f64,
) -> f64 {
    let mut xi_t = *spring + vt * dt;
    let kt = law.kt * sq;
    let gt = damp_t * sq;
    let mut ft = -(kt * xi_t + gt * vt);
    // μ F_n, with F_n the product the normal force takes (the same bits).
    let limit = law.mu * (sq * fn_per_sq);
    if ft.abs() > limit {
        ft = limit.copysign(ft);
        // 1 / k_t′, or 0 for a law without a tangential spring (the spring is then 0): a
        // constant, so the lanes loop takes no select per contact for it.
        let inv_kt = if law.kt > 0.0 { 1.0 / law.kt } else { 0.0 };
        xi_t = -((law.mu * fn_per_sq).copysign(ft) + damp_t * vt) * inv_kt;
    }
    *spring = xi_t;
    ft
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// On slip the force is ±μ F_n and the reset spring, put back into Mindlin's law, gives
    /// that force again: the reset divides by k_t′ alone (√(Δ R_eff) cancels), and this checks
    /// the cancellation. 10 000 random contacts of the paper's law, overlaps 10⁻⁶–10⁻² d,
    /// velocities and springs up to ±1 (most slip). The tolerance, 10⁻¹³ of the terms' size
    /// |k_t ξ| + |g_t v_t|, allows a few roundings of each (≈ 10⁻¹⁶ apiece) and nothing more.
    #[test]
    fn a_slipping_contacts_reset_spring_gives_the_coulomb_force() {
        let law = ContactLaw {
            kn: 2e5,
            kt: 2.0 * 2e5 / 7.0,
            gamma_n: 50.0,
            gamma_t: 50.0,
            mu: 0.5,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut slipped = 0;
        for _ in 0..10_000 {
            let overlap = 10f64.powf(rng.gen_range(-6.0..-2.0));
            let (reff, damp_t, damp_n) = (0.3, 0.5 * 50.0, 0.5 * 50.0);
            let sq = (overlap * reff).sqrt();
            let vn: f64 = rng.gen_range(-1.0..1.0);
            let fn_per_sq = law.normal_force_per_sqrt(overlap, damp_n, vn);
            let fn_mag = sq * fn_per_sq;
            let (vt, dt) = (rng.gen_range(-1.0..1.0), 1e-4);
            let mut spring = rng.gen_range(-1.0..1.0) * overlap;
            let trial = spring + vt * dt;
            let ft = tangential_force(&law, &mut spring, vt, dt, sq, damp_t, fn_per_sq);
            let (kt, gt) = (law.kt * sq, damp_t * sq);
            assert!(ft.abs() <= law.mu * fn_mag, "|F_t| {ft} above μ F_n");
            if (-(kt * trial + gt * vt)).abs() <= law.mu * fn_mag {
                assert_eq!(spring, trial, "a sticking contact's spring is its trial");
                continue;
            }
            slipped += 1;
            assert_eq!(
                ft.abs(),
                law.mu * fn_mag,
                "a slipping contact carries μ F_n"
            );
            let again = -(kt * spring + gt * vt);
            let size = (kt * spring).abs() + (gt * vt).abs();
            assert!(
                (again - ft).abs() <= 1e-13 * size,
                "the reset spring gives {again}, not {ft} (terms {size})"
            );
        }
        assert!(slipped > 1000, "only {slipped} contacts slipped");
    }
}
