//! The landmark-quality gate in front of the classifier: a hand whose landmarks perception itself
//! doubts (the landmark model's presence and handedness scores), that is too few pixels for its
//! landmarks to carry a shape (its palm size), is `REJECT` whatever the references say, so that a
//! poor view of a shape outside the vocabulary cannot become a command (docs/recognition.md
//! "Poor landmarks are REJECT").

use crate::features::{centred, palm_size};
use crate::{Hand, Observation, RecognizeError};
use serde::{Deserialize, Serialize};

/// What perception says of one hand besides its landmarks.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandQuality {
    /// The landmark model's hand presence score, 0–1.
    pub presence: f32,
    /// The landmark model's score of the handedness it reports, 0.5–1 (near 0.5: it cannot tell
    /// a left hand from a right one, which a clear view of a hand settles).
    pub handedness: f32,
}

/// The default least presence score: off (perception already drops hands under its
/// `--min-tracking-confidence`; a higher bar cost more water gestures than it stopped impostors on
/// the development split, docs/recognition.md "Poor landmarks are REJECT").
pub const MIN_PRESENCE: f32 = 0.0;
/// The default least handedness score. On the development split (the drone photos, shrunk and in
/// SIMULATED waters) every hand recognized right at full size scored ≥ 0.97 and 98 % of those
/// recognized right when shrunk ≥ 0.90, while 11 of the 16 impostors accepted (a fist or a raised
/// index read as a thumbs-up) scored 0.57–0.84.
pub const MIN_HANDEDNESS: f32 = 0.85;
/// The default least palm size, pixels: off (hands recognized right had palms down to 6 px; size
/// did not separate the impostors).
pub const MIN_PALM_PX: f32 = 0.0;

/// The gate's bars; a hand below any of them is poor. With the `clap` feature these are the
/// binary's flags, and the field docs their help.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct QualityGate {
    /// Landmark-quality gate: the least hand presence score of a hand the recognizer classifies
    /// (below it the hand is REJECT; 0 turns this bar off).
    #[cfg_attr(feature = "clap", arg(long = "gate-min-presence", default_value_t = MIN_PRESENCE))]
    pub min_presence: f32,
    /// Landmark-quality gate: the least handedness score (0.5–1; 0 turns this bar off).
    #[cfg_attr(feature = "clap", arg(long = "gate-min-handedness", default_value_t = MIN_HANDEDNESS))]
    pub min_handedness: f32,
    /// Landmark-quality gate: the least palm size (mean wrist-to-knuckle distance), pixels (0 turns
    /// this bar off).
    #[cfg_attr(feature = "clap", arg(long = "gate-min-palm-px", default_value_t = MIN_PALM_PX))]
    pub min_palm_px: f32,
}

impl Default for QualityGate {
    fn default() -> Self {
        QualityGate { min_presence: MIN_PRESENCE, min_handedness: MIN_HANDEDNESS, min_palm_px: MIN_PALM_PX }
    }
}

impl QualityGate {
    /// A gate that lets every hand through (what the classifier did before the gate).
    pub const OFF: QualityGate = QualityGate { min_presence: 0.0, min_handedness: 0.0, min_palm_px: 0.0 };

    /// Refuses bars that cannot be meant: scores outside 0–1, a palm size outside 0–1000 px, or
    /// a value that is not a number; the message names the flag.
    pub fn check(&self) -> Result<(), RecognizeError> {
        for (flag, v, hi) in [
            ("--gate-min-presence", self.min_presence, 1.0),
            ("--gate-min-handedness", self.min_handedness, 1.0),
            ("--gate-min-palm-px", self.min_palm_px, 1000.0),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(RecognizeError::Invalid(format!(
                    "{flag} {v}: must be 0 to {hi} (0 turns it off)"
                )));
            }
        }
        Ok(())
    }

    /// [`QualityGate::judge`] for every hand of `obs`, `quality[i]` being perception's scores of
    /// `obs.hands[i]` (missing entries: none known): what [`crate::Classifier::classify_with`]
    /// takes.
    pub fn judge_all(&self, obs: &Observation, quality: &[HandQuality]) -> Vec<Option<Poor>> {
        obs.hands
            .iter()
            .enumerate()
            .map(|(i, hand)| self.judge(hand, quality.get(i), obs.width, obs.height))
            .collect()
    }

    /// Why `hand` (with perception's `quality`, in a `width × height` image) is poor, or `None`.
    pub fn judge(&self, hand: &Hand, quality: Option<&HandQuality>, width: u32, height: u32) -> Option<Poor> {
        let palm = palm_size(&centred(hand, width, height));
        // A NaN (a degenerate hand, broken scores) is poor too.
        let below = |v: f32, bar: f32| v.is_nan() || v < bar;
        if below(palm, self.min_palm_px) {
            return Some(Poor::Small(palm));
        }
        let q = quality?;
        if below(q.presence, self.min_presence) {
            return Some(Poor::Presence(q.presence));
        }
        if below(q.handedness, self.min_handedness) {
            return Some(Poor::Handedness(q.handedness));
        }
        None
    }
}

/// Why a hand's landmarks were judged too poor to classify.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Poor {
    /// Its palm is this many pixels: too small for its landmarks to carry a shape.
    Small(f32),
    /// The landmark model's presence score.
    Presence(f32),
    /// The landmark model's handedness score.
    Handedness(f32),
}

impl std::fmt::Display for Poor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Poor::Small(px) => write!(f, "hand too small ({px:.0} px palm)"),
            Poor::Presence(s) => write!(f, "landmarks unsure (presence {s:.2})"),
            Poor::Handedness(s) => write!(f, "landmarks unsure (handedness {s:.2})"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat open hand, palm `palm` pixels in a 100 × 100 image.
    fn hand(palm: f32) -> Hand {
        let mut points = [[0.5f32, 0.5, 0.0]; 21];
        for (i, p) in points.iter_mut().enumerate().skip(1) {
            let a = i as f32 * 0.3;
            p[0] += palm / 100.0 * a.cos();
            p[1] -= palm / 100.0 * a.sin().abs();
        }
        Hand { points }
    }

    #[test]
    fn each_bar_names_what_failed_and_a_clear_hand_passes() {
        let g = QualityGate { min_presence: 0.6, min_handedness: 0.85, min_palm_px: 5.0 };
        let good = HandQuality { presence: 0.99, handedness: 0.97 };
        assert_eq!(g.judge(&hand(20.0), Some(&good), 100, 100), None);
        let unsure = HandQuality { handedness: 0.81, ..good };
        assert_eq!(g.judge(&hand(20.0), Some(&unsure), 100, 100), Some(Poor::Handedness(0.81)));
        assert_eq!(Poor::Handedness(0.81).to_string(), "landmarks unsure (handedness 0.81)");
        let faint = HandQuality { presence: 0.55, ..good };
        assert_eq!(g.judge(&hand(20.0), Some(&faint), 100, 100), Some(Poor::Presence(0.55)));
        match g.judge(&hand(3.0), Some(&good), 100, 100) {
            Some(Poor::Small(px)) => assert!((px - 3.0).abs() < 0.01, "{px}"),
            other => panic!("{other:?}"),
        }
        // Without perception's scores (landmark files) only the size is judged.
        assert_eq!(g.judge(&hand(20.0), None, 100, 100), None);
        assert_eq!(QualityGate::OFF.judge(&hand(0.5), Some(&unsure), 100, 100), None);
    }

    #[test]
    fn bars_that_cannot_be_meant_are_refused_by_flag() {
        assert!(QualityGate::default().check().is_ok());
        for (g, flag) in [
            (QualityGate { min_handedness: 1.5, ..QualityGate::OFF }, "--gate-min-handedness 1.5"),
            (QualityGate { min_presence: -0.1, ..QualityGate::OFF }, "--gate-min-presence -0.1"),
            (QualityGate { min_palm_px: f32::NAN, ..QualityGate::OFF }, "--gate-min-palm-px NaN"),
        ] {
            let e = g.check().unwrap_err().to_string();
            assert!(e.starts_with(flag), "{e}");
        }
    }
}
