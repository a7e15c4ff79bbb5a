//! A setting's error against its knob's reference from paired runs: the same seeds at both, so
//! that each difference compares one realization's pack with itself. A DEM pack is chaotic, so
//! a change of dt or tolerance still decorrelates the pair by the end of a run: the paired
//! differences then carry the seed-to-seed spread, √2 times over, and an error is only
//! resolved where their mean stands out of its standard error.

use serde::{Deserialize, Serialize};

/// The mean paired difference (setting − reference) over the seeds both ran, in units of
/// `scale` (1 for an absolute error, |the reference's mean| for a relative one).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairedError {
    /// Mean of the differences.
    pub mean: f64,
    /// Its standard error over the pairs (0 with a single pair).
    pub se: f64,
    /// Pairs.
    pub pairs: usize,
}

/// How an error reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reading {
    /// Every pair equal: no error at all (the reference itself, or a knob that changes nothing).
    Zero,
    /// |mean| at least twice its standard error: a value with its uncertainty.
    Resolved {
        /// |mean|.
        value: f64,
        /// Its standard error.
        se: f64,
    },
    /// Not resolved: below this bound, |mean| + 2 se (infinite with a single pair).
    Below(f64),
}

impl PairedError {
    /// From (setting, reference) pairs; None without a pair or with a non-finite value.
    pub fn from_pairs(pairs: &[(f64, f64)], scale: f64) -> Option<PairedError> {
        let d: Vec<f64> = pairs.iter().map(|(x, r)| (x - r) / scale).collect();
        let e = shearcell_analysis::stats::estimate(&d)?;
        Some(PairedError {
            mean: e.mean,
            se: e.se,
            pairs: e.count,
        })
    }

    /// Zero, a resolved value, or an upper bound.
    pub fn reading(&self) -> Reading {
        if self.mean == 0.0 && self.se == 0.0 {
            Reading::Zero
        } else if self.pairs > 1 && self.mean.abs() >= 2.0 * self.se {
            Reading::Resolved {
                value: self.mean.abs(),
                se: self.se,
            }
        } else if self.pairs > 1 {
            Reading::Below(self.mean.abs() + 2.0 * self.se)
        } else {
            Reading::Below(f64::INFINITY)
        }
    }

    /// The largest error consistent with the pairs: the resolved value plus two standard
    /// errors, or the bound (what a budget must assume).
    pub fn at_most(&self) -> f64 {
        match self.reading() {
            Reading::Zero => 0.0,
            Reading::Resolved { value, se } => value + 2.0 * se,
            Reading::Below(bound) => bound,
        }
    }
}

/// Realizations whose mean reaches a standard uncertainty of `target` where each run has the
/// seed-to-seed spread `spread` and the setting a systematic error of at most `bias`:
/// R = ⌈spread² / (target² − bias²)⌉; None where the bias alone exceeds the target.
pub fn realizations_for(target: f64, bias: f64, spread: f64) -> Option<u64> {
    let room = target * target - bias * bias;
    (room > 0.0 && spread.is_finite()).then(|| ((spread * spread / room).ceil() as u64).max(1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_read_as_zero_values_or_bounds() {
        let same = PairedError::from_pairs(&[(1.0, 1.0), (2.0, 2.0)], 1.0).unwrap();
        assert_eq!(same.reading(), Reading::Zero);
        // Differences 1.0, 1.2, 0.8: mean 1, se 0.2/√3 ≈ 0.115: resolved.
        let clear = PairedError::from_pairs(&[(2.0, 1.0), (3.2, 2.0), (3.8, 3.0)], 1.0).unwrap();
        match clear.reading() {
            Reading::Resolved { value, se } => {
                assert!((value - 1.0).abs() < 1e-12 && (se - 0.2 / 3f64.sqrt()).abs() < 1e-12);
            }
            r => panic!("{r:?}"),
        }
        // Differences +1, −1: mean 0, se 1: below 2.
        let noise = PairedError::from_pairs(&[(2.0, 1.0), (0.0, 1.0)], 1.0).unwrap();
        assert_eq!(noise.reading(), Reading::Below(2.0));
        assert_eq!(noise.at_most(), 2.0);
        // Relative: scaled by the reference's magnitude.
        let rel = PairedError::from_pairs(&[(1.1, 1.0), (2.2, 2.0)], 2.0).unwrap();
        assert!((rel.mean - 0.075).abs() < 1e-12);
        let one = PairedError::from_pairs(&[(1.1, 1.0)], 1.0).unwrap();
        assert_eq!(one.reading(), Reading::Below(f64::INFINITY));
        assert!(PairedError::from_pairs(&[], 1.0).is_none());
    }

    #[test]
    fn the_realizations_a_target_needs() {
        // spread 1, no bias, target 0.5: 4 runs; a bias of 0.3 leaves 0.4² of room: 7.
        assert_eq!(realizations_for(0.5, 0.0, 1.0), Some(4));
        assert_eq!(realizations_for(0.5, 0.3, 1.0), Some(7));
        assert_eq!(realizations_for(0.5, 0.5, 1.0), None);
        assert_eq!(realizations_for(0.5, 0.0, 0.1), Some(1));
    }
}
