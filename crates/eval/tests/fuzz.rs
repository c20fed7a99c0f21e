//! Fuzz: the recognition-log and trials parsers on thousands of mutants of the example and
//! real-clip sessions; none may panic.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

#[path = "../../core/tests/mutate/mod.rs"]
mod mutate;

use diversign_core::Vocabulary;
use diversign_eval::{parse_log, parse_trials, LogOptions};

fn data(p: &str) -> String {
    std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data").join(p))
        .unwrap()
}

#[test]
fn recognition_log_parser_never_panics() {
    let v = Vocabulary::default_set();
    let log: String =
        data("sessions/real/recognitions.jsonl").lines().take(40).collect::<Vec<_>>().join("\n");
    let inputs = vec![data("sessions/example/recognitions.jsonl").into_bytes(), log.into_bytes()];
    mutate::campaign("recognition-log", &inputs, mutate::iterations(3000), |b| {
        parse_log(&String::from_utf8_lossy(b), "log.jsonl", &v, LogOptions::default()).is_ok()
    });
}

#[test]
fn trials_parser_never_panics() {
    let v = Vocabulary::default_set();
    let inputs =
        vec![data("sessions/example/trials.csv").into_bytes(), data("sessions/real/trials.csv").into_bytes()];
    mutate::campaign("trials", &inputs, mutate::iterations(5000), |b| {
        parse_trials(&String::from_utf8_lossy(b), "t.csv", &v).is_ok()
    });
}
