//! Whether a law is resolved by the runs behind it, by rules fixed before any result they judge
//! (issue 32, item 3): a law whose estimate is not identified is reported as `not resolved`,
//! with the reason, and never printed as a fitted value beside the paper's.
//!
//! - **C of X_n = 1/(C (n + n₀))**: not resolved without a bootstrap interval; where the pack
//!   stopped compacting (the largest n's X_n is zero within [`ZERO_WITHIN_SE`] standard
//!   errors: the recursion then runs to n₀ → −1 and C → ∞); where n₀ is within
//!   [`N0_NEAR_MINUS_ONE`] of −1 (the same degeneracy, seen in the fit); where C's interval
//!   reaches zero or spans more than a factor [`MAX_SPAN_FACTOR`].
//! - **The free exponent b of X_n = a n^(−b)** (the paper's Fig. 2: b = 1): not resolved
//!   without a fit or an interval, where the pack stopped compacting (as for C), or where the
//!   interval is wider than [`MAX_EXPONENT_WIDTH`].
//! - **The collapse a n^(−b)**, and its form without n = 1: not resolved without its intervals;
//!   where the amplitude's interval reaches zero or spans more than a factor [`MAX_SPAN_FACTOR`];
//!   where the exponent's interval is wider than [`MAX_EXPONENT_WIDTH`] (it cannot tell n^−0.5
//!   from n^−1.5).
//! - **The finite-n form a/(n + n₀)**: not resolved without a fit or an interval of a, or where
//!   a's interval reaches zero or spans more than a factor [`MAX_SPAN_FACTOR`].
//! - **Every form of the collapse** also needs the C of every μ it scales: its points are D
//!   differences times A = Φ_∞ C/(1 + D_∞), so where C is not resolved neither is their scale.
//!   With a single group a scale does not change the exponent, so a power law whose exponent
//!   passes its rule is then resolved in its exponent only ([`Resolution::ExponentOnly`]); with
//!   several groups their relative scales shape the pooled fit, and the law is not resolved.
//!
//! The rules for X_n's free exponent, the form without n = 1, the finite-n form and the scale
//! were added on 2026-12-25, before the decisive campaign (campaigns/paper-mu0.1) had a result.

use serde::Serialize;

use crate::bootstrap::Interval;
use crate::fit::RecursionLaw;
use crate::pipeline::{Collapse, SeriesPoint, Training};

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
    /// A power law whose exponent is resolved and whose amplitude is not (a single group's
    /// collapse where C is not resolved: its scale does not change the exponent). The exponent
    /// may be quoted, the amplitude not.
    ExponentOnly {
        /// Why the amplitude is not resolved.
        why: String,
    },
}

impl Resolution {
    /// True when resolved in full (an exponent-only verdict is not).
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
fn stopped_compacting(x: &[SeriesPoint], consequence: &str) -> Option<Resolution> {
    let last = x.last()?;
    let v = &last.value;
    (v.mean.abs() <= ZERO_WITHIN_SE * v.se).then(|| {
        Resolution::not(format!(
            "the largest n's X_{} = {:.2e} ± {:.1e} is zero within {ZERO_WITHIN_SE} standard errors (the pack stopped compacting, or noise hides it): {consequence}",
            last.n, v.mean, v.se
        ))
    })
}

/// C of the comparison law X_n = 1/(C n), from X_n and its interval: the rules of [`of_c`]
/// without the recursion's n₀.
pub fn of_c_inverse(x: &[SeriesPoint], interval: Option<&Interval>) -> Resolution {
    if let Some(r) = stopped_compacting(x, "C is not pinned") {
        return r;
    }
    let Some(i) = interval else {
        return Resolution::not("C of 1/(C n) has no bootstrap interval".to_string());
    };
    span_fails("C of 1/(C n)", i).map_or(Resolution::Resolved, Resolution::not)
}

/// The free exponent of one μ's X_n, from X_n, the free fit and the exponent's interval.
pub fn of_x_exponent(
    x: &[SeriesPoint],
    free: Option<&crate::fit::PowerLaw>,
    interval: Option<&Interval>,
) -> Resolution {
    if free.is_none() {
        return Resolution::not("no fit of X_n = a n^(−b)".to_string());
    }
    if let Some(r) = stopped_compacting(x, "X_n's decay is not followed to its end") {
        return r;
    }
    let Some(i) = interval else {
        return Resolution::not("X_n's exponent has no bootstrap interval".to_string());
    };
    exponent_fails(i).map_or(Resolution::Resolved, Resolution::not)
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
    if let Some(r) = stopped_compacting(x, "C is not pinned") {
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

/// A power law a n^(−b) named `name`, from its amplitude's and exponent's intervals.
fn of_power_law(name: &str, a: Option<&Interval>, b: Option<&Interval>) -> Resolution {
    let (Some(a), Some(b)) = (a, b) else {
        return Resolution::not(format!("{name} has no bootstrap interval"));
    };
    if let Some(why) = span_fails("the amplitude", a) {
        return Resolution::not(why);
    }
    exponent_fails(b).map_or(Resolution::Resolved, Resolution::not)
}

/// The collapse, from its intervals.
pub fn of_collapse(c: &Collapse) -> Resolution {
    of_power_law("the collapse", c.a_interval.as_ref(), c.b_interval.as_ref())
}

/// The collapse's free law without n = 1, from its intervals (the collapse's rules).
pub fn of_collapse_from_n2(c: &Collapse) -> Resolution {
    if c.from_n2.is_none() {
        return Resolution::not("no fit without n = 1".to_string());
    }
    of_power_law(
        "the law without n = 1",
        c.from_n2_a_interval.as_ref(),
        c.from_n2_b_interval.as_ref(),
    )
}

/// Every form of the collapse `c` where its scale is not resolved ([`of_scale`]'s `why`), over
/// `groups` groups: the finite-n amplitude is not resolved; a power law over one group is
/// resolved in its exponent only, if that passes its rule; over several, neither is resolved.
pub fn unscaled(c: &mut Collapse, why: &str, groups: usize) {
    let power_law = |fitted: bool, b: Option<&Interval>| {
        if groups != 1 || !fitted {
            return Resolution::not(why.to_string());
        }
        match b {
            None => Resolution::not("the exponent has no bootstrap interval".to_string()),
            Some(b) => exponent_fails(b).map_or_else(
                || Resolution::ExponentOnly {
                    why: why.to_string(),
                },
                Resolution::not,
            ),
        }
    };
    c.resolution = power_law(true, c.b_interval.as_ref());
    c.from_n2_resolution = power_law(c.from_n2.is_some(), c.from_n2_b_interval.as_ref());
    c.finite_n_resolution = Resolution::not(why.to_string());
}

/// Why an exponent's interval leaves its law unresolved, if it does: wider than
/// [`MAX_EXPONENT_WIDTH`].
fn exponent_fails(b: &Interval) -> Option<String> {
    (b.hi - b.lo > MAX_EXPONENT_WIDTH).then(|| {
        format!(
            "the exponent's 90% interval [{:.2}, {:.2}] is wider than {MAX_EXPONENT_WIDTH}",
            b.lo, b.hi
        )
    })
}

/// Whether the C of μ = `friction` is resolved, so that A = Φ_∞ C/(1 + D_∞), the scale of its
/// groups' A[D_{n+1} − D_n], is (true for a μ without a training, which has no C to judge).
pub fn scale_resolved(training: &[Training], friction: Option<f64>) -> bool {
    training
        .iter()
        .find(|t| t.friction == friction)
        .is_none_or(|t| t.c_resolution.is_resolved())
}

/// Why the collapse's scale is not resolved, if it is not: the first of `frictions` (the μ of
/// its groups) whose C is not resolved.
pub fn of_scale(training: &[Training], frictions: &[Option<f64>]) -> Option<String> {
    frictions
        .iter()
        .find(|&&mu| !scale_resolved(training, mu))
        .map(|mu| {
            format!(
                "C of {} is not resolved (see its training), so neither is A = Φ_∞ C/(1 + D_∞), which scales the points",
                mu.map_or_else(|| "μ unknown".to_string(), |m| format!("μ = {m}"))
            )
        })
}

/// The finite-n form a/(n + n₀), from a's interval.
pub fn of_finite_n(c: &Collapse) -> Resolution {
    if c.finite_n.is_none() {
        return Resolution::not("no fit of a/(n + n₀)".to_string());
    }
    let Some(i) = &c.finite_n_a_interval else {
        return Resolution::not("a of a/(n + n₀) has no bootstrap interval".to_string());
    };
    span_fails("a", i).map_or(Resolution::Resolved, Resolution::not)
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
            from_n2_resolution: Resolution::Resolved,
            finite_n: None,
            finite_n_a_interval: None,
            finite_n_resolution: Resolution::Resolved,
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

        // The other forms by the same rules: the law without n = 1 by the collapse's, the
        // finite-n a by the span of its interval; without a fit, neither is resolved.
        let mut forms = ok.clone();
        assert!(!of_collapse_from_n2(&forms).is_resolved());
        assert!(!of_finite_n(&forms).is_resolved());
        forms.from_n2 = Some(ok.fit);
        forms.from_n2_a_interval = Some(interval(1.0, 1.4));
        forms.from_n2_b_interval = Some(interval(0.9, 1.2));
        forms.finite_n = Some(crate::laws::FiniteNLaw {
            a: 1.2,
            a_se: 0.1,
            points: 9,
            reduced_chi2: 1.0,
        });
        forms.finite_n_a_interval = Some(interval(1.0, 1.5));
        assert!(of_collapse_from_n2(&forms).is_resolved());
        assert!(of_finite_n(&forms).is_resolved());
        // The demo's μ = 0.5 alone: without n = 1, amplitude [8.0, 15267] and exponent [3.3,
        // 143]; a in [1.6, 4.5] resolves, [0.1, 4.5] does not.
        forms.from_n2_a_interval = Some(interval(7.995, 15266.6));
        assert!(
            matches!(of_collapse_from_n2(&forms), Resolution::NotResolved { why } if why.contains("spans a factor"))
        );
        forms.from_n2_a_interval = Some(interval(1.0, 1.4));
        forms.from_n2_b_interval = Some(interval(3.307, 143.36));
        assert!(
            matches!(of_collapse_from_n2(&forms), Resolution::NotResolved { why } if why.contains("wider than 1"))
        );
        forms.finite_n_a_interval = Some(interval(1.596, 4.521));
        assert!(of_finite_n(&forms).is_resolved());
        forms.finite_n_a_interval = Some(interval(0.1, 4.521));
        assert!(
            matches!(of_finite_n(&forms), Resolution::NotResolved { why } if why.contains("a's 90% interval"))
        );
        forms.finite_n_a_interval = None;
        assert!(!of_finite_n(&forms).is_resolved());

        // An unresolved scale (C): one group keeps a narrow exponent only, a wide one is not
        // resolved for its own reason; pooled groups are not resolved at all; a never is.
        let exponent_only =
            |r: &Resolution| matches!(r, Resolution::ExponentOnly { why } if why == "no C");
        let mut one = ok.clone();
        one.from_n2 = Some(ok.fit);
        one.from_n2_b_interval = Some(interval(3.3, 143.0));
        unscaled(&mut one, "no C", 1);
        assert!(exponent_only(&one.resolution), "{:?}", one.resolution);
        assert!(
            matches!(&one.from_n2_resolution, Resolution::NotResolved { why } if why.contains("wider than 1"))
        );
        assert!(!one.finite_n_resolution.is_resolved() && !exponent_only(&one.finite_n_resolution));
        let mut pooled = ok.clone();
        unscaled(&mut pooled, "no C", 4);
        assert_eq!(pooled.resolution, Resolution::not("no C".to_string()));
        assert_eq!(
            pooled.from_n2_resolution,
            Resolution::not("no C".to_string())
        );
    }
}
