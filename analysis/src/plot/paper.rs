//! The paper's figures from an analysis: the P–Φ loops, X_n, δ(t), S(f), ⟨δ⟩ against γ̇, the
//! scaling of A[D_{n+1} − D_n] and a picture of a packing.

use super::*;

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
                .label(if t.x_exponent_resolution.is_resolved() {
                    format!("{:.3} n^−{:.2}", f.a, f.b)
                } else {
                    "a n^−b: b not resolved".to_string()
                })
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], col.stroke_width(2)));
        }
        if let (Some(f), Some(c)) = (&t.x_inverse_fit, &t.c_inverse) {
            let dashed = col.mix(0.5).stroke_width(2);
            chart
                .draw_series(LineSeries::new(law_points(f, n_max), dashed))
                .map_err(err)?
                .label(if t.c_inverse_resolution.is_resolved() {
                    format!("1/(C n), C = {:.0} ± {:.0}", c.mean, c.se)
                } else {
                    "1/(C n): C not resolved".to_string()
                })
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
            // An unresolved C is not quoted (issue 32): the curve is the fit, its label says so.
            let label = if t.c_resolution.is_resolved() {
                format!(
                    "1/(C (n + n₀)), C = {:.0} ± {:.0}, n₀ = {:.2}",
                    r.c, r.c_se, r.n0
                )
            } else {
                "1/(C (n + n₀)): C not resolved (see the summary)".to_string()
            };
            chart
                .draw_series(LineSeries::new(curve, thick))
                .map_err(err)?
                .label(label)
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
            // The group's fit, dashed where its μ's C (so A, its scale) is not resolved.
            let points = law_points(f, n_max);
            if crate::resolution::scale_resolved(&a.training, s.friction) {
                chart
                    .draw_series(LineSeries::new(points, col.stroke_width(2)))
                    .map_err(err)?;
            } else {
                chart
                    .draw_series(DashedLineSeries::new(
                        points,
                        3,
                        5,
                        col.mix(0.6).stroke_width(2),
                    ))
                    .map_err(err)?;
            }
        }
    }
    if let Some(c) = &a.collapse {
        let points = law_points(&c.fit, n_max);
        if c.resolution.is_resolved() {
            let line = BLACK.stroke_width(3);
            chart
                .draw_series(LineSeries::new(points, line))
                .map_err(err)?
                .label(format!("all: {:.2} n^−{:.2}", c.fit.a, c.fit.b))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], line));
        } else {
            // Unresolved: dashed, and not quoted beside the paper's (issue 32); the paper's line
            // is the solid grey one.
            let line = BLACK.mix(0.6).stroke_width(2);
            chart
                .draw_series(DashedLineSeries::new(points, 3, 5, line))
                .map_err(err)?
                .label(match c.resolution {
                    crate::resolution::Resolution::ExponentOnly { .. } => {
                        format!("all: ∝ n^−{:.2}, amplitude not resolved", c.fit.b)
                    }
                    _ => "all: not resolved (see the summary)".to_string(),
                })
                .legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new([(0, 0), (5, 0)], line)
                        + PathElement::new([(9, 0), (14, 0)], line)
                        + PathElement::new([(18, 0), (20, 0)], line)
                });
        }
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
