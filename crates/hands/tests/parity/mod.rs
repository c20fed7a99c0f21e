//! Parity with MediaPipe 0.10.14's reference outputs, in one place for the library's conformance
//! test and the CLI's: the tolerances, and the comparison of one image's hands with its reference.
#![allow(dead_code)]
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use serde_json::Value;

/// Mean landmark error, image pixels.
pub const MEAN_PX: f64 = 1.0;
/// 95th-percentile landmark error, image pixels.
pub const P95_PX: f64 = 3.0;
/// Share of images whose hand count agrees with MediaPipe's.
pub const COUNT_AGREEMENT: f64 = 0.99;
/// Per-set bounds for the 1280×720 thumbs-up clip in tracking mode: tiny numeric differences are
/// amplified through the landmarks → ROI feedback (our ROIs track MediaPipe's within a few
/// hundredths of a radian).
pub const GESTURE_VIDEO_BOUNDS: (f64, f64) = (4.0, 15.0);

/// The (mean, p95) bounds of a fixture set.
pub fn bounds(set: &str) -> (f64, f64) {
    if set == "gesture_test_video" {
        GESTURE_VIDEO_BOUNDS
    } else {
        (MEAN_PX, P95_PX)
    }
}

/// Errors and agreement over a set of images.
#[derive(Default, Debug)]
pub struct Stats {
    /// Images compared.
    pub images: usize,
    /// Images whose hand count agrees.
    pub count_agree: usize,
    /// Our hands matched to a reference hand.
    pub hands_matched: usize,
    /// Matched hands whose handedness agrees.
    pub handedness_agree: usize,
    /// Per-landmark errors in pixels.
    pub errors: Vec<f64>,
}

impl Stats {
    /// Mean error.
    pub fn mean(&self) -> f64 {
        self.errors.iter().sum::<f64>() / self.errors.len().max(1) as f64
    }

    /// Error quantile (nearest rank).
    pub fn quantile(&self, q: f64) -> f64 {
        let mut e = self.errors.clone();
        e.sort_by(f64::total_cmp);
        e.get(((e.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(0.0)
    }

    /// Adds another set's figures.
    pub fn add(&mut self, o: Stats) {
        self.images += o.images;
        self.count_agree += o.count_agree;
        self.hands_matched += o.hands_matched;
        self.handedness_agree += o.handedness_agree;
        self.errors.extend(o.errors);
    }

    /// One line for the test log.
    pub fn report(&self, name: &str) -> String {
        format!(
            "{name}: {} images, hand count agrees {}/{}, handedness {}/{}, {} landmarks: mean {:.3} px, median {:.3}, p95 {:.3}, max {:.3}",
            self.images,
            self.count_agree,
            self.images,
            self.handedness_agree,
            self.hands_matched,
            self.errors.len(),
            self.mean(),
            self.quantile(0.5),
            self.quantile(0.95),
            self.quantile(1.0)
        )
    }

    /// Asserts the set's bounds and that handedness agrees on every matched hand.
    pub fn check(&self, set: &str) {
        self.check_landmarks(set);
        assert_eq!(self.handedness_agree, self.hands_matched, "{set}: handedness differs");
    }

    /// Asserts the set's landmark bounds only (handedness reported, not required: the lite
    /// models' one disagreement is a frame MediaPipe itself calls at 0.502).
    pub fn check_landmarks(&self, set: &str) {
        assert!(self.hands_matched > 0, "{set}: no hands");
        let (mean, p95) = bounds(set);
        assert!(self.mean() <= mean && self.quantile(0.95) <= p95, "{}", self.report(set));
    }

    /// Asserts the pooled targets.
    pub fn check_pooled(&self) {
        assert!(self.mean() <= MEAN_PX, "{}", self.report("all"));
        assert!(self.quantile(0.95) <= P95_PX, "{}", self.report("all"));
        assert!(self.count_agree as f64 >= COUNT_AGREEMENT * self.images as f64, "{}", self.report("all"));
    }
}

/// A hand's image-normalised (x, y) landmarks from a reference or output JSON hand.
pub fn landmarks(h: &Value) -> Vec<[f64; 2]> {
    h["landmarks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
}

/// One hand as (handedness, 21 × (x, y)).
pub type OurHand = (String, Vec<[f64; 2]>);

/// Compares our hands on one `w × h` image with the reference hands: each of ours is matched
/// greedily to the nearest unused reference hand.
pub fn compare(w: f64, h: f64, ours: &[OurHand], refs: &[Value]) -> Stats {
    let mut s = Stats { images: 1, count_agree: (ours.len() == refs.len()) as usize, ..Stats::default() };
    let mut used = vec![false; refs.len()];
    for (handedness, o) in ours {
        let err = |rh: &Value| -> f64 {
            landmarks(rh)
                .iter()
                .zip(o)
                .map(|(a, b)| ((a[0] - b[0]) * w).hypot((a[1] - b[1]) * h))
                .sum::<f64>()
                / 21.0
        };
        let best =
            (0..refs.len()).filter(|&j| !used[j]).min_by(|&a, &b| err(&refs[a]).total_cmp(&err(&refs[b])));
        if let Some(j) = best {
            used[j] = true;
            s.hands_matched += 1;
            s.handedness_agree += (refs[j]["handedness"].as_str() == Some(handedness.as_str())) as usize;
            for (a, b) in landmarks(&refs[j]).iter().zip(o) {
                s.errors.push(((a[0] - b[0]) * w).hypot((a[1] - b[1]) * h));
            }
        }
    }
    s
}
