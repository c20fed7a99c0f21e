//! FSM throughput: events per second on one core (target ≥ 20 M/s), per condition.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use divan::{counter::ItemsCount, Bencher};
use diversign_core::{GestureId, Label, Timestamp, Vocabulary};
use diversign_interact::{Condition, Machine, Settings};

fn main() {
    divan::main();
}

/// A deterministic 30 fps stream with gesture runs of random length (a small LCG, fixed seed).
fn stream(n: usize) -> Vec<(Timestamp, Label)> {
    let n_gestures = Vocabulary::default_set().len() as u64;
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        x >> 33
    };
    let mut out = Vec::with_capacity(n);
    let mut label = Label::None;
    let mut left = 0;
    for i in 0..n {
        if left == 0 {
            left = 1 + next() % 60;
            let r = next() % (n_gestures + 2);
            label = match r {
                r if r < n_gestures => Label::Gesture(GestureId(r as u16)),
                r if r == n_gestures => Label::Reject,
                _ => Label::None,
            };
        }
        left -= 1;
        out.push((Timestamp(i as i64 * 33_333), label));
    }
    out
}

const N: usize = 1_000_000;

#[divan::bench(args = ["direct", "hold", "hold_confirm", "full"])]
fn events(b: Bencher, cond: &str) {
    let v = Vocabulary::default_set();
    let s = Settings::from_vocabulary(&v);
    let c: Condition = cond.parse().unwrap();
    let events = stream(N);
    let mut out = Vec::with_capacity(N);
    b.counter(ItemsCount::new(N)).bench_local(|| {
        out.clear();
        let mut m = Machine::new(&v, &s, c);
        for &(t, l) in &events {
            let _ = m.step(t, l, &mut out);
        }
        divan::black_box(out.len())
    });
}
