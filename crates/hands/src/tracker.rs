//! The hands graph (MediaPipe HandLandmarkTrackingCpu): palm detection only when fewer than
//! `max_hands` hands are tracked (always, in image mode), association of palm ROIs with the ROIs
//! carried over from the previous frame's landmarks (IoU > 0.5 replaces), the landmark model on
//! each ROI, and the next frame's ROI from this frame's landmarks.

use crate::landmark::{HandLandmarker, HandLandmarks};
use crate::palm::PalmDetector;
use crate::roi::{rect_from_landmarks, NormRect};
use crate::{image::RgbImage, HandsError};
use std::time::{Duration, Instant};

/// Graph options, with MediaPipe's defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Most hands to detect and track (MediaPipe `max_num_hands`, default 2).
    pub max_hands: usize,
    /// Image mode: every image independent, palm detection each time (`static_image_mode`).
    pub static_image_mode: bool,
    /// Palm score threshold (`min_detection_confidence`, 0.5).
    pub min_detection_confidence: f32,
    /// Hand presence threshold (`min_tracking_confidence`, 0.5).
    pub min_tracking_confidence: f32,
    /// CPU threads per model (LiteRT; tract runs single-threaded).
    pub threads: usize,
    /// Video mode with fewer than `max_hands` tracked: run palm detection on every n-th frame
    /// only (1 = every frame, as MediaPipe does), or sooner when [`HandTracker::request_detection`]
    /// asks for it.
    pub redetect_every: u32,
    /// With two hands tracked, run their landmark models side by side on two cores (two extra
    /// single-threaded LiteRT models). Off by default: on 2 cores a 2-thread model is as fast.
    pub parallel_hands: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_hands: 2,
            static_image_mode: false,
            min_detection_confidence: 0.5,
            min_tracking_confidence: 0.5,
            threads: 1,
            redetect_every: 1,
            parallel_hands: false,
        }
    }
}

const ASSOCIATION_IOU: f32 = 0.5;

/// Time spent per stage on the last frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// Letterbox into the palm tensor.
    pub palm_prep: Duration,
    /// Palm model.
    pub palm_model: Duration,
    /// Decode + NMS + ROI.
    pub palm_post: Duration,
    /// Landmark crops.
    pub crop: Duration,
    /// Landmark model runs.
    pub landmark_model: Duration,
    /// Projection, tracking ROI, association.
    pub post: Duration,
    /// Whether palm detection ran.
    pub palm_ran: bool,
}

/// Palm detector + landmark model + tracking state.
pub struct HandTracker {
    palm: PalmDetector,
    landmarker: HandLandmarker,
    /// Two single-threaded landmark models that run side by side when two hands are tracked
    /// (`parallel_hands`, LiteRT, `max_hands` ≥ 2).
    pair: Option<Box<[HandLandmarker; 2]>>,
    options: Options,
    prev: Vec<NormRect>,
    since_detection: u32,
    detect_now: bool,
    /// Stage timings of the last frame.
    pub times: StageTimes,
}

/// Keeps `rects` free of overlaps above the threshold: each new rect replaces the ones it overlaps.
pub fn associate(rects: impl IntoIterator<Item = NormRect>) -> Vec<NormRect> {
    let mut out: Vec<NormRect> = Vec::new();
    for r in rects {
        out.retain(|e| e.iou(&r) <= ASSOCIATION_IOU);
        out.push(r);
    }
    out
}

impl HandTracker {
    /// A tracker from the two models.
    pub fn new(palm: PalmDetector, landmarker: HandLandmarker, options: Options) -> Self {
        HandTracker {
            palm,
            landmarker,
            pair: None,
            options,
            prev: Vec::new(),
            since_detection: 0,
            detect_now: false,
            times: StageTimes::default(),
        }
    }

    /// The options.
    pub fn options(&self) -> Options {
        self.options
    }

    /// The backend's name.
    pub fn backend_name(&self) -> &'static str {
        self.palm.backend_name()
    }

    /// Adds the pair of single-threaded landmark models used for two hands at once.
    pub fn with_parallel_pair(mut self, a: HandLandmarker, b: HandLandmarker) -> Self {
        self.pair = Some(Box::new([a, b]));
        self
    }

    /// Forgets the tracked hands (next frame runs palm detection).
    pub fn reset(&mut self) {
        self.prev.clear();
        self.since_detection = 0;
    }

    /// Asks for palm detection on the next frame (for example when the tracked hand's pose
    /// suggests a two-hand gesture is forming), whatever the cadence.
    pub fn request_detection(&mut self) {
        self.detect_now = true;
    }

    /// Processes one image or frame.
    pub fn process(&mut self, img: &RgbImage) -> Result<Vec<HandLandmarks>, HandsError> {
        let mut t = StageTimes::default();
        let prev: Vec<NormRect> =
            if self.options.static_image_mode { Vec::new() } else { std::mem::take(&mut self.prev) };
        let mut palm_rects = Vec::new();
        // Re-detection cadence: with no hand tracked, or in image mode, always detect.
        let due = prev.is_empty()
            || self.detect_now
            || self.since_detection + 1 >= self.options.redetect_every.max(1);
        if prev.len() < self.options.max_hands && due {
            self.since_detection = 0;
            self.detect_now = false;
            t.palm_ran = true;
            let s = Instant::now();
            let pad = self.palm.prepare(img);
            t.palm_prep = s.elapsed();
            let s = Instant::now();
            let mut dets = self.palm.infer(pad, self.options.min_detection_confidence)?;
            t.palm_model = s.elapsed();
            let s = Instant::now();
            dets.truncate(self.options.max_hands);
            palm_rects = dets.iter().map(|d| d.to_roi(img.width, img.height)).collect();
            t.palm_post = s.elapsed();
        } else {
            self.since_detection = self.since_detection.saturating_add(1);
        }
        let s = Instant::now();
        let rects = associate(palm_rects.into_iter().chain(prev));
        t.post += s.elapsed();
        let mut hands = Vec::with_capacity(rects.len());
        let min_presence = self.options.min_tracking_confidence;
        match (&mut self.pair, rects.as_slice()) {
            (Some(pair), [r0, r1]) => {
                // Two hands: one core each, crop and model.
                let s = Instant::now();
                let [a, b] = &mut **pair;
                let (ha, hb) = std::thread::scope(|sc| {
                    let other = sc.spawn(|| {
                        let pad = b.prepare(img, r1);
                        b.infer(r1, pad, min_presence)
                    });
                    let pad = a.prepare(img, r0);
                    let ha = a.infer(r0, pad, min_presence);
                    let hb = other
                        .join()
                        .unwrap_or_else(|_| Err(HandsError::Inference("landmark thread panicked".into())));
                    (ha, hb)
                });
                t.landmark_model += s.elapsed();
                hands.extend(ha?);
                hands.extend(hb?);
            }
            _ => {
                for r in &rects {
                    let s = Instant::now();
                    let pad = self.landmarker.prepare(img, r);
                    t.crop += s.elapsed();
                    let s = Instant::now();
                    let h = self.landmarker.infer(r, pad, min_presence)?;
                    t.landmark_model += s.elapsed();
                    hands.extend(h);
                }
            }
        }
        let s = Instant::now();
        if !self.options.static_image_mode {
            self.prev =
                hands.iter().map(|h| rect_from_landmarks(&h.landmarks, img.width, img.height)).collect();
        }
        t.post += s.elapsed();
        self.times = t;
        Ok(hands)
    }
}
