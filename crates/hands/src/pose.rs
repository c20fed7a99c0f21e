//! The person detector (MediaPipe PoseDetectionCpu, `pose_detection.tflite` of the same pinned
//! wheel): letterboxed 224×224 input in [-1, 1], 2,254 SSD anchors, a box and 4 keypoints per
//! person, weighted non-max suppression. diversign uses it to say that a diver is in view when no
//! hand is found (black gloves, hands too small or hidden), not to find hands
//! (docs/perception.md "A diver in view, no hand found").

use crate::backend::Backend;
use crate::image::{crop_to_tensor, Border, RgbImage};
use crate::ssd::{decode, Anchor, Detection};
use crate::HandsError;

/// The model file (in [`crate::models::MODELS`]).
pub const MODEL: &str = "pose_detection.tflite";
/// Model input side.
pub const INPUT: usize = 224;
/// Number of anchors / boxes.
pub const NUM_BOXES: usize = 2254;
/// The person model's SSD layers.
const STRIDES: [usize; 5] = [8, 16, 32, 32, 32];
/// MediaPipe's score threshold for a person (`min_score_thresh`).
pub const MIN_SCORE: f32 = 0.5;

/// A person: the box is MediaPipe's (around the face); the keypoints are 0 the hips' midpoint, 1 a
/// point on the circle around the whole body (centred on 0), 2 the shoulders' midpoint, 3 a point
/// on the circle around the upper body (centred on 2).
pub type PersonDetection = Detection<4>;

/// A person seen in a frame, as perception reports it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PersonSeen {
    /// The detector's score (0.5–1).
    pub score: f32,
    /// The body's centre (the hips' midpoint), image-normalised.
    pub center: [f32; 2],
    /// The diameter of the circle around the whole body, pixels.
    pub body_px: f32,
}

impl PersonSeen {
    /// The person of detection `d` in a `w`×`h` image.
    pub fn new(d: &PersonDetection, w: u32, h: u32) -> PersonSeen {
        let [c, e] = [d.keypoints[0], d.keypoints[1]];
        let (dx, dy) = ((e[0] - c[0]) * w as f32, (e[1] - c[1]) * h as f32);
        PersonSeen { score: d.score, center: c, body_px: 2.0 * (dx * dx + dy * dy).sqrt() }
    }
}

/// The person detector: model, anchors and reusable buffers.
pub struct PersonDetector {
    backend: Box<dyn Backend>,
    anchors: Vec<Anchor>,
    outputs: Vec<Vec<f32>>,
}

impl PersonDetector {
    /// Wraps a loaded `pose_detection.tflite`.
    pub fn new(backend: Box<dyn Backend>) -> Result<Self, HandsError> {
        if backend.input_shape() != [1, INPUT, INPUT, 3] {
            return Err(HandsError::Model(format!(
                "person model input {:?}, expected [1, 224, 224, 3]",
                backend.input_shape()
            )));
        }
        Ok(PersonDetector { backend, anchors: crate::ssd::anchors(INPUT, &STRIDES), outputs: Vec::new() })
    }

    /// The people in `img` scoring at least `min_score`, best first.
    pub fn detect(&mut self, img: &RgbImage, min_score: f32) -> Result<Vec<PersonDetection>, HandsError> {
        let (roi, pad) = crate::ssd::letterbox(img.width as f32, img.height as f32);
        let input = self.backend.input_mut();
        crop_to_tensor(img, &roi, INPUT, INPUT, Border::Zero, input);
        // The model takes [-1, 1] (ImageToTensorCalculator's output_tensor_float_range).
        for v in input.iter_mut() {
            *v = 2.0 * *v - 1.0;
        }
        self.backend.invoke(&mut self.outputs)?;
        match self.outputs.as_slice() {
            [boxes, scores, ..] => decode(&self.anchors, boxes, scores, INPUT, pad, min_score),
            _ => None,
        }
        .ok_or_else(|| HandsError::Model("person model outputs are not [2254×12, 2254]".into()))
    }

    /// The best person in `img` scoring at least `min_score`, if any.
    pub fn best(&mut self, img: &RgbImage, min_score: f32) -> Result<Option<PersonSeen>, HandsError> {
        Ok(self.detect(img, min_score)?.first().map(|d| PersonSeen::new(d, img.width, img.height)))
    }

    /// The backend's name.
    pub fn backend_name(&self) -> &'static str {
        self.backend.name()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_body_is_the_circle_around_the_hips() {
        let d = PersonDetection {
            score: 0.9,
            xmin: 0.4,
            ymin: 0.1,
            width: 0.2,
            height: 0.2,
            keypoints: [[0.5, 0.6], [0.5, 0.1], [0.5, 0.3], [0.5, 0.05]],
        };
        // 0.5 of a 480 px height: radius 240 px, diameter 480.
        let p = PersonSeen::new(&d, 640, 480);
        assert!((p.body_px - 480.0).abs() < 1e-3, "{p:?}");
        assert_eq!(p.center, [0.5, 0.6]);
    }
}
