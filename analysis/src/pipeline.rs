//! The analysis of a set of runs, lab or simulation alike (Sections II and III.B–C of the paper):
//!
//! - **Training**, per μ: Φ_n(P_max) per realization; X_n = Φ_{n+1} − Φ_n; per n its mean and
//!   standard error over realizations; the fits X_n = a n^(−b) (b free) and X_n = 1/(C n).
//!   Φ_∞ is *not* extrapolated: with b ≤ 1 the sum of X_n diverges, so any extrapolation is the
//!   fit's artefact. Φ_∞(P_max) is reported as the largest n's Φ_n(P_max), a lower bound.
//! - **Shear**, per (μ, γ̇, P_w, n): ⟨δ⟩, Φ_n(P_w), Φ*_n and D_n = Φ_n(P_w)/Φ*_n − 1 per run, then
//!   mean and standard error over realizations; the spectrum of δ − ⟨δ⟩ on the window averaged
//!   over the realizations, and its dominant frequency.
//! - **Scaling**, per (μ, γ̇, P_w): A = Φ_∞ C / (1 + D_∞), with C from the training at that μ and
//!   Φ_∞, D_∞ the largest n's Φ_n(P_w) and D_n (the asymptotic state the derivation assumes);
//!   then A[D_{n+1} − D_n] against n, fitted as a n^(−b) per group and over all groups together
//!   (the collapse). The fit is in linear space: differences that come out zero or negative count.
//!
//! Whatever cannot be computed (too few cycles, no training for a μ, a single n) is listed in
//! `notes` with the reason; nothing is silently dropped and no NaN is reported.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::fit::{self, Point, PowerLaw};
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
    /// X_n = a/n, C = 1/a.
    pub x_inverse_fit: Option<PowerLaw>,
    /// C and its standard error.
    pub c: Option<Estimate>,
    /// Φ_∞(P_max): the largest n's Φ_n(P_max) (a lower bound; see the module doc).
    pub phi_inf_at_max: Option<Estimate>,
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
    /// A[D_{n+1} − D_n] at n, with its standard error from those of D_n and D_{n+1}.
    pub points: Vec<Point>,
    /// a n^(−b) through them.
    pub fit: Option<PowerLaw>,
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
    pub collapse: Option<PowerLaw>,
    /// What could not be computed, and why.
    pub notes: Vec<String>,
}

/// Order-preserving key of an optional μ.
fn mu_key(mu: Option<f64>) -> String {
    mu.map_or_else(|| "-".to_string(), value_key)
}

/// Order-preserving key of a non-negative parameter (γ̇, P_w, μ).
fn value_key(v: f64) -> String {
    format!("{v:030.15}")
}

fn mu_text(mu: Option<f64>) -> String {
    mu.map_or_else(|| "unrecorded μ".to_string(), |m| format!("μ = {m}"))
}

/// Analyse `runs`.
pub fn analyze(runs: &[RecordedRun]) -> Analysis {
    let mut notes = Vec::new();
    let training = training(runs, &mut notes);
    let shear = shear(runs, &mut notes);
    let (scaling, collapse) = scaling(&training, &shear, &mut notes);
    Analysis {
        runs: runs.iter().map(|r| r.source.clone()).collect(),
        training,
        shear,
        scaling,
        collapse,
        notes,
    }
}

fn training(runs: &[RecordedRun], notes: &mut Vec<String>) -> Vec<Training> {
    // μ → (μ, realization → Φ_n(P_max) by n).
    type ByRealization = BTreeMap<String, BTreeMap<u32, f64>>;
    let mut by_mu: BTreeMap<String, (Option<f64>, ByRealization)> = BTreeMap::new();
    for r in runs.iter().filter(|r| !r.phi_at_max.is_empty()) {
        let entry = by_mu
            .entry(mu_key(r.friction))
            .or_insert_with(|| (r.friction, BTreeMap::new()));
        entry
            .1
            .entry(r.realization.clone())
            .or_default()
            .extend(r.phi_at_max.iter().copied());
    }
    let mut out = Vec::new();
    for (mu, realizations) in by_mu.into_values() {
        let mut phi: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
        let mut x: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
        let mut used = Vec::new();
        for (name, cycles) in &realizations {
            for (&n, &f) in cycles {
                phi.entry(n).or_default().push(f);
                if let Some(&next) = cycles.get(&(n + 1)) {
                    x.entry(n).or_default().push(next - f);
                }
            }
            used.push(name.clone());
        }
        let series = |m: &BTreeMap<u32, Vec<f64>>| -> Vec<SeriesPoint> {
            m.iter()
                .filter_map(|(&n, v)| estimate(v).map(|value| SeriesPoint { n, value }))
                .collect()
        };
        let phi_at_max = series(&phi);
        let x = series(&x);
        let points: Vec<Point> = x
            .iter()
            .map(|p| Point {
                n: f64::from(p.n),
                y: p.value.mean,
                sigma: p.value.se,
            })
            .collect();
        let what = format!("X_n at {}", mu_text(mu));
        let x_fit = fit::power_law(&points, &what)
            .map_err(|e| notes.push(format!("no free-exponent fit: {e}")))
            .ok();
        let x_inverse_fit = fit::fixed_exponent(&points, 1.0, &what)
            .map_err(|e| notes.push(format!("no 1/(C n) fit: {e}")))
            .ok();
        let c = match x_inverse_fit {
            Some(f) if f.a > 0.0 => Some(Estimate {
                mean: 1.0 / f.a,
                se: f.a_se / (f.a * f.a),
                count: f.points,
            }),
            Some(f) => {
                notes.push(format!(
                    "{what}: the 1/(C n) fit gives a = {} ≤ 0 (no compaction): no C",
                    f.a
                ));
                None
            }
            None => None,
        };
        out.push(Training {
            friction: mu,
            realizations: used,
            phi_inf_at_max: phi_at_max.last().map(|p| p.value),
            phi_at_max,
            x,
            x_fit,
            x_inverse_fit,
            c,
        });
    }
    out
}

type ShearKey = (String, String, String, u32);

fn shear(runs: &[RecordedRun], notes: &mut Vec<String>) -> Vec<ShearGroup> {
    let mut groups: BTreeMap<ShearKey, Vec<&RecordedRun>> = BTreeMap::new();
    for r in runs.iter().filter(|r| r.shear.is_some()) {
        let p = &r.protocol;
        groups
            .entry((
                mu_key(r.friction),
                value_key(p.shear_rate_per_s),
                value_key(p.working_pressure_n_per_m),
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
            est(&|s| s.phi_before / s.phi_sheared - 1.0),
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
                "{label}: {} of {} runs have an incomplete averaging window: left out of the spectrum",
                records.len() - spectra.len(),
                records.len()
            ));
        }
        let spectrum = spectrum::average(&spectra)
            .map_err(|e| notes.push(format!("{label}: {e}")))
            .ok();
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
    training: &[Training],
    shear: &[ShearGroup],
    notes: &mut Vec<String>,
) -> (Vec<Scaling>, Option<PowerLaw>) {
    let mut groups: BTreeMap<(String, String, String), Vec<&ShearGroup>> = BTreeMap::new();
    for g in shear {
        groups
            .entry((
                mu_key(g.friction),
                value_key(g.shear_rate_per_s),
                value_key(g.working_pressure_n_per_m),
            ))
            .or_default()
            .push(g);
    }
    let mut out = Vec::new();
    let mut all = Vec::new();
    for ((mu, _, _), mut gs) in groups {
        gs.sort_by_key(|g| g.n);
        let first = gs[0];
        let label = format!(
            "A[D_(n+1) − D_n] at {}, γ̇ = {} 1/s, P_w = {} N/m",
            mu_text(first.friction),
            first.shear_rate_per_s,
            first.working_pressure_n_per_m
        );
        let Some(c) = training
            .iter()
            .find(|t| mu_key(t.friction) == mu)
            .and_then(|t| t.c)
        else {
            notes.push(format!(
                "{label}: no C for this μ (no training runs with X_n): no A"
            ));
            continue;
        };
        let last = gs[gs.len() - 1];
        let (phi, d) = (last.phi_before, last.dilatancy);
        let a_mean = phi.mean * c.mean / (1.0 + d.mean);
        // Linear propagation of the relative errors.
        let rel = ((c.se / c.mean).powi(2)
            + (phi.se / phi.mean).powi(2)
            + (d.se / (1.0 + d.mean)).powi(2))
        .sqrt();
        let a = Estimate {
            mean: a_mean,
            se: a_mean.abs() * rel,
            count: c.count,
        };
        let points: Vec<Point> = gs
            .windows(2)
            .filter(|w| w[1].n == w[0].n + 1)
            .map(|w| Point {
                n: f64::from(w[0].n),
                y: a.mean * (w[1].dilatancy.mean - w[0].dilatancy.mean),
                sigma: a.mean.abs()
                    * (w[1].dilatancy.se.powi(2) + w[0].dilatancy.se.powi(2)).sqrt(),
            })
            .collect();
        if points.len() + 1 < gs.len() {
            notes.push(format!(
                "{label}: only consecutive n give a difference; {} of {} measured n used",
                points.len() + 1,
                gs.len()
            ));
        }
        let fit = fit::power_law(&points, &label)
            .map_err(|e| notes.push(format!("no fit: {e}")))
            .ok();
        all.extend(points.iter().copied());
        out.push(Scaling {
            friction: first.friction,
            shear_rate_per_s: first.shear_rate_per_s,
            working_pressure_n_per_m: first.working_pressure_n_per_m,
            a,
            points,
            fit,
        });
    }
    let collapse = if out.len() > 1 {
        fit::power_law(&all, "A[D_(n+1) − D_n], every group together")
            .map_err(|e| notes.push(format!("no collapse fit: {e}")))
            .ok()
    } else {
        None
    };
    (out, collapse)
}
