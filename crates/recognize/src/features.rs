//! Landmark features (definition `diversign-hand-v2`) and the rotations and mirroring that
//! reference augmentation applies to hands before their features are taken.
//!
//! A gesture of the vocabulary is a hand *shape* (which fingers are curled, whether the thumb
//! stands out) held in a *pose* (where the thumb and the hand point in the image, which way the
//! palm faces). v2 measures the two separately, so that what does not define a gesture — the
//! size of the hand, its position, the proportions of a person's fingers, small rolls of the
//! wrist — moves the feature little, while what does — a curled index, a thumb pointing up rather
//! than sideways, a palm turned away — moves it a lot.
//!
//! Landmarks go to pixels first (`x·W`, `y·H`, `z·W`; MediaPipe's z is on the scale of x), then
//! wrist-relative. Single hand, 13 values (stored padded to 16):
//!
//! | dims | block | what |
//! |---|---|---|
//! | 0–4 | shape | curl of thumb, index, middle, ring, little: the sum of the three joint flexion angles of the finger in 3-D (0° straight), mapped by a smoothstep from [45°, 170°] (thumb [50°, 110°]) to [0, 1] — curled is curled however tightly —, × 1.5 |
//! | 5 | shape | thumb out: distance thumb tip → middle-finger PIP over the palm size, capped at 1.2 (a thumb tucked over the fingers of a fist lies on that joint) |
//! | 6–7 | pose | thumb direction in the image: unit 2-D vector MCP → tip (up, down, the diver's left or right) |
//! | 8–9 | pose | hand direction in the image: unit 2-D vector wrist → middle MCP |
//! | 10–12 | pose | palm normal: unit 3-D vector (wrist → index MCP) × (wrist → little MCP), × 1.6 |
//!
//! Joint angles are invariant to rotation, scale and translation; the pose block is not, on
//! purpose: Surfacing, Diving, Left and Right differ only there. Which rotations a gesture
//! tolerates is a property of the gesture (the vocabulary's augmentation ranges), learned by the
//! classifier from rotated copies of the references, not built into the feature.
//!
//! Two hands: the hands ordered by wrist x in the image (image-left first), both single-hand
//! features, then the offset of the second wrist from the first over the mean palm size × 0.25:
//! 29 values, stored padded to 32.
//!
//! The palm size (mean 3-D length wrist → MCP of the four fingers: rigid bones) scales the thumb
//! distance and the pair offset.

use crate::landmarks::{Hand, N_LANDMARKS};
use crate::RecognizeError;

/// Identifier of this feature definition, stored in reference-set files.
pub const FEATURE_ID: &str = "diversign-hand-v2";
/// Stored length of a single-hand feature (13 values + 3 zeros).
pub const HAND_DIM: usize = 16;
/// Meaningful length of a single-hand feature.
pub const HAND_FEATURES: usize = 13;
/// Stored length of a two-hand feature (29 values + 3 zeros).
pub const PAIR_DIM: usize = 32;
/// Meaningful length of a two-hand feature.
pub const PAIR_FEATURES: usize = 2 * HAND_FEATURES + 3;
/// Weight of the wrist-to-wrist offset in the two-hand feature.
pub const PAIR_OFFSET_WEIGHT: f32 = 0.25;
/// Dimensions of the shape block in a single-hand feature (the rest is the pose block).
pub const SHAPE_DIMS: usize = 6;

const W_CURL: f32 = 1.5;
const W_THUMB_CURL: f32 = 1.0;
const W_THUMB_OUT: f32 = 1.0;
const W_THUMB_DIR: f32 = 1.0;
const W_HAND_DIR: f32 = 1.0;
const W_NORMAL: f32 = 1.6;
const THUMB_OUT_CAP: f32 = 1.2;
/// Flexion (degrees, summed over three joints) below which a finger counts as straight and above
/// which it counts as curled.
const FINGER_CURL: (f32, f32) = (45.0, 170.0);
/// The same for the thumb, whose joints bend less.
const THUMB_CURL: (f32, f32) = (50.0, 110.0);

const PALM: [usize; 4] = [5, 9, 13, 17];
const FINGERS: [[usize; 5]; 5] =
    [[0, 1, 2, 3, 4], [0, 5, 6, 7, 8], [0, 9, 10, 11, 12], [0, 13, 14, 15, 16], [0, 17, 18, 19, 20]];

/// Wrist-relative landmarks in pixels (`x·W`, `y·H`, `z·W`): the frame in which features are taken
/// and augmentation rotates.
pub type Points = [[f32; 3]; N_LANDMARKS];

/// Block of each stored dimension of a single-hand feature: `true` for the shape block.
pub fn is_shape_dim(dim: usize) -> bool {
    dim < SHAPE_DIMS
}

/// Block of each stored dimension of a two-hand feature: `true` for the shape block.
pub fn is_pair_shape_dim(dim: usize) -> bool {
    dim < SHAPE_DIMS || (HAND_FEATURES..HAND_FEATURES + SHAPE_DIMS).contains(&dim)
}

/// The wrist-relative pixel landmarks of `h` in a `width × height` image.
pub fn centred(h: &Hand, width: u32, height: u32) -> Points {
    let (w, hh) = (width as f32, height as f32);
    let o = h.points[0];
    let mut p = [[0f32; 3]; N_LANDMARKS];
    for (q, r) in p.iter_mut().zip(&h.points) {
        *q = [(r[0] - o[0]) * w, (r[1] - o[1]) * hh, (r[2] - o[2]) * w];
    }
    p
}

/// The wrist of `h` in pixels.
pub fn wrist_px(h: &Hand, width: u32, height: u32) -> [f32; 3] {
    let o = h.points[0];
    [o[0] * width as f32, o[1] * height as f32, o[2] * width as f32]
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm(a: [f32; 3]) -> f32 {
    dot(a, a).sqrt()
}

/// The angle between two vectors in radians (0 when either is too short to have a direction).
fn angle(a: [f32; 3], b: [f32; 3]) -> f32 {
    let n = norm(a) * norm(b);
    if n <= 1e-9 {
        return 0.0;
    }
    (dot(a, b) / n).clamp(-1.0, 1.0).acos()
}

fn smoothstep(x: f32, (lo, hi): (f32, f32)) -> f32 {
    let t = ((x - lo) / (hi - lo)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn unit2(v: [f32; 3]) -> [f32; 2] {
    let n = (v[0] * v[0] + v[1] * v[1]).sqrt();
    if n <= 1e-6 {
        [0.0, 0.0]
    } else {
        [v[0] / n, v[1] / n]
    }
}

/// The palm size of wrist-relative points (mean length wrist → MCP of the four fingers).
pub fn palm_size(p: &Points) -> f32 {
    PALM.iter().map(|&i| norm(p[i])).sum::<f32>() / 4.0
}

/// The single-hand feature of wrist-relative pixel points.
pub fn points_feature(p: &Points) -> Result<[f32; HAND_DIM], RecognizeError> {
    let s = palm_size(p);
    if !(s.is_finite() && s > 1e-3) {
        return Err(RecognizeError::Invalid(format!("degenerate hand: palm size {s} px")));
    }
    let mut f = [0f32; HAND_DIM];
    for (i, chain) in FINGERS.iter().enumerate() {
        let flex: f32 = (1..4)
            .map(|j| angle(sub(p[chain[j]], p[chain[j - 1]]), sub(p[chain[j + 1]], p[chain[j]])))
            .sum::<f32>()
            .to_degrees();
        f[i] = if i == 0 {
            W_THUMB_CURL * smoothstep(flex, THUMB_CURL)
        } else {
            W_CURL * smoothstep(flex, FINGER_CURL)
        };
    }
    f[5] = W_THUMB_OUT * (norm(sub(p[4], p[10])) / s).min(THUMB_OUT_CAP);
    let t = unit2(sub(p[4], p[2]));
    f[6] = W_THUMB_DIR * t[0];
    f[7] = W_THUMB_DIR * t[1];
    let hd = unit2(p[9]);
    f[8] = W_HAND_DIR * hd[0];
    f[9] = W_HAND_DIR * hd[1];
    let (a, b) = (p[5], p[17]);
    let n = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let nn = norm(n);
    if nn > 1e-9 {
        for c in 0..3 {
            f[10 + c] = W_NORMAL * n[c] / nn;
        }
    }
    if f.iter().any(|v| !v.is_finite()) {
        return Err(RecognizeError::Invalid("hand feature is not finite".into()));
    }
    Ok(f)
}

/// The single-hand feature of `h` in an image of `width × height` pixels.
pub fn hand_feature(h: &Hand, width: u32, height: u32) -> Result<[f32; HAND_DIM], RecognizeError> {
    points_feature(&centred(h, width, height))
}

/// The two-hand feature of two hands given as wrist-relative points and wrist positions (pixels).
pub fn pair_points_feature(
    a: (&Points, [f32; 3]),
    b: (&Points, [f32; 3]),
) -> Result<[f32; PAIR_DIM], RecognizeError> {
    let (a, b) = if a.1[0] <= b.1[0] { (a, b) } else { (b, a) };
    let fa = points_feature(a.0)?;
    let fb = points_feature(b.0)?;
    let s = (palm_size(a.0) + palm_size(b.0)) / 2.0;
    let mut f = [0f32; PAIR_DIM];
    f[..HAND_FEATURES].copy_from_slice(&fa[..HAND_FEATURES]);
    f[HAND_FEATURES..2 * HAND_FEATURES].copy_from_slice(&fb[..HAND_FEATURES]);
    let d = sub(b.1, a.1);
    for c in 0..3 {
        f[2 * HAND_FEATURES + c] = PAIR_OFFSET_WEIGHT * d[c] / s;
    }
    if f.iter().any(|v| !v.is_finite()) {
        return Err(RecognizeError::Invalid("two-hand feature is not finite".into()));
    }
    Ok(f)
}

/// The two-hand feature of `a` and `b` (order does not matter: they are sorted by wrist x).
pub fn pair_feature(a: &Hand, b: &Hand, width: u32, height: u32) -> Result<[f32; PAIR_DIM], RecognizeError> {
    pair_points_feature(
        (&centred(a, width, height), wrist_px(a, width, height)),
        (&centred(b, width, height), wrist_px(b, width, height)),
    )
}

/// A rotation of the camera frame: roll about the optical axis (in the image plane), pitch about
/// the image's horizontal axis, yaw about its vertical axis; degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rotation {
    /// Roll in degrees (positive turns image-right towards image-down).
    pub roll: f32,
    /// Pitch in degrees.
    pub pitch: f32,
    /// Yaw in degrees.
    pub yaw: f32,
}

impl Rotation {
    /// The 3×3 matrix `Rz(roll) · Rx(pitch) · Ry(yaw)`.
    pub fn matrix(&self) -> [[f32; 3]; 3] {
        let (r, p, y) = (self.roll.to_radians(), self.pitch.to_radians(), self.yaw.to_radians());
        let (sr, cr) = r.sin_cos();
        let (sp, cp) = p.sin_cos();
        let (sy, cy) = y.sin_cos();
        let rz = [[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]];
        let rx = [[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]];
        let ry = [[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]];
        mul(&mul(&rz, &rx), &ry)
    }
}

fn mul(a: &[[f32; 3]; 3], b: &[[f32; 3]; 3]) -> [[f32; 3]; 3] {
    let mut m = [[0f32; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// `v` rotated by the matrix `m`.
pub fn rotate_vec(m: &[[f32; 3]; 3], v: [f32; 3]) -> [f32; 3] {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

/// Wrist-relative points rotated by `m` about the wrist.
pub fn rotate_points(p: &Points, m: &[[f32; 3]; 3]) -> Points {
    let mut q = *p;
    for v in q.iter_mut() {
        *v = rotate_vec(m, *v);
    }
    q
}

/// Wrist-relative points mirrored left–right in the image (the other hand making the mirrored
/// gesture).
pub fn mirror_points(p: &Points) -> Points {
    let mut q = *p;
    for v in q.iter_mut() {
        v[0] = -v[0];
    }
    q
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
        // A little depth so that the palm has a normal.
        points[17][2] = -0.01 * size;
        Hand { points }
    }

    /// The real thumbs-up of the sparrow fixture's first `thumbs_up` photo (480×360).
    fn sparrow_row(label: &str) -> Hand {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../data/landmarks/sparrow/landmarks.csv");
        let s = crate::read_samples(&p).unwrap();
        s.into_iter().find(|s| s.label.as_deref() == Some(label)).unwrap().obs.hands[0]
    }

    fn dist(a: &[f32], b: &[f32]) -> f32 {
        a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f32>().sqrt()
    }

    #[test]
    fn invariant_to_translation_and_scale() {
        let a = hand_feature(&open_hand(0.3, 0.5, 0.2), 640, 480).unwrap();
        let b = hand_feature(&open_hand(0.6, 0.4, 0.1), 640, 480).unwrap();
        assert!(dist(&a, &b) < 1e-4, "{a:?} {b:?}");
        assert_eq!(&a[HAND_FEATURES..], &[0.0; HAND_DIM - HAND_FEATURES], "padding stays zero");
    }

    #[test]
    fn shape_block_is_invariant_to_rotation_pose_block_is_not() {
        let h = sparrow_row("Surfacing");
        let p = centred(&h, 480, 360);
        let f = points_feature(&p).unwrap();
        let m = Rotation { roll: 40.0, pitch: 20.0, yaw: 30.0 }.matrix();
        let g = points_feature(&rotate_points(&p, &m)).unwrap();
        assert!(dist(&f[..SHAPE_DIMS], &g[..SHAPE_DIMS]) < 1e-3, "shape moved: {f:?} {g:?}");
        assert!(dist(&f[SHAPE_DIMS..], &g[SHAPE_DIMS..]) > 0.3, "pose did not move");
        // A real thumbs up: fingers curled, thumb straight, out and pointing up.
        assert!(f[1..5].iter().all(|&c| c > 1.2), "{f:?}");
        assert!(f[0] < 0.5 && f[5] > 0.6 && f[7] < -0.7, "{f:?}");
    }

    #[test]
    fn thumbs_up_and_down_differ_in_the_thumb_direction() {
        let up = hand_feature(&sparrow_row("Surfacing"), 480, 360).unwrap();
        let down = hand_feature(&sparrow_row("Diving"), 480, 360).unwrap();
        assert!(up[7] < -0.7 && down[7] > 0.7, "{up:?} {down:?}");
        let open = hand_feature(&sparrow_row("Hold"), 480, 360).unwrap();
        assert!(open[1..5].iter().all(|&c| c < 0.3), "open palm fingers straight: {open:?}");
    }

    #[test]
    fn pixel_aspect_is_respected() {
        // The same physical hand in a 640×480 and a 480×480 crop: the normalised x differ, the
        // features do not.
        let h = sparrow_row("Hold");
        let mut squeezed = h;
        for p in &mut squeezed.points {
            p[0] = 0.5 + (p[0] - 0.5) * 640.0 / 480.0;
            p[2] *= 640.0 / 480.0;
        }
        let a = hand_feature(&h, 640, 480).unwrap();
        let b = hand_feature(&squeezed, 480, 480).unwrap();
        assert!(dist(&a, &b) < 1e-3, "{a:?} {b:?}");
    }

    #[test]
    fn mirroring_flips_directions_not_shape() {
        let h = sparrow_row("Surfacing");
        let p = centred(&h, 480, 360);
        let f = points_feature(&p).unwrap();
        let g = points_feature(&mirror_points(&p)).unwrap();
        assert!(dist(&f[..SHAPE_DIMS], &g[..SHAPE_DIMS]) < 1e-4);
        assert!((f[6] + g[6]).abs() < 1e-4 && (f[7] - g[7]).abs() < 1e-4);
        assert!((f[10] - g[10]).abs() < 1e-4 && (f[11] + g[11]).abs() < 1e-4);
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
        assert!(f[2 * HAND_FEATURES] > 0.0 && f[PAIR_FEATURES..].iter().all(|&v| v == 0.0));
        assert!(is_pair_shape_dim(HAND_FEATURES) && !is_pair_shape_dim(HAND_FEATURES + SHAPE_DIMS));
    }
}
