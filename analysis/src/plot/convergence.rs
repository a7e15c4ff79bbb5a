//! The convergence study's figure: each estimate against the training cycles, per size.

use super::*;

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
