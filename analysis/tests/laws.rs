//! The estimators of the paper's laws on synthetic campaigns drawn from known laws, with the
//! correlations real campaigns have: each trajectory's Φ_n carries measurement noise (so X_n and
//! X_{n+1} share a Φ and are anti-correlated) and a trajectory offset; every measurement of a
//! trajectory, at every n and both rates, shares that trajectory's offset in D; the two rates
//! share their trajectories.
//!
//! The truth: X_n = 1/(C (n + n₀)); Φ_n(P_w) = Φ_n(P_max) − 0.02; D = Φ(P_w)/Φ*(γ̇) − 1 with Φ*
//! independent of n (the memory-loss assumption of the paper's derivation), so that
//! A = C Φ*(γ̇) and A[D_{n+1} − D_n] = C X_n = 1/(n + n₀) exactly, in expectation.
//!
//! Shown here: the recursion-form C is unbiased within its error and the a/n estimator is not
//! (it reads n₀ as a smaller slope); the bootstrap's nominal 90% intervals of C, A, the points
//! and the collapse cover the truth in 85–95% of 200 seeds (binomial spread at 200 seeds: 2.1%).
//! Measured on three sets of 200 seeds (this test's, and bases 5000 and 9000): C 92–93%, A
//! 92–93%, the points 88–90%, the collapse's amplitude 90–94% and exponent 82.5–92.5%. The
//! exponent's interval undercovers slightly: over six bases (1000, 5000, 9000, 13000, 17000,
//! 21000; `SEEDBASE=… cargo test -p shearcell-analysis --test laws bootstrap_intervals_cover`)
//! it covered 92.5, 90.0, 82.5, 85.5, 90.0 and 87.0%, 87.9% of 1 200 seeds (binomial s.e. 0.9%),
//! so base 9000 fails this test's 85%. Other intervals tried on the same seeds do no better:
//! Efron's bias-corrected 91.5, 88.5, 82.5% (bases 1000–9000); BCa with the jackknife over
//! trajectories 92.0, 88.5, 82.5, 85.5, 90.0, 85.0% (87.25%); a bootstrap-t pivoted on the fit's
//! own standard error 79.0, 74.5, 69.5% (that error ignores the points' correlations, so it is
//! no pivot). Left as it is, and said here: the shortfall is two points of coverage at this
//! low noise; at the data's noise the exponent covers 86–91.5% (below).
//! X_n's free exponent (truth 1 where n₀ = 0) covered 93.0% (base 1000): conservative, as at
//! the data's designs below (94.5–98.5%).
//! The finite-n form a/(n + n₀) (issue 32, item 2; truth a = 1): its amplitude's interval
//! covered 87.5% and 90.5% (bases 1000, 5000), and AIC preferred it to the free power law in
//! 89.5% and 90.5% of seeds.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shearcell_analysis::bootstrap::{bootstrap, Options};
use shearcell_analysis::laws::{estimate_laws, Family, GroupKey, ShearValues, Trajectory};

/// A standard normal deviate (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let (u, v): (f64, f64) = (rng.gen(), rng.gen());
    (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// The synthetic campaign's truth and size.
#[derive(Clone, Copy)]
struct Truth {
    c: f64,
    n0: f64,
    /// Φ* of the two rates.
    phi_star: [f64; 2],
    trajectories: usize,
    /// Training cycles measured: Φ_1 … Φ_{cycles+1}; shear at n = 1 … cycles + 1.
    cycles: u32,
    /// Noise of one Φ measurement at P_max.
    phi_noise: f64,
    /// Noise of one D measurement, and of a trajectory's offset shared by its measurements.
    d_noise: f64,
    d_offset: f64,
    /// Shear rates per μ (groups of a family: 1 or 2) and μ values (families: 1 or 2).
    rates: usize,
    frictions: usize,
}

const TRUTH: Truth = Truth {
    c: 400.0,
    n0: 1.0,
    phi_star: [0.83, 0.825],
    trajectories: 12,
    cycles: 6,
    phi_noise: 5e-5,
    d_noise: 2e-4,
    d_offset: 1e-3,
    rates: 2,
    frictions: 2,
};

fn x_true(t: &Truth, n: f64) -> f64 {
    1.0 / (t.c * (n + t.n0))
}

fn campaign(t: &Truth, rng: &mut ChaCha8Rng) -> Family {
    let groups = [0.1, 0.4][..t.rates]
        .iter()
        .map(|&shear_rate_per_s| GroupKey {
            shear_rate_per_s,
            working_pressure_n_per_m: 5.0,
        })
        .collect();
    let trajectories = (0..t.trajectories)
        .map(|k| {
            let offset = 1e-3 * normal(rng);
            let mut phi_true = BTreeMap::new();
            let mut phi = 0.84 + offset;
            for n in 1..=t.cycles + 1 {
                phi_true.insert(n, phi);
                phi += x_true(t, f64::from(n));
            }
            let phi_at_max = phi_true
                .iter()
                .map(|(&n, &p)| (n, p + t.phi_noise * normal(rng)))
                .collect();
            let d_offset = t.d_offset * normal(rng);
            let shear = (0..t.rates)
                .map(|g| {
                    let by_n = phi_true
                        .iter()
                        .map(|(&n, &p)| {
                            let phi_before = p - 0.02;
                            let dilatancy = phi_before / t.phi_star[g] - 1.0
                                + d_offset
                                + t.d_noise * normal(rng);
                            (
                                n,
                                ShearValues {
                                    phi_before,
                                    dilatancy,
                                },
                            )
                        })
                        .collect();
                    (g, by_n)
                })
                .collect();
            Trajectory {
                name: format!("r{k:02}"),
                phi_at_max,
                shear,
            }
        })
        .collect();
    Family {
        friction: Some(0.5),
        groups,
        trajectories,
    }
}

/// `t.frictions` μ of the same truth: two pool four groups into the collapse, as the paper's
/// figure does; one is the decisive campaign's (μ = 0.1 alone, one rate).
fn families(t: &Truth, rng: &mut ChaCha8Rng) -> Vec<Family> {
    [0.1, 1.0][..t.frictions]
        .iter()
        .map(|&mu| Family {
            friction: Some(mu),
            ..campaign(t, rng)
        })
        .collect()
}

#[test]
fn the_recursion_form_is_unbiased_and_the_inverse_law_is_not() {
    // 200 seeds: the mean of C over seeds against the truth, in units of its standard error.
    let seeds = 200;
    let (mut rec, mut inv) = (Vec::new(), Vec::new());
    for seed in 0..seeds {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let f = families(&TRUTH, &mut rng);
        let laws = estimate_laws(&f, false, &mut Vec::new());
        for t in &laws.training {
            rec.push(t.c().unwrap());
            inv.push(t.c_inverse().unwrap());
        }
    }
    let stats = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let s = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
        (m, s / (v.len() as f64).sqrt())
    };
    let (m, se) = stats(&rec);
    assert!(
        (m - TRUTH.c).abs() < 3.0 * se && (m - TRUTH.c).abs() < 0.02 * TRUTH.c,
        "recursion C: {m} ± {se} against {}",
        TRUTH.c
    );
    // The a/n estimator: C/a fitted to 1/(C (n + n₀)) over n = 1 … 6 comes out about
    // (1 + n₀/n̄)-fold too large: far beyond its error.
    let (m, se) = stats(&inv);
    assert!(
        m > 1.3 * TRUTH.c && (m - TRUTH.c) > 20.0 * se,
        "1/(C n) C: {m} ± {se} against {}",
        TRUTH.c
    );
}

#[test]
fn bootstrap_intervals_cover_the_truth_at_their_nominal_rate() {
    let seeds = 200;
    let options = |seed| Options {
        resamples: 200,
        seed,
        level: 0.9,
    };
    // Coverage counts: C, A, the points, the collapse (with n₀ = 0 the collapse is 1/n exactly).
    let (mut c_in, mut a_in, mut p_in, mut p_total) = (0, 0, 0, 0);
    let (mut ca_in, mut cb_in, mut xb_in) = (0, 0, 0);
    // The finite-n form a/(n + n₀) (truth a = 1 with n₀ = 1) and how often AIC prefers it.
    let (mut fa_in, mut finite_preferred) = (0, 0);
    let collapse_truth = Truth { n0: 0.0, ..TRUTH };
    for seed in 0..seeds {
        let mut rng = ChaCha8Rng::seed_from_u64(
            std::env::var("SEEDBASE").map_or(1000, |s| s.parse().unwrap()) + seed,
        );
        let f = families(&TRUTH, &mut rng);
        let laws = estimate_laws(&f, false, &mut Vec::new());
        let iv = bootstrap(&f, &laws, options(seed));
        // One family is enough for the C and A counts (the second is independent and alike).
        c_in += usize::from(iv.c[0].unwrap().contains(TRUTH.c));
        a_in += usize::from(iv.a[0][0].unwrap().contains(TRUTH.c * TRUTH.phi_star[0]));
        fa_in += usize::from(iv.finite_n_a.unwrap().contains(1.0));
        finite_preferred += usize::from(laws.forms.finite_n_preferred().unwrap());
        for (p, i) in laws.groups[0][0].points.iter().zip(&iv.points[0][0]) {
            p_in += usize::from(i.unwrap().contains(1.0 / (p.n + TRUTH.n0)));
            p_total += 1;
        }
        let f = families(&collapse_truth, &mut rng);
        let laws = estimate_laws(&f, true, &mut Vec::new());
        let iv = bootstrap(&f, &laws, options(seed));
        ca_in += usize::from(iv.collapse_a.unwrap().contains(1.0));
        cb_in += usize::from(iv.collapse_b.unwrap().contains(1.0));
        xb_in += usize::from(iv.x_exponent[0].unwrap().contains(1.0));
    }
    let share = |k: usize, of: usize| k as f64 / of as f64;
    for (what, k, of) in [
        ("C", c_in, seeds as usize),
        ("A", a_in, seeds as usize),
        ("A[D_(n+1) − D_n]", p_in, p_total),
        ("collapse amplitude", ca_in, seeds as usize),
        ("collapse exponent", cb_in, seeds as usize),
        ("a of a/(n + n₀)", fa_in, seeds as usize),
        ("X_n exponent", xb_in, seeds as usize),
    ] {
        eprintln!("{what}: covered in {:.1}%", 100.0 * share(k, of));
        assert!(
            (0.85..=0.95).contains(&share(k, of)),
            "{what}: the 90% interval covered the truth in {:.1}% of seeds",
            100.0 * share(k, of)
        );
    }
    // Where the truth is a/(n + n₀), AIC must pick it over the free power law most of the time:
    // 89.5% and 90.5% of seeds at bases 1000 and 5000; below 80% (5 binomial standard errors
    // under those) the criterion would not tell the forms apart at this design.
    let preferred = share(finite_preferred, seeds as usize);
    eprintln!(
        "AIC prefers a/(n + n₀) in {:.1}% of seeds",
        100.0 * preferred
    );
    assert!(
        preferred >= 0.8,
        "AIC preferred the true form in {preferred}"
    );
}

#[test]
fn a_rerun_gives_the_same_intervals() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let f = families(&TRUTH, &mut rng);
    let laws = estimate_laws(&f, false, &mut Vec::new());
    let o = Options::default();
    assert_eq!(bootstrap(&f, &laws, o), bootstrap(&f, &laws, o));
}

/// Coverage of the nominal 90% intervals at one design: C (first μ), the collapse's amplitude
/// and exponent and X_n's free exponent (truth 1/n: n₀ = 0), the finite-n amplitude (truth 1
/// with n₀ = 1), and the
/// seeds in which an interval could not be formed, over `seeds` seeds from `base`.
fn coverage(t: &Truth, seeds: u64, base: u64) -> [(&'static str, usize, usize); 5] {
    let options = |seed| Options {
        resamples: 200,
        seed,
        level: 0.9,
    };
    let mut counts = [(0usize, 0usize); 5];
    let mut tally = |k: usize, i: Option<shearcell_analysis::bootstrap::Interval>, truth: f64| {
        counts[k].1 += 1;
        counts[k].0 += usize::from(i.is_some_and(|i| i.contains(truth)));
    };
    for seed in 0..seeds {
        let mut rng = ChaCha8Rng::seed_from_u64(base + seed);
        let f = families(t, &mut rng);
        let laws = estimate_laws(&f, false, &mut Vec::new());
        let iv = bootstrap(&f, &laws, options(seed));
        tally(0, iv.c[0], t.c);
        tally(3, iv.finite_n_a, 1.0);
        let f = families(&Truth { n0: 0.0, ..*t }, &mut rng);
        let laws = estimate_laws(&f, true, &mut Vec::new());
        let iv = bootstrap(&f, &laws, options(seed));
        tally(1, iv.collapse_a, 1.0);
        tally(2, iv.collapse_b, 1.0);
        // With n₀ = 0, X_n = 1/(C n): the free exponent's truth is 1.
        tally(4, iv.x_exponent[0], 1.0);
    }
    let names = [
        "C",
        "collapse amplitude",
        "collapse exponent",
        "a of a/(n + n₀)",
        "X_n exponent",
    ];
    std::array::from_fn(|k| (names[k], counts[k].0, counts[k].1))
}

/// The designs and noise of the committed campaigns (issue 32, item 3): X_n's relative spread
/// over trajectories about 0.6 at the median n, A[D_(n+1) − D_n]'s about 0.8 (A ≈ 330), and the
/// decisive campaign's at 4000 disks (12 trajectories, n ≤ 10, both spreads about 0.2).
fn data_design(trajectories: usize, cycles: u32, x_rel_sd: f64, add_sd: f64) -> Truth {
    let median_n = f64::from(cycles + 1) / 2.0;
    let x_mid = 1.0 / (TRUTH.c * (median_n + TRUTH.n0));
    Truth {
        trajectories,
        cycles,
        phi_noise: x_rel_sd * x_mid / std::f64::consts::SQRT_2,
        d_noise: add_sd / (TRUTH.c * TRUTH.phi_star[0] * std::f64::consts::SQRT_2),
        ..TRUTH
    }
}

/// Coverage at the data's designs on one seed base: every interval within 85% to 100% of seeds
/// (the binomial spread at 200 seeds is 2.1%, so 85% is 2.4 spreads under nominal). Measured
/// (200 seeds each, bases 1000 and 5000): the reproduction's design C 88.0/86.0%, collapse
/// amplitude 93.0/91.5%, exponent 86.0/87.0%, finite-n a 91.0/96.5% (with the hand-written LM
/// solver before the `levenberg-marquardt` crate: C 89.0/87.0%, a 90.5/96.5%, the rest the
/// same; the crate converges on resamples the old solver gave up on); the convergence
/// campaign's C 99.5/99.5% (it overcovers: with noisy X_n the resamples' recursion fits spread
/// wider than the estimate does), amplitude 93.0/88.5%, exponent 91.5/86.0%, a 93.0/90.0%; the
/// X_n's free exponent covers 95.5/94.5% (reproduction), 98.5/96.0% (convergence) and
/// 94.0/96.0% (decisive), conservatively (the bootstrap of noisy X_n spreads the fit's exponent
/// wider than its estimate's error). The decisive campaign's design as it runs
/// (campaigns/paper-mu0.1: μ = 0.1 alone at one rate, so the collapse has one group of 10
/// points, not the four pooled groups of the rows above) C 95.5/94.0%, amplitude 90.5/92.5%,
/// exponent 90.5/91.0%, a 90.0/92.0%. (Until 2026-12-25 that row drew two μ at two rates each,
/// which is not the campaign's design: C 95.0/94.0%, amplitude 89.0/88.5%, exponent 88.5/89.0%,
/// a 93.0/86.0%.)
fn assert_coverage_at_the_datas_designs(base: u64) {
    for (name, t) in [
        (
            "reproduction: 4 trajectories, n ≤ 5",
            data_design(4, 4, 0.6, 0.8),
        ),
        (
            "convergence: 6 trajectories, n ≤ 10",
            data_design(6, 9, 0.6, 0.8),
        ),
        (
            "paper-mu0.1: 1 μ, 1 rate, 12 trajectories, n ≤ 10",
            Truth {
                frictions: 1,
                rates: 1,
                ..data_design(12, 9, 0.2, 0.2)
            },
        ),
    ] {
        for (what, k, of) in coverage(&t, 200, base) {
            let share = k as f64 / of as f64;
            eprintln!(
                "{name}, base {base}: {what} covered in {:.1}%",
                100.0 * share
            );
            assert!(
                share >= 0.85,
                "{name}, base {base}: the 90% interval of {what} covered the truth in {:.1}% of seeds",
                100.0 * share
            );
        }
    }
}

#[test]
fn intervals_cover_at_the_datas_design_and_noise_on_seed_base_1000() {
    assert_coverage_at_the_datas_designs(1000);
}

#[test]
fn intervals_cover_at_the_datas_design_and_noise_on_seed_base_5000() {
    assert_coverage_at_the_datas_designs(5000);
}
