//! Power-law fits, y = a n^(−b), by weighted least squares in linear space, so that zero and
//! negative values (a difference of two noisy means can be either) count like any other point:
//! nothing is logged, nothing is dropped for its sign. Uncertainties are the standard errors of
//! the parameters from the covariance (JᵀWJ)⁻¹, scaled by the reduced χ² when it exceeds 1
//! (the scatter says the error bars were too small; scipy's `absolute_sigma=False` convention
//! otherwise). Points are weighted by 1/σ². With any σ missing or zero (a single realization) the
//! errors are taken as relative, σ ∝ the model's value (weights recomputed from the current fit
//! at each step), so that a power law spanning decades is not fitted to its largest points only.

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use crate::error::{AnalysisError, Result};
use crate::lsq;

/// One point of a series: y(n) ± σ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Point {
    /// The abscissa (a cycle number).
    pub n: f64,
    /// The value.
    pub y: f64,
    /// Its standard error (0 if unknown).
    pub sigma: f64,
}

/// A fitted y = a n^(−b).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PowerLaw {
    /// Amplitude a.
    pub a: f64,
    /// Its standard error.
    pub a_se: f64,
    /// Exponent b.
    pub b: f64,
    /// Its standard error (0 when b was fixed).
    pub b_se: f64,
    /// Whether b was fixed rather than fitted.
    pub b_fixed: bool,
    /// Points fitted.
    pub points: usize,
    /// χ² per degree of freedom (with unit weights: the residual variance).
    pub reduced_chi2: f64,
}

impl PowerLaw {
    /// The law at `n`.
    pub fn at(&self, n: f64) -> f64 {
        self.a * n.powf(-self.b)
    }
}

/// Whether every point has a usable σ.
fn have_sigmas(points: &[Point]) -> bool {
    points.iter().all(|p| p.sigma.is_finite() && p.sigma > 0.0)
}

/// Weights: 1/σ², or, without σ, 1/(n^(−b))² (relative errors of a law with exponent b; the
/// amplitude cancels out of the fit).
fn weights(points: &[Point], b: f64) -> Vec<f64> {
    if have_sigmas(points) {
        points.iter().map(|p| 1.0 / (p.sigma * p.sigma)).collect()
    } else {
        points.iter().map(|p| p.n.powf(2.0 * b)).collect()
    }
}

fn check(points: &[Point], needed: usize, what: &str) -> Result<()> {
    if points.len() < needed {
        return Err(AnalysisError::TooFewPoints {
            what: what.to_string(),
            needed,
            got: points.len(),
        });
    }
    if let Some(p) = points
        .iter()
        .find(|p| !(p.n.is_finite() && p.n > 0.0 && p.y.is_finite()))
    {
        return Err(AnalysisError::Degenerate {
            what: what.to_string(),
            why: format!("a point is not finite or has n ≤ 0: {p:?}"),
        });
    }
    Ok(())
}

/// y = a n^(−b) and its gradient in (a, b).
fn power(n: f64, a: f64, b: f64) -> (f64, [f64; 2]) {
    let f = n.powf(-b);
    (a * f, [f, -a * f * n.ln()])
}

/// Fit y = a n^(−b) with b fixed (b = 1: the paper's 1/(C n)); a is linear, so this is exact.
pub fn fixed_exponent(points: &[Point], b: f64, what: &str) -> Result<PowerLaw> {
    check(points, 1, what)?;
    let w = DVector::from_vec(weights(points, b));
    let design = DMatrix::from_fn(points.len(), 1, |i, _| points[i].n.powf(-b));
    let y = DVector::from_iterator(points.len(), points.iter().map(|p| p.y));
    let s = lsq::linear(&design, &y, &w)
        .ok_or_else(|| degenerate(what, "the points do not determine a"))?;
    let dof = points.len().saturating_sub(1);
    let reduced_chi2 = if dof > 0 { s.chi2 / dof as f64 } else { 0.0 };
    let scale = scale(reduced_chi2, have_sigmas(points));
    Ok(PowerLaw {
        a: s.params[0],
        a_se: (scale * s.covariance[(0, 0)]).sqrt(),
        b,
        b_se: 0.0,
        b_fixed: true,
        points: points.len(),
        reduced_chi2,
    })
}

fn degenerate(what: &str, why: &str) -> AnalysisError {
    AnalysisError::Degenerate {
        what: what.to_string(),
        why: why.to_string(),
    }
}

/// The covariance scale: χ²_red when no σ was given (the scatter is the only error measure),
/// else χ²_red when it exceeds 1.
fn scale(reduced_chi2: f64, sigmas: bool) -> f64 {
    if sigmas {
        reduced_chi2.max(1.0)
    } else {
        reduced_chi2
    }
}

/// Fit y = a n^(−b), a and b free, by Levenberg–Marquardt from the log-log line through the
/// positive points (or a = mean(y n), b = 1 when fewer than two are positive).
pub fn power_law(points: &[Point], what: &str) -> Result<PowerLaw> {
    check(points, 3, what)?;
    let (a0, b0) = initial_guess(points);
    let sigmas = have_sigmas(points);
    let (x, y): (Vec<f64>, Vec<f64>) = points.iter().map(|p| (p.n, p.y)).unzip();
    let model = |n: f64, p: &DVector<f64>| {
        let (f, g) = power(n, p[0], p[1]);
        (f, DVector::from_row_slice(&g))
    };
    // Without σ the weights follow the fit's exponent (relative errors).
    let w = |p: &DVector<f64>| DVector::from_vec(weights(points, p[1]));
    let s =
        lsq::nonlinear(&x, &y, &model, &w, DVector::from_vec(vec![a0, b0])).ok_or_else(|| {
            degenerate(
                what,
                "the power-law fit did not converge (the points do not determine a and b)",
            )
        })?;
    let reduced_chi2 = s.chi2 / (points.len() - 2) as f64;
    let k = scale(reduced_chi2, sigmas);
    Ok(PowerLaw {
        a: s.params[0],
        a_se: (k * s.covariance[(0, 0)]).sqrt(),
        b: s.params[1],
        b_se: (k * s.covariance[(1, 1)]).sqrt(),
        b_fixed: false,
        points: points.len(),
        reduced_chi2,
    })
}

/// X_n = 1/(C (n + n₀)): the paper's recursion X_{n+1} = X_n − C X_n² solved at finite n (its
/// 1/(C n) is the large-n limit; n₀ carries the start). 1/X_n is a line C n + C n₀.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RecursionLaw {
    /// C.
    pub c: f64,
    /// Its standard error.
    pub c_se: f64,
    /// The offset n₀.
    pub n0: f64,
    /// Its standard error.
    pub n0_se: f64,
    /// The correlation of C and n₀ in the fit.
    pub correlation: f64,
    /// Points fitted.
    pub points: usize,
    /// χ² per degree of freedom.
    pub reduced_chi2: f64,
}

impl RecursionLaw {
    /// X at `n`.
    pub fn at(&self, n: f64) -> f64 {
        1.0 / (self.c * (n + self.n0))
    }
}

/// Fit X_n = 1/(C (n + n₀)) in linear space (noisy X_n near zero or below count as they are),
/// weighted by 1/σ² (or relative errors without σ), from the straight line 1/X_n = C n + C n₀
/// through the positive points.
pub fn recursion_law(points: &[Point], what: &str) -> Result<RecursionLaw> {
    check(points, 3, what)?;
    let positive: Vec<&Point> = points.iter().filter(|p| p.y > 0.0).collect();
    let start = if positive.len() >= 2 {
        let design = DMatrix::from_fn(
            positive.len(),
            2,
            |i, c| if c == 0 { positive[i].n } else { 1.0 },
        );
        let inv = DVector::from_iterator(positive.len(), positive.iter().map(|p| 1.0 / p.y));
        let w = DVector::from_iterator(positive.len(), positive.iter().map(|p| p.y.powi(4)));
        lsq::linear(&design, &inv, &w)
            .filter(|s| s.params[0] > 0.0)
            .map(|s| (s.params[0], s.params[1] / s.params[0]))
    } else {
        None
    };
    let n_min = points.iter().map(|p| p.n).fold(f64::INFINITY, f64::min);
    let (c0, n00) = match start {
        Some((c, n0)) if n0 > -n_min => (c, n0),
        _ => {
            let f = fixed_exponent(points, 1.0, what)?;
            if f.a.is_nan() || f.a <= 0.0 {
                return Err(degenerate(what, "the points do not fall with n: no C"));
            }
            (1.0 / f.a, 0.0)
        }
    };
    let sigmas = have_sigmas(points);
    let (x, y): (Vec<f64>, Vec<f64>) = points.iter().map(|p| (p.n, p.y)).unzip();
    // A model beyond its pole (n + n₀ ≤ 0) is refused as non-finite, so the fit stays on the
    // branch the data are on.
    let model = |n: f64, p: &DVector<f64>| {
        let m = n + p[1];
        if !(m > 0.0 && p[0] > 0.0) {
            return (f64::NAN, DVector::zeros(2));
        }
        let f = 1.0 / (p[0] * m);
        (f, DVector::from_vec(vec![-f / p[0], -f / m]))
    };
    let w = |p: &DVector<f64>| {
        DVector::from_iterator(
            points.len(),
            points.iter().map(|q| {
                if sigmas {
                    1.0 / (q.sigma * q.sigma)
                } else {
                    (p[0] * (q.n + p[1])).powi(2)
                }
            }),
        )
    };
    let s =
        lsq::nonlinear(&x, &y, &model, &w, DVector::from_vec(vec![c0, n00])).ok_or_else(|| {
            degenerate(
                what,
                "the fit of 1/(C (n + n₀)) did not converge (the points do not determine C and n₀)",
            )
        })?;
    let reduced_chi2 = s.chi2 / (points.len() - 2) as f64;
    let k = scale(reduced_chi2, sigmas);
    let (vc, vn, cov) = (
        k * s.covariance[(0, 0)],
        k * s.covariance[(1, 1)],
        k * s.covariance[(0, 1)],
    );
    Ok(RecursionLaw {
        c: s.params[0],
        c_se: vc.sqrt(),
        n0: s.params[1],
        n0_se: vn.sqrt(),
        correlation: cov / (vc * vn).sqrt(),
        points: points.len(),
        reduced_chi2,
    })
}

fn initial_guess(points: &[Point]) -> (f64, f64) {
    let positive: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.y > 0.0)
        .map(|p| (p.n.ln(), p.y.ln()))
        .collect();
    let fallback = || {
        let a = points.iter().map(|p| p.y * p.n).sum::<f64>() / points.len() as f64;
        (a, 1.0)
    };
    if positive.len() < 2 {
        return fallback();
    }
    let m = positive.len() as f64;
    let (sx, sy) = positive
        .iter()
        .fold((0.0, 0.0), |(sx, sy), (x, y)| (sx + x, sy + y));
    let (mx, my) = (sx / m, sy / m);
    let (sxx, sxy) = positive.iter().fold((0.0, 0.0), |(sxx, sxy), (x, y)| {
        (sxx + (x - mx).powi(2), sxy + (x - mx) * (y - my))
    });
    if sxx <= 0.0 {
        return fallback();
    }
    let slope = sxy / sxx;
    ((my - slope * mx).exp(), -slope)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exact(a: f64, b: f64, ns: impl Iterator<Item = u32>) -> Vec<Point> {
        ns.map(|n| Point {
            n: f64::from(n),
            y: a * f64::from(n).powf(-b),
            sigma: 0.0,
        })
        .collect()
    }

    #[test]
    fn exact_laws_are_recovered_to_round_off() {
        let f = power_law(&exact(1.18, 1.03, 1..20), "test").unwrap();
        assert!(
            (f.a - 1.18).abs() < 1e-9 && (f.b - 1.03).abs() < 1e-9,
            "{f:?}"
        );
        let f = fixed_exponent(&exact(0.02, 1.0, 1..10), 1.0, "test").unwrap();
        assert!((f.a - 0.02).abs() < 1e-15 && f.a_se < 1e-15, "{f:?}");
        // X_n = 1/(C (n + n₀)) with C = 400, n₀ = 0.8.
        let points: Vec<Point> = (1..8)
            .map(|n| Point {
                n: f64::from(n),
                y: 1.0 / (400.0 * (f64::from(n) + 0.8)),
                sigma: 0.0,
            })
            .collect();
        let r = recursion_law(&points, "test").unwrap();
        assert!(
            (r.c - 400.0).abs() < 1e-6 && (r.n0 - 0.8).abs() < 1e-9,
            "{r:?}"
        );
    }

    #[test]
    fn negative_values_count_instead_of_breaking_the_fit() {
        // Noise around a small law takes some points below zero; the fit still runs and uses all.
        let mut pts = exact(0.01, 1.0, 1..12);
        for (k, p) in pts.iter_mut().enumerate() {
            p.y += if k % 2 == 0 { 0.003 } else { -0.003 };
            p.sigma = 0.003;
        }
        assert!(pts.iter().any(|p| p.y < 0.0));
        let f = power_law(&pts, "test").unwrap();
        assert_eq!(f.points, pts.len());
        assert!(f.a.is_finite() && f.b.is_finite());
    }

    #[test]
    fn too_few_points_and_non_finite_values_are_errors() {
        assert!(matches!(
            power_law(&exact(1.0, 1.0, 1..3), "X_n"),
            Err(AnalysisError::TooFewPoints {
                needed: 3,
                got: 2,
                ..
            })
        ));
        let mut pts = exact(1.0, 1.0, 1..6);
        pts[2].y = f64::NAN;
        assert!(matches!(
            power_law(&pts, "X_n"),
            Err(AnalysisError::Degenerate { .. })
        ));
    }
}
