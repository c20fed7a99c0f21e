//! Hands at a distance: land photos shrunk into frames of their own size, so that their largest
//! hand is a given number of pixels wide (about 48, 34, 23, 17 and 12 px: a hand at 1.5–4 m in
//! a wide-angle frame), on land and in SIMULATED waters; what each perception system finds of the
//! hands it finds at full size, the landmark error of the found hands against their full-size
//! landmarks (as a share of the hand's width), hands reported where there is none (in the
//! shrunk frames, and in hand-free crops of the photos), and the cost per frame
//! (docs/perception.md "Hands at a distance").
//!
//! The shrink averages the pixels a shrunk pixel covers (a camera's sensor integrates light the
//! same way) and pastes the result in the middle of a frame of the photo's size filled with the
//! photo's mean colour.

use crate::underwater::evaluate::{
    hand_free_crop, landmark_box, landmarks, matches, predict, Landmarks, Perceive, Photo, Seen,
};
use crate::underwater::{render, View};
use diversign_core::image::RgbImage;
use diversign_recognize::features::{centred, palm_size};
use diversign_recognize::{Classifier, Hand, Outcome, QualityGate};
use serde::Serialize;
use std::time::Instant;

/// The largest hand's width (the larger side of its landmarks' box), pixels.
fn width_px(hands: &[Landmarks], w: u32, h: u32) -> f32 {
    hands
        .iter()
        .map(|l| {
            let [x0, y0, x1, y1] = landmark_box(l, w, h);
            (x1 - x0).max(y1 - y0)
        })
        .fold(0.0, f32::max)
}

/// `img` shrunk by `k` (< 1) by area averaging, pasted in the middle of a frame of its own size
/// filled with its mean colour; returns the frame and where the shrunk picture lies in it (its
/// offset and size, pixels).
pub fn shrink_into_frame(img: &RgbImage, k: f32) -> (RgbImage, [[f32; 2]; 2]) {
    shrink_into_frame_at(img, k, [0, 0])
}

/// [`shrink_into_frame`] with the shrunk picture moved `shift` pixels from the middle (kept
/// inside the frame).
pub fn shrink_into_frame_at(img: &RgbImage, k: f32, shift: [i32; 2]) -> (RgbImage, [[f32; 2]; 2]) {
    let (w, h) = (img.width as usize, img.height as usize);
    let (sw, sh) = (((w as f32 * k).round() as usize).max(1), ((h as f32 * k).round() as usize).max(1));
    let n = (w * h).max(1) as f64;
    let mean: Vec<u8> = (0..3)
        .map(|c| (img.data.iter().skip(c).step_by(3).map(|&v| v as f64).sum::<f64>() / n).round() as u8)
        .collect();
    let mut data: Vec<u8> = mean.iter().copied().cycle().take(w * h * 3).collect();
    let place = |room: usize, d: i32| ((room / 2) as i64 + d as i64).clamp(0, room as i64) as usize;
    let (ox, oy) = (place(w - sw.min(w), shift[0]), place(h - sh.min(h), shift[1]));
    for y in 0..sh.min(h) {
        let (ya, yb) = (y * h / sh, ((y + 1) * h / sh).max(y * h / sh + 1));
        for x in 0..sw.min(w) {
            let (xa, xb) = (x * w / sw, ((x + 1) * w / sw).max(x * w / sw + 1));
            let mut acc = [0u32; 3];
            for yy in ya..yb.min(h) {
                for xx in xa..xb.min(w) {
                    let s = (yy * w + xx) * 3;
                    for (c, a) in acc.iter_mut().enumerate() {
                        *a += img.data[s + c] as u32;
                    }
                }
            }
            let cnt = ((yb.min(h) - ya) * (xb.min(w) - xa)).max(1) as u32;
            let d = ((oy + y) * w + ox + x) * 3;
            for c in 0..3 {
                data[d + c] = ((acc[c] + cnt / 2) / cnt) as u8;
            }
        }
    }
    let frame = RgbImage { width: img.width, height: img.height, data };
    (frame, [[ox as f32, oy as f32], [sw as f32, sh as f32]])
}

/// Landmarks of `hands` (image-normalised in a `w × h` photo) after [`shrink_into_frame`] by `k`
/// put the photo at `[offset, size]` of the frame: a photo point x lands at offset + x·size.
fn shrunk_landmarks(
    hands: &[Landmarks],
    k: f32,
    [offset, size]: [[f32; 2]; 2],
    w: u32,
    h: u32,
) -> Vec<Landmarks> {
    hands
        .iter()
        .map(|l| {
            l.map(|p| {
                [(offset[0] + p[0] * size[0]) / w as f32, (offset[1] + p[1] * size[1]) / h as f32, p[2] * k]
            })
        })
        .collect()
}

/// A perception system under evaluation: its name and how it finds hands in one image (image
/// mode, conditioning included).
pub struct System<'a> {
    /// Its name in the tables.
    pub name: String,
    /// Finds the hands in one image.
    pub perceive: Box<Perceive<'a>>,
}

/// What to evaluate.
pub struct Plan {
    /// Hand widths, pixels (the largest hand of each photo shrunk to each).
    pub widths: Vec<f32>,
    /// Where: `None` on land, else a SIMULATED water view of the shrunk frame.
    pub waters: Vec<Option<View>>,
    /// The landmark-quality gate in front of the recognizer.
    pub gate: QualityGate,
    /// The vocabulary's gestures: a photo labelled one of them that the reference set lacks is
    /// neither a gesture to get right nor a shape outside the vocabulary, and is not counted.
    pub gestures: Vec<String>,
}

/// One (system, water, width) cell.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// The system.
    pub system: String,
    /// `land`, or the water and range (`IB at 3 m`, SIMULATED).
    pub water: String,
    /// The largest hand's width in the shrunk frame, pixels.
    pub width_px: f32,
    /// Photos shrunk to it (those whose largest hand was wider at full size).
    pub frames: usize,
    /// The hands the system found at full size in those photos.
    pub hands: usize,
    /// Those it found again in the shrunk frames.
    pub found: usize,
    /// `found / hands`.
    pub fraction: Option<f64>,
    /// Median landmark error of the found hands against their full-size landmarks (shrunk),
    /// per cent of the hand's width.
    pub landmark_error_pct: Option<f64>,
    /// Shrunk frames with a hand reported where there is none.
    pub false_frames: usize,
    /// Mean time per frame of the system, milliseconds (perception and conditioning; not the
    /// shrink or the render).
    pub ms_per_frame: f64,
    /// Frames of a vocabulary gesture that the recognizer gets right at full size.
    pub gesture_frames: usize,
    /// Of those, recognized right in the shrunk frame (through the quality gate).
    pub gesture_right: usize,
    /// Frames of a gesture of the references, or of a shape outside the vocabulary, recognized as
    /// another gesture: a wrong command.
    pub gesture_wrong: usize,
    /// Frames of a shape outside the vocabulary with a hand found in the shrunk frame.
    pub unknown_frames: usize,
    /// Of those, accepted as a gesture.
    pub unknown_accepted: usize,
    /// Frames whose hand the quality gate judged poor.
    pub poor_frames: usize,
    /// `gesture_right` without the gate.
    pub gesture_right_ungated: usize,
    /// `unknown_accepted` without the gate.
    pub unknown_accepted_ungated: usize,
}

/// What the recognizer made of one frame (full size or shrunk), for studying the quality gate.
#[derive(Clone, Debug, Serialize)]
pub struct FrameRecord {
    /// The system.
    pub system: String,
    /// `land` or the water.
    pub water: String,
    /// The target hand width, pixels (`None`: the photo at full size).
    pub width_px: Option<f32>,
    /// The photo.
    pub photo: String,
    /// Its label.
    pub label: Option<String>,
    /// Whether the label is a class of the recognizer.
    pub known: bool,
    /// Whether the label is a shape outside the vocabulary.
    pub unknown: bool,
    /// Hands found.
    pub hands: usize,
    /// The outcome without the gate (a class, `REJECT`, `NONE`).
    pub ungated: String,
    /// The outcome through the gate.
    pub gated: String,
    /// Why the gate judged the hand poor.
    pub poor: Option<String>,
    /// The decision's gate ratio (without the gate).
    pub gate_ratio: Option<f32>,
    /// The hand used: its presence and handedness scores.
    pub presence: Option<f32>,
    /// See `presence`.
    pub handedness: Option<f32>,
    /// Its palm size, pixels.
    pub palm_px: Option<f32>,
    /// Its landmarks' box, larger side over palm size.
    pub spread: Option<f32>,
}

/// Hand-free frames (crops of the photos clear of every hand found at full size).
#[derive(Clone, Debug, Serialize)]
pub struct HandFree {
    /// The system.
    pub system: String,
    /// `land` or the water.
    pub water: String,
    /// Frames.
    pub frames: usize,
    /// Frames with a hand reported.
    pub with_hand: usize,
}

/// The evaluation.
#[derive(Clone, Debug, Serialize)]
pub struct Distance {
    /// What this is.
    pub note: &'static str,
    /// Photos.
    pub photos: usize,
    /// Video mode: how many pixels a frame the camera drifted ([`drift_at`]; absent: it held
    /// still, and in image mode).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drift_px: Option<f32>,
    /// Video mode: how many pixels a frame the hands moved over the scene ([`hand_at`],
    /// SYNTHETIC; absent: they did not).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hand_motion_px: Option<f32>,
    /// Video mode: how many percent a frame the hands' size changed ([`hand_scale_at`],
    /// SYNTHETIC; absent: it did not).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hand_zoom_pct: Option<f32>,
    /// One row per system × water × width.
    pub rows: Vec<Row>,
    /// Hand-free frames per system × water.
    pub hand_free: Vec<HandFree>,
    /// What the recognizer made of every labelled frame (not in distance.json: frames.jsonl).
    #[serde(skip)]
    pub frames: Vec<FrameRecord>,
}

/// Says what the numbers are.
pub const NOTE: &str = "land photos shrunk into frames of their own size (area average, the rest \
     filled with the photo's mean colour) so that their largest hand is width_px wide; waters are \
     SIMULATED (the underwater renderer); found = the hands a system found at full size, found \
     again (median landmark within half the hand's size of where it should be)";

fn water_name(w: &Option<View>) -> String {
    match w {
        None => "land".into(),
        Some(v) => format!("{} at {} m", v.water, v.range_m),
    }
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    (!v.is_empty()).then(|| v[v.len() / 2])
}

/// A shrunk land frame as the first system made it: the photo's index, the hand width and the
/// frame (for other systems to be run on the very same pixels, e.g. MediaPipe itself).
pub type SaveView<'a> = dyn FnMut(usize, f32, &RgbImage) -> Result<(), String> + 'a;

/// The recognizer's reading of one frame: the outcome through the gate and without, and a record.
struct Reading {
    gated: Outcome,
    ungated: Outcome,
    record: FrameRecord,
}

fn outcome_name(cls: &Classifier, o: Outcome) -> String {
    match o {
        Outcome::Class(c) => cls.classes[c as usize].clone(),
        Outcome::Reject => "REJECT".into(),
        Outcome::None => "NONE".into(),
    }
}

/// What `cls` makes of `seen` in a `w × h` frame, without and through `gate`.
fn read(cls: &Classifier, gate: &QualityGate, seen: &[Seen], w: u32, h: u32, record: FrameRecord) -> Reading {
    let ungated = predict(cls, &QualityGate::OFF, seen, w, h);
    let gated = predict(cls, gate, seen, w, h);
    let mut record = FrameRecord {
        hands: seen.len(),
        ungated: outcome_name(cls, ungated.outcome),
        gated: outcome_name(cls, gated.outcome),
        poor: gated.poor.map(|p| p.to_string()),
        gate_ratio: ungated.decision.map(|d| d.gate_ratio),
        ..record
    };
    if let Some(i) = ungated.hands[0] {
        let s = &seen[i];
        let p = centred(&Hand { points: s.landmarks }, w, h);
        let palm = palm_size(&p);
        record.presence = Some(s.quality.presence);
        record.handedness = Some(s.quality.handedness);
        record.palm_px = Some(palm);
        record.spread = Some(width_px(std::slice::from_ref(&s.landmarks), w, h) / palm.max(1e-3));
    }
    Reading { gated: gated.outcome, ungated: ungated.outcome, record }
}

impl Row {
    /// Counts one shrunk frame: its `expected` hands (`hands`, `found`, the found ones' landmark
    /// errors into `errors`, per cent of the hand's width) against the hands `got`, and whether a
    /// hand was got where none is expected.
    fn tally(
        &mut self,
        expected: &[Landmarks],
        got: &[Landmarks],
        (w, h): (u32, u32),
        errors: &mut Vec<f64>,
    ) {
        self.frames += 1;
        self.hands += expected.len();
        for (m, e) in matches(expected, got, w, h).into_iter().zip(expected) {
            if let Some(px) = m {
                self.found += 1;
                let hw = width_px(std::slice::from_ref(e), w, h).max(1.0) as f64;
                errors.push(100.0 * px / hw);
            }
        }
        self.false_frames += matches(got, expected, w, h).iter().any(Option::is_none) as usize;
    }

    /// The row's fractions from its counts, the landmark errors and the time `spent` (seconds).
    fn finish(&mut self, errors: Vec<f64>, spent: f64) {
        self.fraction = (self.hands > 0).then(|| self.found as f64 / self.hands as f64);
        self.landmark_error_pct = median(errors).map(|e| (e * 10.0).round() / 10.0);
        self.ms_per_frame =
            if self.frames > 0 { (spent * 1e4 / self.frames as f64).round() / 10.0 } else { 0.0 };
    }

    /// A cell with nothing counted yet.
    fn empty(system: &str, water: String, width_px: f32) -> Row {
        Row {
            system: system.to_string(),
            water,
            width_px,
            frames: 0,
            hands: 0,
            found: 0,
            fraction: None,
            landmark_error_pct: None,
            false_frames: 0,
            ms_per_frame: 0.0,
            gesture_frames: 0,
            gesture_right: 0,
            gesture_wrong: 0,
            unknown_frames: 0,
            unknown_accepted: 0,
            poor_frames: 0,
            gesture_right_ungated: 0,
            unknown_accepted_ungated: 0,
        }
    }

    /// Counts what the recognizer made of a labelled frame (`r`, its photo's `label`):
    /// `right_full` whether it was right at full size, `any_hand` whether a hand was seen.
    fn score(&mut self, cls: &Classifier, r: &Reading, label: &str, right_full: bool, any_hand: bool) {
        let (known, unknown) = (r.record.known, r.record.unknown);
        self.poor_frames += r.record.poor.is_some() as usize;
        // (A gesture of the vocabulary the references lack is neither right nor wrong.)
        self.gesture_wrong +=
            ((known || unknown) && matches!(r.gated, Outcome::Class(_) if !is(cls, r.gated, label))) as usize;
        if known && right_full {
            self.gesture_frames += 1;
            self.gesture_right += is(cls, r.gated, label) as usize;
            self.gesture_right_ungated += is(cls, r.ungated, label) as usize;
        }
        if unknown && any_hand {
            self.unknown_frames += 1;
            self.unknown_accepted += matches!(r.gated, Outcome::Class(_)) as usize;
            self.unknown_accepted_ungated += matches!(r.ungated, Outcome::Class(_)) as usize;
        }
    }
}

/// Whether outcome `o` is `label`.
fn is(cls: &Classifier, o: Outcome, label: &str) -> bool {
    matches!(o, Outcome::Class(c) if cls.classes[c as usize] == label)
}

/// Runs the evaluation; `cls` reads the labelled photos' frames through `plan.gate`; `progress`
/// hears a line per finished system × water; `save` gets the first system's shrunk land frames.
pub fn evaluate(
    photos: &[Photo],
    plan: &Plan,
    cls: &Classifier,
    systems: &mut [System],
    save: &mut SaveView,
    progress: &mut dyn FnMut(&str),
) -> Result<Distance, String> {
    let mut rows = Vec::new();
    let mut hand_free = Vec::new();
    let mut frames = Vec::new();
    for (si, s) in systems.iter_mut().enumerate() {
        let seen_full: Vec<Vec<Seen>> =
            photos.iter().map(|p| (s.perceive)(&p.image, None)).collect::<Result<_, _>>()?;
        let full: Vec<Vec<Landmarks>> = seen_full.iter().map(|v| landmarks(v)).collect();
        // Per photo: whether the recognizer gets its vocabulary gesture right at full size.
        let mut right_full = Vec::new();
        for (p, seen) in photos.iter().zip(&seen_full) {
            let record = frames_template(&s.name, p, cls, &plan.gestures);
            let known = record.known;
            let r = read(cls, &plan.gate, seen, p.image.width, p.image.height, record);
            right_full.push(match &p.label {
                Some(l) if known && !seen.is_empty() => is(cls, r.gated, l),
                _ => false,
            });
            if p.label.is_some() {
                frames.push(r.record);
            }
        }
        let crops: Vec<RgbImage> = photos
            .iter()
            .zip(&full)
            .filter_map(|(p, hands)| {
                if hands.is_empty() {
                    Some(p.image.clone())
                } else {
                    hand_free_crop(&p.image, hands)
                }
            })
            .collect();
        for water in &plan.waters {
            let view = |img: &RgbImage| -> Result<RgbImage, String> {
                match water {
                    None => Ok(img.clone()),
                    Some(v) => render(img, v).map_err(|e| e.to_string()),
                }
            };
            for &width in &plan.widths {
                let mut row = Row::empty(&s.name, water_name(water), width);
                let mut errors = Vec::new();
                let mut spent = 0.0;
                for (pi, (p, hands)) in photos.iter().zip(&full).enumerate() {
                    let (w, h) = (p.image.width, p.image.height);
                    let wf = width_px(hands, w, h);
                    if hands.is_empty() || wf <= width {
                        continue;
                    }
                    let k = width / wf;
                    let (frame, placed) = shrink_into_frame(&p.image, k);
                    let expected = shrunk_landmarks(hands, k, placed, w, h);
                    if si == 0 && water.is_none() {
                        save(pi, width, &frame)?;
                    }
                    let frame = view(&frame)?;
                    let t = Instant::now();
                    let seen = (s.perceive)(&frame, None)?;
                    spent += t.elapsed().as_secs_f64();
                    row.tally(&expected, &landmarks(&seen), (w, h), &mut errors);
                    let Some(label) = &p.label else { continue };
                    let record = FrameRecord {
                        water: water_name(water),
                        width_px: Some(width),
                        ..frames_template(&s.name, p, cls, &plan.gestures)
                    };
                    let r = read(cls, &plan.gate, &seen, w, h, record);
                    row.score(cls, &r, label, right_full[pi], !seen.is_empty());
                    frames.push(r.record);
                }
                row.finish(errors, spent);
                rows.push(row);
            }
            let mut free =
                HandFree { system: s.name.clone(), water: water_name(water), frames: 0, with_hand: 0 };
            for c in &crops {
                let v = view(c)?;
                free.frames += 1;
                free.with_hand += !(s.perceive)(&v, None)?.is_empty() as usize;
            }
            hand_free.push(free);
            progress(&format!("{}: {}", s.name, water_name(water)));
        }
    }
    Ok(Distance {
        note: NOTE,
        photos: photos.len(),
        drift_px: None,
        hand_motion_px: None,
        hand_zoom_pct: None,
        rows,
        hand_free,
        frames,
    })
}

/// A perception system under evaluation in video mode: its name and how it finds hands in a
/// clip's next frame (`true`: the first frame of a clip — the tracker and the conditioner start
/// again).
pub struct ClipSystem<'a> {
    /// Its name in the tables.
    pub name: String,
    /// Finds the hands in a clip's next frame.
    pub perceive: Box<ClipPerceive<'a>>,
}

/// How a [`ClipSystem`] finds hands in a clip's next frame.
pub type ClipPerceive<'a> = dyn FnMut(&RgbImage, bool) -> Result<Vec<Seen>, String> + 'a;

/// A clip: its name and its frames in order (a still scene: one photo repeated).
pub struct Clip {
    /// Its name (a folder, or a photo).
    pub name: String,
    /// Its frames.
    pub frames: Vec<RgbImage>,
}

/// Says what the clips' numbers are.
pub const CLIP_NOTE: &str = "clips processed in video mode (tracking; the conditioning sees a \
     stream), each shrunk by one factor (the clip's median full-size hand width to width_px) into \
     frames of its own size filled with the frame's mean colour; waters are SIMULATED (the \
     underwater renderer), the sensor's noise drawn afresh for every frame; found = of the hands \
     the system found in the full-size clip on land, per frame, those found again (median \
     landmark within half the hand's size of where it should be)";

/// The most a drifting camera moves the scene a frame, pixels (`evaluate_clips`' `drift`).
pub const MAX_DRIFT: f32 = 4.0;
/// How far a drifting camera wanders from where it started, pixels: ±`DRIFT_SPAN`
/// horizontally and half of it vertically.
pub const DRIFT_SPAN: f32 = 12.0;

/// The most a hand moves over the still scene a frame, pixels (`evaluate_clips`' `hand_motion`).
pub const MAX_HAND_MOTION: f32 = 4.0;
/// How far a moving hand goes from where it was, pixels: ±`HAND_SPAN` vertically and half of
/// it horizontally.
pub const HAND_SPAN: f32 = 8.0;

/// 0 → `span` → 0 → −`span` → 0 over a period of 4 spans of `t`: a triangle wave.
fn back_and_forth(t: f32, span: f32) -> f32 {
    let p = (t / span).rem_euclid(4.0);
    span * if p < 1.0 {
        p
    } else if p < 3.0 {
        2.0 - p
    } else {
        p - 4.0
    }
}

/// Where a camera drifting `drift` pixels a frame has moved the scene by frame `i` (rounded to
/// whole pixels): back and forth along a line, a triangle wave across ±[`DRIFT_SPAN`]
/// horizontally and, at half the speed, ±half of it vertically — a vehicle keeping station,
/// slowly wandering and coming back.
pub fn drift_at(drift: f32, i: usize) -> [i32; 2] {
    let t = drift * i as f32;
    [back_and_forth(t, DRIFT_SPAN).round() as i32, back_and_forth(t / 2.0, DRIFT_SPAN / 2.0).round() as i32]
}

/// Where a hand moving `speed` pixels a frame over a still scene is by frame `i`, from where it
/// was (whole pixels): back and forth along a line, ±[`HAND_SPAN`] vertically and, at half the
/// speed, ±half of it horizontally — a diver's hand bobbing as it holds or forms a gesture
/// (across the drift's line, so that the two never cancel).
pub fn hand_at(speed: f32, i: usize) -> [i32; 2] {
    let t = speed * i as f32;
    [back_and_forth(t / 2.0, HAND_SPAN / 2.0).round() as i32, back_and_forth(t, HAND_SPAN).round() as i32]
}

/// The most a hand's size changes a frame, percent (`evaluate_clips`' `hand_zoom`).
pub const MAX_HAND_ZOOM: f32 = 5.0;
/// How far a hand's size goes from what it was, as a fraction: between 1 − `ZOOM_SPAN` and
/// 1 + `ZOOM_SPAN` of it.
pub const ZOOM_SPAN: f32 = 0.2;

/// The size of a hand whose size changes `pct` percent a frame by frame `i`, as a fraction of
/// what it was: back and forth between 1 − [`ZOOM_SPAN`] and 1 + [`ZOOM_SPAN`] (a triangle wave,
/// growing first) — a diver's hand reaching towards the camera and drawing back.
pub fn hand_scale_at(pct: f32, i: usize) -> f32 {
    1.0 + back_and_forth(pct / 100.0 * i as f32, ZOOM_SPAN)
}

/// A hand's box in a frame `w` × `h`, pixels (x0, y0, x1, y1, end exclusive): its landmarks'
/// box with a quarter of its larger side around it (the hand's edge and some of what is behind
/// it move with it), clipped to the frame.
fn hand_box(l: &Landmarks, w: u32, h: u32) -> [usize; 4] {
    let [x0, y0, x1, y1] = landmark_box(l, w, h);
    let m = 0.25 * (x1 - x0).max(y1 - y0);
    let clip = |v: f32, n: u32| v.round().clamp(0.0, n as f32) as usize;
    [clip(x0 - m, w), clip(y0 - m, h), clip(x1 + m + 1.0, w), clip(y1 + m + 1.0, h)]
}

/// `frame` with each hand's box ([`hand_box`]) moved `d` pixels over the still picture (kept
/// inside the frame); where a box was is filled with the mean colour of the pixels around it.
/// Returns the frame and the hands' landmarks where they now are. SYNTHETIC: a real moving hand
/// uncovers what was behind it, here a flat patch of the colour around it.
pub fn move_hands(frame: &RgbImage, hands: &[Landmarks], d: [i32; 2]) -> (RgbImage, Vec<Landmarks>) {
    let (w, h) = (frame.width, frame.height);
    let (wu, hu) = (w as usize, h as usize);
    let mut out = frame.clone();
    if d == [0, 0] || wu == 0 || hu == 0 {
        return (out, hands.to_vec());
    }
    let boxes: Vec<[usize; 4]> = hands.iter().map(|l| hand_box(l, w, h)).collect();
    fill_boxes(frame, &mut out, &boxes);
    let mut moved = Vec::with_capacity(hands.len());
    for (l, b) in hands.iter().zip(&boxes) {
        let &[x0, y0, x1, y1] = b;
        let [dx, dy] = kept_inside(d, b, wu, hu);
        for y in y0..y1 {
            let t = (y as i64 + dy) as usize;
            let (s, e) = ((y * wu + x0) * 3, (y * wu + x1) * 3);
            let at = (t * wu) as i64 * 3 + (x0 as i64 + dx) * 3;
            out.data[at as usize..at as usize + (e - s)].copy_from_slice(&frame.data[s..e]);
        }
        let (fx, fy) = (dx as f32 / w as f32, dy as f32 / h as f32);
        moved.push(l.map(|p| [p[0] + fx, p[1] + fy, p[2]]));
    }
    (out, moved)
}

/// [`move_hands`] with each hand's box also scaled by `scale` about its centre (bilinear; the
/// shift clamped as `move_hands` clamps it, the scaled box clipped to the frame; the pixels whose
/// centres lie in the scaled box are drawn): a hand coming closer or drawing back over the still
/// picture. SYNTHETIC as `move_hands` is. A scale of 1 is `move_hands`.
pub fn move_and_scale_hands(
    frame: &RgbImage,
    hands: &[Landmarks],
    d: [i32; 2],
    scale: f32,
) -> (RgbImage, Vec<Landmarks>) {
    let (w, h) = (frame.width, frame.height);
    let (wu, hu) = (w as usize, h as usize);
    if scale == 1.0 || !scale.is_finite() || scale <= 0.0 || wu == 0 || hu == 0 {
        return move_hands(frame, hands, d);
    }
    let mut out = frame.clone();
    let boxes: Vec<[usize; 4]> = hands.iter().map(|l| hand_box(l, w, h)).collect();
    fill_boxes(frame, &mut out, &boxes);
    let mut moved = Vec::with_capacity(hands.len());
    let (wf, hf) = (w as f32, h as f32);
    for (l, b) in hands.iter().zip(&boxes) {
        let &[x0, y0, x1, y1] = b;
        let [dx, dy] = kept_inside(d, b, wu, hu).map(|v| v as f32);
        if x1 <= x0 || y1 <= y0 {
            moved.push(l.map(|p| [p[0] + dx / wf, p[1] + dy / hf, p[2]]));
            continue;
        }
        let (cx, cy) = ((x0 + x1) as f32 / 2.0, (y0 + y1) as f32 / 2.0);
        let (tx, ty) = (cx + dx, cy + dy);
        let (hx, hy) = ((x1 - x0) as f32 / 2.0 * scale, (y1 - y0) as f32 / 2.0 * scale);
        // The first pixel whose centre is at or past `v`.
        let clip = |v: f32, n: usize| (v - 0.5).ceil().clamp(0.0, n as f32) as usize;
        let (ax0, ax1, ay0, ay1) =
            (clip(tx - hx, wu), clip(tx + hx, wu), clip(ty - hy, hu), clip(ty + hy, hu));
        // Each target pixel's centre mapped back into the box, sampled between its four pixels.
        let (lx, hxs, ly, hys) = (x0 as f32, (x1 - 1) as f32, y0 as f32, (y1 - 1) as f32);
        for y in ay0..ay1 {
            let sy = (cy + (y as f32 + 0.5 - ty) / scale - 0.5).clamp(ly, hys);
            let (ya, fy) = (sy.floor() as usize, sy - sy.floor());
            let yb = (ya + 1).min(y1 - 1);
            for x in ax0..ax1 {
                let sx = (cx + (x as f32 + 0.5 - tx) / scale - 0.5).clamp(lx, hxs);
                let (xa, fx) = (sx.floor() as usize, sx - sx.floor());
                let xb = (xa + 1).min(x1 - 1);
                let at = |xx: usize, yy: usize, c: usize| frame.data[(yy * wu + xx) * 3 + c] as f32;
                for c in 0..3 {
                    let top = at(xa, ya, c) * (1.0 - fx) + at(xb, ya, c) * fx;
                    let bottom = at(xa, yb, c) * (1.0 - fx) + at(xb, yb, c) * fx;
                    out.data[(y * wu + x) * 3 + c] = (top * (1.0 - fy) + bottom * fy).round() as u8;
                }
            }
        }
        moved.push(l.map(|p| {
            [(tx + (p[0] * wf - cx) * scale) / wf, (ty + (p[1] * hf - cy) * scale) / hf, p[2] * scale]
        }));
    }
    (out, moved)
}

/// Shift `d` of a box `[x0, y0, x1, y1]` in a `wu` × `hu` frame, clamped so that the box stays
/// whole inside it (a box with no pixels, its ends crossed, stays where its start may go).
fn kept_inside(d: [i32; 2], &[x0, y0, x1, y1]: &[usize; 4], wu: usize, hu: usize) -> [i64; 2] {
    let keep = |d: i32, lo: usize, hi: usize, n: usize| {
        let (lo, hi, n) = (lo as i64, hi as i64, n as i64);
        (d as i64).clamp(-lo, (n - hi).max(-lo))
    };
    [keep(d[0], x0, x1, wu), keep(d[1], y0, y1, hu)]
}

/// `out` with each box of `boxes` filled with the mean colour of `frame`'s pixels just outside it.
fn fill_boxes(frame: &RgbImage, out: &mut RgbImage, boxes: &[[usize; 4]]) {
    let (wu, hu) = (frame.width as usize, frame.height as usize);
    for &[x0, y0, x1, y1] in boxes {
        // The ring of pixels just outside the box.
        let (mut acc, mut n) = ([0u64; 3], 0u64);
        for y in y0.saturating_sub(1)..(y1 + 1).min(hu) {
            for x in x0.saturating_sub(1)..(x1 + 1).min(wu) {
                if (x0..x1).contains(&x) && (y0..y1).contains(&y) {
                    continue;
                }
                let s = (y * wu + x) * 3;
                for (a, &v) in acc.iter_mut().zip(&frame.data[s..s + 3]) {
                    *a += v as u64;
                }
                n += 1;
            }
        }
        let fill: [u8; 3] = std::array::from_fn(|c| (acc[c] + n / 2).checked_div(n).unwrap_or(0) as u8);
        for y in y0..y1 {
            for x in x0..x1 {
                let s = (y * wu + x) * 3;
                out.data[s..s + 3].copy_from_slice(&fill);
            }
        }
    }
}

/// Runs the clips' evaluation (video mode): per system, its hands in every full-size frame on
/// land, then every clip shrunk to each width in each water, frame after frame; with `drift` > 0
/// the shrunk scene moves that many pixels a frame ([`drift_at`]: a drifting camera), with
/// `hand_motion` > 0 the hands move that many pixels a frame over it ([`hand_at`],
/// [`move_hands`]: SYNTHETIC), with `hand_zoom` > 0 their size changes that many percent a frame
/// ([`hand_scale_at`], [`move_and_scale_hands`]: SYNTHETIC); the full-size reference frames do
/// not move.
pub fn evaluate_clips(
    clips: &[Clip],
    widths: &[f32],
    [drift, hand_motion, hand_zoom]: [f32; 3],
    waters: &[Option<View>],
    systems: &mut [ClipSystem],
    progress: &mut dyn FnMut(&str),
) -> Result<Distance, String> {
    let mut rows = Vec::new();
    for s in systems.iter_mut() {
        let mut full: Vec<Vec<Vec<Landmarks>>> = Vec::new();
        for c in clips {
            let mut hands = Vec::new();
            for (i, f) in c.frames.iter().enumerate() {
                hands.push(landmarks(&(s.perceive)(f, i == 0)?));
            }
            full.push(hands);
        }
        for water in waters {
            for &width in widths {
                let mut row = Row::empty(&s.name, water_name(water), width);
                let mut errors = Vec::new();
                let mut spent = 0.0;
                for (c, hands) in clips.iter().zip(&full) {
                    let mut ws: Vec<f64> = c
                        .frames
                        .iter()
                        .zip(hands)
                        .filter(|(_, h)| !h.is_empty())
                        .map(|(f, h)| width_px(h, f.width, f.height) as f64)
                        .collect();
                    ws.retain(|w| *w > 0.0);
                    let Some(wf) = median(ws) else { continue };
                    if wf <= width as f64 {
                        continue;
                    }
                    let k = width / wf as f32;
                    for (i, (f, hands)) in c.frames.iter().zip(hands).enumerate() {
                        let (w, h) = (f.width, f.height);
                        let (frame, placed) = shrink_into_frame_at(f, k, drift_at(drift, i));
                        let expected = shrunk_landmarks(hands, k, placed, w, h);
                        let (frame, expected) = move_and_scale_hands(
                            &frame,
                            &expected,
                            hand_at(hand_motion, i),
                            hand_scale_at(hand_zoom, i),
                        );
                        let frame = match water {
                            None => frame,
                            Some(v) => {
                                let v = View { seed: v.seed.wrapping_add(i as u64), ..*v };
                                render(&frame, &v).map_err(|e| e.to_string())?
                            }
                        };
                        let t = Instant::now();
                        let got = landmarks(&(s.perceive)(&frame, i == 0)?);
                        spent += t.elapsed().as_secs_f64();
                        row.tally(&expected, &got, (w, h), &mut errors);
                    }
                }
                row.finish(errors, spent);
                rows.push(row);
            }
            progress(&format!("{}: {}", s.name, water_name(water)));
        }
    }
    Ok(Distance {
        note: CLIP_NOTE,
        photos: clips.len(),
        drift_px: (drift > 0.0).then_some(drift),
        hand_motion_px: (hand_motion > 0.0).then_some(hand_motion),
        hand_zoom_pct: (hand_zoom > 0.0).then_some(hand_zoom),
        rows,
        hand_free: Vec::new(),
        frames: Vec::new(),
    })
}

/// A frame record of photo `p` with its label and nothing read yet.
fn frames_template(system: &str, p: &Photo, cls: &Classifier, gestures: &[String]) -> FrameRecord {
    FrameRecord {
        system: system.into(),
        water: "land".into(),
        width_px: None,
        photo: p.name.clone(),
        label: p.label.clone(),
        known: p.label.as_ref().is_some_and(|l| cls.classes.contains(l)),
        unknown: p.label.as_ref().is_some_and(|l| !gestures.contains(l)),
        hands: 0,
        ungated: String::new(),
        gated: String::new(),
        poor: None,
        gate_ratio: None,
        presence: None,
        handedness: None,
        palm_px: None,
        spread: None,
    }
}

/// The evaluation as Markdown tables.
pub fn markdown(d: &Distance) -> String {
    let what = if d.note == CLIP_NOTE { "clips" } else { "photos" };
    let mut out = format!("Hands at a distance ({} {what}; {}).\n\n", d.photos, d.note);
    if let Some(px) = d.drift_px {
        out.push_str(&format!(
            "The camera drifts: the shrunk scene moves {px} px a frame, back and forth along a line \
             across ±{DRIFT_SPAN} px horizontally and ±{} px vertically (less where the picture nearly fills the frame).\n\n",
            DRIFT_SPAN / 2.0
        ));
    }
    if let Some(px) = d.hand_motion_px {
        out.push_str(&format!(
            "The hands move over the still scene: each hand's box moves {px} px a frame, back and forth \
             along a line across ±{HAND_SPAN} px vertically and ±{} px horizontally (SYNTHETIC: where the box \
             was is filled with the colour around it).\n\n",
            HAND_SPAN / 2.0
        ));
    }
    if let Some(pct) = d.hand_zoom_pct {
        out.push_str(&format!(
            "The hands come closer and draw back: each hand's box is scaled about its centre, {pct} % of its size a \
             frame, back and forth between {} and {} of it (SYNTHETIC, bilinear; where the box was is filled with the \
             colour around it).\n\n",
            1.0 - ZOOM_SPAN,
            1.0 + ZOOM_SPAN
        ));
    }
    out.push_str("| system | where | hand px | frames | found / full-size | landmark error (% of width) | frames with a false hand | ms/frame |\n");
    out.push_str("|---|---|---:|---:|---:|---:|---:|---:|\n");
    for r in &d.rows {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} ({}/{}) | {} | {} | {:.1} |\n",
            r.system,
            r.water,
            r.width_px,
            r.frames,
            r.fraction.map_or("–".into(), |f| format!("{f:.2}")),
            r.found,
            r.hands,
            r.landmark_error_pct.map_or("–".into(), |e| format!("{e:.1}")),
            r.false_frames,
            r.ms_per_frame
        ));
    }
    if d.note == CLIP_NOTE {
        return out;
    }
    out.push_str(
        "\nGestures (the recognizer through the landmark-quality gate; without it in brackets): \
         right = of the frames it reads right at full size; wrong = labelled frames read as another \
         gesture; unknown = frames of a shape outside the vocabulary with a hand found (a gesture of the vocabulary the references lack counts in neither).\n\n\
         | system | where | hand px | gestures right | wrong | unknown accepted | judged poor |\n\
         |---|---|---:|---:|---:|---:|---:|\n",
    );
    for r in d.rows.iter().filter(|r| r.gesture_frames + r.unknown_frames > 0) {
        out.push_str(&format!(
            "| {} | {} | {} | {}/{} ({}) | {} | {}/{} ({}) | {} |\n",
            r.system,
            r.water,
            r.width_px,
            r.gesture_right,
            r.gesture_frames,
            r.gesture_right_ungated,
            r.gesture_wrong,
            r.unknown_accepted,
            r.unknown_frames,
            r.unknown_accepted_ungated,
            r.poor_frames
        ));
    }
    out.push_str("\n| system | where | hand-free frames | with a hand |\n|---|---|---:|---:|\n");
    for f in &d.hand_free {
        out.push_str(&format!("| {} | {} | {} | {} |\n", f.system, f.water, f.frames, f.with_hand));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_drifting_camera_wanders_back_and_forth_within_its_span() {
        assert_eq!(drift_at(0.0, 50), [0, 0], "no drift: the middle");
        let path: Vec<[i32; 2]> = (0..200).map(|i| drift_at(1.0, i)).collect();
        assert_eq!(&path[..4], &[[0, 0], [1, 1], [2, 1], [3, 2]]);
        assert_eq!(path[12], [12, 6], "the horizontal turn");
        assert_eq!(path[24], [0, 0], "and back");
        assert_eq!(path[36], [-12, -6]);
        // Never beyond the span, at most the drift a frame (rounded), and both ends reached.
        let span = DRIFT_SPAN as i32;
        assert!(path.iter().all(|p| p[0].abs() <= span && p[1].abs() <= span / 2));
        assert!(path.windows(2).all(|w| (w[1][0] - w[0][0]).abs() <= 1 && (w[1][1] - w[0][1]).abs() <= 1));
        assert!(path.contains(&[span, span / 2]) && path.contains(&[-span, -span / 2]));
        // The picture moves with it, kept inside the frame.
        let img = RgbImage { width: 40, height: 20, data: vec![200; 40 * 20 * 3] };
        let (_, at) = shrink_into_frame_at(&img, 0.5, [3, -2]);
        assert_eq!(at, [[13.0, 3.0], [20.0, 10.0]]);
        let (_, edge) = shrink_into_frame_at(&img, 0.5, [100, -100]);
        assert_eq!(edge[0], [20.0, 0.0]);
    }

    #[test]
    fn a_moving_hand_bobs_along_its_line_and_its_box_moves_over_the_still_picture() {
        assert_eq!(hand_at(0.0, 30), [0, 0], "no motion: where it was");
        let path: Vec<[i32; 2]> = (0..100).map(|i| hand_at(1.0, i)).collect();
        assert_eq!(&path[..3], &[[0, 0], [1, 1], [1, 2]]);
        assert_eq!(path[8], [4, 8], "the turn");
        assert_eq!(path[24], [-4, -8]);
        assert!(path.iter().all(|p| p[0].abs() <= 4 && p[1].abs() <= 8));
        assert!(path.windows(2).all(|w| (w[1][1] - w[0][1]).abs() <= 1 && (w[1][0] - w[0][0]).abs() <= 1));
        // A 40 × 20 grey picture, a "hand" of landmarks over x 10–14, y 6–10 painted with a
        // gradient; its box is that with a quarter of its side (1 px) around: x 9–16, y 5–12.
        let (w, h) = (40usize, 20usize);
        let mut data = vec![100u8; w * h * 3];
        for y in 5..12 {
            for x in 9..16 {
                data[(y * w + x) * 3] = (10 * x + y) as u8;
            }
        }
        let img = RgbImage { width: 40, height: 20, data };
        let hand: Landmarks = std::array::from_fn(|i| {
            let (x, y) = (10.0 + (i % 5) as f32, 6.0 + (i / 5).min(4) as f32);
            [x / w as f32, y / h as f32, 0.0]
        });
        assert_eq!(hand_box(&hand, 40, 20), [9, 5, 16, 12]);
        let (out, moved) = move_hands(&img, &[hand], [3, 2]);
        let px = |f: &RgbImage, x: usize, y: usize| f.data[(y * w + x) * 3];
        for y in 5..12 {
            for x in 9..16 {
                assert_eq!(px(&out, x + 3, y + 2), px(&img, x, y), "moved ({x}, {y})");
            }
        }
        // Where it was and is not now: the grey around it; the rest of the picture untouched.
        assert_eq!((px(&out, 9, 5), px(&out, 11, 6), px(&out, 30, 15)), (100, 100, 100));
        assert!((moved[0][0][0] - 13.0 / 40.0).abs() < 1e-6 && (moved[0][0][1] - 8.0 / 20.0).abs() < 1e-6);
        // Kept inside the frame: a shift past the edge stops there, and the landmarks with it.
        let (out, moved) = move_hands(&img, &[hand], [-20, 30]);
        assert_eq!(px(&out, 0, 13), px(&img, 9, 5));
        assert!((moved[0][0][0] - 1.0 / 40.0).abs() < 1e-6 && (moved[0][0][1] - 14.0 / 20.0).abs() < 1e-6);
        let (same, at) = move_hands(&img, &[hand], [0, 0]);
        assert!(same.data == img.data && at[0] == hand);
    }

    #[test]
    fn a_hand_coming_closer_grows_about_its_centre_and_its_landmarks_with_it() {
        assert_eq!(hand_scale_at(0.0, 30), 1.0, "no zoom: its size");
        let path: Vec<f32> = (0..100).map(|i| hand_scale_at(2.0, i)).collect();
        assert!((path[10] - 1.2).abs() < 1e-5 && (path[30] - 0.8).abs() < 1e-5, "{path:?}");
        assert!(path.iter().all(|s| (0.8 - 1e-5..=1.2 + 1e-5).contains(s)));
        assert!(path.windows(2).all(|w| (w[1] - w[0]).abs() <= 0.02 + 1e-5));
        // A 40 × 40 grey picture, a "hand" of landmarks over x 14–22, y 14–22 (box 12–25 with a
        // quarter of its side around: centre 18.5), painted in two halves: red left, blue right.
        let (w, h) = (40usize, 40usize);
        let mut data = vec![100u8; w * h * 3];
        for y in 12..25 {
            for x in 12..25 {
                let c = if x < 18 { 0 } else { 2 };
                data[(y * w + x) * 3 + c] = 250;
            }
        }
        let img = RgbImage { width: 40, height: 40, data };
        let hand: Landmarks = std::array::from_fn(|i| {
            let (x, y) = (14.0 + 2.0 * (i % 5) as f32, 14.0 + 2.0 * (i / 5).min(4) as f32);
            [x / w as f32, y / h as f32, 0.0]
        });
        assert_eq!(hand_box(&hand, 40, 40), [12, 12, 25, 25]);
        let px = |f: &RgbImage, x: usize, y: usize| [0, 1, 2].map(|c| f.data[(y * w + x) * 3 + c]);
        // Twice the size, 3 px right: the box spans x 8.5–34.5 (centre 21.5), y 5.5–31.5, so
        // pixels 8–33 and 5–30 (their centres inside it).
        let (out, moved) = move_and_scale_hands(&img, &[hand], [3, 0], 2.0);
        assert_eq!(px(&out, 10, 20), [250, 100, 100], "red, left of the old box");
        assert_eq!((px(&out, 8, 20), px(&out, 33, 20)), ([250, 100, 100], [100, 100, 250]), "its edges");
        assert_eq!((px(&out, 7, 20), px(&out, 34, 20)), ([100; 3], [100; 3]), "just outside");
        assert_eq!(
            (px(&out, 25, 5), px(&out, 25, 30), px(&out, 25, 31)),
            ([100, 100, 250], [100, 100, 250], [100; 3])
        );
        assert_eq!(px(&out, 33, 20), [100, 100, 250], "blue, right of it");
        assert_eq!(px(&out, 19, 6), [250, 100, 100], "the top row, left of the centre");
        assert_eq!(px(&out, 5, 20), [100, 100, 100], "outside: untouched");
        // The landmarks grow about the box's centre and move with it.
        let l0 = [moved[0][0][0] * w as f32, moved[0][0][1] * h as f32];
        assert!((l0[0] - (21.5 + 2.0 * (14.0 - 18.5))).abs() < 1e-4, "{l0:?}");
        assert!((l0[1] - (18.5 + 2.0 * (14.0 - 18.5))).abs() < 1e-4, "{l0:?}");
        // Half the size: where the box was and the hand is not now is the grey around it.
        let (out, _) = move_and_scale_hands(&img, &[hand], [0, 0], 0.5);
        assert_eq!(px(&out, 12, 12), [100, 100, 100]);
        assert_eq!(px(&out, 16, 18), [250, 100, 100]);
        assert_eq!(px(&out, 21, 18), [100, 100, 250]);
        // Near a scale of 1 the hand is where the move alone puts it, the shift clamped alike at
        // the frame's edge (the box kept whole: x 12 − 20 → 0).
        let (near, at) = move_and_scale_hands(&img, &[hand], [-20, 0], 1.0 + 1e-6);
        let (moved, at1) = move_hands(&img, &[hand], [-20, 0]);
        assert!(near.data == moved.data, "the same pixels");
        assert!((at[0][0][0] - at1[0][0][0]).abs() < 1e-5 && (at[0][0][0] * 40.0 - 2.0).abs() < 1e-3);
    }

    #[test]
    fn a_shrunk_photo_sits_in_the_middle_and_its_landmarks_follow() {
        // A 40 × 20 picture: white left half, black right half.
        let mut data = Vec::new();
        for _y in 0..20 {
            for x in 0..40 {
                data.extend_from_slice(if x < 20 { &[255u8; 3] } else { &[0u8; 3] });
            }
        }
        let img = RgbImage { width: 40, height: 20, data };
        let (f, off) = shrink_into_frame(&img, 0.5);
        assert_eq!((f.width, f.height, off), (40, 20, [[10.0, 5.0], [20.0, 10.0]]));
        let px = |x: usize, y: usize| f.data[(y * 40 + x) * 3];
        assert_eq!((px(0, 0), px(12, 8), px(27, 8)), (128, 255, 0), "mean fill, white, black");
        let hand: Landmarks = [[0.25, 0.5, 0.1]; 21];
        let s = shrunk_landmarks(&[hand], 0.5, off, 40, 20);
        // Photo (10, 10) → frame (10 + 5, 5 + 5).
        assert!((s[0][0][0] * 40.0 - 15.0).abs() < 1e-4 && (s[0][0][1] * 20.0 - 10.0).abs() < 1e-4);
        assert!((width_px(&[[[0.1, 0.1, 0.0]; 21]], 40, 20)).abs() < 1e-6);
    }
}
