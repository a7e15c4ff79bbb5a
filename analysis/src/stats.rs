//! Means with their standard errors over realizations.

use serde::Serialize;

/// A mean over realizations and its standard error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// The mean.
    pub mean: f64,
    /// Standard error of the mean: s/√k with the sample standard deviation s (0 for k = 1).
    pub se: f64,
    /// How many values.
    pub count: usize,
}

/// The mean and the sample variance (over k − 1; None below two values) of finite `values`.
fn mean_and_variance(values: &[f64]) -> Option<(f64, Option<f64>)> {
    let k = values.len();
    if k == 0 || values.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mean = values.iter().sum::<f64>() / k as f64;
    let var =
        (k > 1).then(|| values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (k - 1) as f64);
    Some((mean, var))
}

/// The mean and standard error of `values`; None for none (or any non-finite value). The one
/// standard error of the workspace (the analysis, the accuracy study's paired errors).
pub fn estimate(values: &[f64]) -> Option<Estimate> {
    let (mean, var) = mean_and_variance(values)?;
    let k = values.len();
    let se = var.map_or(0.0, |var| (var / k as f64).sqrt());
    Some(Estimate { mean, se, count: k })
}

/// The sample standard deviation of `values` (over k − 1): None below two values or with a
/// non-finite one.
pub fn sample_sd(values: &[f64]) -> Option<f64> {
    mean_and_variance(values)?.1.map(f64::sqrt)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standard_error_of_the_mean() {
        assert_eq!(estimate(&[]), None);
        assert_eq!(estimate(&[1.0, f64::NAN]), None);
        assert_eq!(estimate(&[2.0]).map(|e| (e.mean, e.se)), Some((2.0, 0.0)));
        // mean 2, sample variance 1, s.e. = 1/√3.
        let e = estimate(&[1.0, 2.0, 3.0]).unwrap();
        assert!((e.mean - 2.0).abs() < 1e-15 && (e.se - (1.0f64 / 3.0).sqrt()).abs() < 1e-15);
    }
}
