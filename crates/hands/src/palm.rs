//! Palm detection (MediaPipe PalmDetectionCpu): letterboxed 192×192 input, SSD anchors (2,016),
//! box/keypoint decoding, score clipping and sigmoid, weighted non-max suppression, letterbox
//! removal; and the palm → hand ROI conversion (PalmDetectionDetectionToRoi).

use crate::backend::Backend;
use crate::image::{crop_to_tensor, Border, PixelRect, RgbImage};
use crate::roi::{rotation_to_vertical, NormRect};
use crate::ssd::{decode, Anchor};
use crate::HandsError;

pub use crate::ssd::weighted_nms;

/// Model input side.
pub const INPUT: usize = 192;
/// Number of anchors / boxes.
pub const NUM_BOXES: usize = 2016;
const NUM_COORDS: usize = 18;
const NUM_KEYPOINTS: usize = 7;
/// The palm model's SSD layers.
const STRIDES: [usize; 4] = [8, 16, 16, 16];

/// MediaPipe's SsdAnchorsCalculator with the palm options: 4 layers, strides 8, 16, 16, 16,
/// offset 0.5, one aspect ratio plus the interpolated scale (2 anchors per layer), fixed size.
pub fn anchors() -> Vec<Anchor> {
    crate::ssd::anchors(INPUT, &STRIDES)
}

/// A palm detection in image-normalised coordinates; its 7 keypoints are 0 wrist centre, 2
/// middle-finger MCP, ….
pub type PalmDetection = crate::ssd::Detection<NUM_KEYPOINTS>;

impl PalmDetection {
    /// The hand ROI: rect from the box, rotated so wrist → middle MCP points up, shifted up by half
    /// its height, squared on the long side and scaled by 2.6.
    pub fn to_roi(&self, img_w: u32, img_h: u32) -> NormRect {
        let (iw, ih) = (img_w as f32, img_h as f32);
        let k0 = self.keypoints[0];
        let k2 = self.keypoints[2];
        let rotation = rotation_to_vertical(k0[0] * iw, k0[1] * ih, k2[0] * iw, k2[1] * ih);
        let r = NormRect {
            x_center: self.xmin + self.width / 2.0,
            y_center: self.ymin + self.height / 2.0,
            width: self.width,
            height: self.height,
            rotation,
        };
        r.transform(img_w, img_h, 2.6, 0.0, -0.5, true)
    }
}

/// The palm detector: model, anchors and reusable buffers.
pub struct PalmDetector {
    backend: Box<dyn Backend>,
    anchors: Vec<Anchor>,
    outputs: Vec<Vec<f32>>,
}

impl PalmDetector {
    /// Wraps a loaded palm model.
    pub fn new(backend: Box<dyn Backend>) -> Result<Self, HandsError> {
        if backend.input_shape() != [1, INPUT, INPUT, 3] {
            return Err(HandsError::Model(format!(
                "palm model input {:?}, expected [1, 192, 192, 3]",
                backend.input_shape()
            )));
        }
        Ok(PalmDetector { backend, anchors: anchors(), outputs: Vec::new() })
    }

    /// The backend's name.
    pub fn backend_name(&self) -> &'static str {
        self.backend.name()
    }

    /// Letterboxes `img` into the input tensor; returns the padding (left/right, top/bottom) as
    /// fractions of the tensor.
    pub fn prepare(&mut self, img: &RgbImage) -> (f32, f32) {
        let (roi, pad) = crate::ssd::letterbox(img.width as f32, img.height as f32);
        crop_to_tensor(img, &roi, INPUT, INPUT, Border::Zero, self.backend.input_mut());
        pad
    }

    /// Puts the square window `win` of `img` (pixels, inside the image) into the input tensor,
    /// unpadded: [`infer`](Self::infer) with no padding then gives palms in the window's
    /// coordinates ([`crate::search::to_frame`] maps them to the frame's).
    pub fn prepare_window(&mut self, img: &RgbImage, win: &PixelRect) {
        crop_to_tensor(img, win, INPUT, INPUT, Border::Zero, self.backend.input_mut());
    }

    /// Runs the model on the prepared input and decodes the palms with score ≥ `min_score`.
    pub fn infer(&mut self, pad: (f32, f32), min_score: f32) -> Result<Vec<PalmDetection>, HandsError> {
        self.backend.invoke(&mut self.outputs)?;
        match self.outputs.as_slice() {
            [boxes, scores, ..] => decode(&self.anchors, boxes, scores, INPUT, pad, min_score),
            _ => None,
        }
        .ok_or_else(|| HandsError::Model("palm model outputs are not [2016×18, 2016]".into()))
    }

    /// Where the last [`infer`](Self::infer) with padding `pad` saw palm-like evidence: the
    /// centres (image-normalised) of the anchors whose score reached `min_score`, however far below
    /// the detection threshold (for the small-hand search to look closer there).
    pub fn hot_spots(&self, pad: (f32, f32), min_score: f32, out: &mut Vec<[f32; 2]>) {
        out.clear();
        let Some(scores) = self.outputs.get(1).filter(|s| s.len() == NUM_BOXES) else { return };
        let Some(boxes) = self.outputs.first().filter(|b| b.len() == NUM_BOXES * NUM_COORDS) else { return };
        let raw_min = (min_score / (1.0 - min_score)).ln();
        let (px, py) = pad;
        let (sx, sy) = (1.0 - 2.0 * px, 1.0 - 2.0 * py);
        let scale = INPUT as f32;
        for (i, (a, &raw)) in self.anchors.iter().zip(scores.iter()).enumerate() {
            if raw >= raw_min {
                let r = &boxes[i * NUM_COORDS..i * NUM_COORDS + 2];
                out.push([((r[0] / scale + a.x) - px) / sx, ((r[1] / scale + a.y) - py) / sy]);
            }
        }
    }

    /// Letterbox, run, decode: palms with score ≥ `min_score`, best first.
    pub fn detect(&mut self, img: &RgbImage, min_score: f32) -> Result<Vec<PalmDetection>, HandsError> {
        let pad = self.prepare(img);
        self.infer(pad, min_score)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_palm_anchors_are_the_model_s_rows() {
        assert_eq!(anchors().len(), NUM_BOXES);
        assert_eq!(NUM_COORDS, 4 + 2 * NUM_KEYPOINTS);
    }
}
