//! The budget table: for a target uncertainty of D and of Φ_1(P_max), the setting and the
//! number of realizations that reach it at the least CPU time.

use super::*;

/// The targets the budget table answers: D relative to its magnitude, Φ_1(P_max) absolute.
pub(super) const D_TARGETS: [f64; 3] = [0.3, 0.1, 0.03];
pub(super) const PHI_TARGETS: [f64; 3] = [1e-3, 3e-4, 1e-4];

/// A setting at R realizations, and what they cost.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// The setting, as `knob = value`.
    pub setting: String,
    /// The systematic error it was charged.
    pub bias: f64,
    /// Realizations.
    pub realizations: u64,
    /// Their CPU time, s.
    pub cpu_s: f64,
}

/// What a target uncertainty costs.
#[derive(Debug, Clone, Serialize)]
pub struct Budget {
    /// D (relative) or Φ_1(P_max).
    pub observable: &'static str,
    /// The standard uncertainty asked for.
    pub target: f64,
    /// The cheapest setting whose systematic error, as far as the study bounds it, leaves room
    /// for the target; None where every setting's bound exceeds it.
    pub certified: Option<Plan>,
    /// The smallest systematic error the study can certify for any setting.
    pub least_bias: f64,
    /// The cheapest setting if systematic errors are left out (what statistics alone cost; a
    /// lower bound where nothing is certified).
    pub statistics_only: Option<Plan>,
}

/// For each target, the setting that reaches it at the least CPU time: R realizations of
/// spread s reach √(b² + s²/R) ≤ u with b the setting's systematic error at most.
///
/// b is charged against the finest value of every knob, in quadrature: the setting's own knob's
/// paired error (its value + 2 se, or its bound), and on each other knob the base setting's
/// (every setting is the base but for one knob, so it shares the base's error there). A knob's
/// reference is charged 0 on its own knob only: the finest tolerance still runs at the base dt.
/// The sizes are charged the base's errors and nothing for their size: theirs is physics
/// (finite size, docs/results/convergence), not discretisation.
pub(super) fn budgets(study: &Study) -> Vec<Budget> {
    let mut out = Vec::new();
    type Pick = fn(&Row) -> &Observable;
    let observables: [(&'static str, Pick, &[f64]); 2] = [
        ("D (relative)", |r: &Row| &r.dilatancy, &D_TARGETS),
        ("Φ_1(P_max)", |r: &Row| &r.phi, &PHI_TARGETS),
    ];
    let rows = &study.rows;
    for (name, pick, targets) in observables {
        let relative = name.starts_with('D');
        let own_bias = |r: &Row| -> f64 {
            if is_reference(rows, r) {
                0.0
            } else {
                pick(r).error.map_or(f64::INFINITY, |e| e.at_most())
            }
        };
        // The base setting's systematic error on each knob the study turns (unknown: infinite).
        let base_bias: Vec<(Knob, f64)> = [Knob::Dt, Knob::Tolerance, Knob::LoadDt, Knob::Skin]
            .into_iter()
            .filter(|&k| rows.iter().any(|r| r.knob == k))
            .map(|k| {
                let b = rows
                    .iter()
                    .find(|r| r.knob == k && r.runs.first().is_some_and(|m| m.id == study.base_id))
                    .map_or(f64::INFINITY, own_bias);
                (k, b)
            })
            .collect();
        let elsewhere = |knob: Option<Knob>| -> f64 {
            base_bias
                .iter()
                .filter(|(k, _)| Some(*k) != knob)
                .map(|(_, b)| b * b)
                .sum()
        };
        // (setting, b, spread, CPU s of a run), every candidate.
        let mut candidates: Vec<(String, f64, f64, f64)> = Vec::new();
        for r in rows.iter().filter(|r| r.refused().is_none()) {
            let o = pick(r);
            let (Some(spread), Some(run_cpu_s), Some(mean)) = (o.spread, r.cpu_s, o.mean) else {
                continue;
            };
            let scale = if relative { mean.abs() } else { 1.0 };
            let bias = (own_bias(r).powi(2) + elsewhere(Some(r.knob))).sqrt();
            candidates.push((
                format!("{} = {}", r.knob.name(), r.setting),
                bias,
                spread / scale,
                run_cpu_s,
            ));
        }
        for s in &study.sizes {
            // The sizes' spread of D is relative already.
            let spread = if relative { s.spread[2] } else { s.spread[0] };
            if s.runs > s.refused && spread.is_finite() {
                candidates.push((
                    format!("{} disks per size", s.grains),
                    elsewhere(None).sqrt(),
                    spread,
                    s.cpu_s / s.runs as f64,
                ));
            }
        }
        let least_bias = candidates.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
        for &u in targets {
            let cheapest = |charged: &dyn Fn(f64) -> f64| -> Option<Plan> {
                candidates
                    .iter()
                    .filter_map(|(setting, bias, spread, run_cpu_s)| {
                        let b = charged(*bias);
                        let r = realizations_for(u, b, *spread)?;
                        Some(Plan {
                            setting: setting.clone(),
                            bias: b,
                            realizations: r,
                            cpu_s: r as f64 * run_cpu_s,
                        })
                    })
                    .min_by(|a, b| a.cpu_s.total_cmp(&b.cpu_s))
            };
            out.push(Budget {
                observable: name,
                target: u,
                certified: cheapest(&|b| b),
                least_bias,
                statistics_only: cheapest(&|_| 0.0),
            });
        }
    }
    out
}
