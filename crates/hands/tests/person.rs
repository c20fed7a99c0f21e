//! The person detector against MediaPipe 0.10.14's own (its PoseDetectionCpu subgraph, run by
//! `scripts/dev/mp_person_reference.py`) on every photo and frame of the fixtures, on each backend
//! that can run it here. Needs the models: `diversign models fetch` (the README's test command
//! runs it).
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use diversign_hands::image::RgbImage;
use diversign_hands::pose::{PersonDetector, PersonSeen, MIN_SCORE, MODEL};
use diversign_hands::tracker::Options;
use diversign_hands::{load_backend, models, BackendKind, ModelKind, Precision};
use serde_json::Value;
use std::path::Path;

/// People MediaPipe scores at least this have their keypoints compared.
const SURE: f64 = 0.7;

fn compare(backend: BackendKind) {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let dir = models::default_dir();
    models::verify(&dir).unwrap_or_else(|e| panic!("{e}"));
    let mut det =
        PersonDetector::new(load_backend(&dir, MODEL, backend, 1, Precision::Float).unwrap()).unwrap();
    let text = std::fs::read_to_string(fixtures.join("person-reference.jsonl")).unwrap();
    let (mut images, mut counts_agree, mut people, mut sure) = (0, 0, 0, 0);
    let (mut errors, mut relative) = (Vec::new(), Vec::new());
    let mut score_diff = 0f32;
    for line in text.lines() {
        let r: Value = serde_json::from_str(line).unwrap();
        let img = diversign_media::image::open(&fixtures.join(r["file"].as_str().unwrap())).unwrap();
        let ours = det.detect(&img, MIN_SCORE).unwrap();
        let theirs = r["detections"].as_array().unwrap();
        images += 1;
        counts_agree += (ours.len() == theirs.len()) as usize;
        for (o, t) in ours.iter().zip(theirs) {
            people += 1;
            // Near the threshold the weighted suppression averages a different handful of anchors
            // for the smallest input difference (decoding, resampling): keypoints are compared
            // where MediaPipe is sure of the person.
            if t["score"].as_f64().unwrap() < SURE {
                continue;
            }
            sure += 1;
            let body = PersonSeen::new(o, img.width, img.height).body_px as f64;
            score_diff = score_diff.max((o.score - t["score"].as_f64().unwrap() as f32).abs());
            for (k, tk) in o.keypoints.iter().zip(t["keypoints"].as_array().unwrap()) {
                let dx = (k[0] as f64 - tk[0].as_f64().unwrap()) * img.width as f64;
                let dy = (k[1] as f64 - tk[1].as_f64().unwrap()) * img.height as f64;
                errors.push((dx * dx + dy * dy).sqrt());
                relative.push((dx * dx + dy * dy).sqrt() / body);
            }
        }
    }
    let q = |v: &mut Vec<f64>, q: f64| {
        v.sort_by(f64::total_cmp);
        v.get(((v.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(f64::NAN)
    };
    let (median, p95) = (q(&mut errors, 0.5), q(&mut errors, 0.95));
    let (rel95, rel_max) = (q(&mut relative, 0.95), q(&mut relative, 1.0));
    eprintln!(
        "{}: {images} images, person count agrees {counts_agree}, {people} people, {sure} scored ≥ {SURE}: keypoints median {median:.3} px, p95 {p95:.3} px; of the body's size p95 {rel95:.4}, max {rel_max:.4}; scores within {score_diff:.4}",
        det.backend_name()
    );
    assert_eq!(images, 184, "every fixture photo and frame has a reference line");
    assert!(people >= 130, "MediaPipe sees a person in 137 of them: {people}");
    assert!(counts_agree >= 182, "person counts agree on {counts_agree} of {images}");
    assert!(sure >= 80, "MediaPipe is sure of 86 people: {sure}");
    assert!(median <= 1.0 && p95 <= 4.0, "keypoints: median {median} px, p95 {p95} px");
    assert!(rel95 <= 0.005 && rel_max <= 0.01, "keypoints off by {rel95} (p95), {rel_max} (max) of the body");
    assert!(score_diff <= 0.02, "scores differ by up to {score_diff}");
}

#[test]
fn people_match_mediapipe_s_person_detector_litert() {
    compare(BackendKind::LiteRt);
}

#[test]
fn tract_cannot_run_the_person_model_and_the_tracker_says_so() {
    // tract has no DEPTH_TO_SPACE (the person model's upsampling): perception runs without the
    // person detector there, and says why.
    let dir = models::default_dir();
    let options = Options { person_every: 10, ..Options::default() };
    let t = diversign_hands::open(&dir, ModelKind::Full, BackendKind::Tract, options).unwrap();
    let note = t.person_note.clone().unwrap_or_default();
    assert!(note.contains("no person detection") && note.contains("DepthToSpace"), "{note:?}");
    let t = diversign_hands::open(&dir, ModelKind::Full, BackendKind::LiteRt, options).unwrap();
    assert_eq!(t.person_note, None);
}

/// A person seen before a break in the stream (a frame without an image resets tracking) is not
/// reported after it until the detector has looked again: a grey frame after the reset has no
/// person, although the detector's cadence (every 10 frames) would not have run it yet.
#[test]
fn a_reset_forgets_the_person_seen() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let dir = models::default_dir();
    let options = Options { person_every: 10, ..Options::default() };
    let mut t = diversign_hands::open(&dir, ModelKind::Full, BackendKind::LiteRt, options).unwrap();
    let person = diversign_media::image::open(&fixtures.join("gesture_test_video/0020.jpg")).unwrap();
    assert!(t.process(&person).unwrap().is_empty());
    assert!(t.person().is_some_and(|p| p.score > 0.8), "{:?}", t.person());
    let grey = RgbImage { width: person.width, height: person.height, data: vec![128; person.data.len()] };
    // Without a reset the sighting stands between the detector's runs…
    assert!(t.process(&grey).unwrap().is_empty());
    assert!(t.person().is_some(), "held until the detector runs again");
    // …after one it is gone, and the detector looks at once.
    t.reset();
    assert!(t.process(&grey).unwrap().is_empty());
    assert_eq!(t.person(), None);
    assert!(t.times.person_ran, "the detector ran on the first frame after the reset");
}
