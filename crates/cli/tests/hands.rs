//! End-to-end tests of `diversign hands` and `diversign models` (needs `diversign models fetch`).
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;

use std::path::Path;

fn fixture(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../hands/tests/fixtures").join(p).display().to_string()
}

#[test]
fn hands_writes_the_reference_shape() {
    let dir = tmp("shape");
    let out = dir.join("h.jsonl");
    let a = fixture("sparrow/open_palm/0.jpg");
    let b = fixture("drone/right/f43ab3a4-c3ff-4178-a349-9b7d7a4d36d6_org.jpg");
    let o = run(&["hands", &a, &b, "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("backend: litert") || err.contains("backend: tract"),
        "auto says which backend: {err}"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["width"], 480);
    assert_eq!(lines[0]["height"], 360);
    let h = &lines[0]["hands"][0];
    assert_eq!(
        h["handedness"], "Left",
        "the subject's right hand, as MediaPipe names it on unmirrored images"
    );
    assert_eq!(h["landmarks"].as_array().unwrap().len(), 21);
    assert_eq!(h["world_landmarks"][20].as_array().unwrap().len(), 3);
    // The reference says wrist at (0.48539, 0.88015).
    let x = h["landmarks"][0][0].as_f64().unwrap();
    let y = h["landmarks"][0][1].as_f64().unwrap();
    assert!((x - 0.48539).abs() * 480.0 < 1.0 && (y - 0.88015).abs() * 360.0 < 1.0, "{x} {y}");
    // That drone photo holds one small pointing hand (about 65 px wide in 640 × 480) that
    // MediaPipe's graph misses; the small-hand search (on by default) finds it.
    let found = &lines[1]["hands"];
    assert_eq!(found.as_array().unwrap().len(), 1, "the small hand: {found}");
    let off = dir.join("off.jsonl");
    ok(&["hands", "--search", "off", &b, "--out", off.to_str().unwrap()]);
    let line: serde_json::Value =
        serde_json::from_str(std::fs::read_to_string(&off).unwrap().trim()).unwrap();
    assert_eq!(line["hands"].as_array().unwrap().len(), 0, "MediaPipe's graph finds no hand there");
}

#[test]
fn the_search_adds_hands_and_leaves_mediapipe_s_as_they_are() {
    // The perception fixtures' photos (84: drone, sparrow, stills): every hand MediaPipe's graph
    // (`--search off`) finds, the defaults give byte for byte; the search only adds hands the
    // whole frame lost.
    let dir = tmp("search-parity");
    let photos = fixture_photos();
    assert_eq!(photos.len(), 84);
    let read = |flags: &[&str], name: &str| {
        let out = dir.join(name);
        let mut a: Vec<&str> = vec!["hands"];
        a.extend(photos.iter().map(String::as_str));
        a.extend(flags);
        a.extend(["--out", out.to_str().unwrap()]);
        ok(&a);
        lines(&out)
    };
    let (on, off) = (read(&[], "on.jsonl"), read(&["--search", "off"], "off.jsonl"));
    assert_eq!((on.len(), off.len()), (84, 84));
    let count =
        |v: &[serde_json::Value]| -> usize { v.iter().map(|l| l["hands"].as_array().unwrap().len()).sum() };
    let (n_on, n_off) = (count(&on), count(&off));
    assert!(n_off >= 90, "MediaPipe's graph finds most hands at full size: {n_off}");
    assert!(n_on > n_off, "the search adds the small ones: {n_on} vs {n_off}");
    // The search adds no hand twice: none of its hands (those MediaPipe's graph does not give)
    // has a landmark box overlapping another hand's by more than half the smaller (what the
    // tracker's dedupe judges one hand; MediaPipe's graph itself gives one such pair here).
    let bounds = |h: &serde_json::Value| {
        let pts: Vec<(f64, f64)> = h["landmarks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
            .collect();
        let (xs, ys) = (pts.iter().map(|p| p.0), pts.iter().map(|p| p.1));
        [
            xs.clone().fold(1e9, f64::min),
            ys.clone().fold(1e9, f64::min),
            xs.fold(-1e9, f64::max),
            ys.fold(-1e9, f64::max),
        ]
    };
    let mut added = 0;
    for (l, m) in on.iter().zip(&off) {
        let (hs, theirs) = (l["hands"].as_array().unwrap(), m["hands"].as_array().unwrap());
        for (i, a) in hs.iter().enumerate().filter(|(_, h)| !theirs.contains(h)) {
            added += 1;
            for b in hs.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, b)| b) {
                let (a, b) = (bounds(a), bounds(b));
                let inter =
                    (a[2].min(b[2]) - a[0].max(b[0])).max(0.0) * (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
                let smaller = ((a[2] - a[0]) * (a[3] - a[1])).min((b[2] - b[0]) * (b[3] - b[1]));
                assert!(inter <= 0.5 * smaller, "{}: the search gave a hand twice", l["file"]);
            }
        }
    }
    assert_eq!(added, n_on - n_off, "every hand beyond MediaPipe's is the search's");
    for (a, b) in on.iter().zip(&off) {
        assert_eq!(a["file"], b["file"]);
        for h in b["hands"].as_array().unwrap() {
            assert!(
                a["hands"].as_array().unwrap().contains(h),
                "{}: MediaPipe's hand at {} is not in the defaults' output",
                b["file"],
                h["landmarks"][0]
            );
        }
    }
}

#[test]
fn video_mode_over_a_frame_folder() {
    let dir = tmp("video");
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    for i in 0..5 {
        std::fs::copy(
            fixture(&format!("landmarker_test_video/{i:04}.jpg")),
            frames.join(format!("{i:04}.jpg")),
        )
        .unwrap();
    }
    // A corrupt frame in the middle is a frame without hands, with a warning.
    std::fs::write(frames.join("0002.jpg"), b"\xff\xd8\xff broken").unwrap();
    let out = dir.join("v.jsonl");
    let o = run(&["hands", "--video", frames.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("warning: frame 2"));
    let lines: Vec<serde_json::Value> =
        std::fs::read_to_string(&out).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 5);
    assert_eq!(lines[3]["frame"], 3);
    assert_eq!(lines[3]["t"].as_f64(), Some(0.1), "frame 3 of a folder at the default 30 fps");
    let counts: Vec<usize> = lines.iter().map(|l| l["hands"].as_array().unwrap().len()).collect();
    assert_eq!(counts, [1, 1, 0, 1, 1]);
}

#[test]
fn damaged_jpegs_are_decoded_and_reported_trailing_bytes_are_not_damage() {
    let dir = tmp("damaged");
    let bytes = std::fs::read(fixture("sparrow/peace/0.jpg")).unwrap();
    let mut trailing = bytes.clone();
    trailing.extend_from_slice(b"\x00\x00 bytes a phone wrote after the end-of-image marker");
    let mut cut = bytes[..bytes.len() / 2].to_vec();
    cut.extend_from_slice(&[0xFF, 0xD9]);
    let mut hit = bytes.clone();
    let mid = hit.len() / 2;
    for (i, b) in hit[mid..mid + 2048].iter_mut().enumerate() {
        *b = (i * 37 % 251) as u8;
    }
    let files = [
        ("trailing.jpg", trailing),
        ("cut.jpg", cut),
        ("hit.jpg", hit),
        ("third.jpg", bytes[..bytes.len() / 3].to_vec()),
    ];
    let mut args = vec!["hands".to_string()];
    for (name, b) in &files {
        std::fs::write(dir.join(name), b).unwrap();
        args.push(dir.join(name).display().to_string());
    }
    let out = dir.join("h.jsonl");
    args.extend(["--out".into(), out.display().to_string()]);
    let o = run(&strs(&args));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let lines = lines(&out);
    assert!(lines[0].get("damaged").is_none(), "trailing bytes are no damage: {}", lines[0]);
    assert_eq!(lines[0]["hands"].as_array().unwrap().len(), 1);
    for (l, (name, _)) in lines.iter().zip(&files).skip(1) {
        let d = l["damaged"].as_str().unwrap_or_else(|| panic!("{name}: no `damaged` field"));
        assert!(d.contains("damaged JPEG"), "{name}: {d}");
        assert!(err.contains(&format!("{name}: damaged JPEG")), "{name}: warning on stderr: {err}");
    }
    assert!(!err.contains("trailing.jpg"), "{err}");
}

#[test]
fn bad_images_and_models_give_clear_errors() {
    let dir = tmp("bad");
    let out = dir.join("o.jsonl");
    let o = out.to_str().unwrap();
    let text = dir.join("text.png");
    std::fs::write(&text, "hello").unwrap();
    fail(&["hands", text.to_str().unwrap(), "--out", o], "text.png: cannot");
    fail(&["hands", "/nonexistent/x.jpg", "--out", o], "/nonexistent/x.jpg");
    let empty = dir.join("models");
    std::fs::create_dir_all(&empty).unwrap();
    fail(
        &["hands", &fixture("sparrow/peace/0.jpg"), "--models", empty.to_str().unwrap(), "--out", o],
        "diversign models fetch --dir",
    );
    fail(&["hands", &fixture("sparrow/peace/0.jpg"), "--model", "huge", "--out", o], "--model");
    fail(
        &["hands", &fixture("sparrow/peace/0.jpg"), "--threads", "0", "--out", o],
        "--threads 0: use at least 1",
    );
    fail(
        &["hands", &fixture("sparrow/peace/0.jpg"), "--redetect-every", "0", "--out", o],
        "--redetect-every 0: use 1",
    );
    let lm = root().join("data/landmarks/sparrow/landmarks.csv").display().to_string();
    fail(
        &["classify", "--refset", "/nonexistent/set.csv", "--landmarks", &lm, "--out", o],
        "/nonexistent/set.csv: no such file; make a set with `diversign enroll` (a diver's own) or `diversign refset build`",
    );
    fail(&["hands", &fixture("sparrow/peace/0.jpg"), "--max-hands", "0", "--out", o], "--max-hands");
    fail(&["hands", "--video", "/nonexistent/clip", "--out", o], "no such file or folder");
    if !cfg!(feature = "video") {
        fail(&["hands", "--video", "clip.mp4", "--out", o], "GStreamer");
    }
    fail(&["models", "verify", "--dir", empty.to_str().unwrap()], "diversign models fetch");
}

#[test]
fn a_corrupt_litert_library_is_reported_not_silently_replaced() {
    let dir = tmp("litert");
    let cache = dir.join("models");
    std::fs::create_dir_all(&cache).unwrap();
    let real = std::path::PathBuf::from(
        std::env::var("DIVERSIGN_MODELS")
            .unwrap_or_else(|_| format!("{}/.cache/diversign/models", std::env::var("HOME").unwrap())),
    );
    for e in std::fs::read_dir(&real).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "tflite") {
            std::fs::copy(&p, cache.join(p.file_name().unwrap())).unwrap();
        }
    }
    std::fs::write(cache.join("libLiteRt.so"), b"\x7fELF not really a library").unwrap();
    let out = dir.join("h.jsonl");
    // `auto` then takes the system's XNNPACK (the suite installs Debian's: scripts/setup-xnnpack),
    // and tract where there is none (a library named that does not exist).
    for (xnnpack, backend) in
        [(None, "backend: xnnpack"), (Some("/nonexistent/libXNNPACK.so"), "backend: tract")]
    {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_diversign"));
        c.args([
            "hands",
            &fixture("sparrow/peace/0.jpg"),
            "--force",
            "--models",
            cache.to_str().unwrap(),
            "--out",
        ])
        .arg(&out);
        if let Some(x) = xnnpack {
            c.env("DIVERSIGN_XNNPACK_LIBRARY", x);
        }
        let o = c.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        assert!(
            err.contains("LiteRT not used") && err.contains("libLiteRt.so") && err.contains(backend),
            "{err}"
        );
        let hands = std::fs::read_to_string(&out).unwrap();
        assert!(hands.contains("\"landmarks\""), "{hands}");
    }
    fail(&["models", "verify", "--dir", cache.to_str().unwrap()], "libLiteRt.so");
}

#[test]
fn models_verify_accepts_the_fetched_cache() {
    let o = run(&["models", "verify"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn int8_runs_on_litert_and_tract_says_it_runs_float() {
    let dir = tmp("int8");
    let img = fixture("sparrow/open_palm/0.jpg");
    let (a, b, c) = (dir.join("int8.jsonl"), dir.join("tract.jsonl"), dir.join("float.jsonl"));
    let o = run(&["hands", "--backend", "litert", "--precision", "int8", &img, "--out", a.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let read = |p: &Path| -> serde_json::Value {
        serde_json::from_str(std::fs::read_to_string(p).unwrap().lines().next().unwrap()).unwrap()
    };
    ok(&["hands", "--backend", "litert", &img, "--out", c.to_str().unwrap()]);
    let (q, f) = (read(&a), read(&c));
    // The same hand, within a few pixels (the int8 models' figures: docs/performance.md), and not
    // the float models' exact output.
    let (qx, fx) = (
        q["hands"][0]["landmarks"][8][0].as_f64().unwrap(),
        f["hands"][0]["landmarks"][8][0].as_f64().unwrap(),
    );
    assert!((qx - fx).abs() * 480.0 < 10.0 && qx != fx, "{qx} {fx}");
    // tract has no int8 path: it says so and runs the float models, the same output as float.
    let o = run(&["hands", "--backend", "tract", "--precision", "int8", &img, "--out", b.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--precision int8 needs LiteRT: tract runs the float models"), "{err}");
    let t = read(&b)["hands"][0]["landmarks"][8][0].as_f64().unwrap();
    assert!((t - fx).abs() * 480.0 < 0.5, "{t} {fx}");
    fail(
        &["hands", "--precision", "int4", &img, "--out", b.to_str().unwrap()],
        "invalid value 'int4' for '--precision",
    );
}

/// The first frames of MediaPipe's thumbs-up clip show the person before the hand rises into
/// view: `hands` reports the person on the frame without a hand, not on the frame with one, and
/// `--person-every 0` turns it off.
#[test]
fn a_person_in_view_without_a_hand_is_reported() {
    let dir = tmp("person");
    let out = dir.join("h.jsonl");
    let (before, with) = (fixture("gesture_test_video/0020.jpg"), fixture("gesture_test_video/0030.jpg"));
    let o = run(&["hands", &before, &with, "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("(2 images, 1 with a diver in view but no hand found)"), "{err}");
    let l = lines(&out);
    assert_eq!(l.len(), 2);
    assert_eq!(l[0]["hands"].as_array().unwrap().len(), 0);
    let p = &l[0]["person"];
    assert!(p["score"].as_f64().unwrap() > 0.8, "{p}");
    // The whole body's circle: far larger than the 1280 × 720 frame (a close-up).
    assert!(p["body_px"].as_f64().unwrap() > 2000.0, "{p}");
    let c = p["center"].as_array().unwrap();
    assert!((0.3..0.6).contains(&c[0].as_f64().unwrap()), "the hips below the frame, mid-width: {p}");
    assert!(!l[1]["hands"].as_array().unwrap().is_empty());
    assert!(l[1].get("person").is_none(), "a frame with a hand has no person line: {}", l[1]);
    let off = dir.join("off.jsonl");
    let o = run(&["hands", &before, "--out", off.to_str().unwrap(), "--person-every", "0"]);
    assert!(o.status.success());
    assert!(lines(&off)[0].get("person").is_none());
    assert!(!String::from_utf8_lossy(&o.stderr).contains("diver in view"));
}
