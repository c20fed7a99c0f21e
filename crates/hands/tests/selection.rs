//! Choosing the diver among several people: real photos composed side by side at different
//! scales (a near diver and a farther bystander), through the real graph. Needs the models.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use diversign_hands::image::RgbImage;
use diversign_hands::tracker::{Options, Selection};
use diversign_hands::{models, BackendKind, ModelKind};
use std::path::Path;

fn photo(rel: &str) -> RgbImage {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sparrow").join(rel);
    diversign_media::image::open(&p).unwrap()
}

/// `img` shrunk to `scale` (0 < scale ≤ 1) by averaging the source pixels under each output pixel.
fn shrink(img: &RgbImage, scale: f32) -> RgbImage {
    let (w, h) = ((img.width as f32 * scale) as u32, (img.height as f32 * scale) as u32);
    let mut data = vec![0u8; (w * h * 3) as usize];
    for y in 0..h {
        for x in 0..w {
            let (x0, x1) = ((x as f32 / scale) as u32, (((x + 1) as f32 / scale) as u32).min(img.width));
            let (y0, y1) = ((y as f32 / scale) as u32, (((y + 1) as f32 / scale) as u32).min(img.height));
            for c in 0..3 {
                let (mut s, mut n) = (0u32, 0u32);
                for yy in y0..y1.max(y0 + 1) {
                    for xx in x0..x1.max(x0 + 1) {
                        s += img.data[((yy * img.width + xx) * 3 + c) as usize] as u32;
                        n += 1;
                    }
                }
                data[((y * w + x) * 3 + c) as usize] = (s / n) as u8;
            }
        }
    }
    RgbImage::new(w, h, data).unwrap()
}

/// A mid-grey canvas `w × h` with each image pasted at its (x, y).
fn compose(w: u32, h: u32, parts: &[(&RgbImage, u32, u32)]) -> RgbImage {
    let mut data = vec![128u8; (w * h * 3) as usize];
    for (img, ox, oy) in parts {
        for y in 0..img.height.min(h - oy) {
            for x in 0..img.width.min(w - ox) {
                for c in 0..3 {
                    data[(((oy + y) * w + ox + x) * 3 + c) as usize] =
                        img.data[((y * img.width + x) * 3 + c) as usize];
                }
            }
        }
    }
    RgbImage::new(w, h, data).unwrap()
}

fn tracker(
    selection: Selection,
    max_hands: usize,
    static_mode: bool,
) -> diversign_hands::tracker::HandTracker {
    let mdir = models::default_dir();
    models::verify(&mdir).unwrap_or_else(|e| panic!("{e}"));
    let opts = Options { max_hands, static_image_mode: static_mode, selection, ..Options::default() };
    diversign_hands::open(&mdir, ModelKind::Full, BackendKind::Auto, opts).unwrap()
}

/// A near diver (a photo at full scale, left) and a farther bystander (another photo at 0.4).
fn near_and_far() -> RgbImage {
    let far = shrink(&photo("thumbs_up/7.jpg"), 0.4);
    compose(720, 360, &[(&photo("open_palm/0.jpg"), 0, 0), (&far, 490, 100)])
}

/// Wrist x of each hand, image-normalised.
fn wrists_x(hands: &[diversign_hands::landmark::HandLandmarks]) -> Vec<f32> {
    hands.iter().map(|h| h.landmarks[0][0]).collect()
}

#[test]
fn the_diver_is_the_larger_hand_and_a_far_bystander_is_not_paired_with_it() {
    let img = near_and_far();
    // MediaPipe's rule tracks both people's hands as if they were one diver's two hands.
    let both = tracker(Selection::Confidence, 2, true).process(&img).unwrap();
    assert_eq!(both.len(), 2, "both hands are found: {:?}", wrists_x(&both));
    let diver = tracker(Selection::LargestPair, 2, true).process(&img).unwrap();
    assert_eq!(diver.len(), 1, "only the near person's hand: {:?}", wrists_x(&diver));
    // The diver's hand is the one in the left (full-scale) photo, 480 of 720 pixels wide.
    assert!(diver[0].landmarks[0][0] < 480.0 / 720.0, "{:?}", wrists_x(&diver));
    let same = both.iter().find(|h| h.landmarks[0][0] < 480.0 / 720.0).unwrap();
    assert_eq!(same.landmarks, diver[0].landmarks, "the same hand, the same landmarks");
}

#[test]
fn two_hands_of_similar_size_within_reach_are_one_divers_pair() {
    let img = compose(960, 360, &[(&photo("open_palm/0.jpg"), 0, 0), (&photo("peace/7.jpg"), 480, 0)]);
    let conf = tracker(Selection::Confidence, 2, true).process(&img).unwrap();
    assert_eq!(conf.len(), 2, "{:?}", wrists_x(&conf));
    let diver = tracker(Selection::LargestPair, 2, true).process(&img).unwrap();
    assert_eq!(diver.len(), 2, "{:?}", wrists_x(&diver));
}

#[test]
fn a_closer_person_coming_into_view_takes_over_within_a_second() {
    // Video: 10 frames with only the far person, then the near person joins.
    let far_only = compose(720, 360, &[(&shrink(&photo("thumbs_up/7.jpg"), 0.4), 490, 100)]);
    let both = near_and_far();
    for (selection, expect_near) in [(Selection::Confidence, false), (Selection::LargestPair, true)] {
        let mut t = tracker(selection, 1, false);
        for i in 0..10 {
            let hs = t.process(&far_only).unwrap();
            assert_eq!(hs.len(), 1, "{selection:?} frame {i}");
        }
        let mut last = Vec::new();
        for _ in 0..diversign_hands::tracker::FULL_RECHECK + 1 {
            last = wrists_x(&t.process(&both).unwrap());
        }
        assert_eq!(last.len(), 1, "{selection:?}");
        assert_eq!(last[0] < 480.0 / 720.0, expect_near, "{selection:?}: wrist x {:?}", last);
    }
}
