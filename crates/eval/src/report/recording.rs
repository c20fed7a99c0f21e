//! The report's section for a recorded run: what ran, the labels over time with the commands, the
//! vehicle, and the camera's annotated frame at each command.

use super::{esc, json_file, jsonl, lines, link, Section};
use crate::plot::{strip_svg, svg_styled, Chart, Lane, Series, Style};
use crate::EvalError;
use diversign_core::palette::{label_color, LABEL_COLORS};
use diversign_vehicle::Setpoint;
use diversign_wire::{
    as_written, files, CommandRecord, EndRecord, LabelLine, MarkRecord, RunInfo, StateRecord,
};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Lines read from a recording's files at most (a 10-hour run at 30 fps).
const MAX_LINES: usize = 1_100_000;
/// Points per plotted series at most.
const MAX_POINTS: usize = 4000;

struct Frame {
    t: f64,
    label: String,
    hands: usize,
}

struct Cmd {
    t: f64,
    command: String,
    note: String,
}

/// Keeps every k-th of `v` so that at most `max` remain.
fn thin<T: Clone>(v: &[T], max: usize) -> Vec<T> {
    let k = v.len().div_ceil(max.max(1)).max(1);
    v.iter().step_by(k).cloned().collect()
}

/// The folder of a recording's annotated frames: `annotated/` inside or beside it (the demo's
/// layout), or the folder its config names.
pub(crate) fn annotated_dir(dir: &Path, config: &RunInfo) -> Option<PathBuf> {
    let mut c = vec![dir.join("annotated")];
    if let Some(p) = dir.parent() {
        c.push(p.join("annotated"));
    }
    if let Some(a) = &config.annotate {
        c.push(a.clone());
    }
    c.into_iter().find(|p| p.is_dir())
}

/// The annotated frame shown for a command at `t`: the frame of that time, else the last one
/// before it (names are milliseconds).
fn frame_at(frames: &[(i64, PathBuf)], t: f64) -> Option<&Path> {
    let ms = (t * 1e3).round() as i64;
    let i = frames.partition_point(|(m, _)| *m <= ms);
    i.checked_sub(1).map(|i| frames[i].1.as_path())
}

fn annotated_frames(dir: &Path) -> Vec<(i64, PathBuf)> {
    let Ok(rd) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut v: Vec<(i64, PathBuf)> = rd
        .flatten()
        .filter_map(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            let ms = n.strip_suffix(".jpg")?.parse().ok()?;
            Some((ms, e.path()))
        })
        .collect();
    v.sort();
    v
}

/// The section for the recording in `dir`.
pub(crate) fn section(dir: &Path, id: &str, out_dir: &Path) -> Result<Section, EvalError> {
    let config: RunInfo = json_file(&dir.join(files::CONFIG)).unwrap_or_default();
    let end: Option<EndRecord> = json_file(&dir.join(files::END));
    let mut frames = Vec::new();
    let bad = lines(&dir.join(files::RECOGNITIONS), MAX_LINES, |l| {
        let Ok(v) = serde_json::from_str::<LabelLine>(l) else { return false };
        if let Some(t) = v.seconds() {
            frames.push(Frame { t, label: v.label.as_deref().unwrap_or("?").to_string(), hands: v.hands.0 });
        }
        true
    })?;
    let mut states: Vec<StateRecord> = Vec::new();
    if dir.join(files::STATES).is_file() {
        jsonl(&dir.join(files::STATES), MAX_LINES, |v| states.push(v))?;
    }
    let mut cmds = Vec::new();
    if dir.join(files::COMMANDS).is_file() {
        jsonl(&dir.join(files::COMMANDS), MAX_LINES, |c: CommandRecord| {
            let note = match (&c.safety, c.sent) {
                (Some(s), _) => format!("safety: {s}"),
                (None, false) => "gesture control paused: logged, not sent".into(),
                _ => String::new(),
            };
            cmds.push(Cmd { t: c.t, command: c.command.to_string(), note });
        })?;
    }
    let mut marks = Vec::new();
    if dir.join(files::MARKS).is_file() {
        jsonl(&dir.join(files::MARKS), 10_000, |m: MarkRecord| marks.push((m.t, m.mark)))?;
    }
    let s = |v: &str| if v.is_empty() { "–".to_string() } else { v.to_string() };
    let (t0, t1) = (frames.first().map_or(0.0, |f| f.t), frames.last().map_or(0.0, |f| f.t));
    let duration = t1 - t0;
    let with_hands = frames.iter().filter(|f| f.hands > 0).count();
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for f in &frames {
        *counts.entry(f.label.as_str()).or_default() += 1;
    }
    let ended = match &end {
        None if dir.join(files::END).is_file() => "unknown (end.json is not an end record)".to_string(),
        None => "not cleanly (no end.json: the run was cut)".to_string(),
        // A recording made from the shore (`diversign watch --record`) says what it did not hear.
        Some(e) => match e.heard_by_watch.filter(|h| h.missing > 0) {
            Some(h) => format!(
                "{}; recorded from the shore, partial: {} of the run's {} frames not heard (from frame {})",
                e.reason,
                h.missing,
                e.frames,
                h.first_frame.map_or("?".to_string(), |f| f.to_string())
            ),
            None => e.reason.to_string(),
        },
    };
    let cmd_names: Vec<&str> = cmds.iter().map(|c| c.command.as_str()).collect();
    let summary = format!(
        "ran <code>{}</code> for {duration:.1} s ({} frames, {} backend, <i>{}</i> logic → {}): {} command(s){}; ended: {}.",
        esc(&s(&config.source)),
        frames.len(),
        esc(&s(&config.backend)),
        esc(&s(&config.condition)),
        esc(&s(&config.vehicle)),
        cmds.len(),
        if cmd_names.is_empty() { String::new() } else { format!(" — {}", esc(&cmd_names.join(", "))) },
        esc(&ended)
    );
    let mut b = String::new();
    let _ = write!(
        b,
        "<table><tr><th>source</th><td>{}</td></tr><tr><th>hands backend</th><td>{}</td></tr><tr><th>logic</th><td>{}</td></tr>\
         <tr><th>vehicle</th><td>{}</td></tr><tr><th>time</th><td>{t0:.2} – {t1:.2} s ({duration:.1} s, {} frames)</td></tr>\
         <tr><th>hands in view</th><td>{}</td></tr><tr><th>labels</th><td>{}</td></tr><tr><th>commands</th><td>{}</td></tr><tr><th>ended</th><td>{}</td></tr>{}</table>",
        esc(&s(&config.source)),
        esc(&s(&config.backend)),
        esc(&s(&config.condition)),
        esc(&s(&config.vehicle)),
        frames.len(),
        super::pct(with_hands, frames.len()),
        esc(&counts.iter().map(|(l, n)| format!("{l} {n}")).collect::<Vec<_>>().join(", ")),
        cmds.len(),
        esc(&ended),
        if bad > 0 { format!("<tr><th>unreadable lines</th><td>{bad}</td></tr>") } else { String::new() }
    );
    b.push_str(&timeline(&frames, &cmds));
    b.push_str(&vehicle(&states));
    b.push_str(&commands_table(dir, &config, &cmds, &marks, out_dir));
    b.push_str("<p>Files: ");
    for f in [files::RECOGNITIONS, files::COMMANDS, files::STATES, files::MARKS, files::CONFIG, files::END] {
        let p = dir.join(f);
        if p.is_file() {
            let _ = write!(b, "<a href=\"{}\">{f}</a> ", esc(&link(out_dir, &p)));
        }
    }
    b.push_str("</p>");
    Ok(Section { id: id.to_string(), title: format!("Run: {}", dir.display()), summary, body: b })
}

/// The time spans each label covers: a frame lasts until the next one (at most twice the median
/// frame interval, so that a gap in the stream is not drawn as the label before it), runs of one
/// label are merged, and spans closer than the chart's resolution too (bounded for any run).
fn label_spans(frames: &[Frame]) -> Vec<(String, Vec<(f64, f64)>)> {
    let mut dts: Vec<f64> = frames.windows(2).map(|w| w[1].t - w[0].t).filter(|d| *d > 0.0).collect();
    dts.sort_by(f64::total_cmp);
    let cap = 2.0 * dts.get(dts.len() / 2).copied().unwrap_or(0.1);
    let span = frames.last().map_or(0.0, |l| l.t) - frames.first().map_or(0.0, |f| f.t);
    let join = span / MAX_POINTS as f64;
    let mut out: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (i, f) in frames.iter().enumerate() {
        let end = frames.get(i + 1).map_or(f.t + cap / 2.0, |n| n.t.min(f.t + cap));
        let lane = match out.iter_mut().find(|(l, _)| *l == f.label) {
            Some(l) => l,
            None => {
                out.push((f.label.clone(), Vec::new()));
                let n = out.len() - 1;
                &mut out[n]
            }
        };
        match lane.1.last_mut() {
            Some(last) if f.t - last.1 <= join.max(1e-9) => last.1 = last.1.max(end),
            _ => lane.1.push((f.t, end)),
        }
    }
    // The palette's order (core::palette: gestures, then REJECT and NONE), a custom label before
    // REJECT.
    let rank = |l: &str| match LABEL_COLORS.iter().position(|(n, _)| *n == l) {
        Some(i) => 2 * i,
        None => 2 * (LABEL_COLORS.len() - 2) - 1,
    };
    out.sort_by_key(|(l, _)| rank(l));
    out
}

fn timeline(frames: &[Frame], cmds: &[Cmd]) -> String {
    let lanes: Vec<Lane> = label_spans(frames)
        .into_iter()
        .map(|(name, spans)| Lane { color: label_color(&name).to_string(), name, spans })
        .collect();
    let events: Vec<(f64, String)> = cmds.iter().map(|c| (c.t, c.command.clone())).collect();
    let svg =
        strip_svg("Recognition per frame and the commands issued", "time (s)", &lanes, "commands", &events);
    format!("<figure>{svg}<figcaption>The label handed to the logic on every frame, one row per label in its colour (the same in the console and the browser); dashed lines: the commands it issued.</figcaption></figure>")
}

fn vehicle(states: &[StateRecord]) -> String {
    if states.is_empty() {
        return String::new();
    }
    let get = |f: &dyn Fn(&StateRecord) -> Option<f64>| -> Vec<(f64, f64)> {
        thin(&states.iter().filter_map(|v| Some((v.t, f(v)?))).collect::<Vec<_>>(), MAX_POINTS)
    };
    let chart = |title: &str, y_label: &str, series: Vec<Series>, y_down: bool| {
        let ch =
            Chart { title: title.into(), x_label: "time (s)".into(), y_label: y_label.into(), lines: true };
        let style = Style { y_down, height: 300.0 };
        format!("<figure>{}<figcaption>{title}.</figcaption></figure>", svg_styled(&ch, &series, &style))
    };
    if states.iter().any(|v| v.pose.is_some()) {
        let depth = Series { name: "depth".into(), points: get(&|v| Some(as_written(v.pose?[2]))) };
        let north = Series { name: "north".into(), points: get(&|v| Some(as_written(v.pose?[0]))) };
        let east = Series { name: "east".into(), points: get(&|v| Some(as_written(v.pose?[1]))) };
        let heading =
            Series { name: "heading".into(), points: get(&|v| Some(as_written(v.pose?[3]).to_degrees())) };
        [
            chart("Simulated vehicle: depth (surface at the top)", "depth (m, down)", vec![depth], true),
            chart("Simulated vehicle: position from the start", "m", vec![north, east], false),
            chart("Simulated vehicle: heading", "heading (°)", vec![heading], false),
        ]
        .concat()
    } else {
        let axis = |a: &'static str, f: fn(&Setpoint) -> f32| Series {
            name: a.to_string(),
            points: get(&|v: &StateRecord| Some(as_written(f(&v.setpoint)))),
        };
        chart(
            "Setpoints sent to the vehicle",
            "setpoint (−1 … 1, unitless)",
            vec![
                axis("surge", |s| s.surge),
                axis("sway", |s| s.sway),
                axis("heave", |s| s.heave),
                axis("yaw", |s| s.yaw),
            ],
            false,
        )
    }
}

fn commands_table(
    dir: &Path,
    config: &RunInfo,
    cmds: &[Cmd],
    marks: &[(f64, String)],
    out_dir: &Path,
) -> String {
    if cmds.is_empty() && marks.is_empty() {
        return "<p>No command was issued.</p>".into();
    }
    let frames = annotated_dir(dir, config).map(|d| annotated_frames(&d)).unwrap_or_default();
    let mut rows: Vec<(f64, String, String)> =
        cmds.iter().map(|c| (c.t, c.command.clone(), c.note.clone())).collect();
    rows.extend(marks.iter().map(|(t, m)| (*t, "marker".to_string(), m.clone())));
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut h = String::from("<h3>Commands and what the camera saw</h3>");
    if frames.is_empty() {
        h.push_str("<table><tr><th>t (s)</th><th>command</th><th></th></tr>");
        for (t, c, note) in &rows {
            let _ = write!(
                h,
                "<tr><td class=\"num\">{t:.2}</td><td><b>{}</b></td><td>{}</td></tr>",
                esc(c),
                esc(note)
            );
        }
        h.push_str("</table><p class=\"dim\">(No annotated frames found for this recording: run with --annotate.)</p>");
        return h;
    }
    h.push_str("<div class=\"cards\">");
    // Embedded for the first 60 commands (the page stays small), linked beyond.
    for (k, (t, c, note)) in rows.iter().enumerate() {
        h.push_str("<figure class=\"card\">");
        if let Some(p) = frame_at(&frames, *t) {
            match std::fs::read(p) {
                Ok(bytes) if k < 60 && bytes.len() < 1 << 20 => {
                    let _ = write!(
                        h,
                        "<img class=\"frame\" alt=\"frame at {t:.2} s\" src=\"data:image/jpeg;base64,{}\">",
                        super::base64(&bytes)
                    );
                }
                _ => {
                    let _ = write!(h, "<a href=\"{}\">frame</a>", esc(&link(out_dir, p)));
                }
            }
        }
        let _ = write!(h, "<figcaption><b>{t:.2} s {}</b> {}</figcaption></figure>", esc(c), esc(note));
    }
    h.push_str("</div>");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_frame_at_a_command_is_that_time_or_the_one_before() {
        let f: Vec<(i64, PathBuf)> =
            [0, 100, 200].iter().map(|&m| (m, PathBuf::from(format!("{m}")))).collect();
        assert_eq!(frame_at(&f, 0.1), Some(Path::new("100")));
        assert_eq!(frame_at(&f, 0.15), Some(Path::new("100")));
        assert_eq!(frame_at(&f, 5.0), Some(Path::new("200")));
        assert_eq!(frame_at(&f, -1.0), None);
        assert_eq!(thin(&(0..10).collect::<Vec<_>>(), 3), vec![0, 4, 8]);
    }
}
