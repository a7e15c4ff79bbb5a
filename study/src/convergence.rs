//! `shearcell study convergence`: the convergence campaign's report. Each size's campaign
//! folder is read as `shearcell analyze` reads one, its runs grouped into trajectories, and
//! [`shearcell_analysis::convergence`] follows C, b and the collapse across cycles and sizes;
//! this module writes what it found: DIR/convergence.md, .csv, .json and the figure
//! (convergence.svg, .png).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use shearcell_analysis::bootstrap::Options;
use shearcell_analysis::convergence::{self, Convergence, Quantity, Size, Value, PAPER_DISKS};
use shearcell_analysis::laws::families;
use shearcell_analysis::load_logs;

use crate::error::{Result, StudyError};

/// One size's campaign folder, as named on the command line.
#[derive(Debug, Clone, PartialEq)]
pub struct Input {
    /// Disks of its scene.
    pub disks: u32,
    /// Its `campaign --out` folder.
    pub dir: PathBuf,
}

impl std::str::FromStr for Input {
    type Err = String;

    /// `DISKS=DIR`, e.g. `800=runs/convergence-800`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (disks, dir) = s
            .split_once('=')
            .ok_or_else(|| format!("`{s}`: expected DISKS=DIR, e.g. 800=runs/convergence-800"))?;
        let disks = disks
            .trim()
            .parse::<u32>()
            .ok()
            .filter(|&d| d > 0)
            .ok_or_else(|| format!("`{s}`: DISKS must be a positive whole number of disks"))?;
        Ok(Input {
            disks,
            dir: PathBuf::from(dir),
        })
    }
}

/// The study and the files it wrote.
#[derive(Debug)]
pub struct Report {
    /// What was computed.
    pub convergence: Convergence,
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// Read one size's campaign folder.
fn load(input: &Input) -> Result<Size> {
    let (runs, truncated) =
        load_logs(std::slice::from_ref(&input.dir), None).map_err(|e| StudyError::Campaign {
            path: input.dir.clone(),
            source: Box::new(e),
        })?;
    for (log, why) in truncated {
        eprintln!(
            "warning: {}: {why}; analysed as far as it goes",
            log.display()
        );
    }
    Ok(Size {
        disks: input.disks,
        families: families(&runs),
    })
}

/// Read every size's folder, run the study and write its files under `out`.
pub fn run(inputs: &[Input], out: &Path, options: Options) -> Result<Report> {
    let sizes = inputs.iter().map(load).collect::<Result<Vec<Size>>>()?;
    let convergence =
        convergence::convergence(&sizes, options).map_err(|source| StudyError::Analysis {
            what: "the convergence study".into(),
            source,
        })?;
    std::fs::create_dir_all(out).map_err(|source| StudyError::OutputFolder {
        path: out.to_path_buf(),
        source,
    })?;
    let mut files = Vec::new();
    for (name, text) in [
        ("convergence.md", markdown(&convergence, inputs)),
        ("convergence.csv", csv(&convergence)),
    ] {
        let path = out.join(name);
        std::fs::write(&path, text).map_err(|source| StudyError::Write {
            path: path.clone(),
            source,
        })?;
        files.push(path);
    }
    let path = out.join("convergence.json");
    let json = serde_json::to_string_pretty(&convergence).map_err(|source| StudyError::Json {
        path: path.clone(),
        source,
    })?;
    std::fs::write(&path, json + "\n").map_err(|source| StudyError::Write {
        path: path.clone(),
        source,
    })?;
    files.push(path);
    let plots =
        shearcell_analysis::plot::write_convergence_plot(&convergence, out).map_err(|message| {
            StudyError::Plot {
                name: "convergence",
                message,
            }
        })?;
    files.extend(plots);
    Ok(Report { convergence, files })
}

/// A value with its interval, to `digits` significant figures.
fn cell(v: &Value, digits: usize) -> String {
    let f = |x: f64| format_significant(x, digits);
    match (v.value, v.interval) {
        (Some(x), Some(i)) => format!("{} [{}, {}]", f(x), f(i.lo), f(i.hi)),
        (Some(x), None) => format!("{} (no interval)", f(x)),
        (None, _) => "not fitted".into(),
    }
}

/// `x` to `digits` significant figures, without an exponent for the magnitudes reported here.
fn format_significant(x: f64, digits: usize) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let magnitude = x.abs().log10().floor() as i32;
    let decimals = (digits as i32 - 1 - magnitude).max(0) as usize;
    format!("{x:.decimals$}")
}

/// The report in Markdown.
pub fn markdown(c: &Convergence, inputs: &[Input]) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "# Convergence: the paper's estimates against system size and training cycles\n\n\
         `shearcell study convergence {}` — 90% intervals from {} bootstrap resamples over each \
         size's training trajectories (seed {}); every estimate is that of `shearcell analyze` \
         (docs/analysis.md) on the runs cut to what that many cycles measure (Φ_n(P_max) at \
         n ≤ cycles, the shears at n ≤ cycles + 1). Intervals are bias-corrected percentile \
         intervals, their coverage measured on synthetic campaigns (analysis/tests/convergence.rs). \
         The rows of one size at successive cycles share their trajectories: their differences \
         are not independent.\n",
        inputs
            .iter()
            .map(|i| format!("{}={}", i.disks, i.dir.display()))
            .collect::<Vec<_>>()
            .join(" "),
        c.bootstrap.resamples,
        c.bootstrap.seed,
    );
    let _ = writeln!(
        o,
        "| disks | cycles | trajectories | {} |\n|---|---|---|{}",
        Quantity::ALL.map(Quantity::label).join(" | "),
        "---|".repeat(Quantity::ALL.len())
    );
    for r in &c.rows {
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} |",
            r.disks,
            r.cycles,
            r.trajectories,
            r.values
                .iter()
                .map(|v| cell(v, 3))
                .collect::<Vec<_>>()
                .join(" | ")
        );
    }
    let paper = Quantity::ALL.map(|q| {
        q.paper()
            .map_or_else(|| "not quoted".into(), |p| p.to_string())
    });
    let _ = writeln!(o, "| paper (4000) | | | {} |\n", paper.join(" | "));
    if !c.extrapolated.is_empty() {
        let _ = writeln!(
            o,
            "## Extrapolated to the paper's {PAPER_DISKS} disks\n\n\
             y(N) = y_∞ + s N^(−1/2) through the {} sizes (unweighted; the assumption: wall and \
             piston layers of fixed thickness in a cell of fixed aspect). Where the slope's \
             interval holds 0 the size dependence is not resolved and the extrapolation is the \
             sizes' mean, give or take.\n\n\
             | quantity | cycles | at {PAPER_DISKS} disks | slope s | paper |\n|---|---|---|---|---|",
            c.sizes.len()
        );
        for e in &c.extrapolated {
            let _ = writeln!(
                o,
                "| {} | {} | {} | {} | {} |",
                e.quantity.label(),
                e.cycles,
                cell(&e.at_paper, 3),
                cell(&e.slope, 3),
                e.quantity
                    .paper()
                    .map_or_else(|| "not quoted".into(), |p| p.to_string())
            );
        }
        o.push('\n');
    }
    if !c.notes.is_empty() {
        o.push_str("## Not computed\n\n");
        for n in &c.notes {
            let _ = writeln!(o, "- {n}");
        }
    }
    o
}

/// Every row and extrapolation as CSV (full precision; empty fields where there is none).
pub fn csv(c: &Convergence) -> String {
    let mut o = String::from("disks,cycles,trajectories,quantity,value,lo,hi\n");
    let field = |x: Option<f64>| x.map_or_else(String::new, |x| x.to_string());
    let mut line = |disks: &str, cycles: u32, k: String, q: &str, v: &Value| {
        let _ = writeln!(
            o,
            "{disks},{cycles},{k},{q},{},{},{}",
            field(v.value),
            field(v.interval.map(|i| i.lo)),
            field(v.interval.map(|i| i.hi))
        );
    };
    for r in &c.rows {
        for (q, v) in Quantity::ALL.iter().zip(&r.values) {
            line(
                &r.disks.to_string(),
                r.cycles,
                r.trajectories.to_string(),
                q.label(),
                v,
            );
        }
    }
    for e in &c.extrapolated {
        let q = e.quantity.label();
        line(
            "4000 (extrapolated)",
            e.cycles,
            String::new(),
            q,
            &e.at_paper,
        );
        line("slope", e.cycles, String::new(), q, &e.slope);
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inputs_parse_or_say_what_was_expected() {
        assert_eq!(
            "800=runs/c800".parse::<Input>(),
            Ok(Input {
                disks: 800,
                dir: PathBuf::from("runs/c800")
            })
        );
        for bad in ["runs/c800", "0=dir", "many=dir", "-3=dir"] {
            let e = bad.parse::<Input>().err().unwrap_or_default();
            assert!(e.contains("DISKS"), "{bad}: {e}");
        }
    }

    #[test]
    fn significant_figures() {
        assert_eq!(format_significant(388.42, 3), "388");
        assert_eq!(format_significant(1.2149, 3), "1.21");
        assert_eq!(format_significant(0.004_567, 2), "0.0046");
        assert_eq!(format_significant(-1.0, 3), "-1.00");
    }
}
