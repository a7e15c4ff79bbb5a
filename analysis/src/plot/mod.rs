//! Every figure, as SVG and PNG: the paper's from an analysis ([`paper`]: the P–Φ loops of
//! training along n, X_n against n with its fits, δ(t), the averaged spectrum S(f), ⟨δ⟩ against
//! γ̇ for each μ, A[D_{n+1} − D_n] against n with its fits, a picture of a packing), the accuracy
//! study's trade-off ([`accuracy`]) and the convergence study's ([`convergence`]). This module
//! holds what they share: the font, the chart helpers, the palette and the ranges.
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

mod accuracy;
mod convergence;
mod paper;

pub use accuracy::{write_tradeoff_plot, TradeoffPoint, TradeoffSeries};
pub use convergence::write_convergence_plot;
pub use paper::write_plots;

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
