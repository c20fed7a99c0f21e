//! Landmark features (definition `diversign-hand-v1`).
//!
//! Single hand, 63 values (padded with one zero to 64 for SIMD):
//! 1. to pixels: `px = x·W`, `py = y·H`, `pz = z·W` (MediaPipe's z is on the scale of x), so that
//!    non-square frames are not distorted;
//! 2. translate so the wrist (landmark 0) is the origin;
//! 3. divide by the palm size `s` = mean 3-D length wrist→MCP of the index, middle, ring and little
//!    fingers (landmarks 5, 9, 13, 17): rigid bones, so `s` does not change with finger pose and
//!    is robust to out-of-plane rotation;
//! 4. keep orientation: no rotation is removed, so Left and Right (thumb direction) and Surfacing
//!    and Diving (thumb up/down) stay apart.
//!
//! Two hands (two-hand gestures): the hands ordered by wrist x in the image (image-left first), both
//! single-hand features, then the offset of the second wrist from the first divided by the mean palm
//! size and weighted by [`PAIR_OFFSET_WEIGHT`]: 129 values, padded to 136.

use crate::landmarks::{Hand, N_LANDMARKS};
use crate::RecognizeError;

/// Identifier of this feature definition, stored in reference-set files.
pub const FEATURE_ID: &str = "diversign-hand-v1";
/// Stored length of a single-hand feature (63 + 1 zero).
pub const HAND_DIM: usize = 64;
/// Meaningful length of a single-hand feature.
pub const HAND_FEATURES: usize = 63;
/// Stored length of a two-hand feature (129 padded to a multiple of 8).
pub const PAIR_DIM: usize = 136;
/// Weight of the wrist-to-wrist offset in the two-hand feature.
pub const PAIR_OFFSET_WEIGHT: f32 = 0.25;

const PALM: [usize; 4] = [5, 9, 13, 17];

/// Wrist-relative pixel coordinates and the palm size of a hand.
fn centred(h: &Hand, width: u32, height: u32) -> Result<([[f32; 3]; N_LANDMARKS], f32), RecognizeError> {
    let (w, hh) = (width as f32, height as f32);
    let o = h.points[0];
    let mut p = [[0f32; 3]; N_LANDMARKS];
    for (q, r) in p.iter_mut().zip(&h.points) {
        *q = [(r[0] - o[0]) * w, (r[1] - o[1]) * hh, (r[2] - o[2]) * w];
    }
    let s =
        PALM.iter().map(|&i| (p[i][0].powi(2) + p[i][1].powi(2) + p[i][2].powi(2)).sqrt()).sum::<f32>() / 4.0;
    if !(s.is_finite() && s > 1e-3) {
        return Err(RecognizeError::Invalid(format!("degenerate hand: palm size {s} px")));
    }
    Ok((p, s))
}

/// The single-hand feature of `h` in an image of `width × height` pixels.
pub fn hand_feature(h: &Hand, width: u32, height: u32) -> Result<[f32; HAND_DIM], RecognizeError> {
    let (p, s) = centred(h, width, height)?;
    let mut f = [0f32; HAND_DIM];
    if std::env::var("DS_BONES").is_ok() {
        const PARENT: [usize; 21] = [0, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 0, 13, 14, 15, 0, 17, 18, 19];
        let zw: f32 = std::env::var("DS_ZW").ok().and_then(|v| v.parse().ok()).unwrap_or(1.0);
        for i in 1..21 {
            let a = p[PARENT[i]];
            let b = p[i];
            let d = [b[0] - a[0], b[1] - a[1], (b[2] - a[2]) * zw];
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-6);
            for c in 0..3 {
                f[(i - 1) * 3 + c] = d[c] / n;
            }
        }
        return Ok(f);
    }
    for (i, q) in p.iter().enumerate() {
        for c in 0..3 {
            f[i * 3 + c] = q[c] / s;
        }
    }
    Ok(f)
}

/// The two-hand feature of `a` and `b` (order does not matter: they are sorted by wrist x).
pub fn pair_feature(a: &Hand, b: &Hand, width: u32, height: u32) -> Result<[f32; PAIR_DIM], RecognizeError> {
    let (a, b) = if a.points[0][0] <= b.points[0][0] { (a, b) } else { (b, a) };
    let (_, sa) = centred(a, width, height)?;
    let (_, sb) = centred(b, width, height)?;
    let fa = hand_feature(a, width, height)?;
    let fb = hand_feature(b, width, height)?;
    let mut f = [0f32; PAIR_DIM];
    f[..HAND_FEATURES].copy_from_slice(&fa[..HAND_FEATURES]);
    f[HAND_FEATURES..2 * HAND_FEATURES].copy_from_slice(&fb[..HAND_FEATURES]);
    let s = (sa + sb) / 2.0;
    let (w, h) = (width as f32, height as f32);
    let d = [
        (b.points[0][0] - a.points[0][0]) * w,
        (b.points[0][1] - a.points[0][1]) * h,
        (b.points[0][2] - a.points[0][2]) * w,
    ];
    for c in 0..3 {
        f[2 * HAND_FEATURES + c] = PAIR_OFFSET_WEIGHT * d[c] / s;
    }
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plausible open hand pointing up, centred at (cx, cy), `size` in normalised units.
    pub(crate) fn open_hand(cx: f32, cy: f32, size: f32) -> Hand {
        let mut points = [[0f32; 3]; N_LANDMARKS];
        for (i, p) in points.iter_mut().enumerate() {
            let finger = if i == 0 { 0 } else { (i - 1) / 4 };
            let joint = if i == 0 { 0 } else { (i - 1) % 4 + 1 };
            *p = [cx + (finger as f32 - 2.0) * 0.2 * size, cy - joint as f32 * 0.25 * size, 0.0];
        }
        points[0] = [cx, cy + 0.2 * size, 0.0];
        Hand { points }
    }

    #[test]
    fn invariant_to_translation_and_scale_not_rotation() {
        let a = hand_feature(&open_hand(0.3, 0.5, 0.2), 640, 480).unwrap();
        let b = hand_feature(&open_hand(0.6, 0.4, 0.1), 640, 480).unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-4);
        }
        // Upside down (thumb up vs down) differs.
        let mut flipped = open_hand(0.3, 0.5, 0.2);
        for p in &mut flipped.points {
            p[1] = 1.0 - p[1];
        }
        let c = hand_feature(&flipped, 640, 480).unwrap();
        let d: f32 = a.iter().zip(&c).map(|(x, y)| (x - y).powi(2)).sum();
        assert!(d > 1.0);
        assert_eq!(a[63], 0.0, "padding stays zero");
        assert_eq!(&a[..3], &[0.0, 0.0, 0.0], "wrist at the origin");
    }

    #[test]
    fn pixel_aspect_is_respected() {
        // The same physical hand in a 640×480 and a 480×480 crop: the normalised x differ, the
        // features do not.
        let h = open_hand(0.5, 0.5, 0.2);
        let mut squeezed = h;
        for p in &mut squeezed.points {
            p[0] = 0.5 + (p[0] - 0.5) * 640.0 / 480.0;
            p[2] *= 640.0 / 480.0;
        }
        let a = hand_feature(&h, 640, 480).unwrap();
        let b = hand_feature(&squeezed, 480, 480).unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-4, "{x} {y}");
        }
    }

    #[test]
    fn degenerate_hand_is_an_error() {
        let h = Hand { points: [[0.5, 0.5, 0.0]; N_LANDMARKS] };
        assert!(hand_feature(&h, 640, 480).is_err());
    }

    #[test]
    fn pair_feature_is_order_free() {
        let a = open_hand(0.3, 0.5, 0.2);
        let b = open_hand(0.7, 0.5, 0.2);
        assert_eq!(pair_feature(&a, &b, 640, 480).unwrap(), pair_feature(&b, &a, 640, 480).unwrap());
        let f = pair_feature(&a, &b, 640, 480).unwrap();
        assert!(f[126] > 0.0 && f[129..].iter().all(|&v| v == 0.0));
    }
}
