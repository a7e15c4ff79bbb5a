//! The paper's two laws estimated from training trajectories, each trajectory with every shear
//! measurement branched from it (a lab run is its own trajectory):
//!
//! - **C**, per μ, from X_n = Φ_{n+1}(P_max) − Φ_n(P_max) (one difference per trajectory, then
//!   mean and standard error over trajectories), fitted two ways: the paper's recursion solved at
//!   finite n, X_n = 1/(C (n + n₀)) ([`fit::recursion_law`], **the one A uses**), and its
//!   large-n limit X_n = 1/(C n) ([`fit::fixed_exponent`]), which reads a finite-n offset as a
//!   smaller slope and so overestimates C (by about (1 + n₀/n̄)) and A with it.
//! - **A** = Φ_∞ C / (1 + D_∞) per (μ, γ̇, P_w), with Φ_∞ and D_∞ the largest measured n's
//!   Φ_n(P_w) and D_n (means over trajectories): the asymptotic state the paper's derivation
//!   assumes, bounded by what was measured.
//! - **A[D_{n+1} − D_n]**: D_{n+1} − D_n per trajectory (the two measurements branch from the
//!   same trajectory, so the difference is paired and their shared realization cancels), then
//!   the mean over trajectories times A; fitted as a n^(−b) per group and over every group
//!   together (the collapse).
//!
//! The points of these fits are correlated — X_n and X_{n+1} share Φ_{n+1}, consecutive
//! differences share D_{n+1}, the groups of one μ share their trajectories and A — so the fits'
//! own standard errors (which treat points as independent) are only a second column;
//! [`crate::bootstrap`] gives the intervals that account for it.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::fit::{self, Point, PowerLaw, RecursionLaw};
use crate::run::RecordedRun;
use crate::stats::{estimate, Estimate};

/// What a shear measurement contributes to the laws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShearValues {
    /// Φ_n(P_w).
    pub phi_before: f64,
    /// D_n = Φ_n(P_w)/Φ*_n − 1.
    pub dilatancy: f64,
}

/// (γ̇, P_w) of a group of measurements, as order-preserving keys and values.
#[derive(Debug, Clone, PartialEq, PartialOrd)]
pub struct GroupKey {
    /// γ̇, 1/s.
    pub shear_rate_per_s: f64,
    /// P_w, N/m.
    pub working_pressure_n_per_m: f64,
}

/// One training trajectory and the measurements branched from it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    /// Its name (the campaign's trajectory id, or the run's).
    pub name: String,
    /// Φ_n(P_max) by n.
    pub phi_at_max: BTreeMap<u32, f64>,
    /// Measurements by group (index into [`Family::groups`]) and n.
    pub shear: BTreeMap<usize, BTreeMap<u32, ShearValues>>,
}

/// The trajectories of one μ.
#[derive(Debug, Clone, PartialEq)]
pub struct Family {
    /// μ (None: not recorded).
    pub friction: Option<f64>,
    /// The (γ̇, P_w) groups measured, in order.
    pub groups: Vec<GroupKey>,
    /// The trajectories, by name.
    pub trajectories: Vec<Trajectory>,
}

/// Runs by μ, each μ's runs by trajectory.
pub fn families(runs: &[RecordedRun]) -> Vec<Family> {
    let mut by_mu: Vec<Family> = Vec::new();
    let mut runs: Vec<&RecordedRun> = runs.iter().collect();
    runs.sort_by(|a, b| {
        a.friction
            .partial_cmp(&b.friction)
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    for r in runs {
        let family = match by_mu.iter_mut().position(|f| f.friction == r.friction) {
            Some(k) => &mut by_mu[k],
            None => {
                by_mu.push(Family {
                    friction: r.friction,
                    groups: Vec::new(),
                    trajectories: Vec::new(),
                });
                let last = by_mu.len() - 1;
                &mut by_mu[last]
            }
        };
        let t = match family
            .trajectories
            .iter()
            .position(|t| t.name == r.realization)
        {
            Some(k) => k,
            None => {
                family.trajectories.push(Trajectory {
                    name: r.realization.clone(),
                    ..Trajectory::default()
                });
                family.trajectories.len() - 1
            }
        };
        family.trajectories[t]
            .phi_at_max
            .extend(r.phi_at_max.iter().copied());
        if let Some(s) = &r.shear {
            let key = GroupKey {
                shear_rate_per_s: r.protocol.shear_rate_per_s,
                working_pressure_n_per_m: r.protocol.working_pressure_n_per_m,
            };
            let g = match family.groups.iter().position(|k| *k == key) {
                Some(g) => g,
                None => {
                    family.groups.push(key);
                    family.groups.len() - 1
                }
            };
            family.trajectories[t].shear.entry(g).or_default().insert(
                r.n(),
                ShearValues {
                    phi_before: s.phi_before,
                    dilatancy: s.dilatancy(),
                },
            );
        }
    }
    for f in &mut by_mu {
        f.trajectories.sort_by(|a, b| a.name.cmp(&b.name));
    }
    by_mu
}

/// The training laws of one μ.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainingLaws {
    /// X_n by n: mean and standard error over trajectories.
    pub x: Vec<(u32, Estimate)>,
    /// X_n = 1/(C (n + n₀)): the C that A uses.
    pub recursion: Option<RecursionLaw>,
    /// X_n = a/n, C = 1/a: the large-n law.
    pub inverse: Option<PowerLaw>,
    /// X_n = a n^(−b), b free.
    pub free: Option<PowerLaw>,
}

impl TrainingLaws {
    /// C of the recursion form (the one A uses).
    pub fn c(&self) -> Option<f64> {
        self.recursion.map(|r| r.c)
    }
    /// C of the 1/(C n) law.
    pub fn c_inverse(&self) -> Option<f64> {
        self.inverse.filter(|f| f.a > 0.0).map(|f| 1.0 / f.a)
    }
}

/// X_n per trajectory, and its mean and standard error over them, by n.
fn x_series(family: &Family) -> Vec<(u32, Estimate)> {
    let mut x: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
    for t in &family.trajectories {
        for (&n, &phi) in &t.phi_at_max {
            if let Some(&next) = t.phi_at_max.get(&(n + 1)) {
                x.entry(n).or_default().push(next - phi);
            }
        }
    }
    x.into_iter()
        .filter_map(|(n, v)| estimate(&v).map(|e| (n, e)))
        .collect()
}

fn points(series: &[(u32, Estimate)]) -> Vec<Point> {
    series
        .iter()
        .map(|(n, e)| Point {
            n: f64::from(*n),
            y: e.mean,
            sigma: e.se,
        })
        .collect()
}

/// The training laws of `family` (the free-exponent fit only `with_free`); why a fit is missing
/// goes to `notes`.
fn training_laws(
    family: &Family,
    what: &str,
    with_free: bool,
    notes: &mut Vec<String>,
) -> TrainingLaws {
    let x = x_series(family);
    let p = points(&x);
    let mut note =
        |e: crate::AnalysisError, which: &str| notes.push(format!("no {which} fit: {e}"));
    let recursion = fit::recursion_law(&p, what)
        .map_err(|e| note(e, "1/(C (n + n₀))"))
        .ok();
    let inverse = fit::fixed_exponent(&p, 1.0, what)
        .map_err(|e| note(e, "1/(C n)"))
        .ok();
    let free = if with_free {
        fit::power_law(&p, what)
            .map_err(|e| note(e, "free-exponent"))
            .ok()
    } else {
        None
    };
    TrainingLaws {
        recursion,
        inverse,
        free,
        x,
    }
}

/// A[D_{n+1} − D_n] of one (μ, γ̇, P_w).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupLaws {
    /// Which group of the family.
    pub group: usize,
    /// Φ_∞: the largest measured n's Φ_n(P_w), mean over trajectories.
    pub phi_inf: f64,
    /// D_∞: the largest measured n's D_n.
    pub d_inf: f64,
    /// A = Φ_∞ C / (1 + D_∞).
    pub a: f64,
    /// A times the mean paired difference D_{n+1} − D_n, at n; σ: A times its standard error
    /// over trajectories.
    pub points: Vec<Point>,
    /// How many trajectories gave each point.
    pub pairs: Vec<usize>,
    /// Φ_{n+1}(P_w) − Φ_n(P_w) by n, paired within each trajectory: the derivation's step
    /// D_{n+1} − D_n ≈ D′ X_n assumes it equals X_n (the step at P_max).
    pub phi_w_steps: Vec<(u32, Estimate)>,
}

/// The scaling of every group of `family`, with C (of the recursion form) from its training.
fn group_laws<'a>(family: &'a Family, c: f64) -> Vec<GroupLaws> {
    let mut out = Vec::new();
    static NONE: BTreeMap<u32, ShearValues> = BTreeMap::new();
    for g in 0..family.groups.len() {
        let measured = |t: &'a Trajectory| -> &'a BTreeMap<u32, ShearValues> {
            t.shear.get(&g).unwrap_or(&NONE)
        };
        let Some(n_max) = family
            .trajectories
            .iter()
            .filter_map(|t| measured(t).keys().next_back().copied())
            .max()
        else {
            continue;
        };
        let at_max: Vec<ShearValues> = family
            .trajectories
            .iter()
            .filter_map(|t| measured(t).get(&n_max).copied())
            .collect();
        let count = at_max.len() as f64;
        let phi_inf = at_max.iter().map(|s| s.phi_before).sum::<f64>() / count;
        let d_inf = at_max.iter().map(|s| s.dilatancy).sum::<f64>() / count;
        let a = phi_inf * c / (1.0 + d_inf);
        let mut diffs: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
        let mut phi_steps: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
        for t in &family.trajectories {
            let m = measured(t);
            for (&n, s) in m {
                if let Some(next) = m.get(&(n + 1)) {
                    diffs
                        .entry(n)
                        .or_default()
                        .push(next.dilatancy - s.dilatancy);
                    phi_steps
                        .entry(n)
                        .or_default()
                        .push(next.phi_before - s.phi_before);
                }
            }
        }
        let phi_w_steps = phi_steps
            .into_iter()
            .filter_map(|(n, v)| estimate(&v).map(|e| (n, e)))
            .collect();
        let (points, pairs) = diffs
            .into_iter()
            .filter_map(|(n, d)| {
                estimate(&d).map(|e| {
                    (
                        Point {
                            n: f64::from(n),
                            y: a * e.mean,
                            sigma: a.abs() * e.se,
                        },
                        e.count,
                    )
                })
            })
            .unzip();
        out.push(GroupLaws {
            group: g,
            phi_inf,
            d_inf,
            a,
            points,
            pairs,
            phi_w_steps,
        });
    }
    out
}

/// Every estimate the bootstrap repeats, from one set of families.
#[derive(Debug, Clone, PartialEq)]
pub struct Laws {
    /// Per family.
    pub training: Vec<TrainingLaws>,
    /// Per family, its groups (empty where the family has no C).
    pub groups: Vec<Vec<GroupLaws>>,
    /// The collapse: every group's points fitted together (with a single group, its own fit at
    /// equal weights; None without one).
    pub collapse: Option<PowerLaw>,
    /// The collapse in the other forms the theory states ([`CollapseForms`]).
    pub forms: CollapseForms,
}

/// A[D_{n+1} − D_n] = a/(n + n₀), with each μ's n₀ its X_n's (the recursion form's): the
/// paper's derivation at finite n, which predicts a ≈ 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FiniteNLaw {
    /// The amplitude a.
    pub a: f64,
    /// Its standard error (the points taken as independent, scaled by χ²/dof above 1).
    pub a_se: f64,
    /// Points fitted.
    pub points: usize,
    /// χ² per degree of freedom, at the collapse's equal weights.
    pub reduced_chi2: f64,
}

/// The collapse beside the free power law over every n ([`Laws::collapse`]), at the same equal
/// weights: the free law without n = 1 (whose shear is on a pack never trained, where the
/// derivation's step does not hold), and the finite-n form. Which form the data prefer is
/// decided by Akaike's criterion on the same points, AIC = χ² + 2 k (k = 2 for the free law,
/// 1 for the finite-n form, whose n₀ comes from X_n): the rule fixed before the paper-size
/// campaign's results (issue 32, item 2).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct CollapseForms {
    /// a n^(−b) over the points with n ≥ 2.
    pub from_n2: Option<PowerLaw>,
    /// a/(n + n₀).
    pub finite_n: Option<FiniteNLaw>,
    /// AIC of the free law over every n.
    pub aic_free: Option<f64>,
    /// AIC of the finite-n form over the same points.
    pub aic_finite_n: Option<f64>,
}

impl CollapseForms {
    /// True where the finite-n form has the lower AIC (None without both).
    pub fn finite_n_preferred(&self) -> Option<bool> {
        Some(self.aic_finite_n? < self.aic_free?)
    }
}

/// The finite-n form through `points`, each with its μ's n₀, at unit weights relative to the
/// common σ: y = a g, g = 1/(n + n₀), so a = Σ y g / Σ g² (linear least squares).
fn finite_n_fit(points: &[(Point, f64)], sigma: f64) -> Option<FiniteNLaw> {
    if points.len() < 2 || sigma.is_nan() || sigma <= 0.0 {
        return None;
    }
    let g: Vec<f64> = points.iter().map(|(p, n0)| 1.0 / (p.n + n0)).collect();
    if g.iter().any(|g| !g.is_finite() || *g <= 0.0) {
        return None;
    }
    let sgg: f64 = g.iter().map(|g| g * g).sum();
    let a = points
        .iter()
        .zip(&g)
        .map(|((p, _), g)| p.y * g)
        .sum::<f64>()
        / sgg;
    let chi2: f64 = points
        .iter()
        .zip(&g)
        .map(|((p, _), g)| ((p.y - a * g) / sigma).powi(2))
        .sum();
    let reduced_chi2 = chi2 / (points.len() - 1) as f64;
    Some(FiniteNLaw {
        a,
        a_se: sigma * (reduced_chi2.max(1.0) / sgg).sqrt(),
        points: points.len(),
        reduced_chi2,
    })
}

/// The forms of the collapse through `all` (equal weights `sigma`), each point with its μ's n₀.
fn collapse_forms(all: &[(Point, f64)], free: Option<&PowerLaw>, sigma: f64) -> CollapseForms {
    let from_n2: Vec<Point> = all.iter().map(|(p, _)| *p).filter(|p| p.n >= 2.0).collect();
    let finite_n = finite_n_fit(all, sigma);
    CollapseForms {
        from_n2: fit::power_law(&from_n2, "A[D_(n+1) − D_n] at n ≥ 2").ok(),
        finite_n,
        aic_free: free.map(|f| f.reduced_chi2 * (f.points - 2) as f64 + 4.0),
        aic_finite_n: finite_n.map(|f| f.reduced_chi2 * (f.points - 1) as f64 + 2.0),
    }
}

/// The laws of `families` (the free X_n exponent only `with_free`: nothing downstream uses it).
///
/// The collapse weighs its points equally (each with the mean of their standard errors, which
/// sets the scale of its own errors): weights from each point's estimated error would be
/// random, and make the pooled fit's spread differ from what the bootstrap resamples (measured
/// in tests/laws.rs: nominal 90% intervals covered 77–81% of seeds with those weights, or 96%
/// when the resamples re-estimated them). A[D_{n+1} − D_n] has about the same noise at every n
/// (that of a difference of two dilations), so equal weights lose little.
pub fn estimate_laws(families: &[Family], with_free: bool, notes: &mut Vec<String>) -> Laws {
    let mut training = Vec::new();
    let mut groups = Vec::new();
    for f in families {
        let what = format!(
            "X_n at {}",
            f.friction
                .map_or_else(|| "unrecorded μ".to_string(), |m| format!("μ = {m}"))
        );
        let t = training_laws(f, &what, with_free, notes);
        groups.push(t.c().map_or_else(Vec::new, |c| group_laws(f, c)));
        training.push(t);
    }
    // Each point with its μ's n₀ (NaN where the family has no recursion fit, and so no points).
    let with_n0: Vec<(Point, f64)> = groups
        .iter()
        .zip(&training)
        .flat_map(|(gs, t)| {
            let n0 = t.recursion.map_or(f64::NAN, |r| r.n0);
            gs.iter()
                .flat_map(move |g| g.points.iter().map(move |p| (*p, n0)))
        })
        .collect();
    let common = with_n0.iter().map(|(p, _)| p.sigma).sum::<f64>() / with_n0.len().max(1) as f64;
    let with_n0: Vec<(Point, f64)> = with_n0
        .into_iter()
        .map(|(p, n0)| (Point { sigma: common, ..p }, n0))
        .collect();
    let all: Vec<Point> = with_n0.iter().map(|(p, _)| *p).collect();
    let n_groups: usize = groups.iter().map(Vec::len).sum();
    let collapse = (n_groups >= 1)
        .then(|| {
            fit::power_law(&all, "A[D_(n+1) − D_n], every group together")
                .map_err(|e| notes.push(format!("no collapse fit: {e}")))
                .ok()
        })
        .flatten();
    let forms = collapse_forms(&with_n0, collapse.as_ref(), common);
    Laws {
        training,
        groups,
        collapse,
        forms,
    }
}
