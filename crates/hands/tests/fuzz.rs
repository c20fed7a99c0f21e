//! Fuzz: the load-time TFLite rewrite (flatbuffer verify, DEQUANTIZE folding, PRELU and MEAN
//! rewrites) on mutants of the real model files; none may panic. Needs `diversign models fetch`.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

#[path = "../../core/tests/mutate/mod.rs"]
mod mutate;

use diversign_hands::models;

#[test]
fn tflite_rewrite_never_panics_on_mutated_models() {
    let dir = models::default_dir();
    models::verify(&dir).unwrap_or_else(|e| panic!("{e}"));
    let inputs: Vec<Vec<u8>> = ["palm_detection_lite.tflite", "hand_landmark_lite.tflite"]
        .iter()
        .map(|m| std::fs::read(dir.join(m)).unwrap())
        .collect();
    mutate::campaign("tflite-rewrite", &inputs, mutate::iterations(400), |b| {
        diversign_hands::tflite::rewrite(b).is_ok()
    });
}
