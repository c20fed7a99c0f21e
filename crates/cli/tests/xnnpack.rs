//! `--backend xnnpack` through the binary: the system's XNNPACK (Debian's libxnnpack0, installed
//! by `scripts/setup-xnnpack`) against LiteRT on the repository's fixtures — the same hands, the
//! same landmarks to within 0.001 px (the issue asked 0.05; measured 0.00002) — and what a user is told when the library is missing or is
//! not one diversign supports. Needs `diversign models fetch`.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

fn fixtures() -> PathBuf {
    root().join("crates/hands/tests/fixtures")
}

/// `hands` with `backend` and `extra` on `inputs`: stderr, and the output lines.
fn hands(name: &str, backend: &str, extra: &[&str], inputs: &[String]) -> (String, Vec<Value>) {
    let out = tmp(name).join("h.jsonl");
    let mut args = vec!["hands".to_string(), "--backend".into(), backend.into()];
    args.extend(extra.iter().map(|s| s.to_string()));
    args.extend(inputs.iter().cloned());
    args.extend(["--out".into(), out.display().to_string()]);
    let o = run(&strs(&args));
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{args:?}: {err}");
    (err, lines(&out))
}

/// Per line pair: the same file and number of hands; the mean landmark distance (pixels) of each
/// hand to the same hand of the other run. Returns (hands compared, mean, max).
fn agree(a: &[Value], b: &[Value]) -> (usize, f64, f64) {
    let d = distances(a, b);
    (d.len(), d.iter().sum::<f64>() / d.len().max(1) as f64, d.iter().copied().fold(0.0, f64::max))
}

/// The mean landmark distance (pixels) of each hand of `a` to the nearest hand of the same line
/// of `b`, lines of the same file with as many hands.
fn distances(a: &[Value], b: &[Value]) -> Vec<f64> {
    assert_eq!(a.len(), b.len());
    let mut out = Vec::new();
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x["file"], y["file"]);
        let (hx, hy) = (x["hands"].as_array().unwrap(), y["hands"].as_array().unwrap());
        assert_eq!(hx.len(), hy.len(), "{}: hand counts", x["file"]);
        let (w, h) = (x["width"].as_f64().unwrap(), x["height"].as_f64().unwrap());
        let pts = |hand: &Value| -> Vec<(f64, f64)> {
            hand["landmarks"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| (p[0].as_f64().unwrap() * w, p[1].as_f64().unwrap() * h))
                .collect()
        };
        for p in hx {
            let d = hy
                .iter()
                .map(|q| {
                    let (a, b) = (pts(p), pts(q));
                    a.iter()
                        .zip(&b)
                        .map(|(u, v)| ((u.0 - v.0).powi(2) + (u.1 - v.1).powi(2)).sqrt())
                        .sum::<f64>()
                        / 21.0
                })
                .fold(f64::MAX, f64::min);
            out.push(d);
        }
    }
    out
}

#[test]
fn xnnpack_gives_litert_s_hands_on_the_fixtures() {
    // Image mode, MediaPipe's graph (no small-hand search): 84 photos (83 JPEG, one PNG).
    let files = fixture_photos();
    assert_eq!(files.len(), 84, "the perception fixtures' photos");
    let (err, x) = hands("x-images", "xnnpack", &["--search", "off"], &files);
    assert!(err.contains("backend: xnnpack"), "{err}");
    let (_, l) = hands("l-images", "litert", &["--search", "off"], &files);
    let (n, mean, max) = agree(&x, &l);
    eprintln!("images: {n} hands, mean {mean:.5} px, max {max:.5} px");
    assert!(n >= 90, "{n} hands compared");
    assert!(mean <= 0.001 && max <= 0.01, "mean {mean} px, max {max} px");
    // Tracking over the two clips' frames. Each frame's models agree as closely as above (the
    // same frames in image mode: next), but a tracked frame's crop comes from the last frame's
    // landmarks, so a difference of 1e-8 in a crop's position is fed back and grows — most on an
    // ill-defined hand (the second, half-visible hand of gesture_test_video's last frames drifts
    // 8-10 px apart, and both runs are 90-125 px from MediaPipe's there): the same hands on every
    // frame, the first found alike, the typical frame a few tenths of a pixel apart.
    for set in ["landmarker_test_video", "gesture_test_video"] {
        let dir = vec![fixtures().join(set).display().to_string()];
        let (_, x) = hands(&format!("x-{set}"), "xnnpack", &["--search", "off", "--video"], &dir);
        let (_, l) = hands(&format!("l-{set}"), "litert", &["--search", "off", "--video"], &dir);
        let mut d = distances(&x, &l);
        assert!(d.len() >= 40, "{set}: {} hands", d.len());
        let first = d[0];
        d.sort_by(f64::total_cmp);
        let median = d[d.len() / 2];
        eprintln!("{set}, tracked: {} hands, first {first:.5} px, median {median:.5} px", d.len());
        assert!(first <= 0.001 && median <= 0.5, "{set}: first {first} px, median {median} px");
        let frames: Vec<String> = x.iter().map(|v| v["file"].as_str().unwrap().to_string()).collect();
        let (_, xi) = hands(&format!("xi-{set}"), "xnnpack", &["--search", "off"], &frames);
        let (_, li) = hands(&format!("li-{set}"), "litert", &["--search", "off"], &frames);
        let (n, mean, max) = agree(&xi, &li);
        eprintln!("{set}, frame by frame: {n} hands, mean {mean:.5} px, max {max:.5} px");
        assert!(n >= 30 && mean <= 0.001 && max <= 0.01, "{set}: {n} hands, mean {mean}, max {max}");
    }
    // The defaults (the small-hand search on) on a few photos.
    let few: Vec<String> = files.iter().step_by(12).cloned().collect();
    let (_, x) = hands("x-search", "xnnpack", &[], &few);
    let (_, l) = hands("l-search", "litert", &[], &few);
    let (n, mean, max) = agree(&x, &l);
    assert!(n >= 5 && mean <= 0.001 && max <= 0.01, "search on: {n} hands, mean {mean}, max {max}");
}

#[test]
fn a_missing_or_foreign_xnnpack_library_is_named_with_what_to_install() {
    let photo = fixtures().join("stills/gesture_hand_thumb_up.jpg").display().to_string();
    let out = tmp("bad").join("h.jsonl");
    let try_with = |lib: &str| {
        let o = Command::new(env!("CARGO_BIN_EXE_diversign"))
            .env("DIVERSIGN_XNNPACK_LIBRARY", lib)
            .args(["hands", "--backend", "xnnpack", &photo, "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(!o.status.success(), "{lib}: expected a failure");
        let e = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!e.contains("panicked"), "{e}");
        e
    };
    let e = try_with("/nonexistent/libXNNPACK.so.0");
    assert!(e.contains("/nonexistent/libXNNPACK.so.0") && e.contains("apt-get install libxnnpack0"), "{e}");
    // A shared object that is not XNNPACK (the C maths library) is refused by name.
    let e = try_with("libm.so.6");
    assert!(e.contains("libm.so.6") && e.contains("not a supported libXNNPACK"), "{e}");
    assert!(!out.exists(), "nothing written on a refusal");
}
