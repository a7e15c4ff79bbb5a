//! The analysis as text tables for the terminal and as files: results.json (every number with its
//! uncertainty and the runs it came from) and CSV tables, one per figure's data.

use std::fmt::Write as _;
use std::path::Path;

use crate::bootstrap::Interval;
use crate::fit::PowerLaw;
use crate::pipeline::{Analysis, Collapse};
use crate::resolution::Resolution;
use crate::stats::Estimate;

fn pm(e: &Estimate, scale: f64, digits: usize) -> String {
    format!("{:.digits$} ± {:.digits$}", e.mean * scale, e.se * scale)
}

fn law(f: &Option<PowerLaw>) -> String {
    match f {
        Some(f) if f.b_fixed => format!("({:.4e} ± {:.1e}) / n", f.a, f.a_se),
        Some(f) => format!(
            "({:.4} ± {:.4}) n^−({:.3} ± {:.3})  [{} points, χ²/dof {:.2}]",
            f.a, f.a_se, f.b, f.b_se, f.points, f.reduced_chi2
        ),
        None => "-".to_string(),
    }
}

/// A bootstrap interval as `[lo, hi]`, or why there is none.
fn interval(i: &Option<Interval>, scale: f64, digits: usize) -> String {
    match i {
        Some(i) => format!("[{:.digits$}, {:.digits$}]", i.lo * scale, i.hi * scale),
        None => "[no interval]".to_string(),
    }
}

fn mu(m: Option<f64>) -> String {
    m.map_or_else(|| "-".to_string(), |m| format!("{m}"))
}

/// The summary tables.
pub fn table(a: &Analysis) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "{} runs analysed (mean ± standard error over realizations)",
        a.runs.len()
    );
    for t in &a.training {
        let _ = writeln!(
            o,
            "\ntraining, μ = {} ({} realizations)",
            mu(t.friction),
            t.realizations.len()
        );
        let _ = writeln!(o, "{:>4} {:>22} {:>26}", "n", "Φ_n(P_max)", "X_n");
        for p in &t.phi_at_max {
            let x = t.x.iter().find(|x| x.n == p.n);
            let _ = writeln!(
                o,
                "{:>4} {:>22} {:>26}",
                p.n,
                pm(&p.value, 1.0, 5),
                x.map_or_else(|| "-".to_string(), |x| pm(&x.value, 1.0, 6))
            );
        }
        let _ = match &t.x_exponent_resolution {
            Resolution::NotResolved { why } | Resolution::ExponentOnly { why } => {
                writeln!(o, "  X_n fit, b free: not resolved: {why}")
            }
            Resolution::Resolved => writeln!(
                o,
                "  X_n fit, b free: {}, exponent's 90% interval {}",
                law(&t.x_fit),
                interval(&t.x_exponent_interval, 1.0, 3)
            ),
        };
        let _ = writeln!(o, "  X_n fit, b = 1:  {}", law(&t.x_inverse_fit));
        // An estimate that is not resolved is reported by why, not by its value (the value
        // stays in results.json, beside its resolution).
        match (&t.c_resolution, t.x_recursion_fit, t.c) {
            (Resolution::NotResolved { why }, _, _) => {
                let _ = writeln!(
                    o,
                    "  C from X_n = 1/(C (n + n₀)) (used for A): not resolved: {why}"
                );
            }
            (Resolution::Resolved, Some(r), Some(c)) => {
                let _ = writeln!(
                    o,
                    "  C from X_n = 1/(C (n + n₀)) (used for A): {}, 90% interval {}, n₀ = {:.2} ± {:.2} [χ²/dof {:.2}]",
                    pm(&c, 1.0, 1),
                    interval(&t.c_interval, 1.0, 1),
                    r.n0,
                    r.n0_se,
                    r.reduced_chi2
                );
            }
            _ => {}
        }
        match (&t.c_inverse_resolution, t.c_inverse) {
            (Resolution::NotResolved { why }, Some(_)) => {
                let _ = writeln!(
                    o,
                    "  C from X_n = 1/(C n) (large-n law): not resolved: {why}"
                );
            }
            (_, Some(c)) => {
                let _ = writeln!(
                    o,
                    "  C from X_n = 1/(C n) (large-n law): {}, 90% interval {}",
                    pm(&c, 1.0, 1),
                    interval(&t.c_inverse_interval, 1.0, 1)
                );
            }
            _ => {}
        }
        if let Some(p) = t.phi_inf_at_max {
            let _ = writeln!(
                o,
                "  Φ_∞(P_max) ≥ {} (largest n){}",
                pm(&p, 1.0, 5),
                t.phi_inf_extrapolated.map_or_else(
                    || match t.x_fit {
                        Some(_) => "; not extrapolated (the free exponent is ≤ 1: Σ X_n diverges)".to_string(),
                        None => "; not extrapolated (no free-exponent fit)".to_string(),
                    },
                    |x| format!("; {x:.5} extrapolated with the free fit (assumes it holds for every later n)")
                )
            );
        }
    }
    if !a.shear.is_empty() {
        let _ = writeln!(o, "\nshear");
        let _ = writeln!(
            o,
            "{:>6} {:>9} {:>9} {:>3} {:>4} {:>20} {:>20} {:>20} {:>20} {:>20} {:>10}",
            "μ",
            "γ̇ [1/s]",
            "P_w [N/m]",
            "n",
            "runs",
            "L_y(0) [mm]",
            "⟨δ⟩ [µm]",
            "Φ_n(P_w)",
            "Φ*_n",
            "D_n [1e-3]",
            "f* [Hz]"
        );
        for g in &a.shear {
            let _ = writeln!(
                o,
                "{:>6} {:>9} {:>9} {:>3} {:>4} {:>20} {:>20} {:>20} {:>20} {:>20} {:>10}",
                mu(g.friction),
                g.shear_rate_per_s,
                g.working_pressure_n_per_m,
                g.n,
                g.runs.len(),
                pm(&g.gap0_m, 1e3, 3),
                pm(&g.mean_dilation_m, 1e6, 1),
                pm(&g.phi_before, 1.0, 5),
                pm(&g.phi_sheared, 1.0, 5),
                pm(&g.dilatancy, 1e3, 3),
                g.peak
                    .map_or_else(|| "-".to_string(), |p| format!("{:.3}", p.frequency_hz))
            );
        }
    }
    for s in &a.scaling {
        let a_text = if crate::resolution::scale_resolved(&a.training, s.friction) {
            format!(
                "A = {}, 90% interval {}",
                pm(&s.a, 1.0, 2),
                interval(&s.a_interval, 1.0, 2)
            )
        } else {
            "A = Φ_∞ C/(1 + D_∞) not resolved (its μ's C is not), so neither are the points' scale"
                .to_string()
        };
        let _ = writeln!(
            o,
            "\nA[D_(n+1) − D_n], μ = {}, γ̇ = {} 1/s, P_w = {} N/m: {a_text}",
            mu(s.friction),
            s.shear_rate_per_s,
            s.working_pressure_n_per_m,
        );
        for (k, p) in s.points.iter().enumerate() {
            let _ = writeln!(
                o,
                "{:>4} {:>12.5} ± {:.5}   90% interval {}",
                p.n,
                p.y,
                p.sigma,
                interval(&s.point_intervals.get(k).copied().flatten(), 1.0, 5)
            );
        }
        let _ = writeln!(o, "  fit: {}", law(&s.fit));
        if !s.phi_w_steps.is_empty() {
            let _ = writeln!(
                o,
                "  the derivation's step: Φ_(n+1)(P_w) − Φ_n(P_w) against X_n (it assumes them equal)"
            );
            let _ = writeln!(
                o,
                "{:>4} {:>26} {:>26}",
                "n", "Φ_(n+1)(P_w) − Φ_n(P_w)", "X_n"
            );
            for p in &s.phi_w_steps {
                let _ = writeln!(
                    o,
                    "{:>4} {:>26} {:>26}",
                    p.n,
                    pm(&p.at_working, 1.0, 6),
                    p.x.map_or_else(|| "-".to_string(), |x| pm(&x, 1.0, 6))
                );
            }
        }
    }
    if let Some(c) = &a.collapse {
        let _ = match &c.resolution {
            Resolution::NotResolved { why } => {
                writeln!(o, "\nall groups together: not resolved: {why}")
            }
            Resolution::ExponentOnly { why } => writeln!(
                o,
                "\nall groups together: ∝ n^−{:.3}, exponent's 90% interval {}; the amplitude is not resolved: {why}",
                c.fit.b,
                interval(&c.b_interval, 1.0, 3)
            ),
            Resolution::Resolved => writeln!(
                o,
                "\nall groups together: {}\n  90% intervals over trajectories: amplitude {}, exponent {}",
                law(&Some(c.fit)),
                interval(&c.a_interval, 1.0, 3),
                interval(&c.b_interval, 1.0, 3)
            ),
        };
        let _ = match (&c.from_n2_resolution, c.from_n2) {
            (Resolution::NotResolved { why }, _) => {
                writeln!(o, "  without n = 1: not resolved: {why}")
            }
            (Resolution::ExponentOnly { why }, Some(f)) => writeln!(
                o,
                "  without n = 1: ∝ n^−{:.3}, exponent's 90% interval {}; the amplitude is not resolved: {why}",
                f.b,
                interval(&c.from_n2_b_interval, 1.0, 3)
            ),
            _ => writeln!(
                o,
                "  without n = 1: {}, 90% intervals: amplitude {}, exponent {}",
                law(&c.from_n2),
                interval(&c.from_n2_a_interval, 1.0, 3),
                interval(&c.from_n2_b_interval, 1.0, 3)
            ),
        };
        let _ = match (&c.finite_n_resolution, c.finite_n) {
            (Resolution::NotResolved { why } | Resolution::ExponentOnly { why }, _) => {
                writeln!(o, "  a/(n + n₀), n₀ from X_n: not resolved: {why}")
            }
            (Resolution::Resolved, Some(f)) => writeln!(
                o,
                "  a/(n + n₀), n₀ from X_n: a = {:.3} ± {:.3}, 90% interval {} (the derivation predicts 1) [{} points, χ²/dof {:.2}]",
                f.a,
                f.a_se,
                interval(&c.finite_n_a_interval, 1.0, 3),
                f.points,
                f.reduced_chi2
            ),
            (Resolution::Resolved, None) => writeln!(o, "  a/(n + n₀): no fit"),
        };
        if let (Some(free), Some(finite)) = (c.aic_free, c.aic_finite_n) {
            let _ = writeln!(
                o,
                "  AIC: free power law {free:.2}, a/(n + n₀) {finite:.2}: the data prefer {}{}",
                if finite < free {
                    "a/(n + n₀)"
                } else {
                    "the free power law"
                },
                c.finite_n_preferred_share
                    .map_or_else(String::new, |p| format!(
                        " (a/(n + n₀) preferred in {:.0}% of bootstrap resamples)",
                        100.0 * p
                    ))
            );
        }
    }
    let _ = writeln!(
        o,
        "(intervals: bootstrap over training trajectories, {} resamples, seed {}; ± are the fits' standard errors, which treat correlated points as independent)",
        a.bootstrap.resamples, a.bootstrap.seed
    );
    let _ = writeln!(o, "(paper: X_n ≈ 1/(C n); A[D_(n+1) − D_n] ≈ 1.18 n^−1.03 in simulation, 1.3 n^−1.08 in the experiment)");
    if !a.notes.is_empty() {
        let _ = writeln!(o, "\nnot computed:");
        for n in &a.notes {
            let _ = writeln!(o, "  - {n}");
        }
    }
    o
}

/// The two laws in a few lines, each beside the paper's: C per μ with its interval, and the
/// collapse (or why either is missing), for the end of `shearcell demo`.
pub fn laws_summary(a: &Analysis) -> String {
    let mut o = String::new();
    let trajectories = a
        .training
        .iter()
        .map(|t| t.realizations.len())
        .min()
        .unwrap_or(0);
    let _ = writeln!(
        o,
        "the laws ({trajectories} training trajectories per μ; 90% intervals over trajectories):"
    );
    for t in &a.training {
        let _ = match (&t.x_exponent_resolution, t.x_fit) {
            (Resolution::Resolved, Some(f)) => writeln!(
                o,
                "  X_n = a n^−b, μ = {}: b = {:.2} {}, from {} X_n   (paper: X_n ≈ 1/(C n), b = 1)",
                mu(t.friction),
                f.b,
                interval(&t.x_exponent_interval, 1.0, 2),
                f.points
            ),
            (Resolution::NotResolved { why } | Resolution::ExponentOnly { why }, _) => writeln!(
                o,
                "  X_n = a n^−b, μ = {}: not resolved: {why}",
                mu(t.friction)
            ),
            (Resolution::Resolved, None) => Ok(()),
        };
        if let Resolution::NotResolved { why } = &t.c_resolution {
            let _ = writeln!(
                o,
                "  X_n = 1/(C (n + n₀)), μ = {}: not resolved: {why}",
                mu(t.friction)
            );
            continue;
        }
        let _ = match (t.c, t.x_recursion_fit) {
            (Some(c), Some(r)) => writeln!(
                o,
                "  X_n = 1/(C (n + n₀)), μ = {}: C = {:.0} {}, n₀ = {:.2}, from {} X_n   (paper: X_n ≈ 1/(C n))",
                mu(t.friction),
                c.mean,
                interval(&t.c_interval, 1.0, 0),
                r.n0,
                r.points
            ),
            _ => writeln!(o, "  X_n, μ = {}: no fit (see the notes)", mu(t.friction)),
        };
    }
    let _ = match &a.collapse {
        Some(Collapse {
            resolution: Resolution::NotResolved { why },
            ..
        }) => writeln!(o, "  A[D_(n+1) − D_n]: not resolved: {why}"),
        Some(Collapse {
            resolution: Resolution::ExponentOnly { why },
            fit,
            b_interval,
            ..
        }) => writeln!(
            o,
            "  A[D_(n+1) − D_n] ∝ n^−{:.2}, exponent {}, from {} points; amplitude not resolved: {why}   (paper: 1.18 n^−1.03 in simulation)",
            fit.b,
            interval(b_interval, 1.0, 2),
            fit.points
        ),
        Some(c) => writeln!(
            o,
            "  A[D_(n+1) − D_n] = {:.2} n^−{:.2}, amplitude {}, exponent {}, from {} points   (paper: 1.18 n^−1.03 in simulation)",
            c.fit.a,
            c.fit.b,
            interval(&c.a_interval, 1.0, 2),
            interval(&c.b_interval, 1.0, 2),
            c.fit.points
        ),
        None => writeln!(o, "  A[D_(n+1) − D_n]: no collapse fit (see the notes)"),
    };
    o
}

/// Write results.json, the CSV tables and `runs.csv` (the runs behind them,
/// [`crate::runs_table`]) into `dir`; returns the files written.
pub fn write_files(
    a: &Analysis,
    runs: &[crate::RecordedRun],
    dir: &Path,
) -> std::io::Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut files = Vec::new();
    let mut write = |name: &str, text: String| -> std::io::Result<()> {
        let path = dir.join(name);
        std::fs::write(&path, text)?;
        files.push(path);
        Ok(())
    };
    write(
        "results.json",
        serde_json::to_string_pretty(a).map_err(std::io::Error::other)?,
    )?;
    write(crate::runs_table::FILE_NAME, crate::runs_table::write(runs))?;
    let mut steps = String::from(
        "friction,shear_rate_per_s,working_pressure_n_per_m,n,phi_w_step,phi_w_step_se,x_n,x_n_se\n",
    );
    for g in &a.scaling {
        for p in &g.phi_w_steps {
            let _ = writeln!(
                steps,
                "{},{},{},{},{},{},{},{}",
                mu(g.friction),
                g.shear_rate_per_s,
                g.working_pressure_n_per_m,
                p.n,
                p.at_working.mean,
                p.at_working.se,
                p.x.map_or(String::new(), |x| x.mean.to_string()),
                p.x.map_or(String::new(), |x| x.se.to_string())
            );
        }
    }
    write("derivation_step.csv", steps)?;
    let mut x = String::from("friction,n,phi_at_max,phi_at_max_se,x_n,x_n_se,realizations\n");
    for t in &a.training {
        for p in &t.phi_at_max {
            let xn = t.x.iter().find(|x| x.n == p.n);
            let _ = writeln!(
                x,
                "{},{},{},{},{},{},{}",
                mu(t.friction),
                p.n,
                p.value.mean,
                p.value.se,
                xn.map_or(String::new(), |x| x.value.mean.to_string()),
                xn.map_or(String::new(), |x| x.value.se.to_string()),
                p.value.count
            );
        }
    }
    write("training.csv", x)?;
    let mut s = String::from(
        "friction,shear_rate_per_s,working_pressure_n_per_m,n,runs,gap0_m,gap0_m_se,mean_dilation_m,mean_dilation_m_se,phi_before,phi_before_se,phi_sheared,phi_sheared_se,dilatancy,dilatancy_se,peak_hz\n",
    );
    for g in &a.shear {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            mu(g.friction),
            g.shear_rate_per_s,
            g.working_pressure_n_per_m,
            g.n,
            g.runs.len(),
            g.gap0_m.mean,
            g.gap0_m.se,
            g.mean_dilation_m.mean,
            g.mean_dilation_m.se,
            g.phi_before.mean,
            g.phi_before.se,
            g.phi_sheared.mean,
            g.phi_sheared.se,
            g.dilatancy.mean,
            g.dilatancy.se,
            g.peak.map_or(String::new(), |p| p.frequency_hz.to_string())
        );
    }
    write("shear.csv", s)?;
    let mut c = String::from(
        "friction,shear_rate_per_s,working_pressure_n_per_m,a,a_se,a_lo90,a_hi90,n,a_dd,a_dd_se,a_dd_lo90,a_dd_hi90\n",
    );
    let ends = |i: Option<Interval>| {
        i.map_or((String::new(), String::new()), |i| {
            (i.lo.to_string(), i.hi.to_string())
        })
    };
    for g in &a.scaling {
        let (a_lo, a_hi) = ends(g.a_interval);
        for (k, p) in g.points.iter().enumerate() {
            let (lo, hi) = ends(g.point_intervals.get(k).copied().flatten());
            let _ = writeln!(
                c,
                "{},{},{},{},{},{a_lo},{a_hi},{},{},{},{lo},{hi}",
                mu(g.friction),
                g.shear_rate_per_s,
                g.working_pressure_n_per_m,
                g.a.mean,
                g.a.se,
                p.n,
                p.y,
                p.sigma
            );
        }
    }
    write("scaling.csv", c)?;
    Ok(files)
}
