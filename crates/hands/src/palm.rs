//! Palm detection (MediaPipe PalmDetectionCpu): letterboxed 192×192 input, SSD anchors (2,016),
//! box/keypoint decoding, score clipping and sigmoid, weighted non-max suppression, letterbox
//! removal; and the palm → hand ROI conversion (PalmDetectionDetectionToRoi).

use crate::backend::Backend;
use crate::image::{crop_to_tensor, Border, PixelRect, RgbImage};
use crate::roi::{box_iou, rotation_to_vertical, NormRect};
use crate::HandsError;

/// Model input side.
pub const INPUT: usize = 192;
/// Number of anchors / boxes.
pub const NUM_BOXES: usize = 2016;
const NUM_COORDS: usize = 18;
const NUM_KEYPOINTS: usize = 7;
const SCORE_CLIP: f32 = 100.0;
const NMS_IOU: f32 = 0.3;

/// An SSD anchor centre (sizes are fixed to 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Anchor {
    /// Centre x in [0, 1].
    pub x: f32,
    /// Centre y in [0, 1].
    pub y: f32,
}

/// MediaPipe's SsdAnchorsCalculator with the palm options: 4 layers, strides 8, 16, 16, 16,
/// offset 0.5, one aspect ratio plus the interpolated scale (2 anchors per layer), fixed size.
pub fn anchors() -> Vec<Anchor> {
    let strides = [8usize, 16, 16, 16];
    let mut out = Vec::with_capacity(NUM_BOXES);
    let mut layer = 0;
    while layer < strides.len() {
        let mut last = layer;
        let mut per_cell = 0;
        while last < strides.len() && strides[last] == strides[layer] {
            per_cell += 2; // aspect ratio 1.0, and the interpolated scale
            last += 1;
        }
        let fm = INPUT.div_ceil(strides[layer]);
        for y in 0..fm {
            for x in 0..fm {
                for _ in 0..per_cell {
                    out.push(Anchor { x: (x as f32 + 0.5) / fm as f32, y: (y as f32 + 0.5) / fm as f32 });
                }
            }
        }
        layer = last;
    }
    out
}

/// A palm detection in image-normalised coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PalmDetection {
    /// Score after the sigmoid.
    pub score: f32,
    /// Box left.
    pub xmin: f32,
    /// Box top.
    pub ymin: f32,
    /// Box width.
    pub width: f32,
    /// Box height.
    pub height: f32,
    /// 7 keypoints (0 wrist centre, 2 middle-finger MCP, …).
    pub keypoints: [[f32; 2]; NUM_KEYPOINTS],
}

impl PalmDetection {
    fn iou(&self, o: &PalmDetection) -> f32 {
        box_iou([self.xmin, self.ymin, self.width, self.height], [o.xmin, o.ymin, o.width, o.height])
    }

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

/// Weighted non-max suppression (MediaPipe's WEIGHTED algorithm, IoU > 0.3 merges).
pub fn weighted_nms(mut dets: Vec<PalmDetection>) -> Vec<PalmDetection> {
    dets.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut out = Vec::new();
    let mut remained = dets;
    while let Some(top) = remained.first().copied() {
        let (cands, rest): (Vec<PalmDetection>, Vec<PalmDetection>) =
            remained.iter().partition(|d| d.iou(&top) > NMS_IOU);
        let mut w = top;
        if !cands.is_empty() {
            let total: f32 = cands.iter().map(|c| c.score).sum();
            let (mut x0, mut y0, mut x1, mut y1) = (0.0, 0.0, 0.0, 0.0);
            let mut kp = [[0f32; 2]; NUM_KEYPOINTS];
            for c in &cands {
                x0 += c.xmin * c.score;
                y0 += c.ymin * c.score;
                x1 += (c.xmin + c.width) * c.score;
                y1 += (c.ymin + c.height) * c.score;
                for (k, p) in kp.iter_mut().zip(&c.keypoints) {
                    k[0] += p[0] * c.score;
                    k[1] += p[1] * c.score;
                }
            }
            w.xmin = x0 / total;
            w.ymin = y0 / total;
            w.width = x1 / total - w.xmin;
            w.height = y1 / total - w.ymin;
            for k in &mut kp {
                k[0] /= total;
                k[1] /= total;
            }
            w.keypoints = kp;
        }
        out.push(w);
        if rest.len() == remained.len() {
            break;
        }
        remained = rest;
    }
    out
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
        let (w, h) = (img.width as f32, img.height as f32);
        let (mut rw, mut rh) = (w, h);
        let (mut pad_x, mut pad_y) = (0.0, 0.0);
        let roi_aspect = h / w;
        if 1.0 > roi_aspect {
            rh = w;
            pad_y = (1.0 - roi_aspect) / 2.0;
        } else {
            rw = h;
            pad_x = (1.0 - 1.0 / roi_aspect) / 2.0;
        }
        let roi = PixelRect { cx: w / 2.0, cy: h / 2.0, w: rw, h: rh, rotation: 0.0 };
        crop_to_tensor(img, &roi, INPUT, INPUT, Border::Zero, self.backend.input_mut());
        (pad_x, pad_y)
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
        let (boxes, scores) = match self.outputs.as_slice() {
            [b, s, ..] if b.len() == NUM_BOXES * NUM_COORDS && s.len() == NUM_BOXES => (b, s),
            _ => return Err(HandsError::Model("palm model outputs are not [2016×18, 2016]".into())),
        };
        let mut dets = Vec::new();
        let scale = INPUT as f32;
        for (i, (a, &raw)) in self.anchors.iter().zip(scores.iter()).enumerate() {
            let score = 1.0 / (1.0 + (-raw.clamp(-SCORE_CLIP, SCORE_CLIP)).exp());
            if score < min_score {
                continue;
            }
            let r = &boxes[i * NUM_COORDS..(i + 1) * NUM_COORDS];
            let (cx, cy) = (r[0] / scale + a.x, r[1] / scale + a.y);
            let (w, h) = (r[2] / scale, r[3] / scale);
            let mut keypoints = [[0f32; 2]; NUM_KEYPOINTS];
            for (k, kp) in keypoints.iter_mut().enumerate() {
                *kp = [r[4 + 2 * k] / scale + a.x, r[5 + 2 * k] / scale + a.y];
            }
            dets.push(PalmDetection {
                score,
                xmin: cx - w / 2.0,
                ymin: cy - h / 2.0,
                width: w,
                height: h,
                keypoints,
            });
        }
        let mut dets = weighted_nms(dets);
        // Letterbox removal.
        let (px, py) = pad;
        let (sx, sy) = (1.0 - 2.0 * px, 1.0 - 2.0 * py);
        for d in &mut dets {
            d.xmin = (d.xmin - px) / sx;
            d.ymin = (d.ymin - py) / sy;
            d.width /= sx;
            d.height /= sy;
            for k in &mut d.keypoints {
                k[0] = (k[0] - px) / sx;
                k[1] = (k[1] - py) / sy;
            }
        }
        Ok(dets)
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
    fn anchors_match_the_ssd_layout() {
        let a = anchors();
        assert_eq!(a.len(), NUM_BOXES);
        // First layer: 24×24 cells, 2 anchors each.
        assert_eq!(a[0], Anchor { x: 0.5 / 24.0, y: 0.5 / 24.0 });
        assert_eq!(a[1], a[0]);
        assert_eq!(a[2].x, 1.5 / 24.0);
        // Second group: 12×12 cells, 6 anchors each, starting at 1152.
        assert_eq!(a[1152], Anchor { x: 0.5 / 12.0, y: 0.5 / 12.0 });
        assert_eq!(a[1157], a[1152]);
        assert_eq!(a[1158].x, 1.5 / 12.0);
        assert_eq!(a[2015], Anchor { x: 11.5 / 12.0, y: 11.5 / 12.0 });
    }

    fn det(score: f32, x: f32) -> PalmDetection {
        PalmDetection { score, xmin: x, ymin: 0.1, width: 0.2, height: 0.2, keypoints: [[x, 0.1]; 7] }
    }

    #[test]
    fn weighted_nms_merges_overlaps_by_score() {
        let out = weighted_nms(vec![det(0.6, 0.12), det(0.9, 0.1), det(0.8, 0.6)]);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].score, 0.9);
        // Weighted mean of xmin 0.1 (0.9) and 0.12 (0.6).
        assert!((out[0].xmin - (0.1 * 0.9 + 0.12 * 0.6) / 1.5).abs() < 1e-6);
        assert!((out[0].keypoints[0][0] - out[0].xmin).abs() < 1e-6);
        assert_eq!(out[1].xmin, 0.6);
    }
}
