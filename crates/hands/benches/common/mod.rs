//! What the model benchmarks share: one model run on a fixed input, warmed up once, then timed.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use divan::Bencher;
use diversign_hands::backend::Backend;

/// Times `be` on a fixed, reproducible input of its shape.
pub fn bench_model(b: Bencher, be: &mut dyn Backend) {
    let n: usize = be.input_shape().iter().product();
    let input: Vec<f32> = (0..n).map(|i| ((i as u64 * 7919) % 256) as f32 / 255.0).collect();
    let mut out = Vec::new();
    be.run(&input, &mut out).unwrap();
    b.bench_local(|| be.run(&input, &mut out).unwrap());
}
