//! The fine view beside a conditioned frame (`HandTracker::process_views`) is made only when the
//! small-hand search's windows look at it (a frame with palm detection) or a small hand's crop of
//! the frame gives no hand: a tracked hand of full size never makes it (its frames cost what they
//! did), nor does a small hand the frame shows while tracked; a small hand the frame has lost is
//! found in it. Real photos and frames; LiteRT (`diversign models fetch`).
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use diversign_core::image::LazyImage;
use diversign_hands::image::RgbImage;
use diversign_hands::search::Zooms;
use diversign_hands::tracker::{HandTracker, Options, FINE_BELOW_PX};
use diversign_hands::{models, BackendKind, ModelKind};
use std::path::Path;

/// A fine view that is `image` itself, counting how often it is asked for and made.
struct Counted<'a> {
    image: &'a RgbImage,
    asked: usize,
}

impl LazyImage for Counted<'_> {
    fn size(&self) -> (u32, u32) {
        (self.image.width, self.image.height)
    }
    fn get(&mut self) -> &RgbImage {
        self.asked += 1;
        self.image
    }
}

fn open(name: &str) -> RgbImage {
    diversign_media::image::open(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name))
        .unwrap()
}

fn tracker(opts: Options) -> HandTracker {
    let mdir = models::default_dir();
    models::verify(&mdir).unwrap_or_else(|e| panic!("{e}"));
    diversign_hands::open(&mdir, ModelKind::Full, BackendKind::LiteRt, opts).unwrap()
}

#[test]
fn a_tracked_hand_of_full_size_never_makes_the_fine_view() {
    let frames: Vec<RgbImage> = (0..12).map(|i| open(&format!("landmarker_test_video/{i:04}.jpg"))).collect();
    let opts = Options { max_hands: 1, ..Options::default() };
    let (mut plain, mut viewed) = (tracker(opts), tracker(opts));
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let mut found = 0;
    for f in &frames {
        let mut fine = Counted { image: f, asked: 0 };
        plain.process_into(f, &mut a).unwrap();
        viewed.process_views(f, Some(&mut fine), &mut b).unwrap();
        assert_eq!(fine.asked, 0, "a hand of full size is cropped from the frame itself");
        assert_eq!(a, b);
        found += b.len();
    }
    assert_eq!(found, frames.len(), "one hand in every frame");
}

#[test]
fn a_small_hand_the_frame_loses_is_cropped_from_the_fine_view_and_only_then_is_it_made() {
    let photo = open("sparrow/open_palm/0.jpg");
    let mut hands = Vec::new();
    // Image mode, the search on (one hand of two): its windows look at the fine view — made once
    // for the frame, however many ask (here the frame itself, so the same hand is found).
    let opts =
        Options { static_image_mode: true, search: Zooms::parse("2,3").unwrap(), ..Options::default() };
    let mut t = tracker(opts);
    let mut fine = Counted { image: &photo, asked: 0 };
    t.process_views(&photo, Some(&mut fine), &mut hands).unwrap();
    let mut expected = Vec::new();
    t.process_into(&photo, &mut expected).unwrap();
    assert_eq!((hands.len(), fine.asked), (1, 1));
    assert_eq!(hands, expected);
    // The same photo at a quarter of its size: its hand's region is under FINE_BELOW_PX.
    let small = diversign_media::annotate::shrink(&photo, photo.width / 4);
    t.process_into(&small, &mut hands).unwrap();
    assert_eq!(hands.len(), 1, "found in the small frame itself");
    let r = hands[0].roi;
    let px = (r.width * small.width as f32 * r.height * small.height as f32).sqrt();
    assert!(px < FINE_BELOW_PX, "region {px} px");
    let mut rng = diversign_core::rng::SplitMix64(3);
    let mut noise =
        |w: u32, h: u32| RgbImage::new(w, h, (0..w * h * 3).map(|_| rng.below(256) as u8).collect()).unwrap();
    // Tracking it (video mode): on a frame (at half resolution, as a noisy frame's composition is)
    // in which nothing is left of the hand, it is followed in the fine view; without one, lost.
    let video = Options { max_hands: 1, ..Options::default() };
    let lost = noise(small.width / 2, small.height / 2);
    for with_fine in [false, true] {
        let mut t = tracker(video);
        t.process_into(&small, &mut hands).unwrap();
        assert_eq!(hands.len(), 1, "found, then tracked");
        let mut fine = Counted { image: &small, asked: 0 };
        t.process_views(&lost, with_fine.then_some(&mut fine as &mut dyn LazyImage), &mut hands).unwrap();
        assert_eq!(
            (hands.len(), fine.asked),
            (with_fine as usize, with_fine as usize),
            "fine view {with_fine}"
        );
    }
    // A small hand the frame's own crop finds is that hand: the fine view is not made, and what it
    // shows (here noise) changes nothing.
    let mut t = tracker(video);
    t.process_into(&small, &mut hands).unwrap();
    let mut plain = tracker(video);
    let mut expected = Vec::new();
    plain.process_into(&small, &mut expected).unwrap();
    let blank = noise(small.width, small.height);
    let mut fine = Counted { image: &blank, asked: 0 };
    t.process_views(&small, Some(&mut fine), &mut hands).unwrap();
    plain.process_into(&small, &mut expected).unwrap();
    assert_eq!((hands.len(), fine.asked), (1, 0));
    assert_eq!(hands, expected);
}
