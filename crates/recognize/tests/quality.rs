//! The landmark-quality gate in front of the classifier, with the bundled reference set and real
//! landmarks: a hand the references accept is `REJECT` when the gate judges it poor, with why, and
//! the hand beside it can still be the frame's gesture.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use diversign_recognize::{read_samples, HandQuality, Observation, Outcome, Poor, QualityGate, RefSet};
use std::path::Path;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

#[test]
fn a_poor_hand_is_reject_with_why_and_a_clear_one_beside_it_still_counts() {
    let set = RefSet::load(&root().join("data/refset/default.csv")).unwrap();
    let cls = set.classifier();
    let rows = read_samples(&root().join("data/landmarks/sparrow/landmarks.csv")).unwrap();
    let thumbs_up = rows.iter().find(|s| s.label.as_deref() == Some("Surfacing")).unwrap();
    let obs = thumbs_up.obs.clone();
    assert_eq!(obs.hands.len(), 1);
    let surfacing = cls.classes.iter().position(|c| c == "Surfacing").unwrap() as u16;
    assert_eq!(cls.classify(&obs).outcome, Outcome::Class(surfacing));

    let gate = QualityGate::default();
    let unsure = HandQuality { presence: 0.97, handedness: 0.81 };
    let poor: Vec<_> =
        obs.hands.iter().map(|h| gate.judge(h, Some(&unsure), obs.width, obs.height)).collect();
    assert_eq!(poor, [Some(Poor::Handedness(0.81))]);
    let p = cls.classify_with(&obs, &poor);
    assert_eq!((p.outcome, p.poor), (Outcome::Reject, Some(Poor::Handedness(0.81))));
    // The decision is kept (the class it was about), only not accepted.
    let d = p.decision.unwrap();
    assert_eq!((d.class, d.accepted), (surfacing, false));

    // A second, smaller copy of the hand that is clear: the frame is its gesture.
    let mut small = obs.hands[0];
    for q in &mut small.points {
        q[0] = 0.8 + (q[0] - 0.5) * 0.5;
        q[1] = 0.8 + (q[1] - 0.5) * 0.5;
    }
    let two = Observation { hands: vec![obs.hands[0], small], ..obs.clone() };
    let p = cls.classify_with(&two, &[Some(Poor::Handedness(0.81)), None]);
    assert_eq!((p.outcome, p.poor, p.hands), (Outcome::Class(surfacing), None, [Some(1), None]));
}
