//! The accuracy study's figure: error against CPU time for each knob, with the Pareto front.

use super::*;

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
