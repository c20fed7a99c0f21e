//! End-to-end replay: a one-hour 30 fps log (108,000 frames) parsed from JSONL text, replayed under
//! all four conditions, with trial metrics (target < 100 ms).
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use divan::Bencher;
use diversign_core::Vocabulary;
use diversign_eval::{assign_trials, output, parse_log, parse_trials, replay_log, LogOptions};
use diversign_interact::{Condition, Settings};
use std::fmt::Write;

fn main() {
    divan::main();
}

/// One hour of a repeating 20 s interaction (Hold, a task gesture, idle) with recognition noise
/// from a fixed-seed LCG; one trial per interaction.
fn one_hour() -> (String, String) {
    let tasks = ["Diving", "Surfacing", "Tracking", "Left", "Right"];
    let mut x: u64 = 12345;
    let mut rnd = move || {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (x >> 33) % 100
    };
    let (mut log, mut trials) = (String::new(), String::from("session,start,end,intent\n"));
    for i in 0..108_000u64 {
        let t = i as f64 / 30.0;
        let cycle = i / 600;
        let phase = i % 600;
        let task = tasks[(cycle % 5) as usize];
        let mut label = match phase {
            0..=59 => "NONE",
            60..=119 => "Hold",
            120..=269 => task,
            _ => "NONE",
        };
        if rnd() < 5 {
            label = ["REJECT", "Surfacing", "Hold", "NONE"][(rnd() % 4) as usize];
        }
        let _ = writeln!(
            log,
            "{{\"t\":{t:.6},\"label\":\"{label}\",\"session\":\"s\",\"distance\":0.12,\"margin\":3}}"
        );
        if phase == 0 {
            let s = t + 2.0;
            let _ = writeln!(trials, "s,{s:.6},{:.6},{task}", s + 10.0);
        }
    }
    (log, trials)
}

#[divan::bench(sample_count = 10)]
fn one_hour_all_conditions_with_metrics(b: Bencher) {
    let (log_text, trials_text) = one_hour();
    let v = Vocabulary::default_set();
    let s = Settings::from_vocabulary(&v);
    b.bench_local(|| {
        let log = parse_log(&log_text, "bench.jsonl", &v, LogOptions::default()).unwrap();
        let trials = parse_trials(&trials_text, "bench.csv", &v).unwrap();
        let per_session = assign_trials(&log, &trials, "bench.csv").unwrap();
        let mut n = 0;
        for c in Condition::ALL {
            let r = replay_log(&v, &s, c, &log).unwrap();
            let m = output::evaluate(&v, &log, &r, &per_session);
            n += m.n_trials;
        }
        divan::black_box(n)
    });
}

#[divan::bench(sample_count = 3)]
fn sweep_1000_values_one_hour(b: Bencher) {
    let (log_text, trials_text) = one_hour();
    let v = Vocabulary::default_set();
    let s = Settings::from_vocabulary(&v);
    let log = parse_log(&log_text, "bench.jsonl", &v, LogOptions::default()).unwrap();
    let trials = parse_trials(&trials_text, "bench.csv", &v).unwrap();
    let per = assign_trials(&log, &trials, "bench.csv").unwrap();
    let g = v.id("Surfacing").unwrap();
    let values: Vec<f64> = (0..1000).map(|i| i as f64 * 0.001).collect();
    b.bench_local(|| {
        let rows = diversign_eval::sweep::sweep(
            &v,
            &s,
            Condition::Full,
            &log,
            &per,
            diversign_eval::sweep::Param::Confirm(g),
            &values,
            None,
        )
        .unwrap();
        divan::black_box(rows.len())
    });
}
