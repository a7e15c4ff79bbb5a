//! Intervals that respect how the data were made: a bootstrap over training trajectories.
//!
//! Each resample draws, for every μ, as many trajectories as it has, with replacement; a drawn
//! trajectory brings every measurement branched from it (all n, every rate and P_w), so the
//! correlations the fits ignore — X_n and X_{n+1} sharing Φ_{n+1}, consecutive D differences
//! sharing D_{n+1}, the rates of one μ sharing their trajectories and their A — are kept. Every
//! estimate of [`crate::laws`] is recomputed on each resample, and the interval is the central
//! percentile range of what it gives. Seeded: a rerun prints the same intervals.
//!
//! With k trajectories a plain percentile interval undercovers: its spread is the sample's,
//! (k − 1)/k of the population's variance, and a mean of k values has Student's tails, not
//! normal ones (at k = 12 a nominal 90% covers about 85%, measured in tests/laws.rs). So the
//! interval is Hesterberg's *expanded* percentile interval: the percentiles taken at the tail
//! α′/2 = Φ(−√(k/(k−1)) t_{k−1}(α/2)) instead of α/2, k the trajectories that make the
//! estimate (a family's for its C, A and points; every contributing family's for the collapse). With 2 or 3 trajectories (the demo) no resampling fixes
//! what is not there: the intervals are reported, and the report gives k beside them.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::laws::{estimate_laws, Family, Laws};

/// How the bootstrap runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Options {
    /// Resamples. Default 1000.
    pub resamples: usize,
    /// Seed of the resampling. Default 1.
    pub seed: u64,
    /// Central probability of the intervals. Default 0.9.
    pub level: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            resamples: 1000,
            seed: 1,
            level: 0.9,
        }
    }
}

/// A percentile interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Interval {
    /// Whether `x` lies in it.
    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }
}

/// Intervals of every estimate, in the layout of [`Laws`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Intervals {
    /// The options used.
    pub options: Options,
    /// C of the recursion form, per family.
    pub c: Vec<Option<Interval>>,
    /// C of the 1/(C n) law, per family.
    pub c_inverse: Vec<Option<Interval>>,
    /// The free exponent b of X_n = a n^(−b), per family (the paper's law has b = 1).
    pub x_exponent: Vec<Option<Interval>>,
    /// A, per family and group.
    pub a: Vec<Vec<Option<Interval>>>,
    /// A[D_{n+1} − D_n], per family, group and point (in the order of the laws' points).
    pub points: Vec<Vec<Vec<Option<Interval>>>>,
    /// The collapse's amplitude and exponent.
    pub collapse_a: Option<Interval>,
    /// The collapse's exponent.
    pub collapse_b: Option<Interval>,
    /// Resamples in which the collapse could not be fitted (left out of its intervals).
    pub collapse_failures: usize,
    /// The free law over n ≥ 2: amplitude and exponent.
    pub from_n2_a: Option<Interval>,
    /// Its exponent.
    pub from_n2_b: Option<Interval>,
    /// The finite-n form's amplitude.
    pub finite_n_a: Option<Interval>,
    /// The share of resamples in which the finite-n form has the lower AIC (None without both
    /// forms on the data).
    pub finite_n_preferred: Option<f64>,
}

/// Values of one estimate over the resamples.
#[derive(Default, Clone)]
pub(crate) struct Samples(Vec<f64>);

impl Samples {
    pub(crate) fn push(&mut self, v: Option<f64>) {
        if let Some(v) = v.filter(|v| v.is_finite()) {
            self.0.push(v);
        }
    }
    /// The central range between the `tail` and 1 − `tail` quantiles, if at least half the
    /// resamples gave a value.
    pub(crate) fn interval(self, tail: f64, resamples: usize) -> Option<Interval> {
        self.between(tail, 1.0 - tail, resamples)
    }

    /// Efron's bias-corrected percentile interval around `estimate` (the value on the data):
    /// z₀ = Φ⁻¹(fraction of resamples below it), the ends at Φ(2 z₀ ∓ z), with z the normal
    /// quantile of `level` widened by √(k/(k−1)) for the bootstrap's variance (k trajectories).
    /// Where the resamples centre off the estimate (a nonlinear fit's bias) it shifts the
    /// interval the other way; with z₀ = 0 it is the variance-corrected percentile interval.
    pub(crate) fn bias_corrected(
        self,
        estimate: f64,
        level: f64,
        k: usize,
        resamples: usize,
    ) -> Option<Interval> {
        let m = self.0.len() as f64;
        let below = self.0.iter().filter(|&&v| v < estimate).count() as f64
            + 0.5 * self.0.iter().filter(|&&v| v == estimate).count() as f64;
        let p0 = (below / m).clamp(1.0 / (m + 1.0), m / (m + 1.0));
        let z0 = normal_quantile(p0);
        let z = -normal_quantile(expanded_tail(level, k));
        self.between(
            normal_cdf(2.0 * z0 - z),
            normal_cdf(2.0 * z0 + z),
            resamples,
        )
    }

    /// The range between the `lo` and `hi` quantiles, if at least half the resamples gave a
    /// value.
    fn between(mut self, lo: f64, hi: f64, resamples: usize) -> Option<Interval> {
        if self.0.len() < 2 || 2 * self.0.len() < resamples {
            return None;
        }
        self.0.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let x = p.clamp(0.0, 1.0) * (self.0.len() - 1) as f64;
            let (k, f) = (x.floor() as usize, x.fract());
            let next = self.0[(k + 1).min(self.0.len() - 1)];
            self.0[k] * (1.0 - f) + next * f
        };
        Some(Interval {
            lo: q(lo),
            hi: q(hi),
        })
    }
}

/// One resample: each family's trajectories drawn with replacement.
pub(crate) fn resample(families: &[Family], rng: &mut ChaCha8Rng) -> Vec<Family> {
    families
        .iter()
        .map(|f| {
            let k = f.trajectories.len();
            Family {
                trajectories: (0..k)
                    .map(|_| f.trajectories[rng.gen_range(0..k)].clone())
                    .collect(),
                ..f.clone()
            }
        })
        .collect()
}

/// Bootstrap every estimate of `laws` (computed on `families`).
pub fn bootstrap(families: &[Family], laws: &Laws, options: Options) -> Intervals {
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let shape = |f: &dyn Fn(usize, usize) -> usize| -> Vec<Vec<Vec<Samples>>> {
        laws.groups
            .iter()
            .enumerate()
            .map(|(fi, gs)| {
                gs.iter()
                    .enumerate()
                    .map(|(gi, _)| vec![Samples::default(); f(fi, gi)])
                    .collect()
            })
            .collect()
    };
    let mut c = vec![Samples::default(); families.len()];
    let mut c_inverse = vec![Samples::default(); families.len()];
    let mut x_exponent = vec![Samples::default(); families.len()];
    let mut a = shape(&|_, _| 1);
    let mut points = shape(&|fi, gi| laws.groups[fi][gi].points.len());
    let (mut collapse_a, mut collapse_b) = (Samples::default(), Samples::default());
    let mut collapse_failures = 0;
    let (mut from_n2_a, mut from_n2_b) = (Samples::default(), Samples::default());
    let mut finite_n_a = Samples::default();
    let (mut finite_n_wins, mut compared) = (0usize, 0usize);
    // X_n's free fit, only where the data had one (its exponent's interval).
    let with_free = laws.training.iter().any(|t| t.free.is_some());
    for _ in 0..options.resamples {
        let drawn = resample(families, &mut rng);
        let mut ignored = Vec::new();
        let r = estimate_laws(&drawn, with_free, &mut ignored);
        for (fi, t) in r.training.iter().enumerate() {
            c[fi].push(t.c());
            c_inverse[fi].push(t.c_inverse());
            x_exponent[fi].push(t.free.map(|f| f.b));
        }
        for (fi, groups) in laws.groups.iter().enumerate() {
            for (gi, g) in groups.iter().enumerate() {
                let same = r.groups[fi].iter().find(|x| x.group == g.group);
                a[fi][gi][0].push(same.map(|x| x.a));
                for (pi, p) in g.points.iter().enumerate() {
                    let value = same
                        .and_then(|x| x.points.iter().find(|q| q.n == p.n))
                        .map(|q| q.y);
                    points[fi][gi][pi].push(value);
                }
            }
        }
        if laws.forms.from_n2.is_some() {
            from_n2_a.push(r.forms.from_n2.map(|f| f.a));
            from_n2_b.push(r.forms.from_n2.map(|f| f.b));
        }
        if laws.forms.finite_n.is_some() {
            finite_n_a.push(r.forms.finite_n.map(|f| f.a));
        }
        if let Some(wins) = r.forms.finite_n_preferred() {
            compared += 1;
            finite_n_wins += usize::from(wins);
        }
        if laws.collapse.is_some() {
            match r.collapse {
                Some(f) => {
                    collapse_a.push(Some(f.a));
                    collapse_b.push(Some(f.b));
                }
                None => collapse_failures += 1,
            }
        }
    }
    let n = options.resamples;
    let tail_of = |k: usize| expanded_tail(options.level, k);
    // A family of one trajectory has nothing to resample.
    let finish = |s: Samples, fi: usize| {
        let k = families[fi].trajectories.len();
        if k < 2 {
            None
        } else {
            s.interval(tail_of(k), n)
        }
    };
    // The collapse is a function of every contributing family's trajectories together.
    let pooled: usize = laws
        .groups
        .iter()
        .zip(families)
        .filter(|(g, _)| !g.is_empty())
        .map(|(_, f)| f.trajectories.len())
        .sum();
    let pooled_interval = |s: Samples| {
        (pooled >= 2)
            .then(|| s.interval(tail_of(pooled), n))
            .flatten()
    };
    Intervals {
        options,
        c: c.into_iter()
            .enumerate()
            .map(|(fi, s)| finish(s, fi))
            .collect(),
        c_inverse: c_inverse
            .into_iter()
            .enumerate()
            .map(|(fi, s)| finish(s, fi))
            .collect(),
        x_exponent: x_exponent
            .into_iter()
            .enumerate()
            .map(|(fi, s)| finish(s, fi))
            .collect(),
        a: a.into_iter()
            .enumerate()
            .map(|(fi, gs)| {
                gs.into_iter()
                    .map(|mut v| finish(v.remove(0), fi))
                    .collect()
            })
            .collect(),
        points: points
            .into_iter()
            .enumerate()
            .map(|(fi, gs)| {
                gs.into_iter()
                    .map(|ps| ps.into_iter().map(|s| finish(s, fi)).collect())
                    .collect()
            })
            .collect(),
        collapse_a: (pooled >= 2)
            .then(|| collapse_a.interval(tail_of(pooled), n))
            .flatten(),
        collapse_b: (pooled >= 2)
            .then(|| collapse_b.interval(tail_of(pooled), n))
            .flatten(),
        collapse_failures,
        from_n2_a: pooled_interval(from_n2_a),
        from_n2_b: pooled_interval(from_n2_b),
        finite_n_a: pooled_interval(finite_n_a),
        finite_n_preferred: (compared > 0).then(|| finite_n_wins as f64 / compared as f64),
    }
}

/// The tail α′/2 of Hesterberg's expanded percentile interval of central probability `level`
/// with `k` ≥ 2 samples: Φ(−√(k/(k−1)) t_{k−1}(α/2)).
pub(crate) fn expanded_tail(level: f64, k: usize) -> f64 {
    let alpha_half = (1.0 - level) / 2.0;
    let nu = (k - 1) as f64;
    let t = student_t_quantile(1.0 - alpha_half, nu);
    normal_cdf(-(k as f64 / nu).sqrt() * t)
}

/// Φ(x), from erfc (Abramowitz & Stegun 7.1.26 on |x|/√2: absolute error below 1.5e-7).
fn normal_cdf(x: f64) -> f64 {
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erfc = poly * (-z * z).exp();
    if x >= 0.0 {
        1.0 - 0.5 * erfc
    } else {
        0.5 * erfc
    }
}

/// The normal quantile Φ⁻¹(p), by bisection on [`normal_cdf`] (to 1e-10).
fn normal_quantile(p: f64) -> f64 {
    let (mut lo, mut hi) = (-10.0, 10.0);
    while hi - lo > 1e-10 {
        let mid = 0.5 * (lo + hi);
        if normal_cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Student's t quantile with ν degrees of freedom: ν = 1 and 2 in closed form, else the
/// Cornish–Fisher expansion in 1/ν (Abramowitz & Stegun 26.7.5; at ν = 3 within 0.5% of the
/// 95% quantile, closer for larger ν).
fn student_t_quantile(p: f64, nu: f64) -> f64 {
    if nu <= 1.0 {
        return (std::f64::consts::PI * (p - 0.5)).tan();
    }
    if nu <= 2.0 {
        let a = 4.0 * p * (1.0 - p);
        return (2.0 * p - 1.0) * (2.0 / a).sqrt();
    }
    let z = normal_quantile(p);
    let (z2, z3) = (z * z, z * z * z);
    let (z5, z7, z9) = (z3 * z2, z3 * z2 * z2, z3 * z3 * z3);
    z + (z3 + z) / (4.0 * nu)
        + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * nu * nu)
        + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * nu.powi(3))
        + (79.0 * z9 + 776.0 * z7 + 1482.0 * z5 - 1920.0 * z3 - 945.0 * z) / (92160.0 * nu.powi(4))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_the_tables() {
        assert!((normal_quantile(0.95) - 1.644_854).abs() < 1e-5);
        // Student's t, 95%: ν = 1, 2, 3, 11, 30 (standard tables).
        for (nu, t) in [
            (1.0, 6.3138),
            (2.0, 2.9200),
            (3.0, 2.3534),
            (11.0, 1.7959),
            (30.0, 1.6973),
        ] {
            let got = student_t_quantile(0.95, nu);
            assert!((got - t).abs() < 0.012 * t, "ν = {nu}: {got} against {t}");
        }
        // The expanded tail is below the nominal 5% and tends to it with k.
        let tails: Vec<f64> = [3, 12, 1000]
            .iter()
            .map(|&k| expanded_tail(0.9, k))
            .collect();
        assert!(tails[0] < tails[1] && tails[1] < tails[2] && (tails[2] - 0.05).abs() < 1e-3);
    }
}
