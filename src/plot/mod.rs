//! SVG figures of flights, like the paper's: error plots and hose snapshots (an edge: writes
//! files; uses `plotters`' SVG backend, which needs no fonts).

pub mod rehearsal;

use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::scenario::FlightRecord;

/// Values below this are drawn at this on log axes.
const LOG_FLOOR: f64 = 1e-14;
/// Figure width \[px\].
const WIDTH: u32 = 900;
/// Height of one panel \[px\].
const PANEL_HEIGHT: u32 = 260;

type PlotResult<T> = Result<T, Box<dyn std::error::Error>>;

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn color(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

/// A shade of `base` for series `i` of `n` (links of one controller).
fn shade(base: RGBColor, i: usize, n: usize) -> RGBColor {
    let f = 0.35 + 0.65 * (i as f64 + 1.0) / n.max(1) as f64;
    let mix = |c: u8| (255.0 - (255.0 - c as f64) * f) as u8;
    RGBColor(mix(base.0), mix(base.1), mix(base.2))
}

struct Series<'a> {
    label: String,
    color: RGBColor,
    t: &'a [f64],
    y: &'a [f64],
    legend: bool,
}

/// Draws `series` (and an optional horizontal `limit`) into a chart with f64 axes.
fn draw_lines<'a, Y>(
    c: &mut ChartContext<'a, SVGBackend<'a>, Cartesian2d<RangedCoordf64, Y>>,
    series: &[Series],
    log: bool,
    limit: Option<(f64, f64)>,
) -> PlotResult<()>
where
    Y: Ranged<ValueType = f64>,
{
    for s in series {
        let points: Vec<(f64, f64)> =
            s.t.iter().zip(s.y).map(|(t, y)| (*t, if log { y.max(LOG_FLOOR) } else { *y })).collect();
        let drawn = c.draw_series(LineSeries::new(points, s.color.stroke_width(1)))?;
        if s.legend {
            let col = s.color;
            drawn
                .label(s.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
        }
    }
    if let Some((l, t_max)) = limit {
        c.draw_series(LineSeries::new(vec![(0.0, l), (t_max, l)], BLACK.stroke_width(1)))?
            .label("thrust limit")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK));
    }
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

fn panel(
    area: &DrawingArea<SVGBackend, Shift>,
    title: &str,
    y_desc: &str,
    log: bool,
    series: &[Series],
    limit: Option<f64>,
) -> PlotResult<()> {
    let t_max = series.iter().flat_map(|s| s.t.last().copied()).fold(0.0, f64::max).max(1e-9);
    let y_max =
        series.iter().flat_map(|s| s.y.iter().copied()).fold(limit.unwrap_or(0.0), f64::max).max(LOG_FLOOR * 10.0);
    let mut builder = ChartBuilder::on(area);
    let chart = builder.caption(title, ("sans-serif", 16)).margin(8).x_label_area_size(28).y_label_area_size(70);
    if log {
        let positive = series.iter().flat_map(|s| s.y.iter().copied()).filter(|y| *y > 0.0);
        let y_min = positive.fold(f64::INFINITY, f64::min).max(LOG_FLOOR);
        let mut c = chart.build_cartesian_2d(0.0..t_max, (y_min.min(y_max / 10.0)..y_max * 2.0).log_scale())?;
        c.configure_mesh().x_desc("t [s]").y_desc(y_desc).y_label_formatter(&|v| format!("{v:.0e}")).draw()?;
        draw_lines(&mut c, series, true, None)
    } else {
        let mut c = chart.build_cartesian_2d(0.0..t_max, 0.0..y_max * 1.1)?;
        c.configure_mesh().x_desc("t [s]").y_desc(y_desc).draw()?;
        draw_lines(&mut c, series, false, limit.map(|l| (l, t_max)))
    }
}

/// The error figure: ‖x_0 − x_0d‖ and each quadrotor's position error; Ψ_q per link; Ψ_R per
/// quadrotor; thrust per quadrotor against its limit. One colour per flight.
pub fn errors_figure(records: &[&FlightRecord], path: &Path, title: &str) -> PlotResult<()> {
    let estimated = records.iter().any(|r| r.estimator != crate::scenario::EstimatorKind::Truth);
    let count = if estimated { 5 } else { 4 };
    let root = SVGBackend::new(path, (WIDTH, count as u32 * PANEL_HEIGHT + 30)).into_drawing_area();
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(30);
    head.titled(title, ("sans-serif", 20))?;
    let panels = body.split_evenly((count, 1));
    let mut pos = Vec::new();
    let (mut psi_q, mut psi_r, mut thrust) = (Vec::new(), Vec::new(), Vec::new());
    for (c, r) in records.iter().enumerate() {
        let base = color(c);
        pos.push(Series {
            label: format!("{}: |x0 - x0d|", r.controller),
            color: base,
            t: &r.t,
            y: &r.x0_error,
            legend: true,
        });
        for (j, e) in r.quad_error.iter().enumerate() {
            let label = format!("{}: quadrotor {j}", r.controller);
            pos.push(Series {
                label,
                color: shade(base, j, r.quad_error.len() + 1),
                t: &r.t,
                y: e,
                legend: records.len() == 1,
            });
        }
        for (i, e) in r.psi_q.iter().enumerate() {
            psi_q.push(Series {
                label: r.controller.to_string(),
                color: shade(base, i, r.psi_q.len()),
                t: &r.t,
                y: e,
                legend: i + 1 == r.psi_q.len(),
            });
        }
        for (j, e) in r.psi_R.iter().enumerate() {
            psi_r.push(Series {
                label: format!("{}: quadrotor {j}", r.controller),
                color: shade(base, j, r.psi_R.len()),
                t: &r.t,
                y: e,
                legend: true,
            });
        }
        for (j, f) in r.thrust.iter().enumerate() {
            thrust.push(Series {
                label: format!("{}: quadrotor {j}", r.controller),
                color: shade(base, j, r.thrust.len()),
                t: &r.t,
                y: f,
                legend: true,
            });
        }
    }
    let limit = records.first().and_then(|r| r.max_thrust.iter().copied().reduce(f64::min));
    panel(&panels[0], "position errors", "[m]", false, &pos, None)?;
    panel(&panels[1], "hose link errors Psi_q = 1 - q_d . q (every link)", "Psi_q", true, &psi_q, None)?;
    panel(&panels[2], "quadrotor attitude errors Psi_R = tr(I - Rd^T R)/2", "Psi_R", true, &psi_r, None)?;
    panel(&panels[3], "thrust", "f [N]", false, &thrust, limit)?;
    if estimated {
        let est: Vec<Series> = records
            .iter()
            .enumerate()
            .flat_map(|(c, r)| {
                [
                    Series {
                        label: format!("{}: RMS over links", r.controller),
                        color: color(c),
                        t: &r.t,
                        y: &r.estimate_link_rms,
                        legend: true,
                    },
                    Series {
                        label: format!("{}: worst link", r.controller),
                        color: shade(color(c), 0, 3),
                        t: &r.t,
                        y: &r.estimate_link_max,
                        legend: true,
                    },
                ]
            })
            .collect();
        panel(&panels[4], "estimation error: angle between true and estimated links", "[deg]", true, &est, None)?;
    }
    root.present()?;
    Ok(())
}

/// Hose snapshots: side view (x–z) and top view (x–y); flown in colour (darker = later),
/// desired in red, quadrotors as dots.
pub fn snapshots_figure(record: &FlightRecord, quad_points: &[usize], path: &Path, title: &str) -> PlotResult<()> {
    let root = SVGBackend::new(path, (WIDTH, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(30);
    head.titled(title, ("sans-serif", 20))?;
    let halves = body.split_evenly((1, 2));
    for (half, (a, b, name)) in halves.iter().zip([(0usize, 2usize, "side view (x, z)"), (0, 1, "top view (x, y)")]) {
        let all = record.snapshots.iter().flat_map(|s| s.x.iter().chain(&s.x_desired));
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in all {
            for (k, axis) in [a, b].iter().enumerate() {
                lo[k] = lo[k].min(p[*axis]);
                hi[k] = hi[k].max(p[*axis]);
            }
        }
        // Equal scales on both axes.
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(0.1) * 0.55;
        let mid = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
        let mut c = ChartBuilder::on(half)
            .caption(name, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(28)
            .y_label_area_size(50)
            .build_cartesian_2d(mid[0] - span..mid[0] + span, mid[1] - span..mid[1] + span)?;
        c.configure_mesh().x_desc(["x", "y", "z"][a]).y_desc(["x", "y", "z"][b]).draw()?;
        let count = record.snapshots.len();
        for (k, s) in record.snapshots.iter().enumerate() {
            let col = shade(color(0), k, count);
            let line =
                |pts: &[nalgebra::Vector3<f64>]| -> Vec<(f64, f64)> { pts.iter().map(|p| (p[a], p[b])).collect() };
            c.draw_series(LineSeries::new(line(&s.x_desired), RGBColor(214, 39, 40).mix(0.6).stroke_width(1)))?;
            let drawn = c.draw_series(LineSeries::new(line(&s.x), col.stroke_width(2)))?;
            drawn
                .label(format!("t = {:.1} s", s.t))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
            c.draw_series(quad_points.iter().map(|&q| Circle::new((s.x[q][a], s.x[q][b]), 4, col.filled())))?;
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperMiddle)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}
