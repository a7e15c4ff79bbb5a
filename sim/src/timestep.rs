//! The timestep: its default, and the bound beyond which a scene is refused.
//!
//! A Hertz contact F = K Δ^{3/2} with K = k_n′ √R_eff, loaded by a force F, sits at
//! Δ(F) = (F/K)^{2/3} with stiffness k(F) = dF/dΔ = 1.5 K Δ^{1/2}. Its angular frequency is
//! ω = √(k/m_eff) and its *collision time* t_c(F) = π/ω (the half period at that load).
//!
//! - Default: dt = `dt_fraction` × t_c(F_max) (fraction 1/50 unless the scene says otherwise),
//!   for the stiffest pair kind of the scene, where F_max is the largest expected contact force.
//! - Stable bound: velocity Verlet on a damped oscillator is stable for
//!   dt < (2/ω)(√(1+ζ²) − ζ), ζ the damping ratio. The bound is taken over the normal and the
//!   tangential spring (whose effective mass is m_eff/3 with rotation) of every pair kind, at F_max.
//!   An explicit dt beyond it is refused.
//! - F_max, unless the scene gives `max_expected_force`, is the largest of: a static estimate,
//!   3 d_max (P + W/L_x) + m_max g (force chains carry up to about three times the mean force
//!   d·P on a disk); the peak Hertz force of the fastest expected impact,
//!   Δ_max = (5 m_eff v² / 4K)^{2/5}, F = K Δ_max^{3/2}, with v the two fastest initial grains
//!   head-on (or the fastest against a moving wall) plus the free-fall speed √(2 g H); and the
//!   force of the largest initial overlap (at least that of an overlap of 1e-4 of the radius, so
//!   that a scene at rest without gravity still has a finite timestep).
//! - With `[integration.dt_from_load]` ([`LoadTimestep`], off by default) the same formulas are
//!   re-evaluated while the run goes on ([`crate::World::retime`]), at the force the load implies
//!   now instead of F_max, so that steps at low pressure are longer; dt is then capped at the
//!   stable bound of that force.

use serde::{Deserialize, Serialize};

use crate::contact::ContactLaw;

/// A kind of contact in the scene: reduced radius and reduced mass.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairKind {
    /// R_eff.
    pub reff: f64,
    /// m_eff.
    pub meff: f64,
    /// The smaller radius of the two (for overlap limits).
    pub r_min: f64,
    /// A grain against a wall particle (else two grains).
    pub with_wall: bool,
}

/// How the timestep was chosen, for logs and error messages.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimestepInfo {
    /// The largest expected contact force F_max, m g.
    pub max_force: f64,
    /// The collision time t_c(F_max) of the stiffest pair kind.
    pub collision_time: f64,
    /// The stable bound at F_max.
    pub stable_dt: f64,
    /// The timestep in use.
    pub dt: f64,
}

/// `[integration.dt_from_load]` as the engine keeps it: dt follows the load, not F_max.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoadTimestep {
    /// The force dt is chosen for is this many times the load seen or expected (≥ 1).
    pub margin: f64,
    /// dt as a fraction of the collision time at that force (the scene's `dt_fraction`).
    pub dt_fraction: f64,
}

/// The static load estimate 3 d_max (P + W/L_x) + m_max g, m g: force chains carry up to about
/// three times the mean force d·P on a disk. `weight` is the grains' and the piston's, m g.
pub fn static_force(d_max: f64, pressure: f64, weight: f64, width: f64, m_max_g: f64) -> f64 {
    3.0 * d_max * (pressure + weight / width) + m_max_g
}

/// The force of an overlap of 1e-4 of the smaller radius, over the pair kinds: the least force
/// a dt is chosen for, so that a scene at rest without gravity still gets a finite one.
pub(crate) fn floor_force(law: &ContactLaw, pairs: &[PairKind]) -> f64 {
    pairs
        .iter()
        .map(|p| hertz_k(law, p) * (1e-4 * p.r_min).powf(1.5))
        .fold(0.0, f64::max)
}

/// An upper bound of the elastic force of a contact overlapping by `overlap`: K Δ^{3/2} for the
/// stiffest pair kind (which pair overlaps is not known; any other carries less).
pub fn force_at_overlap(law: &ContactLaw, pairs: &[PairKind], overlap: f64) -> f64 {
    pairs
        .iter()
        .map(|p| hertz_k(law, p) * overlap.max(0.0).powf(1.5))
        .fold(0.0, f64::max)
}

/// Hertz stiffness prefactor K = k_n′ √R_eff.
fn hertz_k(law: &ContactLaw, pair: &PairKind) -> f64 {
    law.kn * pair.reff.sqrt()
}

/// Overlap at normal load `force`.
pub(crate) fn overlap_at_force(law: &ContactLaw, pair: &PairKind, force: f64) -> f64 {
    (force / hertz_k(law, pair)).powf(2.0 / 3.0)
}

/// Collision time t_c(F) = π/ω of a contact loaded by `force`.
pub fn collision_time(law: &ContactLaw, pair: &PairKind, force: f64) -> f64 {
    let k = 1.5 * hertz_k(law, pair) * overlap_at_force(law, pair, force).sqrt();
    std::f64::consts::PI * (pair.meff / k).sqrt()
}

/// Verlet stability bound of a damped spring: (2/ω)(√(1+ζ²) − ζ).
fn damped_bound(stiffness: f64, mass: f64, damping: f64) -> f64 {
    let omega = (stiffness / mass).sqrt();
    let zeta = damping / (2.0 * (stiffness * mass).sqrt());
    (2.0 / omega) * ((1.0 + zeta * zeta).sqrt() - zeta)
}

/// The stable bound of a contact loaded by `force`, over its normal and tangential springs.
pub fn stable_dt(law: &ContactLaw, pair: &PairKind, force: f64, rotation: bool) -> f64 {
    let overlap = overlap_at_force(law, pair, force);
    let sq = (overlap * pair.reff).sqrt();
    let kn = 1.5 * hertz_k(law, pair) * overlap.sqrt();
    let normal = damped_bound(kn, pair.meff, pair.meff * law.gamma_n * sq);
    if law.mu > 0.0 && law.kt > 0.0 {
        let mt = if rotation { pair.meff / 3.0 } else { pair.meff };
        let tangential = damped_bound(law.kt * sq, mt, pair.meff * law.gamma_t * sq);
        normal.min(tangential)
    } else {
        normal
    }
}

/// Peak overlap of a head-on impact at relative speed `speed` (undamped Hertz).
pub(crate) fn impact_overlap(law: &ContactLaw, pair: &PairKind, speed: f64) -> f64 {
    (5.0 * pair.meff * speed * speed / (4.0 * hertz_k(law, pair))).powf(0.4)
}

/// Peak normal force of a head-on impact at relative speed `speed`.
pub(crate) fn impact_force(law: &ContactLaw, pair: &PairKind, speed: f64) -> f64 {
    hertz_k(law, pair) * impact_overlap(law, pair, speed).powf(1.5)
}

/// The scene's timestep facts at F_max: the shortest collision time and the tightest bound over
/// the pair kinds, and the dt (explicit, or `fraction` × collision time).
pub fn choose(
    law: &ContactLaw,
    pairs: &[PairKind],
    max_force: f64,
    rotation: bool,
    explicit_dt: Option<f64>,
    fraction: f64,
) -> TimestepInfo {
    let collision = pairs
        .iter()
        .map(|p| collision_time(law, p, max_force))
        .fold(f64::INFINITY, f64::min);
    let stable = pairs
        .iter()
        .map(|p| stable_dt(law, p, max_force, rotation))
        .fold(f64::INFINITY, f64::min);
    TimestepInfo {
        max_force,
        collision_time: collision,
        stable_dt: stable,
        dt: explicit_dt.unwrap_or(fraction * collision),
    }
}

/// The timestep at a load `force` (`[integration.dt_from_load]`): `fraction` × the collision
/// time at that force, never above the stable bound there (at a load above the one a scene was
/// checked for, damping lowers the bound relative to the collision time).
pub fn at_load(
    law: &ContactLaw,
    pairs: &[PairKind],
    force: f64,
    rotation: bool,
    fraction: f64,
) -> TimestepInfo {
    let info = choose(law, pairs, force, rotation, None, fraction);
    TimestepInfo {
        dt: info.dt.min(info.stable_dt),
        ..info
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_law() -> ContactLaw {
        ContactLaw {
            kn: 2e5,
            kt: 2e5 * 2.0 / 7.0,
            gamma_n: 50.0,
            gamma_t: 50.0,
            mu: 0.5,
        }
    }

    /// Two unit disks of unit mass.
    fn unit_pair() -> PairKind {
        PairKind {
            reff: 0.25,
            meff: 0.5,
            r_min: 0.5,
            with_wall: false,
        }
    }

    #[test]
    fn collision_time_matches_the_linearised_hertz_spring() {
        let law = paper_law();
        let pair = unit_pair();
        // F = 100: Δ = (100 / 1e5)^(2/3) = 0.01, k = 1.5e5 · 0.1 = 1.5e4, t_c = π √(0.5/1.5e4).
        let expect = std::f64::consts::PI * (0.5_f64 / 1.5e4).sqrt();
        assert!((collision_time(&law, &pair, 100.0) - expect).abs() < 1e-12);
        // Undamped the bound is 2/ω = (2/π) t_c; damping only lowers it.
        let undamped = ContactLaw {
            gamma_n: 0.0,
            mu: 0.0,
            ..law
        };
        assert!(
            (stable_dt(&undamped, &pair, 100.0, false) - 2.0 / std::f64::consts::PI * expect).abs()
                < 1e-12
        );
        assert!(stable_dt(&law, &pair, 100.0, true) < stable_dt(&undamped, &pair, 100.0, false));
    }

    #[test]
    fn dt_at_a_load_is_the_fraction_of_its_collision_time_capped_at_the_stable_bound() {
        let law = paper_law();
        let wall = PairKind {
            reff: 0.5,
            meff: 1.0,
            r_min: 0.5,
            with_wall: true,
        };
        let pairs = [unit_pair(), wall];
        for force in [1e-3, 1.0, 10.0, 100.0, 1e3, 1e4] {
            let fixed = choose(&law, &pairs, force, true, None, 0.02);
            let at = at_load(&law, &pairs, force, true, 0.02);
            // Far below the bound, 1/50 of t_c is exactly the scene's formula.
            assert_eq!(at, fixed);
            assert!(at.dt < at.stable_dt);
            // A fraction beyond the bound is held at it (the bound at that force).
            let coarse = at_load(&law, &pairs, force, true, 0.9);
            assert_eq!(coarse.dt, coarse.stable_dt);
            assert!(coarse.stable_dt < 0.9 * coarse.collision_time);
        }
        // t_c ∝ F^(-1/6): a tenth of the load, 10^(1/6) longer steps.
        let ratio = at_load(&law, &pairs, 10.0, true, 0.02).dt
            / at_load(&law, &pairs, 100.0, true, 0.02).dt;
        assert!((ratio - 10f64.powf(1.0 / 6.0)).abs() < 1e-12, "{ratio}");
        // The force bound of an overlap is the stiffest pair's: its overlap at that force is it.
        let f = force_at_overlap(&law, &pairs, 0.01);
        assert!((overlap_at_force(&law, &wall, f) - 0.01).abs() < 1e-15);
        assert!(overlap_at_force(&law, &unit_pair(), f) > 0.01);
    }

    #[test]
    fn impact_force_is_consistent_with_its_overlap() {
        let law = paper_law();
        let pair = unit_pair();
        let f = impact_force(&law, &pair, 3.0);
        assert!(
            (overlap_at_force(&law, &pair, f) - impact_overlap(&law, &pair, 3.0)).abs() < 1e-12
        );
    }
}
