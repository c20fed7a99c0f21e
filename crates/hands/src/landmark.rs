//! The hand landmark model (MediaPipe HandLandmarkCpu): rotated 224×224 crop of the ROI, 21
//! landmarks (x, y in ROI pixels, z scaled like x with `normalize_z` 0.4), hand presence,
//! handedness, and world landmarks; projection back to the image.

use crate::backend::Backend;
use crate::image::{crop_to_tensor, Border, PixelBox, PixelRect, RgbImage};
use crate::roi::NormRect;
use crate::HandsError;

/// Model input side.
pub const INPUT: usize = 224;
const NORMALIZE_Z: f32 = 0.4;

/// One hand found by the landmark model.
#[derive(Clone, Debug, PartialEq)]
pub struct HandLandmarks {
    /// 21 landmarks, image-normalised x, y; z relative depth on the scale of x.
    pub landmarks: [[f32; 3]; 21],
    /// 21 world landmarks in metres, origin near the hand centre.
    pub world_landmarks: [[f32; 3]; 21],
    /// `Left` or `Right` as MediaPipe reports it (it assumes a mirrored image).
    pub handedness: &'static str,
    /// Score of that handedness.
    pub handedness_score: f32,
    /// Hand presence score.
    pub presence: f32,
    /// The ROI the landmarks were computed in.
    pub roi: NormRect,
}

/// The landmark model with reusable buffers.
pub struct HandLandmarker {
    backend: Box<dyn Backend>,
    outputs: Vec<Vec<f32>>,
}

impl HandLandmarker {
    /// Wraps a loaded landmark model.
    pub fn new(backend: Box<dyn Backend>) -> Result<Self, HandsError> {
        if backend.input_shape() != [1, INPUT, INPUT, 3] {
            return Err(HandsError::Model(format!(
                "landmark model input {:?}, expected [1, 224, 224, 3]",
                backend.input_shape()
            )));
        }
        Ok(HandLandmarker { backend, outputs: Vec::new() })
    }

    /// Crops `roi` into the input tensor (letterboxing to square when the ROI is not square in
    /// pixels); returns the padding (x, y) as fractions of the tensor.
    pub fn prepare(&mut self, img: &RgbImage, roi: &NormRect) -> (f32, f32) {
        let (p, pad) = crop_rect(roi, img.width, img.height);
        crop_to_tensor(img, &p, INPUT, INPUT, Border::Replicate, self.backend.input_mut());
        pad
    }
}

/// The square pixel rectangle [`HandLandmarker::prepare`] crops for `roi` in a `w × h` image (the
/// ROI letterboxed to square), and the padding (x, y) as fractions of the tensor.
fn crop_rect(roi: &NormRect, w: u32, h: u32) -> (PixelRect, (f32, f32)) {
    let mut p = roi.to_pixels(w, h);
    let (mut pad_x, mut pad_y) = (0.0, 0.0);
    let roi_aspect = p.h / p.w;
    if 1.0 > roi_aspect {
        pad_y = (1.0 - roi_aspect) / 2.0;
        p.h = p.w;
    } else if roi_aspect > 1.0 {
        pad_x = (1.0 - 1.0 / roi_aspect) / 2.0;
        p.w = p.h;
    }
    (p, (pad_x, pad_y))
}

/// The pixels of a `w × h` image that [`HandLandmarker::prepare`] reads for `roi`.
pub fn crop_box(roi: &NormRect, w: u32, h: u32) -> PixelBox {
    crate::image::crop_bounds(w, h, &crop_rect(roi, w, h).0, INPUT, INPUT)
}

impl HandLandmarker {
    /// Runs the model on the prepared input; `None` when presence < `min_presence`.
    pub fn infer(
        &mut self,
        roi: &NormRect,
        pad: (f32, f32),
        min_presence: f32,
    ) -> Result<Option<HandLandmarks>, HandsError> {
        self.backend.invoke(&mut self.outputs)?;
        let (lm, presence, hand, world) = match self.outputs.as_slice() {
            [l, p, h, w, ..] if l.len() == 63 && p.len() == 1 && h.len() == 1 && w.len() == 63 => {
                (l, p[0], h[0], w)
            }
            _ => return Err(HandsError::Model("landmark model outputs are not [63, 1, 1, 63]".into())),
        };
        if presence < min_presence {
            return Ok(None);
        }
        let (px, py) = pad;
        let (sx, sy) = (1.0 - 2.0 * px, 1.0 - 2.0 * py);
        let (c, s) = (roi.rotation.cos(), roi.rotation.sin());
        let mut landmarks = [[0f32; 3]; 21];
        let mut world_landmarks = [[0f32; 3]; 21];
        for i in 0..21 {
            let x = (lm[3 * i] / INPUT as f32 - px) / sx;
            let y = (lm[3 * i + 1] / INPUT as f32 - py) / sy;
            let z = lm[3 * i + 2] / INPUT as f32 / NORMALIZE_Z / sx;
            let (dx, dy) = (x - 0.5, y - 0.5);
            landmarks[i] = [
                (c * dx - s * dy) * roi.width + roi.x_center,
                (s * dx + c * dy) * roi.height + roi.y_center,
                z * roi.width,
            ];
            let (wx, wy, wz) = (world[3 * i], world[3 * i + 1], world[3 * i + 2]);
            world_landmarks[i] = [c * wx - s * wy, s * wx + c * wy, wz];
        }
        let (handedness, handedness_score) =
            if hand >= 1.0 - hand { ("Left", hand) } else { ("Right", 1.0 - hand) };
        Ok(Some(HandLandmarks {
            landmarks,
            world_landmarks,
            handedness,
            handedness_score,
            presence,
            roi: *roi,
        }))
    }

    /// Crop, run, decode.
    pub fn run(
        &mut self,
        img: &RgbImage,
        roi: &NormRect,
        min_presence: f32,
    ) -> Result<Option<HandLandmarks>, HandsError> {
        let pad = self.prepare(img, roi);
        self.infer(roi, pad, min_presence)
    }
}
