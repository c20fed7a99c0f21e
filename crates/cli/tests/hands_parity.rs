//! Parity of the `diversign hands` binary (not only the library) with MediaPipe 0.10.14's own
//! outputs: many images in one call must each be processed on their own (image mode: no tracking
//! state carried from one image to the next), and `--video` over a folder of frames must track
//! like MediaPipe's video mode. Tolerances: `crates/hands/tests/parity/mod.rs`, shared with the
//! library's conformance test. Needs `diversign models fetch`.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;

#[path = "../../hands/tests/parity/mod.rs"]
mod parity;

use parity::{compare, Stats};
use serde_json::Value;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    root().join("crates/hands/tests/fixtures")
}

/// The models a run uses, and the MediaPipe reference made with the same ones.
#[derive(Clone, Copy)]
enum Model {
    /// `--model full` (the default): MediaPipe's model_complexity 1, the shared references.
    Full,
    /// `--model lite`: model_complexity 0, references made by scripts/dev/make_lite_reference.py.
    Lite,
}

impl Model {
    fn reference_file(self) -> &'static str {
        match self {
            Model::Full => "reference.jsonl",
            Model::Lite => "reference-lite.jsonl",
        }
    }
    fn name(self) -> &'static str {
        match self {
            Model::Full => "full",
            Model::Lite => "lite",
        }
    }

    /// Holds one fixture set to its bounds: the full models with handedness on every matched
    /// hand; the lite ones to the landmark bounds (one lite frame's handedness differs:
    /// landmarker_test_video 0024.jpg, which MediaPipe lite calls Right at 0.502 and ours Left at
    /// 0.544), and the three stills only pooled (their p95 is one image's landmarks: 3.33 px).
    fn check(self, s: &Stats, set: &str) {
        match self {
            Model::Full => s.check(set),
            Model::Lite if set == "stills" => {}
            Model::Lite => s.check_landmarks(set),
        }
    }
}

fn reference(set: &str, model: Model) -> Vec<Value> {
    let text = std::fs::read_to_string(fixtures().join(set).join(model.reference_file())).unwrap();
    text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn ours(line: &Value) -> Vec<parity::OurHand> {
    line["hands"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| (h["handedness"].as_str().unwrap().to_string(), parity::landmarks(h)))
        .collect()
}

/// Many images in one call: each must match MediaPipe's image-mode output for that image.
fn images_in_one_call(model: Model, precision: &str) -> Stats {
    let sets = ["sparrow", "drone", "stills"];
    let mut files = Vec::new();
    let mut refs: HashMap<String, (String, Value)> = HashMap::new();
    for set in sets {
        for r in reference(set, model) {
            let f = fixtures().join(set).join(r["file"].as_str().unwrap()).display().to_string();
            refs.insert(f.clone(), (set.to_string(), r));
            files.push(f);
        }
    }
    let out = tmp(&format!("images-{}-{precision}", model.name())).join("h.jsonl");
    // MediaPipe's graph exactly: the small-hand search (on by default) finds hands MediaPipe
    // misses, which a parity test cannot compare.
    let mut args =
        vec!["hands".to_string(), "--search".into(), "off".into(), "--model".into(), model.name().into()];
    args.extend(["--precision".into(), precision.into()]);
    args.extend(files.iter().cloned());
    args.extend(["--out".into(), out.display().to_string()]);
    ok(&strs(&args));
    let mut per: HashMap<String, Stats> = HashMap::new();
    let lines = lines(&out);
    assert_eq!(lines.len(), files.len(), "one line per image, in order");
    for (l, f) in lines.iter().zip(&files) {
        assert_eq!(l["file"].as_str(), Some(f.as_str()));
        let (set, r) = &refs[f];
        let (w, h) = (r["width"].as_f64().unwrap(), r["height"].as_f64().unwrap());
        assert_eq!((l["width"].as_f64(), l["height"].as_f64()), (Some(w), Some(h)), "{f}");
        assert!(l["hands"].as_array().unwrap().len() <= 2, "{f}: at most max_hands (2) hands");
        per.entry(set.clone()).or_default().add(compare(w, h, &ours(l), r["hands"].as_array().unwrap()));
    }
    let mut all = Stats::default();
    for set in sets {
        let s = per.remove(set).unwrap();
        eprintln!("{}", s.report(&format!("{set}, {precision}")));
        if precision == "float" {
            model.check(&s, set);
        }
        all.add(s);
    }
    eprintln!("{}", all.report("all images, one call"));
    all
}

/// `--video` over each frame folder: MediaPipe's video-mode output frame by frame.
fn video_folders(model: Model, precision: &str) -> Stats {
    let mut all = Stats::default();
    for set in ["landmarker_test_video", "gesture_test_video"] {
        let refs = reference(set, model);
        let out = tmp(&format!("{set}-{}-{precision}", model.name())).join("v.jsonl");
        let dir = fixtures().join(set);
        let o = run(&[
            "hands",
            "--search",
            "off",
            "--model",
            model.name(),
            "--precision",
            precision,
            "--video",
            dir.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let lines = lines(&out);
        assert_eq!(lines.len(), refs.len(), "{set}: one line per frame");
        let mut s = Stats::default();
        for (l, r) in lines.iter().zip(&refs) {
            let name =
                Path::new(l["file"].as_str().unwrap()).file_name().unwrap().to_string_lossy().into_owned();
            assert_eq!(Some(name.as_str()), r["file"].as_str(), "{set}: frames in name order");
            let (w, h) = (r["width"].as_f64().unwrap(), r["height"].as_f64().unwrap());
            s.add(compare(w, h, &ours(l), r["hands"].as_array().unwrap()));
        }
        eprintln!("{}", s.report(&format!("{set}, {precision}")));
        if precision == "float" {
            model.check(&s, set);
        }
        all.add(s);
    }
    all
}

#[test]
fn the_binary_matches_mediapipe_on_many_images_and_on_video() {
    // Pooled as the library's conformance test pools the same fixtures.
    let mut all = images_in_one_call(Model::Full, "float");
    all.add(video_folders(Model::Full, "float"));
    eprintln!("{}", all.report("all"));
    all.check_pooled();
}

/// The lite models (issue 22: what a Raspberry Pi user may choose) against MediaPipe's own lite
/// outputs on the same files, with the same bounds as the full models: pooled, and per set but for
/// the three stills.
#[test]
fn the_lite_models_match_mediapipe_lite_on_the_same_files() {
    let mut all = images_in_one_call(Model::Lite, "float");
    all.add(video_folders(Model::Lite, "float"));
    eprintln!("{}", all.report("all, lite"));
    all.check_pooled();
}

/// `--precision int8` (the models diversign derives, calibrated on photos that are not these
/// fixtures) against MediaPipe's float outputs. They do not hold the float bounds (issue 22); the
/// figures in docs/performance.md, "8-bit models", are held here with a margin, so that a change
/// that makes them worse fails: (model, hand-count agreement at least, mean px at most, p95 px at
/// most), pooled over the same 184 images and frames.
#[test]
fn the_int8_models_against_mediapipe() {
    for (model, count, mean, p95) in [(Model::Full, 0.93, 4.5, 12.0), (Model::Lite, 0.93, 3.5, 8.0)] {
        let mut all = images_in_one_call(model, "int8");
        all.add(video_folders(model, "int8"));
        let report = all.report(&format!("all, {}, int8", model.name()));
        eprintln!("{report}");
        assert_eq!(all.images, 184, "{report}");
        assert!(all.count_agree as f64 >= count * all.images as f64, "{report}");
        assert!(all.mean() <= mean && all.quantile(0.95) <= p95, "{report}");
        // Not the float models under another name.
        assert!(all.mean() > 1.0, "{report}");
    }
}

#[test]
fn an_existing_output_is_kept_unless_forced() {
    let dir = tmp("keep");
    let out = dir.join("mine.jsonl");
    std::fs::write(&out, "my own notes\n").unwrap();
    let img = fixtures().join("sparrow/open_palm/0.jpg");
    fail(&["hands", img.to_str().unwrap(), "--out", out.to_str().unwrap()], "already exists; add --force");
    // A failing run leaves it as it was, even with --force.
    fail(
        &["hands", img.to_str().unwrap(), "/nonexistent.jpg", "--out", out.to_str().unwrap(), "--force"],
        "/nonexistent.jpg",
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "my own notes\n");
    ok(&["hands", img.to_str().unwrap(), "--out", out.to_str().unwrap(), "--force"]);
    assert!(std::fs::read_to_string(&out).unwrap().starts_with("{\"file\""));
}
