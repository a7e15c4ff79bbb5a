//! The contact law of the paper (Section III.A; Silbert et al. 2001), in the form LAMMPS's
//! `gran/hertz/history` evaluates it, with the differences stated.
//!
//! For a pair i, j with radii R_i, R_j, centre distance r and overlap Δ = R_i + R_j − r > 0:
//! - R_eff = R_i R_j / (R_i + R_j) and m_eff = m_i m_j / (m_i + m_j); a glued wall particle has
//!   infinite mass, so m_eff is the grain's mass there. With unit masses m_eff = ½, which is the
//!   paper's γ/2.
//! - Normal: F_n = √(Δ R_eff) (k_n′ Δ − m_eff γ_n′ v_n), with v_n = (v_i − v_j)·n. The magnitude
//!   is clamped at 0: the damping term never makes the normal force attractive while the disks
//!   separate (LAMMPS's `gran/hertz/history` does not clamp; we do, because a cohesive contact is
//!   not in the paper's model).
//! - Tangential: the relative velocity of the contact point,
//!   v_t = (v_i − v_j) − v_n n − (R_i ω_i + R_j ω_j) ẑ × n. This is the exact rigid-body velocity
//!   of the contact point (as in LAMMPS); the paper's ½(ω_i + ω_j) × r_ij is the same for equal
//!   radii. The spring t starts at 0 when the contact forms and integrates dt/dt = v_t. It is kept in
//!   the current tangent plane by rigid rotation, as the paper says: in 2D the tangent plane is the
//!   line t̂ = ẑ × n, so the engine stores the scalar ξ = t·t̂, which rotates with the contact and
//!   keeps its length exactly (LAMMPS projects the vector onto the new plane without restoring its
//!   length, which shortens it by a factor cos θ per step, θ the rotation of n in that step).
//!   F_t = −√(Δ R_eff) (k_t′ t + m_eff γ_t′ v_t): the damping uses v_t of the contact point.
//! - Coulomb: if |F_t| > μ F_n, F_t is scaled to μ F_n and the spring is reset so that spring plus
//!   damping give exactly that force (LAMMPS's convention; the paper keeps |F_t| = μ F_n, which is
//!   the same force), so further slip may change its direction.
//! - Torques: τ_i = −R_i n × F_t and τ_j = −R_j n × F_t (arm to the contact point, radius R).

use serde::{Deserialize, Serialize};

/// Constants of the contact law (dimensionless). See the module doc for the equations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactLaw {
    /// k_n′. The paper: 2×10⁵.
    pub kn: f64,
    /// k_t′. The paper: 2 k_n′ / 7.
    pub kt: f64,
    /// γ_n′. The paper: 50.
    pub gamma_n: f64,
    /// γ_t′. The paper: 50.
    pub gamma_t: f64,
    /// Friction coefficient μ; 0 when friction is off.
    pub mu: f64,
}

impl ContactLaw {
    /// The normal force magnitude over √(Δ R_eff), never negative: k_n′ Δ − m_eff γ_n′ v_n for
    /// overlap `overlap`, damping prefactor m_eff γ_n′ = `damp_n` and normal velocity `vn`
    /// (positive when separating). F_n is √(Δ R_eff) times it (the same bits as clamping the
    /// product, since √(Δ R_eff) ≥ 0); the Coulomb slip takes it as it is, so that its spring
    /// reset needs no division by √(Δ R_eff).
    #[inline(always)]
    pub(crate) fn normal_force_per_sqrt(&self, overlap: f64, damp_n: f64, vn: f64) -> f64 {
        let f = self.kn * overlap - damp_n * vn;
        // Written as a comparison (not f64::max, which also handles NaN) to keep it one instruction.
        if f > 0.0 {
            f
        } else {
            0.0
        }
    }

    /// The tangential force (the contact loop calls it only with friction on) along t̂ of a contact
    /// whose spring is `spring`, tangential contact-point velocity `vt`, √(Δ R_eff) = `sq`, damping
    /// prefactor m_eff γ_t′ = `damp_t` and normal force F_n = √(Δ R_eff) `fn_per_sq` (the normal
    /// law's bracket, [`ContactLaw::normal_force_per_sqrt`]); the spring integrates v_t dt.
    ///
    /// Mindlin: F_t = −√(Δ R_eff)(k_t′ ξ + m_eff γ_t′ v_t). Coulomb slip: where |F_t| > μ F_n the
    /// force is μ F_n and the spring is reset to give exactly that, ξ = −(±μ F_n / √(Δ R_eff) +
    /// m_eff γ_t′ v_t) / k_t′: √(Δ R_eff) cancels, so the reset multiplies by the law's constant
    /// 1 / k_t′ (hoisted out of the loop) where dividing by √(Δ R_eff) k_t′ cost a division per
    /// contact, the lanes loop's most expensive instruction after the square roots.
    #[inline(always)]
    pub fn tangential_force(
        &self,
        spring: &mut f64,
        vt: f64,
        dt: f64,
        sq: f64,
        damp_t: f64,
        fn_per_sq: f64,
    ) -> f64 {
        let mut xi_t = *spring + vt * dt;
        let kt = self.kt * sq;
        let gt = damp_t * sq;
        let mut ft = -(kt * xi_t + gt * vt);
        // μ F_n, with F_n the product the normal force takes (the same bits).
        let limit = self.mu * (sq * fn_per_sq);
        if ft.abs() > limit {
            ft = limit.copysign(ft);
            // 1 / k_t′, or 0 for a law without a tangential spring (the spring is then 0): a
            // constant, so the lanes loop takes no select per contact for it.
            let inv_kt = if self.kt > 0.0 { 1.0 / self.kt } else { 0.0 };
            xi_t = -((self.mu * fn_per_sq).copysign(ft) + damp_t * vt) * inv_kt;
        }
        *spring = xi_t;
        ft
    }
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
            let ft = law.tangential_force(&mut spring, vt, dt, sq, damp_t, fn_per_sq);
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
