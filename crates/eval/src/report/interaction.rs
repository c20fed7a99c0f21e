//! The report's section for a replay: the interaction table under each condition beside the
//! paper's Table III, and one row per trial with the outcome under each condition and the trial's
//! frames (the label of every frame in the trial window as a strip, with the commands of the last
//! condition on it).

use super::{esc, json_file, jsonl, label_colour, legend, lines, link, pct, Section};
use crate::EvalError;
use diversign_wire::{files, CommandRecord, LabelLine};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The conditions in the order the page shows them.
const ORDER: [&str; 5] = ["direct", "hold", "hold_confirm", "full", "formed"];
/// Trials listed at most (the rest are in the CSV files).
const MAX_TRIALS: usize = 500;

/// The paper's Table III (pool and tank sessions, 93 trials, 91 inter-trial intervals):
/// condition, its name there, MTR, IFTR and incorrect output as (count, of).
type Rate = Option<(usize, usize)>;
const PAPER: [(&str, &str, Rate, Rate, Rate); 3] = [
    ("direct", "Direct", Some((12, 93)), Some((32, 91)), None),
    ("hold", "Hold-only", Some((28, 93)), Some((7, 91)), Some((20, 93))),
    ("hold_confirm", "Hold + Surfacing confirmation", Some((21, 93)), None, Some((11, 93))),
];

/// The conditions replayed into `dir`: (name, its folder), from `metrics.json` files.
pub(crate) fn conditions(dir: &Path) -> Vec<(String, PathBuf)> {
    let mut v: Vec<(String, PathBuf)> = ORDER
        .iter()
        .filter(|c| dir.join(c).join("metrics.json").is_file())
        .map(|c| (c.to_string(), dir.join(c)))
        .collect();
    if v.is_empty() && dir.join("metrics.json").is_file() {
        let c = json_file::<Value>(&dir.join("metrics.json"))
            .and_then(|m| m["condition"].as_str().map(str::to_string))
            .unwrap_or_else(|| "replay".into());
        v.push((c, dir.to_path_buf()));
    }
    v
}

fn count(m: &Value, k: &str) -> usize {
    m[k].as_u64().unwrap_or(0) as usize
}

/// Trials that ended with the intended command and no other task command.
fn successes(m: &Value) -> usize {
    m["trials"]
        .as_array()
        .map_or(0, |t| t.iter().filter(|t| t["triggered"] == true && t["incorrect"] == false).count())
}

fn opt_pct(x: Option<(usize, usize)>) -> String {
    x.map_or("–".into(), |(k, n)| pct(k, n))
}

/// A trial's key: session, start, end.
type Key = (String, String, String);

fn key(t: &Value) -> Key {
    let s = |v: &Value| match v {
        Value::String(s) => s.clone(),
        v => v.to_string(),
    };
    (s(&t["session"]), s(&t["start"]), s(&t["end"]))
}

/// The section for the replay in `dir`.
pub(crate) fn section(dir: &Path, id: &str, out_dir: &Path) -> Result<Section, EvalError> {
    let conds: Vec<(String, PathBuf, Value)> = conditions(dir)
        .into_iter()
        .filter_map(|(c, d)| Some((c, d.clone(), json_file(&d.join("metrics.json"))?)))
        .collect();
    let mut b = String::from(
        "<h3>Interaction logic</h3><div class=\"side\"><div><p>This replay</p><table><tr><th>condition</th><th>MTR</th><th>IFTR</th><th>incorrect output</th><th>task success</th><th>mean delay</th></tr>",
    );
    for (c, _, m) in &conds {
        let n = count(m, "n_trials");
        let delay = m["response_delay"]["mean_s"].as_f64().map_or("–".into(), |d| format!("{d:.2} s"));
        let _ = write!(
            b,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{delay}</td></tr>",
            esc(c),
            pct(count(m, "n_missed"), n),
            pct(count(m, "n_false_intervals"), count(m, "n_intervals")),
            pct(count(m, "n_incorrect"), n),
            pct(successes(m), n)
        );
    }
    b.push_str("</table></div><div><p>The paper's Table III (pool and tank, 93 trials)</p><table><tr><th>condition</th><th>MTR</th><th>IFTR</th><th>incorrect output</th></tr>");
    for (_, name, mtr, iftr, inc) in PAPER {
        let _ = write!(
            b,
            "<tr><td>{name}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            opt_pct(mtr),
            opt_pct(iftr),
            opt_pct(inc)
        );
    }
    b.push_str(
        "<tr><td class=\"dim\">full (+ Tracking persistence)</td><td>–</td><td>–</td><td>–</td></tr>\
         <tr><td class=\"dim\">formed (diversign's; not in the paper)</td><td>–</td><td>–</td><td>–</td></tr></table></div></div>\
         <p class=\"dim\">MTR: trials without their intended command; IFTR: gaps between trials with a task command; \
         incorrect output: trials with a task command other than the intended one; task success: the intended command and no other. \
         The paper's figures are from other divers and water; they are the reference, not a target.</p>",
    );
    let replay = json_file::<Value>(&dir.join("replay.json"));
    b.push_str(&trials_table(&conds, replay.as_ref())?);
    b.push_str("<p>Files: ");
    for name in ["comparison.csv", "comparison.md"] {
        if dir.join(name).is_file() {
            let _ = write!(b, "<a href=\"{}\">{name}</a> ", esc(&link(out_dir, &dir.join(name))));
        }
    }
    for (c, d, _) in &conds {
        for f in ["trials.csv", "metrics.json", "commands.jsonl", "states.jsonl"] {
            if d.join(f).is_file() {
                let _ = write!(b, "<a href=\"{}\">{c}/{f}</a> ", esc(&link(out_dir, &d.join(f))));
            }
        }
    }
    b.push_str("</p>");
    // The summary is the deployed logic's: `formed` when replayed, else the paper's `full`.
    let summary = match conds
        .iter()
        .find(|c| c.0 == "formed")
        .or(conds.iter().find(|c| c.0 == "full"))
        .or(conds.last())
    {
        Some((c, _, m)) => {
            let n = count(m, "n_trials");
            format!(
                "replayed {n} trials under {} condition(s); under <i>{}</i>: task success {}, MTR {}, IFTR {}, incorrect output {} (the paper's Table III, pool and tank, 93 trials of other divers, is beside it in the section).",
                conds.len(),
                esc(c),
                pct(successes(m), n),
                pct(count(m, "n_missed"), n),
                pct(count(m, "n_false_intervals"), count(m, "n_intervals")),
                pct(count(m, "n_incorrect"), n)
            )
        }
        None => "no metrics (replayed without --trials).".into(),
    };
    Ok(Section { id: id.to_string(), title: format!("Replay: {}", dir.display()), summary, body: b })
}

/// Per trial, the labels of its frames (from the replayed log) and the commands of `cond_dir`.
struct Strips {
    labels: BTreeMap<String, Vec<(f64, String)>>,
    commands: BTreeMap<String, Vec<(f64, String)>>,
}

fn session_of(session: Option<&Value>) -> String {
    match session {
        Some(Value::String(s)) => s.clone(),
        None | Some(Value::Null) => String::new(),
        Some(v) => v.to_string(),
    }
}

fn strips(replay: Option<&Value>, last: Option<&PathBuf>) -> Result<Option<Strips>, EvalError> {
    let Some(log) = replay.and_then(|r| r["log"].as_str()).map(PathBuf::from).filter(|p| p.is_file()) else {
        return Ok(None);
    };
    let mut labels: BTreeMap<String, Vec<(f64, String)>> = BTreeMap::new();
    lines(&log, 1_100_000, |l| {
        let Ok(v) = serde_json::from_str::<LabelLine>(l) else { return false };
        if let (Some(t), Some(l)) = (v.seconds(), v.label.as_deref()) {
            labels.entry(session_of(v.session.as_ref())).or_default().push((t, l.to_string()));
        }
        true
    })?;
    let mut commands: BTreeMap<String, Vec<(f64, String)>> = BTreeMap::new();
    if let Some(d) = last.filter(|d| d.join(files::COMMANDS).is_file()) {
        jsonl(&d.join(files::COMMANDS), 1_100_000, |c: CommandRecord| {
            commands.entry(session_of(c.session.as_ref())).or_default().push((c.t, c.command.to_string()));
        })?;
    }
    Ok(Some(Strips { labels, commands }))
}

/// An SVG strip of the labels of the frames in `[start, end]`, the commands on it.
fn strip(s: &Strips, session: &str, start: f64, end: f64) -> String {
    let (w, h) = (260.0, 18.0);
    let span = (end - start).max(1e-3);
    let x = |t: f64| (t - start) / span * w;
    let mut out = format!("<svg width=\"{w}\" height=\"{}\" viewBox=\"0 0 {w} {}\">", h + 4.0, h + 4.0);
    if let Some(fr) = s.labels.get(session) {
        let i0 = fr.partition_point(|f| f.0 < start);
        let i1 = fr.partition_point(|f| f.0 <= end);
        for i in i0..i1 {
            let next = fr.get(i + 1).map_or(end, |f| f.0.min(end));
            let _ = write!(
                out,
                "<rect x=\"{:.1}\" y=\"2\" width=\"{:.1}\" height=\"{h}\" fill=\"{}\"><title>{:.2} s {}</title></rect>",
                x(fr[i].0),
                (x(next) - x(fr[i].0)).max(0.6),
                label_colour(&fr[i].1),
                fr[i].0,
                esc(&fr[i].1)
            );
        }
    }
    if let Some(cs) = s.commands.get(session) {
        for (t, c) in cs.iter().filter(|c| c.0 >= start && c.0 <= end) {
            let _ = write!(
                out,
                "<line x1=\"{0:.1}\" x2=\"{0:.1}\" y1=\"0\" y2=\"{1}\" stroke=\"#000\" stroke-width=\"2\"><title>{t:.2} s {2}</title></line>",
                x(*t),
                h + 4.0,
                esc(c)
            );
        }
    }
    out.push_str("</svg>");
    out
}

fn outcome_cell(t: &Value) -> String {
    let first = t["first_task_command"].as_str().unwrap_or("");
    match (t["triggered"].as_bool(), t["incorrect"].as_bool()) {
        (Some(true), Some(false)) => {
            let d = t["delay_s"].as_f64().map_or(String::new(), |d| format!(" +{d:.1} s"));
            format!("<span class=\"ok\">✓ {}{d}</span>", esc(first))
        }
        (Some(true), _) => format!("<span class=\"bad\">✗ {} first</span>", esc(first)),
        _ if !first.is_empty() => format!("<span class=\"bad\">✗ missed ({})</span>", esc(first)),
        _ => "<span class=\"bad\">✗ missed</span>".into(),
    }
}

fn trials_table(conds: &[(String, PathBuf, Value)], replay: Option<&Value>) -> Result<String, EvalError> {
    let Some((_, _, first)) = conds.first() else { return Ok(String::new()) };
    let Some(trials) = first["trials"].as_array() else { return Ok(String::new()) };
    let by_cond: Vec<BTreeMap<Key, &Value>> = conds
        .iter()
        .map(|(_, _, m)| {
            m["trials"].as_array().map(|v| v.iter().map(|t| (key(t), t)).collect()).unwrap_or_default()
        })
        .collect();
    let strips = strips(replay, conds.last().map(|c| &c.1))?;
    let mut h = format!("<h3>Trials ({})</h3>", trials.len());
    if let Some(s) = &strips {
        let mut seen: Vec<&str> = s.labels.values().flatten().map(|f| f.1.as_str()).collect();
        seen.sort();
        seen.dedup();
        let _ = write!(
            h,
            "<p>Frames: the label of every frame of the trial window; black lines: commands under <i>{}</i>.</p>{}",
            esc(&conds.last().map(|c| c.0.clone()).unwrap_or_default()),
            legend(&seen)
        );
    } else {
        h.push_str("<p class=\"dim\">(The replayed log is not named in replay.json: no frame strips.)</p>");
    }
    h.push_str("<table><tr><th>#</th><th>session</th><th>window (s)</th><th>intent</th>");
    for (c, _, _) in conds {
        let _ = write!(h, "<th>{}</th>", esc(c));
    }
    if strips.is_some() {
        h.push_str("<th>frames</th>");
    }
    h.push_str("</tr>");
    for (i, t) in trials.iter().enumerate().take(MAX_TRIALS) {
        let (start, end) = (t["start"].as_f64().unwrap_or(0.0), t["end"].as_f64().unwrap_or(0.0));
        let _ = write!(
            h,
            "<tr><td class=\"num\">{}</td><td>{}</td><td>{start:.1} – {end:.1}</td><td>{}</td>",
            i + 1,
            esc(&key(t).0),
            esc(t["intent"].as_str().unwrap_or("?"))
        );
        for m in &by_cond {
            let _ = write!(h, "<td>{}</td>", m.get(&key(t)).map_or("–".into(), |t| outcome_cell(t)));
        }
        if let Some(s) = &strips {
            let _ = write!(h, "<td>{}</td>", strip(s, &key(t).0, start, end));
        }
        h.push_str("</tr>");
    }
    h.push_str("</table>");
    if trials.len() > MAX_TRIALS {
        let _ = write!(h, "<p>… {} more trials in the trials.csv files.</p>", trials.len() - MAX_TRIALS);
    }
    Ok(h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn outcomes_say_what_happened() {
        let ok =
            json!({"triggered": true, "incorrect": false, "first_task_command": "descend", "delay_s": 0.3});
        assert!(outcome_cell(&ok).contains("✓ descend +0.3 s"));
        let wrong = json!({"triggered": true, "incorrect": true, "first_task_command": "ascend"});
        assert!(outcome_cell(&wrong).contains("✗ ascend first"));
        let missed = json!({"triggered": false, "incorrect": false, "first_task_command": null});
        assert!(outcome_cell(&missed).contains("✗ missed"));
    }

    #[test]
    fn the_papers_table_is_its_own_counts() {
        // 12.90 %, 35.16 %, 30.11 %, 7.69 %, 21.51 %, 22.58 %, 11.83 %.
        assert_eq!(pct(12, 93), "12.90% (12/93)");
        assert_eq!(pct(32, 91), "35.16% (32/91)");
        assert_eq!(pct(28, 93), "30.11% (28/93)");
        assert_eq!(pct(7, 91), "7.69% (7/91)");
        assert_eq!(pct(20, 93), "21.51% (20/93)");
        assert_eq!(pct(21, 93), "22.58% (21/93)");
        assert_eq!(pct(11, 93), "11.83% (11/93)");
    }
}
