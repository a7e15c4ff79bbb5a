//! A campaign's results as text tables, from its manifest: what each run measured directly
//! (Φ at P_max per training cycle; L_y(0), ⟨δ⟩, Φ_n(P_w), Φ*_n and D_n per measurement), averaged
//! over realizations. The fits and spectra are the analysis's.

use std::collections::BTreeMap;
use std::fmt::Write;

use super::schedule::Manifest;

/// Mean and standard error of the mean (0 for a single value; None for none).
fn mean_se(values: &[f64]) -> Option<(f64, f64)> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return Some((mean, 0.0));
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    Some((mean, (var / n as f64).sqrt()))
}

fn cell(values: &[f64], scale: f64, digits: usize) -> String {
    match mean_se(values) {
        Some((m, se)) => format!("{:.digits$} ± {:.digits$}", m * scale, se * scale),
        None => "-".to_string(),
    }
}

/// Order-preserving key of a float parameter.
fn key(v: Option<f64>) -> String {
    v.map_or_else(|| "scene's".to_string(), |v| format!("{v}"))
}

/// The tables.
pub fn render(m: &Manifest) -> String {
    let mut out = String::new();
    let done_t = m
        .trajectories
        .iter()
        .filter(|t| t.summary.is_some())
        .count();
    let done_m = m
        .measurements
        .iter()
        .filter(|t| t.summary.is_some())
        .count();
    let _ = writeln!(
        out,
        "\n{}: {done_t}/{} training trajectories, {done_m}/{} measurements done (mean ± standard error over realizations)\n",
        if m.name.is_empty() { "campaign" } else { &m.name },
        m.trajectories.len(),
        m.measurements.len()
    );
    // Training: Φ(P_max) per cycle and μ.
    let mut by_mu: BTreeMap<String, BTreeMap<u32, Vec<f64>>> = BTreeMap::new();
    for t in &m.trajectories {
        for c in t.summary.iter().flat_map(|s| &s.cycles) {
            if let Some(phi) = c.packing_fraction_at_max {
                by_mu
                    .entry(key(t.friction))
                    .or_default()
                    .entry(c.cycle)
                    .or_default()
                    .push(phi);
            }
        }
    }
    if !by_mu.is_empty() {
        let _ = writeln!(out, "training: Φ holding P_max, by cycle");
        let _ = writeln!(out, "{:>8} {:>6} {:>22}", "μ", "cycle", "Φ(P_max)");
        for (mu, cycles) in &by_mu {
            for (cycle, phis) in cycles {
                let _ = writeln!(out, "{mu:>8} {cycle:>6} {:>22}", cell(phis, 1.0, 5));
            }
        }
        let _ = writeln!(out);
    }
    // Measurements grouped by (μ, n, γ̇, P_w).
    type Group = (String, u32, String, String);
    let mut groups: BTreeMap<Group, Vec<&super::task::MeasurementSummary>> = BTreeMap::new();
    for e in &m.measurements {
        if let Some(s) = &e.summary {
            groups
                .entry((
                    key(e.friction),
                    e.n,
                    format!("{}", e.shear_rate_per_s),
                    format!("{}", e.working_pressure_n_per_m),
                ))
                .or_default()
                .push(s);
        }
    }
    if !groups.is_empty() {
        let _ = writeln!(out, "shear measurements");
        let _ = writeln!(
            out,
            "{:>8} {:>3} {:>9} {:>9} {:>4} {:>20} {:>20} {:>20} {:>20} {:>22}",
            "μ",
            "n",
            "γ̇ [1/s]",
            "P_w [N/m]",
            "runs",
            "L_y(0) [mm]",
            "⟨δ⟩ [µm]",
            "Φ_n(P_w)",
            "Φ*_n",
            "D_n [1e-3]"
        );
        for ((mu, n, rate, pw), runs) in &groups {
            let pick = |f: &dyn Fn(&super::task::MeasurementSummary) -> Option<f64>| -> Vec<f64> {
                runs.iter().filter_map(|s| f(s)).collect()
            };
            let _ = writeln!(
                out,
                "{mu:>8} {n:>3} {rate:>9} {pw:>9} {:>4} {:>20} {:>20} {:>20} {:>20} {:>22}",
                runs.len(),
                cell(&pick(&|s| Some(s.shear_gap_m)), 1e3, 3),
                cell(&pick(&|s| Some(s.mean_dilation_m)), 1e6, 1),
                cell(&pick(&|s| s.packing_fraction_before_shear), 1.0, 5),
                cell(&pick(&|s| s.mean_packing_fraction_sheared), 1.0, 5),
                cell(&pick(&|s| s.dilatancy), 1e3, 3),
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::mean_se;

    #[test]
    fn standard_error_of_the_mean() {
        assert_eq!(mean_se(&[]), None);
        assert_eq!(mean_se(&[2.0]), Some((2.0, 0.0)));
        // mean 2, sample variance 1, s.e. = 1/√3.
        let (m, se) = mean_se(&[1.0, 2.0, 3.0]).unwrap_or_default();
        assert!((m - 2.0).abs() < 1e-15 && (se - (1.0f64 / 3.0).sqrt()).abs() < 1e-15);
    }
}
