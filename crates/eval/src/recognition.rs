//! Recognizer evaluation protocols on real labelled landmarks: which rows build the reference set
//! and which test it, then scoring.
//!
//! - (a) **leave-one-group-out**, k folds: a group (video sequence, photo) is never split across
//!   folds, so near-duplicate frames never test their own neighbours;
//! - (b) **leave-pose-out**: rows carry a pose group (the scuba runs recorded with the wrist rolled
//!   differently); each pose group of each session is tested against a set built without it;
//! - (c) **leave-source-out**: each session (source, person) is tested against a set built from
//!   the others, on the gestures that set has;
//! - (d) **unknown shapes accepted**: every protocol also tests the held-out part's real hand
//!   shapes that are not gestures of the vocabulary; accepting one is an error;
//! - a given test set (`--test`).
//!
//! A known gesture counts as correct only when recognised as itself (a `REJECT` is an error).
//! Balanced accuracy is the mean per-class recall over the single-hand gestures with test rows.

use crate::scoring::{predict_names, score, Scores};
use diversign_core::Vocabulary;
use diversign_recognize::{Augmentation, Calibration, ClassSpec, RecognizeError, RefSet, Sample};
use serde::Serialize;

/// A labelled test row (truth after label mapping).
#[derive(Clone, Debug)]
pub struct TestRow {
    /// The observation and its grouping.
    pub sample: Sample,
    /// The true label: a gesture, or another shape's name.
    pub truth: String,
}

/// One train/test split.
#[derive(Clone, Debug)]
pub struct Split {
    /// What is held out (`fold 1`, `scuba/p2`, `drone`).
    pub name: String,
    /// Reference rows.
    pub train: Vec<Sample>,
    /// Test rows.
    pub test: Vec<TestRow>,
}

/// An evaluation protocol.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Protocol {
    /// (a) k-fold cross-validation by group.
    GroupCv(usize),
    /// (b) each pose group of each session held out.
    PoseOut,
    /// (c) each session (source) held out.
    SourceOut,
}

impl Protocol {
    /// A one-line description for reports.
    pub fn title(&self) -> String {
        match self {
            Protocol::GroupCv(k) => format!("(a) leave-one-group-out, {k} folds"),
            Protocol::PoseOut => "(b) leave-pose-out".into(),
            Protocol::SourceOut => "(c) leave-source-out".into(),
        }
    }

    /// Short name for files.
    pub fn name(&self) -> &'static str {
        match self {
            Protocol::GroupCv(_) => "group-cv",
            Protocol::PoseOut => "pose-out",
            Protocol::SourceOut => "source-out",
        }
    }
}

fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// The gestures a set built from `train` can recognise: mirror partners included, and two-hand
/// gestures whose parts it has (recognised from the parts, [`build`]).
fn trained_gestures(train: &[Sample], vocab: &Vocabulary) -> Vec<String> {
    let mut has: Vec<String> = train.iter().filter_map(|s| s.label.clone()).collect();
    let partners: Vec<String> =
        has.iter().filter_map(|l| vocab.id(l).and_then(|id| vocab.get(id).mirror.clone())).collect();
    has.extend(partners);
    let composed: Vec<String> = vocab
        .gestures()
        .iter()
        .filter(|g| g.hands == 2 && !g.parts.is_empty() && g.parts.iter().all(|p| has.contains(p)))
        .map(|g| g.name.clone())
        .collect();
    has.extend(composed);
    has.sort();
    has.dedup();
    has
}

/// Test rows a set built from `train` can be judged on: gestures it has, and shapes that are not
/// gestures of the vocabulary (a held-out gesture it never saw is neither).
fn judgeable<'a>(
    train: &[Sample],
    tests: impl Iterator<Item = &'a TestRow>,
    vocab: &Vocabulary,
) -> Vec<TestRow> {
    judgeable_by(&trained_gestures(train, vocab), tests, vocab)
}

/// Test rows a set with classes `has` can be judged on (see [`judgeable`]).
pub fn judgeable_by<'a>(
    has: &[String],
    tests: impl Iterator<Item = &'a TestRow>,
    vocab: &Vocabulary,
) -> Vec<TestRow> {
    tests.filter(|t| has.contains(&t.truth) || vocab.id(&t.truth).is_none()).cloned().collect()
}

/// The splits of `protocol` over reference rows `refs` and test rows `tests` (usually the same
/// files read twice: as references, and as labelled tests including unknown shapes).
pub fn splits(protocol: Protocol, refs: &[Sample], tests: &[TestRow], vocab: &Vocabulary) -> Vec<Split> {
    match protocol {
        Protocol::GroupCv(k) => {
            let fold = |g: &str| (fnv1a(g) % k.max(1) as u64) as usize;
            (0..k)
                .map(|f| Split {
                    name: format!("fold {}", f + 1),
                    train: refs.iter().filter(|s| fold(&s.group) != f).cloned().collect(),
                    test: tests.iter().filter(|t| fold(&t.sample.group) == f).cloned().collect(),
                })
                .collect()
        }
        Protocol::PoseOut => {
            let mut units: Vec<(String, String)> = tests
                .iter()
                .filter(|t| !t.sample.pose.is_empty())
                .map(|t| (t.sample.session.clone(), t.sample.pose.clone()))
                .collect();
            units.sort();
            units.dedup();
            units
                .into_iter()
                .map(|(session, pose)| {
                    let inside = |s: &Sample| s.session == session && s.pose == pose;
                    let train: Vec<Sample> = refs.iter().filter(|s| !inside(s)).cloned().collect();
                    let test = judgeable(&train, tests.iter().filter(|t| inside(&t.sample)), vocab);
                    Split { name: format!("{session}/{pose}"), train, test }
                })
                .collect()
        }
        Protocol::SourceOut => {
            let mut sessions: Vec<String> =
                tests.iter().map(|t| t.sample.session.clone()).filter(|s| !s.is_empty()).collect();
            sessions.sort();
            sessions.dedup();
            sessions
                .into_iter()
                .map(|session| {
                    let train: Vec<Sample> = refs.iter().filter(|s| s.session != session).cloned().collect();
                    let test = judgeable(&train, tests.iter().filter(|t| t.sample.session == session), vocab);
                    Split { name: session, train, test }
                })
                .collect()
        }
    }
}

/// How each split's reference set is built.
#[derive(Clone, Copy, Debug)]
pub struct Setup<'a> {
    /// The vocabulary (hand counts, augmentation ranges, mirror partners).
    pub vocab: &'a Vocabulary,
    /// Calibration.
    pub calibration: Calibration,
    /// Augmentation.
    pub augmentation: Augmentation,
    /// Factor on every gate (1: as calibrated; ∞: no gate).
    pub gate_scale: f32,
}

/// The result of one split.
#[derive(Clone, Debug, Serialize)]
pub struct SplitResult {
    /// What was held out.
    pub name: String,
    /// Recorded reference rows.
    pub train_rows: usize,
    /// References after augmentation, editing and condensation.
    pub references: usize,
    /// k chosen.
    pub k: usize,
    /// Scores of this split alone.
    pub scores: Scores,
    /// Balanced accuracy of this split (single-hand gestures).
    pub balanced_accuracy: Option<f64>,
}

/// The result of a protocol: per split and pooled over splits.
#[derive(Clone, Debug, Serialize)]
pub struct ProtocolResult {
    /// Per split.
    pub splits: Vec<SplitResult>,
    /// All test rows of all splits scored together.
    pub pooled: Scores,
    /// Mean per-class recall over the single-hand gestures with test rows (pooled).
    pub balanced_accuracy: Option<f64>,
}

/// Mean recall over the classes of `scores` with support that use one hand in `vocab`.
pub fn balanced_accuracy(scores: &Scores, vocab: &Vocabulary) -> Option<f64> {
    let r: Vec<f64> = scores
        .per_class
        .iter()
        .filter(|c| c.support > 0 && vocab.id(&c.class).is_some_and(|id| vocab.get(id).hands == 1))
        .filter_map(|c| c.recall)
        .collect();
    (!r.is_empty()).then(|| r.iter().sum::<f64>() / r.len() as f64)
}

/// Builds one reference set for a split; a two-hand gesture of the vocabulary the split has no
/// recorded pair of is recognised from its parts ([`RefSet::compose`]), so that every protocol
/// judges it.
pub fn build(train: &[Sample], setup: &Setup) -> Result<RefSet, RecognizeError> {
    let spec = |n: &str| ClassSpec::of(setup.vocab, n);
    let mut r = RefSet::build(train.to_vec(), &spec, setup.calibration, setup.augmentation)?;
    for g in setup.vocab.gestures().iter().filter(|g| g.hands == 2) {
        r.compose(&g.name, &g.parts);
    }
    if setup.gate_scale != 1.0 {
        r.scale_gates(setup.gate_scale);
    }
    Ok(r)
}

/// Builds each split's reference set, classifies its test rows and scores them; `progress` is
/// called after each split with (done, total).
pub fn run(
    splits: &[Split],
    setup: &Setup,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<ProtocolResult, RecognizeError> {
    let (mut truth, mut pred) = (Vec::new(), Vec::new());
    let mut classes: Vec<String> = Vec::new();
    let mut out = Vec::new();
    for (i, sp) in splits.iter().enumerate() {
        let r = build(&sp.train, setup).map_err(|e| {
            RecognizeError::Invalid(format!("building the reference set without {}: {e}", sp.name))
        })?;
        let names: Vec<String> = r.classes.iter().map(|c| c.name.clone()).collect();
        for c in &names {
            if !classes.contains(c) {
                classes.push(c.clone());
            }
        }
        let samples: Vec<Sample> = sp.test.iter().map(|t| t.sample.clone()).collect();
        let p = predict_names(r.classifier(), &samples);
        let t: Vec<String> = sp.test.iter().map(|t| t.truth.clone()).collect();
        let scores = score(&names, &t, &p);
        let (s, pr) = r.classifier().sizes();
        out.push(SplitResult {
            name: sp.name.clone(),
            train_rows: sp.train.len(),
            references: s + pr,
            k: r.k,
            balanced_accuracy: balanced_accuracy(&scores, setup.vocab),
            scores,
        });
        truth.extend(t);
        pred.extend(p);
        progress(i + 1, splits.len());
    }
    let pooled = score(&classes, &truth, &pred);
    Ok(ProtocolResult { balanced_accuracy: balanced_accuracy(&pooled, setup.vocab), splits: out, pooled })
}

#[cfg(test)]
mod tests {
    use super::*;
    use diversign_recognize::Observation;

    fn row(label: &str, group: &str, session: &str, pose: &str) -> Sample {
        Sample {
            label: Some(label.into()),
            group: group.into(),
            session: session.into(),
            pose: pose.into(),
            obs: Observation { width: 1, height: 1, hands: vec![] },
            origin: group.into(),
        }
    }

    #[test]
    fn splits_hold_out_what_they_say() {
        let v = Vocabulary::default_set();
        let refs = vec![
            row("Hold", "a/1", "a", "p0"),
            row("Hold", "a/2", "a", "p1"),
            row("Left", "b/1", "b", ""),
            row("Hold", "b/2", "b", ""),
        ];
        let mut tests: Vec<TestRow> =
            refs.iter().map(|s| TestRow { sample: s.clone(), truth: s.label.clone().unwrap() }).collect();
        tests.push(TestRow { sample: row("fist", "b/3", "b", ""), truth: "fist".into() });
        let pose = splits(Protocol::PoseOut, &refs, &tests, &v);
        assert_eq!(pose.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(), ["a/p0", "a/p1"]);
        assert!(pose[0].train.iter().all(|s| s.pose != "p0") && pose[0].test.len() == 1);
        let src = splits(Protocol::SourceOut, &refs, &tests, &v);
        assert_eq!(src.len(), 2);
        // Held out b: the other source has Hold only, so b's Left is not tested; its fist is.
        let b = &src[1];
        assert_eq!(b.name, "b");
        let truths: Vec<&str> = b.test.iter().map(|t| t.truth.as_str()).collect();
        assert_eq!(truths, ["Hold", "fist"]);
        let cv = splits(Protocol::GroupCv(2), &refs, &tests, &v);
        for sp in &cv {
            for t in &sp.test {
                assert!(sp.train.iter().all(|s| s.group != t.sample.group));
            }
        }
    }
}
