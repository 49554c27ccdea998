//! A rehearsal's report as one self-contained HTML page for people: the verdict and the
//! figures, the error envelope over mission time across seeds, a histogram of the flights'
//! worst errors, and the worst flight's hose snapshots, drawn as inline SVG (nothing is
//! fetched from anywhere).

use std::fmt::Write;

use crate::rehearsal::report::{Histogram, Spread};
use crate::rehearsal::{Report, Snapshot};

const W: f64 = 640.0;
const H: f64 = 240.0;
const PAD: f64 = 44.0;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Maps data ranges onto the plot area.
struct Axes {
    x: (f64, f64),
    y: (f64, f64),
}

impl Axes {
    fn new(x: (f64, f64), y: (f64, f64)) -> Self {
        let widen = |(a, b): (f64, f64)| if b - a > 1e-12 { (a, b) } else { (a - 0.5, b + 0.5) };
        Self { x: widen(x), y: widen(y) }
    }
    fn px(&self, x: f64) -> f64 {
        PAD + (x - self.x.0) / (self.x.1 - self.x.0) * (W - 2.0 * PAD)
    }
    fn py(&self, y: f64) -> f64 {
        H - PAD + (y - self.y.0) / (self.y.1 - self.y.0) * -(H - 2.0 * PAD)
    }
    /// The frame, its ticks at the ends, and the axis labels.
    fn frame(&self, svg: &mut String, xlabel: &str, ylabel: &str) {
        let (x0, x1, y0, y1) = (PAD, W - PAD, H - PAD, PAD);
        let _ = write!(
            svg,
            r##"<rect x="{x0}" y="{y1}" width="{}" height="{}" fill="none" stroke="#888"/>"##,
            x1 - x0,
            y0 - y1
        );
        let text = |svg: &mut String, x: f64, y: f64, anchor: &str, s: &str| {
            let _ =
                write!(svg, r#"<text x="{x:.1}" y="{y:.1}" font-size="11" text-anchor="{anchor}">{}</text>"#, esc(s));
        };
        text(svg, x0, y0 + 14.0, "start", &format!("{:.3}", self.x.0));
        text(svg, x1, y0 + 14.0, "end", &format!("{:.3}", self.x.1));
        text(svg, x0 - 4.0, y0, "end", &format!("{:.3}", self.y.0));
        text(svg, x0 - 4.0, y1 + 8.0, "end", &format!("{:.3}", self.y.1));
        text(svg, (x0 + x1) / 2.0, H - 8.0, "middle", xlabel);
        text(svg, 12.0, (y0 + y1) / 2.0 - 10.0, "start", ylabel);
    }
    fn polyline(&self, svg: &mut String, pts: &[(f64, f64)], color: &str, dash: bool) {
        let d: Vec<String> = pts.iter().map(|&(x, y)| format!("{:.1},{:.1}", self.px(x), self.py(y))).collect();
        let dash = if dash { r#" stroke-dasharray="4 3""# } else { "" };
        let _ = write!(
            svg,
            r#"<polyline fill="none" stroke="{color}" stroke-width="1.5"{dash} points="{}"/>"#,
            d.join(" ")
        );
    }
}

fn open_svg() -> String {
    format!(r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}">"#)
}

/// The envelope: median, p95 and worst of ‖x₀ − x₀d‖ across flights over mission time.
fn envelope(r: &Report) -> String {
    let mut svg = open_svg();
    let tau: Vec<f64> = r.envelope.iter().map(|p| p.tau).collect();
    let worst = r.envelope.iter().map(|p| p.error.worst).fold(0.0, f64::max);
    let a = Axes::new((tau.first().copied().unwrap_or(0.0), tau.last().copied().unwrap_or(1.0)), (0.0, worst));
    a.frame(&mut svg, "mission time τ [s]", "|x0 − x0d| [m]");
    let line = |f: fn(&Spread) -> f64| r.envelope.iter().map(|p| (p.tau, f(&p.error))).collect::<Vec<_>>();
    a.polyline(&mut svg, &line(|s| s.median), "#1f77b4", false);
    a.polyline(&mut svg, &line(|s| s.p95), "#ff7f0e", false);
    a.polyline(&mut svg, &line(|s| s.worst), "#d62728", true);
    svg + "</svg>"
}

/// The histogram of the flights' worst errors.
fn histogram(hist: &Histogram) -> String {
    let mut svg = open_svg();
    let (hi, bins) = (hist.max.max(1e-6), hist.counts.len().max(1));
    let top = hist.counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    let a = Axes::new((0.0, hi), (0.0, top));
    a.frame(&mut svg, "worst |x0 − x0d| of a flight [m]", "flights");
    for (k, &c) in hist.counts.iter().enumerate() {
        let (x0, x1) = (a.px(k as f64 * hi / bins as f64), a.px((k + 1) as f64 * hi / bins as f64));
        let (y0, y1) = (a.py(0.0), a.py(c as f64));
        let _ = write!(
            svg,
            r##"<rect x="{x0:.1}" y="{y1:.1}" width="{:.1}" height="{:.1}" fill="#1f77b4" fill-opacity="0.7"/>"##,
            (x1 - x0 - 1.0).max(0.5),
            y0 - y1
        );
    }
    svg + "</svg>"
}

/// The worst flight's hose, true (solid) against desired (dashed), in the x–z plane.
fn snapshots(s: &[Snapshot]) -> String {
    let mut svg = open_svg();
    let all = s.iter().flat_map(|s| s.truth.iter().chain(&s.desired));
    let (mut xs, mut zs) = ((f64::INFINITY, f64::NEG_INFINITY), (f64::INFINITY, f64::NEG_INFINITY));
    for p in all {
        xs = (xs.0.min(p[0]), xs.1.max(p[0]));
        zs = (zs.0.min(p[2]), zs.1.max(p[2]));
    }
    if !xs.0.is_finite() {
        return svg + "</svg>";
    }
    let a = Axes::new(xs, zs);
    a.frame(&mut svg, "x (east) [m]", "z (up) [m]");
    let colors = ["#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#d62728"];
    for (k, snap) in s.iter().enumerate() {
        let c = colors[k % colors.len()];
        a.polyline(&mut svg, &snap.truth.iter().map(|p| (p[0], p[2])).collect::<Vec<_>>(), c, false);
        a.polyline(&mut svg, &snap.desired.iter().map(|p| (p[0], p[2])).collect::<Vec<_>>(), c, true);
    }
    svg + "</svg>"
}

/// The page.
pub fn html(r: &Report, worst_snapshots: &[Snapshot]) -> String {
    let mut h = String::new();
    let verdict = if r.verdict.go { "GO".to_string() } else { format!("NO-GO: {}", r.verdict.missed.join("; ")) };
    let _ = write!(
        h,
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>skyhose rehearsal</title>\
         <style>body{{font-family:sans-serif;margin:2em;max-width:60em}}td,th{{padding:2px 10px;text-align:right}}\
         .go{{color:#2ca02c}}.nogo{{color:#d62728}}</style></head><body>\
         <h1>Rehearsal: {} flights</h1><h2 class=\"{}\">{}</h2>",
        r.flights,
        if r.verdict.go { "go" } else { "nogo" },
        esc(&verdict)
    );
    let _ = write!(h, "<p>Completion {:.1} % ({}).", 100.0 * r.completion_rate, esc(&format!("{:?}", r.outcomes)));
    if !r.failsafes.is_empty() {
        let _ = write!(h, " Failsafes fired: {}.", esc(&format!("{:?}", r.failsafes)));
    }
    h.push_str("</p><table><tr><th>figure</th><th>flights</th><th>median</th><th>p95</th><th>worst</th></tr>");
    for (name, s) in [
        ("worst |x0 − x0d| [m]", r.x0_error),
        ("worst hose point error [m]", r.point_error),
        ("lowest hose point above ground [m]", r.lowest_point),
        ("clearance margin [m]", r.clearance_margin),
        ("peak thrust fraction", r.peak_thrust),
    ] {
        if let Some(s) = s {
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td></tr>",
                esc(name),
                s.flights,
                s.median,
                s.p95,
                s.worst
            );
        }
    }
    h.push_str("</table><h3>Worst flights</h3><ul>");
    for w in &r.worst {
        let _ = write!(
            h,
            "<li>seed {}: {:?}, {}{}</li>",
            w.seed,
            w.outcome,
            w.worst_x0_error.map_or("-".into(), |e| format!("{e:.4} m")),
            w.reason.as_deref().map_or(String::new(), |r| format!(" ({})", esc(r)))
        );
    }
    h.push_str("</ul><h3>Error envelope across seeds (median blue, p95 orange, worst red dashed)</h3>");
    h.push_str(&envelope(r));
    h.push_str("<h3>Worst error per flight</h3>");
    h.push_str(&histogram(&r.histogram));
    if !worst_snapshots.is_empty() {
        let seed = r.worst.first().map_or(0, |w| w.seed);
        let _ = write!(h, "<h3>Worst flight (seed {seed}): the hose, true (solid) and desired (dashed)</h3>");
        h.push_str(&snapshots(worst_snapshots));
    }
    h.push_str("</body></html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_is_self_contained_and_escapes_what_it_quotes() {
        let snap = Snapshot {
            tau: 1.0,
            truth: vec![[0.0, 0.0, 1.0], [0.5, 0.0, 0.8]],
            desired: vec![[0.0, 0.0, 1.0], [0.5, 0.0, 0.7]],
        };
        let r = Report::of(&[], crate::rehearsal::Thresholds::default());
        let page = html(&r, &[snap]);
        assert!(page.contains("NO-GO") && page.contains("<svg") && page.contains("polyline"));
        assert!(
            !page.contains("http://")
                || page.matches("http://").count() == page.matches("xmlns=\"http://www.w3.org/2000/svg\"").count()
        );
        assert!(!page.contains("https://") && !page.contains("<script"), "nothing fetched");
        assert!(esc("<a&b>") == "&lt;a&amp;b&gt;");
    }
}
