//! Conditioning speed on one core for a 640 × 480 frame (target ≤ 2 ms), and for 16:9 frames 1920,
//! 1280 and 960 pixels wide (what `--decode-width` saves): a real photo turned into
//! a veiled, colour-cast, noisy view, conditioned with the luma blur the view's noise asks for and
//! with the blur at its widest (σ 2.5), with the fine view for small hands made beside it, and the
//! `auto` decision on a land frame (what every land
//! frame pays); and each made only where a tracked hand's crop reads it (`condition_frame`: a
//! square box 0.3 of the width, the crop of a hand about an eighth of the frame wide), noisy and
//! clean; a stream averaged over frames (the default in a stream) and not, and one whose camera drifts. The baseline in the same run: decoding the photo's JPEG (the machine's speed moves from
//! hour to hour; the ratio does not).
#![allow(clippy::unwrap_used)] // benchmarks: a failed unwrap is a failed run

use divan::Bencher;
use diversign_core::image::{LazyImage, PixelBox, RgbImage};
use diversign_enhance::{Conditioner, Mode, Settings};
use std::path::Path;

fn main() {
    divan::main();
}

fn photo() -> RgbImage {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../hands/tests/fixtures/drone/left/027fe9fc-c935-430b-a003-ffe1425efeca_org.jpg");
    let img = diversign_media::image::open(&p).unwrap();
    assert_eq!((img.width, img.height), (640, 480));
    img
}

/// The photo under a green veil with ±10 levels of noise.
fn water() -> RgbImage {
    veiled(0.6)
}

/// The photo under a green veil with ±16·`noise` levels of noise.
fn veiled(noise: f32) -> RgbImage {
    let img = photo();
    let mut x = 12345u64;
    let data = img
        .data
        .chunks_exact(3)
        .flat_map(|p| {
            let t = [0.25f32, 0.5, 0.4];
            let veil = [30.0f32, 90.0, 70.0];
            [0, 1, 2].map(|c| {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let n = ((x >> 59) as f32) - 16.0;
                (p[c] as f32 * t[c] + veil[c] + n * noise).clamp(0.0, 255.0) as u8
            })
        })
        .collect();
    RgbImage::new(img.width, img.height, data).unwrap()
}

#[divan::bench]
fn condition_underwater_widest_blur(b: Bencher) {
    let img = water();
    let s = Settings { luma_scale: 100.0, ..Settings::default() };
    let mut c = Conditioner::with_settings(Mode::On, s);
    assert!(c.condition(&img).is_some() && c.report().luma_sigma == 2.5);
    b.bench_local(|| c.condition(&img).map(|o| o.data[0]));
}

#[divan::bench]
fn condition_underwater(b: Bencher) {
    let img = water();
    let mut c = Conditioner::new(Mode::Auto);
    assert!(c.condition(&img).is_some());
    b.bench_local(|| c.condition(&img).map(|o| o.data[0]));
}

/// A noisy frame's conditioning with its fine view made (what a frame whose search runs, or with a
/// small hand, pays; other frames pay `condition_underwater`).
#[divan::bench]
fn condition_underwater_and_make_the_fine_view(b: Bencher) {
    let img = water();
    let mut c = Conditioner::new(Mode::Auto);
    assert!(c.condition_views(&img).is_some_and(|(_, fine)| fine.is_some()));
    b.bench_local(|| c.condition_views(&img).and_then(|(_, fine)| fine.map(|mut f| f.get().data[0])));
}

#[divan::bench]
fn baseline_decode_the_frame_jpeg(b: Bencher) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../hands/tests/fixtures/drone/left/027fe9fc-c935-430b-a003-ffe1425efeca_org.jpg");
    let bytes = std::fs::read(p).unwrap();
    b.bench_local(|| diversign_media::image::decode(&bytes).map(|i| i.width).unwrap());
}

#[divan::bench]
fn auto_decision_on_land(b: Bencher) {
    let img = photo();
    let mut c = Conditioner::new(Mode::Auto);
    assert!(c.condition(&img).is_none());
    b.bench_local(|| c.condition(&img).is_none());
}

/// The veiled photo resampled (nearest) to `w` × `w`·9/16: a camera's frame at that width.
fn water_at(w: u32) -> RgbImage {
    let src = water();
    let h = w * 9 / 16;
    let mut data = Vec::with_capacity((w * h * 3) as usize);
    for y in 0..h {
        let sy = (y * src.height / h) as usize;
        for x in 0..w {
            let sx = (x * src.width / w) as usize;
            let i = (sy * src.width as usize + sx) * 3;
            data.extend_from_slice(&src.data[i..i + 3]);
        }
    }
    RgbImage::new(w, h, data).unwrap()
}

/// What `--decode-width` saves the conditioning: a 16:9 frame conditioned at the widths a
/// BlueROV2's 1080p stream can be decoded to (docs/performance.md, "Decoding on small computers").
#[divan::bench(args = [1920, 1280, 960])]
fn condition_underwater_16_9_frame_of_width(b: Bencher, w: u32) {
    let img = water_at(w);
    let mut c = Conditioner::new(Mode::Auto);
    assert!(c.condition(&img).is_some());
    b.bench_local(|| c.condition(&img).map(|o| o.data[0]));
}

/// The square box a hand's crop reads in an output of `(w, h)`: 0.3 of the width, centred.
fn crop_box((w, h): (u32, u32)) -> PixelBox {
    let side = w * 3 / 10;
    let (x0, y0) = (w / 2 - side / 2, (h / 2).saturating_sub(side / 2));
    PixelBox { x0, y0, x1: x0 + side, y1: (y0 + side).min(h) }
}

/// Conditioning `img` made only where a tracked hand's crop reads it, as `see` does on a frame
/// without palm detection.
fn crop_only(b: Bencher, img: &RgbImage, noisy: bool) {
    let mut c = Conditioner::new(Mode::On);
    assert!(c.condition_frame(img).is_some() && c.report().half_resolution == noisy);
    b.bench_local(|| {
        c.condition_frame(img).map(|(mut frame, _)| {
            let boxes = [crop_box(frame.size())];
            frame.regions(&boxes).data[0]
        })
    });
}

/// A noisy frame made only where a tracked hand's crop reads it (compare `condition_underwater`).
#[divan::bench]
fn condition_underwater_for_a_tracked_hand_only(b: Bencher) {
    crop_only(b, &water(), true);
}

/// A clean underwater frame (no noise: the stretch alone), whole.
#[divan::bench]
fn condition_clean_underwater(b: Bencher) {
    let img = veiled(0.0);
    let mut c = Conditioner::new(Mode::On);
    assert!(c.condition(&img).is_some() && !c.report().half_resolution);
    b.bench_local(|| c.condition(&img).map(|o| o.data[0]));
}

/// The same clean frame made only where a tracked hand's crop reads it.
#[divan::bench]
fn condition_clean_underwater_for_a_tracked_hand_only(b: Bencher) {
    crop_only(b, &veiled(0.0), false);
}

/// `condition_underwater_16_9_frame_of_width` made only where a tracked hand's crop reads it.
#[divan::bench(args = [1920, 1280, 960])]
fn condition_underwater_16_9_frame_for_a_tracked_hand_only(b: Bencher, w: u32) {
    crop_only(b, &water_at(w), true);
}

/// A stream of noisy frames (the same view, averaged over frames where still: the default in a
/// stream) made only where a tracked hand's crop reads it; `frames` 1: without the averaging.
fn stream_crop_only(b: Bencher, img: &RgbImage, frames: u8) {
    let mut c =
        Conditioner::with_settings(Mode::On, Settings { average_frames: frames, ..Settings::default() });
    c.set_stream(true);
    for _ in 0..2 {
        assert!(c.condition_frame(img).is_some());
    }
    assert_eq!(c.report().averaged > 0.9, frames > 1);
    b.bench_local(|| {
        c.condition_frame(img).map(|(mut frame, _)| {
            let boxes = [crop_box(frame.size())];
            frame.regions(&boxes).data[0]
        })
    });
}

/// A noisy 640 × 480 stream, averaged over 4 frames, made for a tracked hand only.
#[divan::bench(args = [4, 1])]
fn condition_underwater_stream_for_a_tracked_hand_only(b: Bencher, frames: u8) {
    stream_crop_only(b, &water(), frames);
}

/// The same at 1920 × 1080.
#[divan::bench(args = [4, 1])]
fn condition_underwater_1080p_stream_for_a_tracked_hand_only(b: Bencher, frames: u8) {
    stream_crop_only(b, &water_at(1920), frames);
}

/// `img` moved one pixel right (the first column repeated).
fn moved_right(img: &RgbImage) -> RgbImage {
    let w = img.width as usize * 3;
    let mut data = img.data.clone();
    for row in data.chunks_exact_mut(w) {
        row.copy_within(0..w - 3, 3);
    }
    RgbImage { data, ..img.clone() }
}

/// A noisy 640 × 480 stream whose camera drifts: the scene moves a pixel right, then back, frame
/// after frame, and the average follows it every frame (`temporal`'s shift), made for a tracked
/// hand only (compare `condition_underwater_stream_for_a_tracked_hand_only`).
#[divan::bench]
fn condition_underwater_drifting_stream_for_a_tracked_hand_only(b: Bencher) {
    let views = [water(), moved_right(&water())];
    let mut c = Conditioner::new(Mode::On);
    c.set_stream(true);
    let mut i = 0;
    for _ in 0..4 {
        assert!(c.condition_frame(&views[i % 2]).is_some());
        i += 1;
    }
    assert!(c.report().averaged > 0.5, "the drifting stream is averaged: {}", c.report().averaged);
    b.bench_local(|| {
        i += 1;
        c.condition_frame(&views[i % 2]).map(|(mut frame, _)| {
            let boxes = [crop_box(frame.size())];
            frame.regions(&boxes).data[0]
        })
    });
}

/// `condition_underwater_stream_for_a_tracked_hand_only` with the tracked hand's region given to
/// the average to follow on its own (`Conditioner::set_follow`: its profiles matched on every
/// frame; the crop's box, 192 px a side, larger than a small hand's region).
#[divan::bench]
fn condition_underwater_stream_following_a_tracked_hand(b: Bencher) {
    let img = water();
    let mut c = Conditioner::new(Mode::On);
    c.set_stream(true);
    let r = crop_box((img.width, img.height));
    c.set_follow(&[r]);
    for _ in 0..2 {
        assert!(c.condition_frame(&img).is_some());
    }
    assert!(c.report().averaged > 0.9);
    b.bench_local(|| {
        c.condition_frame(&img).map(|(mut frame, _)| {
            let boxes = [crop_box(frame.size())];
            frame.regions(&boxes).data[0]
        })
    });
}
