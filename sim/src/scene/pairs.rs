//! The kinds of contact a scene's grains and walls can make, for the timestep and the overlap
//! checks ([`crate::timestep`]): one [`PairKind`] per pair of species, while the species are few.
//!
//! A listed scene may give every disk its own diameter (a polydisperse pack, a picture of the
//! real cell), and the pairs of N species grow as N²/2: 19 500 species were 1.9×10⁸ kinds, 6 GB
//! and most of a minute before the first step. Beyond [`EXACT_SPECIES`] the species are grouped
//! by radius, and each pair of groups gives its two extreme corners instead of its members'
//! pairs. Every use of the kinds is a maximum or a minimum of a quantity monotone in R_eff, m_eff
//! and the smaller radius, so the corners bound it on the safe side: the *soft* corner (smallest
//! radii, largest masses) overlaps the most under an impact or a load, and the *stiff* corner
//! (largest radii, smallest masses) has the shortest collision time, the tightest stable bound
//! and the largest floor force. Such a scene's dt is then at most a little smaller (the groups'
//! spread) than the exact pairs' would be; a scene with few species gets exactly its pairs.

use super::plan::{GrainPlan, WallPlan};
use crate::timestep::PairKind;

/// Up to this many distinct (radius, mass) species the pair kinds are every pair of them.
pub const EXACT_SPECIES: usize = 32;

/// The radii and masses a group of species spans, lower and upper ends.
#[derive(Debug, Clone, Copy)]
struct Group {
    radius: [f64; 2],
    mass: [f64; 2],
}

/// The kinds of contact the grains and walls can make.
pub(crate) fn pair_kinds(grains: &[GrainPlan], walls: &[WallPlan]) -> Vec<PairKind> {
    let mut species: Vec<(f64, f64)> = grains.iter().map(|g| (g.placed.radius, g.mass)).collect();
    species.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    species.dedup();
    let groups = group(&species);
    let mut wall_radii: Vec<f64> = Vec::new();
    for w in walls {
        let (lo, hi) = w
            .particles
            .iter()
            .fold((f64::INFINITY, 0.0_f64), |(lo, hi), p| {
                (lo.min(p.radius), hi.max(p.radius))
            });
        wall_radii.extend([lo, hi]);
    }
    wall_radii.sort_by(f64::total_cmp);
    wall_radii.dedup();
    let mut kinds = Vec::new();
    for (a, ga) in groups.iter().enumerate() {
        for gb in &groups[a..] {
            corners(ga, gb, &mut kinds, |[ra, rb], [ma, mb]| PairKind {
                reff: ra * rb / (ra + rb),
                meff: ma * mb / (ma + mb),
                r_min: ra.min(rb),
                with_wall: false,
            });
        }
        for &rw in &wall_radii {
            let wall = Group {
                radius: [rw; 2],
                mass: [f64::INFINITY; 2],
            };
            corners(ga, &wall, &mut kinds, |[ra, rw], [ma, _]| PairKind {
                reff: ra * rw / (ra + rw),
                meff: ma,
                r_min: ra.min(rw),
                with_wall: true,
            });
        }
    }
    kinds
}

/// The species (sorted by radius, then mass) as groups: each its own while they are at most
/// [`EXACT_SPECIES`], else that many runs of consecutive species of near-equal size.
fn group(species: &[(f64, f64)]) -> Vec<Group> {
    let per_group = species.len().div_ceil(EXACT_SPECIES).max(1);
    species
        .chunks(per_group)
        .map(|run| {
            let (r_lo, r_hi) = (run[0].0, run[run.len() - 1].0);
            let (m_lo, m_hi) = run.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), s| {
                (lo.min(s.1), hi.max(s.1))
            });
            Group {
                radius: [r_lo, r_hi],
                mass: [m_lo, m_hi],
            }
        })
        .collect()
}

/// The kinds of a pair of groups: `kind` of the (radii, masses) of its soft corner (smallest
/// radii, largest masses) and of its stiff corner (largest radii, smallest masses), one kind
/// when the two are the same (single species).
fn corners(
    a: &Group,
    b: &Group,
    kinds: &mut Vec<PairKind>,
    kind: impl Fn([f64; 2], [f64; 2]) -> PairKind,
) {
    let soft = kind([a.radius[0], b.radius[0]], [a.mass[1], b.mass[1]]);
    let stiff = kind([a.radius[1], b.radius[1]], [a.mass[0], b.mass[0]]);
    kinds.push(soft);
    if stiff != soft {
        kinds.push(stiff);
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::scene::placement::Placed;
    use crate::timestep;

    fn grain(radius: f64, mass: f64) -> GrainPlan {
        GrainPlan {
            placed: Placed {
                x: 0.0,
                y: 0.0,
                radius,
            },
            mass,
            velocity: [0.0; 3],
        }
    }

    /// Every pair of `species`, the reference the groups must bound.
    fn exact(species: &[(f64, f64)]) -> Vec<PairKind> {
        let mut kinds = Vec::new();
        for (a, &(ra, ma)) in species.iter().enumerate() {
            for &(rb, mb) in &species[a..] {
                kinds.push(PairKind {
                    reff: ra * rb / (ra + rb),
                    meff: ma * mb / (ma + mb),
                    r_min: ra.min(rb),
                    with_wall: false,
                });
            }
        }
        kinds
    }

    #[test]
    fn few_species_give_exactly_their_pairs() {
        let grains: Vec<GrainPlan> = [(0.5, 0.8), (0.7, 1.5), (0.5, 0.8), (0.7, 1.6)]
            .iter()
            .map(|&(r, m)| grain(r, m))
            .collect();
        let kinds = pair_kinds(&grains, &[]);
        assert_eq!(kinds, exact(&[(0.5, 0.8), (0.7, 1.5), (0.7, 1.6)]));
    }

    /// 2 000 species drawn over a size ratio of 3 with masses ∝ r² ± 20%: 64 groups' corners
    /// (at most 2 × 528 kinds, not 2 × 10⁶) and every quantity the kinds decide on the safe side
    /// of the exact pairs' value, within 3% (measured: the stable dt and the collision time 0.49%
    /// shorter, the impact overlap 2.1% deeper, from the masses' spread within a group; the static
    /// overlap and the floor force exact, their extremes being corners).
    #[test]
    fn many_species_are_bounded_by_their_groups_corners() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let grains: Vec<GrainPlan> = (0..2000)
            .map(|_| {
                let r: f64 = rng.gen_range(0.25..0.75);
                grain(r, std::f64::consts::PI * r * r * rng.gen_range(0.8..1.2))
            })
            .collect();
        let kinds = pair_kinds(&grains, &[]);
        assert!(
            kinds.len() <= 2 * EXACT_SPECIES * (EXACT_SPECIES + 1) / 2,
            "{}",
            kinds.len()
        );
        let mut species: Vec<(f64, f64)> =
            grains.iter().map(|g| (g.placed.radius, g.mass)).collect();
        species.sort_by(|a, b| a.0.total_cmp(&b.0));
        let all = exact(&species);
        let law = crate::contact::ContactLaw {
            kn: 2e5,
            kt: 2e5 * 2.0 / 7.0,
            gamma_n: 50.0,
            gamma_t: 50.0,
            mu: 0.5,
        };
        let min = |k: &[PairKind], f: &dyn Fn(&PairKind) -> f64| {
            k.iter().map(f).fold(f64::INFINITY, f64::min)
        };
        let max =
            |k: &[PairKind], f: &dyn Fn(&PairKind) -> f64| k.iter().map(f).fold(0.0, f64::max);
        let dt = |p: &PairKind| timestep::stable_dt(&law, p, 100.0, true);
        let tc = |p: &PairKind| timestep::collision_time(&law, p, 100.0);
        let impact = |p: &PairKind| timestep::impact_overlap(&law, p, 2.0) / p.r_min;
        let load = |p: &PairKind| timestep::overlap_at_force(&law, p, 100.0) / p.r_min;
        let floor = timestep::floor_force(&law, &kinds);
        for (name, grouped, exact, below) in [
            ("stable dt", min(&kinds, &dt), min(&all, &dt), true),
            ("collision time", min(&kinds, &tc), min(&all, &tc), true),
            (
                "impact overlap",
                max(&kinds, &impact),
                max(&all, &impact),
                false,
            ),
            (
                "static overlap",
                max(&kinds, &load),
                max(&all, &load),
                false,
            ),
            (
                "floor force",
                floor,
                timestep::floor_force(&law, &all),
                false,
            ),
        ] {
            eprintln!("{name}: grouped/exact − 1 = {:.2e}", grouped / exact - 1.0);
            let safe = if below {
                grouped <= exact
            } else {
                grouped >= exact
            };
            assert!(safe, "{name}: grouped {grouped} against exact {exact}");
            assert!(
                (grouped / exact - 1.0).abs() < 0.03,
                "{name}: grouped {grouped} is far from exact {exact}"
            );
        }
    }
}
