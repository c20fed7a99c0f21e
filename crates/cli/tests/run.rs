//! End-to-end tests of `diversign run` on the bundled demo session (real photos as stills):
//! expected commands in order, the recording replays to the same commands, a truncated recording
//! still replays up to the cut, and a corrupt frame is a frame without hands plus a warning.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;
use std::path::Path;

#[test]
fn demo_session_runs_end_to_end_and_replays_exactly() {
    let dir = tmp("demo");
    let rec = dir.join("rec");
    let playlist = format!("playlist:{}", root().join("data/demo/session.txt").display());
    let o = run(&[
        "run",
        "--source",
        &playlist,
        "--vehicle",
        "sim",
        "--pin",
        "on",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let live = commands(&rec.join("commands.jsonl"));
    let names: Vec<&str> = live.iter().map(|c| c.1.as_str()).collect();
    assert_eq!(
        names,
        [
            "hold",
            "descend",
            "hold",
            "ascend",
            "hold",
            "left",
            "hold",
            "right",
            "hold",
            "track",
            "track_end",
            "hold"
        ]
    );
    // The recording replays to exactly the live commands.
    let rp = dir.join("replay");
    // The run used the default condition, `formed`; its config says so.
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rec.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["condition"], "formed");
    replay(&rec.join("recognitions.jsonl"), "formed", &rp);
    assert_eq!(commands(&rp.join("commands.jsonl")), live);
    // A recording cut in the middle of a line (a killed run) replays up to the cut, with a
    // warning naming the cut line; the file is replayed as it is, not trimmed first.
    let text = std::fs::read_to_string(rec.join("recognitions.jsonl")).unwrap();
    let cut_text = &text[..text.len() / 2];
    assert!(!cut_text.ends_with('\n'));
    let part = dir.join("cut.jsonl");
    std::fs::write(&part, cut_text).unwrap();
    let rp2 = dir.join("replay-cut");
    let o = run(&[
        "replay",
        "--log",
        part.to_str().unwrap(),
        "--condition",
        "formed",
        "--out",
        rp2.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let cut_line = cut_text.lines().count();
    assert!(err.contains(&format!("cut.jsonl:{cut_line}: the last line is cut short")), "{err}");
    let partial = commands(&rp2.join("commands.jsonl"));
    assert!(!partial.is_empty() && partial.len() < live.len());
    assert_eq!(&live[..partial.len()], &partial[..]);
    // A bad line anywhere else is corruption, not a cut.
    let mut lines: Vec<&str> = text.lines().collect();
    lines[3] = "{\"t\": 0.3, \"label\": \"Ho";
    let bad = dir.join("bad.jsonl");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    fail(
        &[
            "replay",
            "--log",
            bad.to_str().unwrap(),
            "--condition",
            "full",
            "--out",
            dir.join("rp3").to_str().unwrap(),
        ],
        "bad.jsonl:4: bad JSON",
    );
    // Config and states are recorded.
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rec.join("config.json")).unwrap()).unwrap();
    // `--pin on` with LiteRT on two or more CPUs: each model's worker is pinned apart from the graph.
    let cpus = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    if config["backend"] == "litert" && cpus >= 2 {
        let pinned = config["pinned"].as_str().unwrap_or_default();
        assert!(pinned.starts_with("graph thread on CPU") && pinned.contains("2 worker(s)"), "{config}");
    }
    assert_eq!(
        std::fs::read_to_string(rec.join("states.jsonl")).unwrap().lines().count(),
        text.lines().count()
    );
    // A second run does not overwrite a recording.
    fail(&["run", "--source", &playlist, "--record", rec.to_str().unwrap()], "already holds a recording");
}

#[test]
fn corrupt_frames_and_bad_sources() {
    let dir = tmp("bad");
    let good = root().join("crates/hands/tests/fixtures/sparrow/open_palm/0.jpg");
    std::fs::write(dir.join("broken.jpg"), b"\xff\xd8\xff\xe0 not really").unwrap();
    std::fs::write(
        dir.join("list.txt"),
        format!("{} 0.3\nbroken.jpg 0.2\n{} 0.3\n", good.display(), good.display()),
    )
    .unwrap();
    let log = dir.join("cmds.jsonl");
    let o = run(&[
        "run",
        "--source",
        &format!("playlist:{}", dir.join("list.txt").display()),
        "--vehicle",
        &format!("log:{}", log.display()),
        "--record",
        dir.join("rec").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("broken.jpg"), "warning names the frame");
    let labels: Vec<String> = std::fs::read_to_string(dir.join("rec/recognitions.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["label"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(labels.len(), 8);
    assert!(labels[3..5].iter().all(|l| l == "NONE"), "{labels:?}");
    assert_eq!(labels[0], "Hold");
    assert!(std::fs::read_to_string(&log).unwrap().contains("\"command\":\"hold\""));
    // Stills back to back: `--pin auto` (the default) leaves the threads to the scheduler.
    let config = std::fs::read_to_string(dir.join("rec/config.json")).unwrap();
    assert!(config.contains("\"pinned\": null"), "{config}");
    fail(
        &["run", "--source", good.to_str().unwrap(), "--pin", "sometimes"],
        "invalid value 'sometimes' for '--pin <PIN>'",
    );
    // A camera that is not there is an error naming the device (and the cameras there are);
    // without the `video` feature, streams are a clear "build with GStreamer" error.
    let camera = "no camera at /dev/video-nonexistent";
    let mut cases =
        vec![("/nonexistent/frames", "no such file or folder"), ("v4l2:///dev/video-nonexistent", camera)];
    if !cfg!(feature = "video") {
        cases.push(("rtp://0.0.0.0:5600", "GStreamer"));
    }
    for (src, needle) in cases {
        let o = run(&["run", "--source", src, "--record", dir.join("x").to_str().unwrap()]);
        assert!(
            !o.status.success() && String::from_utf8_lossy(&o.stderr).contains(needle),
            "{src}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    std::fs::write(dir.join("bad.txt"), "nothing.jpg 1\n").unwrap();
    let o = run(&["run", "--source", &format!("playlist:{}", dir.join("bad.txt").display())]);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("bad.txt:1:"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    if !cfg!(feature = "video") {
        for args in [["--annotate", "out.mp4"], ["--show", "autovideosink"]] {
            fail(&["run", "--source", good.to_str().unwrap(), args[0], args[1]], "--features video");
        }
    }
    fail(
        &["run", "--source", good.to_str().unwrap(), "--diver", "tallest"],
        "invalid value 'tallest' for '--diver",
    );
}

/// The progress line counts against what the run will process: `--max-frames 60` of the demo's
/// 235 frames says 50/60.
#[test]
fn progress_counts_against_max_frames() {
    let playlist = format!("playlist:{}", root().join("data/demo/session.txt").display());
    let o = run(&["run", "--source", &playlist, "--vehicle", "sim", "--max-frames", "60"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("  50/60 frames,"), "{err}");
    assert!(!err.contains("/235 frames"), "{err}");
}

/// A run over the thumbs-up clip's frames: the person is seen before the hand rises; the log says
/// so once, the recording carries the person on the frames without a hand (the detector's sight
/// held between its runs) and on none with a hand, and the hand's arrival ends it.
#[test]
fn a_run_says_when_a_diver_is_in_view_but_no_hand_is_found() {
    let rec = tmp("person-run");
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("../hands/tests/fixtures/gesture_test_video");
    let o = run(&[
        "run",
        "--source",
        source.to_str().unwrap(),
        "--vehicle",
        "sim",
        "--record",
        rec.join("r").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let said: Vec<&str> =
        err.lines().filter(|l| l.contains("a diver is in view but no hand is found")).collect();
    assert_eq!(said.len(), 1, "{err}");
    assert!(said[0].starts_with("perception: ") && said[0].contains(" at 0.00 s (body "), "{}", said[0]);
    let recs = lines(&rec.join("r/recognitions.jsonl"));
    assert_eq!(recs.len(), 40);
    let first_hand = recs.iter().position(|r| !r["hands"].as_array().unwrap().is_empty()).unwrap();
    assert!(first_hand >= 2, "the hand rises into view after a few frames: {first_hand}");
    for r in &recs[..first_hand] {
        assert!(r["person"]["score"].as_f64().unwrap() > 0.8, "{r}");
    }
    let with_hand = recs.iter().filter(|r| !r["hands"].as_array().unwrap().is_empty()).count();
    assert!(with_hand >= 30, "{with_hand}");
    for r in recs.iter().filter(|r| !r["hands"].as_array().unwrap().is_empty()) {
        assert!(r.get("person").is_none(), "{r}");
    }
}
