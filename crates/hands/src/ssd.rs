//! MediaPipe's single-shot detector post-processing, shared by the palm and the person (pose)
//! detectors: SSD anchor centres (SsdAnchorsCalculator with fixed anchor sizes), box and keypoint
//! decoding with score clipping and sigmoid (TensorsToDetectionsCalculator), weighted non-max
//! suppression (NonMaxSuppressionCalculator, WEIGHTED) and letterbox removal.

use crate::roi::box_iou;

/// An SSD anchor centre (sizes are fixed to 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Anchor {
    /// Centre x in [0, 1].
    pub x: f32,
    /// Centre y in [0, 1].
    pub y: f32,
}

/// SsdAnchorsCalculator's anchor centres for a square `input` and the layers' `strides`: offset
/// 0.5, one aspect ratio (1.0) plus the interpolated scale, so 2 anchors per layer and cell;
/// consecutive layers of the same stride share one feature map.
pub fn anchors(input: usize, strides: &[usize]) -> Vec<Anchor> {
    let mut out = Vec::new();
    let mut layer = 0;
    while layer < strides.len() {
        let mut last = layer;
        let mut per_cell = 0;
        while last < strides.len() && strides[last] == strides[layer] {
            per_cell += 2; // aspect ratio 1.0, and the interpolated scale
            last += 1;
        }
        let fm = input.div_ceil(strides[layer]);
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

/// A detection with `K` keypoints, in image-normalised coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Detection<const K: usize> {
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
    /// The model's keypoints.
    pub keypoints: [[f32; 2]; K],
}

impl<const K: usize> Detection<K> {
    /// Intersection over union of the two boxes.
    pub fn iou(&self, o: &Detection<K>) -> f32 {
        box_iou([self.xmin, self.ymin, self.width, self.height], [o.xmin, o.ymin, o.width, o.height])
    }
}

/// Raw scores are clipped to ±this before the sigmoid (`score_clipping_thresh`).
const SCORE_CLIP: f32 = 100.0;
/// Overlaps above this IoU are one detection (`min_suppression_threshold`).
const NMS_IOU: f32 = 0.3;

/// Decodes the model's `boxes` (per anchor: x, y, w, h, then `K` keypoints' x, y, in input pixels
/// of a square `input`) and raw `scores` into detections scoring at least `min_score`, merged by
/// [`weighted_nms`], the letterbox padding `pad` (left/right, top/bottom, fractions of the input)
/// removed. `None` when the outputs do not have one row per anchor.
pub fn decode<const K: usize>(
    anchors: &[Anchor],
    boxes: &[f32],
    scores: &[f32],
    input: usize,
    pad: (f32, f32),
    min_score: f32,
) -> Option<Vec<Detection<K>>> {
    let coords = 4 + 2 * K;
    if boxes.len() != anchors.len() * coords || scores.len() != anchors.len() {
        return None;
    }
    let mut dets = Vec::new();
    let scale = input as f32;
    for (i, (a, &raw)) in anchors.iter().zip(scores).enumerate() {
        let score = 1.0 / (1.0 + (-raw.clamp(-SCORE_CLIP, SCORE_CLIP)).exp());
        if score < min_score {
            continue;
        }
        let r = &boxes[i * coords..(i + 1) * coords];
        let (cx, cy) = (r[0] / scale + a.x, r[1] / scale + a.y);
        let (w, h) = (r[2] / scale, r[3] / scale);
        let mut keypoints = [[0f32; 2]; K];
        for (k, kp) in keypoints.iter_mut().enumerate() {
            *kp = [r[4 + 2 * k] / scale + a.x, r[5 + 2 * k] / scale + a.y];
        }
        dets.push(Detection {
            score,
            xmin: cx - w / 2.0,
            ymin: cy - h / 2.0,
            width: w,
            height: h,
            keypoints,
        });
    }
    let mut dets = weighted_nms(dets);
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
    Some(dets)
}

/// Weighted non-max suppression (MediaPipe's WEIGHTED algorithm, IoU > 0.3 merges): best first,
/// each kept detection the score-weighted mean of the ones it overlaps.
pub fn weighted_nms<const K: usize>(mut dets: Vec<Detection<K>>) -> Vec<Detection<K>> {
    dets.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut out = Vec::new();
    let mut remained = dets;
    while let Some(top) = remained.first().copied() {
        let (cands, rest): (Vec<Detection<K>>, Vec<Detection<K>>) =
            remained.iter().partition(|d| d.iou(&top) > NMS_IOU);
        let mut w = top;
        if !cands.is_empty() {
            let total: f32 = cands.iter().map(|c| c.score).sum();
            let (mut x0, mut y0, mut x1, mut y1) = (0.0, 0.0, 0.0, 0.0);
            let mut kp = [[0f32; 2]; K];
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

/// The letterbox of a `w`×`h` image into a square input: the centred square crop rectangle (in
/// pixels, the long side) and the padding (left/right, top/bottom) as fractions of the input.
pub fn letterbox(w: f32, h: f32) -> (crate::image::PixelRect, (f32, f32)) {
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
    (crate::image::PixelRect { cx: w / 2.0, cy: h / 2.0, w: rw, h: rh, rotation: 0.0 }, (pad_x, pad_y))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn palm_and_pose_anchor_layouts() {
        let a = anchors(192, &[8, 16, 16, 16]);
        assert_eq!(a.len(), 2016);
        // First layer: 24×24 cells, 2 anchors each.
        assert_eq!(a[0], Anchor { x: 0.5 / 24.0, y: 0.5 / 24.0 });
        assert_eq!(a[1], a[0]);
        assert_eq!(a[2].x, 1.5 / 24.0);
        // Second group: 12×12 cells, 6 anchors each, starting at 1152.
        assert_eq!(a[1152], Anchor { x: 0.5 / 12.0, y: 0.5 / 12.0 });
        assert_eq!(a[1157], a[1152]);
        assert_eq!(a[1158].x, 1.5 / 12.0);
        assert_eq!(a[2015], Anchor { x: 11.5 / 12.0, y: 11.5 / 12.0 });
        // The person detector: 28² × 2 + 14² × 2 + 7² × 6 = 2254 (pose_detection.tflite's rows).
        let p = anchors(224, &[8, 16, 32, 32, 32]);
        assert_eq!(p.len(), 2254);
        assert_eq!(p[1568], Anchor { x: 0.5 / 14.0, y: 0.5 / 14.0 });
        assert_eq!(p[1960], Anchor { x: 0.5 / 7.0, y: 0.5 / 7.0 });
        assert_eq!(p[1965], p[1960]);
        assert_eq!(p[2253], Anchor { x: 6.5 / 7.0, y: 6.5 / 7.0 });
    }

    fn det(score: f32, x: f32) -> Detection<7> {
        Detection { score, xmin: x, ymin: 0.1, width: 0.2, height: 0.2, keypoints: [[x, 0.1]; 7] }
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

    #[test]
    fn decode_maps_rows_to_boxes_and_refuses_other_shapes() {
        let a = anchors(192, &[8, 16, 16, 16]);
        let mut boxes = vec![0.0; a.len() * 8];
        let mut scores = vec![-10.0; a.len()];
        // Anchor 2 (centre 1.5/24, 0.5/24): offset 19.2 px right, a 38.4 px box, one keypoint.
        boxes[2 * 8..3 * 8].copy_from_slice(&[19.2, 0.0, 38.4, 38.4, 0.0, 9.6, 0.0, 0.0]);
        scores[2] = 3.0;
        let d: Vec<Detection<2>> = decode(&a, &boxes, &scores, 192, (0.0, 0.125), 0.5).unwrap();
        assert_eq!(d.len(), 1);
        let cx = 1.5 / 24.0 + 0.1;
        assert!((d[0].xmin - (cx - 0.1)).abs() < 1e-6 && (d[0].width - 0.2).abs() < 1e-6);
        // Letterbox removal: y' = (y − 0.125) / 0.75.
        let ky = (0.5 / 24.0 + 0.05 - 0.125) / 0.75;
        assert!((d[0].keypoints[0][1] - ky).abs() < 1e-6, "{:?}", d[0].keypoints);
        assert!((d[0].score - 1.0 / (1.0 + (-3.0f32).exp())).abs() < 1e-6);
        assert!(decode::<2>(&a, &boxes[1..], &scores, 192, (0.0, 0.0), 0.5).is_none());
        assert!(decode::<3>(&a, &boxes, &scores, 192, (0.0, 0.0), 0.5).is_none());
    }
}
