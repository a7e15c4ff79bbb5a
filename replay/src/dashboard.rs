//! The dashboard: one frame drawn from a [`State`] — δ(t), the gauge and the gap, the live
//! spectrum of δ, the P–Φ loops of the current and previous cycles, protocol progress, rig state,
//! D so far, and for simulated runs the packing and the engine's diagnostics. Any terminal size
//! draws (a tiny one gets the status line only), with or without colour.

use ratatui::layout::{Constraint, Direction, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::canvas::{Canvas, Circle};
use ratatui::widgets::{Axis, Block, Borders, Chart, Dataset, Gauge, GraphType, Paragraph, Wrap};
use ratatui::Frame;

use crate::state::{State, WINDOW_S};

/// What the frame needs besides the state.
#[derive(Debug, Clone)]
pub struct View<'a> {
    /// The run's file.
    pub source: &'a str,
    /// Playback position, s.
    pub position_s: f64,
    /// The run's length, s.
    pub end_s: f64,
    /// Playback speed.
    pub speed: f64,
    /// Paused.
    pub paused: bool,
    /// Training cycles of the protocol.
    pub cycles: Option<u32>,
    /// Shear duration, s.
    pub shear_duration_s: Option<f64>,
    /// Use colour.
    pub colour: bool,
    /// Live (a run in progress) rather than a recording.
    pub live: bool,
    /// Live: messages the view dropped while it lagged (the recording has them all).
    pub dropped_for_view: u64,
}

/// The keys, as shown on screen.
pub const KEYS: &str =
    "q quit · space pause · s step · ←/→ ∓10 s · +/− speed · n/p phase · c/C cycle · 7⏎ cycle 7";
/// The keys of the live dashboard.
pub const LIVE_KEYS: &str =
    "q close the dashboard (the recording goes on) · e E-STOP: stop the run";

fn colour(view: &View, c: Color) -> Style {
    if view.colour {
        Style::default().fg(c)
    } else {
        Style::default()
    }
}

fn bounds(values: impl Iterator<Item = f64>) -> [f64; 2] {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return [0.0, 1.0];
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        lo.abs().max(1e-12) * 0.1
    };
    [lo - pad, hi + pad]
}

fn labels(b: [f64; 2], scale: f64, digits: usize) -> Vec<Span<'static>> {
    vec![
        Span::raw(format!("{:.digits$}", b[0] * scale)),
        Span::raw(format!("{:.digits$}", b[1] * scale)),
    ]
}

fn chart<'a>(
    title: &'a str,
    sets: Vec<Dataset<'a>>,
    x: [f64; 2],
    y: [f64; 2],
    y_scale: f64,
) -> Chart<'a> {
    Chart::new(sets)
        .block(Block::default().borders(Borders::ALL).title(title))
        .x_axis(Axis::default().bounds(x).labels(labels(x, 1.0, 1)))
        .y_axis(Axis::default().bounds(y).labels(labels(y, y_scale, 2)))
}

/// Draw one frame.
pub fn draw(frame: &mut Frame, state: &State, view: &View) {
    let area = frame.area();
    let status = status_line(state, view);
    let keys = if view.live { LIVE_KEYS } else { KEYS };
    if area.width < 40 || area.height < 12 {
        frame.render_widget(Paragraph::new(vec![status, Line::raw(keys)]), area);
        return;
    }
    let rows = Layout::default()
        .direction(Direction::Vertical)
        .constraints([
            Constraint::Length(1),
            Constraint::Percentage(35),
            Constraint::Percentage(35),
            Constraint::Min(5),
            Constraint::Length(1),
        ])
        .split(area);
    frame.render_widget(Paragraph::new(status), rows[0]);
    let halves = |r: Rect| {
        Layout::default()
            .direction(Direction::Horizontal)
            .constraints([Constraint::Percentage(60), Constraint::Percentage(40)])
            .split(r)
    };
    let top = halves(rows[1]);
    let middle = halves(rows[2]);
    let bottom = halves(rows[3]);
    delta(frame, top[0], state, view);
    spectrum(frame, top[1], state, view);
    gauge_and_gap(frame, middle[0], state, view);
    loops(frame, middle[1], state, view);
    progress(frame, bottom[0], state, view);
    packing(frame, bottom[1], state, view);
    frame.render_widget(Paragraph::new(keys), rows[4]);
}

fn status_line<'a>(state: &State, view: &View) -> Line<'a> {
    let mode = if view.live {
        "live".to_string()
    } else if view.paused {
        "paused".to_string()
    } else {
        format!("×{}", view.speed)
    };
    let phase = state.phase.as_ref().map_or_else(
        || "-".to_string(),
        |(p, c, _)| {
            if *c > 0 {
                format!("{p} (cycle {c})")
            } else {
                p.clone()
            }
        },
    );
    Line::from(vec![
        Span::styled("shearcell ", Style::default().add_modifier(Modifier::BOLD)),
        Span::raw(format!(
            "{}  t = {:.2} / {:.2} s  {mode}  {phase}",
            view.source, view.position_s, view.end_s
        )),
    ])
}

fn delta(frame: &mut Frame, area: Rect, state: &State, view: &View) {
    let lows: Vec<(f64, f64)> = state.delta.iter().map(|b| (b.0, b.1)).collect();
    let highs: Vec<(f64, f64)> = state.delta.iter().map(|b| (b.0, b.2)).collect();
    let now = view.position_s;
    let x = [(now - WINDOW_S).max(0.0), now.max(1e-9)];
    let y = bounds(state.delta.iter().flat_map(|b| [b.1, b.2]));
    let sets = vec![
        Dataset::default()
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(colour(view, Color::Cyan))
            .data(&lows),
        Dataset::default()
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(colour(view, Color::Cyan))
            .data(&highs),
    ];
    frame.render_widget(chart("δ(t) [µm], last 30 s", sets, x, y, 1e6), area);
}

fn spectrum(frame: &mut Frame, area: Rect, state: &State, view: &View) {
    let samples: Vec<f64> = state.recent_delta.iter().copied().collect();
    let pts: Vec<(f64, f64)> =
        shearcell_analysis::spectrum::amplitude_spectrum(&samples, state.delta_rate_hz)
            .map(|s| {
                // The low end, where the shear's modes are: the first 200 bins.
                s.amplitude
                    .iter()
                    .enumerate()
                    .skip(1)
                    .take(200)
                    .map(|(k, a)| (k as f64 * s.resolution_hz, a * 1e6))
                    .collect()
            })
            .unwrap_or_default();
    let x = bounds(pts.iter().map(|p| p.0));
    let y = [0.0, bounds(pts.iter().map(|p| p.1))[1]];
    let sets = vec![Dataset::default()
        .marker(Marker::Braille)
        .graph_type(GraphType::Line)
        .style(colour(view, Color::Yellow))
        .data(&pts)];
    frame.render_widget(
        chart("S(f) of δ [µm] against f [Hz]", sets, x, y, 1.0),
        area,
    );
}

fn gauge_and_gap(frame: &mut Frame, area: Rect, state: &State, view: &View) {
    let p: Vec<(f64, f64)> = state.pressure.iter().copied().collect();
    // The gap drawn on the gauge's axis: mapped onto its range.
    let pb = bounds(p.iter().map(|v| v.1));
    let gb = bounds(state.gap.iter().map(|v| v.1));
    let g: Vec<(f64, f64)> = state
        .gap
        .iter()
        .map(|(t, v)| (*t, pb[0] + (v - gb[0]) / (gb[1] - gb[0]) * (pb[1] - pb[0])))
        .collect();
    let now = view.position_s;
    let x = [(now - WINDOW_S).max(0.0), now.max(1e-9)];
    let gap_label = format!("gap {:.3}–{:.3} mm", gb[0] * 1e3, gb[1] * 1e3);
    let sets = vec![
        Dataset::default()
            .name("P [N/m]")
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(colour(view, Color::Red))
            .data(&p),
        Dataset::default()
            .name(gap_label)
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(colour(view, Color::Green))
            .data(&g),
    ];
    frame.render_widget(
        chart("gauge P [N/m] and gap, last 30 s", sets, x, pb, 1.0),
        area,
    );
}

fn loops(frame: &mut Frame, area: Rect, state: &State, view: &View) {
    if !state.phi_known && state.t_s > 0.0 {
        let text = "no Φ: the log's sample metadata has no grain_area_m2 and free_width_m \
                    (rig.toml [sample] on the cell)";
        frame.render_widget(
            Paragraph::new(text).wrap(Wrap { trim: true }).block(
                Block::default()
                    .borders(Borders::ALL)
                    .title("P [N/m] against Φ"),
            ),
            area,
        );
        return;
    }
    let x = bounds(state.loop_now.iter().chain(&state.loop_before).map(|p| p.1));
    let y = bounds(state.loop_now.iter().chain(&state.loop_before).map(|p| p.0));
    let now: Vec<(f64, f64)> = state.loop_now.iter().map(|(p, f)| (*f, *p)).collect();
    let before: Vec<(f64, f64)> = state.loop_before.iter().map(|(p, f)| (*f, *p)).collect();
    let sets = vec![
        Dataset::default()
            .name("previous cycle")
            .marker(Marker::Dot)
            .graph_type(GraphType::Scatter)
            .style(colour(view, Color::DarkGray))
            .data(&before),
        Dataset::default()
            .name("this cycle")
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(colour(view, Color::Magenta))
            .data(&now),
    ];
    let c = Chart::new(sets)
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title("P [N/m] against Φ"),
        )
        .x_axis(Axis::default().bounds(x).labels(labels(x, 1.0, 4)))
        .y_axis(Axis::default().bounds(y).labels(labels(y, 1.0, 1)));
    frame.render_widget(c, area);
}

fn progress(frame: &mut Frame, area: Rect, state: &State, view: &View) {
    let block = Block::default()
        .borders(Borders::ALL)
        .title("protocol and rig");
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let rows = Layout::default()
        .direction(Direction::Vertical)
        .constraints([Constraint::Length(1), Constraint::Min(1)])
        .split(inner);
    let (phase, cycle, started) = state
        .phase
        .clone()
        .unwrap_or_else(|| ("-".to_string(), 0, 0.0));
    let (ratio, label) = match (phase.as_str(), view.cycles, view.shear_duration_s) {
        ("shear", _, Some(d)) if d > 0.0 => {
            let done = (view.position_s - started).clamp(0.0, d);
            (
                done / d,
                format!("shear: {:.1} s of {d} s, {:.1} s left", done, d - done),
            )
        }
        (_, Some(n), _) if n > 0 => (
            f64::from(cycle.min(n)) / f64::from(n),
            format!("{phase}: cycle {cycle} of {n}"),
        ),
        _ => (0.0, phase.clone()),
    };
    frame.render_widget(
        Gauge::default()
            .gauge_style(colour(view, Color::Blue))
            .ratio(ratio.clamp(0.0, 1.0))
            .label(label),
        rows[0],
    );
    let mut lines = vec![
        Line::raw(format!(
            "steps held {} ({} unsettled) · clamps {} · shear drive {:.3} mm/s",
            state.steps,
            state.unsettled,
            if state.clamped { "ON" } else { "off" },
            state.drive_m_per_s * 1e3
        )),
        Line::raw(format!(
            "interlock {}",
            if state.rig.interlock.is_empty() {
                "none"
            } else {
                &state.rig.interlock
            }
        )),
        Line::raw(format!(
            "link: {} CRC · {} missing · {} resyncs · {} reconnects · {} out of range",
            state.rig.crc_errors,
            state.rig.sequence_gaps,
            state.rig.resyncs,
            state.rig.reconnects,
            state.rig.out_of_range
        )),
        Line::raw(match state.dilatancy() {
            Some(d) => format!("D so far = {:.3e}", d),
            None if !state.phi_known && state.t_s > 0.0 => {
                "D so far: - (no Φ: no sample geometry)".to_string()
            }
            None => "D so far: - (no shear yet)".to_string(),
        }),
    ];
    if !state.rig.note.is_empty() {
        lines.push(Line::raw(format!("link: {}", state.rig.note)));
    }
    if view.live {
        lines.push(Line::raw(format!(
            "view: {} messages dropped while drawing lagged (the recording has every one)",
            view.dropped_for_view
        )));
    }
    if let Some(d) = &state.diagnostics {
        lines.push(Line::raw(format!(
            "engine: Φ {:.4}, {} contacts, Z {:.2}, KE {:.2e} J, overlap {:.2e} m",
            d.packing_fraction, d.contacts, d.coordination, d.kinetic_energy_j, d.max_overlap_m
        )));
    }
    frame.render_widget(Paragraph::new(lines), rows[1]);
}

fn packing(frame: &mut Frame, area: Rect, state: &State, view: &View) {
    let block = Block::default().borders(Borders::ALL).title("packing");
    let Some(p) = &state.particles else {
        frame.render_widget(
            Paragraph::new("no /sim/particles in this run").block(block),
            area,
        );
        return;
    };
    let x = bounds(p.x_m.iter().copied());
    let y = bounds(p.y_m.iter().copied());
    let split = p.size_split_m();
    let canvas = Canvas::default()
        .block(block)
        .x_bounds(x)
        .y_bounds(y)
        .marker(Marker::Braille)
        .paint(|ctx| {
            for (((&cx, &cy), &r), &k) in p.x_m.iter().zip(&p.y_m).zip(&p.radius_m).zip(&p.kind) {
                let c = match k {
                    1 => Color::Red,
                    _ if r < split => Color::Green,
                    _ => Color::Blue,
                };
                ctx.draw(&Circle {
                    x: cx,
                    y: cy,
                    radius: r,
                    color: if view.colour { c } else { Color::Reset },
                });
            }
        });
    frame.render_widget(canvas, area);
}
