//! The study's files: accuracy.md, the CSV tables and the trade-off plots.

use super::*;

pub(super) fn fmt(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v:.digits$e}"),
        _ => "-".to_string(),
    }
}

/// An error as the table says it: `ref`, `0`, `3.1e-3 ± 8.0e-4`, or `< 4.2e-3` (not resolved).
pub(super) fn error_cell(e: Option<PairedError>, reference: bool) -> String {
    if reference {
        return "ref".into();
    }
    match e.map(|e| e.reading()) {
        None => "-".into(),
        Some(Reading::Zero) => "0".into(),
        Some(Reading::Resolved { value, se }) => format!("{value:.1e} ± {se:.0e}"),
        Some(Reading::Below(b)) if b.is_finite() => format!("< {b:.1e}"),
        Some(Reading::Below(_)) => "not resolved".into(),
    }
}

/// Whether `r` is its knob's reference: the default skin, the fixed dt, or the last (finest)
/// value of dt and tolerance, which are listed coarse to fine.
pub(super) fn is_reference(rows: &[Row], r: &Row) -> bool {
    match r.knob {
        Knob::Skin => r.setting == "0.3",
        Knob::LoadDt => r.setting == "fixed",
        Knob::Grains => false,
        k => rows
            .iter()
            .rev()
            .find(|x| x.knob == k)
            .is_some_and(|x| x.setting == r.setting),
    }
}

/// accuracy.md, accuracy.csv (a row per setting), accuracy_runs.csv (a row per run),
/// accuracy.json and the plots.
pub(super) fn write(study: &mut Study, out: &Path) -> Result<()> {
    let seeds = study.rows.first().map_or(0, |r| r.runs.len());
    let mut md = format!(
        "# What accuracy costs\n\n`shearcell study accuracy`: study/base-scene.toml (200 disks) and the demo campaign's protocol \
         (one training cycle to P_max = 100 m g/d, then the shear at P_w = 5), one knob turned at a \
         time, every setting at the same {seeds} seeds. Errors are mean paired differences against the \
         knob's reference (the finest dt and tolerance, the fixed dt, the default skin 0.3) with their \
         standard error over the seeds; one below twice its standard error is not resolved and is \
         given as an upper bound, `< bound`. Restitution: the head-on collision of two disks at \
         unit speed (deterministic: one run). CPU time: the mean of a run, on its thread (`--jobs` and other work do not inflate it).\n\n\
         | knob | setting | runs | CPU [s] | e | \\|Δe\\| | Φ_1(P_max) | \\|ΔΦ\\| | ⟨δ⟩ [m] | \\|Δ⟨δ⟩\\|/⟨δ⟩ | D | \\|ΔD\\|/D |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from(
        "knob,setting,runs,refused,cpu_s,restitution,restitution_error,\
         phi_max,phi_spread,phi_error,phi_error_se,\
         mean_dilation_m,dilation_spread_m,dilation_error,dilation_error_se,\
         dilatancy,dilatancy_spread,dilatancy_error,dilatancy_error_se\n",
    );
    let mut runs_csv =
        String::from("knob,setting,id,cpu_s,phi_max,mean_dilation_m,dilatancy,refused\n");
    let o = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for r in &study.rows {
        let reference = is_reference(&study.rows, r);
        let refused = r.runs.iter().filter(|m| m.refused.is_some()).count();
        if let Some(why) = r.refused() {
            md.push_str(&format!(
                "| {} | {} | {} | - | {} | - | refused: {} | | | | | |\n",
                r.knob.name(),
                r.setting,
                r.runs.len(),
                fmt(r.restitution, 4),
                why.replace('|', "/")
            ));
        } else {
            md.push_str(&format!(
                "| {} | {} | {}{} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                r.knob.name(),
                r.setting,
                r.runs.len() - refused,
                if refused > 0 {
                    format!(" ({refused} refused)")
                } else {
                    String::new()
                },
                r.cpu_s.map_or("-".into(), |w| format!("{w:.1}")),
                fmt(r.restitution, 4),
                if reference && r.knob == Knob::Dt {
                    "ref".into()
                } else {
                    fmt(r.restitution_error, 1)
                },
                fmt(r.phi.mean, 5),
                error_cell(r.phi.error, reference),
                fmt(r.dilation.mean, 3),
                error_cell(r.dilation.error, reference),
                fmt(r.dilatancy.mean, 3),
                error_cell(r.dilatancy.error, reference),
            ));
        }
        let e = |x: &Observable| (o(x.error.map(|e| e.mean)), o(x.error.map(|e| e.se)));
        let (pe, pse) = e(&r.phi);
        let (de, dse) = e(&r.dilation);
        let (ke, kse) = e(&r.dilatancy);
        csv.push_str(&format!(
            "{:?},{},{},{refused},{},{},{},{},{},{pe},{pse},{},{},{de},{dse},{},{},{ke},{kse}\n",
            r.knob,
            r.setting,
            r.runs.len(),
            o(r.cpu_s),
            o(r.restitution),
            o(r.restitution_error),
            o(r.phi.mean),
            o(r.phi.spread),
            o(r.dilation.mean),
            o(r.dilation.spread),
            o(r.dilatancy.mean),
            o(r.dilatancy.spread),
        ));
        for m in &r.runs {
            runs_csv.push_str(&format!(
                "{:?},{},{},{},{},{},{},\"{}\"\n",
                r.knob,
                r.setting,
                m.id,
                m.cpu_s,
                o(m.phi_max),
                o(m.mean_dilation_m),
                o(m.dilatancy),
                m.refused.clone().unwrap_or_default().replace('"', "'")
            ));
        }
    }
    if let Some([phi, delta, d]) = study.floor {
        md.push_str(&format!(
            "\nSeed-to-seed spread at the base size: Φ_1(P_max) {phi:.1e}, ⟨δ⟩ {delta:.1e} \
             (relative), D {d:.1e} (relative). A paired error is resolved only where the setting \
             moves the mean by about {:.1} spreads or more ({seeds} seeds: 2 √(2/{seeds}), the \
             pairs' own spread being up to √2 of the seeds' once the runs decorrelate).\n",
            2.0 * (2.0 / seeds.max(1) as f64).sqrt()
        ));
    }
    md.push_str(
        "\n| disks per size | runs (seeds) | refused | CPU [s] | D (mean) | se(D) | se(D) for 1 CPU-hour |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for s in &study.sizes {
        md.push_str(&format!(
            "| {} | {} | {} | {:.1} | {:.3e} | {:.1e} | {:.1e} |\n",
            s.grains,
            s.runs,
            s.refused,
            s.cpu_s,
            s.dilatancy_mean,
            s.dilatancy_se,
            s.dilatancy_se_per_cpu_hour
        ));
    }
    study.budgets = budgets(study);
    md.push_str(
        "\n## What a target uncertainty costs\n\nFor each target standard uncertainty, the setting \
         that reaches it at the least CPU time: R realizations with √(b² + s²/R) ≤ target, s the \
         setting's seed-to-seed spread and b the most systematic error the study allows it, in \
         quadrature over the knobs: its own knob's paired error (value + 2 se, or the bound), and \
         on every other knob the base setting's, which it shares. A knob's reference is charged 0 \
         on its own knob only. Sizes are charged the base's errors and nothing for their size \
         (finite size is physics, not discretisation). Where no setting's b leaves room for the \
         target, nothing is certified at this study's resolution; the last columns then give what \
         statistics alone would cost (b left out), a lower bound.\n\n\
         | observable | target | certified: cheapest setting | b charged | realizations | CPU [s] | smallest b of any setting | statistics alone: cheapest setting | realizations | CPU [s] |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    let sci = |v: f64| {
        if v == 0.0 {
            "0".to_string()
        } else if v.is_finite() {
            format!("{v:.1e}")
        } else {
            "unknown".to_string()
        }
    };
    for b in &study.budgets {
        let certified = b.certified.as_ref().map_or_else(
            || "none | | | ".to_string(),
            |p| {
                format!(
                    "{} | {} | {} | {:.0}",
                    p.setting,
                    sci(p.bias),
                    p.realizations,
                    p.cpu_s
                )
            },
        );
        let alone = b.statistics_only.as_ref().map_or_else(
            || "- | | ".to_string(),
            |p| format!("{} | {} | {:.0}", p.setting, p.realizations, p.cpu_s),
        );
        md.push_str(&format!(
            "| {} | {:.0e} | {certified} | {} | {alone} |\n",
            b.observable,
            b.target,
            sci(b.least_bias),
        ));
    }
    md.push_str(
        "\n## What each effect costs\n\nThe step on the same pack with one effect switched (off \
         where the scene has it, on where not), alternated segment by segment with the pack as it \
         is; wall clock, ns per particle-step, medians. The pack is held still (dt = 0), so every \
         stage does its full work on the same contacts in both: what is timed is the effect's \
         arithmetic, not the pack's response to losing it (a pack without its weight or its \
         friction opens and closes contacts). The cost is (with − without)/without over each \
         adjacent pair of segments: the median, and in brackets the quartiles, which are the \
         machine's noise. An absent effect is not computed at all: its cost is what switching \
         it on adds. Walls, the piston and the periodic boundary are geometry, counted in the \
         particles.\n\n\
         | scene | effect | in the scene | as is [ns] | switched [ns] | the effect costs [quartiles] |\n\
         |---|---|---|---|---|---|\n",
    );
    for e in &study.effects {
        md.push_str(&format!(
            "| {} | {} | {} | {:.1} | {:.1} | {:+.1}% [{:+.1}, {:+.1}] |\n",
            e.scene,
            e.effect,
            if e.present { "yes" } else { "no" },
            e.as_is_ns,
            e.switched_ns,
            100.0 * e.cost_fraction,
            100.0 * e.cost_fraction_quartiles[0],
            100.0 * e.cost_fraction_quartiles[1],
        ));
    }
    md.push_str(
        "\nPrecision: the engine computes in f64 only (no single-precision build to compare).\n",
    );
    let json_path = out.join("accuracy.json");
    let json = serde_json::to_string_pretty(&*study).map_err(json_error(&json_path))?;
    let files = [
        (out.join("accuracy.md"), md),
        (out.join("accuracy.csv"), csv),
        (out.join("accuracy_runs.csv"), runs_csv),
        (json_path, json),
    ];
    for (path, text) in &files {
        std::fs::write(path, text).map_err(write_error(path))?;
        study.files.push(path.clone());
    }
    type PickError = fn(&Row) -> Option<PairedError>;
    for (name, y, pick, floor) in [
        (
            "accuracy",
            "|ΔD| / D",
            (|r: &Row| r.dilatancy.error) as PickError,
            study.floor.map(|f| f[2]),
        ),
        (
            "accuracy_phi",
            "|ΔΦ_1(P_max)|",
            |r: &Row| r.phi.error,
            study.floor.map(|f| f[0]),
        ),
    ] {
        let series = tradeoff_series(study, |r| pick(r).map(|e| e.reading()));
        let plots = write_tradeoff_plot(&series, floor, y, out, name)
            .map_err(|message| StudyError::Plot { name, message })?;
        study.files.extend(plots);
    }
    // The restitution is deterministic: every nonzero error is resolved.
    let series = tradeoff_series(study, |r| {
        r.restitution_error.map(|e| {
            if e == 0.0 {
                Reading::Zero
            } else {
                Reading::Resolved { value: e, se: 0.0 }
            }
        })
    });
    let name = "accuracy_restitution";
    let plots = write_tradeoff_plot(&series, None, "|Δe| (head-on collision)", out, name)
        .map_err(|message| StudyError::Plot { name, message })?;
    study.files.extend(plots);
    Ok(())
}

/// Each knob's (CPU time, error) points for the trade-off plots; the references and exact
/// zeros are left out (a log axis cannot show 0).
pub(super) fn tradeoff_series(
    study: &Study,
    reading: impl Fn(&Row) -> Option<Reading>,
) -> Vec<TradeoffSeries> {
    [Knob::Dt, Knob::Tolerance, Knob::LoadDt, Knob::Skin]
        .iter()
        .map(|&k| TradeoffSeries {
            label: k.name().to_string(),
            points: study
                .rows
                .iter()
                .filter(|r| r.knob == k && r.refused().is_none() && !is_reference(&study.rows, r))
                .filter_map(|r| {
                    let cpu_s = r.cpu_s?;
                    let (error, se, resolved) = match reading(r)? {
                        Reading::Zero => return None,
                        Reading::Resolved { value, se } => (value, se, true),
                        Reading::Below(b) if b.is_finite() => (b, 0.0, false),
                        Reading::Below(_) => return None,
                    };
                    Some(TradeoffPoint {
                        cpu_s,
                        error,
                        se,
                        resolved,
                        label: r.setting.clone(),
                    })
                })
                .collect(),
        })
        .filter(|s| !s.points.is_empty())
        .collect()
}
