//! The review's figures (`draisine review --plots DIR`), in PNG and SVG, in the plain style
//! of the thesis' figures: white ground, black frame, serif labels with units, light grid.
//! Every time plot has the mode timeline shaded behind it, one colour per mode, as PX4's
//! Flight Review shades flight modes.
//!
//! Text in the PNGs is drawn with DejaVu Serif, embedded by the `dejavu` crate (pure Rust:
//! no fontconfig or freetype needed); the SVGs name the font family and leave rendering to
//! the viewer.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::review::{mode_spans, planned_path};
use draisine_engine::runner::ModeSpan;
use draisine_log::reader::{LogReader, SignalTable};
use draisine_log::signals::{COMMAND, ESTIMATE, REFERENCE, STATE, TRACKING};
use draisine_log::writer::LogError;

const FONT: &str = "serif";
const SIZE: (u32, u32) = (1000, 560);
/// Series longer than this are reduced to the minimum and maximum of each of this many
/// buckets, which keeps every peak.
const MAX_POINTS: usize = 2000;

static FONT_ONCE: Once = Once::new();

fn register_font() {
    FONT_ONCE.call_once(|| {
        // The embedded font is known good; a failure would only lose text, not plots.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::serif::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::serif::bold());
    });
}

/// One line of a time plot.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Times, s.
    pub t: Vec<f64>,
    /// Values, in the panel's unit.
    pub y: Vec<f64>,
    /// Colour.
    pub color: RGBColor,
    /// Drawn thin and light (requested values behind applied ones).
    pub faint: bool,
}

/// One panel of a time plot.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Axis label with unit.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
}

/// A figure of the review.
#[derive(Debug, Clone)]
pub enum Figure {
    /// Signals against time, panels stacked, mode bands behind.
    Time {
        /// Title.
        title: String,
        /// Panels, top to bottom.
        panels: Vec<Panel>,
        /// The mode timeline.
        modes: Vec<ModeSpan>,
    },
    /// Paths in the plane, equal scales.
    Plane {
        /// Title.
        title: String,
        /// Lines: legend, points, colour.
        paths: Vec<(String, Vec<[f64; 2]>, RGBColor)>,
    },
}

const BLACK_: RGBColor = RGBColor(0, 0, 0);
const RED_: RGBColor = RGBColor(200, 30, 30);
const BLUE_: RGBColor = RGBColor(30, 70, 200);
const GREEN_: RGBColor = RGBColor(20, 140, 60);
const GREY_: RGBColor = RGBColor(120, 120, 120);

/// Pastel fills for mode bands, in order of first appearance.
const BAND: [RGBColor; 8] = [
    RGBColor(200, 220, 255),
    RGBColor(255, 220, 190),
    RGBColor(210, 245, 210),
    RGBColor(245, 210, 245),
    RGBColor(255, 250, 190),
    RGBColor(210, 240, 245),
    RGBColor(235, 225, 205),
    RGBColor(225, 225, 225),
];

fn band_colors(modes: &[ModeSpan]) -> Vec<RGBColor> {
    let mut names: Vec<&str> = Vec::new();
    modes
        .iter()
        .map(|m| {
            let k = names.iter().position(|n| *n == m.name).unwrap_or_else(|| {
                names.push(&m.name);
                names.len() - 1
            });
            BAND[k % BAND.len()]
        })
        .collect()
}

/// Reduce a series to at most `2 * MAX_POINTS` points, keeping each bucket's extremes.
fn reduce(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let n = t.len().min(y.len());
    if n <= 2 * MAX_POINTS {
        return t.iter().zip(y).map(|(a, b)| (*a, *b)).collect();
    }
    let per = n.div_ceil(MAX_POINTS);
    let mut out = Vec::with_capacity(2 * MAX_POINTS + 2);
    for start in (0..n).step_by(per) {
        let end = (start + per).min(n);
        let (mut lo, mut hi) = (start, start);
        for i in start..end {
            if y[i] < y[lo] {
                lo = i;
            }
            if y[i] > y[hi] {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push((t[a], y[a]));
        if b != a {
            out.push((t[b], y[b]));
        }
    }
    out
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    // A flat signal still gets a readable axis: pad by 5 % of its magnitude.
    let pad = ((hi - lo) * 0.08)
        .max(0.05 * hi.abs().max(lo.abs()))
        .max(1e-9);
    (lo - pad, hi + pad)
}

type DrawResult<E> = Result<(), DrawingAreaErrorKind<E>>;

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    modes: &[ModeSpan],
    t_range: (f64, f64),
    caption: Option<&str>,
    x_label: bool,
) -> DrawResult<DB::ErrorType> {
    let reduced: Vec<Vec<(f64, f64)>> = panel.series.iter().map(|s| reduce(&s.t, &s.y)).collect();
    let (y0, y1) = range(reduced.iter().flatten().map(|p| p.1));
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(8)
        .x_label_area_size(if x_label { 42 } else { 22 })
        .y_label_area_size(78);
    if let Some(c) = caption {
        builder.caption(c, (FONT, 22));
    }
    let mut chart = builder.build_cartesian_2d(t_range.0..t_range.1, y0..y1)?;
    // Mode bands first, behind everything.
    let colors = band_colors(modes);
    chart.draw_series(
        modes
            .iter()
            .zip(&colors)
            .map(|(m, c)| Rectangle::new([(m.enter_s, y0), (m.exit_s, y1)], c.mix(0.6).filled())),
    )?;
    let span = t_range.1 - t_range.0;
    chart.draw_series(
        modes
            .iter()
            .filter(|m| m.duration_s() > 0.07 * span)
            .map(|m| {
                Text::new(
                    m.name.clone(),
                    (m.enter_s + 0.005 * span, y1 - 0.02 * (y1 - y0)),
                    (FONT, 13).into_font().color(&GREY_),
                )
            }),
    )?;
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(panel.y_label.as_str())
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 16))
        .bold_line_style(RGBColor(215, 215, 215))
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK_);
    if x_label {
        mesh.x_desc("time [s]");
    }
    mesh.draw()?;
    for (s, points) in panel.series.iter().zip(reduced) {
        let style = if s.faint {
            s.color.mix(0.35).stroke_width(1)
        } else {
            s.color.stroke_width(2)
        };
        let color = s.color;
        chart
            .draw_series(LineSeries::new(points, style))?
            .label(s.label.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK_)
        .draw()?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &Figure,
) -> DrawResult<DB::ErrorType> {
    register_font();
    root.fill(&WHITE)?;
    match fig {
        Figure::Time {
            title,
            panels,
            modes,
        } => {
            let ts = || {
                panels
                    .iter()
                    .flat_map(|p| p.series.iter())
                    .flat_map(|s| s.t.iter().copied())
            };
            let t0 = ts().fold(f64::INFINITY, f64::min);
            let t1 = ts().fold(f64::NEG_INFINITY, f64::max);
            // Time axes span the data exactly.
            let t_range = if t0.is_finite() && t1 > t0 {
                (t0, t1)
            } else {
                range(ts())
            };
            let areas = root.split_evenly((panels.len().max(1), 1));
            for (k, (panel, area)) in panels.iter().zip(&areas).enumerate() {
                let caption = (k == 0).then_some(title.as_str());
                draw_panel(area, panel, modes, t_range, caption, k + 1 == panels.len())?;
            }
        }
        Figure::Plane { title, paths } => {
            let (xs, ys) = equal_scales(&root, paths.iter().flat_map(|p| p.1.iter().copied()), 0.0);
            let mut chart = ChartBuilder::on(&root)
                .caption(title.as_str(), (FONT, 22))
                .margin(10)
                .x_label_area_size(42)
                .y_label_area_size(60)
                .build_cartesian_2d(xs, ys)?;
            chart
                .configure_mesh()
                .x_desc("x [m]")
                .y_desc("y [m]")
                .label_style((FONT, 15))
                .axis_desc_style((FONT, 16))
                .bold_line_style(RGBColor(215, 215, 215))
                .light_line_style(TRANSPARENT)
                .draw()?;
            for (label, points, color) in paths {
                let color = *color;
                let pts: Vec<(f64, f64)> = points.iter().map(|p| (p[0], p[1])).collect();
                let t: Vec<f64> = pts.iter().map(|p| p.0).collect();
                let y: Vec<f64> = pts.iter().map(|p| p.1).collect();
                let pts = if pts.len() > 2 * MAX_POINTS {
                    // Keep the path's shape: plain striding, not extremes.
                    let step = pts.len().div_ceil(2 * MAX_POINTS);
                    let mut v: Vec<(f64, f64)> = pts.iter().step_by(step).copied().collect();
                    if let Some(last) = pts.last() {
                        v.push(*last);
                    }
                    v
                } else {
                    t.into_iter().zip(y).collect()
                };
                if let Some(start) = pts.first().copied() {
                    chart.draw_series(std::iter::once(Circle::new(start, 4, color.filled())))?;
                }
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
                    .label(label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .label_font((FONT, 14))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK_)
                .draw()?;
        }
    }
    root.present()?;
    Ok(())
}

/// Axis ranges in the plane that hold `points` with equal scales on both axes for the
/// drawing area's aspect (the narrower extent widened), padded by `pad` m beyond the
/// [`range`] padding.
fn equal_scales<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    points: impl Iterator<Item = [f64; 2]> + Clone,
    pad: f64,
) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let (x0, x1) = range(points.clone().map(|q| q[0]));
    let (y0, y1) = range(points.map(|q| q[1]));
    let (w, h) = root.dim_in_pixel();
    let aspect = f64::from(w.saturating_sub(100)) / f64::from(h.saturating_sub(90)).max(1.0);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let half_w = ((x1 - x0) / 2.0 + pad).max(((y1 - y0) / 2.0 + pad) * aspect);
    let half_h = half_w / aspect;
    (cx - half_w..cx + half_w, cy - half_h..cy + half_h)
}

/// Write a figure as `BASE.png` and `BASE.svg`; returns both paths.
pub fn write_figure(fig: &Figure, base: &Path) -> Result<[PathBuf; 2], LogError> {
    let png = base.with_extension("png");
    let svg = base.with_extension("svg");
    let err = |path: &Path, e: String| LogError::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(e),
    };
    draw(BitMapBackend::new(&png, SIZE).into_drawing_area(), fig)
        .map_err(|e| err(&png, e.to_string()))?;
    draw(SVGBackend::new(&svg, SIZE).into_drawing_area(), fig)
        .map_err(|e| err(&svg, e.to_string()))?;
    Ok([png, svg])
}

fn series(
    table: &SignalTable,
    field: &str,
    label: &str,
    scale: f64,
    color: RGBColor,
) -> Option<Series> {
    let y = table.column(field)?.iter().map(|v| v * scale).collect();
    Some(Series {
        label: label.to_string(),
        t: table.t_s.clone(),
        y,
        color,
        faint: false,
    })
}

fn faint(s: Option<Series>) -> Option<Series> {
    s.map(|s| Series { faint: true, ..s })
}

/// The review's figures for a log, by file stem. Figures whose signals the log does not
/// hold are left out (pitch when the front wheel never left the ground).
pub fn figures(log: &LogReader) -> Vec<(String, Figure)> {
    let end = log.recovery.last_message_s;
    let modes = mode_spans(log.modes(), end);
    let truth = log.signals(STATE.topic).filter(|s| !s.is_empty());
    let (state, which) = match truth {
        Some(s) => (Some(s), "true state"),
        None => (log.signals(ESTIMATE.topic), "estimate"),
    };
    let deg = 1f64.to_degrees();
    let time = |title: &str, panels: Vec<Panel>| Figure::Time {
        title: title.to_string(),
        panels,
        modes: modes.clone(),
    };
    let panel = |y_label: &str, series: Vec<Option<Series>>| Panel {
        y_label: y_label.to_string(),
        series: series.into_iter().flatten().collect(),
    };
    let mut out = Vec::new();
    if let Some(s) = state {
        out.push((
            "roll_balancer".to_string(),
            time(
                &format!("Roll and balancer angle ({which})"),
                vec![panel(
                    "angle [deg]",
                    vec![
                        series(s, "alpha", "roll α", deg, BLACK_),
                        series(s, "beta", "balancer β", deg, RED_),
                    ],
                )],
            ),
        ));
        out.push((
            "angular_velocities".to_string(),
            time(
                &format!("Angular velocities ({which})"),
                vec![panel(
                    "rate [deg/s]",
                    vec![
                        series(s, "alpha_dot", "roll rate α̇", deg, BLACK_),
                        series(s, "beta_dot", "balancer rate β̇", deg, RED_),
                        series(s, "pitch_dot", "pitch rate", deg, GREEN_),
                    ],
                )],
            ),
        ));
        let reference = log.signals(REFERENCE.topic);
        out.push((
            "speed".to_string(),
            time(
                "Rear wheel speed",
                vec![panel(
                    "speed [m/s]",
                    vec![
                        reference.and_then(|r| faint(series(r, "speed", "reference", 1.0, BLUE_))),
                        series(s, "v_r", "v_r", 1.0, BLACK_),
                    ],
                )],
            ),
        ));
        let pitch = s.column("pitch").unwrap_or(&[]);
        if pitch.iter().any(|p| *p != 0.0) {
            out.push((
                "pitch".to_string(),
                time(
                    "Pitch (wheelie)",
                    vec![panel(
                        "pitch [deg]",
                        vec![series(s, "pitch", "pitch", deg, BLACK_)],
                    )],
                ),
            ));
        }
        let driven: Vec<[f64; 2]> = match (s.column("x"), s.column("y")) {
            (Some(x), Some(y)) => x.iter().zip(y).map(|(a, b)| [*a, *b]).collect(),
            _ => Vec::new(),
        };
        let mut paths = Vec::new();
        let planned = planned_path(log);
        if !planned.is_empty() {
            paths.push(("planned".to_string(), planned, BLUE_));
        }
        paths.push(("driven".to_string(), driven, BLACK_));
        out.push((
            "path".to_string(),
            Figure::Plane {
                title: "Path of the rear contact".to_string(),
                paths,
            },
        ));
    }
    if let Some(c) = log.signals(COMMAND.topic) {
        out.push((
            "torques_forces".to_string(),
            time(
                "Actuator commands (applied; requested faint)",
                vec![
                    panel(
                        "torque [N m]",
                        vec![
                            faint(series(c, "tau_b_requested", "τ_b requested", 1.0, RED_)),
                            faint(series(
                                c,
                                "tau_sigma_requested",
                                "τ_σ requested",
                                1.0,
                                BLUE_,
                            )),
                            series(c, "tau_b", "τ_b", 1.0, RED_),
                            series(c, "tau_sigma", "τ_σ", 1.0, BLUE_),
                            series(c, "tau_b2", "τ_b2", 1.0, GREEN_),
                        ],
                    ),
                    panel(
                        "force [N]",
                        vec![
                            faint(series(c, "f_r_requested", "F_r requested", 1.0, BLACK_)),
                            series(c, "f_r", "F_r", 1.0, BLACK_),
                        ],
                    ),
                ],
            ),
        ));
    }
    if let Some(t) = log.signals(TRACKING.topic) {
        out.push((
            "tracking_error".to_string(),
            time(
                "Lateral path error",
                vec![panel(
                    "error [m]",
                    vec![series(t, "lateral_error_m", "lateral error", 1.0, BLACK_)],
                )],
            ),
        ));
    }
    out
}

/// Write every figure of a log into `dir` (PNG and SVG); returns the files written.
pub fn write_figures(log: &LogReader, dir: &Path) -> Result<Vec<PathBuf>, LogError> {
    std::fs::create_dir_all(dir).map_err(|source| LogError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    let mut written = Vec::new();
    for (stem, fig) in figures(log) {
        written.extend(write_figure(&fig, &dir.join(stem))?);
    }
    Ok(written)
}

/// Spacing of the points of a planned segment, m.
const PLAN_STEP_M: f64 = 0.25;

/// One tracked segment of a mission's plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanSegment {
    /// The mode's name.
    pub name: String,
    /// The path of the rear contact, sampled every 0.25 m, m.
    pub points: Vec<[f64; 2]>,
    /// Cruise speed, m/s.
    pub speed_m_s: f64,
    /// How it balances: `balancer`, `cooperative γ=1`, `flywheel` or `switching`.
    pub balance: String,
}

/// What a mark on the plan shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanMarkKind {
    /// The start of the mission.
    Start,
    /// Its planned end.
    End,
    /// The balance mode changes (balancer, flywheel, cooperative, switching).
    ModeChange,
    /// A wheelie turn on the rear wheel.
    WheelieTurn,
    /// A hold or stop in place (a checkpoint, a stop).
    Hold,
}

/// A point of interest on the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanMark {
    /// What it is.
    pub kind: PlanMarkKind,
    /// Where, m.
    pub at: [f64; 2],
    /// Its text.
    pub label: String,
}

/// A mission's plan in the plane, before any run: the modes of its step sequence in order,
/// from the initial mode along the sequence transitions to the end (recovery modes and
/// the safe stop, reached only by failsafes, are not part of the plan).
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The mission's name.
    pub mission: String,
    /// The tracked segments, in order.
    pub segments: Vec<PlanSegment>,
    /// Start, end, holds, mode changes and wheelie turns, in order.
    pub marks: Vec<PlanMark>,
}

fn balance_name(b: &draisine_engine::mission::spec::BalanceSpec) -> String {
    use draisine_engine::mission::spec::BalanceKind;
    match b.kind {
        BalanceKind::Flywheel => "flywheel".into(),
        BalanceKind::Switching => "switching".into(),
        BalanceKind::Balancer if b.gamma > 0.0 => format!("cooperative γ={}", b.gamma),
        BalanceKind::Balancer => "balancer".into(),
    }
}

/// The plan of a compiled mission.
pub fn plan_of(automaton: &draisine_engine::automaton::Automaton) -> Plan {
    use draisine_engine::automaton::{Terminal, TransitionKind};
    use draisine_engine::mission::spec::{BehaviourSpec, WheeliePhase};
    let g = &automaton.graph;
    let mut segments = Vec::new();
    let mut marks = Vec::new();
    let mut pen: Option<[f64; 2]> = None;
    let mut balance: Option<String> = None;
    let mut seen = vec![false; g.node_count()];
    let mut node = Some(automaton.initial);
    while let Some(n) = node {
        if std::mem::replace(&mut seen[n.index()], true) {
            break;
        }
        let mode = &g[n];
        if mode.terminal != Terminal::No {
            break;
        }
        let here = match &mode.spec {
            BehaviourSpec::Track { path, .. } => {
                let p = path.start();
                [p.x, p.y]
            }
            _ => pen.unwrap_or([0.0, 0.0]),
        };
        if pen.is_none() {
            marks.push(PlanMark {
                kind: PlanMarkKind::Start,
                at: here,
                label: "start".into(),
            });
        }
        let b = balance_name(mode.spec.balance());
        if balance.as_ref().is_some_and(|prev| *prev != b) {
            marks.push(PlanMark {
                kind: PlanMarkKind::ModeChange,
                at: here,
                label: format!("→ {b}"),
            });
        }
        balance = Some(b.clone());
        match &mode.spec {
            BehaviourSpec::Track { path, profile, .. } => {
                let len = path.length();
                let steps = (len / PLAN_STEP_M).ceil().max(1.0) as usize;
                let points: Vec<[f64; 2]> = (0..=steps)
                    .map(|i| {
                        let p = path.at(len * i as f64 / steps as f64);
                        [p.x, p.y]
                    })
                    .collect();
                pen = points.last().copied();
                segments.push(PlanSegment {
                    name: mode.name.clone(),
                    points,
                    speed_m_s: profile.v_cruise,
                    balance: b,
                });
            }
            BehaviourSpec::Stationary { .. } | BehaviourSpec::Stop { .. } => {
                pen = Some(here);
                marks.push(PlanMark {
                    kind: PlanMarkKind::Hold,
                    at: here,
                    label: mode.name.clone(),
                });
            }
            BehaviourSpec::Wheelie {
                phase,
                angle_rad,
                turn,
                ..
            } => {
                pen = Some(here);
                if *phase == WheeliePhase::Turn {
                    marks.push(PlanMark {
                        kind: PlanMarkKind::WheelieTurn,
                        at: here,
                        label: format!(
                            "{}: wheelie turn {:.0}° {}",
                            mode.name,
                            angle_rad.to_degrees(),
                            match turn {
                                draisine_engine::mission::path::Turn::Left => "left",
                                draisine_engine::mission::path::Turn::Right => "right",
                            }
                        ),
                    });
                }
            }
        }
        node = automaton
            .transitions_of(n)
            .into_iter()
            .find(|e| g[*e].kind == TransitionKind::Sequence)
            .and_then(|e| g.edge_endpoints(e))
            .map(|(_, to)| to);
    }
    marks.push(PlanMark {
        kind: PlanMarkKind::End,
        at: pen.unwrap_or([0.0, 0.0]),
        label: "end".into(),
    });
    Plan {
        mission: automaton.name.clone(),
        segments,
        marks,
    }
}

/// Colour of a balance mode's segments.
fn balance_color(name: &str) -> RGBColor {
    if name.starts_with("cooperative") {
        GREEN_
    } else if name == "flywheel" {
        RED_
    } else if name == "switching" {
        RGBColor(220, 120, 0)
    } else {
        BLUE_
    }
}

const PLAN_SIZE: (u32, u32) = (1000, 800);

fn draw_plan<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    plan: &Plan,
) -> DrawResult<DB::ErrorType> {
    register_font();
    root.fill(&WHITE)?;
    let all = plan
        .segments
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .chain(plan.marks.iter().map(|m| m.at));
    let (xs, ys) = equal_scales(&root, all, 1.0);
    let scale = xs.end - xs.start;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("planned path: {}", plan.mission), (FONT, 22))
        .margin(10)
        .x_label_area_size(42)
        .y_label_area_size(60)
        .build_cartesian_2d(xs, ys)?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 16))
        .bold_line_style(RGBColor(215, 215, 215))
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK_)
        .draw()?;
    // One legend entry per balance mode, in order of first use.
    let mut legend: Vec<&str> = Vec::new();
    for seg in &plan.segments {
        let color = balance_color(&seg.balance);
        let pts: Vec<(f64, f64)> = seg.points.iter().map(|p| (p[0], p[1])).collect();
        let series = chart.draw_series(LineSeries::new(pts, color.stroke_width(2)))?;
        if !legend.contains(&seg.balance.as_str()) {
            legend.push(&seg.balance);
            series.label(seg.balance.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(3))
            });
        }
        // The label at the segment's middle, beside the path (left of the direction).
        let k = seg.points.len() / 2;
        let (a, b) = (
            seg.points[k.saturating_sub(1)],
            seg.points[(k + 1).min(seg.points.len() - 1)],
        );
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let norm = dx.hypot(dy).max(1e-9);
        let off = 0.02 * scale;
        let at = (
            seg.points[k][0] - dy / norm * off,
            seg.points[k][1] + dx / norm * off,
        );
        chart.draw_series(std::iter::once(Text::new(
            format!("{} {:.1} m/s", seg.name, seg.speed_m_s),
            at,
            (FONT, 14).into_font().color(&BLACK_),
        )))?;
    }
    // Marks at one place (a hold, then a mode change there) stack their labels.
    let line = 0.02 * scale;
    for (i, m) in plan.marks.iter().enumerate() {
        let at = (m.at[0], m.at[1]);
        let stacked = plan.marks[..i]
            .iter()
            .filter(|o| (o.at[0] - m.at[0]).hypot(o.at[1] - m.at[1]) < 0.01 * scale)
            .count();
        let text_at = (
            m.at[0] + 0.012 * scale,
            m.at[1] - 0.012 * scale - stacked as f64 * line,
        );
        let font = (FONT, 13).into_font();
        let text_color = match m.kind {
            PlanMarkKind::ModeChange => RED_,
            PlanMarkKind::WheelieTurn => RGBColor(150, 40, 160),
            PlanMarkKind::Start | PlanMarkKind::End => BLACK_,
            PlanMarkKind::Hold => GREY_,
        };
        match m.kind {
            PlanMarkKind::Start => {
                chart.draw_series(std::iter::once(Circle::new(at, 10, GREEN_.stroke_width(3))))?;
            }
            PlanMarkKind::End => {
                chart.draw_series(std::iter::once(Circle::new(at, 5, BLACK_.filled())))?;
            }
            PlanMarkKind::ModeChange => {
                chart.draw_series(std::iter::once(Cross::new(at, 6, RED_.stroke_width(2))))?;
            }
            PlanMarkKind::WheelieTurn => {
                chart.draw_series(std::iter::once(TriangleMarker::new(
                    at,
                    8,
                    RGBColor(150, 40, 160).filled(),
                )))?;
            }
            PlanMarkKind::Hold => {
                chart.draw_series(std::iter::once(Circle::new(at, 5, GREY_.stroke_width(2))))?;
            }
        }
        chart.draw_series(std::iter::once(Text::new(
            m.label.clone(),
            text_at,
            font.color(&text_color),
        )))?;
    }
    if !legend.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK_)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// Draw a plan as a PNG at `png` and, with `svg`, as an SVG beside it (`.svg`); returns the
/// files written.
pub fn write_plan(plan: &Plan, png: &Path, svg: bool) -> Result<Vec<PathBuf>, LogError> {
    let err = |path: &Path, e: String| LogError::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(e),
    };
    draw_plan(BitMapBackend::new(png, PLAN_SIZE).into_drawing_area(), plan)
        .map_err(|e| err(png, e.to_string()))?;
    let mut written = vec![png.to_path_buf()];
    if svg {
        let path = png.with_extension("svg");
        draw_plan(SVGBackend::new(&path, PLAN_SIZE).into_drawing_area(), plan)
            .map_err(|e| err(&path, e.to_string()))?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reduction_keeps_extremes_and_order() {
        let t: Vec<f64> = (0..100_000).map(|i| i as f64 * 1e-3).collect();
        let mut y: Vec<f64> = t.iter().map(|t| t.sin()).collect();
        y[54_321] = 10.0;
        y[7] = -10.0;
        let r = reduce(&t, &y);
        assert!(r.len() <= 2 * MAX_POINTS + 2);
        assert!(r.iter().any(|p| p.1 == 10.0));
        assert!(r.iter().any(|p| p.1 == -10.0));
        assert!(r.windows(2).all(|w| w[0].0 <= w[1].0));
    }

    #[test]
    fn the_plan_follows_the_step_sequence_and_marks_its_events() {
        use draisine_engine::limits::Limits;
        use draisine_engine::mission::{check, parse};
        let text = r#"Mission(
            name: "plan-test",
            robot: "robots/passol.ron",
            failsafes: [Failsafe(name: "tilt", when: "abs(roll) > 12 deg for 50 ms", then: SafeStop)],
            steps: [
                Straight(name: "out", length: "6 m", speed: "1.0 m/s"),
                Stop(name: "settle", balance: Flywheel),
                WheelieTurn(name: "pivot", angle: "90 deg", direction: Left, speed: "0.2 m/s"),
                Balance(name: "hold", duration: "2 s", balance: Flywheel),
                Straight(name: "back", length: "4 m", speed: "0.5 m/s", balance: Cooperative(gamma: 2.0)),
            ],
        )"#;
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions/plan-test.ron");
        let loaded = parse::load_str(&path, text).unwrap_or_else(|e| panic!("{e}"));
        let robot = parse::load_robot(&loaded, None, draisine_engine::robot::load_file)
            .unwrap_or_else(|e| panic!("{e}"));
        let checked = check::check(
            &loaded,
            &Limits::from_section(&robot.limits),
            &draisine_engine::registry::NoBehaviours,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let plan = plan_of(&checked.automaton);
        let names: Vec<&str> = plan.segments.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["out", "back"]);
        assert_eq!(plan.segments[0].speed_m_s, 1.0);
        assert_eq!(plan.segments[0].balance, "balancer");
        assert_eq!(plan.segments[1].balance, "cooperative γ=2");
        // 6 m sampled every 0.25 m: 24 steps, 25 points, ending 6 m from the start.
        let out = &plan.segments[0].points;
        assert_eq!(out.len(), 25);
        let (a, b) = (out[0], out[24]);
        assert!(((b[0] - a[0]).hypot(b[1] - a[1]) - 6.0).abs() < 1e-6);
        let kinds: Vec<PlanMarkKind> = plan.marks.iter().map(|m| m.kind).collect();
        use PlanMarkKind::*;
        assert_eq!(
            kinds,
            // The settle stop draws the mass in (balancer → flywheel, a wheelie turn's
            // lift needs it) and the turn's own balance differs again: two more changes.
            [
                Start,
                ModeChange,
                Hold,
                ModeChange,
                WheelieTurn,
                ModeChange,
                Hold,
                ModeChange,
                End
            ],
            "{:#?}",
            plan.marks
        );
        let turn = &plan.marks[4];
        assert!(turn.label.contains("90° left"), "{}", turn.label);
        // The turn is where the first segment ended.
        assert!((turn.at[0] - b[0]).hypot(turn.at[1] - b[1]) < 1e-9);
        assert_eq!(plan.marks[1].label, "→ flywheel");
        assert_eq!(plan.marks[5].label, "→ flywheel");
        let dir = std::env::temp_dir().join(format!("draisine-plan-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let written = write_plan(&plan, &dir.join("plan.png"), true).expect("draws");
        assert_eq!(written.len(), 2);
        assert!(
            std::fs::read(&written[0])
                .expect("png")
                .starts_with(b"\x89PNG\r\n\x1a\n")
        );
    }

    #[test]
    fn band_colours_follow_mode_names() {
        let span = |name: &str| ModeSpan {
            name: name.into(),
            enter_s: 0.0,
            exit_s: 1.0,
        };
        let c = band_colors(&[span("a"), span("b"), span("a")]);
        assert_eq!(c[0], c[2]);
        assert_ne!(c[0], c[1]);
    }
}
