//! The models alone on LiteRT, two threads, on a fixed input: float (MediaPipe's files) against
//! int8 weights with float activations (`tflite::quantize_weights`, dynamic range) and against
//! the full-integer models `--precision int8` runs (`models::load_int8`). Needs `diversign models
//! fetch` (the models and the LiteRT runtime). `cargo bench -p diversign-hands --bench int8`.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;

use divan::Bencher;
use diversign_hands::litert::{LiteRt, LiteRtBackend};
use diversign_hands::models;

fn main() {
    divan::main();
}

const MODELS: [&str; 4] =
    ["palm_detection_full", "hand_landmark_full", "palm_detection_lite", "hand_landmark_lite"];

/// Which version of a model.
#[derive(Clone, Copy)]
enum Version {
    Float,
    Int8Weights,
    Int8,
}

fn run(b: Bencher, name: &str, version: Version) {
    let dir = models::default_dir();
    let rt = LiteRt::load(&models::litert_library(&dir).unwrap()).unwrap();
    let file = format!("{name}.tflite");
    let bytes = match version {
        Version::Float => models::load(&dir, &file).unwrap(),
        Version::Int8Weights => {
            diversign_hands::tflite::quantize_weights(&models::load(&dir, &file).unwrap()).unwrap()
        }
        Version::Int8 => models::load_int8(&dir, &file).unwrap(),
    };
    common::bench_model(b, &mut LiteRtBackend::new(&rt, &bytes, 2).unwrap());
}

#[divan::bench(args = MODELS)]
fn float(b: Bencher, name: &str) {
    run(b, name, Version::Float);
}

#[divan::bench(args = MODELS)]
fn int8_weights(b: Bencher, name: &str) {
    run(b, name, Version::Int8Weights);
}

#[divan::bench(args = MODELS)]
fn int8(b: Bencher, name: &str) {
    run(b, name, Version::Int8);
}
