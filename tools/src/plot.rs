//! Plots as SVG, in the style of the paper's figures: mean error over time
//! (lines per configuration) and box plots (median, quartiles, whiskers at
//! 1.5 IQR, outliers as dots). Plain SVG text: no plotting dependency, and
//! the files open in any browser and diff in review.

use std::fmt::Write;

/// Colours per series or group (colour-blind safe, Okabe-Ito).
pub const COLOURS: [&str; 6] = ["#E69F00", "#0072B2", "#009E73", "#CC79A7", "#56B4E9", "#D55E00"];

const W: f64 = 440.0;
const H: f64 = 320.0;
const LEFT: f64 = 62.0;
const RIGHT: f64 = 14.0;
const TOP: f64 = 34.0;
const BOTTOM: f64 = 58.0;

/// One panel of a figure.
#[derive(Debug, Clone, PartialEq)]
pub enum Panel {
    /// Lines `(label, colour index, points)`.
    Lines {
        /// Panel title.
        title: String,
        /// x-axis label.
        x_label: String,
        /// y-axis label.
        y_label: String,
        /// The lines.
        series: Vec<(String, usize, Vec<[f64; 2]>)>,
    },
    /// Boxes `(label, colour index, samples)`.
    Boxes {
        /// Panel title.
        title: String,
        /// y-axis label.
        y_label: String,
        /// The boxes, left to right.
        groups: Vec<(String, usize, Vec<f64>)>,
    },
}

/// Quartiles by linear interpolation (NaN-free input).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let x = q * (sorted.len() - 1) as f64;
    let (i, f) = (x.floor() as usize, x - x.floor());
    if i + 1 < sorted.len() {
        sorted[i] * (1.0 - f) + sorted[i + 1] * f
    } else {
        sorted[i]
    }
}

/// Round tick positions covering `[lo, hi]`.
pub fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * mag).find(|s| span / s <= 6.0).unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * span {
        out.push(if t.abs() < 1e-12 * step { 0.0 } else { t });
        t += step;
    }
    out
}

fn fmt_tick(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Axes, grid and labels of a panel at `(x0, 0)`; returns the data-to-pixel maps' ranges.
fn axes(s: &mut String, x0: f64, title: &str, y_label: &str, y: (f64, f64)) {
    let (pl, pr, pt, pb) = (x0 + LEFT, x0 + W - RIGHT, TOP, H - BOTTOM);
    let _ = writeln!(s, r#"<text x="{:.1}" y="20" text-anchor="middle" font-weight="bold">{}</text>"#, (pl + pr) / 2.0, esc(title));
    for t in ticks(y.0, y.1) {
        let py = pb - (t - y.0) / (y.1 - y.0) * (pb - pt);
        let _ = writeln!(s, r##"<line x1="{pl:.1}" x2="{pr:.1}" y1="{py:.1}" y2="{py:.1}" stroke="#ddd"/>"##);
        let _ = writeln!(s, r#"<text x="{:.1}" y="{:.1}" text-anchor="end" font-size="11">{}</text>"#, pl - 4.0, py + 4.0, fmt_tick(t));
    }
    let _ = writeln!(s, r##"<rect x="{pl:.1}" y="{pt:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#444"/>"##, pr - pl, pb - pt);
    let _ = writeln!(
        s,
        r#"<text transform="translate({:.1},{:.1}) rotate(-90)" text-anchor="middle" font-size="12">{}</text>"#,
        x0 + 16.0,
        (pt + pb) / 2.0,
        esc(y_label)
    );
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    // Error plots start at zero when all values are positive.
    let lo = if lo >= 0.0 { 0.0 } else { lo };
    let pad = 0.05 * (hi - lo).max(1e-9);
    (if lo == 0.0 { 0.0 } else { lo - pad }, hi + pad)
}

fn lines(s: &mut String, x0: f64, title: &str, x_label: &str, y_label: &str, series: &[(String, usize, Vec<[f64; 2]>)]) {
    let y = range(series.iter().flat_map(|(_, _, p)| p.iter().map(|q| q[1])));
    let xr = range(series.iter().flat_map(|(_, _, p)| p.iter().map(|q| q[0])));
    axes(s, x0, title, y_label, y);
    let (pl, pr, pt, pb) = (x0 + LEFT, x0 + W - RIGHT, TOP, H - BOTTOM);
    let px = |x: f64| pl + (x - xr.0) / (xr.1 - xr.0) * (pr - pl);
    let py = |v: f64| pb - (v - y.0) / (y.1 - y.0) * (pb - pt);
    for t in ticks(xr.0, xr.1) {
        let _ = writeln!(s, r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="11">{}</text>"#, px(t), pb + 14.0, fmt_tick(t));
    }
    let _ = writeln!(s, r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="12">{}</text>"#, (pl + pr) / 2.0, pb + 30.0, esc(x_label));
    for (_, c, pts) in series {
        let path: Vec<String> = pts.iter().filter(|p| p[1].is_finite()).map(|p| format!("{:.1},{:.1}", px(p[0]), py(p[1]))).collect();
        let colour = COLOURS[c % COLOURS.len()];
        let _ = writeln!(s, r#"<polyline fill="none" stroke="{colour}" stroke-width="1.8" points="{}"/>"#, path.join(" "));
    }
    // The legend on a white panel above the lines.
    let _ = writeln!(
        s,
        r##"<rect x="{:.1}" y="{:.1}" width="250" height="{:.1}" fill="white" fill-opacity="0.85" stroke="#ccc"/>"##,
        pr - 258.0,
        pt + 4.0,
        15.0 * series.len() as f64 + 6.0
    );
    for (k, (label, c, _)) in series.iter().enumerate() {
        let colour = COLOURS[c % COLOURS.len()];
        let ly = pt + 14.0 + 15.0 * k as f64;
        let _ = writeln!(s, r#"<line x1="{:.1}" x2="{:.1}" y1="{ly:.1}" y2="{ly:.1}" stroke="{colour}" stroke-width="2.5"/>"#, pr - 252.0, pr - 234.0);
        let _ = writeln!(s, r#"<text x="{:.1}" y="{:.1}" font-size="11">{}</text>"#, pr - 230.0, ly + 4.0, esc(label));
    }
}

fn boxes(s: &mut String, x0: f64, title: &str, y_label: &str, groups: &[(String, usize, Vec<f64>)]) {
    let y = range(groups.iter().flat_map(|(_, _, v)| v.iter().copied()));
    axes(s, x0, title, y_label, y);
    let (pl, pr, pt, pb) = (x0 + LEFT, x0 + W - RIGHT, TOP, H - BOTTOM);
    let py = |v: f64| pb - (v - y.0) / (y.1 - y.0) * (pb - pt);
    let slot = (pr - pl) / groups.len().max(1) as f64;
    for (i, (label, c, values)) in groups.iter().enumerate() {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(|a, b| a.total_cmp(b));
        let cx = pl + slot * (i as f64 + 0.5);
        let _ = writeln!(s, r#"<text x="{cx:.1}" y="{:.1}" text-anchor="middle" font-size="11">{}</text>"#, pb + 14.0 + 12.0 * (i % 2) as f64, esc(label));
        if v.is_empty() {
            continue;
        }
        let (q1, q2, q3) = (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75));
        let iqr = q3 - q1;
        let lo = v.iter().copied().find(|&x| x >= q1 - 1.5 * iqr).unwrap_or(q1);
        let hi = v.iter().rev().copied().find(|&x| x <= q3 + 1.5 * iqr).unwrap_or(q3);
        let hw = (slot * 0.3).min(28.0);
        let colour = COLOURS[c % COLOURS.len()];
        let _ = writeln!(s, r##"<line x1="{cx:.1}" x2="{cx:.1}" y1="{:.1}" y2="{:.1}" stroke="#444"/>"##, py(lo), py(hi));
        for w in [lo, hi] {
            let _ = writeln!(s, r##"<line x1="{:.1}" x2="{:.1}" y1="{:.1}" y2="{:.1}" stroke="#444"/>"##, cx - hw / 2.0, cx + hw / 2.0, py(w), py(w));
        }
        let _ = writeln!(
            s,
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{colour}" fill-opacity="0.55" stroke="#444"/>"##,
            cx - hw,
            py(q3),
            2.0 * hw,
            (py(q1) - py(q3)).max(0.5)
        );
        let _ = writeln!(s, r##"<line x1="{:.1}" x2="{:.1}" y1="{:.1}" y2="{:.1}" stroke="#000" stroke-width="2"/>"##, cx - hw, cx + hw, py(q2), py(q2));
        for &o in v.iter().filter(|&&x| x < lo || x > hi) {
            let _ = writeln!(s, r##"<circle cx="{cx:.1}" cy="{:.1}" r="2.2" fill="none" stroke="#444"/>"##, py(o));
        }
    }
}

/// A figure of panels side by side, as an SVG document.
pub fn figure(panels: &[Panel]) -> String {
    let width = W * panels.len().max(1) as f64;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{H:.0}" viewBox="0 0 {width:.0} {H:.0}" font-family="Helvetica, Arial, sans-serif">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    for (i, p) in panels.iter().enumerate() {
        let x0 = W * i as f64;
        match p {
            Panel::Lines { title, x_label, y_label, series } => lines(&mut s, x0, title, x_label, y_label, series),
            Panel::Boxes { title, y_label, groups } => boxes(&mut s, x0, title, y_label, groups),
        }
    }
    s.push_str("</svg>\n");
    s
}
