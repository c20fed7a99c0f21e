//! Fuzz: the recognition-log and trials parsers on thousands of mutants of the example and
//! real-clip sessions; none may panic, and through a file every refusal names the file and line.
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

/// Through files, raw bytes: every refusal names the file and a line the file has, invalid UTF-8
/// included.
#[test]
fn log_and_trials_refusals_name_the_file_and_line() {
    let v = Vocabulary::default_set();
    let utf8 = std::cell::Cell::new(0);
    let note = |e: diversign_eval::EvalError| {
        let m = e.to_string();
        utf8.set(utf8.get() + m.contains("is not UTF-8") as usize);
        m
    };
    let log = vec![data("sessions/example/recognitions.jsonl").into_bytes()];
    let (ok, at_line, _) = mutate::file_campaign("log-file", &log, mutate::iterations(2000), "jsonl", |p| {
        diversign_eval::read_log(p, &v, LogOptions::default()).map(|_| ()).map_err(note)
    });
    assert!(ok > 0 && at_line > 0, "log: ok {ok}, at a line {at_line}");
    let trials = vec![data("sessions/real/trials.csv").into_bytes()];
    let (ok, at_line, _) =
        mutate::file_campaign("trials-file", &trials, mutate::iterations(2000), "csv", |p| {
            diversign_eval::read_trials(p, &v).map(|_| ()).map_err(note)
        });
    assert!(ok > 0 && at_line > 0, "trials: ok {ok}, at a line {at_line}");
    assert!(utf8.get() > 0, "some mutants were not UTF-8 and were refused as such");
}
