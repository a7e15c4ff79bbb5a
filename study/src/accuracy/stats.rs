//! Each setting's statistics over its seeds and its paired errors against its knob's
//! reference; the system-size rows.

use super::*;

/// Each row's statistics over its seeds, and its errors against its knob's reference: the
/// finest dt and tolerance, the fixed dt, the default skin.
pub(super) fn fill_errors(rows: &mut [Row]) {
    type Pick = fn(&Measured) -> Option<f64>;
    let picks: [Pick; 3] = [|m| m.phi_max, |m| m.mean_dilation_m, |m| m.dilatancy];
    for r in rows.iter_mut() {
        let ok: Vec<&Measured> = r.runs.iter().filter(|m| m.refused.is_none()).collect();
        r.cpu_s =
            (!ok.is_empty()).then(|| ok.iter().map(|m| m.cpu_s).sum::<f64>() / ok.len() as f64);
        for (k, pick) in picks.iter().enumerate() {
            let v: Vec<f64> = ok.iter().filter_map(|m| pick(m)).collect();
            let o = Observable {
                mean: (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64),
                spread: (v.len() > 1).then(|| spread(&v)),
                error: None,
            };
            match k {
                0 => r.phi = o,
                1 => r.dilation = o,
                _ => r.dilatancy = o,
            }
        }
    }
    for knob in [Knob::Dt, Knob::Tolerance, Knob::LoadDt, Knob::Skin] {
        let reference = rows
            .iter()
            .find(|r| r.knob == knob && is_reference(rows, r))
            .cloned();
        let Some(reference) = reference else { continue };
        for r in rows.iter_mut().filter(|r| r.knob == knob) {
            r.restitution_error = r
                .restitution
                .zip(reference.restitution)
                .map(|(a, b)| (a - b).abs());
            for (k, pick) in picks.iter().enumerate() {
                // Pairs by seed (every row holds its runs in the grid's seed order), where both
                // runs finished.
                let pairs: Vec<(f64, f64)> = r
                    .runs
                    .iter()
                    .zip(&reference.runs)
                    .filter_map(|(m, twin)| Some((pick(m)?, pick(twin)?)))
                    .collect();
                let (scale, target) = match k {
                    0 => (Some(1.0), &mut r.phi),
                    1 => (reference.dilation.mean.map(f64::abs), &mut r.dilation),
                    _ => (reference.dilatancy.mean.map(f64::abs), &mut r.dilatancy),
                };
                target.error = scale
                    .filter(|s| *s > 0.0)
                    .and_then(|s| PairedError::from_pairs(&pairs, s));
            }
        }
    }
}

pub(super) fn size_rows(
    settings: &[Setting],
    lookup: &dyn Fn(&str) -> Result<Measured>,
) -> Result<Vec<SizeRow>> {
    let mut sizes: Vec<usize> = settings
        .iter()
        .filter(|s| s.knob == Knob::Grains)
        .map(|s| s.grains)
        .collect();
    sizes.dedup();
    let mut out = Vec::new();
    for g in sizes {
        let mut ms = Vec::new();
        for s in settings
            .iter()
            .filter(|s| s.knob == Knob::Grains && s.grains == g)
        {
            ms.push(lookup(&s.id())?);
        }
        let ok: Vec<&Measured> = ms.iter().filter(|m| m.refused.is_none()).collect();
        let d: Vec<f64> = ok.iter().filter_map(|m| m.dilatancy).collect();
        let delta: Vec<f64> = ok.iter().filter_map(|m| m.mean_dilation_m).collect();
        let phi: Vec<f64> = ok.iter().filter_map(|m| m.phi_max).collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let cpu_s: f64 = ms.iter().map(|m| m.cpu_s).sum();
        // The workspace's one standard error; unknown (NaN) below two values, as the spread is.
        let se = shearcell_analysis::stats::estimate(&d)
            .filter(|e| e.count > 1)
            .map_or(f64::NAN, |e| e.se);
        out.push(SizeRow {
            grains: g,
            runs: ms.len(),
            refused: ms.len() - ok.len(),
            cpu_s,
            dilatancy_mean: mean(&d),
            dilatancy_se: se,
            dilatancy_se_per_cpu_hour: se * (cpu_s / 3600.0).sqrt(),
            spread: [
                spread(&phi),
                spread(&delta) / mean(&delta).abs(),
                spread(&d) / mean(&d).abs(),
            ],
        });
    }
    Ok(out)
}
