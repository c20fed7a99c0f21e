//! The frame as perception saw it, for the observers that draw it (the annotator, the console's
//! video): a conditioned frame that perception only cropped (`Conditioner::condition_frame`, a
//! tracked hand's region) is made whole for an observer that asks (`Observer::wants_picture`),
//! the same picture as conditioning the whole frame gives; for the others it is not made, and
//! the frame still says it was conditioned. Real photos in SIMULATED water.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use diversign_core::image::{LazyImage, PixelBox, RgbImage};
use diversign_core::{Timestamp, Vocabulary};
use diversign_enhance::water::{render, View, Water};
use diversign_enhance::{Conditioner, Mode};
use diversign_hands::landmark::HandLandmarks;
use diversign_hands::HandsError;
use diversign_media::{Frame, FrameSource, SourceSpec};
use diversign_pipeline::{Config, FrameEvent, Observer, Perception, Pipeline, PipelineError};
use diversign_recognize::RefSet;
use diversign_vehicle::sink::LogSink;
use diversign_vehicle::Profile;
use std::collections::VecDeque;
use std::path::Path;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// Three real photos in noisy pool water, one per frame.
fn frames() -> Vec<RgbImage> {
    ["sparrow/peace/0.jpg", "sparrow/open_palm/0.jpg", "sparrow/horns/0.jpg"]
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let img =
                diversign_media::image::open(&root().join("crates/hands/tests/fixtures").join(p)).unwrap();
            render(&img, &View { seed: i as u64, ..View::new(Water::IB, 2.0) }).unwrap()
        })
        .collect()
}

struct Source(VecDeque<Frame>);

impl FrameSource for Source {
    fn next_frame(&mut self) -> Option<Frame> {
        self.0.pop_front()
    }
    fn len_hint(&self) -> Option<usize> {
        Some(self.0.len())
    }
}

/// Perception that crops one small region of the frame, as a tracked hand does, and sees no hand.
struct Cropper;

impl Perception for Cropper {
    fn process_into(&mut self, _image: &RgbImage, out: &mut Vec<HandLandmarks>) -> Result<(), HandsError> {
        out.clear();
        Ok(())
    }
    fn process_frame(
        &mut self,
        frame: &mut dyn LazyImage,
        _fine: Option<&mut dyn LazyImage>,
        out: &mut Vec<HandLandmarks>,
    ) -> Result<(), HandsError> {
        frame.regions(&[PixelBox { x0: 10, y0: 10, x1: 40, y1: 40 }]);
        out.clear();
        Ok(())
    }
    fn reset(&mut self) {}
    fn request_detection(&mut self) {}
    fn backend_name(&self) -> &str {
        "cropper"
    }
}

struct Pictures {
    wants: bool,
    seen: Vec<(bool, Option<RgbImage>)>,
}

impl Observer for Pictures {
    fn wants_picture(&self) -> bool {
        self.wants
    }
    fn frame(&mut self, f: &FrameEvent) -> Result<(), PipelineError> {
        self.seen.push((f.enhanced, f.seen.cloned()));
        Ok(())
    }
}

fn run(wants: bool) -> Vec<(bool, Option<RgbImage>)> {
    let source = frames()
        .into_iter()
        .enumerate()
        .map(|(i, image)| Frame {
            t: Timestamp::from_micros(i as i64 * 100_000),
            image: Some(image),
            name: format!("{i}"),
            error: None,
            stalled: false,
        })
        .collect();
    let mut config = Config::new(SourceSpec::Image("three photos in water".into()));
    config.enhance = Mode::On;
    let mut pipeline = Pipeline::with_parts(
        config,
        Vocabulary::load(&root().join("data/vocabulary.csv")).unwrap(),
        RefSet::load(&root().join("data/refset/default.csv")).unwrap(),
        Box::new(Source(source)),
        Box::new(Cropper),
        Box::new(LogSink::new(Box::new(std::io::sink()), Profile::default())),
    );
    let mut pictures = Pictures { wants, seen: Vec::new() };
    while pipeline.step(&mut [&mut pictures]).unwrap() {}
    pictures.seen
}

#[test]
fn an_observer_that_draws_gets_the_whole_conditioned_frame_and_the_others_none() {
    // The pictures conditioning the whole frames gives, a stream as a run's.
    let mut whole = Conditioner::new(Mode::On);
    whole.set_stream(true);
    let expected: Vec<RgbImage> = frames().iter().map(|f| whole.condition(f).unwrap().clone()).collect();
    assert!(whole.report().half_resolution, "noisy frames: composed at half resolution");
    let drawn = run(true);
    assert_eq!(drawn.len(), expected.len());
    for (i, ((enhanced, seen), want)) in drawn.iter().zip(&expected).enumerate() {
        let seen = seen.as_ref().unwrap_or_else(|| panic!("frame {i}: no picture"));
        assert!(*enhanced);
        assert!(seen == want, "frame {i}: the picture is not the whole conditioned frame");
    }
    let not_drawn = run(false);
    assert_eq!(not_drawn.len(), expected.len());
    assert!(not_drawn.iter().all(|(enhanced, seen)| *enhanced && seen.is_none()));
}
