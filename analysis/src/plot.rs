//! The paper's figures from an analysis, each as SVG and PNG: the P–Φ loops of training along n,
//! X_n against n (log-log) with its fits, δ(t), the averaged spectrum S(f), ⟨δ⟩ against γ̇ for
//! each μ, A[D_{n+1} − D_n] against n with its fits, and a picture of a packing.
//!
//! Text is drawn with DejaVu Sans, embedded in the binary (the `dejavu` crate), so plots need
//! nothing installed; `SHEARCELL_FONT=/path/to/font.ttf` overrides it. Log axes show only positive values; what a log axis cannot
//! show (a zero or negative difference) is counted in the figure's caption, never dropped silently.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::fit::PowerLaw;
use crate::pipeline::Analysis;
use crate::run::RecordedRun;

const SIZE: (u32, u32) = (1000, 700);
const LABEL: u32 = 24;
const CAPTION: u32 = 28;

type PlotResult = Result<(), String>;

fn register_font() -> Result<(), String> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let bytes: &'static [u8] = match std::env::var_os("SHEARCELL_FONT") {
            Some(path) => {
                let path = PathBuf::from(path);
                let bytes = std::fs::read(&path).map_err(|e| {
                    format!(
                        "SHEARCELL_FONT={}: cannot read the font: {e}",
                        path.display()
                    )
                })?;
                // The font lives as long as the process: plotters wants it 'static.
                Box::leak(bytes.into_boxed_slice())
            }
            None => dejavu::sans::regular(),
        };
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| "the font (SHEARCELL_FONT) is not a valid TrueType font".to_string())
    })
    .clone()
}

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// Draw a figure as NAME.svg and NAME.png in `dir`.
macro_rules! render {
    ($dir:expr, $name:expr, $files:expr, |$root:ident| $draw:expr) => {{
        let svg = $dir.join(format!("{}.svg", $name));
        {
            let $root = SVGBackend::new(&svg, SIZE).into_drawing_area();
            $root.fill(&WHITE).map_err(err)?;
            $draw?;
            $root.present().map_err(err)?;
        }
        let png = $dir.join(format!("{}.png", $name));
        {
            let $root = BitMapBackend::new(&png, SIZE).into_drawing_area();
            $root.fill(&WHITE).map_err(err)?;
            $draw?;
            $root.present().map_err(err)?;
        }
        $files.push(svg);
        $files.push(png);
    }};
}

/// Draw every figure the analysis has data for into `dir`; returns the files written.
pub fn write_plots(a: &Analysis, runs: &[RecordedRun], dir: &Path) -> Result<Vec<PathBuf>, String> {
    register_font()?;
    std::fs::create_dir_all(dir).map_err(err)?;
    let mut files = Vec::new();
    if let Some(run) = runs
        .iter()
        .filter(|r| r.loop_points.len() > 2)
        .max_by_key(|r| r.phi_at_max.len())
    {
        render!(dir, "loops", files, |root| loops(&root, run));
    }
    if a.training.iter().any(|t| !t.x.is_empty()) {
        render!(dir, "x_n", files, |root| x_n(&root, a));
    }
    if let Some(run) = runs
        .iter()
        .filter(|r| r.shear.is_some())
        .max_by_key(|r| r.n())
    {
        render!(dir, "delta", files, |root| delta(&root, run));
    }
    if a.shear.iter().any(|g| g.spectrum.is_some()) {
        render!(dir, "spectrum", files, |root| spectrum(&root, a));
    }
    if !a.shear.is_empty() {
        render!(dir, "dilation_vs_rate", files, |root| dilation_vs_rate(
            &root, a
        ));
    }
    if a.scaling.iter().any(|s| !s.points.is_empty()) {
        render!(dir, "scaling", files, |root| scaling(&root, a));
    }
    if let Some((run, p)) = runs
        .iter()
        .rev()
        .find_map(|r| r.particles.as_ref().map(|p| (r, p)))
    {
        render!(dir, "packing", files, |root| packing(&root, run, p));
    }
    Ok(files)
}

/// A chart with both axes logarithmic.
type LogLogChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<LogCoord<f64>, LogCoord<f64>>>;

/// A log-log chart of a series against n, its title counting the values a log axis cannot show
/// (they are fitted all the same).
fn log_log_chart<'a, DB: DrawingBackend + 'a>(
    root: &'a DrawingArea<DB, Shift>,
    title: &str,
    hidden: usize,
    n_max: f64,
    (lo, hi): (f64, f64),
) -> Result<LogLogChart<'a, DB>, String> {
    let title = if hidden > 0 {
        format!("{title} ({hidden} values ≤ 0 not shown; fitted all the same)")
    } else {
        title.to_string()
    };
    ChartBuilder::on(root)
        .caption(title, ("sans-serif", CAPTION))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(100)
        .build_cartesian_2d((0.8..n_max * 1.25).log_scale(), (lo..hi).log_scale())
        .map_err(err)
}

/// The chart's series legend, in the upper right.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) -> PlotResult {
    legend_at(chart, SeriesLabelPosition::UpperRight)
}

/// The legend in a corner the data leave free (X_n falls from the upper left: the lower left).
fn legend_at<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> PlotResult {
    chart
        .configure_series_labels()
        .label_font(("sans-serif", LABEL))
        .position(position)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)
}

/// The chart's grid and axis labels.
fn axes<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    x_desc: impl Into<String>,
    y_desc: impl Into<String>,
) -> PlotResult
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .label_style(("sans-serif", LABEL))
        .draw()
        .map_err(err)
}

/// A tick label: four significant digits at most, trailing zeros dropped (a log axis's ticks
/// are computed, 0.6000000001 among them).
fn tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        return "0".to_string();
    }
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.2e}");
    }
    let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn color(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    // A single value (one shear rate) gets an axis of ±10% around it.
    let pad = if hi - lo > 1e-9 * hi.abs() {
        (hi - lo) * 0.05
    } else if hi != 0.0 {
        0.1 * hi.abs()
    } else {
        1.0
    };
    (lo - pad, hi + pad)
}

/// Decades added above a log chart's data, as a fraction of its range, so that a legend in the
/// upper corner sits clear of the points (it takes about a quarter of the chart's height).
const LEGEND_HEADROOM: f64 = 0.45;

fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| *v > 0.0 && v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.1, 10.0);
    }
    (lo / 1.5, hi * 1.5)
}

fn mu_label(mu: Option<f64>) -> String {
    mu.map_or_else(|| "μ unrecorded".to_string(), |m| format!("μ = {m}"))
}

/// The P–Φ loops of a training run, one per cycle, side by side along n.
fn loops<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &RecordedRun) -> PlotResult {
    let cycles: Vec<u32> = {
        let mut c: Vec<u32> = run
            .loop_points
            .iter()
            .map(|p| p.cycle)
            .filter(|&c| c > 0)
            .collect();
        c.dedup();
        c
    };
    let (phi_lo, phi_hi) = range(run.loop_points.iter().map(|p| p.packing_fraction));
    let span = phi_hi - phi_lo;
    let shift = |cycle: u32| f64::from(cycle.saturating_sub(1)) * span * 1.15;
    let x_hi = phi_lo + shift(cycles.last().copied().unwrap_or(1)) + span;
    let p_hi = run
        .loop_points
        .iter()
        .map(|p| p.pressure_n_per_m)
        .fold(0.0, f64::max)
        * 1.08;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "P–Φ loops of training, {} ({})",
                mu_label(run.friction),
                run.id
            ),
            ("sans-serif", CAPTION),
        )
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(80)
        .build_cartesian_2d(phi_lo..x_hi, 0.0..p_hi.max(1e-9))
        .map_err(err)?;
    axes(
        &mut chart,
        format!("Φ + (n − 1) × {:.4} (one loop per cycle n)", span * 1.15),
        "P [N/m]",
    )?;
    for &c in &cycles {
        for (compressing, col) in [(true, RED), (false, GREEN)] {
            let pts: Vec<(f64, f64)> = run
                .loop_points
                .iter()
                .filter(|p| p.cycle == c && p.compressing == compressing)
                .map(|p| (p.packing_fraction + shift(c), p.pressure_n_per_m))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                .map_err(err)?;
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, col.filled())))
                .map_err(err)?;
        }
        chart
            .draw_series(std::iter::once(Text::new(
                format!("n={c}"),
                (phi_lo + shift(c) + 0.3 * span, p_hi * 0.97),
                ("sans-serif", LABEL),
            )))
            .map_err(err)?;
    }
    Ok(())
}

/// Draw a fitted law over [1, n_max] on a chart.
fn law_points(f: &PowerLaw, n_max: f64) -> Vec<(f64, f64)> {
    (0..=100)
        .map(|k| {
            let n = 1.0 + (n_max - 1.0) * f64::from(k) / 100.0;
            (n, f.at(n))
        })
        .collect()
}

/// X_n against n, log-log, per μ, with the fits.
fn x_n<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, a: &Analysis) -> PlotResult {
    let n_max = a
        .training
        .iter()
        .flat_map(|t| t.x.iter().map(|p| f64::from(p.n)))
        .fold(1.0, f64::max);
    let hidden: usize = a
        .training
        .iter()
        .flat_map(|t| &t.x)
        .filter(|p| p.value.mean <= 0.0)
        .count();
    let (lo, hi) = log_range(
        a.training
            .iter()
            .flat_map(|t| t.x.iter().map(|p| p.value.mean)),
    );
    let mut chart = log_log_chart(
        root,
        "X_n = Φ_(n+1)(P_max) − Φ_n(P_max)",
        hidden,
        n_max,
        (lo, hi),
    )?;
    axes(&mut chart, "n", "X_n")?;
    for (k, t) in a.training.iter().enumerate() {
        let col = color(k);
        let shown: Vec<(f64, f64, f64)> =
            t.x.iter()
                .filter(|p| p.value.mean > 0.0)
                .map(|p| (f64::from(p.n), p.value.mean, p.value.se))
                .collect();
        chart
            .draw_series(shown.iter().map(|&(n, y, se)| {
                ErrorBar::new_vertical(n, (y - se).max(lo), y, y + se, col.filled(), 8)
            }))
            .map_err(err)?
            .label(mu_label(t.friction))
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, col.filled()));
        chart
            .draw_series(
                shown
                    .iter()
                    .map(|&(n, y, _)| Circle::new((n, y), 5, col.filled())),
            )
            .map_err(err)?;
        if let Some(f) = &t.x_fit {
            chart
                .draw_series(LineSeries::new(law_points(f, n_max), col.stroke_width(2)))
                .map_err(err)?
                .label(format!("{:.3} n^−{:.2}", f.a, f.b))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], col.stroke_width(2)));
        }
        if let (Some(f), Some(c)) = (&t.x_inverse_fit, &t.c_inverse) {
            let dashed = col.mix(0.5).stroke_width(2);
            chart
                .draw_series(LineSeries::new(law_points(f, n_max), dashed))
                .map_err(err)?
                .label(format!("1/(C n), C = {:.0} ± {:.0}", c.mean, c.se))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], dashed));
        }
        // The recursion form, which A uses: the thickest line.
        if let Some(r) = &t.x_recursion_fit {
            let thick = col.stroke_width(4);
            let curve: Vec<(f64, f64)> = (0..=100)
                .map(|k| 1.0 + (n_max - 1.0) * f64::from(k) / 100.0)
                .filter(|&n| n + r.n0 > 0.0)
                .map(|n| (n, r.at(n)))
                .collect();
            chart
                .draw_series(LineSeries::new(curve, thick))
                .map_err(err)?
                .label(format!(
                    "1/(C (n + n₀)), C = {:.0} ± {:.0}, n₀ = {:.2}",
                    r.c, r.c_se, r.n0
                ))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], thick));
        }
    }
    legend_at(&mut chart, SeriesLabelPosition::LowerLeft)?;
    Ok(())
}

/// δ(t) of one shear (min/max per time bucket).
fn delta<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, run: &RecordedRun) -> PlotResult {
    let Some(shear) = &run.shear else {
        return Ok(());
    };
    let trace = &shear.trace;
    let pts: Vec<(f64, f64, f64)> = trace
        .buckets
        .iter()
        .enumerate()
        .filter_map(|(k, b)| {
            b.map(|(lo, hi)| ((k as f64 + 0.5) * trace.bucket_s, lo * 1e6, hi * 1e6))
        })
        .collect();
    let (lo, hi) = range(pts.iter().flat_map(|p| [p.1, p.2]));
    let t_max = run.protocol.shear_duration_s;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "δ(t) after {} training cycles, {}, γ̇ = {} 1/s, P_w = {} N/m",
                run.protocol.cycles,
                mu_label(run.friction),
                run.protocol.shear_rate_per_s,
                run.protocol.working_pressure_n_per_m
            ),
            ("sans-serif", CAPTION - 4),
        )
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(100)
        .build_cartesian_2d(0.0..t_max, lo..hi)
        .map_err(err)?;
    axes(&mut chart, "t since shear start [s]", "δ [µm]")?;
    chart
        .draw_series(
            pts.iter().map(|&(t, lo, hi)| {
                PathElement::new([(t, lo), (t, hi)], PALETTE[0].stroke_width(1))
            }),
        )
        .map_err(err)?;
    let [w0, w1] = run.protocol.averaging_window_s;
    let mean = shear.mean_dilation_m * 1e6;
    chart
        .draw_series(LineSeries::new(
            [(w0, mean), (w1, mean)],
            RED.stroke_width(3),
        ))
        .map_err(err)?
        .label(format!("⟨δ⟩ = {mean:.1} µm over [{w0}, {w1}] s"))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED.stroke_width(3)));
    legend(&mut chart)?;
    Ok(())
}

/// The averaged spectra of δ − ⟨δ⟩, one line per (μ, γ̇, P_w) at its largest n.
fn spectrum<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, a: &Analysis) -> PlotResult {
    let mut best: std::collections::BTreeMap<String, &crate::pipeline::ShearGroup> =
        std::collections::BTreeMap::new();
    for g in a.shear.iter().filter(|g| g.spectrum.is_some()) {
        let key = format!(
            "{:?}/{}/{}",
            g.friction, g.shear_rate_per_s, g.working_pressure_n_per_m
        );
        let e = best.entry(key).or_insert(g);
        if g.n > e.n {
            *e = g;
        }
    }
    // Up to 4× the highest dominant frequency (or 50 bins).
    let f_max = best
        .values()
        .filter_map(|g| g.peak.map(|p| p.frequency_hz))
        .fold(0.0, f64::max)
        * 4.0;
    let lines: Vec<(String, Vec<(f64, f64)>)> = best
        .values()
        .filter_map(|g| {
            let s = g.spectrum.as_ref()?;
            let top = if f_max > 0.0 {
                f_max
            } else {
                50.0 * s.resolution_hz
            };
            let pts = s
                .amplitude
                .iter()
                .enumerate()
                .skip(1)
                .map(|(k, v)| (k as f64 * s.resolution_hz, v * 1e6))
                .take_while(|(f, _)| *f <= top)
                .collect();
            Some((
                format!(
                    "{}, γ̇ = {}, n = {} ({} runs)",
                    mu_label(g.friction),
                    g.shear_rate_per_s,
                    g.n,
                    g.runs.len()
                ),
                pts,
            ))
        })
        .collect();
    let (x_lo, x_hi) = range(lines.iter().flat_map(|l| l.1.iter().map(|p| p.0)));
    let (_, y_hi) = range(lines.iter().flat_map(|l| l.1.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(root)
        .caption(
            "S(f) of δ − ⟨δ⟩ on the averaging window, averaged over realizations",
            ("sans-serif", CAPTION - 4),
        )
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(100)
        .build_cartesian_2d(x_lo.max(0.0)..x_hi, 0.0..y_hi)
        .map_err(err)?;
    axes(&mut chart, "f [Hz]", "|S(f)| [µm]")?;
    for (k, (label, pts)) in lines.into_iter().enumerate() {
        let col = color(k);
        chart
            .draw_series(LineSeries::new(pts, col.stroke_width(2)))
            .map_err(err)?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], col.stroke_width(2)));
    }
    legend(&mut chart)?;
    Ok(())
}

/// ⟨δ⟩ against γ̇, one line per μ (at each μ's largest n).
fn dilation_vs_rate<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, a: &Analysis) -> PlotResult {
    let mut by_mu: std::collections::BTreeMap<
        String,
        (Option<f64>, Vec<&crate::pipeline::ShearGroup>),
    > = std::collections::BTreeMap::new();
    for g in &a.shear {
        by_mu
            .entry(format!("{:?}", g.friction))
            .or_insert_with(|| (g.friction, Vec::new()))
            .1
            .push(g);
    }
    // (μ, n, [(γ̇, ⟨δ⟩, s.e.)]) per μ.
    type RateSeries = (Option<f64>, u32, Vec<(f64, f64, f64)>);
    let series: Vec<RateSeries> = by_mu
        .into_values()
        .map(|(mu, gs)| {
            let n = gs.iter().map(|g| g.n).max().unwrap_or(1);
            let mut pts: Vec<(f64, f64, f64)> = gs
                .iter()
                .filter(|g| g.n == n)
                .map(|g| {
                    (
                        g.shear_rate_per_s,
                        g.mean_dilation_m.mean * 1e6,
                        g.mean_dilation_m.se * 1e6,
                    )
                })
                .collect();
            pts.sort_by(|x, y| x.0.total_cmp(&y.0));
            (mu, n, pts)
        })
        .collect();
    let (x_lo, x_hi) = range(series.iter().flat_map(|s| s.2.iter().map(|p| p.0)));
    let (y_lo, y_hi) = range(
        series
            .iter()
            .flat_map(|s| s.2.iter().flat_map(|p| [p.1 - p.2, p.1 + p.2])),
    );
    let mut chart = ChartBuilder::on(root)
        .caption(
            "⟨δ⟩ against shear rate, per friction coefficient",
            ("sans-serif", CAPTION),
        )
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(100)
        .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)
        .map_err(err)?;
    axes(&mut chart, "γ̇ [1/s]", "⟨δ⟩ [µm]")?;
    for (k, (mu, n, pts)) in series.into_iter().enumerate() {
        let col = color(k);
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0, p.1)),
                col.stroke_width(2),
            ))
            .map_err(err)?
            .label(format!("{}, n = {n}", mu_label(mu)))
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, col.filled()));
        chart
            .draw_series(
                pts.iter().map(|&(x, y, se)| {
                    ErrorBar::new_vertical(x, y - se, y, y + se, col.filled(), 8)
                }),
            )
            .map_err(err)?;
    }
    legend(&mut chart)?;
    Ok(())
}

/// A[D_{n+1} − D_n] against n, log-log, per group, with the fits, the collapse and the paper's.
fn scaling<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, a: &Analysis) -> PlotResult {
    let n_max = a
        .scaling
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.n))
        .fold(2.0, f64::max);
    let hidden = a
        .scaling
        .iter()
        .flat_map(|s| &s.points)
        .filter(|p| p.y <= 0.0)
        .count();
    let (lo, hi) = log_range(
        a.scaling
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.y))
            .chain([1.18, 1.18 * n_max.powf(-1.03)]),
    );
    // Room above the data for the legend (upper right), which covered the last points.
    let hi = hi * (hi / lo).powf(LEGEND_HEADROOM);
    let mut chart = log_log_chart(root, "A[D_(n+1) − D_n]", hidden, n_max, (lo, hi))?;
    axes(&mut chart, "n", "A[D_(n+1) − D_n]")?;
    for (k, s) in a.scaling.iter().enumerate() {
        let col = color(k);
        // Error bars: the bootstrap's 90% interval where there is one, else ± the s.e.
        let shown: Vec<(&crate::fit::Point, (f64, f64))> = s
            .points
            .iter()
            .zip(s.point_intervals.iter().chain(std::iter::repeat(&None)))
            .filter(|(p, _)| p.y > 0.0)
            .map(|(p, i)| {
                (
                    p,
                    i.map_or((p.y - p.sigma, p.y + p.sigma), |i| (i.lo, i.hi)),
                )
            })
            .collect();
        chart
            .draw_series(shown.iter().map(|(p, (l, h))| {
                ErrorBar::new_vertical(p.n, l.max(lo), p.y, h.max(lo), col.filled(), 8)
            }))
            .map_err(err)?
            .label(format!(
                "{}, γ̇ = {}",
                mu_label(s.friction),
                s.shear_rate_per_s
            ))
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, col.filled()));
        chart
            .draw_series(
                shown
                    .iter()
                    .map(|(p, _)| Circle::new((p.n, p.y), 5, col.filled())),
            )
            .map_err(err)?;
        if let Some(f) = &s.fit {
            chart
                .draw_series(LineSeries::new(law_points(f, n_max), col.stroke_width(2)))
                .map_err(err)?;
        }
    }
    if let Some(f) = a.collapse.as_ref().map(|c| &c.fit) {
        chart
            .draw_series(LineSeries::new(law_points(f, n_max), BLACK.stroke_width(3)))
            .map_err(err)?
            .label(format!("all: {:.2} n^−{:.2}", f.a, f.b))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(3)));
    }
    let paper = PowerLaw {
        a: 1.18,
        a_se: 0.0,
        b: 1.03,
        b_se: 0.0,
        b_fixed: true,
        points: 0,
        reduced_chi2: 0.0,
    };
    let grey = RGBColor(150, 150, 150).stroke_width(2);
    chart
        .draw_series(LineSeries::new(law_points(&paper, n_max), grey))
        .map_err(err)?
        .label("paper (simulation): 1.18 n^−1.03")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], grey));
    legend(&mut chart)?;
    Ok(())
}

/// A picture of a packing: small, large and wall disks in three colours.
fn packing<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &RecordedRun,
    p: &crate::run::Particles,
) -> PlotResult {
    let r_split = p.size_split_m();
    let (x_lo, x_hi) = range(
        p.x_m
            .iter()
            .zip(&p.radius_m)
            .flat_map(|(x, r)| [x - r, x + r]),
    );
    let (y_lo, y_hi) = range(
        p.y_m
            .iter()
            .zip(&p.radius_m)
            .flat_map(|(y, r)| [y - r, y + r]),
    );
    // Equal scales on both axes.
    let (w, h) = (f64::from(SIZE.0 - 60), f64::from(SIZE.1 - 100));
    let scale = (w / (x_hi - x_lo)).min(h / (y_hi - y_lo));
    let area = root
        .titled(
            &format!("{} at t = {:.2} s ({} disks)", run.id, p.t_s, p.x_m.len()),
            ("sans-serif", CAPTION),
        )
        .map_err(err)?;
    let to_px = |x: f64, y: f64| -> (i32, i32) {
        (
            (30.0 + (x - x_lo) * scale) as i32,
            (h + 10.0 - (y - y_lo) * scale) as i32,
        )
    };
    let small = RGBColor(44, 160, 44);
    let large = RGBColor(31, 119, 180);
    let wall = RGBColor(214, 39, 40);
    for (((&x, &y), &r), &k) in p.x_m.iter().zip(&p.y_m).zip(&p.radius_m).zip(&p.kind) {
        let col = match k {
            1 => wall,
            _ if r < r_split => small,
            _ => large,
        };
        let radius = ((r * scale) as i32).max(1);
        area.draw(&Circle::new(to_px(x, y), radius, col.filled()))
            .map_err(err)?;
    }
    Ok(())
}

/// One knob's points on the trade-off plot: (CPU time s, error).
pub struct TradeoffSeries {
    /// The knob, as the legend says it.
    pub label: String,
    /// Its settings.
    pub points: Vec<TradeoffPoint>,
}

/// One setting of a trade-off plot.
#[derive(Debug, Clone, PartialEq)]
pub struct TradeoffPoint {
    /// CPU time per run, s.
    pub cpu_s: f64,
    /// The error, or its upper bound where not resolved.
    pub error: f64,
    /// Its standard error (the bar: ± se).
    pub se: f64,
    /// Whether the error is resolved (a value) or only bounded (drawn as ▽ at the bound, and
    /// left out of the Pareto front).
    pub resolved: bool,
    /// The setting's name.
    pub label: String,
}

/// A legend drawn in `strip`, a band above a chart, clear of its data: each entry's mark in its
/// colour and its label, left to right, wrapping to a new line at the strip's width.
fn legend_strip<DB: DrawingBackend>(
    strip: &DrawingArea<DB, Shift>,
    entries: &[(String, RGBColor, &str)],
) -> PlotResult {
    let (mut x, mut y) = (20, 10);
    for (label, c, mark) in entries {
        let width = 40 + 11 * label.chars().count() as i32;
        if x + width > SIZE.0 as i32 - 20 {
            x = 20;
            y += 32;
        }
        strip
            .draw(&Text::new(
                mark.to_string(),
                (x, y),
                ("sans-serif", LABEL).into_font().color(c),
            ))
            .map_err(err)?;
        strip
            .draw(&Text::new(
                label.clone(),
                (x + 30, y),
                ("sans-serif", LABEL),
            ))
            .map_err(err)?;
        x += width;
    }
    Ok(())
}

/// Error against CPU time on log axes, as NAME.svg and NAME.png in `dir`: one series per knob,
/// resolved errors as dots with ± se bars, unresolved ones as ▽ at their upper bound, the
/// knob's Pareto front through its resolved points (each knob's errors are against its own
/// reference), `floor` (the seed-to-seed spread) dashed, and the legend in a strip above the
/// chart. An error of exactly 0 cannot be shown on a log axis: the caller leaves it out and the
/// table says it.
pub fn write_tradeoff_plot(
    series: &[TradeoffSeries],
    floor: Option<f64>,
    y_desc: &str,
    dir: &Path,
    name: &str,
) -> Result<Vec<PathBuf>, String> {
    register_font()?;
    std::fs::create_dir_all(dir).map_err(err)?;
    let mut files = Vec::new();
    render!(dir, name, files, |root| tradeoff(
        &root, series, floor, y_desc
    ));
    Ok(files)
}

fn tradeoff<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    series: &[TradeoffSeries],
    floor: Option<f64>,
    y_desc: &str,
) -> PlotResult {
    let positive = |p: &&TradeoffPoint| p.cpu_s > 0.0 && p.error > 0.0;
    let shown: Vec<&TradeoffPoint> = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(positive)
        .collect();
    // Whole decades, so that a log axis always has labelled ticks.
    let decades = |(lo, hi): (f64, f64)| {
        (
            10f64.powf(lo.log10().floor()),
            10f64.powf(hi.log10().ceil().max(lo.log10().floor() + 1.0)),
        )
    };
    let (x_lo, x_hi) = decades(log_range(shown.iter().map(|p| p.cpu_s)));
    let (y_lo, y_hi) = decades(log_range(
        shown
            .iter()
            .flat_map(|p| [p.error + p.se, (p.error - p.se).max(p.error / 10.0)])
            .chain(floor),
    ));
    // The legend in a strip above the chart, clear of the data.
    let (strip, body) = root.split_vertically(80);
    let mut entries: Vec<(String, RGBColor, &str)> = series
        .iter()
        .enumerate()
        .map(|(k, s)| (s.label.clone(), color(k), "●"))
        .collect();
    entries.push(("not resolved: below".into(), BLACK, "▽"));
    entries.push(("Pareto front of resolved points".into(), BLACK, "—"));
    if floor.is_some() {
        entries.push(("seed-to-seed spread".into(), RGBColor(127, 127, 127), "- -"));
    }
    legend_strip(&strip, &entries)?;
    let mut chart = ChartBuilder::on(&body)
        .caption("error against CPU time", ("sans-serif", CAPTION))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(100)
        .build_cartesian_2d((x_lo..x_hi).log_scale(), (y_lo..y_hi).log_scale())
        .map_err(err)?;
    axes(&mut chart, "CPU time per run [s]", y_desc)?;
    // Labels placed so far (pixel boxes): a label that would cover one moves down a line.
    let mut placed: Vec<(i32, i32, i32)> = Vec::new();
    for (k, s) in series.iter().enumerate() {
        let c = color(k);
        let (resolved, bounded): (Vec<&TradeoffPoint>, Vec<&TradeoffPoint>) =
            s.points.iter().filter(positive).partition(|p| p.resolved);
        chart
            .draw_series(
                resolved
                    .iter()
                    .map(|p| Circle::new((p.cpu_s, p.error), 6, c.filled())),
            )
            .map_err(err)?;
        chart
            .draw_series(resolved.iter().filter(|p| p.se > 0.0).map(|p| {
                ErrorBar::new_vertical(
                    p.cpu_s,
                    (p.error - p.se).max(y_lo),
                    p.error,
                    p.error + p.se,
                    c.stroke_width(2),
                    10,
                )
            }))
            .map_err(err)?;
        chart
            .draw_series(
                bounded
                    .iter()
                    .map(|p| TriangleMarker::new((p.cpu_s, p.error), -8, c.stroke_width(2))),
            )
            .map_err(err)?;
        let labels: Vec<_> = s
            .points
            .iter()
            .filter(positive)
            .map(|p| {
                let text = format!("  {}", p.label);
                let (x, y) = chart.backend_coord(&(p.cpu_s, p.error));
                let offset = label_offset(&mut placed, x, y, &text);
                EmptyElement::at((p.cpu_s, p.error))
                    + Text::new(text, offset, ("sans-serif", LABEL - 4).into_font())
            })
            .collect();
        chart.draw_series(labels).map_err(err)?;
        // Each knob's own front, through its resolved points: its errors are against its own
        // reference, and a bound is not a value to trade.
        let pts: Vec<(f64, f64)> = resolved.iter().map(|p| (p.cpu_s, p.error)).collect();
        let front = crate::tradeoff::pareto_front(&pts);
        if front.len() > 1 {
            chart
                .draw_series(LineSeries::new(front, c.stroke_width(2)))
                .map_err(err)?;
        }
    }
    if let Some(f) = floor.filter(|f| *f > 0.0) {
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x_lo, f), (x_hi, f)],
                8,
                6,
                RGBColor(127, 127, 127).stroke_width(2),
            ))
            .map_err(err)?;
    }
    Ok(())
}

/// The offset, in pixels, that keeps a label of `text` at pixel (x, y) clear of the labels in
/// `placed` (left, right, top of each): to the right of its point if that is free, else to its
/// left, else a line below or above; records where it went.
fn label_offset(placed: &mut Vec<(i32, i32, i32)>, x: i32, y: i32, text: &str) -> (i32, i32) {
    // The glyphs' height, and about half an em a character, in this font.
    let line = (LABEL as i32 - 4) * 4 / 5;
    let width = (text.trim().chars().count() as i32 + 2) * line / 2;
    let free = |dx: i32, dy: i32| {
        let (l, t) = (x + dx, y + dy);
        !placed
            .iter()
            .any(|&(pl, pr, pt)| l < pr && pl < l + width && (t - pt).abs() < line)
    };
    let left = -width - 4;
    let candidates = [
        (0, 0),
        (left, 0),
        (0, line),
        (left, line),
        (0, -line),
        (left, -line),
    ];
    let (dx, dy) = candidates
        .into_iter()
        .find(|&(dx, dy)| free(dx, dy))
        .unwrap_or((0, 0));
    placed.push((x + dx, x + dx + width, y + dy));
    (dx, dy)
}

/// The convergence study's figure (`convergence.svg`/`.png` in `dir`): each quantity against the
/// number of training cycles, one series per size with its 90% intervals, the extrapolation to
/// 4000 disks in black, and the paper's value dashed.
pub fn write_convergence_plot(
    c: &crate::convergence::Convergence,
    dir: &Path,
) -> Result<Vec<PathBuf>, String> {
    register_font()?;
    std::fs::create_dir_all(dir).map_err(err)?;
    let mut files = Vec::new();
    render!(dir, "convergence", files, |root| convergence(&root, c));
    Ok(files)
}

/// One series of the convergence figure: (cycles, value, interval) and how it is drawn.
struct ConvergenceSeries {
    label: String,
    color: RGBColor,
    points: Vec<(f64, f64, Option<crate::bootstrap::Interval>)>,
}

fn convergence<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    c: &crate::convergence::Convergence,
) -> PlotResult {
    use crate::convergence::Quantity;
    let (strip, body) = root.split_vertically(50);
    let panels = body.split_evenly((2, 2));
    let mut all_series: Vec<Vec<ConvergenceSeries>> = Vec::new();
    for (qi, q) in Quantity::ALL.iter().enumerate() {
        // Sizes side by side at each cycle count (offset by a tenth of a cycle), then 4000.
        let count = c.sizes.len() + 1;
        let offset = |k: usize| 0.1 * (k as f64 - (count - 1) as f64 / 2.0);
        let mut series: Vec<ConvergenceSeries> = c
            .sizes
            .iter()
            .enumerate()
            .map(|(k, &disks)| ConvergenceSeries {
                label: format!("{disks} disks"),
                color: color(k),
                points: c
                    .rows
                    .iter()
                    .filter(|r| r.disks == disks)
                    .filter_map(|r| {
                        let v = r.values[qi];
                        v.value
                            .map(|y| (f64::from(r.cycles) + offset(k), y, v.interval))
                    })
                    .collect(),
            })
            .collect();
        series.push(ConvergenceSeries {
            label: format!("extrapolated to {} disks", crate::convergence::PAPER_DISKS),
            color: BLACK,
            points: c
                .extrapolated
                .iter()
                .filter(|e| e.quantity == *q)
                .filter_map(|e| {
                    e.at_paper.value.map(|y| {
                        (
                            f64::from(e.cycles) + offset(count - 1),
                            y,
                            e.at_paper.interval,
                        )
                    })
                })
                .collect(),
        });
        all_series.push(series);
    }
    // The legend, once, in a strip above the panels.
    if let Some(first) = all_series.first() {
        let mut entries: Vec<(String, RGBColor, &str)> = first
            .iter()
            .map(|s| (s.label.clone(), s.color, "■"))
            .collect();
        entries.push(("paper".into(), BLACK, "- -"));
        legend_strip(&strip, &entries)?;
    }
    for ((panel, q), series) in panels.iter().zip(Quantity::ALL).zip(&all_series) {
        let cycles = c.rows.iter().map(|r| f64::from(r.cycles));
        let (x_lo, x_hi) = cycles.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x - 0.5), b.max(x + 0.5))
        });
        if !x_lo.is_finite() {
            continue;
        }
        // The axis spans the values and the paper's, plus the median interval's reach: one wild
        // interval (few trajectories) does not flatten every other.
        let values: Vec<f64> = series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .chain(q.paper())
            .collect();
        let mut reach: Vec<f64> = series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter_map(|p| p.2.map(|i| (i.hi - i.lo) / 2.0))
            .filter(|r| r.is_finite())
            .collect();
        reach.sort_by(f64::total_cmp);
        let half = reach.get(reach.len() / 2).copied().unwrap_or(0.0);
        let (lo, hi) = range(values.iter().copied());
        let (y_lo, y_hi) = (lo - half, hi + half);
        let mut chart = ChartBuilder::on(panel)
            .caption(q.label(), ("sans-serif", CAPTION))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(x_lo..x_hi, y_lo..y_hi)
            .map_err(err)?;
        // Whole cycles only on the x axis.
        chart
            .configure_mesh()
            .x_desc("training cycles")
            .y_desc(q.label())
            .x_labels(((x_hi - x_lo) as usize + 1).max(2))
            .x_label_formatter(&|v| {
                if (v - v.round()).abs() < 1e-6 {
                    format!("{}", v.round())
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|v| tick(*v))
            .label_style(("sans-serif", LABEL))
            .draw()
            .map_err(err)?;
        if let Some(p) = q.paper() {
            chart
                .draw_series(DashedLineSeries::new(
                    [(x_lo, p), (x_hi, p)],
                    8,
                    6,
                    BLACK.stroke_width(1),
                ))
                .map_err(err)?;
        }
        for s in series {
            let col = s.color;
            chart
                .draw_series(s.points.iter().filter_map(|&(x, y, i)| {
                    i.map(|i| {
                        ErrorBar::new_vertical(
                            x,
                            i.lo.max(y_lo),
                            y,
                            i.hi.min(y_hi),
                            col.stroke_width(1),
                            6,
                        )
                    })
                }))
                .map_err(err)?;
            chart
                .draw_series(
                    s.points
                        .iter()
                        .map(|&(x, y, _)| Circle::new((x, y), 5, col.filled())),
                )
                .map_err(err)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::label_offset;

    #[test]
    fn a_label_that_would_cover_another_moves_beside_it() {
        let mut placed = Vec::new();
        // Far apart: both where they belong.
        assert_eq!(label_offset(&mut placed, 100, 100, "  1/10"), (0, 0));
        assert_eq!(label_offset(&mut placed, 400, 300, "  1/20"), (0, 0));
        // A point just left of the first, whose label would run over the first: it goes to
        // the left of its point.
        let (dx, dy) = label_offset(&mut placed, 90, 105, "  1e-7");
        assert!(dx < 0 && dy == 0, "({dx}, {dy})");
        // A third in the same place: neither right nor left is free, so a line below.
        let (dx, dy) = label_offset(&mut placed, 90, 105, "  1e-8");
        assert!(dy > 0, "({dx}, {dy})");
        // Every placed box is clear of every other.
        for (a, &(al, ar, at)) in placed.iter().enumerate() {
            for &(bl, br, bt) in &placed[a + 1..] {
                let apart = ar <= bl || br <= al || (at - bt).abs() >= 16;
                assert!(apart, "{placed:?}");
            }
        }
    }
}
