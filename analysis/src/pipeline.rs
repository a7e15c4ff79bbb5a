//! The analysis of a set of runs, lab or simulation alike (Sections II and III.B–C of the paper):
//!
//! - **Training**, per μ: Φ_n(P_max) per realization; X_n = Φ_{n+1} − Φ_n; per n its mean and
//!   standard error over realizations; C from the recursion form X_n = 1/(C (n + n₀)) (the one A
//!   uses) and from the 1/(C n) law, and the free exponent ([`crate::laws`]). Φ_∞(P_max) is
//!   reported as the largest n's Φ_n(P_max), a lower bound, and extrapolated only where the
//!   free fit's exponent exceeds 1 (with b ≤ 1 the sum of X_n diverges, as under the paper's own
//!   1/n law, and any extrapolation would be the fit's artefact).
//! - **Shear**, per (μ, γ̇, P_w, n): ⟨δ⟩, Φ_n(P_w), Φ*_n and D_n = Φ_n(P_w)/Φ*_n − 1 per run, then
//!   mean and standard error over realizations; the spectrum of δ − ⟨δ⟩ on the window averaged
//!   over the realizations, and its dominant frequency.
//! - **Scaling**, per (μ, γ̇, P_w): A = Φ_∞ C / (1 + D_∞) and A[D_{n+1} − D_n] from paired
//!   per-trajectory differences ([`crate::laws`]), fitted as a n^(−b) per group and over all
//!   groups together (the collapse). The fit is in linear space: differences that come out zero
//!   or negative count.
//! - **Intervals**: a bootstrap over training trajectories ([`crate::bootstrap`]) gives a 90%
//!   interval of C, A, every A[D_{n+1} − D_n] and the collapse, respecting the correlations the
//!   fits' standard errors ignore.
//!
//! Whatever cannot be computed (too few cycles, no training for a μ, a single n) is listed in
//! `notes` with the reason; nothing is silently dropped and no NaN is reported.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::bootstrap::{self, Interval};
use crate::fit::{self, Point, PowerLaw, RecursionLaw};
use crate::laws::{self, Family};
use crate::resolution::{self, Resolution};
use crate::run::RecordedRun;
use crate::spectrum::{self, Peak, Spectrum};
use crate::stats::{estimate, Estimate};

/// X_n at one n.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeriesPoint {
    /// n.
    pub n: u32,
    /// The value over realizations.
    pub value: Estimate,
}

/// The training of one μ.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Training {
    /// μ (None: not recorded).
    pub friction: Option<f64>,
    /// Its realizations (training trajectories).
    pub realizations: Vec<String>,
    /// Φ_n(P_max) by n.
    pub phi_at_max: Vec<SeriesPoint>,
    /// X_n by n.
    pub x: Vec<SeriesPoint>,
    /// X_n = a n^(−b), b free.
    pub x_fit: Option<PowerLaw>,
    /// The bootstrap interval of its exponent b (the paper's law: b = 1).
    pub x_exponent_interval: Option<Interval>,
    /// Whether that exponent is resolved ([`crate::resolution::of_x_exponent`]).
    pub x_exponent_resolution: Resolution,
    /// X_n = a/n, C = 1/a.
    pub x_inverse_fit: Option<PowerLaw>,
    /// X_n = 1/(C (n + n₀)).
    pub x_recursion_fit: Option<RecursionLaw>,
    /// C of the recursion form (the one A uses) and its standard error from the fit.
    pub c: Option<Estimate>,
    /// Its bootstrap interval over trajectories.
    pub c_interval: Option<Interval>,
    /// Whether C is resolved ([`crate::resolution::of_c`]): where it is not, the summaries say
    /// why instead of quoting it.
    pub c_resolution: Resolution,
    /// C of the 1/(C n) law, for comparison.
    pub c_inverse: Option<Estimate>,
    /// Its bootstrap interval.
    pub c_inverse_interval: Option<Interval>,
    /// Whether that C is resolved ([`crate::resolution::of_c_inverse`]).
    pub c_inverse_resolution: Resolution,
    /// Φ_∞(P_max): the largest n's Φ_n(P_max) (a lower bound; see the module doc).
    pub phi_inf_at_max: Option<Estimate>,
    /// Φ_∞(P_max) extrapolated with the free fit, Φ_N + Σ_{n ≥ N} a n^(−b), where b > 1 (else
    /// the sum diverges and there is none).
    pub phi_inf_extrapolated: Option<f64>,
}

/// One shear measurement group: (μ, γ̇, P_w, n) over realizations.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShearGroup {
    /// μ.
    pub friction: Option<f64>,
    /// γ̇, 1/s.
    pub shear_rate_per_s: f64,
    /// P_w, N/m.
    pub working_pressure_n_per_m: f64,
    /// n.
    pub n: u32,
    /// The runs, by file.
    pub runs: Vec<String>,
    /// L_y(0), m.
    pub gap0_m: Estimate,
    /// ⟨δ⟩, m.
    pub mean_dilation_m: Estimate,
    /// Φ_n(P_w).
    pub phi_before: Estimate,
    /// Φ*_n.
    pub phi_sheared: Estimate,
    /// D_n.
    pub dilatancy: Estimate,
    /// Dominant frequency of δ − ⟨δ⟩ in the averaged spectrum.
    pub peak: Option<Peak>,
    /// The averaged spectrum.
    #[serde(skip)]
    pub spectrum: Option<Spectrum>,
}

/// A[D_{n+1} − D_n] of one (μ, γ̇, P_w).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scaling {
    /// μ.
    pub friction: Option<f64>,
    /// γ̇, 1/s.
    pub shear_rate_per_s: f64,
    /// P_w, N/m.
    pub working_pressure_n_per_m: f64,
    /// A = Φ_∞ C / (1 + D_∞), with its standard error propagated from C, Φ_∞ and D_∞.
    pub a: Estimate,
    /// A's bootstrap interval.
    pub a_interval: Option<Interval>,
    /// A[D_{n+1} − D_n] at n, from paired per-trajectory differences, with the standard error
    /// of their mean.
    pub points: Vec<Point>,
    /// Each point's bootstrap interval.
    pub point_intervals: Vec<Option<Interval>>,
    /// a n^(−b) through them.
    pub fit: Option<PowerLaw>,
    /// The derivation's assumption, by n: Φ_{n+1}(P_w) − Φ_n(P_w) (paired within each
    /// trajectory) beside X_n (its μ's step at P_max); the step D_{n+1} − D_n ≈ D′ X_n holds
    /// where they agree.
    pub phi_w_steps: Vec<PhiStep>,
}

/// Φ_{n+1}(P_w) − Φ_n(P_w) beside X_n at one n.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PhiStep {
    /// n.
    pub n: u32,
    /// Φ_{n+1}(P_w) − Φ_n(P_w) over trajectories.
    pub at_working: Estimate,
    /// X_n = Φ_{n+1}(P_max) − Φ_n(P_max), where measured.
    pub x: Option<Estimate>,
}

/// The collapse of every group's A[D_{n+1} − D_n], with its bootstrap intervals.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Collapse {
    /// The fit (its standard errors treat the points as independent).
    pub fit: PowerLaw,
    /// The amplitude's interval.
    pub a_interval: Option<Interval>,
    /// The exponent's interval.
    pub b_interval: Option<Interval>,
    /// Whether the collapse is resolved ([`crate::resolution::of_collapse`]).
    pub resolution: Resolution,
    /// The free law without n = 1, and its intervals.
    pub from_n2: Option<PowerLaw>,
    /// Its amplitude's interval.
    pub from_n2_a_interval: Option<Interval>,
    /// Its exponent's interval.
    pub from_n2_b_interval: Option<Interval>,
    /// Whether the law without n = 1 is resolved ([`crate::resolution::of_collapse_from_n2`]).
    pub from_n2_resolution: Resolution,
    /// The finite-n form a/(n + n₀), n₀ each μ's from X_n (the derivation predicts a ≈ 1).
    pub finite_n: Option<laws::FiniteNLaw>,
    /// Its amplitude's interval.
    pub finite_n_a_interval: Option<Interval>,
    /// Whether the finite-n form is resolved ([`crate::resolution::of_finite_n`]).
    pub finite_n_resolution: Resolution,
    /// AIC = χ² + 2k of the free law (k = 2) and of the finite-n form (k = 1) on the same
    /// points and weights: the lower is the form the data prefer (the rule fixed in
    /// [`crate::laws::CollapseForms`]).
    pub aic_free: Option<f64>,
    /// The finite-n form's AIC.
    pub aic_finite_n: Option<f64>,
    /// The share of bootstrap resamples in which the finite-n form has the lower AIC.
    pub finite_n_preferred_share: Option<f64>,
}

/// Everything computed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Analysis {
    /// Runs read.
    pub runs: Vec<String>,
    /// Per μ.
    pub training: Vec<Training>,
    /// Per (μ, γ̇, P_w, n).
    pub shear: Vec<ShearGroup>,
    /// Per (μ, γ̇, P_w).
    pub scaling: Vec<Scaling>,
    /// A[D_{n+1} − D_n] of every group fitted together.
    pub collapse: Option<Collapse>,
    /// How the intervals were made.
    pub bootstrap: bootstrap::Options,
    /// What could not be computed, and why.
    pub notes: Vec<String>,
}

/// A parameter (μ, γ̇, P_w) as a group key: its exact value, ordered by value. The values come
/// from the logs' metadata, written and read back without rounding, so runs of one setting
/// share it exactly (as [`laws::families`] groups them).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Exact(f64);

impl Eq for Exact {}

impl PartialOrd for Exact {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Exact {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

fn mu_text(mu: Option<f64>) -> String {
    mu.map_or_else(|| "unrecorded μ".to_string(), |m| format!("μ = {m}"))
}

/// Analyse `runs`, with the default bootstrap.
pub fn analyze(runs: &[RecordedRun]) -> Analysis {
    analyze_with(runs, bootstrap::Options::default())
}

/// Analyse `runs`, bootstrapping with `options`.
fn analyze_with(runs: &[RecordedRun], options: bootstrap::Options) -> Analysis {
    let mut notes = Vec::new();
    let families = laws::families(runs);
    let estimated = laws::estimate_laws(&families, true, &mut notes);
    let intervals = bootstrap::bootstrap(&families, &estimated, options);
    let training = training(&families, &estimated, &intervals);
    let shear = shear(runs, &mut notes);
    let (scaling, collapse) = scaling(
        &families, &estimated, &intervals, &training, &shear, &mut notes,
    );
    Analysis {
        runs: runs.iter().map(|r| r.source.clone()).collect(),
        training,
        shear,
        scaling,
        collapse,
        bootstrap: options,
        notes,
    }
}

fn training(
    families: &[Family],
    estimated: &laws::Laws,
    intervals: &bootstrap::Intervals,
) -> Vec<Training> {
    let mut out = Vec::new();
    for (fi, (family, t)) in families.iter().zip(&estimated.training).enumerate() {
        let mut phi: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
        for tr in &family.trajectories {
            for (&n, &f) in &tr.phi_at_max {
                phi.entry(n).or_default().push(f);
            }
        }
        if phi.is_empty() {
            continue;
        }
        let phi_at_max: Vec<SeriesPoint> = phi
            .iter()
            .filter_map(|(&n, v)| estimate(v).map(|value| SeriesPoint { n, value }))
            .collect();
        let phi_inf_at_max = phi_at_max.last().map(|p| p.value);
        let phi_inf_extrapolated = match (t.free, phi_at_max.last()) {
            (Some(f), Some(last)) if f.b > 1.0 => Some(last.value.mean + tail_sum(&f, last.n)),
            _ => None,
        };
        let x: Vec<SeriesPoint> =
            t.x.iter()
                .map(|&(n, value)| SeriesPoint { n, value })
                .collect();
        let c_resolution = resolution::of_c(&x, t.recursion.as_ref(), intervals.c[fi].as_ref());
        let c_inverse_resolution = resolution::of_c_inverse(&x, intervals.c_inverse[fi].as_ref());
        let x_exponent_resolution =
            resolution::of_x_exponent(&x, t.free.as_ref(), intervals.x_exponent[fi].as_ref());
        out.push(Training {
            friction: family.friction,
            realizations: family.trajectories.iter().map(|t| t.name.clone()).collect(),
            phi_at_max,
            x,
            x_fit: t.free,
            x_exponent_interval: intervals.x_exponent[fi],
            x_exponent_resolution,
            x_inverse_fit: t.inverse,
            x_recursion_fit: t.recursion,
            c: t.recursion.map(|r| Estimate {
                mean: r.c,
                se: r.c_se,
                count: r.points,
            }),
            c_interval: intervals.c[fi],
            c_resolution,
            c_inverse: t.inverse.filter(|f| f.a > 0.0).map(|f| Estimate {
                mean: 1.0 / f.a,
                se: f.a_se / (f.a * f.a),
                count: f.points,
            }),
            c_inverse_interval: intervals.c_inverse[fi],
            c_inverse_resolution,
            phi_inf_at_max,
            phi_inf_extrapolated,
        });
    }
    out
}

/// Σ_{n ≥ N} a n^(−b) for b > 1: the terms to N + 10⁴, then the Euler–Maclaurin tail.
fn tail_sum(f: &PowerLaw, n_last: u32) -> f64 {
    let n0 = f64::from(n_last);
    let m = n0 + 1e4;
    let direct: f64 = (0..10_000).map(|k| f.at(n0 + f64::from(k))).sum();
    direct + f.a * m.powf(1.0 - f.b) / (f.b - 1.0) + 0.5 * f.at(m)
}

/// μ (None, unrecorded, first), γ̇, P_w and n.
type ShearKey = (Option<Exact>, Exact, Exact, u32);

fn shear(runs: &[RecordedRun], notes: &mut Vec<String>) -> Vec<ShearGroup> {
    let mut groups: BTreeMap<ShearKey, Vec<&RecordedRun>> = BTreeMap::new();
    for r in runs.iter().filter(|r| r.shear.is_some()) {
        let p = &r.protocol;
        groups
            .entry((
                r.friction.map(Exact),
                Exact(p.shear_rate_per_s),
                Exact(p.working_pressure_n_per_m),
                r.n(),
            ))
            .or_default()
            .push(r);
    }
    let mut out = Vec::new();
    for runs in groups.into_values() {
        let first = runs[0];
        let records: Vec<&crate::run::ShearRecord> =
            runs.iter().filter_map(|r| r.shear.as_ref()).collect();
        let est = |f: &dyn Fn(&crate::run::ShearRecord) -> f64| {
            estimate(&records.iter().map(|s| f(s)).collect::<Vec<_>>())
        };
        let (
            Some(gap0_m),
            Some(mean_dilation_m),
            Some(phi_before),
            Some(phi_sheared),
            Some(dilatancy),
        ) = (
            est(&|s| s.gap0_m),
            est(&|s| s.mean_dilation_m),
            est(&|s| s.phi_before),
            est(&|s| s.phi_sheared),
            est(&|s| s.dilatancy()),
        )
        else {
            notes.push(format!(
                "{}: a non-finite value in the shear measurements: group skipped",
                first.source
            ));
            continue;
        };
        let label = format!(
            "{}, γ̇ = {} 1/s, P_w = {} N/m, n = {}",
            mu_text(first.friction),
            first.protocol.shear_rate_per_s,
            first.protocol.working_pressure_n_per_m,
            first.n()
        );
        let spectra: Vec<Spectrum> = records.iter().filter_map(|s| s.spectrum.clone()).collect();
        if spectra.len() < records.len() {
            notes.push(format!(
                "{label}: {} of {} runs have no spectrum (an incomplete averaging window, or runs read from a runs.csv): left out of the spectrum",
                records.len() - spectra.len(),
                records.len()
            ));
        }
        let spectrum = (!spectra.is_empty())
            .then(|| {
                spectrum::average(&spectra)
                    .map_err(|e| notes.push(format!("{label}: {e}")))
                    .ok()
            })
            .flatten();
        let peak = spectrum.as_ref().and_then(|s| {
            spectrum::dominant_frequency(s)
                .map_err(|e| notes.push(format!("{label}: {e}")))
                .ok()
        });
        out.push(ShearGroup {
            friction: first.friction,
            shear_rate_per_s: first.protocol.shear_rate_per_s,
            working_pressure_n_per_m: first.protocol.working_pressure_n_per_m,
            n: first.n(),
            runs: runs.iter().map(|r| r.source.clone()).collect(),
            gap0_m,
            mean_dilation_m,
            phi_before,
            phi_sheared,
            dilatancy,
            peak,
            spectrum,
        });
    }
    out
}

fn scaling(
    families: &[Family],
    estimated: &laws::Laws,
    intervals: &bootstrap::Intervals,
    training: &[Training],
    shear: &[ShearGroup],
    notes: &mut Vec<String>,
) -> (Vec<Scaling>, Option<Collapse>) {
    let mut out = Vec::new();
    for (fi, family) in families.iter().enumerate() {
        let training = &estimated.training[fi];
        for (gi, key) in family.groups.iter().enumerate() {
            let label = format!(
                "A[D_(n+1) − D_n] at {}, γ̇ = {} 1/s, P_w = {} N/m",
                mu_text(family.friction),
                key.shear_rate_per_s,
                key.working_pressure_n_per_m
            );
            let Some(c) = training.recursion else {
                notes.push(format!(
                    "{label}: no C for this μ (the recursion form needs X_n at 3 or more n): no A"
                ));
                continue;
            };
            let Some((k, g)) = estimated.groups[fi]
                .iter()
                .enumerate()
                .find(|(_, g)| g.group == gi)
            else {
                continue;
            };
            // The largest n's group gives Φ_∞ and D_∞ their standard errors.
            let last = shear
                .iter()
                .filter(|s| {
                    s.friction == family.friction
                        && s.shear_rate_per_s == key.shear_rate_per_s
                        && s.working_pressure_n_per_m == key.working_pressure_n_per_m
                })
                .max_by_key(|s| s.n);
            let rel = last.map_or(0.0, |l| {
                ((c.c_se / c.c).powi(2)
                    + (l.phi_before.se / l.phi_before.mean).powi(2)
                    + (l.dilatancy.se / (1.0 + l.dilatancy.mean)).powi(2))
                .sqrt()
            });
            let measured = last.map_or(0, |l| l.n as usize);
            if g.points.len() + 1 < measured {
                notes.push(format!(
                    "{label}: only consecutive n of one trajectory give a difference; {} differences from n = 1 … {measured}",
                    g.points.len()
                ));
            }
            let fit = fit::power_law(&g.points, &label)
                .map_err(|e| notes.push(format!("no fit: {e}")))
                .ok();
            out.push(Scaling {
                friction: family.friction,
                shear_rate_per_s: key.shear_rate_per_s,
                working_pressure_n_per_m: key.working_pressure_n_per_m,
                a: Estimate {
                    mean: g.a,
                    se: g.a.abs() * rel,
                    count: family.trajectories.len(),
                },
                a_interval: intervals.a[fi][k],
                points: g.points.clone(),
                point_intervals: intervals.points[fi][k].clone(),
                fit,
                phi_w_steps: g
                    .phi_w_steps
                    .iter()
                    .map(|&(n, at_working)| PhiStep {
                        n,
                        at_working,
                        x: training.x.iter().find(|(m, _)| *m == n).map(|(_, e)| *e),
                    })
                    .collect(),
            });
        }
    }
    let collapse = estimated.collapse.map(|fit| {
        let forms = &estimated.forms;
        let mut c = Collapse {
            fit,
            a_interval: intervals.collapse_a,
            b_interval: intervals.collapse_b,
            resolution: Resolution::Resolved,
            from_n2: forms.from_n2,
            from_n2_a_interval: intervals.from_n2_a,
            from_n2_b_interval: intervals.from_n2_b,
            from_n2_resolution: Resolution::Resolved,
            finite_n: forms.finite_n,
            finite_n_a_interval: intervals.finite_n_a,
            finite_n_resolution: Resolution::Resolved,
            aic_free: forms.aic_free,
            aic_finite_n: forms.aic_finite_n,
            finite_n_preferred_share: intervals.finite_n_preferred,
        };
        c.resolution = resolution::of_collapse(&c);
        c.from_n2_resolution = resolution::of_collapse_from_n2(&c);
        c.finite_n_resolution = resolution::of_finite_n(&c);
        let frictions: Vec<Option<f64>> = out.iter().map(|s: &Scaling| s.friction).collect();
        if let Some(why) = resolution::of_scale(training, &frictions) {
            resolution::unscaled(&mut c, &why, out.len());
        }
        c
    });
    if intervals.collapse_failures > 0 {
        notes.push(format!(
            "the collapse could not be fitted in {} of {} bootstrap resamples (left out of its intervals)",
            intervals.collapse_failures, intervals.options.resamples
        ));
    }
    (out, collapse)
}
