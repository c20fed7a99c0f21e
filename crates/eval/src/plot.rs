//! Plots as files a person opens: SVG line charts and scatter plots (axes, ticks, legend, all text
//! as text) and SVG heat maps, written by hand: a plotting crate would add some forty crates for
//! charts this size. (The PNG copies of earlier versions had no text and are gone: every viewer
//! and the report show the SVG.)

use std::fmt::Write as _;

/// Series colours (colour-blind-safe palette).
pub const COLORS: [[u8; 3]; 8] = [
    [0, 114, 178],
    [213, 94, 0],
    [0, 158, 115],
    [204, 121, 167],
    [230, 159, 0],
    [86, 180, 233],
    [120, 120, 120],
    [0, 0, 0],
];

fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// One named series of points.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend name.
    pub name: String,
    /// Points (x, y); non-finite y values are skipped.
    pub points: Vec<(f64, f64)>,
}

/// Axis ranges and labels of a chart.
#[derive(Clone, Debug)]
pub struct Chart {
    /// Title.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// Draw lines between points (else points only).
    pub lines: bool,
}

const W: f64 = 800.0;
const H: f64 = 500.0;
const L: f64 = 70.0;
const R: f64 = 200.0;
const T: f64 = 40.0;
const B: f64 = 60.0;

fn ranges(series: &[Series]) -> (f64, f64, f64, f64) {
    let pts = series.iter().flat_map(|s| s.points.iter()).filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        return (0.0, 1.0, 0.0, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    let pad = (y1 - y0) * 0.05;
    (x0, x1, y0 - pad, y1 + pad)
}

fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = hi - lo;
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| span / s <= 6.0).unwrap_or(mag * 10.0);
    let mut v = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while v <= hi + step * 1e-9 && out.len() < 20 {
        out.push(if v.abs() < step * 1e-9 { 0.0 } else { v });
        v += step;
    }
    out
}

/// How a chart is drawn beyond its axes: see [`svg_styled`].
#[derive(Clone, Debug, Default)]
pub struct Style {
    /// The y axis grows downward (depth: the surface at the top).
    pub y_down: bool,
    /// Height in pixels (0: the default 500).
    pub height: f64,
}

/// The opening of a chart `h` pixels high and `W` wide: the root element and its white ground.
fn svg_open(h: f64) -> String {
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{h}\" viewBox=\"0 0 {W} {h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    )
}

/// The chart as SVG text.
pub fn svg(chart: &Chart, series: &[Series]) -> String {
    svg_styled(chart, series, &Style::default())
}

/// The chart as SVG text, drawn with `style`.
pub fn svg_styled(chart: &Chart, series: &[Series], style: &Style) -> String {
    let h = if style.height > 0.0 { style.height } else { H };
    let (x0, x1, y0, y1) = ranges(series);
    let px = |x: f64| L + (x - x0) / (x1 - x0) * (W - L - R);
    let py = |y: f64| {
        let f = (y - y0) / (y1 - y0);
        if style.y_down {
            T + f * (h - T - B)
        } else {
            h - B - f * (h - T - B)
        }
    };
    let mut s = svg_open(h);
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"22\" font-size=\"16\" text-anchor=\"middle\">{}</text>",
        (L + W - R) / 2.0,
        esc(&chart.title)
    );
    for t in ticks(x0, x1) {
        let x = px(t);
        let _ = writeln!(s, "<line x1=\"{x:.1}\" y1=\"{T}\" x2=\"{x:.1}\" y2=\"{}\" stroke=\"#e0e0e0\"/><text x=\"{x:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>", h - B, h - B + 18.0, fmt_tick(t));
    }
    for t in ticks(y0, y1) {
        let y = py(t);
        let _ = writeln!(s, "<line x1=\"{L}\" y1=\"{y:.1}\" x2=\"{}\" y2=\"{y:.1}\" stroke=\"#e0e0e0\"/><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>", W - R, L - 6.0, y + 4.0, fmt_tick(t));
    }
    let _ = writeln!(
        s,
        "<rect x=\"{L}\" y=\"{T}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\"/>",
        W - L - R,
        h - T - B
    );
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
        (L + W - R) / 2.0,
        h - 15.0,
        esc(&chart.x_label)
    );
    let _ = writeln!(
        s,
        "<text transform=\"translate(18,{}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
        (T + h - B) / 2.0,
        esc(&chart.y_label)
    );
    for (i, ser) in series.iter().enumerate() {
        let c = hex(COLORS[i % COLORS.len()]);
        let pts: Vec<(f64, f64)> =
            ser.points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
        let _ = write!(s, "<g class=\"series\" data-name=\"{}\">", esc(&ser.name));
        if chart.lines && pts.len() > 1 {
            let d: Vec<String> = pts.iter().map(|&(x, y)| format!("{:.1},{:.1}", px(x), py(y))).collect();
            let _ = write!(
                s,
                "<polyline fill=\"none\" stroke=\"{c}\" stroke-width=\"2\" points=\"{}\"/>",
                d.join(" ")
            );
        }
        for &(x, y) in &pts {
            let _ = write!(s, "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"{c}\"/>", px(x), py(y));
        }
        let ly = T + 10.0 + i as f64 * 20.0;
        let _ = writeln!(
            s,
            "</g>\n<rect x=\"{}\" y=\"{}\" width=\"14\" height=\"10\" fill=\"{c}\"/><text x=\"{}\" y=\"{}\">{}</text>",
            W - R + 12.0,
            ly - 9.0,
            W - R + 32.0,
            ly,
            esc(&ser.name)
        );
    }
    s.push_str("</svg>\n");
    s
}

fn fmt_tick(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// One lane of a strip chart: where along the time axis something was (a label, a phase).
#[derive(Clone, Debug)]
pub struct Lane {
    /// Lane name, written at its left.
    pub name: String,
    /// Fill colour (`#rrggbb`).
    pub color: String,
    /// Time spans `(from, to)` it covers.
    pub spans: Vec<(f64, f64)>,
}

/// A strip chart on a time axis: one lane per label with its spans as bars, then a lane of
/// events (commands) as ticks with their names. Reads at a glance which gesture was seen when and
/// what came of it, where a scatter of label indices does not.
pub fn strip_svg(
    title: &str,
    x_label: &str,
    lanes: &[Lane],
    events_name: &str,
    events: &[(f64, String)],
) -> String {
    let lane_h = 18.0;
    let gap = 5.0;
    let left = 110.0;
    let right = 20.0;
    let top = 36.0;
    let ev_h = 44.0;
    let n = lanes.len() as f64;
    let axis_y = top + n * (lane_h + gap) + ev_h;
    let h = axis_y + 44.0;
    let (mut t0, mut t1) = (f64::INFINITY, f64::NEG_INFINITY);
    for &(a, b) in lanes.iter().flat_map(|l| l.spans.iter()) {
        t0 = t0.min(a);
        t1 = t1.max(b);
    }
    for (t, _) in events {
        t0 = t0.min(*t);
        t1 = t1.max(*t);
    }
    if !t0.is_finite() {
        (t0, t1) = (0.0, 1.0);
    }
    if t1 <= t0 {
        t1 = t0 + 1.0;
    }
    let px = |t: f64| left + (t - t0) / (t1 - t0) * (W - left - right);
    let mut s = svg_open(h);
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"22\" font-size=\"16\" text-anchor=\"middle\">{}</text>",
        W / 2.0,
        esc(title)
    );
    for t in ticks(t0, t1) {
        let x = px(t);
        let _ = writeln!(s, "<line x1=\"{x:.1}\" y1=\"{top}\" x2=\"{x:.1}\" y2=\"{axis_y}\" stroke=\"#e6e6e6\"/><text x=\"{x:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>", axis_y + 16.0, fmt_tick(t));
    }
    let _ = writeln!(
        s,
        "<line x1=\"{left}\" y1=\"{axis_y}\" x2=\"{}\" y2=\"{axis_y}\" stroke=\"black\"/>",
        W - right
    );
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
        (left + W - right) / 2.0,
        axis_y + 36.0,
        esc(x_label)
    );
    for (i, lane) in lanes.iter().enumerate() {
        let y = top + i as f64 * (lane_h + gap);
        let _ = write!(
            s,
            "<g class=\"lane\" data-name=\"{}\"><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
            esc(&lane.name),
            left - 8.0,
            y + lane_h - 5.0,
            esc(&lane.name)
        );
        for &(a, b) in &lane.spans {
            let (xa, xb) = (px(a), px(b));
            let _ = write!(
                s,
                "<rect x=\"{xa:.1}\" y=\"{y:.1}\" width=\"{:.1}\" height=\"{lane_h}\" fill=\"{}\"/>",
                (xb - xa).max(1.0),
                esc(&lane.color)
            );
        }
        s.push_str("</g>\n");
    }
    let ey = top + n * (lane_h + gap);
    let _ = write!(
        s,
        "<g class=\"events\"><text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
        left - 8.0,
        ey + 14.0,
        esc(events_name)
    );
    for (k, (t, name)) in events.iter().enumerate() {
        let x = px(*t);
        let ty = ey + 14.0 + (k % 2) as f64 * 16.0;
        let _ = write!(s, "<line x1=\"{x:.1}\" y1=\"{top}\" x2=\"{x:.1}\" y2=\"{axis_y}\" stroke=\"black\" stroke-width=\"1.5\" stroke-dasharray=\"3 2\"/><text x=\"{:.1}\" y=\"{ty:.1}\">{}</text>", x + 3.0, esc(name));
    }
    s.push_str("</g>\n</svg>\n");
    s
}

/// A heat map (rows × columns of values in [0, 1]) with row/column labels and the cell texts.
pub fn heatmap_svg(
    title: &str,
    rows: &[String],
    cols: &[String],
    values: &[Vec<f64>],
    texts: &[Vec<String>],
) -> String {
    let cell = 46.0;
    let (l, t) = (130.0, 110.0);
    let w = l + cell * cols.len() as f64 + 20.0;
    let h = t + cell * rows.len() as f64 + 20.0;
    let mut s = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"10\" y=\"20\" font-size=\"15\">{}</text>\n", esc(title));
    for (j, c) in cols.iter().enumerate() {
        let x = l + cell * j as f64 + cell / 2.0;
        let _ =
            writeln!(s, "<text transform=\"translate({x:.1},{}) rotate(-50)\">{}</text>", t - 6.0, esc(c));
    }
    for (i, r) in rows.iter().enumerate() {
        let y = t + cell * i as f64;
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
            l - 6.0,
            y + cell / 2.0 + 4.0,
            esc(r)
        );
        for (j, v) in values[i].iter().enumerate() {
            let v = v.clamp(0.0, 1.0);
            let shade = (255.0 * (1.0 - v)) as u8;
            let fill = format!("#{shade:02x}{:02x}ff", shade);
            let x = l + cell * j as f64;
            let txt = texts.get(i).and_then(|r| r.get(j)).map(String::as_str).unwrap_or("");
            let fg = if v > 0.5 { "white" } else { "black" };
            let _ = writeln!(s, "<rect x=\"{x:.1}\" y=\"{y:.1}\" width=\"{cell}\" height=\"{cell}\" fill=\"{fill}\" stroke=\"#ccc\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"{fg}\">{}</text>", x + cell / 2.0, y + cell / 2.0 + 4.0, esc(txt));
        }
    }
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demo() -> (Chart, Vec<Series>) {
        let c = Chart { title: "t".into(), x_label: "x".into(), y_label: "y".into(), lines: true };
        let s = vec![
            Series { name: "up".into(), points: (0..5).map(|i| (i as f64, i as f64 / 4.0)).collect() },
            Series {
                name: "down & <odd>".into(),
                points: (0..5).map(|i| (i as f64, 1.0 - i as f64 / 4.0)).collect(),
            },
        ];
        (c, s)
    }

    #[test]
    fn strip_has_a_lane_per_label_a_time_axis_and_the_events() {
        let lanes = vec![
            Lane { name: "Hold".into(), color: "#e69f00".into(), spans: vec![(0.0, 1.0), (2.0, 2.5)] },
            Lane { name: "Left".into(), color: "#d55e00".into(), spans: vec![(1.0, 2.0)] },
        ];
        let svg = strip_svg("t", "time (s)", &lanes, "commands", &[(1.2, "left".into())]);
        assert_eq!(svg.matches("<g class=\"lane\"").count(), 2);
        assert_eq!(svg.matches("<rect x=").count(), 3, "one bar per span");
        assert!(svg.contains("fill=\"#e69f00\"") && svg.contains(">left</text>"));
        assert!(svg.contains(">time (s)</text>") && svg.contains(">2.5</text>"), "ticks in seconds");
    }

    #[test]
    fn y_down_puts_the_largest_value_at_the_bottom() {
        let c = Chart { title: "depth".into(), x_label: "t".into(), y_label: "m".into(), lines: false };
        let s = vec![Series { name: "d".into(), points: vec![(0.0, 0.0), (1.0, 10.0)] }];
        let cy = |svg: &str| -> Vec<f64> {
            svg.split("<circle")
                .skip(1)
                .map(|c| c.split("cy=\"").nth(1).unwrap().split('"').next().unwrap().parse().unwrap())
                .collect()
        };
        let up = cy(&svg(&c, &s));
        let down = cy(&svg_styled(&c, &s, &Style { y_down: true, ..Style::default() }));
        assert!(up[1] < up[0], "up: 10 above 0");
        assert!(down[1] > down[0], "down: 10 below 0");
    }

    #[test]
    fn svg_has_one_group_per_series_and_escapes_names() {
        let (c, s) = demo();
        let svg = svg(&c, &s);
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<g class=\"series\"").count(), 2);
        assert!(svg.contains("down &amp; &lt;odd&gt;"));
        assert_eq!(svg.matches("<circle").count(), 10);
    }
}
