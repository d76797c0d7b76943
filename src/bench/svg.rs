//! Hand-written log-log line plots as standalone SVG (no plotting crate).

use std::fmt::Write;

/// One curve of a [`LogLogPlot`].
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// `(x, y)` points; those with a non-positive or non-finite coordinate
    /// are skipped.
    pub points: Vec<(f64, f64)>,
    /// Draw dashed without markers (reference and guide lines).
    pub guide: bool,
}

impl Series {
    /// A measured curve (solid, with point markers).
    pub fn data(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            points,
            guide: false,
        }
    }

    /// A dashed reference line.
    pub fn guide(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            points,
            guide: true,
        }
    }
}

/// A log-log plot with decade grid lines and a legend.
#[derive(Clone, Debug, Default)]
pub struct LogLogPlot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

/// Dash patterns of guide lines, in order (one per guide, so two guides of
/// one plot can be told apart in the legend).
const GUIDE_DASHES: [&str; 4] = ["6 4", "2 3", "12 3 2 3", "1 6"];

/// Legend text width estimate per character at font size 12 (sans-serif
/// averages about 0.55 em; rounded up so names never run off the canvas).
const LEGEND_CHAR_W: f64 = 7.0;

const COLORS: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
];

fn valid(p: &(f64, f64)) -> bool {
    p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite()
}

/// Tick label for a power of ten: `1k`, `0.01`, `1M`…
pub fn tick_label(e: i32) -> String {
    match e {
        ..=-4 => format!("1e{e}"),
        -3..=-1 => format!("{}", 10f64.powi(e)),
        0..=2 => format!("{}", 10i64.pow(e as u32)),
        3..=5 => format!("{}k", 10i64.pow(e as u32 - 3)),
        6..=8 => format!("{}M", 10i64.pow(e as u32 - 6)),
        _ => format!("1e{e}"),
    }
}

/// Appends one axis's grid over decades `lo..=hi`, a line each: `line(v,
/// colour)` at `m·10^e`, m = 1..9 (the decades solid, 2..9 faint; the last
/// decade only its own line), and after each decade's lines its label,
/// `label(e)`.
fn grid(s: &mut String, (lo, hi): (i32, i32), line: impl Fn(f64, &str) -> String, label: impl Fn(i32) -> String) {
    for e in lo..=hi {
        let last_m = if e == hi { 1 } else { 9 };
        for m in 1..=last_m {
            let c = if m == 1 { "#bbb" } else { "#eee" };
            let _ = writeln!(s, "{}", line(m as f64 * 10f64.powi(e), c));
        }
        let _ = writeln!(s, "{}", label(e));
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

impl LogLogPlot {
    /// Decade range `[lo, hi]` (exponents) covering all valid points of all
    /// series, at least one decade wide.
    fn range(&self, f: impl Fn(&(f64, f64)) -> f64) -> (i32, i32) {
        let vals: Vec<f64> = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().filter(|p| valid(p)).map(&f))
            .collect();
        if vals.is_empty() {
            return (0, 1);
        }
        let lo = vals.iter().copied().fold(f64::MAX, f64::min).log10().floor() as i32;
        let hi = vals.iter().copied().fold(f64::MIN, f64::max).log10().ceil() as i32;
        (lo, hi.max(lo + 1))
    }

    /// The plot as a complete SVG document.
    pub fn to_svg(&self) -> String {
        // The legend sits right of the plot: its margin fits the longest
        // name (line sample 15 + 32 px, then the text, then 10 px).
        let longest = self.series.iter().map(|s| s.name.chars().count()).max().unwrap_or(0);
        let mr = (47.0 + LEGEND_CHAR_W * longest as f64 + 10.0).max(230.0);
        let (ml, mt, mb) = (70.0, 40.0, 55.0);
        let (w, h) = (530.0 + mr, 480.0);
        let (pw, ph) = (w - ml - mr, h - mt - mb);
        let (x0, x1) = self.range(|p| p.0);
        let (y0, y1) = self.range(|p| p.1);
        let sx = |x: f64| ml + (x.log10() - x0 as f64) / (x1 - x0) as f64 * pw;
        let sy = |y: f64| mt + ph - (y.log10() - y0 as f64) / (y1 - y0) as f64 * ph;
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
        );
        let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
        let _ = writeln!(
            s,
            r#"<text x="{}" y="22" text-anchor="middle" font-size="15">{}</text>"#,
            ml + pw / 2.0,
            escape(&self.title)
        );
        // Vertical grid lines with their labels below, then horizontal ones
        // with theirs on the left.
        grid(
            &mut s,
            (x0, x1),
            |v, c| {
                format!(
                    r#"<line x1="{x:.1}" y1="{mt}" x2="{x:.1}" y2="{:.1}" stroke="{c}"/>"#,
                    mt + ph,
                    x = sx(v)
                )
            },
            |e| {
                let (x, y) = (sx(10f64.powi(e)), mt + ph + 18.0);
                format!(
                    r#"<text x="{x:.1}" y="{y:.1}" text-anchor="middle">{}</text>"#,
                    tick_label(e)
                )
            },
        );
        grid(
            &mut s,
            (y0, y1),
            |v, c| {
                format!(
                    r#"<line x1="{ml}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="{c}"/>"#,
                    ml + pw,
                    y = sy(v)
                )
            },
            |e| {
                let (x, y) = (ml - 6.0, sy(10f64.powi(e)) + 4.0);
                format!(
                    r#"<text x="{x:.1}" y="{y:.1}" text-anchor="end">{}</text>"#,
                    tick_label(e)
                )
            },
        );
        let _ = writeln!(
            s,
            r#"<rect x="{ml}" y="{mt}" width="{pw}" height="{ph}" fill="none" stroke="black"/>"#
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            ml + pw / 2.0,
            h - 12.0,
            escape(&self.x_label)
        );
        let _ = writeln!(
            s,
            r#"<text transform="translate(16 {:.1}) rotate(-90)" text-anchor="middle">{}</text>"#,
            mt + ph / 2.0,
            escape(&self.y_label)
        );
        let mut guides = 0;
        for (i, ser) in self.series.iter().enumerate() {
            let color = if ser.guide { "#555" } else { COLORS[i % COLORS.len()] };
            let pts: Vec<String> = ser
                .points
                .iter()
                .filter(|p| valid(p))
                .map(|&(x, y)| format!("{:.1},{:.1}", sx(x), sy(y)))
                .collect();
            let dash = if ser.guide {
                guides += 1;
                format!(
                    r#" stroke-dasharray="{}""#,
                    GUIDE_DASHES[(guides - 1) % GUIDE_DASHES.len()]
                )
            } else {
                String::new()
            };
            if pts.len() > 1 {
                let _ = writeln!(
                    s,
                    r#"<polyline fill="none" stroke="{color}" stroke-width="2"{dash} points="{}"/>"#,
                    pts.join(" ")
                );
            }
            if !ser.guide {
                for &(x, y) in ser.points.iter().filter(|p| valid(p)) {
                    let _ = writeln!(
                        s,
                        r#"<circle cx="{:.1}" cy="{:.1}" r="3.5" fill="{color}"/>"#,
                        sx(x),
                        sy(y)
                    );
                }
            }
            let ly = mt + 10.0 + 20.0 * i as f64;
            let lx = ml + pw + 15.0;
            let _ = writeln!(
                s,
                r#"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="{color}" stroke-width="2"{dash}/>"#,
                lx + 25.0
            );
            let _ = writeln!(
                s,
                r#"<text x="{}" y="{}">{}</text>"#,
                lx + 32.0,
                ly + 4.0,
                escape(&ser.name)
            );
        }
        s.push_str("</svg>\n");
        s
    }
}

/// Points of `y = c · f(x)` over `[x_min, x_max]` (40 log-spaced samples),
/// scaled so the line passes through `(x_anchor, y_anchor)`.
pub fn guide_through(f: impl Fn(f64) -> f64, x_min: f64, x_max: f64, x_anchor: f64, y_anchor: f64) -> Vec<(f64, f64)> {
    if !(x_min > 0.0 && x_max > x_min && f(x_anchor) > 0.0) {
        return Vec::new();
    }
    let c = y_anchor / f(x_anchor);
    (0..40)
        .map(|i| {
            let x = x_min * (x_max / x_min).powf(i as f64 / 39.0);
            (x, c * f(x))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svg_is_well_formed_enough() {
        let p = LogLogPlot {
            title: "t <1>".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![
                Series::data("a", vec![(10.0, 1.0), (1000.0, 50.0), (0.0, 1.0)]),
                Series::guide("N log N", guide_through(|n| n * n.ln(), 10.0, 1000.0, 10.0, 1.0)),
                Series::guide("N", guide_through(|n| n, 10.0, 1000.0, 10.0, 1.0)),
            ],
        };
        let svg = p.to_svg();
        // Each guide has its own dash pattern (in the plot and the legend).
        assert_eq!(svg.matches(r#"stroke-dasharray="6 4""#).count(), 2);
        assert_eq!(svg.matches(r#"stroke-dasharray="2 3""#).count(), 2);
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("t &lt;1&gt;") && svg.contains("1k"));
        assert_eq!(svg.matches("<circle").count(), 2);
        assert_eq!(tick_label(6), "1M");
        assert_eq!(tick_label(-2), "0.01");
    }

    #[test]
    fn legend_margin_fits_the_longest_name() {
        let name = "a rather long legend entry that needs room (extrapolated)";
        let p = LogLogPlot {
            series: vec![Series::data(name, vec![(1.0, 1.0), (10.0, 10.0)])],
            ..Default::default()
        };
        let svg = p.to_svg();
        let width: f64 = svg
            .split("width=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        // Text starts at plot right + 47 px (the plot is 530 − 70 = 460 px
        // wide from x = 70) and needs about LEGEND_CHAR_W per character.
        let text_end = 70.0 + 460.0 + 47.0 + LEGEND_CHAR_W * name.len() as f64;
        assert!(
            width >= text_end,
            "canvas {width} px, legend text ends at {text_end} px"
        );
        // The plot area itself keeps its size.
        assert!(svg.contains(r#"<rect x="70" y="40" width="460" height="385""#), "{svg}");
    }
}
