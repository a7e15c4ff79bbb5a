//! `runs.csv`: every report carries its runs (issue 32, item 1). One row per training cycle
//! (Φ_n(P_max)) and one per shear measurement (Φ_n(P_w), Φ*_n, ⟨δ⟩, D_n), each with its
//! trajectory, seed, μ, n, protocol and log, so that anyone can redo a fit or a bootstrap from
//! a committed report without its logs. Numbers are written in Rust's shortest round-trip form,
//! so [`read`] gives back the very values, and the laws and intervals of runs read back equal
//! the report's to the last bit (`analysis/tests/synthetic.rs`). The spectra and traces are not
//! in it: they stay in the report's own tables and figures.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::error::{AnalysisError, Result};
use crate::run::{ProtocolInfo, RecordedRun, ShearRecord, Trace};

/// The file's name in a report.
pub const FILE_NAME: &str = "runs.csv";

/// The header. `log` is last, so that a log's name may hold commas.
pub const HEADER: &str =
    "row,trajectory,seed,friction,n,shear_rate_per_s,working_pressure_n_per_m,\
max_pressure_n_per_m,window_start_s,window_end_s,shear_duration_s,phi_at_max,gap0_m,phi_before,\
phi_sheared,mean_dilation_m,dilatancy,sample_rate_hz,log";

const COLUMNS: usize = 19;

fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map_or_else(String::new, |v| v.to_string())
}

/// The runs as `runs.csv`, in their order: a run's cycles, then its shear.
pub fn write(runs: &[RecordedRun]) -> String {
    let mut o = String::from(HEADER);
    o.push('\n');
    for r in runs {
        let p = &r.protocol;
        let common = |o: &mut String, row: &str, n: u32| {
            let _ = write!(
                o,
                "{row},{},{},{},{n},{},{},{},{},{},{}",
                r.realization,
                opt(r.seed),
                opt(r.friction),
                p.shear_rate_per_s,
                p.working_pressure_n_per_m,
                p.max_pressure_n_per_m,
                p.averaging_window_s[0],
                p.averaging_window_s[1],
                p.shear_duration_s
            );
        };
        for &(cycle, phi) in &r.phi_at_max {
            common(&mut o, "cycle", cycle);
            let _ = writeln!(o, ",{phi},,,,,,,{}", r.source);
        }
        if let Some(s) = &r.shear {
            common(&mut o, "shear", r.n());
            let _ = writeln!(
                o,
                ",,{},{},{},{},{},{},{}",
                s.gap0_m,
                s.phi_before,
                s.phi_sheared,
                s.mean_dilation_m,
                s.dilatancy(),
                s.sample_rate_hz,
                r.source
            );
        }
    }
    o
}

/// Runs read back from `runs.csv` text (`source` names it in errors): one run per log, in the
/// order of its first row, with what the laws use (no spectrum, trace or loop).
pub fn read(text: &str, source: &str) -> Result<Vec<RecordedRun>> {
    let err = |line: usize, what: String| AnalysisError::Run {
        run: format!("{source}:{line}"),
        what,
    };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim_end() == HEADER => {}
        _ => return Err(err(1, format!("expected the header {HEADER:?}"))),
    }
    let mut order: Vec<String> = Vec::new();
    let mut runs: BTreeMap<String, RecordedRun> = BTreeMap::new();
    for (k, line) in lines {
        let line_no = k + 1;
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.splitn(COLUMNS, ',').collect();
        if f.len() != COLUMNS {
            return Err(err(
                line_no,
                format!("{} fields, expected {COLUMNS}", f.len()),
            ));
        }
        let name = |i: usize| HEADER.split(',').nth(i).unwrap_or("?");
        let num = |i: usize| -> Result<f64> {
            f[i].parse::<f64>()
                .map_err(|_| err(line_no, format!("{}: {:?} is not a number", name(i), f[i])))
        };
        let opt_num = |i: usize| -> Result<Option<f64>> {
            if f[i].is_empty() {
                Ok(None)
            } else {
                num(i).map(Some)
            }
        };
        let n: u32 = f[4]
            .parse()
            .map_err(|_| err(line_no, format!("n: {:?} is not a cycle count", f[4])))?;
        let seed = if f[2].is_empty() {
            None
        } else {
            Some(
                f[2].parse::<u64>()
                    .map_err(|_| err(line_no, format!("seed: {:?} is not an integer", f[2])))?,
            )
        };
        let log = f[18].to_string();
        let protocol = ProtocolInfo {
            cycles: 0,
            shear_rate_per_s: num(5)?,
            working_pressure_n_per_m: num(6)?,
            max_pressure_n_per_m: num(7)?,
            averaging_window_s: [num(8)?, num(9)?],
            shear_duration_s: num(10)?,
        };
        let run = runs.entry(log.clone()).or_insert_with(|| {
            order.push(log.clone());
            RecordedRun {
                source: log.clone(),
                id: log.clone(),
                realization: f[1].to_string(),
                seed,
                friction: None,
                protocol,
                phi_at_max: Vec::new(),
                loop_points: Vec::new(),
                shear: None,
                particles: None,
            }
        });
        run.friction = opt_num(3)?;
        match f[0] {
            "cycle" => {
                run.phi_at_max.push((n, num(11)?));
                // A training run's protocol counts its cycles.
                run.protocol.cycles = run.protocol.cycles.max(n);
            }
            "shear" => {
                run.protocol.cycles = n
                    .checked_sub(1)
                    .ok_or_else(|| err(line_no, "n: a shear's n is at least 1".to_string()))?;
                run.shear = Some(ShearRecord {
                    gap0_m: num(12)?,
                    phi_before: num(13)?,
                    phi_sheared: num(14)?,
                    mean_dilation_m: num(15)?,
                    sample_rate_hz: num(17)?,
                    spectrum: None,
                    trace: Trace {
                        bucket_s: 0.0,
                        buckets: Vec::new(),
                    },
                });
            }
            other => {
                return Err(err(
                    line_no,
                    format!("row: {other:?}, expected `cycle` or `shear`"),
                ))
            }
        }
    }
    Ok(order
        .into_iter()
        .filter_map(|log| runs.remove(&log))
        .collect())
}
