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
}
