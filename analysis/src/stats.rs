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

/// The mean and standard error of `values`; None for none (or any non-finite value).
pub(crate) fn estimate(values: &[f64]) -> Option<Estimate> {
    let k = values.len();
    if k == 0 || values.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mean = values.iter().sum::<f64>() / k as f64;
    let se = if k > 1 {
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (k - 1) as f64;
        (var / k as f64).sqrt()
    } else {
        0.0
    };
    Some(Estimate { mean, se, count: k })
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
