//! The hands graph (MediaPipe HandLandmarkTrackingCpu): palm detection only when fewer than
//! `max_hands` hands are tracked (always, in image mode), association of palm ROIs with the ROIs
//! carried over from the previous frame's landmarks (IoU > 0.5 replaces), the landmark model on
//! each ROI, and the next frame's ROI from this frame's landmarks.

use crate::landmark::{HandLandmarker, HandLandmarks};
use crate::palm::PalmDetector;
use crate::roi::{rect_from_landmarks, NormRect};
use crate::{image::RgbImage, HandsError};
use diversign_core::image::{LazyImage, Made, PixelBox};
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
    /// Which detected hands to track when more than `max_hands` are in view.
    pub selection: Selection,
    /// The models' arithmetic (int8 with LiteRT only).
    pub precision: crate::Precision,
    /// The small-hand search's zoom levels ([`crate::search`]); off: MediaPipe's graph exactly.
    pub search: crate::search::Zooms,
    /// Palm score threshold in the search's windows (they see more clutter up close than the
    /// whole frame does).
    pub search_min_score: f32,
    /// Hand presence threshold of a hand that only the search's windows found.
    pub search_min_presence: f32,
    /// Image mode: only the windows holding an anchor of the whole frame's pass that scored at
    /// least this (far below the detection threshold: where a small hand shows faintly); 0: every
    /// window.
    pub search_guide: f32,
    /// Video mode: the windows a palm pass runs while no hand is tracked and the whole frame's
    /// pass found none (one otherwise): nothing else is spent on such a frame, so the search
    /// covers the frame sooner within the cost of a frame with a hand ([`crate::search`]).
    pub search_idle_windows: u32,
    /// With no hand found, look for a person (a diver) every this many frames (image mode: on
    /// every image without a hand); 0: never. Needs [`HandTracker::with_person`].
    pub person_every: u32,
    /// Hands from the body while fewer than `max_hands` are found on a palm pass: the person
    /// detector, the pose landmark model and a hand region from each wrist ([`crate::body`]);
    /// the regions' hands need `search_min_presence`. Needs [`HandTracker::with_body`].
    pub body_hands: bool,
}

/// Which hands to track when palm detection finds more than `max_hands` (several people in view).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Selection {
    /// The largest hand and a partner of similar size within reach (the closest person).
    // The diver: the largest hand and, for a second hand, the largest one that can belong to the
    // same person — similar in size (ratio ≥ PAIR_SIZE_RATIO) and within PAIR_REACH hand sizes.
    // Hands tracked from earlier frames compete too: a tracked hand that does not pair with the
    // largest hand in view is dropped.
    LargestPair,
    /// MediaPipe's rule: the most confident palms.
    // The default of the library and of `diversign hands`, for parity with MediaPipe.
    #[default]
    Confidence,
}

impl Selection {
    /// The name users give it (`largest-pair`, `confidence`).
    pub fn as_str(self) -> &'static str {
        match self {
            Selection::LargestPair => "largest-pair",
            Selection::Confidence => "confidence",
        }
    }

    /// Parses `confidence` or `largest-pair` (also `largest`).
    pub fn parse(s: &str) -> Option<Selection> {
        match s {
            "confidence" => Some(Selection::Confidence),
            "largest-pair" | "largest" => Some(Selection::LargestPair),
            _ => None,
        }
    }
}

/// Under [`Selection::LargestPair`], with every slot tracked, palm detection still runs every this
/// many frames to see whether a closer person (the diver) has come into view (1 s at 30 fps).
pub const FULL_RECHECK: u32 = 30;

/// Two hands of one person differ in apparent size by at most this ratio (smaller / larger).
pub const PAIR_SIZE_RATIO: f32 = 0.5;
/// Two hands of one person are at most this many hand-ROI sizes apart (centre to centre; an ROI
/// is ≈ 2.6 palm widths, so this is about an arm span).
pub const PAIR_REACH: f32 = 6.0;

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
            selection: Selection::Confidence,
            precision: crate::Precision::Float,
            search: crate::search::Zooms::OFF,
            search_min_score: crate::search::MIN_SCORE,
            search_min_presence: crate::search::MIN_PRESENCE,
            search_guide: crate::search::GUIDE,
            search_idle_windows: crate::search::IDLE_WINDOWS,
            person_every: 0,
            body_hands: false,
        }
    }
}

const ASSOCIATION_IOU: f32 = 0.5;
/// A hand region from the body overlapping a hand found already by more than this is that hand.
const BODY_SAME_HAND_IOU: f32 = 0.3;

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
    /// Small-hand search windows run (prepare, model and decode included in `search`).
    pub search_windows: u32,
    /// Time in the small-hand search.
    pub search: Duration,
    /// Whether the person detector ran (no hand found, and its turn).
    pub person_ran: bool,
    /// Time in the person detector.
    pub person: Duration,
    /// Hand regions the body gave (hands from the body), and the time it took (person
    /// detector included when it ran for it).
    pub body_regions: u32,
    /// See `body_regions`.
    pub body: Duration,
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
    /// Buffers kept between frames so that tracking allocates nothing.
    palm_rects: Vec<NormRect>,
    rects: Vec<NormRect>,
    since_detection: u32,
    detect_now: bool,
    /// The small-hand search's windows for frames of `windows_for` (width, height), and their
    /// order in video mode.
    windows: Vec<crate::image::PixelRect>,
    windows_for: (u32, u32),
    schedule: crate::search::Schedule,
    /// Video mode: where hands were lost since the last search (centres, normalised; the latest
    /// `max_hands`), for the schedule to look there.
    lost: Vec<[f32; 2]>,
    /// This palm pass's windows (kept between frames).
    picks: Vec<usize>,
    /// The last frame's size at the source's full resolution (the fine view's when there is one:
    /// a noisy frame is conditioned at half resolution).
    source_size: (u32, u32),
    /// This frame's hand ROIs that only the search found (kept between frames: no allocation).
    searched: Vec<NormRect>,
    /// This frame's regions of hands tracked from the last frame (video mode; kept between frames).
    tracked: Vec<NormRect>,
    /// This frame's whole-frame hand ROIs with a window's surer view of the same palm, tried
    /// when the first gives no hand ([`crate::search::Alternate`]; kept between frames).
    alternates: Vec<(NormRect, NormRect)>,
    /// The pixels this frame's crops read (kept: no allocation while tracking).
    boxes: Vec<PixelBox>,
    /// The whole frame's faint palm evidence, for a guided search (kept between frames).
    hot: Vec<[f32; 2]>,
    /// Stage timings of the last frame.
    pub times: StageTimes,
    /// The runtime's worker threads, one list per model (palm, landmark), for `pin_threads`.
    workers: Vec<Vec<i32>>,
    /// What `pin_threads` did.
    pinned: Option<crate::affinity::Pinned>,
    /// Why the backend is not the one asked for (`auto` fell back to tract), for the user.
    pub backend_note: Option<String>,
    /// The person detector, when loaded, what it last saw while no hand was found, and the frames
    /// since it last ran.
    person: Option<crate::pose::PersonDetector>,
    person_seen: Option<crate::pose::PersonSeen>,
    since_person: u32,
    /// The pose landmark and re-crop models (hands from the body), and their regions of this
    /// frame (kept between frames: no allocation).
    body: Option<crate::body::BodyHands>,
    body_rois: Vec<NormRect>,
    /// The person the body's search saw on this frame, if it ran (the person detector is then
    /// not run again for the "diver in view" report).
    body_person: Option<Option<crate::pose::PersonSeen>>,
    /// Why the person detector is not there although `person_every` asks for it, for the user.
    pub person_note: Option<String>,
}

/// The share of a tracked hand's landmark region's side the hand itself takes, about
/// (MediaPipe's region is the hand's box enlarged twice; [`HandTracker::hand_regions`]).
const HAND_OF_REGION: f32 = 0.6;
/// Pixels around a tracked hand's box in [`HandTracker::hand_regions`]: the most a hand moves
/// between frames that a stream's average follows (the conditioner's `temporal::MAX_SHIFT`;
/// this crate does not depend on the conditioner).
const FOLLOW_MARGIN_PX: f32 = 6.0;

/// The hand's own box in a landmark region `r` of a `w` × `h` image, pixels (clipped to the
/// image): the region's box (rotation included) shrunk to [`HAND_OF_REGION`] of
/// its side about its centre, with [`FOLLOW_MARGIN_PX`] on every side.
fn hand_box_of_region(r: &NormRect, w: u32, h: u32) -> PixelBox {
    let (w, h) = (w as f32, h as f32);
    let (c, s) = (r.rotation.cos().abs(), r.rotation.sin().abs());
    let (rw, rh) = (r.width * w, r.height * h);
    let half = [
        (rw * c + rh * s) * 0.5 * HAND_OF_REGION + FOLLOW_MARGIN_PX,
        (rw * s + rh * c) * 0.5 * HAND_OF_REGION + FOLLOW_MARGIN_PX,
    ];
    let (cx, cy) = (r.x_center * w, r.y_center * h);
    let clip = |v: f32, n: f32| if v.is_finite() { v.round().clamp(0.0, n) as u32 } else { 0 };
    PixelBox {
        x0: clip(cx - half[0], w),
        y0: clip(cy - half[1], h),
        x1: clip(cx + half[0], w),
        y1: clip(cy + half[1], h),
    }
}

/// A tracked hand region smaller than this (pixels of the source at full resolution, the
/// geometric mean of its sides) is small: a stream's frames are averaged while one is tracked
/// ([`HandTracker::wants_averaging`]; a 23 px hand's region is about 60 px, a 48 px hand's about
/// 120).
pub const SMALL_TRACKED_PX: f32 = 112.0;

/// A hand region smaller than this (pixels of the fine view, the geometric mean of its sides)
/// whose crop of the frame gives no hand is cropped from the fine view too, when there is one
/// ([`HandTracker::process_views`]): half the landmark model's input, under which a
/// half-resolution frame's crop is scaled up more than 4×.
pub const FINE_BELOW_PX: f32 = 112.0;

/// The landmark model's result on region `r` from the frame (`first`), or — when that gave no
/// hand and `r` is small in the fine view ([`FINE_BELOW_PX`]) — from the fine view. So every hand
/// the frame gives is kept as it is, and the fine view only adds (the other order, and the search's
/// windows in the fine view, found more on the development photos and lost hands on the held-out
/// ones: docs/perception.md).
fn other_view(
    lm: &mut HandLandmarker,
    fine: &mut Fine<'_>,
    r: &NormRect,
    first: Result<Option<HandLandmarks>, HandsError>,
    min_presence: f32,
) -> Result<Option<HandLandmarks>, HandsError> {
    match first? {
        None if fine.small(r) => match fine.get() {
            Some(f) => {
                let pad = lm.prepare(f, r);
                lm.infer(r, pad, min_presence)
            }
            None => Ok(None),
        },
        h => Ok(h),
    }
}

/// The landmark model on region `r`: the frame's crop, then the fine view's ([`other_view`]).
fn look(
    lm: &mut HandLandmarker,
    img: &RgbImage,
    fine: &mut Fine<'_>,
    r: &NormRect,
    min_presence: f32,
) -> Result<Option<HandLandmarks>, HandsError> {
    let pad = lm.prepare(img, r);
    let first = lm.infer(r, pad, min_presence);
    other_view(lm, fine, r, first, min_presence)
}

/// A frame's fine view, made the first time something asks for it: whole for the search's
/// windows, or where the frame's small hand regions ([`Fine::want`]) crop it.
struct Fine<'a> {
    lazy: Option<&'a mut dyn LazyImage>,
    made: Option<&'a RgbImage>,
    size: Option<(u32, u32)>,
    boxes: Vec<PixelBox>,
}

impl<'a> Fine<'a> {
    fn new(lazy: Option<&'a mut dyn LazyImage>) -> Fine<'a> {
        let size = lazy.as_ref().map(|l| l.size());
        Fine { lazy, made: None, size, boxes: Vec::new() }
    }

    /// A view made already (or none), for a landmark thread of its own.
    fn ready(made: Option<&'a RgbImage>, size: Option<(u32, u32)>) -> Fine<'a> {
        Fine { lazy: None, made, size, boxes: Vec::new() }
    }

    /// Region `r` may be cropped from the view (if small in it): its pixels are to be made.
    fn want(&mut self, r: &NormRect) {
        if let (true, Some((w, h))) = (self.small(r), self.size) {
            self.boxes.push(crate::landmark::crop_box(r, w, h));
        }
    }

    /// Whether region `r` is small in the fine view (false without one).
    fn small(&self, r: &NormRect) -> bool {
        self.size.is_some_and(|(w, h)| px_size(r, w, h) < FINE_BELOW_PX)
    }

    /// The whole view (for the search's windows), made now if not yet.
    fn whole(&mut self) -> Option<&'a RgbImage> {
        if self.made.is_none() {
            self.made = self.lazy.take().map(|l| l.get());
        }
        self.made
    }

    fn get(&mut self) -> Option<&'a RgbImage> {
        if self.made.is_none() {
            let boxes = &self.boxes;
            self.made = self.lazy.take().map(|l| l.regions(boxes));
        }
        self.made
    }
}

/// Size of a rect in pixels: the geometric mean of its sides.
fn px_size(r: &NormRect, w: u32, h: u32) -> f32 {
    (r.width * w as f32 * r.height * h as f32).max(0.0).sqrt()
}

/// Whether two hand rects can be one person's two hands (see [`Selection::LargestPair`]).
fn pairs(a: &NormRect, b: &NormRect, w: u32, h: u32) -> bool {
    let (sa, sb) = (px_size(a, w, h), px_size(b, w, h));
    let (lo, hi) = (sa.min(sb), sa.max(sb));
    let dx = (a.x_center - b.x_center) * w as f32;
    let dy = (a.y_center - b.y_center) * h as f32;
    hi > 0.0 && lo / hi >= PAIR_SIZE_RATIO && (dx * dx + dy * dy).sqrt() <= PAIR_REACH * hi
}

/// The diver's hands among freshly detected rects and rects tracked from the previous frame:
/// returns the detected rects to use and the tracked rects to keep (see
/// [`Selection::LargestPair`]). A detection overlapping a tracked hand is that hand.
pub fn select_largest_pair(
    detected: Vec<NormRect>,
    tracked: Vec<NormRect>,
    max_hands: usize,
    w: u32,
    h: u32,
) -> (Vec<NormRect>, Vec<NormRect>) {
    // Candidates: (rect, tracked?) — detections that are a tracked hand are folded into it.
    let mut cands: Vec<(NormRect, bool)> = tracked.iter().map(|r| (*r, true)).collect();
    for d in detected {
        if !tracked.iter().any(|t| t.iou(&d) > ASSOCIATION_IOU) {
            cands.push((d, false));
        }
    }
    cands.sort_by(|a, b| px_size(&b.0, w, h).total_cmp(&px_size(&a.0, w, h)));
    let mut chosen: Vec<(NormRect, bool)> = Vec::with_capacity(max_hands);
    if let Some(&anchor) = cands.first() {
        if max_hands > 0 {
            chosen.push(anchor);
        }
        for c in cands.iter().skip(1) {
            if chosen.len() >= max_hands {
                break;
            }
            if pairs(&anchor.0, &c.0, w, h) && chosen.iter().all(|k| k.0.iou(&c.0) <= ASSOCIATION_IOU) {
                chosen.push(*c);
            }
        }
    }
    // Keep the tracked hands that a chosen detection overlaps, so association can refresh them.
    let keep_tracked = chosen.iter().filter(|c| c.1).map(|c| c.0).collect();
    let new = chosen.iter().filter(|c| !c.1).map(|c| c.0).collect();
    (new, keep_tracked)
}

/// The landmark model's result on region `r` (`first`, from its first view; its second view
/// tried when that gave no hand, [`other_view`], with `r`'s presence bar `min_presence_r`), or —
/// when neither gave a hand and a window saw the same palm surer ([`crate::search::Alternate`]) —
/// its result on that view's region, which needs the search's presence bar `min_presence`.
#[allow(clippy::too_many_arguments)] // the region's views, its result and the two bars
fn second_try(
    lm: &mut HandLandmarker,
    img: &RgbImage,
    fine: &mut Fine<'_>,
    r: &NormRect,
    first: Result<Option<HandLandmarks>, HandsError>,
    min_presence_r: f32,
    alternates: &[(NormRect, NormRect)],
    min_presence: f32,
) -> Result<Option<HandLandmarks>, HandsError> {
    match (other_view(lm, fine, r, first, min_presence_r)?, alternates.iter().find(|(p, _)| p == r)) {
        (None, Some((_, alt))) => look(lm, img, fine, alt, min_presence),
        (h, _) => Ok(h),
    }
}

/// Records a hand lost where region `r` was, keeping the latest `max` in `lost` (centres,
/// normalised) for the small-hand search to look there first.
fn push_lost(lost: &mut Vec<[f32; 2]>, max: usize, r: &NormRect) {
    if lost.len() >= max {
        lost.remove(0);
    }
    lost.push([r.x_center, r.y_center]);
}

/// Drops the hands found again whose landmarks are a hand kept already
/// ([`crate::search::same_hand`]), in three ranks: the hands tracked from the last frame (their
/// region in `tracked`) are kept as they are; a new palm's hand that is one of them, the same
/// handedness too, is dropped (video mode with the search on: `tracked` is empty otherwise); then the hands the search found
/// (their region in `searched`: windows or the body) in order, each dropped when it is a hand
/// kept already. The whole frame's new palms are otherwise MediaPipe's, as they are. Runs on
/// frames where the search's windows or the body gave a region (with `--search off`, the body's
/// hands too), or where there are more hands than tracked ones.
fn drop_duplicates(hands: &mut Vec<HandLandmarks>, searched: &[NormRect], tracked: &[NormRect]) {
    let rank = |h: &HandLandmarks| {
        if tracked.contains(&h.roi) {
            0
        } else if searched.contains(&h.roi) {
            2
        } else {
            1
        }
    };
    let ranks: Vec<u8> = hands.iter().map(rank).collect();
    let mut keep: Vec<bool> = ranks.iter().map(|&r| r == 0).collect();
    for pass in [1, 2] {
        for i in 0..hands.len() {
            if ranks[i] != pass {
                continue;
            }
            // A new palm's hand is a tracked hand when their boxes overlap as one hand's and the
            // model calls them the same hand (a two-hand gesture's hands, side by side or
            // overlapping, are a left and a right); the search's copies by their boxes alone.
            let kept = |j: usize| {
                keep[j]
                    && (pass == 2 || (ranks[j] == 0 && hands[j].handedness == hands[i].handedness))
                    && crate::search::same_hand(&hands[j].landmarks, &hands[i].landmarks)
            };
            keep[i] = !(0..hands.len()).any(kept);
        }
    }
    let mut k = keep.into_iter();
    hands.retain(|_| k.next().unwrap_or(true));
}

/// Fills `out` (cleared first, its buffer reused) with `rects` kept free of overlaps above the
/// threshold: each new rect replaces the ones it overlaps.
pub fn associate(out: &mut Vec<NormRect>, rects: impl IntoIterator<Item = NormRect>) {
    out.clear();
    for r in rects {
        out.retain(|e| e.iou(&r) <= ASSOCIATION_IOU);
        out.push(r);
    }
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
            palm_rects: Vec::new(),
            rects: Vec::new(),
            since_detection: 0,
            detect_now: false,
            windows: Vec::new(),
            windows_for: (0, 0),
            schedule: Default::default(),
            lost: Vec::new(),
            picks: Vec::new(),
            source_size: (0, 0),
            searched: Vec::new(),
            tracked: Vec::new(),
            alternates: Vec::new(),
            boxes: Vec::new(),
            hot: Vec::new(),
            times: StageTimes::default(),
            workers: Vec::new(),
            pinned: None,
            backend_note: None,
            person: None,
            person_seen: None,
            since_person: u32::MAX,
            person_note: None,
            body: None,
            body_rois: Vec::new(),
            body_person: None,
        }
    }

    /// Adds the pose landmark and re-crop models (hands from the body: `body_hands`).
    pub fn with_body(mut self, body: crate::body::BodyHands) -> Self {
        self.body = Some(body);
        self
    }

    /// Hands from the body on this frame ([`crate::body`]): while fewer than `max_hands` hands
    /// are found or tracked, the best person's hand regions that are not a hand found already go
    /// into `rects` and `searched` (they need the search's presence bar).
    fn body_search(
        &mut self,
        img: &RgbImage,
        have: usize,
        rects: &mut Vec<NormRect>,
        t: &mut StageTimes,
    ) -> Result<(), HandsError> {
        let (Some(person), Some(body)) = (self.person.as_mut(), self.body.as_mut()) else { return Ok(()) };
        if !self.options.body_hands || have >= self.options.max_hands {
            return Ok(());
        }
        let s = Instant::now();
        let best = person.detect(img, crate::pose::MIN_SCORE)?.into_iter().next();
        self.body_person = Some(best.map(|d| crate::pose::PersonSeen::new(&d, img.width, img.height)));
        if let Some(d) = best {
            body.hand_rois(img, &d, &mut self.body_rois)?;
            for r in &self.body_rois {
                if have + t.body_regions as usize >= self.options.max_hands {
                    break;
                }
                if rects.iter().chain(&self.prev).all(|e| e.iou(r) <= BODY_SAME_HAND_IOU) {
                    rects.push(*r);
                    self.searched.push(*r);
                    t.body_regions += 1;
                }
            }
        }
        t.body = s.elapsed();
        Ok(())
    }

    /// Adds the person detector, run as `person_every` says while no hand is found.
    pub fn with_person(mut self, person: crate::pose::PersonDetector) -> Self {
        self.person = Some(person);
        self
    }

    /// A person in view while no hand is found: what the person detector saw on its last run, as
    /// long as no hand has been found since (`None` with a hand in view, or with the detector off).
    pub fn person(&self) -> Option<crate::pose::PersonSeen> {
        self.person_seen
    }

    /// Records the runtime's worker threads, one list per model (see [`crate::affinity`]).
    pub fn with_workers(mut self, workers: Vec<Vec<i32>>) -> Self {
        self.workers = workers;
        self
    }

    /// Pins the models' worker threads to CPUs of their own and, from then on, holds the thread
    /// that calls `process` on the remaining CPU while a frame is processed (see
    /// [`crate::affinity`]); `None` when there is nothing to pin (tract, one thread per model, or a
    /// single CPU).
    pub fn pin_threads(&mut self) -> Result<Option<&crate::affinity::Pinned>, HandsError> {
        self.pinned = crate::affinity::pin(&self.workers)?;
        Ok(self.pinned.as_ref())
    }

    /// What [`HandTracker::pin_threads`] did, if it pinned anything.
    pub fn pinned(&self) -> Option<&crate::affinity::Pinned> {
        self.pinned.as_ref()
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

    /// Sets which hands to track when more are in view than `max_hands`.
    pub fn set_selection(&mut self, selection: Selection) {
        self.options.selection = selection;
    }

    /// Sets the small-hand search's zoom levels (off: MediaPipe's graph exactly) and starts it
    /// again: the first window next, no hand lost (a new clip).
    pub fn set_search(&mut self, zooms: crate::search::Zooms) {
        self.options.search = zooms;
        self.windows_for = (0, 0);
        self.lost.clear();
    }

    /// Turns hands from the body on or off (it needs [`HandTracker::with_body`] to do anything).
    pub fn set_body_hands(&mut self, on: bool) {
        self.options.body_hands = on;
    }

    /// Whether the next frame may look for hands beyond those tracked: the small-hand search is
    /// on and fewer hands than `max_hands` are tracked (image mode: always, with the search on).
    pub fn searching(&self) -> bool {
        !self.options.search.is_off() && self.prev.len() < self.options.max_hands
    }

    /// Whether averaging a stream's frames can help the next frame: the small-hand search is on
    /// and the tracker is searching ([`HandTracker::searching`]) or tracks a small hand — its
    /// region under [`SMALL_TRACKED_PX`] of the source's full resolution, whose crop the landmark
    /// model sees scaled up, noise and all (docs/perception.md "Averaging over frames"). With
    /// `--search off` never: MediaPipe's graph, frame by frame.
    pub fn wants_averaging(&self) -> bool {
        let (w, h) = (self.source_size.0 as f32, self.source_size.1 as f32);
        let small = |r: &NormRect| (r.width * w * r.height * h).sqrt() < SMALL_TRACKED_PX;
        self.searching() || (!self.options.search.is_off() && self.prev.iter().any(small))
    }

    /// Where the tracked hands are expected in the next frame, as boxes in the pixels of an
    /// image of `size` (the frame the conditioner averages; the regions are kept normalised, so
    /// whatever size perception last saw) into `out`, as many as fit; returns how many. Each is
    /// the hand itself, not its landmark region: the region's box (rotation included) shrunk to
    /// [`HAND_OF_REGION`] of its side about its centre (MediaPipe's region is about twice the
    /// hand), with [`FOLLOW_MARGIN_PX`] on every side for the hand's move since.
    pub fn hand_regions(&self, (w, h): (u32, u32), out: &mut [PixelBox]) -> usize {
        let mut n = 0;
        for (o, r) in out.iter_mut().zip(&self.prev) {
            *o = hand_box_of_region(r, w, h);
            n += 1;
        }
        n
    }

    /// Forgets the tracked hands (next frame runs palm detection); the small-hand search goes on
    /// where it was, looking first where they were (a frame lost on the way is a hand lost for
    /// a moment).
    pub fn reset(&mut self) {
        for r in self.prev.drain(..) {
            push_lost(&mut self.lost, self.options.max_hands, &r);
        }
        self.since_detection = 0;
        // A person seen before the break is not seen after it until the detector looks again.
        self.person_seen = None;
        self.since_person = u32::MAX;
    }

    /// Asks for palm detection on the next frame (for example when the tracked hand's pose
    /// suggests a two-hand gesture is forming), whatever the cadence.
    pub fn request_detection(&mut self) {
        self.detect_now = true;
    }

    /// The small-hand search on `img` ([`crate::search`]): in image mode every window; in video
    /// mode one, or `search_idle_windows` when `idle` (no hand tracked or found by the whole
    /// frame's pass), in the order of [`crate::search::Schedule`].
    /// Their palms are merged into `dets`, the surer views of palms found already into
    /// `alternates`. Returns the windows run.
    fn search(
        &mut self,
        img: &RgbImage,
        pad: (f32, f32),
        dets: &mut Vec<crate::palm::PalmDetection>,
        idle: bool,
    ) -> Result<u32, HandsError> {
        if self.windows_for != (img.width, img.height) {
            self.windows = crate::search::windows(img.width, img.height, self.options.search);
            self.windows_for = (img.width, img.height);
            self.schedule.reset();
        }
        let n = self.windows.len();
        if n == 0 {
            return Ok(0);
        }
        let (fw, fh) = (img.width as f32, img.height as f32);
        for [x, y] in self.lost.drain(..) {
            self.schedule.lost(&self.windows, x * fw, y * fh);
        }
        if self.options.static_image_mode {
            self.picks.clear();
            self.picks.extend(0..n);
        } else {
            let want = if idle { self.options.search_idle_windows as usize } else { 1 };
            self.schedule.pick(n, want, &mut self.picks);
        }
        let guided = self.options.static_image_mode && self.options.search_guide > 0.0;
        if guided {
            self.palm.hot_spots(pad, self.options.search_guide, &mut self.hot);
        }
        let mut extra = Vec::new();
        let mut ran = 0;
        for j in 0..self.picks.len() {
            let win = self.windows[self.picks[j]];
            let inside = |p: &[f32; 2]| {
                (p[0] * fw - win.cx).abs() <= win.w / 2.0 && (p[1] * fh - win.cy).abs() <= win.h / 2.0
            };
            if guided && !self.hot.iter().any(inside) {
                continue;
            }
            ran += 1;
            self.palm.prepare_window(img, &win);
            let found = self.palm.infer((0.0, 0.0), self.options.search_min_score)?;
            extra.extend(
                found
                    .into_iter()
                    .filter(|d| crate::search::whole_in(d, &win, img.width, img.height))
                    .map(|d| crate::search::to_frame(d, &win, img.width, img.height)),
            );
        }
        let (w, h) = (img.width, img.height);
        for a in crate::search::merge(dets, extra, w, h) {
            self.alternates.push((dets[a.of].to_roi(w, h), a.palm.to_roi(w, h)));
        }
        Ok(ran)
    }

    /// Processes one image or frame.
    pub fn process(&mut self, img: &RgbImage) -> Result<Vec<HandLandmarks>, HandsError> {
        let mut hands = Vec::new();
        self.process_into(img, &mut hands)?;
        Ok(hands)
    }

    /// Processes one image or frame into `hands` (cleared first). While hands are tracked (no
    /// palm detection) this allocates nothing: every buffer is kept from frame to frame.
    pub fn process_into(&mut self, img: &RgbImage, hands: &mut Vec<HandLandmarks>) -> Result<(), HandsError> {
        self.process_views(img, None, hands)
    }

    /// [`HandTracker::process_into`] with a finer view of the same frame beside `img`: under
    /// water, the stretch at full resolution, lightly denoised, beside the denoised
    /// half-resolution frame (`diversign_enhance::Conditioner::condition_views`), made only when
    /// first asked for: the small-hand search's windows look at it (on a frame with palm
    /// detection), and a hand region smaller than [`FINE_BELOW_PX`] in it whose crop of `img`
    /// gives no hand is cropped from `fine` too. The whole-frame palm pass and every other crop
    /// look at `img`, so every hand `img` gives is kept and the fine view only adds. Hands come
    /// out image-normalised, the same for either view.
    pub fn process_views(
        &mut self,
        img: &RgbImage,
        fine: Option<&mut dyn LazyImage>,
        hands: &mut Vec<HandLandmarks>,
    ) -> Result<(), HandsError> {
        self.process_frame(&mut Made(img), fine, hands)
    }

    /// [`HandTracker::process_views`] on a frame made where it is read (a conditioned frame,
    /// `diversign_enhance::Conditioner::condition_frame`): the whole frame is asked for only when
    /// something reads all of it — palm detection (with the search's windows and the body), the
    /// person detector — and a frame that only crops its tracked hands asks for their regions
    /// alone ([`crate::landmark::crop_box`]); the fine view likewise. The hands are those of
    /// the whole frame.
    pub fn process_frame(
        &mut self,
        frame: &mut dyn LazyImage,
        fine: Option<&mut dyn LazyImage>,
        hands: &mut Vec<HandLandmarks>,
    ) -> Result<(), HandsError> {
        let (w, h) = frame.size();
        let mut fine = Fine::new(fine);
        self.source_size = fine.size.unwrap_or((w, h));
        hands.clear();
        self.body_person = None;
        let _hold = self.pinned.as_ref().map(|p| p.hold());
        let spare = self.pinned.as_ref().map(|p| p.spare());
        let mut t = StageTimes::default();
        let mut prev = std::mem::take(&mut self.prev);
        if self.options.static_image_mode {
            prev.clear();
        }
        let mut palm_rects = std::mem::take(&mut self.palm_rects);
        palm_rects.clear();
        // Re-detection cadence: with no hand tracked, or in image mode, always detect.
        let due = prev.is_empty()
            || self.detect_now
            || self.since_detection + 1 >= self.options.redetect_every.max(1);
        // Choosing the diver among several people needs a look at everyone in view, so under
        // `LargestPair` detection also runs every `FULL_RECHECK` frames when all slots are tracked.
        let recheck = self.options.selection == Selection::LargestPair
            && !prev.is_empty()
            && self.since_detection + 1 >= FULL_RECHECK.max(self.options.redetect_every);
        if (prev.len() < self.options.max_hands && due) || recheck {
            self.since_detection = 0;
            self.detect_now = false;
            t.palm_ran = true;
            let img = frame.get();
            let s = Instant::now();
            let pad = self.palm.prepare(img);
            t.palm_prep = s.elapsed();
            let s = Instant::now();
            let mut dets = self.palm.infer(pad, self.options.min_detection_confidence)?;
            t.palm_model = s.elapsed();
            let whole_frame = dets.len();
            self.alternates.clear();
            if dets.len().max(prev.len()) < self.options.max_hands && !self.options.search.is_off() {
                let s = Instant::now();
                // Under water the windows look at the fine view (the stretch at full resolution,
                // lightly denoised), where a small hand survives: docs/perception.md.
                let windows_on = fine.whole().unwrap_or(img);
                let idle = prev.is_empty() && dets.is_empty();
                t.search_windows = self.search(windows_on, pad, &mut dets, idle)?;
                t.search = s.elapsed();
            }
            let s = Instant::now();
            match self.options.selection {
                Selection::Confidence => {
                    dets.truncate(self.options.max_hands);
                    palm_rects.extend(dets.iter().map(|d| d.to_roi(img.width, img.height)));
                }
                Selection::LargestPair => {
                    let all = dets.iter().map(|d| d.to_roi(img.width, img.height)).collect();
                    (palm_rects, prev) =
                        select_largest_pair(all, prev, self.options.max_hands, img.width, img.height);
                }
            }
            self.searched.clear();
            self.searched.extend(dets.iter().skip(whole_frame).map(|d| d.to_roi(img.width, img.height)));
            t.palm_post = s.elapsed();
            // Hands found or tracked, each once (a re-detection of a tracked hand is that hand).
            let have = prev.len()
                + palm_rects.iter().filter(|r| prev.iter().all(|p| p.iou(r) <= ASSOCIATION_IOU)).count();
            self.prev = prev;
            let found = self.body_search(img, have, &mut palm_rects, &mut t);
            prev = std::mem::take(&mut self.prev);
            found?;
        } else {
            self.searched.clear();
            self.alternates.clear();
            self.since_detection = self.since_detection.saturating_add(1);
        }
        let s = Instant::now();
        let mut rects = std::mem::take(&mut self.rects);
        self.tracked.clear();
        self.tracked.extend_from_slice(&prev);
        associate(&mut rects, palm_rects.drain(..).chain(prev.drain(..)));
        t.post += s.elapsed();
        // A hand only the search's windows found must be surer of itself: the windows look at
        // clutter up close (faces, knuckles of a fist, patterns) that the whole frame shows too
        // small to mistake. Once tracked, it is a hand like any other.
        let (searched, alternates, o) = (&self.searched, &self.alternates, &self.options);
        // The pixels the crops read: each region's, and its surer view's when a window saw one.
        let mut boxes = std::mem::take(&mut self.boxes);
        boxes.clear();
        for r in &rects {
            boxes.push(crate::landmark::crop_box(r, w, h));
            fine.want(r);
            for (_, alt) in alternates.iter().filter(|(p, _)| p == r) {
                boxes.push(crate::landmark::crop_box(alt, w, h));
                fine.want(alt);
            }
        }
        let img = frame.regions(&boxes);
        let min_presence = |r: &NormRect| {
            if searched.contains(r) {
                o.search_min_presence
            } else {
                o.min_tracking_confidence
            }
        };
        match (&mut self.pair, rects.as_slice()) {
            (Some(pair), [r0, r1]) => {
                // Two hands: one core each, crop and model; the fine view made first if either
                // (or the surer view tried after it) is small in it.
                let small = |r: &NormRect| {
                    fine.small(r) || alternates.iter().any(|(p, alt)| p == r && fine.small(alt))
                };
                let made = if small(r0) || small(r1) { fine.get() } else { None };
                let size = fine.size;
                let mut fa = Fine::ready(made, size);
                let s = Instant::now();
                let [a, b] = &mut **pair;
                let (ha, hb) = std::thread::scope(|sc| {
                    let other = sc.spawn(|| {
                        if let Some(cpu) = spare {
                            crate::affinity::run_on(cpu);
                        }
                        let mut fb = Fine::ready(made, size);
                        let pad = b.prepare(img, r1);
                        let hb = b.infer(r1, pad, min_presence(r1));
                        second_try(
                            b,
                            img,
                            &mut fb,
                            r1,
                            hb,
                            min_presence(r1),
                            alternates,
                            o.search_min_presence,
                        )
                    });
                    let pad = a.prepare(img, r0);
                    let ha = a.infer(r0, pad, min_presence(r0));
                    let ha = second_try(
                        a,
                        img,
                        &mut fa,
                        r0,
                        ha,
                        min_presence(r0),
                        alternates,
                        o.search_min_presence,
                    );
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
                    let h = self.landmarker.infer(r, pad, min_presence(r));
                    let (lm, mp) = (&mut self.landmarker, min_presence(r));
                    let h = second_try(lm, img, &mut fine, r, h, mp, alternates, o.search_min_presence)?;
                    t.landmark_model += s.elapsed();
                    hands.extend(h);
                }
            }
        }
        let s = Instant::now();
        // With the search on, a new palm's hand that is a tracked hand is that hand (MediaPipe's
        // association, by the regions' IoU, misses it for small hands: the region from the
        // landmarks and the palm's differ in size; `--search off` keeps MediaPipe's graph exactly).
        let tracked: &[NormRect] = if self.options.search.is_off() { &[] } else { &self.tracked };
        if !self.searched.is_empty() || !tracked.is_empty() {
            drop_duplicates(hands, &self.searched, tracked);
        }
        if !self.options.static_image_mode {
            prev.extend(hands.iter().map(|hand| rect_from_landmarks(&hand.landmarks, w, h)));
            if !self.options.search.is_off() {
                // A tracked hand that no hand of this frame covers is lost: the search looks
                // around where it was first.
                let covered = |r: &NormRect| {
                    prev.iter().any(|p| {
                        (p.x_center - r.x_center).abs() <= p.width.max(r.width) / 2.0
                            && (p.y_center - r.y_center).abs() <= p.height.max(r.height) / 2.0
                    })
                };
                for r in self.tracked.iter().filter(|r| !covered(r)) {
                    push_lost(&mut self.lost, self.options.max_hands, r);
                }
                if prev.len() > self.tracked.len() {
                    // A hand found: the one lost, as likely as not; stop looking where it was.
                    self.lost.clear();
                    self.schedule.found();
                }
            }
        }
        (self.prev, self.palm_rects, self.rects, self.boxes) = (prev, palm_rects, rects, boxes);
        t.post += s.elapsed();
        self.look_for_person(frame, hands.is_empty(), &mut t)?;
        self.times = t;
        Ok(())
    }

    /// With no hand found, the person detector on its turn (every `person_every` frames, the first
    /// frame without a hand at once; image mode: every image): what it sees stands until a hand is
    /// found or it runs again. A frame with a hand costs nothing here.
    fn look_for_person(
        &mut self,
        frame: &mut dyn LazyImage,
        no_hand: bool,
        t: &mut StageTimes,
    ) -> Result<(), HandsError> {
        let every = self.options.person_every;
        let Some(detector) = self.person.as_mut().filter(|_| every > 0) else { return Ok(()) };
        if !no_hand {
            self.person_seen = None;
            self.since_person = u32::MAX;
            return Ok(());
        }
        if let Some(seen) = self.body_person.take() {
            // The body's search ran the person detector on this very frame.
            self.person_seen = seen;
            self.since_person = 0;
        } else if self.options.static_image_mode || self.since_person.saturating_add(1) >= every {
            let s = Instant::now();
            self.person_seen = detector.best(frame.get(), crate::pose::MIN_SCORE)?;
            self.since_person = 0;
            t.person_ran = true;
            t.person = s.elapsed();
        } else {
            self.since_person += 1;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x: f32, y: f32, size: f32) -> NormRect {
        // On a 1000 × 1000 image, so normalised sizes × 1000 are pixels.
        NormRect { x_center: x, y_center: y, width: size, height: size, rotation: 0.0 }
    }

    /// A hand whose 21 landmarks fill the box from (x, y), `s` wide and tall, found in `roi`.
    fn hand_in(x: f32, y: f32, s: f32, roi: NormRect) -> HandLandmarks {
        let mut landmarks = [[0f32; 3]; 21];
        for (i, l) in landmarks.iter_mut().enumerate() {
            let t = i as f32 / 20.0;
            *l = [x + s * t, y + s * (1.0 - t) * (i % 2) as f32, 0.0];
        }
        HandLandmarks {
            landmarks,
            world_landmarks: [[0.0; 3]; 21],
            handedness: "Left",
            handedness_score: 0.9,
            presence: 0.9,
            roi,
        }
    }

    #[test]
    fn a_tracked_hand_s_own_box_is_the_middle_of_its_region_with_room_to_move() {
        // A 100 px region in the middle of a 1000 × 1000 image: the hand 60 px, 6 px about it.
        let b = |r: &NormRect| {
            let p = hand_box_of_region(r, 1000, 1000);
            [p.x0, p.y0, p.x1, p.y1]
        };
        assert_eq!(b(&rect(0.5, 0.5, 0.1)), [464, 464, 536, 536]);
        // Turned 45°: its box is √2 wider; at the image's edge, clipped.
        let turned = NormRect { rotation: std::f32::consts::FRAC_PI_4, ..rect(0.5, 0.5, 0.1) };
        assert_eq!(b(&turned), [452, 452, 548, 548]);
        assert_eq!(b(&rect(0.01, 0.99, 0.1)), [0, 954, 46, 1000]);
        // A region with no place (not finite) gives an empty box, which is not followed.
        for x_center in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let p = b(&NormRect { x_center, ..rect(0.5, 0.5, 0.1) });
            assert!(p[2] <= p[0], "{x_center}: {p:?}");
        }
    }

    #[test]
    fn a_hand_the_search_found_twice_or_found_again_is_one_hand() {
        let (whole, w1, w2, w3) =
            (rect(0.5, 0.5, 0.2), rect(0.48, 0.5, 0.15), rect(0.2, 0.2, 0.1), rect(0.21, 0.2, 0.1));
        let mut hands = vec![
            hand_in(0.45, 0.45, 0.1, whole),
            // The whole frame's hand again, from a window: a smaller set of landmarks inside it.
            hand_in(0.46, 0.46, 0.05, w1),
            // A hand only the search found, twice (two windows).
            hand_in(0.15, 0.15, 0.1, w2),
            hand_in(0.152, 0.15, 0.1, w3),
        ];
        drop_duplicates(&mut hands, &[w1, w2, w3], &[]);
        assert_eq!(
            hands.iter().map(|h| h.roi).collect::<Vec<_>>(),
            vec![whole, w2],
            "MediaPipe's, then the first of the search's"
        );
        // Hands apart are all kept, and the whole frame's are never dropped, even two alike.
        let mut apart =
            vec![hand_in(0.1, 0.1, 0.1, whole), hand_in(0.1, 0.1, 0.1, whole), hand_in(0.6, 0.6, 0.1, w2)];
        drop_duplicates(&mut apart, &[w2], &[]);
        assert_eq!(apart.len(), 3);
    }

    #[test]
    fn a_new_palm_s_hand_that_is_a_tracked_hand_is_that_hand() {
        // Video mode: a small hand tracked in a region from its landmarks, and the same hand from
        // a new palm whose region is half as wide (their IoU under the association's 0.5).
        let (tracked, palm, other, window) =
            (rect(0.5, 0.5, 0.1), rect(0.49, 0.5, 0.05), rect(0.2, 0.2, 0.05), rect(0.8, 0.8, 0.05));
        assert!(tracked.iou(&palm) <= ASSOCIATION_IOU);
        let mut hands = vec![
            hand_in(0.47, 0.47, 0.04, palm),
            hand_in(0.18, 0.18, 0.04, other),
            hand_in(0.47, 0.47, 0.045, window),
            hand_in(0.47, 0.47, 0.045, tracked),
        ];
        drop_duplicates(&mut hands, &[window], &[tracked]);
        assert_eq!(
            hands.iter().map(|h| h.roi).collect::<Vec<_>>(),
            vec![other, tracked],
            "the tracked hand kept, its copies from the palm and the window dropped, another palm kept"
        );
        // The other hand beside the tracked one, its box overlapping half of it (a two-hand
        // gesture), is kept.
        let mut beside = vec![hand_in(0.47, 0.47, 0.04, tracked), hand_in(0.49, 0.47, 0.04, palm)];
        beside[1].handedness = "Right";
        assert!(crate::search::same_hand(&beside[0].landmarks, &beside[1].landmarks));
        drop_duplicates(&mut beside, &[], &[tracked]);
        assert_eq!(beside.len(), 2, "a hand beside the tracked one");
        // Two tracked hands alike are both kept (tracking is not second-guessed).
        let mut two = vec![hand_in(0.47, 0.47, 0.04, tracked), hand_in(0.47, 0.47, 0.04, palm)];
        drop_duplicates(&mut two, &[], &[tracked, palm]);
        assert_eq!(two.len(), 2);
    }

    #[test]
    fn largest_first_then_a_partner_of_similar_size_within_reach() {
        let big = rect(0.3, 0.5, 0.2);
        let partner = rect(0.7, 0.5, 0.15); // ratio 0.75, 400 px apart ≤ 6 × 200
        let small = rect(0.9, 0.1, 0.08); // ratio 0.4: another, farther person
        let (new, kept) = select_largest_pair(vec![small, partner, big], vec![], 2, 1000, 1000);
        assert_eq!(new, vec![big, partner]);
        assert!(kept.is_empty());
        let (new, _) = select_largest_pair(vec![small, big], vec![], 2, 1000, 1000);
        assert_eq!(new, vec![big], "a much smaller hand is not the diver's second hand");
        let far = rect(0.3 + 1.3, 0.5, 0.2); // same size, 1300 px away > 6 × 200
        let (new, _) = select_largest_pair(vec![far, big], vec![], 2, 1000, 1000);
        assert_eq!(new.len(), 1, "out of reach");
        let (new, _) = select_largest_pair(vec![partner, big], vec![], 1, 1000, 1000);
        assert_eq!(new, vec![big]);
        assert_eq!(select_largest_pair(vec![], vec![], 2, 1000, 1000), (vec![], vec![]));
    }

    #[test]
    fn tracked_hands_compete_and_a_detection_on_a_tracked_hand_is_that_hand() {
        let tracked = rect(0.3, 0.5, 0.2);
        let redetected = rect(0.31, 0.5, 0.2); // IoU > 0.5 with `tracked`
        let partner = rect(0.6, 0.5, 0.18);
        let (new, kept) = select_largest_pair(vec![redetected, partner], vec![tracked], 2, 1000, 1000);
        assert_eq!(kept, vec![tracked]);
        assert_eq!(new, vec![partner]);
        // A bystander being tracked is dropped when a much larger (closer) hand appears.
        let bystander = rect(0.8, 0.2, 0.06);
        let (new, kept) = select_largest_pair(vec![tracked], vec![bystander], 2, 1000, 1000);
        assert_eq!(new, vec![tracked]);
        assert!(kept.is_empty());
    }
}
