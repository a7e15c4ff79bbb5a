//! The convergence study on synthetic campaigns of the convergence campaign's design (one μ, one
//! (γ̇, P_w) group, 6 trajectories of 8 cycles per size, at 200, 400 and 800 disks), drawn from
//! laws whose size dependence is known: C(N) = 300 + 4000 N^(−1/2), n₀ = 0, noise ∝ N^(−1/2).
//! With n₀ = 0 the truth at every size is X_n = 1/(C n) (b = 1) and A[D_{n+1} − D_n] = 1/n
//! (amplitude 1, exponent 1), and C extrapolates along the study's own form to C(4000).
//!
//! Shown here: the nominal 90% intervals of C, b and the collapse at each size (the largest
//! number of cycles) cover the truth in 85–95% of 200 seeds × 3 sizes (measured on seed bases
//! 7000 and 9000: C 92–94%, b 92–95%, amplitude 93%, exponent 88.5–89%), and those of the
//! extrapolations to 4000 disks in 85–98% (conservative: 94.5–97% for C, b and the amplitude,
//! 87–90% for the exponent). Percentile intervals without the bias correction, tried first,
//! covered the collapse exponent in only 80–87%: its resamples centre off the estimate (the
//! nonlinear fit's bias), which the correction undoes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shearcell_analysis::bootstrap::Options;
use shearcell_analysis::convergence::{convergence, truncate, Quantity, Size, PAPER_DISKS};
use shearcell_analysis::laws::{Family, GroupKey, ShearValues, Trajectory};

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let (u, v): (f64, f64) = (rng.gen(), rng.gen());
    (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

const SIZES: [u32; 3] = [200, 400, 800];
const TRAJECTORIES: usize = 6;
const CYCLES: u32 = 8;
const PHI_STAR: f64 = 0.83;

fn c_true(disks: f64) -> f64 {
    300.0 + 4000.0 / disks.sqrt()
}

/// One size's campaign: Φ_n(P_max) with measurement noise and a trajectory offset; D with a
/// trajectory offset shared by its measurements and a measurement noise.
fn size(disks: u32, rng: &mut ChaCha8Rng) -> Size {
    let c = c_true(f64::from(disks));
    let scale = (400.0 / f64::from(disks)).sqrt();
    let trajectories = (0..TRAJECTORIES)
        .map(|k| {
            let mut phi = 0.84 + 1e-3 * scale * normal(rng);
            let mut phi_true = BTreeMap::new();
            for n in 1..=CYCLES + 1 {
                phi_true.insert(n, phi);
                phi += 1.0 / (c * f64::from(n));
            }
            // Φ_n(P_max) at the 8 compressions; the shears also after the last cycle.
            let phi_at_max = phi_true
                .iter()
                .filter(|(&n, _)| n <= CYCLES)
                .map(|(&n, &p)| (n, p + 1e-4 * scale * normal(rng)))
                .collect();
            let offset = 1e-3 * scale * normal(rng);
            let by_n = phi_true
                .iter()
                .map(|(&n, &p)| {
                    let phi_before = p - 0.02;
                    let dilatancy =
                        phi_before / PHI_STAR - 1.0 + offset + 2e-4 * scale * normal(rng);
                    (
                        n,
                        ShearValues {
                            phi_before,
                            dilatancy,
                        },
                    )
                })
                .collect();
            Trajectory {
                name: format!("r{k}"),
                phi_at_max,
                shear: BTreeMap::from([(0, by_n)]),
            }
        })
        .collect();
    Size {
        disks,
        families: vec![Family {
            friction: Some(0.3),
            groups: vec![GroupKey {
                shear_rate_per_s: 0.27,
                working_pressure_n_per_m: 4.9,
            }],
            trajectories,
        }],
    }
}

fn truth(q: Quantity, disks: f64) -> f64 {
    match q {
        Quantity::C => c_true(disks),
        Quantity::XExponent | Quantity::CollapseAmplitude | Quantity::CollapseExponent => 1.0,
    }
}

#[test]
fn every_interval_covers_the_truth_at_its_nominal_rate() {
    let seeds = 200;
    // Hits per quantity: at each size (the most cycles), and extrapolated to 4000 disks.
    let mut at_size = [[0usize; 4]; 3];
    let mut at_paper = [0usize; 4];
    for seed in 0..seeds {
        let base = std::env::var("SEEDBASE").map_or(7000, |s| s.parse().unwrap());
        let mut rng = ChaCha8Rng::seed_from_u64(base + seed);
        let sizes: Vec<Size> = SIZES.iter().map(|&d| size(d, &mut rng)).collect();
        let options = Options {
            resamples: 200,
            seed,
            level: 0.9,
        };
        let c = convergence(&sizes, options).unwrap();
        for (si, &d) in SIZES.iter().enumerate() {
            let row = c
                .rows
                .iter()
                .find(|r| r.disks == d && r.cycles == CYCLES)
                .unwrap();
            for (qi, q) in Quantity::ALL.iter().enumerate() {
                let i = row.values[qi].interval.unwrap();
                at_size[si][qi] += usize::from(i.contains(truth(*q, f64::from(d))));
            }
        }
        for (qi, q) in Quantity::ALL.iter().enumerate() {
            let e = c
                .extrapolated
                .iter()
                .find(|e| e.quantity == *q && e.cycles == CYCLES)
                .unwrap();
            let i = e.at_paper.interval.unwrap();
            at_paper[qi] += usize::from(i.contains(truth(*q, PAPER_DISKS)));
        }
    }
    // Per-size intervals pooled over the three sizes (600 trials a quantity: binomial spread
    // 1.2%); the extrapolations 200 trials each (2.1%).
    let mut report = Vec::new();
    let mut bad = Vec::new();
    let mut check =
        |what: String, hits: usize, trials: usize, band: std::ops::RangeInclusive<f64>| {
            let rate = hits as f64 / trials as f64;
            report.push(format!("{what}: {:.1}%", 100.0 * rate));
            if !band.contains(&rate) {
                bad.push(what);
            }
        };
    for (qi, q) in Quantity::ALL.iter().enumerate() {
        let hits: usize = at_size.iter().map(|s| s[qi]).sum();
        check(
            format!("{} at each size", q.label()),
            hits,
            3 * seeds as usize,
            0.85..=0.95,
        );
    }
    // The extrapolation's interval is expanded for the fewest trajectories of any size (6),
    // though it draws on all 18: it is conservative (measured 94.5–97% for C, b and the
    // amplitude, 87–90% for the exponent, on seed bases 7000 and 9000).
    for (qi, q) in Quantity::ALL.iter().enumerate() {
        check(
            format!("{} at {PAPER_DISKS} disks", q.label()),
            at_paper[qi],
            seeds as usize,
            0.85..=0.98,
        );
    }
    println!("{}", report.join("\n"));
    assert!(
        bad.is_empty(),
        "outside the band: {bad:?}\n{}",
        report.join("\n")
    );
}

#[test]
fn cutting_the_cycles_keeps_what_that_many_cycles_measure() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let s = size(200, &mut rng);
    let cut = truncate(&s.families, 4);
    for t in &cut[0].trajectories {
        assert_eq!(
            t.phi_at_max.keys().copied().collect::<Vec<_>>(),
            [1, 2, 3, 4]
        );
        assert_eq!(
            t.shear[&0].keys().copied().collect::<Vec<_>>(),
            [1, 2, 3, 4, 5]
        );
    }
    // Each size reports 4 … 8 cycles; the extrapolations come at every one of them.
    let sizes: Vec<Size> = SIZES.iter().map(|&d| size(d, &mut rng)).collect();
    let c = convergence(
        &sizes,
        Options {
            resamples: 20,
            ..Options::default()
        },
    )
    .unwrap();
    assert_eq!(c.rows.len(), 3 * 5);
    assert_eq!(c.extrapolated.len(), 5 * Quantity::ALL.len());
    assert!(c
        .rows
        .iter()
        .all(|r| r.values.iter().all(|v| v.value.is_some())));
}

#[test]
fn a_size_of_two_frictions_or_a_repeated_size_is_refused() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut two = size(200, &mut rng);
    let mut other = two.families[0].clone();
    other.friction = Some(0.9);
    two.families.push(other);
    let e = convergence(&[two], Options::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("200-disk") && e.contains("exactly one μ") && e.contains("0.9"),
        "{e}"
    );
    let a = size(400, &mut rng);
    let e = convergence(&[a.clone(), a], Options::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("two campaigns of 400 disks"), "{e}");
}
