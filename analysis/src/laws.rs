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
                    dilatancy: s.phi_before / s.phi_sheared - 1.0,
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
        for t in &family.trajectories {
            let m = measured(t);
            for (&n, s) in m {
                if let Some(next) = m.get(&(n + 1)) {
                    diffs
                        .entry(n)
                        .or_default()
                        .push(next.dilatancy - s.dilatancy);
                }
            }
        }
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
    let mut all: Vec<Point> = groups
        .iter()
        .flatten()
        .flat_map(|g| g.points.iter().copied())
        .collect();
    let common = all.iter().map(|p| p.sigma).sum::<f64>() / all.len().max(1) as f64;
    for p in &mut all {
        p.sigma = common;
    }
    let n_groups: usize = groups.iter().map(Vec::len).sum();
    let collapse = (n_groups >= 1)
        .then(|| {
            fit::power_law(&all, "A[D_(n+1) − D_n], every group together")
                .map_err(|e| notes.push(format!("no collapse fit: {e}")))
                .ok()
        })
        .flatten();
    Laws {
        training,
        groups,
        collapse,
    }
}
