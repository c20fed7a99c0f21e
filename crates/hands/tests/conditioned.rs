//! A conditioned frame made where perception reads it (`Conditioner::condition_frame` with
//! `HandTracker::process_frame`) gives the hands of the whole conditioned frame: on a real clip in
//! SIMULATED water, clean and noisy, at full size and shrunk (the fine view), tracked (crops only)
//! and re-detected (the whole frame). Pixels nobody asked for are poisoned, so a crop reading
//! outside its region would change the hands. LiteRT (`diversign models fetch`).
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use diversign_core::image::LazyImage;
use diversign_enhance::water::{render, View, Water};
use diversign_enhance::{Conditioner, Mode};
use diversign_hands::image::RgbImage;
use diversign_hands::tracker::{HandTracker, Options};
use diversign_hands::{models, BackendKind, ModelKind};
use std::path::Path;

fn open(name: &str) -> RgbImage {
    diversign_media::image::open(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(name))
        .unwrap()
}

fn tracker(parallel_hands: bool) -> HandTracker {
    let mdir = models::default_dir();
    models::verify(&mdir).unwrap_or_else(|e| panic!("{e}"));
    // As a run has it: palm detection every fifth frame while fewer than two hands are tracked;
    // `parallel_hands`: two tracked hands cropped and run on a core each.
    let opts = Options { redetect_every: 5, parallel_hands, ..Options::default() };
    diversign_hands::open(&mdir, ModelKind::Full, BackendKind::LiteRt, opts).unwrap()
}

/// A lazy view that counts the frames it was read on.
struct Counting<'a, 'b>(&'a mut (dyn LazyImage + 'b), &'a mut usize);

impl LazyImage for Counting<'_, '_> {
    fn size(&self) -> (u32, u32) {
        self.0.size()
    }
    fn get(&mut self) -> &RgbImage {
        *self.1 += 1;
        self.0.get()
    }
    fn regions(&mut self, boxes: &[diversign_core::image::PixelBox]) -> &RgbImage {
        *self.1 += 1;
        self.0.regions(boxes)
    }
}

/// `img` above its mirror image: two hands, a left and a right.
fn above_its_mirror(img: &RgbImage) -> RgbImage {
    let w = img.width as usize;
    let mut data = img.data.clone();
    for row in img.data.chunks_exact(w * 3) {
        data.extend(row.chunks_exact(3).rev().flatten());
    }
    RgbImage::new(img.width, 2 * img.height, data).unwrap()
}

/// A lazy view made whole whatever region is asked for (the reference).
struct Whole<'a, 'b>(&'a mut (dyn LazyImage + 'b));

impl LazyImage for Whole<'_, '_> {
    fn size(&self) -> (u32, u32) {
        self.0.size()
    }
    fn get(&mut self) -> &RgbImage {
        self.0.get()
    }
}

/// Whether `img` still holds pixels of the check's magenta (parts never made).
fn partly_made(img: &RgbImage) -> bool {
    img.data.chunks_exact(3).any(|p| p == [255, 0, 255])
}

#[test]
fn a_frame_made_where_it_is_read_gives_the_hands_of_the_whole_frame() {
    let clip: Vec<RgbImage> = (0..30).map(|i| open(&format!("landmarker_test_video/{i:04}.jpg"))).collect();
    // Two hands in every frame: each frame above its mirror image.
    let pair: Vec<RgbImage> = clip.iter().map(above_its_mirror).collect();
    let clean = View { shot_noise: 0.0, read_noise: 0.0, ..View::new(Water::IB, 2.0) };
    for (name, view, shrink, parallel) in [
        ("clean IB 2 m", clean, 1, false),
        ("noisy IB 2 m", View::new(Water::IB, 2.0), 1, false),
        ("noisy IB 2 m, a third of the size", View::new(Water::IB, 2.0), 3, false),
        ("noisy 1C 2 m", View::new(Water::C1, 2.0), 1, false),
        ("noisy IB 2 m, two hands on a core each", View::new(Water::IB, 2.0), 1, true),
    ] {
        let frames: Vec<RgbImage> = (if parallel { &pair } else { &clip })
            .iter()
            .map(|f| render(&diversign_media::annotate::shrink(f, f.width / shrink), &view).unwrap())
            .collect();
        let (mut whole, mut lazy) = (Conditioner::new(Mode::On), Conditioner::new(Mode::On));
        whole.set_stream(true);
        lazy.set_stream(true);
        lazy.check_regions(true);
        let (mut tw, mut tl) = (tracker(parallel), tracker(parallel));
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let (mut found, mut part, mut noisy, mut fine, mut fine_read, mut two) = (0, 0, 0, 0, 0, 0);
        for (i, f) in frames.iter().enumerate() {
            let (frame, mut view) = whole.condition_views(f).unwrap();
            let mut view = view.as_mut().map(|v| Whole(v));
            tw.process_views(frame, view.as_mut().map(|v| v as &mut dyn LazyImage), &mut a).unwrap();
            let (mut frame, mut view) = lazy.condition_frame(f).unwrap();
            let mut read = view.as_mut().map(|v| Counting(v, &mut fine_read));
            tl.process_frame(&mut frame, read.as_mut().map(|v| v as &mut dyn LazyImage), &mut b).unwrap();
            assert_eq!(a, b, "{name}, frame {i}");
            found += b.len();
            two += (b.len() == 2) as usize;
            part += partly_made(lazy.last()) as usize;
            noisy += lazy.report().half_resolution as usize;
            fine += lazy.report().fine as usize;
        }
        let n = frames.len();
        eprintln!(
            "{name}: {found} hands ({two} frames with two), {part} frames made in part, {noisy} noisy, \
             fine view read {fine_read}"
        );
        assert!(found >= n / 2, "{name}: hands found in most frames ({found} in {n})");
        assert!(part >= n / 2, "{name}: most frames made only where read ({part} of {n})");
        assert_eq!(noisy, if name.starts_with("clean") { 0 } else { n }, "{name}");
        assert_eq!(fine, noisy, "{name}");
        if parallel {
            assert!(two >= n / 2, "{name}: two hands tracked together in most frames ({two} of {n})");
        }
        if shrink > 1 {
            assert!(fine_read > 0, "{name}: the small hand's crop was read from the fine view");
        }
    }
}
