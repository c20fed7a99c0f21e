//! Conformance: our landmarks against MediaPipe 0.10.14's own outputs on real photos and video
//! frames (fixtures in `tests/fixtures/`, see `tests/fixtures/SOURCE.md`). Needs the models:
//! `diversign models fetch` (the README's test command runs it).
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use diversign_hands::tracker::Options;
use diversign_hands::{models, BackendKind, ModelKind};
use serde_json::Value;
use std::path::{Path, PathBuf};

mod parity;
use parity::{compare, Stats};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// Runs one fixture set (image mode or video mode) and compares with its reference.
fn run_set(name: &str, static_mode: bool, backend: BackendKind) -> Stats {
    let dir = fixtures().join(name);
    let mdir = models::default_dir();
    models::verify(&mdir).unwrap_or_else(|e| panic!("{e}"));
    let opts = Options { static_image_mode: static_mode, ..Options::default() };
    let mut t = diversign_hands::open(&mdir, ModelKind::Full, backend, opts).unwrap();
    let text = std::fs::read_to_string(dir.join("reference.jsonl")).unwrap();
    let mut s = Stats::default();
    for line in text.lines() {
        let r: Value = serde_json::from_str(line).unwrap();
        let img = diversign_media::image::open(&dir.join(r["file"].as_str().unwrap())).unwrap();
        let (w, h) = (img.width as f64, img.height as f64);
        assert_eq!(
            (img.width as u64, img.height as u64),
            (r["width"].as_u64().unwrap(), r["height"].as_u64().unwrap())
        );
        let ours: Vec<parity::OurHand> = t
            .process(&img)
            .unwrap()
            .iter()
            .map(|o| {
                (o.handedness.to_string(), o.landmarks.iter().map(|p| [p[0] as f64, p[1] as f64]).collect())
            })
            .collect();
        s.add(compare(w, h, &ours, r["hands"].as_array().unwrap()));
    }
    eprintln!("{} [{}]", s.report(name), t.backend_name());
    s
}

#[test]
fn landmarks_match_mediapipe_on_real_photos_and_video_tract() {
    conformance(BackendKind::Tract);
}

#[test]
fn landmarks_match_mediapipe_on_real_photos_and_video_litert() {
    conformance(BackendKind::LiteRt);
}

fn conformance(backend: BackendKind) {
    let sets = [
        ("sparrow", true),
        ("drone", true),
        ("stills", true),
        ("landmarker_test_video", false),
        ("gesture_test_video", false),
    ];
    let mut all = Stats::default();
    for (name, static_mode) in sets {
        let s = run_set(name, static_mode, backend);
        // Per-set regression bounds (measured values plus margin; see docs/performance.md).
        s.check(name);
        all.add(s);
    }
    eprintln!("{}", all.report("all"));
    all.check_pooled();
}

#[test]
fn video_mode_tracks_without_redetecting_every_frame() {
    let mdir = models::default_dir();
    models::verify(&mdir).unwrap_or_else(|e| panic!("{e}"));
    let opts = Options { max_hands: 1, ..Options::default() };
    let mut t = diversign_hands::open(&mdir, ModelKind::Full, BackendKind::Tract, opts).unwrap();
    let dir = fixtures().join("landmarker_test_video");
    let mut palm_runs = 0;
    for i in 0..30 {
        let img = diversign_media::image::open(&dir.join(format!("{i:04}.jpg"))).unwrap();
        let hands = t.process(&img).unwrap();
        assert_eq!(hands.len(), 1, "frame {i}");
        palm_runs += t.times.palm_ran as usize;
    }
    assert_eq!(palm_runs, 1, "with one hand tracked and max_hands 1, palm detection runs once");
}

#[test]
fn redetection_cadence_bounds_palm_runs_and_keeps_the_hand() {
    let mdir = models::default_dir();
    models::verify(&mdir).unwrap_or_else(|e| panic!("{e}"));
    let opts = Options { max_hands: 2, redetect_every: 5, ..Options::default() };
    let mut t = diversign_hands::open(&mdir, ModelKind::Full, BackendKind::Auto, opts).unwrap();
    let dir = fixtures().join("landmarker_test_video");
    let mut runs = Vec::new();
    for i in 0..30 {
        if i == 12 {
            t.request_detection();
        }
        let img = diversign_media::image::open(&dir.join(format!("{i:04}.jpg"))).unwrap();
        assert_eq!(t.process(&img).unwrap().len(), 1, "frame {i}");
        if t.times.palm_ran {
            runs.push(i);
        }
    }
    // Frame 0 (nothing tracked), then every 5th frame, plus the requested frame 12.
    assert_eq!(runs, [0, 5, 10, 12, 17, 22, 27]);
}
