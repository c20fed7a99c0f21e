//! Hands from the body in video mode: while one hand is tracked, the palm pass that finds that
//! hand again must not count it twice, so the body still gives the second one (a review found
//! it did not). A real drone photo whose second hand the palm detector misses and the body finds,
//! that hand first hidden (the palm detector alone then tracks one hand), then shown. Needs the models: `diversign
//! models fetch` (the README's test command runs it).
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use diversign_hands::image::RgbImage;
use diversign_hands::landmark::HandLandmarks;
use diversign_hands::tracker::Options;
use diversign_hands::{models, BackendKind, ModelKind};
use std::path::Path;

/// `img` with the box around `hand`'s landmarks (grown by half its size) painted grey.
fn hide(img: &RgbImage, hand: &HandLandmarks) -> RgbImage {
    let (w, h) = (img.width as f32, img.height as f32);
    let xs = hand.landmarks.iter().map(|p| p[0] * w);
    let ys = hand.landmarks.iter().map(|p| p[1] * h);
    let (x0, x1) = (xs.clone().fold(f32::MAX, f32::min), xs.fold(f32::MIN, f32::max));
    let (y0, y1) = (ys.clone().fold(f32::MAX, f32::min), ys.fold(f32::MIN, f32::max));
    let (mx, my) = ((x1 - x0) / 2.0, (y1 - y0) / 2.0);
    let mut out = img.clone();
    for y in ((y0 - my).max(0.0) as u32)..((y1 + my).min(h - 1.0) as u32) {
        for x in ((x0 - mx).max(0.0) as u32)..((x1 + mx).min(w - 1.0) as u32) {
            let i = ((y * img.width + x) * 3) as usize;
            out.data[i..i + 3].copy_from_slice(&[128, 128, 128]);
        }
    }
    out
}

fn wrist_px(h: &HandLandmarks, img: &RgbImage) -> [f32; 2] {
    [h.landmarks[0][0] * img.width as f32, h.landmarks[0][1] * img.height as f32]
}

#[test]
fn the_body_gives_the_second_hand_while_the_first_is_tracked() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
    let photo = diversign_media::image::open(
        &fixtures.join("drone/closer/00563275-6798-425b-b5df-a0cf1d315270_org.jpg"),
    )
    .unwrap();
    let dir = models::default_dir();
    let image = |body: bool| Options { static_image_mode: true, body_hands: body, ..Options::default() };
    let mut palm_only =
        diversign_hands::open(&dir, ModelKind::Full, BackendKind::LiteRt, image(false)).unwrap();
    let mut with_body =
        diversign_hands::open(&dir, ModelKind::Full, BackendKind::LiteRt, image(true)).unwrap();
    // On this photo the palm detector finds one hand (the other is half turned away) and the
    // body gives both.
    let view = photo;
    let palm = palm_only.process(&view).unwrap();
    let both = with_body.process(&view).unwrap();
    assert_eq!((palm.len(), both.len()), (1, 2), "the palm detector finds one hand, the body two");
    let pa = wrist_px(&palm[0], &view);
    let far = |h: &&HandLandmarks| {
        let p = wrist_px(h, &view);
        (p[0] - pa[0]).hypot(p[1] - pa[1])
    };
    let b = both.iter().max_by(|x, y| far(x).total_cmp(&far(y))).unwrap().clone();
    assert!(far(&&b) > 50.0, "two different hands");
    let hidden = hide(&view, &b);
    assert_eq!(palm_only.process(&hidden).unwrap().len(), 1, "the hidden frame shows one hand to the palm");
    // Video mode: five frames with the second hand hidden, then ten with both in view.
    let video = Options { body_hands: true, ..Options::default() };
    let mut t = diversign_hands::open(&dir, ModelKind::Full, BackendKind::LiteRt, video).unwrap();
    let counts: Vec<usize> =
        (0..15).map(|i| t.process(if i < 5 { &hidden } else { &view }).unwrap().len()).collect();
    assert!(counts[..5].iter().all(|&n| n == 1), "{counts:?}");
    assert!(
        counts[6..].iter().all(|&n| n == 2),
        "the second hand from the body while the first is tracked: {counts:?}"
    );
    let last = t.process(&view).unwrap();
    let pb = wrist_px(&b, &view);
    assert!(
        last.iter().any(|h| {
            let p = wrist_px(h, &view);
            (p[0] - pb[0]).hypot(p[1] - pb[1]) < 5.0
        }),
        "the body's hand is the one hidden before: {:?} vs {pb:?}",
        last.iter().map(|h| wrist_px(h, &view)).collect::<Vec<_>>()
    );
}
