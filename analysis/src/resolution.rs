//! Whether a law is resolved by the runs behind it, by rules fixed before any result they judge
//! (issue 32, item 3): a law whose estimate is not identified is reported as `not resolved`,
//! with the reason, and never printed as a fitted value beside the paper's.
//!
//! - **C of X_n = 1/(C (n + n₀))**: not resolved without a bootstrap interval; where the pack
//!   stopped compacting (the largest n's X_n is zero within [`ZERO_WITHIN_SE`] standard
//!   errors: the recursion then runs to n₀ → −1 and C → ∞); where n₀ is within
//!   [`N0_NEAR_MINUS_ONE`] of −1 (the same degeneracy, seen in the fit); where C's interval
//!   reaches zero or spans more than a factor [`MAX_SPAN_FACTOR`].
//! - **The collapse a n^(−b)**: not resolved without its intervals; where the amplitude's
//!   interval reaches zero or spans more than a factor [`MAX_SPAN_FACTOR`]; where the exponent's
//!   interval is wider than [`MAX_EXPONENT_WIDTH`] (it cannot tell n^−0.5 from n^−1.5).

use serde::Serialize;

use crate::bootstrap::Interval;
use crate::fit::RecursionLaw;
use crate::pipeline::{Collapse, SeriesPoint};

/// An interval spanning more than this factor leaves its estimate unresolved.
pub const MAX_SPAN_FACTOR: f64 = 10.0;
/// An exponent interval wider than this leaves the collapse unresolved.
pub const MAX_EXPONENT_WIDTH: f64 = 1.0;
/// n₀ this close to −1 means the recursion form degenerates (the pack stops compacting).
pub const N0_NEAR_MINUS_ONE: f64 = 0.1;
/// A mean within this many standard errors of zero is zero.
pub const ZERO_WITHIN_SE: f64 = 2.0;

/// Whether a law is resolved, and if not why.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Resolution {
    /// Every rule holds: the value may be quoted.
    Resolved,
    /// A rule fails: the value is not quoted.
    NotResolved {
        /// Which rule, with the numbers.
        why: String,
    },
}

impl Resolution {
    /// True when resolved.
    pub fn is_resolved(&self) -> bool {
        matches!(self, Resolution::Resolved)
    }

    fn not(why: String) -> Resolution {
        Resolution::NotResolved { why }
    }
}

/// Why a positive quantity's interval leaves it unresolved, if it does.
fn span_fails(name: &str, i: &Interval) -> Option<String> {
    if i.lo <= 0.0 {
        Some(format!(
            "{name}'s 90% interval [{:.3e}, {:.3e}] reaches zero",
            i.lo, i.hi
        ))
    } else if i.hi / i.lo > MAX_SPAN_FACTOR {
        Some(format!(
            "{name}'s 90% interval [{:.3e}, {:.3e}] spans a factor {:.1} (more than {MAX_SPAN_FACTOR})",
            i.lo,
            i.hi,
            i.hi / i.lo
        ))
    } else {
        None
    }
}

/// Why the largest n's X_n leaves C unpinned, if it does: it is zero within
/// [`ZERO_WITHIN_SE`] standard errors.
fn stopped_compacting(x: &[SeriesPoint]) -> Option<Resolution> {
    let last = x.last()?;
    let v = &last.value;
    (v.mean.abs() <= ZERO_WITHIN_SE * v.se).then(|| {
        Resolution::not(format!(
            "the largest n's X_{} = {:.2e} ± {:.1e} is zero within {ZERO_WITHIN_SE} standard errors (the pack stopped compacting, or noise hides it): C is not pinned",
            last.n, v.mean, v.se
        ))
    })
}

/// C of the comparison law X_n = 1/(C n), from X_n and its interval: the rules of [`of_c`]
/// without the recursion's n₀.
pub fn of_c_inverse(x: &[SeriesPoint], interval: Option<&Interval>) -> Resolution {
    if let Some(r) = stopped_compacting(x) {
        return r;
    }
    let Some(i) = interval else {
        return Resolution::not("C of 1/(C n) has no bootstrap interval".to_string());
    };
    span_fails("C of 1/(C n)", i).map_or(Resolution::Resolved, Resolution::not)
}

/// C of one μ's training, from its X_n, its recursion fit and C's interval.
pub fn of_c(
    x: &[SeriesPoint],
    recursion: Option<&RecursionLaw>,
    interval: Option<&Interval>,
) -> Resolution {
    let Some(r) = recursion else {
        return Resolution::not("no fit of X_n = 1/(C (n + n₀))".to_string());
    };
    if let Some(r) = stopped_compacting(x) {
        return r;
    }
    if r.n0 <= -1.0 + N0_NEAR_MINUS_ONE {
        return Resolution::not(format!(
            "n₀ = {:.2} is within {N0_NEAR_MINUS_ONE} of −1: X_n falls faster than 1/n and C is not identified",
            r.n0
        ));
    }
    let Some(i) = interval else {
        return Resolution::not("C has no bootstrap interval".to_string());
    };
    span_fails("C", i).map_or(Resolution::Resolved, Resolution::not)
}

/// The collapse, from its intervals.
pub fn of_collapse(c: &Collapse) -> Resolution {
    let (Some(a), Some(b)) = (&c.a_interval, &c.b_interval) else {
        return Resolution::not("the collapse has no bootstrap interval".to_string());
    };
    if let Some(why) = span_fails("the amplitude", a) {
        return Resolution::not(why);
    }
    if b.hi - b.lo > MAX_EXPONENT_WIDTH {
        return Resolution::not(format!(
            "the exponent's 90% interval [{:.2}, {:.2}] is wider than {MAX_EXPONENT_WIDTH}",
            b.lo, b.hi
        ));
    }
    Resolution::Resolved
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::PowerLaw;
    use crate::stats::Estimate;

    fn point(n: u32, mean: f64, se: f64) -> SeriesPoint {
        SeriesPoint {
            n,
            value: Estimate { mean, se, count: 4 },
        }
    }

    fn recursion(n0: f64) -> RecursionLaw {
        RecursionLaw {
            c: 400.0,
            c_se: 50.0,
            n0,
            n0_se: 0.3,
            correlation: 0.0,
            points: 4,
            reduced_chi2: 1.0,
        }
    }

    fn interval(lo: f64, hi: f64) -> Interval {
        Interval { lo, hi }
    }

    #[test]
    fn c_is_resolved_only_where_every_rule_holds() {
        let x = [point(1, 2e-3, 2e-4), point(2, 1e-3, 2e-4)];
        let ok = of_c(&x, Some(&recursion(0.5)), Some(&interval(300.0, 600.0)));
        assert!(ok.is_resolved(), "{ok:?}");
        // The demo's μ = 0.1 at 100 disks: a pack that stopped compacting.
        let stopped = [point(1, 2e-3, 2e-4), point(2, 0.0, 1.7e-5)];
        let r = of_c(
            &stopped,
            Some(&recursion(-0.98)),
            Some(&interval(4412.0, 128159.0)),
        );
        assert!(
            matches!(&r, Resolution::NotResolved { why } if why.contains("zero within 2 standard errors"))
        );
        let r = of_c(&x, Some(&recursion(-0.95)), Some(&interval(300.0, 600.0)));
        assert!(matches!(&r, Resolution::NotResolved { why } if why.contains("n₀ = -0.95")));
        let r = of_c(&x, Some(&recursion(0.5)), Some(&interval(100.0, 1001.0)));
        assert!(matches!(&r, Resolution::NotResolved { why } if why.contains("factor 10.0")));
        let r = of_c(&x, Some(&recursion(0.5)), Some(&interval(-5.0, 1000.0)));
        assert!(matches!(&r, Resolution::NotResolved { why } if why.contains("reaches zero")));
        assert!(!of_c(&x, Some(&recursion(0.5)), None).is_resolved());
        assert!(!of_c(&x, None, Some(&interval(300.0, 600.0))).is_resolved());
    }

    /// The comparison law's C follows the same rules, less n₀ (the demo's μ = 0.1 figure had
    /// quoted C = 24620 ± 41381 for it).
    #[test]
    fn the_inverse_laws_c_is_resolved_only_where_its_rules_hold() {
        let x = [point(1, 2e-3, 2e-4), point(2, 1e-3, 2e-4)];
        assert!(of_c_inverse(&x, Some(&interval(300.0, 600.0))).is_resolved());
        let stopped = [point(1, 2e-3, 2e-4), point(2, 2.4e-5, 2.2e-5)];
        let r = of_c_inverse(&stopped, Some(&interval(300.0, 600.0)));
        assert!(
            matches!(&r, Resolution::NotResolved { why } if why.contains("zero within 2 standard errors"))
        );
        let r = of_c_inverse(&x, Some(&interval(2000.0, 130000.0)));
        assert!(matches!(&r, Resolution::NotResolved { why } if why.contains("C of 1/(C n)")));
        assert!(!of_c_inverse(&x, None).is_resolved());
    }

    #[test]
    fn the_collapse_is_resolved_only_with_a_narrow_exponent_and_a_bounded_amplitude() {
        let collapse = |a: Option<Interval>, b: Option<Interval>| Collapse {
            fit: PowerLaw {
                a: 1.2,
                a_se: 0.1,
                b: 1.0,
                b_se: 0.1,
                b_fixed: false,
                points: 9,
                reduced_chi2: 1.0,
            },
            a_interval: a,
            b_interval: b,
            resolution: Resolution::Resolved,
            from_n2: None,
            from_n2_a_interval: None,
            from_n2_b_interval: None,
            finite_n: None,
            finite_n_a_interval: None,
            aic_free: None,
            aic_finite_n: None,
            finite_n_preferred_share: None,
        };
        let ok = collapse(Some(interval(1.0, 1.4)), Some(interval(0.9, 1.2)));
        assert!(of_collapse(&ok).is_resolved());
        // The 400-disk reproduction: exponent interval [0.32, 2.7].
        let wide = collapse(Some(interval(0.52, 4.0)), Some(interval(0.32, 2.7)));
        assert!(
            matches!(of_collapse(&wide), Resolution::NotResolved { why } if why.contains("wider than 1"))
        );
        let amp = collapse(Some(interval(0.1, 4.0)), Some(interval(0.9, 1.2)));
        assert!(!of_collapse(&amp).is_resolved());
        assert!(!of_collapse(&collapse(None, Some(interval(0.9, 1.2)))).is_resolved());
    }
}
