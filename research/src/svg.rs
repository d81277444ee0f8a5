//! SVG plots, strings in and strings out.
//!
//! Plots are written by hand as SVG (no plotting dependency): line plots of a
//! per-iteration mean with its 95 % band, and x–y plots of trajectories.
//! Text is escaped; non-finite values are left out of every drawn shape
//! (a NaN never reaches the SVG).

use std::fmt::Write as _;

/// One curve of a line plot.
#[derive(Clone, Copy, Debug)]
pub struct Series<'a> {
    /// Legend text.
    pub name: &'a str,
    /// SVG colour of the line and its band.
    pub color: &'a str,
    /// SVG `stroke-dasharray`, `None` for solid (`tawdi::palette`).
    pub dash: Option<&'a str>,
    /// The value at each iteration `k = 0, 1, …`.
    pub mean: &'a [f64],
    /// The `[low, high]` band at each iteration, if any.
    pub band: Option<&'a [[f64; 2]]>,
}

/// A horizontal reference line.
#[derive(Clone, Copy, Debug)]
pub struct HLine<'a> {
    /// Legend text.
    pub name: &'a str,
    /// SVG colour.
    pub color: &'a str,
    /// Where the line is, in data units.
    pub y: f64,
}

/// One polyline of an x–y plot.
#[derive(Clone, Copy, Debug)]
pub struct Path<'a> {
    /// Legend text (paths with the same name share one legend entry).
    pub name: &'a str,
    /// SVG colour.
    pub color: &'a str,
    /// The points in data units.
    pub points: &'a [[f64; 2]],
}

const W: f64 = 640.0;
const H: f64 = 400.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 160.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 50.0;

struct Frame {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Frame {
    fn new(xs: impl Iterator<Item = f64> + Clone, ys: impl Iterator<Item = f64> + Clone, equal: bool) -> Self {
        let finite = |it: &mut dyn Iterator<Item = f64>| -> (f64, f64) {
            it.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)))
        };
        let (mut x0, mut x1) = finite(&mut xs.clone());
        let (mut y0, mut y1) = finite(&mut ys.clone());
        if !x0.is_finite() {
            (x0, x1) = (0.0, 1.0);
        }
        if !y0.is_finite() {
            (y0, y1) = (0.0, 1.0);
        }
        if x1 - x0 < 1e-12 {
            x0 -= 0.5;
            x1 += 0.5;
        }
        if y1 - y0 < 1e-12 {
            y0 -= 0.5;
            y1 += 0.5;
        }
        let pad = 0.05 * (y1 - y0);
        y0 -= pad;
        y1 += pad;
        if equal {
            // Same scale on both axes (trajectories).
            let sx = (x1 - x0) / (W - LEFT - RIGHT);
            let sy = (y1 - y0) / (H - TOP - BOTTOM);
            let s = sx.max(sy);
            let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
            x0 = cx - 0.5 * s * (W - LEFT - RIGHT);
            x1 = cx + 0.5 * s * (W - LEFT - RIGHT);
            y0 = cy - 0.5 * s * (H - TOP - BOTTOM);
            y1 = cy + 0.5 * s * (H - TOP - BOTTOM);
        }
        Self { x0, x1, y0, y1 }
    }

    fn px(&self, x: f64) -> f64 {
        LEFT + (x - self.x0) / (self.x1 - self.x0) * (W - LEFT - RIGHT)
    }

    fn py(&self, y: f64) -> f64 {
        H - BOTTOM - (y - self.y0) / (self.y1 - self.y0) * (H - TOP - BOTTOM)
    }
}

fn header(out: &mut String, title: &str, xlabel: &str, ylabel: &str, f: &Frame, integer_x: bool) {
    let _ = write!(
        out,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="12">
<rect width="100%" height="100%" fill="white"/>
<text x="{}" y="22" font-size="15" text-anchor="middle">{}</text>
<text x="{}" y="{}" text-anchor="middle">{}</text>
<text x="16" y="{}" text-anchor="middle" transform="rotate(-90 16 {})">{}</text>
<rect x="{LEFT}" y="{TOP}" width="{}" height="{}" fill="none" stroke="#444"/>
"##,
        (LEFT + W - RIGHT) / 2.0,
        escape(title),
        (LEFT + W - RIGHT) / 2.0,
        H - 12.0,
        escape(xlabel),
        (TOP + H - BOTTOM) / 2.0,
        (TOP + H - BOTTOM) / 2.0,
        escape(ylabel),
        W - LEFT - RIGHT,
        H - TOP - BOTTOM,
    );
    for i in 0..=5 {
        let y = f.y0 + (f.y1 - f.y0) * i as f64 / 5.0;
        let _ = writeln!(
            out,
            r##"<line x1="{LEFT}" x2="{}" y1="{py:.1}" y2="{py:.1}" stroke="#ddd"/><text x="{}" y="{:.1}" text-anchor="end">{}</text>"##,
            W - RIGHT,
            LEFT - 6.0,
            f.py(y) + 4.0,
            tick(y),
            py = f.py(y)
        );
        if !integer_x {
            let x = f.x0 + (f.x1 - f.x0) * i as f64 / 5.0;
            let _ = writeln!(
                out,
                r##"<text x="{:.1}" y="{}" text-anchor="middle">{}</text>"##,
                f.px(x),
                H - BOTTOM + 16.0,
                tick(x)
            );
        }
    }
    if integer_x {
        // One tick per iteration.
        let (k0, k1) = (f.x0.ceil() as i64, f.x1.floor() as i64);
        let stride = ((k1 - k0) / 12 + 1).max(1);
        for k in (k0..=k1).step_by(stride as usize) {
            let _ = writeln!(
                out,
                r##"<text x="{:.1}" y="{}" text-anchor="middle">{k}</text>"##,
                f.px(k as f64),
                H - BOTTOM + 16.0
            );
        }
    }
}

fn tick(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(0.01..1e4).contains(&a) { format!("{v:.1e}") } else { format!("{v:.2}") }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn legend(out: &mut String, i: usize, name: &str, color: &str, dash: Option<&str>) {
    let y = TOP + 10.0 + 18.0 * i as f64;
    let x = W - RIGHT + 12.0;
    let dash = dash.map(|d| format!(r#" stroke-dasharray="{d}""#)).unwrap_or_default();
    let _ = writeln!(
        out,
        r#"<line x1="{x}" x2="{}" y1="{y}" y2="{y}" stroke="{color}" stroke-width="2.5"{dash}/><text x="{}" y="{}">{}</text>"#,
        x + 22.0,
        x + 28.0,
        y + 4.0,
        escape(name)
    );
}

/// Mean per iteration with a shaded 95 % band, plus reference lines.
pub fn line_plot(title: &str, xlabel: &str, ylabel: &str, series: &[Series<'_>], hlines: &[HLine<'_>]) -> String {
    let n = series.iter().map(|s| s.mean.len()).max().unwrap_or(1);
    let ys = series
        .iter()
        .flat_map(|s| s.mean.iter().copied().chain(s.band.into_iter().flatten().flat_map(|b| [b[0], b[1]])))
        .chain(hlines.iter().map(|h| h.y))
        .collect::<Vec<_>>();
    let f = Frame::new([0.0, (n.max(2) - 1) as f64].into_iter(), ys.iter().copied(), false);
    let mut out = String::new();
    header(&mut out, title, xlabel, ylabel, &f, true);
    for s in series {
        if let Some(band) = s.band {
            let mut pts = String::new();
            for (k, b) in band.iter().enumerate() {
                if b[1].is_finite() {
                    let _ = write!(pts, "{:.1},{:.1} ", f.px(k as f64), f.py(b[1]));
                }
            }
            for (k, b) in band.iter().enumerate().rev() {
                if b[0].is_finite() {
                    let _ = write!(pts, "{:.1},{:.1} ", f.px(k as f64), f.py(b[0]));
                }
            }
            let _ = writeln!(out, r#"<polygon points="{pts}" fill="{}" fill-opacity="0.15" stroke="none"/>"#, s.color);
        }
    }
    for h in hlines {
        let _ = writeln!(
            out,
            r#"<line x1="{LEFT}" x2="{}" y1="{y:.1}" y2="{y:.1}" stroke="{}" stroke-width="1.5" stroke-dasharray="6 4"/>"#,
            W - RIGHT,
            h.color,
            y = f.py(h.y)
        );
    }
    for s in series {
        let pts: String = s
            .mean
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(k, v)| format!("{:.1},{:.1} ", f.px(k as f64), f.py(*v)))
            .collect();
        let dash = s.dash.map(|d| format!(r#" stroke-dasharray="{d}""#)).unwrap_or_default();
        let _ =
            writeln!(out, r#"<polyline points="{pts}" fill="none" stroke="{}" stroke-width="2.5"{dash}/>"#, s.color);
    }
    for (i, s) in series.iter().enumerate() {
        legend(&mut out, i, s.name, s.color, s.dash);
    }
    for (i, h) in hlines.iter().enumerate() {
        legend(&mut out, series.len() + i, h.name, h.color, Some("6 4"));
    }
    out.push_str("</svg>\n");
    out
}

/// Trajectories in the plane, equal axis scales.
pub fn xy_plot(title: &str, xlabel: &str, ylabel: &str, paths: &[Path<'_>], marks: &[([f64; 2], &str)]) -> String {
    let xs: Vec<f64> =
        paths.iter().flat_map(|p| p.points.iter().map(|q| q[0])).chain(marks.iter().map(|m| m.0[0])).collect();
    let ys: Vec<f64> =
        paths.iter().flat_map(|p| p.points.iter().map(|q| q[1])).chain(marks.iter().map(|m| m.0[1])).collect();
    let f = Frame::new(xs.iter().copied(), ys.iter().copied(), true);
    let mut out = String::new();
    header(&mut out, title, xlabel, ylabel, &f, false);
    let mut names: Vec<(&str, &str)> = Vec::new();
    for p in paths {
        let pts: String = p
            .points
            .iter()
            .filter(|q| q[0].is_finite() && q[1].is_finite())
            .map(|q| format!("{:.1},{:.1} ", f.px(q[0]), f.py(q[1])))
            .collect();
        let _ = writeln!(
            out,
            r#"<polyline points="{pts}" fill="none" stroke="{}" stroke-width="1.5" stroke-opacity="0.8"/>"#,
            p.color
        );
        if !names.iter().any(|(n, _)| *n == p.name) {
            names.push((p.name, p.color));
        }
    }
    for (p, label) in marks {
        let _ = writeln!(
            out,
            r#"<circle cx="{:.1}" cy="{:.1}" r="5" fill="black"/><text x="{:.1}" y="{:.1}">{}</text>"#,
            f.px(p[0]),
            f.py(p[1]),
            f.px(p[0]) + 7.0,
            f.py(p[1]) - 7.0,
            escape(label)
        );
    }
    for (i, (n, c)) in names.iter().enumerate() {
        legend(&mut out, i, n, c, None);
    }
    out.push_str("</svg>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plots_are_well_formed_svg() {
        let mean = [1.0, 2.0, f64::NAN, 3.0];
        let band = [[0.5, 1.5], [1.5, 2.5], [f64::NAN, f64::NAN], [2.0, 4.0]];
        let svg = line_plot(
            "t <1>",
            "k",
            "R",
            &[Series { name: "A&B", color: "#d62728", dash: None, mean: &mean, band: Some(&band) }],
            &[HLine { name: "opt", color: "black", y: 3.5 }],
        );
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
        assert!(svg.contains("t &lt;1&gt;") && svg.contains("A&amp;B"));
        assert!(!svg.contains("NaN"));
        let svg = xy_plot(
            "xy",
            "x",
            "y",
            &[Path { name: "p", color: "red", points: &[[0.0, 0.0], [1.0, 0.5]] }],
            &[([1.0, 0.0], "goal")],
        );
        assert!(svg.contains("<polyline") && svg.contains("goal"));
    }

    #[test]
    fn text_is_escaped_everywhere_it_is_written() {
        let svg = xy_plot(
            "a<b & c>d",
            "x <m>",
            "y & z",
            &[Path { name: "p&q", color: "red", points: &[[0.0, 0.0]] }],
            &[([0.0, 0.0], "<goal>")],
        );
        for raw in ["a<b", "c>d", "x <m>", "y & z", "p&q", "<goal>"] {
            assert!(!svg.contains(raw), "{raw:?} unescaped");
        }
        for escaped in ["a&lt;b &amp; c&gt;d", "x &lt;m&gt;", "y &amp; z", "p&amp;q", "&lt;goal&gt;"] {
            assert!(svg.contains(escaped), "{escaped:?} missing");
        }
    }

    #[test]
    fn nothing_finite_to_draw_still_gives_a_well_formed_plot() {
        let nan = [f64::NAN; 3];
        let band = [[f64::NAN, f64::NAN]; 3];
        let line = line_plot(
            "empty",
            "k",
            "R",
            &[Series { name: "s", color: "blue", dash: Some("4 2"), mean: &nan, band: Some(&band) }],
            &[],
        );
        let xy = xy_plot("empty", "x", "y", &[Path { name: "p", color: "red", points: &[[f64::NAN, 1.0]] }], &[]);
        let none = line_plot("none", "k", "R", &[], &[]);
        for svg in [&line, &xy, &none] {
            assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"), "{svg}");
            assert!(!svg.contains("NaN") && !svg.contains("inf"), "{svg}");
            assert_eq!(svg.matches("<svg").count(), 1);
        }
        assert!(line.contains(r#"stroke-dasharray="4 2""#), "dashes reach the line and its legend");
    }

    #[test]
    fn the_same_path_name_gets_one_legend_entry_and_iterations_get_integer_ticks() {
        let pts = [[0.0, 0.0], [1.0, 1.0]];
        let svg = xy_plot(
            "xy",
            "x",
            "y",
            &[
                Path { name: "TAW-DI (optimal)", color: "red", points: &pts },
                Path { name: "TAW-DI (optimal)", color: "red", points: &pts },
            ],
            &[],
        );
        assert_eq!(svg.matches(">TAW-DI (optimal)</text>").count(), 1);
        assert_eq!(svg.matches("<polyline").count(), 2);
        let mean = [0.0, 1.0, 2.0, 3.0];
        let svg = line_plot(
            "k",
            "iteration k",
            "R",
            &[Series { name: "m", color: "red", dash: None, mean: &mean, band: None }],
            &[],
        );
        for k in 0..4 {
            assert!(svg.contains(&format!(r#"text-anchor="middle">{k}</text>"#)), "tick {k}");
        }
        assert!(!svg.contains("<polygon"), "no band, no polygon");
    }
}
