//! The float models alone on each backend, on a fixed input, one thread and two: LiteRT (the
//! baseline, Google's runtime with its own XNNPACK), the system's XNNPACK (`--backend xnnpack`,
//! Debian's libxnnpack0) and tract. Needs `diversign models fetch` and Debian's libxnnpack0.
//! `cargo bench -p diversign-hands --bench backends`. The person detector and the body's models
//! on LiteRT only: tract cannot run them, and they are timed beside the palm model.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;

use divan::Bencher;
use diversign_hands::{backend_for, models, BackendKind};

fn main() {
    divan::main();
}

const MODELS: [&str; 4] =
    ["palm_detection_full", "hand_landmark_full", "palm_detection_lite", "hand_landmark_lite"];

fn run(b: Bencher, name: &str, kind: BackendKind, threads: usize) {
    let dir = models::default_dir();
    let bytes = models::load(&dir, &format!("{name}.tflite")).unwrap();
    common::bench_model(b, backend_for(&bytes, &dir, kind, threads).unwrap().as_mut());
}

#[divan::bench(args = MODELS)]
fn litert_1(b: Bencher, name: &str) {
    run(b, name, BackendKind::LiteRt, 1);
}

#[divan::bench(args = MODELS)]
fn xnnpack_1(b: Bencher, name: &str) {
    run(b, name, BackendKind::Xnnpack, 1);
}

#[divan::bench(args = MODELS)]
fn tract_1(b: Bencher, name: &str) {
    run(b, name, BackendKind::Tract, 1);
}

#[divan::bench(args = MODELS)]
fn litert_2(b: Bencher, name: &str) {
    run(b, name, BackendKind::LiteRt, 2);
}

#[divan::bench(args = MODELS)]
fn xnnpack_2(b: Bencher, name: &str) {
    run(b, name, BackendKind::Xnnpack, 2);
}

/// The person detector (run only on frames without a hand) and the models of hands from the body
/// (the pose landmark model, the hand re-crop model), beside `litert_1`'s palm model as the
/// baseline of the same run.
#[divan::bench(args = ["pose_detection", "pose_landmark_full", "hand_recrop"])]
fn person_litert_1(b: Bencher, name: &str) {
    run(b, name, BackendKind::LiteRt, 1);
}
