//! Fuzz: the reference-set, landmark-CSV and hands-JSONL parsers on thousands of mutants of real
//! fixtures; none may panic (a refusal is an error naming the file and line).
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

#[path = "../../core/tests/mutate/mod.rs"]
mod mutate;

use diversign_recognize::landmarks::{parse_csv, parse_jsonl};
use diversign_recognize::{Augmentation, Calibration, ClassAugment, ClassSpec, RefSet};
use std::path::Path;

fn data(p: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)).unwrap()
}

/// The first `n` lines of a text file.
fn head(text: &str, n: usize) -> Vec<u8> {
    text.lines().take(n).collect::<Vec<_>>().join("\n").into_bytes()
}

#[test]
fn landmark_csv_parser_never_panics() {
    let inputs = vec![
        head(&data("data/landmarks/sparrow/landmarks.csv"), 30),
        head(&data("data/landmarks/scuba/landmarks.csv"), 30),
    ];
    mutate::campaign("landmark-csv", &inputs, mutate::iterations(3000), |b| {
        parse_csv(&String::from_utf8_lossy(b), "l.csv").is_ok()
    });
}

#[test]
fn hands_jsonl_parser_never_panics() {
    let inputs = vec![head(&data("crates/hands/tests/fixtures/sparrow/reference.jsonl"), 6)];
    mutate::campaign("hands-jsonl", &inputs, mutate::iterations(3000), |b| {
        parse_jsonl(&String::from_utf8_lossy(b), "h.jsonl").is_ok()
    });
}

/// A small real set (two classes of the sparrow photos), built, as its file's text.
fn small_set() -> Vec<u8> {
    let rows: Vec<_> = parse_csv(&data("data/landmarks/sparrow/landmarks.csv"), "s.csv")
        .unwrap()
        .into_iter()
        .filter(|s| matches!(s.label.as_deref(), Some("Hold") | Some("Surfacing")))
        .take(40)
        .collect();
    let spec = |_: &str| {
        Some(ClassSpec {
            hands: 1,
            augment: ClassAugment { mirror: None, ..ClassAugment::default() },
            parts: Vec::new(),
        })
    };
    let aug = Augmentation { copies: 1, ..Augmentation::default() };
    RefSet::build(rows, &spec, Calibration::default(), aug).unwrap().to_text().into_bytes()
}

#[test]
fn reference_set_parser_never_panics() {
    let inputs = vec![small_set()];
    let (ok, _) = mutate::campaign("refset", &inputs, mutate::iterations(2000), |b| {
        RefSet::parse(&String::from_utf8_lossy(b), "r.csv").is_ok()
    });
    assert!(ok > 0);
}

/// Through files, raw bytes: every refusal of a landmark CSV, a hands JSONL or a reference set
/// names the file and a line it has, invalid UTF-8 included.
#[test]
fn landmark_and_refset_refusals_name_the_file_and_line() {
    let utf8 = std::cell::Cell::new(0);
    let note = |e: diversign_recognize::RecognizeError| {
        let m = e.to_string();
        utf8.set(utf8.get() + m.contains("is not UTF-8") as usize);
        m
    };
    let csv = vec![head(&data("data/landmarks/sparrow/landmarks.csv"), 20)];
    let (ok, at_line, _) =
        mutate::file_campaign("landmark-file", &csv, mutate::iterations(1500), "csv", |p| {
            diversign_recognize::read_samples(p).map(|_| ()).map_err(note)
        });
    assert!(ok > 0 && at_line > 0, "csv: ok {ok}, at a line {at_line}");
    let jsonl = vec![head(&data("crates/hands/tests/fixtures/sparrow/reference.jsonl"), 6)];
    let (ok, at_line, _) =
        mutate::file_campaign("hands-file", &jsonl, mutate::iterations(1500), "jsonl", |p| {
            diversign_recognize::read_samples(p).map(|_| ()).map_err(note)
        });
    assert!(ok > 0 && at_line > 0, "jsonl: ok {ok}, at a line {at_line}");
    let (ok, at_line, _) =
        mutate::file_campaign("refset-file", &[small_set()], mutate::iterations(1000), "csv", |p| {
            RefSet::load(p).map(|_| ()).map_err(note)
        });
    assert!(ok > 0 && at_line > 0, "refset: ok {ok}, at a line {at_line}");
    assert!(utf8.get() > 0, "some mutants were not UTF-8 and were refused as such");
}
