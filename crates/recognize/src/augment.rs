//! Reference augmentation: every reference hand also stands for its mirror image (the other hand
//! making the mirrored gesture) and for rotated copies within the ranges its gesture tolerates.
//!
//! A stored reference row has *variants*, numbered `v = m·(1 + copies) + c`: `m` = 0 as recorded,
//! 1 mirrored left–right; `c` = 0 unrotated, 1…copies rotated. Copy `c` of the `m`-th image of
//! row `i` is rotated by roll, pitch and yaw drawn from a Halton sequence (bases 2, 3, 5) at
//! index `(2i + m)·copies + c`, each scaled to `[−range, +range]` of the variant's class. The
//! sequence is deterministic, so a reference set stores only its recorded rows and which of their
//! variants it keeps (a bit mask), and a loader regenerates exactly the same references.

use crate::features::{
    centred, mirror_points, pair_points_feature, points_feature, rotate_points, rotate_vec, wrist_px,
    Rotation, HAND_DIM, PAIR_DIM,
};
use crate::landmarks::Observation;
use crate::RecognizeError;

/// Most rotated copies per image (the variant mask is 16 bits: 2 images × (1 + 7)).
pub const MAX_COPIES: u8 = 7;
/// Default number of rotated copies per image.
pub const DEFAULT_COPIES: u8 = 3;
/// Default condensation radius (feature units): within one group (clip) and class, a recorded
/// row whose feature lies closer than this to a row already kept adds nothing, and is dropped
/// with its variants. Consecutive video frames are near duplicates.
pub const DEFAULT_CONDENSE: f32 = 0.1;

/// How a class's references are augmented (from the vocabulary when the set is built, then
/// recorded in the set's header).
#[derive(Clone, Debug, PartialEq)]
pub struct ClassAugment {
    /// Largest roll in degrees (rotation in the image plane).
    pub roll: f32,
    /// Largest pitch in degrees.
    pub pitch: f32,
    /// Largest yaw in degrees.
    pub yaw: f32,
    /// The class a mirrored hand of this class makes (often itself), or `None` not to mirror.
    pub mirror: Option<String>,
}

impl Default for ClassAugment {
    fn default() -> Self {
        ClassAugment { roll: 15.0, pitch: 15.0, yaw: 15.0, mirror: None }
    }
}

/// What is done to a set's references when it is built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Augmentation {
    /// Rotated copies per image (0 ..= [`MAX_COPIES`]).
    pub copies: u8,
    /// Whether mirrored images are added (for classes whose gesture allows it).
    pub mirror: bool,
    /// Whether references outvoted by their neighbours from other groups are dropped (Wilson's
    /// edited nearest neighbours, k = 3): mislabelled and transitional frames.
    pub edit: bool,
    /// Condensation radius for recorded rows (0 keeps every row).
    pub condense: f32,
}

impl Default for Augmentation {
    fn default() -> Self {
        Augmentation { copies: DEFAULT_COPIES, mirror: true, edit: true, condense: DEFAULT_CONDENSE }
    }
}

impl Augmentation {
    /// Nothing added, nothing dropped.
    pub fn none() -> Self {
        Augmentation { copies: 0, mirror: false, edit: false, condense: 0.0 }
    }

    /// Variants per row.
    pub fn variants(&self) -> usize {
        2 * (1 + self.copies as usize)
    }

    /// `(mirrored, copy)` of variant `v`.
    pub fn split(&self, v: usize) -> (bool, usize) {
        let per = 1 + self.copies as usize;
        (v >= per, v % per)
    }

    /// The mask of every variant that exists for a row (mirrored ones only when `mirrored`).
    pub fn all_variants(&self, mirrored: bool) -> u16 {
        let per = 1 + self.copies as usize;
        let n = if mirrored && self.mirror { 2 * per } else { per };
        ((1u32 << n) - 1) as u16
    }
}

/// The `i`-th element (i ≥ 1) of the van der Corput sequence in `base`, in [0, 1).
fn halton(mut i: u64, base: u64) -> f32 {
    let (mut f, mut r) = (1.0f64, 0.0f64);
    while i > 0 {
        f /= base as f64;
        r += f * (i % base) as f64;
        i /= base;
    }
    r as f32
}

/// The rotation of copy `copy` (≥ 1) of image `mirrored` of row `row`, scaled to `a`'s ranges.
pub fn rotation(aug: &Augmentation, row: usize, mirrored: bool, copy: usize, a: &ClassAugment) -> Rotation {
    let n = ((2 * row + mirrored as usize) * aug.copies as usize + copy) as u64;
    let s = |base, range: f32| (2.0 * halton(n, base) - 1.0) * range;
    Rotation { roll: s(2, a.roll), pitch: s(3, a.pitch), yaw: s(5, a.yaw) }
}

/// One variant's feature: single-hand (`pair` false) or two-hand.
#[derive(Clone, Copy, Debug)]
pub enum VariantFeature {
    /// A single-hand feature.
    Single([f32; HAND_DIM]),
    /// A two-hand feature.
    Pair([f32; PAIR_DIM]),
}

/// The feature of variant (`mirrored`, `copy`) of an observation; `two` takes the first two
/// hands as a two-hand gesture, else the first hand. `a` gives the rotation ranges.
pub fn variant_feature(
    aug: &Augmentation,
    row: usize,
    obs: &Observation,
    two: bool,
    mirrored: bool,
    copy: usize,
    a: &ClassAugment,
) -> Result<VariantFeature, RecognizeError> {
    let m = if copy == 0 { None } else { Some(rotation(aug, row, mirrored, copy, a).matrix()) };
    let prep = |h: &crate::Hand| {
        let mut p = centred(h, obs.width, obs.height);
        let mut w = wrist_px(h, obs.width, obs.height);
        if mirrored {
            p = mirror_points(&p);
            w[0] = -w[0];
        }
        if let Some(m) = &m {
            p = rotate_points(&p, m);
            w = rotate_vec(m, w);
        }
        (p, w)
    };
    if two {
        let [a, b, ..] = obs.hands.as_slice() else {
            return Err(RecognizeError::Invalid("two-hand class row with fewer than two hands".into()));
        };
        let (pa, wa) = prep(a);
        let (pb, wb) = prep(b);
        Ok(VariantFeature::Pair(pair_points_feature((&pa, wa), (&pb, wb))?))
    } else {
        let h =
            obs.hands.first().ok_or_else(|| RecognizeError::Invalid("reference row with no hand".into()))?;
        Ok(VariantFeature::Single(points_feature(&prep(h).0)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halton_is_the_van_der_corput_sequence() {
        assert_eq!(halton(1, 2), 0.5);
        assert_eq!(halton(2, 2), 0.25);
        assert_eq!(halton(3, 2), 0.75);
        assert!((halton(1, 3) - 1.0 / 3.0).abs() < 1e-7);
    }

    #[test]
    fn rotations_stay_in_range_and_are_reproducible() {
        let aug = Augmentation::default();
        let a = ClassAugment { roll: 30.0, pitch: 10.0, yaw: 90.0, mirror: None };
        for row in 0..50 {
            for c in 1..=3 {
                let r = rotation(&aug, row, row % 2 == 0, c, &a);
                assert!(r.roll.abs() <= 30.0 && r.pitch.abs() <= 10.0 && r.yaw.abs() <= 90.0);
                assert_eq!(r, rotation(&aug, row, row % 2 == 0, c, &a));
            }
        }
        assert_ne!(rotation(&aug, 0, false, 1, &a), rotation(&aug, 0, false, 2, &a));
    }

    #[test]
    fn variant_masks() {
        let aug = Augmentation { copies: 3, ..Augmentation::default() };
        assert_eq!(aug.variants(), 8);
        assert_eq!(aug.split(5), (true, 1));
        assert_eq!(aug.all_variants(true), 0xff);
        assert_eq!(aug.all_variants(false), 0x0f);
        assert_eq!(Augmentation { mirror: false, ..aug }.all_variants(true), 0x0f);
    }
}
