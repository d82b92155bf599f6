//! Line plots as SVG text.
//!
//! A [`Plot`] maps data coordinates to a fixed pixel frame: x ∈ [x_min, x_max] → [left, right],
//! y ∈ [y_min, y_max] → [bottom, top]. Tick steps are "nice" numbers (1, 2, 5 × 10ᵏ) chosen so
//! that about six ticks span the range. With `equal_aspect` (trajectories) one metre is the
//! same length on both axes. Long series are thinned to at most [`MAX_POINTS`] vertices by
//! keeping every k-th point (and the last), which keeps files small and shapes intact.
//! Either axis can be logarithmic (ticks at whole decades); `markers` are series drawn as
//! unconnected dots (scatter plots).

use std::fmt::Write;

/// Most vertices drawn per series.
pub const MAX_POINTS: usize = 1500;

/// Colour cycle (colour-blind friendly, Okabe–Ito).
pub const PALETTE: [&str; 8] = [
    "#000000", "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442",
];

/// One line.
#[derive(Debug, Clone, Default)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// CSS colour; `None` takes the next palette colour.
    pub color: Option<String>,
    pub dashed: bool,
}

/// A shaded region between `lower` and `upper` over shared x values (e.g. a ±3σ band).
#[derive(Debug, Clone, Default)]
pub struct Band {
    pub label: String,
    pub x: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub color: Option<String>,
}

/// A 2-D line plot.
#[derive(Debug, Clone, Default)]
pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub bands: Vec<Band>,
    /// Same scale on both axes (trajectory views).
    pub equal_aspect: bool,
    /// Horizontal reference lines (value, label), drawn dashed grey.
    pub hlines: Vec<(f64, String)>,
    /// Logarithmic y axis (values ≤ 0 are dropped).
    pub log_y: bool,
    /// Fixed data window (x0, x1, y0, y1) instead of fitting all data; lines are clipped to it.
    pub view: Option<(f64, f64, f64, f64)>,
    /// Logarithmic x axis (values ≤ 0 are dropped).
    pub log_x: bool,
    /// Series drawn as unconnected dots (scatter), after the lines.
    pub markers: Vec<Series>,
}

const WIDTH: f64 = 640.0;
const HEIGHT: f64 = 400.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 170.0;
const TOP: f64 = 34.0;
const BOTTOM: f64 = 50.0;

/// Escapes text for XML.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The tick step for a range: 1, 2 or 5 × 10ᵏ giving about `target` intervals.
pub fn nice_step(range: f64, target: f64) -> f64 {
    if !(range.is_finite() && range > 0.0) {
        return 1.0;
    }
    let raw = range / target;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let nice = if f < 1.5 {
        1.0
    } else if f < 3.5 {
        2.0
    } else if f < 7.5 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

fn fmt_tick(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let s = format!("{v:.decimals$}");
    if s == "-0" { "0".into() } else { s }
}

fn thin(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let finite: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    if finite.len() <= MAX_POINTS {
        return finite;
    }
    let k = finite.len().div_ceil(MAX_POINTS);
    let mut out: Vec<(f64, f64)> = finite.iter().copied().step_by(k).collect();
    if let Some(last) = finite.last()
        && out.last() != Some(last)
    {
        out.push(*last);
    }
    out
}

struct Frame {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    log_y: bool,
    log_x: bool,
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        let x = if self.log_x { x.log10() } else { x };
        LEFT + (x - self.x0) / (self.x1 - self.x0) * (WIDTH - LEFT - RIGHT)
    }
    fn py(&self, y: f64) -> f64 {
        let y = if self.log_y { y.log10() } else { y };
        HEIGHT - BOTTOM - (y - self.y0) / (self.y1 - self.y0) * (HEIGHT - TOP - BOTTOM)
    }
}

fn data_bounds(plot: &Plot) -> Option<(f64, f64, f64, f64)> {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    let ok = |y: f64| y.is_finite() && (!plot.log_y || y > 0.0);
    let ok_x = |x: f64| x.is_finite() && (!plot.log_x || x > 0.0);
    for s in plot.series.iter().chain(&plot.markers) {
        for &(x, y) in &s.points {
            if ok_x(x) && ok(y) {
                xs.push(x);
                ys.push(y);
            }
        }
    }
    for b in &plot.bands {
        for ((&x, &l), &u) in b.x.iter().zip(&b.lower).zip(&b.upper) {
            if ok_x(x) && ok(l) && ok(u) {
                xs.push(x);
                ys.push(l);
                ys.push(u);
            }
        }
    }
    for (y, _) in &plot.hlines {
        if ok(*y) {
            ys.push(*y);
        }
    }
    if xs.is_empty() {
        return None;
    }
    let fold = |v: &[f64]| {
        v.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            })
    };
    let (mut x0, mut x1) = fold(&xs);
    if plot.log_x {
        x1 = x1.log10();
        x0 = x0.log10().max(x1 - 8.0);
    }
    let (mut y0, mut y1) = fold(&ys);
    if plot.log_y {
        // At most six decades below the largest value: start-up errors of 1e-15 would
        // otherwise flatten everything that matters.
        y1 = y1.log10();
        y0 = y0.log10().max(y1 - 6.0);
    }
    Some((x0, x1, y0, y1))
}

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if hi - lo < 1e-12 {
        let d = lo.abs().max(1.0) * 0.5;
        (lo - d, hi + d)
    } else {
        let d = (hi - lo) * 0.04;
        (lo - d, hi + d)
    }
}

fn frame_for(plot: &Plot) -> Option<Frame> {
    let (x0, x1, y0, y1) = match plot.view {
        Some((x0, x1, y0, y1)) if x1 > x0 && y1 > y0 && !plot.log_y && !plot.log_x => {
            (x0, x1, y0, y1)
        }
        _ => data_bounds(plot)?,
    };
    let (mut x0, mut x1) = padded(x0, x1);
    let (mut y0, mut y1) = padded(y0, y1);
    if plot.equal_aspect && !plot.log_y && !plot.log_x {
        let w = WIDTH - LEFT - RIGHT;
        let h = HEIGHT - TOP - BOTTOM;
        let scale = ((x1 - x0) / w).max((y1 - y0) / h);
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        x0 = cx - scale * w / 2.0;
        x1 = cx + scale * w / 2.0;
        y0 = cy - scale * h / 2.0;
        y1 = cy + scale * h / 2.0;
    }
    Some(Frame {
        x0,
        x1,
        y0,
        y1,
        log_y: plot.log_y,
        log_x: plot.log_x,
    })
}

fn axes(out: &mut String, f: &Frame, plot: &Plot) {
    let (l, r, t, b) = (LEFT, WIDTH - RIGHT, TOP, HEIGHT - BOTTOM);
    let _ = writeln!(
        out,
        r##"<rect x="{l}" y="{t}" width="{}" height="{}" fill="#fff" stroke="#444"/>"##,
        r - l,
        b - t
    );
    let xs = if f.log_x {
        ((f.x1 - f.x0) / 7.0).ceil().max(1.0)
    } else {
        nice_step(f.x1 - f.x0, 6.0)
    };
    let mut x = (f.x0 / xs).ceil() * xs;
    while x <= f.x1 + 1e-9 * xs {
        let value = if f.log_x { 10f64.powf(x) } else { x };
        let p = f.px(value);
        let label = if f.log_x {
            fmt_tick(value, value.min(1.0))
        } else {
            fmt_tick(x, xs)
        };
        let _ = writeln!(
            out,
            r##"<line x1="{p:.1}" y1="{t}" x2="{p:.1}" y2="{b}" stroke="#e4e4e4"/><text x="{p:.1}" y="{:.1}" text-anchor="middle" font-size="12">{label}</text>"##,
            b + 16.0,
        );
        x += xs;
    }
    let ys = if f.log_y {
        ((f.y1 - f.y0) / 7.0).ceil().max(1.0)
    } else {
        nice_step(f.y1 - f.y0, 6.0)
    };
    let mut y = (f.y0 / ys).ceil() * ys;
    while y <= f.y1 + 1e-9 * ys {
        let value = if f.log_y { 10f64.powf(y) } else { y };
        let p = f.py(value);
        let label = if f.log_y {
            format!("{value:e}")
        } else {
            fmt_tick(y, ys)
        };
        let _ = writeln!(
            out,
            r##"<line x1="{l}" y1="{p:.1}" x2="{r}" y2="{p:.1}" stroke="#e4e4e4"/><text x="{:.1}" y="{:.1}" text-anchor="end" font-size="12">{label}</text>"##,
            l - 6.0,
            p + 4.0
        );
        y += ys;
    }
    let _ = writeln!(
        out,
        r##"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="13">{}</text>"##,
        (l + r) / 2.0,
        HEIGHT - 10.0,
        escape(&plot.x_label)
    );
    let _ = writeln!(
        out,
        r##"<text transform="translate(16 {:.1}) rotate(-90)" text-anchor="middle" font-size="13">{}</text>"##,
        (t + b) / 2.0,
        escape(&plot.y_label)
    );
    let _ = writeln!(
        out,
        r##"<text x="{:.1}" y="20" text-anchor="middle" font-size="15" font-weight="bold">{}</text>"##,
        (l + r) / 2.0,
        escape(&plot.title)
    );
}

/// Renders the plot as a standalone `<svg>` element.
pub fn render_svg(plot: &Plot) -> String {
    render_svg_with_id(plot, "plot")
}

/// As [`render_svg`], with `id` making the plot's clip-path id unique within a document.
pub fn render_svg_with_id(plot: &Plot, id: &str) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {WIDTH} {HEIGHT}" width="{WIDTH}" height="{HEIGHT}" font-family="sans-serif" role="img"><title>{}</title>"#,
        escape(&plot.title)
    );
    let Some(f) = frame_for(plot) else {
        let _ = writeln!(
            out,
            r#"<text x="{}" y="{}" text-anchor="middle">{}: no data</text></svg>"#,
            WIDTH / 2.0,
            HEIGHT / 2.0,
            escape(&plot.title)
        );
        return out;
    };
    axes(&mut out, &f, plot);
    let _ = writeln!(
        out,
        r#"<clipPath id="clip-{id}"><rect x="{LEFT}" y="{TOP}" width="{}" height="{}"/></clipPath><g clip-path="url(#clip-{id})">"#,
        WIDTH - LEFT - RIGHT,
        HEIGHT - TOP - BOTTOM
    );
    let mut legend: Vec<LegendRow> = Vec::new();
    let mut colors = Colors::default();
    draw_bands(&mut out, &f, plot, &mut colors, &mut legend);
    draw_hlines(&mut out, &f, plot, &mut legend);
    draw_series(&mut out, &f, plot, &mut colors, &mut legend);
    let dots = draw_markers(&mut out, &f, plot, &mut colors);
    out.push_str("</g>\n");
    draw_legend(&mut out, &legend, &dots);
    out.push_str("</svg>\n");
    out
}

/// Hands out the palette in turn to the bands, lines and markers that set no colour.
#[derive(Default)]
struct Colors {
    next: usize,
}

impl Colors {
    /// `c` if set, else the next palette colour.
    fn take(&mut self, c: &Option<String>) -> String {
        c.clone().unwrap_or_else(|| {
            let c = PALETTE[self.next % PALETTE.len()].to_string();
            self.next += 1;
            c
        })
    }
}

/// One legend entry for a band, reference line or series.
struct LegendRow {
    label: String,
    color: String,
    dashed: bool,
    /// Drawn as a shaded swatch (a band) instead of a line.
    band: bool,
}

/// The shaded bands: the upper edge left to right, then the lower edge back.
fn draw_bands(
    out: &mut String,
    f: &Frame,
    plot: &Plot,
    colors: &mut Colors,
    legend: &mut Vec<LegendRow>,
) {
    for band in &plot.bands {
        let color = colors.take(&band.color);
        let upper: Vec<(f64, f64)> = band
            .x
            .iter()
            .copied()
            .zip(band.upper.iter().copied())
            .collect();
        let lower: Vec<(f64, f64)> = band
            .x
            .iter()
            .copied()
            .zip(band.lower.iter().copied())
            .collect();
        let (upper, mut lower) = (thin(&upper), thin(&lower));
        lower.reverse();
        let mut d = String::new();
        for (i, (x, y)) in upper.iter().chain(lower.iter()).enumerate() {
            let _ = write!(
                d,
                "{}{:.1},{:.1} ",
                if i == 0 { "M" } else { "L" },
                f.px(*x),
                f.py(*y)
            );
        }
        let _ = writeln!(
            out,
            r#"<path d="{d}Z" fill="{color}" fill-opacity="0.18" stroke="none"/>"#
        );
        legend.push(LegendRow {
            label: band.label.clone(),
            color,
            dashed: false,
            band: true,
        });
    }
}

/// The horizontal reference lines, dashed grey across the frame.
fn draw_hlines(out: &mut String, f: &Frame, plot: &Plot, legend: &mut Vec<LegendRow>) {
    for (y, label) in &plot.hlines {
        let p = f.py(*y);
        let _ = writeln!(
            out,
            r##"<line x1="{LEFT}" y1="{p:.1}" x2="{}" y2="{p:.1}" stroke="#888" stroke-dasharray="6 4"/>"##,
            WIDTH - RIGHT
        );
        legend.push(LegendRow {
            label: label.clone(),
            color: "#888".into(),
            dashed: true,
            band: false,
        });
    }
}

/// The series as thinned polylines (values ≤ 0 dropped on a log y axis).
fn draw_series(
    out: &mut String,
    f: &Frame,
    plot: &Plot,
    colors: &mut Colors,
    legend: &mut Vec<LegendRow>,
) {
    for s in &plot.series {
        let color = colors.take(&s.color);
        let pts = thin(&s.points);
        let pts: Vec<_> = pts
            .into_iter()
            .filter(|(_, y)| !plot.log_y || *y > 0.0)
            .collect();
        let mut d = String::new();
        for (x, y) in &pts {
            let _ = write!(d, "{:.1},{:.1} ", f.px(*x), f.py(*y));
        }
        let dash = if s.dashed {
            r#" stroke-dasharray="5 3""#
        } else {
            ""
        };
        let _ = writeln!(
            out,
            r#"<polyline points="{d}" fill="none" stroke="{color}" stroke-width="1.6"{dash}/>"#
        );
        legend.push(LegendRow {
            label: s.label.clone(),
            color,
            dashed: s.dashed,
            band: false,
        });
    }
}

/// The marker series as dots (the drawable points only); returns their (label, colour).
fn draw_markers(
    out: &mut String,
    f: &Frame,
    plot: &Plot,
    colors: &mut Colors,
) -> Vec<(String, String)> {
    let mut dots: Vec<(String, String)> = Vec::new();
    for s in &plot.markers {
        let color = colors.take(&s.color);
        for &(x, y) in &s.points {
            let visible = x.is_finite()
                && y.is_finite()
                && (!plot.log_x || x > 0.0)
                && (!plot.log_y || y > 0.0);
            if visible {
                let _ = writeln!(
                    out,
                    r#"<circle cx="{:.1}" cy="{:.1}" r="3" fill="{color}" fill-opacity="0.75"/>"#,
                    f.px(x),
                    f.py(y)
                );
            }
        }
        dots.push((s.label.clone(), color));
    }
    dots
}

/// The legend right of the frame: bands, reference lines and series, then the markers.
fn draw_legend(out: &mut String, legend: &[LegendRow], dots: &[(String, String)]) {
    for (i, row) in legend.iter().enumerate() {
        let y = TOP + 10.0 + i as f64 * 18.0;
        let x = WIDTH - RIGHT + 10.0;
        let color = &row.color;
        if row.band {
            let _ = writeln!(
                out,
                r#"<rect x="{x}" y="{:.1}" width="22" height="10" fill="{color}" fill-opacity="0.25"/>"#,
                y - 5.0
            );
        } else {
            let dash = if row.dashed {
                r#" stroke-dasharray="5 3""#
            } else {
                ""
            };
            let _ = writeln!(
                out,
                r#"<line x1="{x}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="{color}" stroke-width="2"{dash}/>"#,
                x + 22.0
            );
        }
        let _ = writeln!(
            out,
            r#"<text x="{:.1}" y="{:.1}" font-size="12">{}</text>"#,
            x + 28.0,
            y + 4.0,
            escape(&row.label)
        );
    }
    for (i, (label, color)) in dots.iter().enumerate() {
        let y = TOP + 10.0 + (legend.len() + i) as f64 * 18.0;
        let x = WIDTH - RIGHT + 10.0;
        let _ = writeln!(
            out,
            r#"<circle cx="{:.1}" cy="{y:.1}" r="4" fill="{color}"/><text x="{:.1}" y="{:.1}" font-size="12">{}</text>"#,
            x + 11.0,
            x + 28.0,
            y + 4.0,
            escape(label)
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_steps_are_one_two_five() {
        assert_eq!(nice_step(10.0, 5.0), 2.0);
        assert_eq!(nice_step(100.0, 6.0), 20.0);
        assert_eq!(nice_step(0.7, 6.0), 0.1);
        assert_eq!(nice_step(37.0, 6.0), 5.0);
    }

    #[test]
    fn maps_corners_to_the_frame() {
        let f = Frame {
            x0: 0.0,
            x1: 10.0,
            y0: -1.0,
            y1: 1.0,
            log_y: false,
            log_x: false,
        };
        assert_eq!(f.px(0.0), LEFT);
        assert_eq!(f.px(10.0), WIDTH - RIGHT);
        assert_eq!(f.py(-1.0), HEIGHT - BOTTOM);
        assert_eq!(f.py(1.0), TOP);
    }

    #[test]
    fn equal_aspect_uses_one_scale() {
        let plot = Plot {
            equal_aspect: true,
            series: vec![Series {
                points: vec![(0.0, 0.0), (100.0, 10.0)],
                ..Default::default()
            }],
            ..Default::default()
        };
        let f = frame_for(&plot).unwrap();
        let sx = (f.x1 - f.x0) / (WIDTH - LEFT - RIGHT);
        let sy = (f.y1 - f.y0) / (HEIGHT - TOP - BOTTOM);
        assert!((sx - sy).abs() < 1e-12);
    }

    #[test]
    fn thins_long_series_and_keeps_the_end() {
        let pts: Vec<(f64, f64)> = (0..10_000).map(|i| (i as f64, 0.0)).collect();
        let t = thin(&pts);
        assert!(t.len() <= MAX_POINTS + 1);
        assert_eq!(t.last(), Some(&(9999.0, 0.0)));
    }

    #[test]
    fn renders_escaped_labels_and_no_data() {
        let svg = render_svg(&Plot {
            title: "a<b".into(),
            ..Default::default()
        });
        assert!(svg.contains("a&lt;b: no data"));
        let svg = render_svg(&Plot {
            title: "t".into(),
            series: vec![Series {
                label: "x & y".into(),
                points: vec![(0.0, 1.0), (1.0, 2.0), (2.0, f64::NAN)],
                ..Default::default()
            }],
            ..Default::default()
        });
        assert!(svg.contains("x &amp; y"));
        assert!(!svg.contains("NaN"));
    }

    #[test]
    fn log_x_markers_land_on_decades() {
        let plot = Plot {
            log_x: true,
            markers: vec![Series {
                label: "dots".into(),
                points: vec![(10.0, 1.0), (1000.0, 2.0), (-5.0, 1.0)],
                ..Default::default()
            }],
            ..Default::default()
        };
        let f = frame_for(&plot).unwrap();
        // log10: 1 … 3, padded by 4 % of the range on each side
        assert!((f.x0 - (1.0 - 0.08)).abs() < 1e-12 && (f.x1 - 3.08).abs() < 1e-12);
        let mid = f.px(100.0);
        assert!((mid - (LEFT + (WIDTH - LEFT - RIGHT) / 2.0)).abs() < 1e-9);
        let svg = render_svg(&plot);
        // two visible dots and one in the legend; the negative x is dropped
        assert_eq!(svg.matches("<circle").count(), 3);
        assert!(svg.contains(">100</text>") && svg.contains(">1000</text>"));
    }
}
