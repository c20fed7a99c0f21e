//! Normalised rotated rectangles and the ROI maths of the MediaPipe hands graph:
//! detection → rect (rotation from two keypoints), rect transformation (shift, square, scale),
//! landmarks → rect, and the IoU used by association.

use crate::image::PixelRect;
use std::f32::consts::PI;

/// A rotated rectangle in image-normalised coordinates (MediaPipe's `NormalizedRect`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NormRect {
    /// Centre x / image width.
    pub x_center: f32,
    /// Centre y / image height.
    pub y_center: f32,
    /// Width / image width.
    pub width: f32,
    /// Height / image height.
    pub height: f32,
    /// Rotation in radians.
    pub rotation: f32,
}

/// Angle normalised to [−π, π).
pub fn normalize_radians(a: f32) -> f32 {
    a - 2.0 * PI * ((a - (-PI)) / (2.0 * PI)).floor()
}

impl NormRect {
    /// The rectangle in pixels.
    pub fn to_pixels(&self, w: u32, h: u32) -> PixelRect {
        PixelRect {
            cx: self.x_center * w as f32,
            cy: self.y_center * h as f32,
            w: self.width * w as f32,
            h: self.height * h as f32,
            rotation: self.rotation,
        }
    }

    /// MediaPipe's RectTransformationCalculator: shift (in the rotated frame), square on the long
    /// side (in pixels), then scale.
    pub fn transform(
        &self,
        img_w: u32,
        img_h: u32,
        scale: f32,
        shift_x: f32,
        shift_y: f32,
        square_long: bool,
    ) -> NormRect {
        let (iw, ih) = (img_w as f32, img_h as f32);
        let mut r = *self;
        let (w, h, rot) = (r.width, r.height, r.rotation);
        if rot == 0.0 {
            r.x_center += w * shift_x;
            r.y_center += h * shift_y;
        } else {
            let xs = (iw * w * shift_x * rot.cos() - ih * h * shift_y * rot.sin()) / iw;
            let ys = (iw * w * shift_x * rot.sin() + ih * h * shift_y * rot.cos()) / ih;
            r.x_center += xs;
            r.y_center += ys;
        }
        if square_long {
            let long = (w * iw).max(h * ih);
            r.width = long / iw;
            r.height = long / ih;
        }
        r.width *= scale;
        r.height *= scale;
        r
    }

    /// Intersection over union of the axis-aligned boxes (rotation ignored), as MediaPipe's
    /// association calculator computes it.
    pub fn iou(&self, o: &NormRect) -> f32 {
        box_iou(
            [self.x_center - self.width / 2.0, self.y_center - self.height / 2.0, self.width, self.height],
            [o.x_center - o.width / 2.0, o.y_center - o.height / 2.0, o.width, o.height],
        )
    }
}

/// Intersection over union of two boxes `[x_min, y_min, width, height]` (0 when they do not
/// overlap or the union is empty), MediaPipe's `IntersectionOverUnion`.
pub fn box_iou(a: [f32; 4], b: [f32; 4]) -> f32 {
    let iw = (a[0] + a[2]).min(b[0] + b[2]) - a[0].max(b[0]);
    let ih = (a[1] + a[3]).min(b[1] + b[3]) - a[1].max(b[1]);
    if iw < 0.0 || ih < 0.0 {
        return 0.0;
    }
    let inter = iw * ih;
    let union = a[2] * a[3] + b[2] * b[3] - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// Rotation that makes the vector from `(x0, y0)` to `(x1, y1)` (pixels) point up.
pub fn rotation_to_vertical(x0: f32, y0: f32, x1: f32, y1: f32) -> f32 {
    rotation_to(x0, y0, x1, y1, PI * 0.5)
}

/// Rotation that turns the vector from `(x0, y0)` to `(x1, y1)` (pixels) to `target` radians
/// (MediaPipe's `rotation_vector_target_angle`; π/2 is up).
pub fn rotation_to(x0: f32, y0: f32, x1: f32, y1: f32, target: f32) -> f32 {
    normalize_radians(target - (-(y1 - y0)).atan2(x1 - x0))
}

/// Landmarks that make the tracking ROI: wrist, and the MCP/PIP joints of every finger
/// (MediaPipe's HandLandmarkLandmarksToRoi split: 0–3, 5–6, 9–10, 13–14, 17–18).
pub const ROI_LANDMARKS: [usize; 12] = [0, 1, 2, 3, 5, 6, 9, 10, 13, 14, 17, 18];

/// HandLandmarksToRectCalculator on the ROI subset, then the tracking transformation
/// (scale 2.0, shift_y −0.1, square long side).
pub fn rect_from_landmarks(lm: &[[f32; 3]; 21], img_w: u32, img_h: u32) -> NormRect {
    let (iw, ih) = (img_w as f32, img_h as f32);
    let pts: [[f32; 2]; ROI_LANDMARKS.len()] = ROI_LANDMARKS.map(|i| [lm[i][0], lm[i][1]]);
    // Rotation: wrist → mean of (index MCP + ring MCP)/2 and middle MCP (subset indices 4, 8, 6).
    let (x0, y0) = (pts[0][0] * iw, pts[0][1] * ih);
    let x1 = ((pts[4][0] + pts[8][0]) / 2.0 + pts[6][0]) / 2.0 * iw;
    let y1 = ((pts[4][1] + pts[8][1]) / 2.0 + pts[6][1]) / 2.0 * ih;
    let rotation = rotation_to_vertical(x0, y0, x1, y1);
    let reverse = normalize_radians(-rotation);
    // MediaPipe starts the maxima at `numeric_limits<float>::min()` (the smallest *positive* float);
    // kept for parity (it only matters when every coordinate is negative).
    let (mut minx, mut miny, mut maxx, mut maxy) = (f32::MAX, f32::MAX, f32::MIN_POSITIVE, f32::MIN_POSITIVE);
    for p in &pts {
        minx = minx.min(p[0]);
        maxx = maxx.max(p[0]);
        miny = miny.min(p[1]);
        maxy = maxy.max(p[1]);
    }
    let (acx, acy) = ((maxx + minx) / 2.0, (maxy + miny) / 2.0);
    let (mut pminx, mut pminy, mut pmaxx, mut pmaxy) =
        (f32::MAX, f32::MAX, f32::MIN_POSITIVE, f32::MIN_POSITIVE);
    let (cr, sr) = (reverse.cos(), reverse.sin());
    for p in &pts {
        let ox = (p[0] - acx) * iw;
        let oy = (p[1] - acy) * ih;
        let px = ox * cr - oy * sr;
        let py = ox * sr + oy * cr;
        pminx = pminx.min(px);
        pmaxx = pmaxx.max(px);
        pminy = pminy.min(py);
        pmaxy = pmaxy.max(py);
    }
    let (pcx, pcy) = ((pmaxx + pminx) / 2.0, (pmaxy + pminy) / 2.0);
    let (c, s) = (rotation.cos(), rotation.sin());
    let cx = pcx * c - pcy * s + iw * acx;
    let cy = pcx * s + pcy * c + ih * acy;
    let r = NormRect {
        x_center: cx / iw,
        y_center: cy / ih,
        width: (pmaxx - pminx) / iw,
        height: (pmaxy - pminy) / ih,
        rotation,
    };
    r.transform(img_w, img_h, 2.0, 0.0, -0.1, true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_points_the_vector_up() {
        // Already pointing up (y decreasing): no rotation.
        assert!(rotation_to_vertical(0.0, 10.0, 0.0, 0.0).abs() < 1e-6);
        // Pointing right: rotate by +90°.
        assert!((rotation_to_vertical(0.0, 0.0, 10.0, 0.0) - PI / 2.0).abs() < 1e-6);
        assert!((normalize_radians(3.0 * PI) + PI).abs() < 1e-5);
    }

    #[test]
    fn transform_squares_and_scales_in_pixels() {
        let r = NormRect { x_center: 0.5, y_center: 0.5, width: 0.1, height: 0.2, rotation: 0.0 };
        let t = r.transform(640, 480, 2.0, 0.0, -0.5, true);
        // Shift up by half the height, long side 96 px → 192 px square.
        assert!((t.y_center - 0.4).abs() < 1e-6);
        assert!((t.width * 640.0 - 192.0).abs() < 1e-3 && (t.height * 480.0 - 192.0).abs() < 1e-3);
    }

    #[test]
    fn iou_of_overlapping_boxes() {
        let a = NormRect { x_center: 0.5, y_center: 0.5, width: 0.2, height: 0.2, rotation: 0.0 };
        let b = NormRect { x_center: 0.6, ..a };
        assert!((a.iou(&b) - 0.02 / 0.06).abs() < 1e-6);
        assert_eq!(a.iou(&NormRect { x_center: 0.9, ..a }), 0.0);
    }
}
