//! Landmark inputs: the landmark CSV (`label,width,height,x0,y0,z0,…,x20,y20,z20[,x0_b,…,z20_b]`)
//! and the hands JSONL of docs/design.md §5 (the shape of `mediapipe-0.10.14-reference.jsonl`).
//!
//! Coordinates are MediaPipe's image-normalised ones: x = column / width, y = row / height, z the
//! relative depth on the scale of x. Extra CSV columns (`group`, `file`, …) are kept by name.
//!
//! Parsed line by line and split on commas rather than with the `csv` crate, on purpose: the
//! format has no quoting (no field holds a comma), a byte-order mark is accepted, and every error
//! names the file, the line and the field; the crate's quoting rules would give a stray `"` a
//! meaning these files never had. The parser is fuzzed (tests/fuzz.rs).

use crate::RecognizeError;
use serde::Deserialize;
use std::path::Path;

/// Number of landmarks per hand.
pub const N_LANDMARKS: usize = 21;

/// One hand's 21 landmarks, image-normalised.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hand {
    /// `[x, y, z]` per landmark in MediaPipe's order (0 wrist, 4 thumb tip, 8 index tip, …).
    pub points: [[f32; 3]; N_LANDMARKS],
}

impl Hand {
    /// The landmark box in pixels: `[x_min, y_min, x_max, y_max]`.
    pub fn bbox_px(&self, width: u32, height: u32) -> [f32; 4] {
        let (w, h) = (width as f32, height as f32);
        let mut b = [f32::INFINITY, f32::INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY];
        for p in &self.points {
            b[0] = b[0].min(p[0] * w);
            b[1] = b[1].min(p[1] * h);
            b[2] = b[2].max(p[0] * w);
            b[3] = b[3].max(p[1] * h);
        }
        b
    }

    /// Area of the landmark box in square pixels.
    pub fn area_px(&self, width: u32, height: u32) -> f32 {
        let b = self.bbox_px(width, height);
        (b[2] - b[0]).max(0.0) * (b[3] - b[1]).max(0.0)
    }

    /// The hand mirrored left–right in the image (x → 1 − x).
    pub fn mirrored(&self) -> Hand {
        let mut h = *self;
        for p in &mut h.points {
            p[0] = 1.0 - p[0];
        }
        h
    }
}

/// The hands seen in one image or frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Hands found (empty: no hand).
    pub hands: Vec<Hand>,
}

/// One input row: an observation with its optional label and grouping.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Ground-truth or reference label (`None` when unlabelled).
    pub label: Option<String>,
    /// Group of rows that are not independent (one video sequence, one photo); may be empty.
    /// Cross-validation folds never split a group.
    pub group: String,
    /// Recording session or person (coarser than `group`); may be empty. Gate calibration
    /// measures how far a genuine sample lies from references of *other* sessions.
    pub session: String,
    /// Pose group within a session (rows recorded with the hand held alike, e.g. the same wrist
    /// roll); may be empty. The leave-pose-out evaluation holds one pose group out at a time.
    pub pose: String,
    /// The hands.
    pub obs: Observation,
    /// Where it came from: `file:line`.
    pub origin: String,
}

fn coord_names(suffix: &str) -> Vec<String> {
    (0..N_LANDMARKS).flat_map(|i| ["x", "y", "z"].map(|c| format!("{c}{i}{suffix}"))).collect()
}

/// Reads a landmark CSV or a hands JSONL file, chosen by extension (`.csv`, `.jsonl`/`.json`).
pub fn read_samples(path: &Path) -> Result<Vec<Sample>, RecognizeError> {
    let file = path.display().to_string();
    let text = diversign_core::text::read_utf8(path).map_err(|e| RecognizeError::text(&file, e))?;
    let text = strip_bom(&text);
    match path.extension().and_then(|e| e.to_str()) {
        Some("csv") => parse_csv(text, &file),
        Some("jsonl") | Some("json") => parse_jsonl(text, &file),
        _ => Err(RecognizeError::Invalid(format!("{file}: expected a .csv or .jsonl landmark file"))),
    }
}

fn parse_coord(v: &str, file: &str, line: usize, col: &str) -> Result<f32, RecognizeError> {
    let x: f32 = v
        .parse()
        .map_err(|_| RecognizeError::line(file, line, format!("column {col}: {v:?} is not a number")))?;
    if !x.is_finite() {
        // A finite decimal beyond f32 (1e308) parses as infinity: say which it was.
        let why = match v.trim().parse::<f64>() {
            Ok(d) if d.is_finite() => "is out of range for a coordinate (|x| < 3.4e38)",
            _ => "is not finite",
        };
        return Err(RecognizeError::line(file, line, format!("column {col}: {v} {why}")));
    }
    Ok(x)
}

/// `text` without a leading UTF-8 byte-order mark (editors on Windows write one).
pub fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// The data lines of landmark-CSV text: `(1-based line number, line)`, header first.
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    strip_bom(text)
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|(i, l)| (i + 1, l))
}

/// The values of column `name` for every data row of landmark-CSV text, with their line numbers
/// (`None` when the header has no such column).
pub fn column_values(
    text: &str,
    file: &str,
    name: &str,
) -> Result<Option<Vec<(usize, String)>>, RecognizeError> {
    let mut lines = data_lines(text);
    let Some((_, header)) = lines.next() else { return Ok(None) };
    let Some(c) = header.split(',').map(str::trim).position(|h| h == name) else { return Ok(None) };
    lines
        .map(|(line, raw)| {
            raw.split(',')
                .nth(c)
                .map(|v| (line, v.trim().to_string()))
                .ok_or_else(|| RecognizeError::line(file, line, format!("no `{name}` value")))
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Some)
}

/// Parses landmark-CSV text; `file` names it in errors.
pub fn parse_csv(text: &str, file: &str) -> Result<Vec<Sample>, RecognizeError> {
    let mut lines = data_lines(text).map(|(n, l)| (n - 1, l));
    let Some((hl, header)) = lines.next() else {
        return Err(RecognizeError::line(
            file,
            1,
            "empty file: expected a header label,width,height,x0,y0,z0,...",
        ));
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols.iter().any(|c| c.len() >= 2 && c.starts_with('"') && c.ends_with('"')) {
        return Err(RecognizeError::line(
            file,
            hl + 1,
            "the header's names are in quotes; landmark CSVs are written without quoting (label,group,...,x0,y0,z0,...): save it without quotes",
        ));
    }
    if let Some((i, dup)) = cols.iter().enumerate().find(|(i, c)| !c.is_empty() && cols[..*i].contains(c)) {
        return Err(RecognizeError::line(
            file,
            hl + 1,
            format!(
                "column `{dup}` appears twice (columns {} and {})",
                cols[..i].iter().position(|c| c == dup).unwrap_or(0) + 1,
                i + 1
            ),
        ));
    }
    let find = |name: &str| cols.iter().position(|c| *c == name);
    let need = |name: &str| {
        find(name).ok_or_else(|| RecognizeError::line(file, hl + 1, format!("missing column `{name}`")))
    };
    let c_label = need("label")?;
    let (c_w, c_h) = (need("width")?, need("height")?);
    let c_group = find("group");
    let c_session = find("session");
    let c_pose = find("pose");
    let a: Vec<usize> = coord_names("").iter().map(|n| need(n)).collect::<Result<_, _>>()?;
    let b_names = coord_names("_b");
    let b: Option<Vec<usize>> = if find("x0_b").is_some() {
        Some(b_names.iter().map(|n| need(n)).collect::<Result<_, _>>()?)
    } else {
        None
    };
    let mut out = Vec::new();
    for (i, raw) in lines {
        let line = i + 1;
        let f: Vec<&str> = raw.split(',').map(str::trim).collect();
        if f.len() != cols.len() {
            return Err(RecognizeError::line(
                file,
                line,
                format!("expected {} columns (as in the header), found {}", cols.len(), f.len()),
            ));
        }
        let dim = |c: usize, name: &str| -> Result<u32, RecognizeError> {
            match f[c].parse::<u32>() {
                Ok(v) if v > 0 => Ok(v),
                _ => Err(RecognizeError::line(
                    file,
                    line,
                    format!("{name} {:?} must be a positive integer", f[c]),
                )),
            }
        };
        let (width, height) = (dim(c_w, "width")?, dim(c_h, "height")?);
        let mut hands = Vec::new();
        let mut sets = vec![(&a, "")];
        if let Some(b) = &b {
            sets.push((b, "_b"));
        }
        for (idx, suffix) in sets {
            let empty = idx.iter().filter(|&&c| f[c].is_empty()).count();
            if empty == idx.len() {
                continue;
            }
            if empty > 0 {
                return Err(RecognizeError::line(
                    file,
                    line,
                    format!("hand{suffix}: {empty} of 63 coordinates are empty (give all or none)"),
                ));
            }
            let mut h = Hand { points: [[0.0; 3]; N_LANDMARKS] };
            for (k, &c) in idx.iter().enumerate() {
                h.points[k / 3][k % 3] = parse_coord(f[c], file, line, cols[c])?;
            }
            hands.push(h);
        }
        if b.is_some() && hands.len() == 1 && idx_empty(&f, &a) {
            return Err(RecognizeError::line(file, line, "hand _b given without hand a"));
        }
        let label = (!f[c_label].is_empty()).then(|| f[c_label].to_string());
        let group = c_group.map(|c| f[c].to_string()).unwrap_or_default();
        let session = c_session.map(|c| f[c].to_string()).unwrap_or_default();
        let pose = c_pose.map(|c| f[c].to_string()).unwrap_or_default();
        out.push(Sample {
            label,
            group,
            session,
            pose,
            obs: Observation { width, height, hands },
            origin: format!("{file}:{line}"),
        });
    }
    Ok(out)
}

fn idx_empty(f: &[&str], idx: &[usize]) -> bool {
    idx.iter().all(|&c| f[c].is_empty())
}

#[derive(Deserialize)]
struct RawHand {
    landmarks: Vec<[f64; 3]>,
}

#[derive(Deserialize)]
struct RawLine {
    width: Option<u32>,
    height: Option<u32>,
    #[serde(default)]
    hands: Option<Vec<RawHand>>,
    #[serde(default)]
    label: Option<String>,
    #[serde(default)]
    group: Option<String>,
    #[serde(default)]
    session: Option<String>,
    #[serde(default)]
    pose: Option<String>,
}

/// Parses hands-JSONL text (one `{width, height, hands:[{landmarks}]}` object per line).
pub fn parse_jsonl(text: &str, file: &str) -> Result<Vec<Sample>, RecognizeError> {
    let mut out = Vec::new();
    for (i, raw) in strip_bom(text).lines().enumerate() {
        let line = i + 1;
        if raw.trim().is_empty() {
            continue;
        }
        let r: RawLine = serde_json::from_str(raw)
            .map_err(|e| RecognizeError::line(file, line, format!("bad JSON: {e}")))?;
        let width = r
            .width
            .filter(|&w| w > 0)
            .ok_or_else(|| RecognizeError::line(file, line, "missing or zero `width`"))?;
        let height = r
            .height
            .filter(|&h| h > 0)
            .ok_or_else(|| RecognizeError::line(file, line, "missing or zero `height`"))?;
        let raw_hands = r.hands.ok_or_else(|| RecognizeError::line(file, line, "missing `hands`"))?;
        let mut hands = Vec::with_capacity(raw_hands.len());
        for (k, h) in raw_hands.iter().enumerate() {
            if h.landmarks.len() != N_LANDMARKS {
                return Err(RecognizeError::line(
                    file,
                    line,
                    format!("hand {k}: {} landmarks, expected 21", h.landmarks.len()),
                ));
            }
            let mut hand = Hand { points: [[0.0; 3]; N_LANDMARKS] };
            for (p, q) in hand.points.iter_mut().zip(&h.landmarks) {
                for c in 0..3 {
                    if !q[c].is_finite() {
                        return Err(RecognizeError::line(
                            file,
                            line,
                            format!("hand {k}: non-finite coordinate"),
                        ));
                    }
                    p[c] = q[c] as f32;
                }
            }
            hands.push(hand);
        }
        out.push(Sample {
            label: r.label.filter(|l| !l.is_empty()),
            group: r.group.unwrap_or_default(),
            session: r.session.unwrap_or_default(),
            pose: r.pose.unwrap_or_default(),
            obs: Observation { width, height, hands },
            origin: format!("{file}:{line}"),
        });
    }
    Ok(out)
}

/// The CSV header for samples with up to two hands.
pub fn csv_header(two_hands: bool) -> String {
    csv_header_with(two_hands, &[])
}

/// The CSV header with `extra` columns after `session`.
pub fn csv_header_with(two_hands: bool, extra: &[&str]) -> String {
    let mut cols = vec!["label".to_string(), "group".into(), "session".into()];
    cols.extend(extra.iter().map(|s| s.to_string()));
    cols.extend(["width".to_string(), "height".into()]);
    cols.extend(coord_names(""));
    if two_hands {
        cols.extend(coord_names("_b"));
    }
    cols.join(",")
}

/// One sample as a CSV line matching [`csv_header`].
pub fn csv_line(s: &Sample, two_hands: bool) -> String {
    csv_line_with(s, two_hands, &[])
}

/// One sample as a CSV line matching [`csv_header_with`] with the `extra` values.
pub fn csv_line_with(s: &Sample, two_hands: bool, extra: &[&str]) -> String {
    use std::fmt::Write;
    let mut l = String::with_capacity(1200);
    let _ = write!(l, "{},{},{}", s.label.as_deref().unwrap_or(""), s.group, s.session);
    for e in extra {
        let _ = write!(l, ",{e}");
    }
    let _ = write!(l, ",{},{}", s.obs.width, s.obs.height);
    let n = if two_hands { 2 } else { 1 };
    for k in 0..n {
        match s.obs.hands.get(k) {
            Some(h) => {
                for p in &h.points {
                    let _ = write!(l, ",{},{},{}", p[0], p[1], p[2]);
                }
            }
            None => l.push_str(&",".repeat(63)),
        }
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(label: &str, extra: &str) -> String {
        let coords: Vec<String> = (0..63).map(|i| format!("{}", 0.3 + i as f32 * 0.001)).collect();
        format!("{label},640,480,{}{extra}", coords.join(","))
    }

    #[test]
    fn reads_csv_with_and_without_labels() {
        let text = format!(
            "label,width,height,{}\n{}\n{}\n",
            coord_names("").join(","),
            row("Hold", ""),
            row("", "")
        );
        let s = parse_csv(&text, "l.csv").unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].label.as_deref(), Some("Hold"));
        assert_eq!(s[1].label, None);
        assert_eq!(s[0].obs.hands[0].points[1][0], 0.303);
        assert_eq!(s[0].origin, "l.csv:2");
    }

    #[test]
    fn bad_csv_names_file_line_and_column() {
        let h = format!("label,width,height,{}", coord_names("").join(","));
        let e = parse_csv(&format!("{h}\n{}\n", row("Hold", ",9")), "l.csv").unwrap_err().to_string();
        assert!(e.contains("l.csv:2: expected 66 columns"), "{e}");
        let bad = row("Hold", "").replacen("0.3,", "NaN,", 1);
        let e = parse_csv(&format!("{h}\n{bad}\n"), "l.csv").unwrap_err().to_string();
        assert!(e.contains("l.csv:2: column x0: NaN is not finite"), "{e}");
        let bad = row("Hold", "").replacen("0.3,", "inf,", 1);
        assert!(parse_csv(&format!("{h}\n{bad}\n"), "l.csv").unwrap_err().to_string().contains("not finite"));
        let bad = row("Hold", "").replacen("0.3,", "abc,", 1);
        assert!(parse_csv(&format!("{h}\n{bad}\n"), "l.csv")
            .unwrap_err()
            .to_string()
            .contains("not a number"));
        let e = parse_csv("label,width\n", "l.csv").unwrap_err().to_string();
        assert!(e.contains("missing column `height`"), "{e}");
        let bad = row("Hold", "").replacen("640", "0", 1);
        assert!(parse_csv(&format!("{h}\n{bad}\n"), "l.csv").unwrap_err().to_string().contains("width"));
    }

    #[test]
    fn empty_coordinates_mean_no_hand() {
        let h = format!("label,width,height,{}", coord_names("").join(","));
        let s = parse_csv(&format!("{h}\n,640,480{}\n", ",".repeat(63)), "l.csv").unwrap();
        assert!(s[0].obs.hands.is_empty());
    }

    #[test]
    fn reads_jsonl_reference_shape() {
        let lm: Vec<[f64; 3]> = (0..21).map(|i| [0.5, 0.5 - i as f64 * 0.01, 0.0]).collect();
        let line = serde_json::json!({"file":"a.jpg","width":640,"height":480,"hands":[{"handedness":"Left","landmarks":lm,"world_landmarks":lm}]});
        let s = parse_jsonl(
            &format!("{line}\n{{\"frame\":1,\"width\":640,\"height\":480,\"hands\":[]}}\n"),
            "h.jsonl",
        )
        .unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].obs.hands.len(), 1);
        assert!(s[1].obs.hands.is_empty());
        let e =
            parse_jsonl("{\"width\":640,\"height\":480,\"hands\":[{\"landmarks\":[[0,0,0]]}]}", "h.jsonl")
                .unwrap_err()
                .to_string();
        assert!(e.contains("h.jsonl:1: hand 0: 1 landmarks"), "{e}");
    }

    #[test]
    fn csv_round_trip() {
        let text = format!("label,width,height,{}\n{}\n", coord_names("").join(","), row("Hold", ""));
        let s = parse_csv(&text, "l.csv").unwrap();
        let again = parse_csv(&format!("{}\n{}\n", csv_header(true), csv_line(&s[0], true)), "x").unwrap();
        assert_eq!(again[0].obs, s[0].obs);
    }
}
