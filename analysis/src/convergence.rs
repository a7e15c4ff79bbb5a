//! How the paper's estimates move with system size and with the number of training cycles (the
//! convergence campaign, `campaigns/convergence/`).
//!
//! - **Cycles.** For each size and each number of cycles m from [`MIN_CYCLES`] to the most every
//!   trajectory of that size reached, the runs are cut to what a campaign trained for m cycles
//!   measures — Φ_1 … Φ_m at P_max (so X_1 … X_{m−1}) and the shears at n ≤ m + 1 — and
//!   [`estimate_laws`] gives C (the recursion form, the one A uses), the free exponent b of X_n,
//!   and the collapse's amplitude and exponent (with a single (μ, γ̇, P_w) group, its own fit).
//! - **Size.** Each estimate is extrapolated to the paper's [`PAPER_DISKS`] along
//!   y(N) = y_∞ + s N^(−1/2), an unweighted least-squares line through the sizes at the same m.
//!   The assumption: the walls and the piston perturb layers of a fixed thickness, a fraction
//!   ∝ 1/L ∝ N^(−1/2) of a cell of fixed aspect (the convergence scenes keep the paper's). With
//!   three sizes the line has one degree of freedom; nothing checks that the form is right, so
//!   the slope's interval is reported beside the extrapolation: where it holds 0 the size
//!   dependence is not resolved.
//! - **Intervals.** The bootstrap of [`crate::bootstrap`], over each size's training
//!   trajectories (every measurement branched from a drawn trajectory comes with it), the sizes
//!   drawn independently (they are independent campaigns); on every resample each estimate and
//!   each extrapolation is recomputed. The intervals are bias-corrected percentile intervals
//!   (Efron's BC: the nonlinear fits' resamples centre off their estimate, and without the
//!   correction the collapse exponent's 90% interval covered 80–87% of synthetic seeds),
//!   widened as [`crate::bootstrap`]'s expanded intervals for k trajectories: the size's, or
//!   the fewest of any size for an extrapolation (conservative; tests/convergence.rs gives the
//!   coverage measured). The points of one size at
//!   successive m share their trajectories and so are strongly correlated: a trend in m smaller
//!   than the intervals is not a measurement.

use serde::Serialize;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::bootstrap::{resample, Interval, Options, Samples};
use crate::error::{AnalysisError, Result};
use crate::laws::{estimate_laws, Family, Laws};

/// The paper's system size, disks: where the extrapolation is evaluated.
pub const PAPER_DISKS: f64 = 4000.0;

/// The fewest training cycles an estimate is reported at: C of the recursion form (two
/// parameters) needs three X_n, and so four cycles.
pub const MIN_CYCLES: u32 = 4;

/// What is followed across sizes and cycles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Quantity {
    /// C of X_n = 1/(C (n + n₀)).
    C,
    /// b of X_n = a n^(−b), b free.
    XExponent,
    /// The amplitude of the collapse A[D_{n+1} − D_n] = a n^(−b).
    CollapseAmplitude,
    /// Its exponent.
    CollapseExponent,
}

impl Quantity {
    /// Every quantity, in the report's order.
    pub const ALL: [Quantity; 4] = [
        Quantity::C,
        Quantity::XExponent,
        Quantity::CollapseAmplitude,
        Quantity::CollapseExponent,
    ];

    /// Its name in the report.
    pub fn label(self) -> &'static str {
        match self {
            Quantity::C => "C",
            Quantity::XExponent => "b (X_n)",
            Quantity::CollapseAmplitude => "collapse amplitude",
            Quantity::CollapseExponent => "collapse exponent",
        }
    }

    /// The paper's value (Section III.C: the simulations' collapse 1.18 n^(−1.03); X_n ≈ 1/(C n),
    /// so b = 1; C itself is not quoted).
    pub fn paper(self) -> Option<f64> {
        match self {
            Quantity::C => None,
            Quantity::XExponent => Some(1.0),
            Quantity::CollapseAmplitude => Some(1.18),
            Quantity::CollapseExponent => Some(1.03),
        }
    }

    /// Its value in `laws` (of a single μ).
    fn of(self, laws: &Laws) -> Option<f64> {
        let training = laws.training.first();
        match self {
            Quantity::C => training.and_then(|t| t.c()),
            Quantity::XExponent => training.and_then(|t| t.free).map(|f| f.b),
            Quantity::CollapseAmplitude => laws.collapse.map(|f| f.a),
            Quantity::CollapseExponent => laws.collapse.map(|f| f.b),
        }
        .filter(|v| v.is_finite())
    }
}

/// One system size's campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct Size {
    /// Disks in its scene.
    pub disks: u32,
    /// Its runs by μ ([`crate::laws::families`]): exactly one μ.
    pub families: Vec<Family>,
}

/// An estimate and its bootstrap interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Value {
    /// On the data as measured (None: it could not be fitted).
    pub value: Option<f64>,
    /// Its interval (None: too few trajectories, or fitted in fewer than half the resamples).
    pub interval: Option<Interval>,
}

/// Every quantity at one size and number of cycles.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// Disks.
    pub disks: u32,
    /// Training cycles used (n ≤ cycles + 1).
    pub cycles: u32,
    /// Training trajectories.
    pub trajectories: usize,
    /// In the order of [`Quantity::ALL`].
    pub values: Vec<Value>,
}

/// One quantity extrapolated to [`PAPER_DISKS`] at one number of cycles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Extrapolation {
    /// The quantity.
    pub quantity: Quantity,
    /// Training cycles.
    pub cycles: u32,
    /// y at the paper's size.
    pub at_paper: Value,
    /// s, the slope in N^(−1/2).
    pub slope: Value,
}

/// The whole study.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Convergence {
    /// Disks of each size, ascending.
    pub sizes: Vec<u32>,
    /// By size (ascending), then cycles.
    pub rows: Vec<Row>,
    /// By cycles (those every size reached), then quantity; empty with a single size.
    pub extrapolated: Vec<Extrapolation>,
    /// How the intervals were made.
    pub bootstrap: Options,
    /// What could not be computed, and why.
    pub notes: Vec<String>,
}

/// The families cut to what m training cycles measure: Φ_n(P_max) at n ≤ m (one per
/// compression) and the shears at n ≤ m + 1 (the last branched after the m-th cycle).
pub fn truncate(families: &[Family], cycles: u32) -> Vec<Family> {
    families
        .iter()
        .map(|f| {
            let mut f = f.clone();
            for t in &mut f.trajectories {
                t.phi_at_max.retain(|&n, _| n <= cycles);
                for by_n in t.shear.values_mut() {
                    by_n.retain(|&n, _| n <= cycles + 1);
                }
            }
            f
        })
        .collect()
}

/// The most cycles every trajectory of `family` measured: its fewest Φ_n(P_max).
fn cycles_measured(family: &Family) -> u32 {
    family
        .trajectories
        .iter()
        .map(|t| t.phi_at_max.keys().next_back().copied().unwrap_or(0))
        .min()
        .unwrap_or(0)
}

/// The line y = y_∞ + s x through (x, y), unweighted: (y_∞, s), or None where the x are equal.
fn line(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let k = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / k;
    let my = points.iter().map(|p| p.1).sum::<f64>() / k;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (points.len() >= 2 && sxx > 0.0).then(|| {
        let s = sxy / sxx;
        (my - s * mx, s)
    })
}

/// y at [`PAPER_DISKS`] and the slope, from each size's value (all present) at one m.
fn extrapolate(disks: &[u32], values: &[Option<f64>]) -> Option<(f64, f64)> {
    let points: Option<Vec<(f64, f64)>> = disks
        .iter()
        .zip(values)
        .map(|(&n, v)| v.map(|y| (f64::from(n).powf(-0.5), y)))
        .collect();
    let (y_inf, s) = line(&points?)?;
    Some((y_inf + s * PAPER_DISKS.powf(-0.5), s))
}

/// Every [`Quantity`] of `families` cut to each of `cycles`.
fn estimates(
    families: &[Family],
    cycles: &[u32],
    notes: &mut Vec<String>,
) -> Vec<Vec<Option<f64>>> {
    cycles
        .iter()
        .map(|&m| {
            let laws = estimate_laws(&truncate(families, m), true, notes);
            Quantity::ALL.iter().map(|q| q.of(&laws)).collect()
        })
        .collect()
}

/// The study of `sizes` (each of a single μ, distinct sizes), with `options`' bootstrap.
pub fn convergence(sizes: &[Size], options: Options) -> Result<Convergence> {
    let mut sizes: Vec<&Size> = sizes.iter().collect();
    sizes.sort_by_key(|s| s.disks);
    if sizes.is_empty() {
        return Err(AnalysisError::TooFewPoints {
            what: "the convergence study".into(),
            needed: 1,
            got: 0,
        });
    }
    for pair in sizes.windows(2) {
        if pair[0].disks == pair[1].disks {
            return Err(AnalysisError::Degenerate {
                what: "the convergence study".into(),
                why: format!("two campaigns of {} disks: each size once", pair[0].disks),
            });
        }
    }
    for s in &sizes {
        if s.families.len() != 1 {
            let mus: Vec<String> = s
                .families
                .iter()
                .map(|f| {
                    f.friction
                        .map_or_else(|| "unrecorded".into(), |m| m.to_string())
                })
                .collect();
            return Err(AnalysisError::Degenerate {
                what: format!("the convergence study's {}-disk campaign", s.disks),
                why: format!(
                    "needs exactly one μ, has {} ({})",
                    s.families.len(),
                    mus.join(", ")
                ),
            });
        }
    }
    let mut notes = Vec::new();
    let cycles: Vec<Vec<u32>> = sizes
        .iter()
        .map(|s| (MIN_CYCLES..=cycles_measured(&s.families[0])).collect())
        .collect();
    for (s, c) in sizes.iter().zip(&cycles) {
        if c.is_empty() {
            notes.push(format!(
                "{} disks: fewer than {MIN_CYCLES} training cycles measured by every trajectory",
                s.disks
            ));
        }
    }
    // The cycles every size reached: the extrapolations'.
    let common: Vec<u32> = cycles
        .iter()
        .map(|c| c.last().copied().unwrap_or(0))
        .min()
        .map_or_else(Vec::new, |top| (MIN_CYCLES..=top).collect());
    let disks: Vec<u32> = sizes.iter().map(|s| s.disks).collect();
    let extrapolating = sizes.len() >= 2 && !common.is_empty();
    if sizes.len() < 2 {
        notes.push("a single size: nothing to extrapolate".into());
    }

    let measured: Vec<Vec<Vec<Option<f64>>>> = sizes
        .iter()
        .zip(&cycles)
        .map(|(s, c)| {
            let mut size_notes = Vec::new();
            let e = estimates(&s.families, c, &mut size_notes);
            size_notes.sort();
            size_notes.dedup();
            notes.extend(
                size_notes
                    .into_iter()
                    .map(|n| format!("{} disks: {n}", s.disks)),
            );
            e
        })
        .collect();
    let extrapolated_at = |all: &[Vec<Vec<Option<f64>>>], m: u32, qi: usize| {
        let values: Vec<Option<f64>> = all
            .iter()
            .zip(&cycles)
            .map(|(e, c)| c.iter().position(|&x| x == m).and_then(|i| e[i][qi]))
            .collect();
        extrapolate(&disks, &values)
    };

    // The bootstrap: samples[size][cycle][quantity], and of each extrapolation and slope.
    let n_q = Quantity::ALL.len();
    let mut samples: Vec<Vec<Vec<Samples>>> = cycles
        .iter()
        .map(|c| vec![vec![Samples::default(); n_q]; c.len()])
        .collect();
    let mut at_paper = vec![vec![Samples::default(); n_q]; common.len()];
    let mut slopes = vec![vec![Samples::default(); n_q]; common.len()];
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    for _ in 0..options.resamples {
        let drawn: Vec<Vec<Vec<Option<f64>>>> = sizes
            .iter()
            .zip(&cycles)
            .map(|(s, c)| estimates(&resample(&s.families, &mut rng), c, &mut Vec::new()))
            .collect();
        for (si, e) in drawn.iter().enumerate() {
            for (ci, values) in e.iter().enumerate() {
                for (qi, v) in values.iter().enumerate() {
                    samples[si][ci][qi].push(*v);
                }
            }
        }
        if extrapolating {
            for (ci, &m) in common.iter().enumerate() {
                for qi in 0..n_q {
                    let e = extrapolated_at(&drawn, m, qi);
                    at_paper[ci][qi].push(e.map(|e| e.0));
                    slopes[ci][qi].push(e.map(|e| e.1));
                }
            }
        }
    }
    let trajectories: Vec<usize> = sizes
        .iter()
        .map(|s| s.families[0].trajectories.len())
        .collect();
    let interval = |s: Samples, estimate: Option<f64>, k: usize| {
        (k >= 2)
            .then(|| {
                estimate.and_then(|e| s.bias_corrected(e, options.level, k, options.resamples))
            })
            .flatten()
    };

    let mut rows = Vec::new();
    for (si, (s, c)) in sizes.iter().zip(&cycles).enumerate() {
        for (ci, &m) in c.iter().enumerate() {
            let values = std::mem::take(&mut samples[si][ci])
                .into_iter()
                .enumerate()
                .map(|(qi, smp)| Value {
                    value: measured[si][ci][qi],
                    interval: interval(smp, measured[si][ci][qi], trajectories[si]),
                })
                .collect();
            rows.push(Row {
                disks: s.disks,
                cycles: m,
                trajectories: trajectories[si],
                values,
            });
        }
    }
    let fewest = trajectories.iter().copied().min().unwrap_or(0);
    let mut extrapolated = Vec::new();
    if extrapolating {
        for (ci, &m) in common.iter().enumerate() {
            for (qi, &q) in Quantity::ALL.iter().enumerate() {
                let e = extrapolated_at(&measured, m, qi);
                let value = |samples: &mut Samples, v: Option<f64>| Value {
                    value: v,
                    interval: interval(std::mem::take(samples), v, fewest),
                };
                extrapolated.push(Extrapolation {
                    quantity: q,
                    cycles: m,
                    at_paper: value(&mut at_paper[ci][qi], e.map(|e| e.0)),
                    slope: value(&mut slopes[ci][qi], e.map(|e| e.1)),
                });
            }
        }
    }
    Ok(Convergence {
        sizes: disks,
        rows,
        extrapolated,
        bootstrap: options,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_through_exact_points_is_recovered() {
        // y = 2 + 3 N^(−1/2) at three sizes: y(4000) = 2 + 3/√4000.
        let disks = [200, 400, 800];
        let values: Vec<Option<f64>> = disks
            .iter()
            .map(|&n| Some(2.0 + 3.0 * f64::from(n).powf(-0.5)))
            .collect();
        let (at, s) = extrapolate(&disks, &values).unwrap_or((f64::NAN, f64::NAN));
        assert!((at - (2.0 + 3.0 / 4000f64.sqrt())).abs() < 1e-12);
        assert!((s - 3.0).abs() < 1e-12);
        // A missing size gives no extrapolation, a single size neither.
        assert!(extrapolate(&disks, &[Some(1.0), None, Some(2.0)]).is_none());
        assert!(extrapolate(&[200], &[Some(1.0)]).is_none());
    }
}
