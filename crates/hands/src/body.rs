//! Hands from the body (MediaPipe Holistic's way): from a person the person detector found, the
//! pose landmark model (`pose_landmark_full.tflite`) on the body, a hand region from each wrist
//! and its index and pinky landmarks (HandDetectionsFromPoseToRectsCalculator), refined by the
//! hand re-crop model (`hand_recrop.tflite`); the hand landmark model then runs on those regions
//! as on a palm's. A body is far larger than its hands, so this finds hands too small for the
//! palm detector (docs/perception.md "Hands from the body"). Unlike MediaPipe's pose graph, the
//! pose landmarks are used as the model gives them, without its refinement from the heatmap
//! output (RefineLandmarksFromHeatmapCalculator).

use crate::backend::Backend;
use crate::image::{crop_to_tensor, Border, RgbImage};
use crate::pose::PersonDetection;
use crate::roi::{rotation_to, NormRect};
use crate::HandsError;
use std::f32::consts::PI;

/// The pose landmark model file.
pub const POSE_MODEL: &str = "pose_landmark_full.tflite";
/// The hand re-crop model file.
pub const RECROP_MODEL: &str = "hand_recrop.tflite";
/// Both models' input side.
const INPUT: usize = 256;
/// Pose landmarks (33 body landmarks and 6 auxiliary ones), 5 values each.
const POSE_LANDMARKS: usize = 39;
/// The pose model's own "a body is there" score, below which its landmarks are not used.
const MIN_POSE: f32 = 0.5;
/// A wrist whose visibility is below this has no hand region (Holistic's threshold).
const MIN_WRIST_VISIBILITY: f32 = 0.1;
/// The pose landmarks of each hand: wrist, pinky, index (left, then right).
const HANDS: [[usize; 3]; 2] = [[15, 17, 19], [16, 18, 20]];

/// The pose landmark and re-crop models, and their output buffers.
pub struct BodyHands {
    pose: Box<dyn Backend>,
    recrop: Box<dyn Backend>,
    outputs: Vec<Vec<f32>>,
}

/// A square region centred on `center`, twice its distance to `edge` wide (in pixels), turned by
/// `rotation` (image-normalised points of a `w`×`h` image).
fn square(center: [f32; 2], edge: [f32; 2], rotation: f32, w: u32, h: u32) -> NormRect {
    let (dx, dy) = (edge[0] * w as f32 - center[0] * w as f32, edge[1] * h as f32 - center[1] * h as f32);
    let size = 2.0 * (dx * dx + dy * dy).sqrt();
    NormRect {
        x_center: center[0],
        y_center: center[1],
        width: size / w as f32,
        height: size / h as f32,
        rotation,
    }
}

/// The rotation that turns `from` → `to` (image-normalised points of a `w`×`h` image) to `target`.
fn turn(from: [f32; 2], to: [f32; 2], target: f32, w: u32, h: u32) -> f32 {
    let (w, h) = (w as f32, h as f32);
    rotation_to(from[0] * w, from[1] * h, to[0] * w, to[1] * h, target)
}

/// MediaPipe's AlignmentPointsRectsCalculator on two points: centred on the first, a square twice
/// their distance, rotated so that first → second points at `target` radians.
fn aligned(p0: [f32; 2], p1: [f32; 2], target: f32, w: u32, h: u32) -> NormRect {
    square(p0, p1, turn(p0, p1, target, w, h), w, h)
}

/// A point of a square model input (`INPUT` pixels, no letterbox: the regions are square in
/// pixels) in the image's normalised coordinates, through `roi`.
fn project(roi: &NormRect, x: f32, y: f32) -> [f32; 2] {
    let (dx, dy) = (x / INPUT as f32 - 0.5, y / INPUT as f32 - 0.5);
    let (c, s) = (roi.rotation.cos(), roi.rotation.sin());
    [(c * dx - s * dy) * roi.width + roi.x_center, (s * dx + c * dy) * roi.height + roi.y_center]
}

fn sigmoid(v: f32) -> f32 {
    1.0 / (1.0 + (-v).exp())
}

impl BodyHands {
    /// Wraps the loaded pose landmark and re-crop models.
    pub fn new(pose: Box<dyn Backend>, recrop: Box<dyn Backend>) -> Result<Self, HandsError> {
        for (b, what) in [(&pose, "pose landmark"), (&recrop, "hand re-crop")] {
            if b.input_shape() != [1, INPUT, INPUT, 3] {
                return Err(HandsError::Model(format!(
                    "{what} model input {:?}, expected [1, 256, 256, 3]",
                    b.input_shape()
                )));
            }
        }
        Ok(BodyHands { pose, recrop, outputs: Vec::new() })
    }

    /// The body's region for the pose landmark model (PoseDetectionToRoi): centred on the hips,
    /// the whole-body circle's diameter, upright, × 1.25.
    pub fn body_roi(person: &PersonDetection, w: u32, h: u32) -> NormRect {
        let [k0, k1] = [person.keypoints[0], person.keypoints[1]];
        aligned(k0, k1, PI / 2.0, w, h).transform(w, h, 1.25, 0.0, 0.0, true)
    }

    /// The hand regions (up to two: left, right) of `person` in `img` into `out` (cleared first):
    /// empty when the pose model sees no body there or neither wrist is visible.
    pub fn hand_rois(
        &mut self,
        img: &RgbImage,
        person: &PersonDetection,
        out: &mut Vec<NormRect>,
    ) -> Result<(), HandsError> {
        out.clear();
        let (w, h) = (img.width, img.height);
        let body = Self::body_roi(person, w, h);
        crop_to_tensor(img, &body.to_pixels(w, h), INPUT, INPUT, Border::Replicate, self.pose.input_mut());
        self.pose.invoke(&mut self.outputs)?;
        let (lm, there) = match self.outputs.as_slice() {
            [l, p, ..] if l.len() == POSE_LANDMARKS * 5 && p.len() == 1 => (l, p[0]),
            _ => return Err(HandsError::Model("pose landmark model outputs are not [195, 1, …]".into())),
        };
        if there < MIN_POSE {
            return Ok(());
        }
        let mut regions = [None, None];
        for (region, ids) in regions.iter_mut().zip(HANDS) {
            let at = |i: usize| project(&body, lm[5 * i], lm[5 * i + 1]);
            if sigmoid(lm[5 * ids[0] + 3]) < MIN_WRIST_VISIBILITY {
                continue;
            }
            let (wrist, pinky, index) = (at(ids[0]), at(ids[1]), at(ids[2]));
            // HandDetectionsFromPoseToRects: centred on an estimate of the middle finger, twice
            // its distance to the wrist, wrist → middle upright; then × 2.7, shifted up 0.1.
            let middle = [(2.0 * index[0] + pinky[0]) / 3.0, (2.0 * index[1] + pinky[1]) / 3.0];
            let r = square(middle, wrist, turn(wrist, middle, PI / 2.0, w, h), w, h);
            *region = Some(r.transform(w, h, 2.7, 0.0, -0.1, true));
        }
        for r in regions.into_iter().flatten() {
            out.push(self.recrop(img, &r)?);
        }
        Ok(())
    }

    /// HandRecropByRoi: the re-crop model's two points on the region, aligned at −90°, shifted
    /// up 0.1, squared.
    fn recrop(&mut self, img: &RgbImage, roi: &NormRect) -> Result<NormRect, HandsError> {
        let (w, h) = (img.width, img.height);
        crop_to_tensor(img, &roi.to_pixels(w, h), INPUT, INPUT, Border::Replicate, self.recrop.input_mut());
        self.recrop.invoke(&mut self.outputs)?;
        let p = match self.outputs.first() {
            Some(p) if p.len() == 4 => p,
            _ => return Err(HandsError::Model("hand re-crop model output is not [4]".into())),
        };
        let (a, b) = (project(roi, p[0], p[1]), project(roi, p[2], p[3]));
        Ok(aligned(a, b, -PI / 2.0, w, h).transform(w, h, 1.0, 0.0, -0.1, true))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_from_points_are_mediapipe_s_alignment() {
        // Hips at the centre of a 640 × 480 frame, the body circle's point 120 px straight up:
        // a 240 px square, upright, then × 1.25.
        let d = PersonDetection {
            score: 0.9,
            xmin: 0.4,
            ymin: 0.1,
            width: 0.2,
            height: 0.2,
            keypoints: [[0.5, 0.5], [0.5, 0.25], [0.5, 0.3], [0.5, 0.2]],
        };
        let r = BodyHands::body_roi(&d, 640, 480);
        assert!((r.width * 640.0 - 300.0).abs() < 1e-3 && (r.height * 480.0 - 300.0).abs() < 1e-3, "{r:?}");
        assert!(r.rotation.abs() < 1e-6 && r.x_center == 0.5 && r.y_center == 0.5);
        // A point at the input's centre is the region's centre; its right edge is the region's.
        assert_eq!(project(&r, 128.0, 128.0), [0.5, 0.5]);
        let e = project(&r, 256.0, 128.0);
        assert!((e[0] * 640.0 - (320.0 + 150.0)).abs() < 1e-3, "{e:?}");
        // Turned a quarter: the vector pointing right is brought up.
        let q = aligned([0.5, 0.5], [0.6, 0.5], PI / 2.0, 640, 480);
        assert!((q.rotation - PI / 2.0).abs() < 1e-6, "{q:?}");
    }
}
