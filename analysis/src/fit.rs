//! Power-law fits, y = a n^(−b), by weighted least squares in linear space, so that zero and
//! negative values (a difference of two noisy means can be either) count like any other point:
//! nothing is logged, nothing is dropped for its sign. Uncertainties are the standard errors of
//! the parameters from the covariance (JᵀWJ)⁻¹, scaled by the reduced χ² when it exceeds 1
//! (the scatter says the error bars were too small; scipy's `absolute_sigma=False` convention
//! otherwise). Points are weighted by 1/σ². With any σ missing or zero (a single realization) the
//! errors are taken as relative, σ ∝ the model's value (weights recomputed from the current fit
//! at each step), so that a power law spanning decades is not fitted to its largest points only.

use serde::Serialize;

use crate::error::{AnalysisError, Result};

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

/// Fit y = a n^(−b) with b fixed (b = 1: the paper's 1/(C n)); a is linear, so this is exact.
pub fn fixed_exponent(points: &[Point], b: f64, what: &str) -> Result<PowerLaw> {
    check(points, 1, what)?;
    let w = weights(points, b);
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (p, w) in points.iter().zip(&w) {
        let x = p.n.powf(-b);
        sxx += w * x * x;
        sxy += w * x * p.y;
    }
    let a = sxy / sxx;
    let chi2: f64 = points
        .iter()
        .zip(&w)
        .map(|(p, w)| w * (p.y - a * p.n.powf(-b)).powi(2))
        .sum();
    let dof = points.len().saturating_sub(1);
    let reduced_chi2 = if dof > 0 { chi2 / dof as f64 } else { 0.0 };
    let scale = scale(reduced_chi2, have_sigmas(points));
    Ok(PowerLaw {
        a,
        a_se: (scale / sxx).sqrt(),
        b,
        b_se: 0.0,
        b_fixed: true,
        points: points.len(),
        reduced_chi2,
    })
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
    let (mut a, mut b) = initial_guess(points);
    let sigmas = have_sigmas(points);
    // Without σ the weights follow the fit (relative errors); re-weighting converges in a few
    // rounds since the exponent moves little once the amplitude is right.
    let mut w = weights(points, b);
    let chi2 = |w: &[f64], a: f64, b: f64| -> f64 {
        points
            .iter()
            .zip(w)
            .map(|(p, w)| w * (p.y - a * p.n.powf(-b)).powi(2))
            .sum()
    };
    let mut lambda = 1e-3;
    let mut current = chi2(&w, a, b);
    let mut converged = false;
    for _ in 0..500 {
        if !sigmas {
            w = weights(points, b);
            current = chi2(&w, a, b);
        }
        // Normal equations of the linearised model: J = [n^−b, −a n^−b ln n].
        let (mut h, mut g) = ([[0.0f64; 2]; 2], [0.0f64; 2]);
        for (p, w) in points.iter().zip(&w) {
            let f = p.n.powf(-b);
            let j = [f, -a * f * p.n.ln()];
            let r = p.y - a * f;
            for k in 0..2 {
                g[k] += w * j[k] * r;
                for l in 0..2 {
                    h[k][l] += w * j[k] * j[l];
                }
            }
        }
        let damped = [
            [h[0][0] * (1.0 + lambda), h[0][1]],
            [h[1][0], h[1][1] * (1.0 + lambda)],
        ];
        let det = damped[0][0] * damped[1][1] - damped[0][1] * damped[1][0];
        if !(det.is_finite() && det.abs() > 0.0) {
            break;
        }
        let da = (damped[1][1] * g[0] - damped[0][1] * g[1]) / det;
        let db = (damped[0][0] * g[1] - damped[1][0] * g[0]) / det;
        let trial = chi2(&w, a + da, b + db);
        if trial.is_finite() && trial <= current {
            let small = da.abs() <= 1e-12 * a.abs().max(1e-300) && db.abs() <= 1e-12;
            a += da;
            b += db;
            let improvement = current - trial;
            current = trial;
            lambda = (lambda * 0.3).max(1e-12);
            if small || improvement <= 1e-15 * current.max(1e-300) {
                converged = true;
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e12 {
                // No step lowers χ²: at the minimum to machine precision.
                converged = true;
                break;
            }
        }
    }
    if !(converged && a.is_finite() && b.is_finite()) {
        return Err(AnalysisError::Degenerate {
            what: what.to_string(),
            why: "the power-law fit did not converge (the points do not determine a and b)"
                .to_string(),
        });
    }
    // Covariance at the minimum.
    let mut h = [[0.0f64; 2]; 2];
    for (p, w) in points.iter().zip(&w) {
        let f = p.n.powf(-b);
        let j = [f, -a * f * p.n.ln()];
        for k in 0..2 {
            for l in 0..2 {
                h[k][l] += w * j[k] * j[l];
            }
        }
    }
    let det = h[0][0] * h[1][1] - h[0][1] * h[1][0];
    if !(det.is_finite() && det > 0.0) {
        return Err(AnalysisError::Degenerate {
            what: what.to_string(),
            why: "the points do not determine both a and b (all at one n?)".to_string(),
        });
    }
    let dof = points.len() - 2;
    let reduced_chi2 = current / dof as f64;
    let s = scale(reduced_chi2, sigmas);
    Ok(PowerLaw {
        a,
        a_se: (s * h[1][1] / det).sqrt(),
        b,
        b_se: (s * h[0][0] / det).sqrt(),
        b_fixed: false,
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
