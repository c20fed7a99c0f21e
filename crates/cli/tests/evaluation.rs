//! End-to-end tests of `diversign sweep`, `diversign analyze` and `diversign report` on the bundled
//! real-clip sessions and landmark fixtures.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;

use std::path::Path;

fn data(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data").join(p).display().to_string()
}

fn col(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == name).unwrap();
    lines.map(|l| l.split(',').nth(k).unwrap().parse::<f64>().unwrap_or(f64::NAN)).collect()
}

/// `diversign sweep` over the bundled session `session` (its recognitions and trials).
fn sweep_args(session: &str, param: &str, grid: &str, out: &Path) -> Vec<String> {
    let f = |name: &str| data(&format!("sessions/{session}/{name}"));
    [
        "sweep",
        "--log",
        &f("recognitions.jsonl"),
        "--trials",
        &f("trials.csv"),
        "--param",
        param,
        "--grid",
        grid,
    ]
    .into_iter()
    .map(String::from)
    .chain(["--out".to_string(), out.display().to_string()])
    .collect()
}

#[test]
fn surfacing_confirmation_sweep_has_the_papers_shape() {
    let out = tmp("sweep");
    let csv = ok(&strs(&sweep_args("real", "confirm.Surfacing", "0:3:0.1", &out)));
    let values = col(&csv, "value");
    assert_eq!(values.len(), 31);
    let ft = col(&csv, "false_trigger");
    let tt = col(&csv, "true_trigger");
    // False triggers of `ascend` (the one-thumb-first SurfacingTop trials) fall as T_s grows…
    assert!(ft[0] > 0.1 && ft[10] < ft[0], "{ft:?}");
    // …and the true-trigger success falls once T_s outlasts real Surfacing gestures.
    assert!(tt[0] > 0.95 && tt[30] < 0.5, "{tt:?}");
    assert!(col(&csv, "added_delay_s")[5] > 0.0);
    let svg = std::fs::read_to_string(out.join("sweep.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.matches("class=\"series\"").count() == 6);
    // Bad parameters are clear errors.
    fail(&strs(&sweep_args("real", "confirm.Jump", "0:1:0.1", &out)), "Jump");
    fail(&strs(&sweep_args("example", "gate", "0.5:1:0.1", &out)), "candidate");
}

#[test]
fn analysis_and_report_are_written() {
    let out = tmp("analysis");
    let a = out.join("a");
    let md = ok(&[
        "analyze",
        "--instances",
        &data("landmarks/mediapipe_samples/landmarks.csv"),
        &data("landmarks/sparrow/landmarks.csv"),
        "--sample-efficiency",
        "10,40",
        "--draws",
        "2",
        "--log",
        &data("sessions/real/recognitions.jsonl"),
        "--trials",
        &data("sessions/real/trials.csv"),
        "--out",
        a.to_str().unwrap(),
    ]);
    assert!(md.contains("Spearman"), "{md}");
    for f in [
        "confusion.csv",
        "confusion.svg",
        "per_class.csv",
        "pairs.csv",
        "spearman.json",
        "vc.svg",
        "pca.csv",
        "pca.svg",
        "sample_efficiency.csv",
        "first_recognition.csv",
        "scores.json",
    ] {
        assert!(a.join(f).exists(), "{f}");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("scores.json")).unwrap()).unwrap();
    assert!(s["scores"]["n_known"].as_u64().unwrap() > 300);
    let pairs = std::fs::read_to_string(a.join("pairs.csv")).unwrap();
    assert_eq!(pairs.lines().count(), 1 + 6, "4 single-hand classes in these instances: 6 pairs");
    let first = std::fs::read_to_string(a.join("first_recognition.csv")).unwrap();
    assert!(
        first.contains("SurfacingTop,Surfacing,"),
        "one thumb comes first in some SurfacingTop trials: {first}"
    );
    let html = out.join("r.html");
    ok(&["report", a.to_str().unwrap(), "--out", html.to_str().unwrap()]);
    let h = std::fs::read_to_string(&html).unwrap();
    assert!(h.starts_with("<!doctype html>") && h.contains("data:image/svg+xml;base64,"));
    assert!(h.contains("<th>class</th>"));
    // A figure with a script and an event handler is embedded as an image: neither reaches the
    // page's markup.
    let evil = out.join("evil");
    std::fs::create_dir_all(&evil).unwrap();
    std::fs::write(
        evil.join("figure.svg"),
        r#"<svg xmlns="http://www.w3.org/2000/svg" onload="alert(1)"><script>alert(2)</script></svg>"#,
    )
    .unwrap();
    let html = out.join("evil.html");
    ok(&["report", evil.to_str().unwrap(), "--out", html.to_str().unwrap()]);
    let h = std::fs::read_to_string(&html).unwrap();
    assert!(h.contains("data:image/svg+xml;base64,"), "the figure is in the page");
    assert!(!h.contains("alert(") && !h.contains("onload="), "the figure's script is in the markup");
}

#[test]
fn analysis_uses_a_predicted_column_when_given() {
    let out = tmp("predicted");
    let src = std::fs::read_to_string(data("landmarks/sparrow/landmarks.csv")).unwrap();
    let mut lines = src.lines();
    let mut csv = format!("{},predicted\n", lines.next().unwrap());
    // Every row predicted as Hold: only the 60 open palms are right.
    for l in lines {
        csv.push_str(&format!("{l},Hold\n"));
    }
    let f = out.join("inst.csv");
    std::fs::write(&f, csv).unwrap();
    ok(&[
        "analyze",
        "--instances",
        f.to_str().unwrap(),
        "--sample-efficiency",
        "10",
        "--draws",
        "1",
        "--out",
        out.join("a").to_str().unwrap(),
    ]);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("a/scores.json")).unwrap()).unwrap();
    assert_eq!(s["scores"]["known_accuracy"], 0.25, "60 of 240 known rows");
    assert_eq!(s["scores"]["unknown_accepted"], 1.0, "the horns were 'predicted' Hold");
}

/// Issue 23, item 8: a recorded run's section of the report reads at a glance — one lane per
/// label on a time axis in seconds, each in the palette's colour, the commands as lines across it;
/// the simulated vehicle's depth on its own chart drawn downward, no axis mixing metres and
/// angles.
#[test]
fn a_recorded_runs_report_draws_labels_on_a_time_axis_and_depth_downward() {
    let dir = tmp("report-run");
    let rec = dir.join("rec");
    let playlist = format!("playlist:{}", data("demo/session.txt"));
    ok(&["run", "--source", &playlist, "--vehicle", "sim", "--record", rec.to_str().unwrap()]);
    let html = dir.join("r.html");
    ok(&["report", rec.to_str().unwrap(), "--out", html.to_str().unwrap()]);
    let h = std::fs::read_to_string(&html).unwrap();
    let labels: std::collections::BTreeSet<String> = std::fs::read_to_string(rec.join("recognitions.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["label"].as_str().unwrap().to_string())
        .collect();
    assert!(labels.len() >= 4, "{labels:?}");
    for l in &labels {
        let at = h
            .find(&format!("<g class=\"lane\" data-name=\"{l}\">"))
            .unwrap_or_else(|| panic!("no lane for {l}"));
        let lane = &h[at..at + h[at..].find("</g>").unwrap()];
        assert!(
            lane.contains(&format!("fill=\"{}\"", diversign_core::palette::label_color(l))),
            "{l}: {lane:.300}"
        );
    }
    let cmds = std::fs::read_to_string(rec.join("commands.jsonl")).unwrap().lines().count();
    assert!(cmds >= 3, "{cmds}");
    let ev = &h[h.find("<g class=\"events\">").unwrap()..];
    assert_eq!(ev[..ev.find("</g>").unwrap()].matches("<line").count(), cmds, "one line per command");
    assert!(h.contains(">time (s)</text>") && !h.contains("label index"));
    assert!(h.contains(">depth (m, down)</text>") && h.contains(">heading (°)</text>"));
    assert!(!h.contains("m / rad"), "no axis mixes metres and radians");
}

/// Issue 34, item 1: the report reads a recording through the wire's types — one made before the
/// one schema (the frame named in `frame`, a config.json with fields missing) from the shore
/// (end.json says what the watcher did not hear), with a line that is no record at all.
#[test]
fn the_report_reads_an_older_shore_recording_through_the_wire_types() {
    let dir = tmp("report-wire");
    let rec = dir.join("rov");
    std::fs::create_dir_all(&rec).unwrap();
    std::fs::write(rec.join("config.json"), r#"{"source":"rtp://0.0.0.0:5600","condition":"formed","vehicle":"mavlink:udpout:127.0.0.1:14550","backend":"litert","old_field":3}"#).unwrap();
    let mut recs = String::new();
    for (i, l) in ["NONE", "Hold", "Hold", "Hold", "Diving", "Diving", "Diving", "NONE"].iter().enumerate() {
        let hands = if *l == "NONE" { "[]" } else { r#"[{"box":[1,2,30,40]}]"# };
        recs += &format!(
            "{{\"t\":{},\"frame\":\"{i:04}.jpg\",\"label\":\"{l}\",\"hands\":{hands}}}\n",
            0.5 + i as f64 / 10.0
        );
    }
    recs += "{not a record}\n";
    std::fs::write(rec.join("recognitions.jsonl"), recs).unwrap();
    std::fs::write(
        rec.join("commands.jsonl"),
        concat!(
            "{\"t\":0.8,\"command\":\"hold\",\"session\":null}\n",
            "{\"t\":1.1,\"command\":\"descend\",\"session\":null,\"sent\":false}\n",
            "{\"t\":1.2,\"command\":\"hold\",\"session\":null,\"safety\":\"stopped by SIGINT\",\"sent\":false,\"delivery\":\"withheld\"}\n",
        ),
    )
    .unwrap();
    std::fs::write(
        rec.join("end.json"),
        r#"{"t":1.2,"reason":"SIGINT","frames":14,"setpoint":{"surge":0.0,"sway":0.0,"heave":0.0,"yaw":0.0},"commands":3,"heard_by_watch":{"frames":8,"first_frame":5,"missing":6}}"#,
    )
    .unwrap();
    let html = dir.join("r.html");
    ok(&["report", rec.to_str().unwrap(), "--out", html.to_str().unwrap()]);
    let h = std::fs::read_to_string(&html).unwrap();
    assert!(
        h.contains("ran <code>rtp://0.0.0.0:5600</code> for 0.7 s (8 frames, litert backend, <i>formed</i> logic → mavlink:udpout:127.0.0.1:14550): 3 command(s) — hold, descend, hold; ended: SIGINT; recorded from the shore, partial: 6 of the run's 14 frames not heard (from frame 5)."),
        "{}",
        &h[h.find("ran <code>").map_or(0, |i| i)..].chars().take(400).collect::<String>()
    );
    assert!(h.contains("<tr><th>hands in view</th><td>75.00% (6/8)"), "6 of 8 frames with a hand");
    assert!(h.contains("<tr><th>unreadable lines</th><td>1</td></tr>"));
    assert!(
        h.contains("gesture control paused: logged, not sent") && h.contains("safety: stopped by SIGINT")
    );
}
