//! `diversign bench` as an installed binary meets it (issue 21, item 1): its inputs come from
//! arguments or from `$DIVERSIGN_BENCH_DATA` (the BlueOS image's /opt/diversign/bench), and a
//! folder that is not there, or a missing input, is named.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;

/// A DIVERSIGN_BENCH_DATA folder laid out as the BlueOS image's: a few real frames and photos.
fn bench_data(dir: &std::path::Path) {
    let fx = root().join("crates/hands/tests/fixtures");
    std::fs::create_dir_all(dir.join("frames")).unwrap();
    std::fs::create_dir_all(dir.join("photos")).unwrap();
    for i in 0..5 {
        let f = format!("{i:04}.jpg");
        std::fs::copy(fx.join("landmarker_test_video").join(&f), dir.join("frames").join(&f)).unwrap();
    }
    std::fs::copy(fx.join("sparrow/thumbs_up/0.jpg"), dir.join("photos/a.jpg")).unwrap();
    std::fs::copy(fx.join("sparrow/open_palm/0.jpg"), dir.join("photos/b.jpg")).unwrap();
    std::fs::copy(root().join("data/demo/hand-free.jpg"), dir.join("empty.jpg")).unwrap();
}

#[test]
fn bench_hands_runs_on_a_bench_data_folder_and_names_what_is_missing() {
    let dir = tmp("bench");
    let data = dir.join("data");
    bench_data(&data);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_diversign"))
        .args(["bench", "hands", "--rounds", "1"])
        .env("DIVERSIGN_BENCH_DATA", &data)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}{out}", String::from_utf8_lossy(&o.stderr));
    // The per-scenario table: the inputs are the folder's (5 frames, 2 photos), each timed.
    for (scenario, frames) in [
        ("tracking one hand", "5 × 1"),
        ("image mode, hand present", "2 × 1"),
        ("no hand in view", "40 × 1"),
        ("max_hands 2", "5 × 1"),
    ] {
        let row =
            out.lines().find(|l| l.starts_with(&format!("| {scenario}"))).unwrap_or_else(|| panic!("{out}"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        assert_eq!(cells[2], frames, "{row}");
        let ms: f64 = cells[4].parse().unwrap_or_else(|_| panic!("{row}"));
        assert!(ms > 0.0, "{row}");
    }
    assert!(out.contains("MediaPipe not timed"), "{out}");
    // The Raspberry Pi 4 figures are said to be an estimate, with their method, and add up: a
    // frame with palm detection costs what its two models cost.
    assert!(out.contains("ESTIMATE for a Raspberry Pi 4 (not measured"), "{out}");
    assert!(out.contains("| LiteRT int8 ms (estimate) |"), "{out}");
    let mmac = |model: &str| -> f64 {
        let row =
            out.lines().find(|l| l.starts_with(&format!("| {model} |"))).unwrap_or_else(|| panic!("{out}"));
        row.split('|').nth(2).unwrap().trim().parse().unwrap()
    };
    let (palm, landmarks) = (mmac("palm detection"), mmac("hand landmarks"));
    assert!(palm > 100.0 && landmarks > 100.0, "{out}");
    assert!((mmac("a frame with palm detection") - palm - landmarks).abs() <= 1.0, "{out}");
    assert!(out.contains("This machine, same count, this run: palm model"), "{out}");
    // A folder that is not there, and a missing input given by flag, are named.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_diversign"))
        .args(["bench", "hands", "--rounds", "1"])
        .env("DIVERSIGN_BENCH_DATA", dir.join("nope"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("DIVERSIGN_BENCH_DATA=") && err.contains("nope: no such folder"), "{err}");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_diversign"))
        .args(["bench", "hands", "--rounds", "1", "--empty"])
        .arg(dir.join("gone.jpg"))
        .env("DIVERSIGN_BENCH_DATA", &data)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("gone.jpg: no such file (the frame with no hand, --empty)"), "{err}");
}
