//! The affine crop into model tensors (palm letterbox 192², rotated landmark crop 224²).
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use divan::Bencher;
use diversign_hands::image::{crop_to_tensor, Border, PixelRect, RgbImage};

fn main() {
    divan::main();
}

fn frame() -> RgbImage {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/drone/palm");
    let f = std::fs::read_dir(&p).unwrap().filter_map(|e| e.ok()).map(|e| e.path()).min().unwrap();
    diversign_media::image::open(&f).unwrap()
}

#[divan::bench]
fn palm_letterbox_192(b: Bencher) {
    let img = frame();
    let roi = PixelRect { cx: 320.0, cy: 240.0, w: 640.0, h: 640.0, rotation: 0.0 };
    let mut out = vec![0.0; 192 * 192 * 3];
    b.bench_local(|| crop_to_tensor(&img, &roi, 192, 192, Border::Zero, &mut out));
}

#[divan::bench]
fn landmark_crop_224_rotated(b: Bencher) {
    let img = frame();
    let roi = PixelRect { cx: 300.0, cy: 200.0, w: 180.0, h: 180.0, rotation: 0.4 };
    let mut out = vec![0.0; 224 * 224 * 3];
    b.bench_local(|| crop_to_tensor(&img, &roi, 224, 224, Border::Replicate, &mut out));
}
