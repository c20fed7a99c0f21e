//! Conformance: our landmarks against MediaPipe 0.10.14's own outputs on real photos and video
//! frames (fixtures in `tests/fixtures/`, see `tests/fixtures/SOURCE.md`). Needs the models:
//! `diversign models fetch` (the README's test command runs it).

use diversign_hands::tracker::Options;
use diversign_hands::{image::RgbImage, models, BackendKind, ModelKind};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The targets, in one place: image pixels, and the share of images whose hand count agrees.
const MEAN_PX: f64 = 1.0;
const P95_PX: f64 = 3.0;
const COUNT_AGREEMENT: f64 = 0.99;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

#[derive(Default, Debug)]
struct Stats {
    images: usize,
    count_agree: usize,
    hands_matched: usize,
    handedness_agree: usize,
    errors: Vec<f64>,
}

impl Stats {
    fn mean(&self) -> f64 {
        self.errors.iter().sum::<f64>() / self.errors.len().max(1) as f64
    }
    fn quantile(&self, q: f64) -> f64 {
        let mut e = self.errors.clone();
        e.sort_by(f64::total_cmp);
        e.get(((e.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(0.0)
    }
    fn add(&mut self, o: Stats) {
        self.images += o.images;
        self.count_agree += o.count_agree;
        self.hands_matched += o.hands_matched;
        self.handedness_agree += o.handedness_agree;
        self.errors.extend(o.errors);
    }
    fn report(&self, name: &str) -> String {
        format!(
            "{name}: {} images, hand count agrees {}/{}, handedness {}/{}, {} landmarks: mean {:.3} px, median {:.3}, p95 {:.3}, max {:.3}",
            self.images,
            self.count_agree,
            self.images,
            self.handedness_agree,
            self.hands_matched,
            self.errors.len(),
            self.mean(),
            self.quantile(0.5),
            self.quantile(0.95),
            self.quantile(1.0)
        )
    }
}

fn landmarks(h: &Value) -> Vec<[f64; 2]> {
    h["landmarks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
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
        let img = RgbImage::open(&dir.join(r["file"].as_str().unwrap())).unwrap();
        let (w, h) = (img.width as f64, img.height as f64);
        assert_eq!(
            (img.width as u64, img.height as u64),
            (r["width"].as_u64().unwrap(), r["height"].as_u64().unwrap())
        );
        let ours = t.process(&img).unwrap();
        let refs = r["hands"].as_array().unwrap();
        s.images += 1;
        s.count_agree += (ours.len() == refs.len()) as usize;
        let mut used = vec![false; refs.len()];
        for o in &ours {
            let err = |rh: &Value| -> f64 {
                landmarks(rh)
                    .iter()
                    .zip(&o.landmarks)
                    .map(|(a, b)| ((a[0] - b[0] as f64) * w).hypot((a[1] - b[1] as f64) * h))
                    .sum::<f64>()
                    / 21.0
            };
            let best = (0..refs.len())
                .filter(|&j| !used[j])
                .min_by(|&a, &b| err(&refs[a]).total_cmp(&err(&refs[b])));
            if let Some(j) = best {
                used[j] = true;
                s.hands_matched += 1;
                s.handedness_agree += (refs[j]["handedness"].as_str() == Some(o.handedness)) as usize;
                for (a, b) in landmarks(&refs[j]).iter().zip(&o.landmarks) {
                    s.errors.push(((a[0] - b[0] as f64) * w).hypot((a[1] - b[1] as f64) * h));
                }
            }
        }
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
        assert!(s.hands_matched > 0, "{name}: no hands");
        assert_eq!(s.handedness_agree, s.hands_matched, "{name}: handedness differs");
        // Per-set regression bounds (measured values plus margin; see the README table).
        let (mean, p95) = match name {
            // A fast-turning thumbs-up at 1280×720 in tracking mode: tiny numeric differences are
            // amplified through the landmarks → ROI feedback (our ROIs track MediaPipe's within a
            // few hundredths of a radian).
            "gesture_test_video" => (4.0, 15.0),
            _ => (MEAN_PX, P95_PX),
        };
        assert!(s.mean() <= mean && s.quantile(0.95) <= p95, "{}", s.report(name));
        all.add(s);
    }
    eprintln!("{}", all.report("all"));
    assert!(all.mean() <= MEAN_PX, "{}", all.report("all"));
    assert!(all.quantile(0.95) <= P95_PX, "{}", all.report("all"));
    assert!(all.count_agree as f64 >= COUNT_AGREEMENT * all.images as f64, "{}", all.report("all"));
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
        let img = RgbImage::open(&dir.join(format!("{i:04}.jpg"))).unwrap();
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
        let img = RgbImage::open(&dir.join(format!("{i:04}.jpg"))).unwrap();
        assert_eq!(t.process(&img).unwrap().len(), 1, "frame {i}");
        if t.times.palm_ran {
            runs.push(i);
        }
    }
    // Frame 0 (nothing tracked), then every 5th frame, plus the requested frame 12.
    assert_eq!(runs, [0, 5, 10, 12, 17, 22, 27]);
}
