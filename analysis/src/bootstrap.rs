//! Intervals that respect how the data were made: a bootstrap over training trajectories.
//!
//! Each resample draws, for every μ, as many trajectories as it has, with replacement; a drawn
//! trajectory brings every measurement branched from it (all n, every rate and P_w), so the
//! correlations the fits ignore — X_n and X_{n+1} sharing Φ_{n+1}, consecutive D differences
//! sharing D_{n+1}, the rates of one μ sharing their trajectories and their A — are kept. Every
//! estimate of [`crate::laws`] is recomputed on each resample, and the interval is the central
//! percentile range of what it gives. Seeded: a rerun prints the same intervals.
//!
//! With few trajectories (the demo's 2–4) a percentile interval undercovers (its spread is the
//! sample's, which is (k − 1)/k of the population's); the synthetic tests measure the coverage
//! at the sizes the campaigns use, and the report states the number of trajectories beside it.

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
}

/// Values of one estimate over the resamples.
#[derive(Default, Clone)]
struct Samples(Vec<f64>);

impl Samples {
    fn push(&mut self, v: Option<f64>) {
        if let Some(v) = v.filter(|v| v.is_finite()) {
            self.0.push(v);
        }
    }
    /// The central `level` range, if at least half the resamples gave a value.
    fn interval(mut self, level: f64, resamples: usize) -> Option<Interval> {
        if self.0.len() < 2 || 2 * self.0.len() < resamples {
            return None;
        }
        self.0.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let x = p * (self.0.len() - 1) as f64;
            let (k, f) = (x.floor() as usize, x.fract());
            let next = self.0[(k + 1).min(self.0.len() - 1)];
            self.0[k] * (1.0 - f) + next * f
        };
        let tail = (1.0 - level) / 2.0;
        Some(Interval {
            lo: q(tail),
            hi: q(1.0 - tail),
        })
    }
}

/// One resample: each family's trajectories drawn with replacement.
fn resample(families: &[Family], rng: &mut ChaCha8Rng) -> Vec<Family> {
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
    let mut a = shape(&|_, _| 1);
    let mut points = shape(&|fi, gi| laws.groups[fi][gi].points.len());
    let (mut collapse_a, mut collapse_b) = (Samples::default(), Samples::default());
    let mut collapse_failures = 0;
    for _ in 0..options.resamples {
        let drawn = resample(families, &mut rng);
        let mut ignored = Vec::new();
        let r = estimate_laws(&drawn, false, &mut ignored);
        for (fi, t) in r.training.iter().enumerate() {
            c[fi].push(t.c());
            c_inverse[fi].push(t.c_inverse());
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
    let (level, n) = (options.level, options.resamples);
    // A family of one trajectory has nothing to resample.
    let single = |fi: usize| families[fi].trajectories.len() < 2;
    let finish = |s: Samples, fi: usize| {
        if single(fi) {
            None
        } else {
            s.interval(level, n)
        }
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
        collapse_a: collapse_a.interval(level, n),
        collapse_b: collapse_b.interval(level, n),
        collapse_failures,
    }
}
