//! Recognition scoring: confusion matrix, per-class precision/recall/F1, macro averages, accuracy,
//! and the open-set figures the rejection gate is judged by (accuracy on known gestures, rate of
//! unknown hand shapes wrongly accepted). Also seeded sub-sampling for sample-efficiency curves.

use diversign_core::{NONE, REJECT};
use diversign_recognize::{Classifier, Outcome, Sample};
use serde::Serialize;

/// Per-class figures.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ClassScore {
    /// Class name.
    pub class: String,
    /// Test samples of the class.
    pub support: usize,
    /// Precision (None when the class was never predicted).
    pub precision: Option<f64>,
    /// Recall.
    pub recall: Option<f64>,
    /// F1.
    pub f1: Option<f64>,
}

/// A confusion matrix over string labels.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Confusion {
    /// Row labels (true).
    pub truth: Vec<String>,
    /// Column labels (predicted).
    pub predicted: Vec<String>,
    /// `counts[row][col]`.
    pub counts: Vec<Vec<usize>>,
}

impl Confusion {
    /// Builds the matrix; rows and columns in order of first appearance, with `classes` first.
    pub fn new(classes: &[String], truth: &[String], pred: &[String]) -> Self {
        let mut rows: Vec<String> = classes.to_vec();
        let mut cols: Vec<String> = classes.to_vec();
        for t in truth {
            if !rows.contains(t) {
                rows.push(t.clone());
            }
        }
        for p in pred {
            if !cols.contains(p) {
                cols.push(p.clone());
            }
        }
        let mut counts = vec![vec![0; cols.len()]; rows.len()];
        for (t, p) in truth.iter().zip(pred) {
            let r = rows.iter().position(|x| x == t).unwrap_or(0);
            let c = cols.iter().position(|x| x == p).unwrap_or(0);
            counts[r][c] += 1;
        }
        Confusion { truth: rows, predicted: cols, counts }
    }

    /// Rows normalised to sum 1 (empty rows stay 0).
    pub fn normalised(&self) -> Vec<Vec<f64>> {
        self.counts
            .iter()
            .map(|r| {
                let n: usize = r.iter().sum();
                r.iter().map(|&c| if n > 0 { c as f64 / n as f64 } else { 0.0 }).collect()
            })
            .collect()
    }

    /// Markdown rendering (counts).
    pub fn to_markdown(&self) -> String {
        let mut s = format!("| true \\ predicted | {} |\n|---|", self.predicted.join(" | "));
        s.push_str(&"---|".repeat(self.predicted.len()));
        s.push('\n');
        for (r, row) in self.truth.iter().zip(&self.counts) {
            let cells: Vec<String> = row.iter().map(|c| c.to_string()).collect();
            s.push_str(&format!("| {r} | {} |\n", cells.join(" | ")));
        }
        s
    }
}

/// All recognition scores of one evaluation.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Scores {
    /// Test samples whose truth is a class of the classifier.
    pub n_known: usize,
    /// Correct / n_known (a REJECT of a known gesture counts as wrong).
    pub known_accuracy: Option<f64>,
    /// Known gestures rejected / n_known.
    pub known_rejected: Option<f64>,
    /// Correct / known samples that were accepted.
    pub accepted_accuracy: Option<f64>,
    /// Test samples whose truth is not a class (unknown hand shapes).
    pub n_unknown: usize,
    /// Unknown samples accepted as some class / n_unknown.
    pub unknown_accepted: Option<f64>,
    /// Macro precision over the classes with support.
    pub macro_precision: Option<f64>,
    /// Macro recall.
    pub macro_recall: Option<f64>,
    /// Macro F1.
    pub macro_f1: Option<f64>,
    /// Per class.
    pub per_class: Vec<ClassScore>,
    /// Confusion over known and unknown truths.
    pub confusion: Confusion,
}

fn ratio(n: usize, d: usize) -> Option<f64> {
    (d > 0).then(|| n as f64 / d as f64)
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Scores predictions against truths; `classes` are the classifier's classes (truths outside
/// them are unknown shapes, for which `REJECT` is the correct answer).
pub fn score(classes: &[String], truth: &[String], pred: &[String]) -> Scores {
    let known = |t: &String| classes.contains(t);
    let accepted = |p: &String| p != REJECT && p != NONE;
    let (mut n_known, mut correct, mut rejected, mut acc_known) = (0, 0, 0, 0);
    let (mut n_unknown, mut unknown_acc) = (0, 0);
    for (t, p) in truth.iter().zip(pred) {
        if known(t) {
            n_known += 1;
            correct += (t == p) as usize;
            rejected += (!accepted(p)) as usize;
            acc_known += accepted(p) as usize;
        } else {
            n_unknown += 1;
            unknown_acc += accepted(p) as usize;
        }
    }
    let mut per_class = Vec::new();
    for c in classes {
        let support = truth.iter().filter(|t| *t == c).count();
        let predicted = pred.iter().filter(|p| *p == c).count();
        let tp = truth.iter().zip(pred).filter(|(t, p)| *t == c && *p == c).count();
        let precision = ratio(tp, predicted);
        let recall = ratio(tp, support);
        let f1 = match (precision, recall) {
            (Some(p), Some(r)) if p + r > 0.0 => Some(2.0 * p * r / (p + r)),
            (Some(_), Some(_)) => Some(0.0),
            _ => None,
        };
        per_class.push(ClassScore { class: c.clone(), support, precision, recall, f1 });
    }
    let with_support: Vec<&ClassScore> = per_class.iter().filter(|c| c.support > 0).collect();
    let macro_of = |f: &dyn Fn(&ClassScore) -> Option<f64>| {
        mean(&with_support.iter().map(|c| f(c).unwrap_or(0.0)).collect::<Vec<_>>())
    };
    Scores {
        n_known,
        known_accuracy: ratio(correct, n_known),
        known_rejected: ratio(rejected, n_known),
        accepted_accuracy: ratio(correct, acc_known),
        n_unknown,
        unknown_accepted: ratio(unknown_acc, n_unknown),
        macro_precision: macro_of(&|c| c.precision),
        macro_recall: macro_of(&|c| c.recall),
        macro_f1: macro_of(&|c| c.f1),
        per_class,
        confusion: Confusion::new(classes, truth, pred),
    }
}

/// A fraction as a percentage with two decimals, `–` when undefined.
pub fn pct(x: Option<f64>) -> String {
    x.map(|v| format!("{:.2}%", v * 100.0)).unwrap_or_else(|| "–".into())
}

impl Scores {
    /// The per-class table (classes with support) in Markdown.
    pub fn per_class_markdown(&self) -> String {
        let mut s = String::from("| class | support | precision | recall | F1 |\n|---|---|---|---|---|\n");
        for c in self.per_class.iter().filter(|c| c.support > 0) {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} |\n",
                c.class,
                c.support,
                pct(c.precision),
                pct(c.recall),
                pct(c.f1)
            ));
        }
        s
    }
}

/// Mean, standard deviation, minimum and maximum of repeated measurements.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Population standard deviation.
    pub sd: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
}

/// The spread of `v` (`None` when empty).
pub fn spread(v: &[f64]) -> Option<Spread> {
    if v.is_empty() {
        return None;
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
    let (min, max) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    Some(Spread { mean, sd, min, max })
}

/// Predicted label names (class, `REJECT` or `NONE`) for each sample.
pub fn predict_names(cls: &Classifier, samples: &[Sample]) -> Vec<String> {
    samples
        .iter()
        .map(|s| match cls.classify(&s.obs).outcome {
            Outcome::Class(c) => cls.classes[c as usize].clone(),
            Outcome::Reject => REJECT.to_string(),
            Outcome::None => NONE.to_string(),
        })
        .collect()
}

/// The seeded generator of reproducible draws (core's).
pub use diversign_core::rng::SplitMix64;

/// Up to `n` samples per label drawn without replacement (Fisher–Yates with `rng`).
pub fn draw_per_class(samples: &[Sample], n: usize, rng: &mut SplitMix64) -> Vec<Sample> {
    let mut labels: Vec<&str> = samples.iter().filter_map(|s| s.label.as_deref()).collect();
    labels.sort_unstable();
    labels.dedup();
    let mut out = Vec::new();
    for l in labels {
        let mut idx: Vec<usize> =
            (0..samples.len()).filter(|&i| samples[i].label.as_deref() == Some(l)).collect();
        for i in (1..idx.len()).rev() {
            let j = rng.below(i + 1);
            idx.swap(i, j);
        }
        out.extend(idx.into_iter().take(n).map(|i| samples[i].clone()));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn hand_computed_scores() {
        let classes = s(&["A", "B"]);
        let truth = s(&["A", "A", "A", "B", "B", "fist", "fist"]);
        let pred = s(&["A", "A", "B", "B", "REJECT", "A", "REJECT"]);
        let r = score(&classes, &truth, &pred);
        assert_eq!(r.n_known, 5);
        assert_eq!(r.known_accuracy, Some(3.0 / 5.0));
        assert_eq!(r.known_rejected, Some(1.0 / 5.0));
        assert_eq!(r.accepted_accuracy, Some(3.0 / 4.0));
        assert_eq!(r.unknown_accepted, Some(0.5));
        // A: tp 2, predicted 3 (incl. the fist), support 3 → P 2/3, R 2/3.
        let a = &r.per_class[0];
        assert_eq!((a.precision, a.recall), (Some(2.0 / 3.0), Some(2.0 / 3.0)));
        // B: tp 1, predicted 2, support 2 → P 1/2, R 1/2, F1 1/2.
        assert_eq!(r.per_class[1].f1, Some(0.5));
        assert!((r.macro_f1.unwrap() - (2.0 / 3.0 + 0.5) / 2.0).abs() < 1e-12);
        assert_eq!(r.confusion.truth, s(&["A", "B", "fist"]));
        assert_eq!(r.confusion.predicted, s(&["A", "B", "REJECT"]));
        assert_eq!(r.confusion.counts, vec![vec![2, 1, 0], vec![0, 1, 1], vec![1, 0, 1]]);
        assert_eq!(r.confusion.normalised()[1], vec![0.0, 0.5, 0.5]);
    }

    #[test]
    fn draws_are_reproducible() {
        let mk = |l: &str, i: usize| Sample {
            label: Some(l.into()),
            group: format!("{i}"),
            session: String::new(),
            pose: String::new(),
            obs: diversign_recognize::Observation { width: 1, height: 1, hands: vec![] },
            origin: format!("x:{i}"),
        };
        let all: Vec<Sample> = (0..20).map(|i| mk(if i % 2 == 0 { "A" } else { "B" }, i)).collect();
        let a = draw_per_class(&all, 3, &mut SplitMix64(1));
        let b = draw_per_class(&all, 3, &mut SplitMix64(1));
        assert_eq!(a, b);
        assert_eq!(a.len(), 6);
        assert_ne!(a, draw_per_class(&all, 3, &mut SplitMix64(2)));
    }
}
