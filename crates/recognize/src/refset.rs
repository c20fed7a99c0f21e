//! Reference sets: the file format, building, editing and calibration.
//!
//! A reference set is one CSV file. It starts with `#` header lines that record the format
//! version, the feature definition, k and the calibrated gates, then a landmark-CSV table:
//!
//! ```text
//! # diversign-refset 1
//! # feature diversign-hand-v1
//! # k 5 auto
//! # gate-quantile 0.98
//! # calibrate-by group
//! # class Hold hands=1 n=520 gate=0.41234
//! # class SurfacingTop hands=2 n=143 gate=0.8123
//! label,group,session,width,height,x0,y0,z0,…,x20,y20,z20,x0_b,…,z20_b
//! Hold,sparrow/open_palm/0.jpg,480,360,0.4853,0.8801,…
//! ```
//!
//! Rows hold MediaPipe's image-normalised landmarks, so that features can be recomputed when their
//! definition changes; `group` groups rows that are not independent (one video sequence, one
//! photo) and `session` names the recording session or person (used by the gate calibration). Every edit (`add`, `remove`, `merge`) recalibrates k (when automatic) and the gates.

use crate::classifier::{choose_k, gates_from, logo_stats, Classifier, Tables};
use crate::features::FEATURE_ID;
use crate::landmarks::{csv_header, csv_line, parse_csv, Sample};
use crate::RecognizeError;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

/// Format version written in the first header line.
pub const FORMAT_VERSION: u32 = 1;
/// Default gate quantile.
pub const DEFAULT_QUANTILE: f64 = 0.98;

/// Which rows may not vouch for each other when the gates are calibrated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CalibrateBy {
    /// Leave one group (sequence, photo) out: tight gates, for a set that holds the diver's own
    /// references. The default: when unsure, refuse.
    Group,
    /// Leave one session (person, recording) out: gates wide enough for a diver the set has never
    /// seen, at the price of accepting more unknown hand shapes.
    Session,
}

impl CalibrateBy {
    /// The name used in files and flags.
    pub fn as_str(self) -> &'static str {
        match self {
            CalibrateBy::Group => "group",
            CalibrateBy::Session => "session",
        }
    }

    /// Parses `group` or `session`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "group" => Some(CalibrateBy::Group),
            "session" => Some(CalibrateBy::Session),
            _ => None,
        }
    }
}

/// Calibration choices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    /// Fixed k, or `None` for the cross-validated choice.
    pub k: Option<usize>,
    /// Gate quantile in [0, 1].
    pub quantile: f64,
    /// Unit of the leave-out in the gate calibration.
    pub by: CalibrateBy,
}

impl Default for Calibration {
    fn default() -> Self {
        Calibration { k: None, quantile: DEFAULT_QUANTILE, by: CalibrateBy::Group }
    }
}

/// A class of a reference set.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassInfo {
    /// Name (a gesture of the vocabulary).
    pub name: String,
    /// Hands the gesture uses.
    pub hands: u8,
    /// Calibrated gate.
    pub gate: f32,
    /// Number of rows.
    pub n: usize,
}

/// A reference set: labelled rows plus their calibration.
#[derive(Clone, Debug)]
pub struct RefSet {
    /// Classes in order of first appearance.
    pub classes: Vec<ClassInfo>,
    /// The rows (every label is a class name).
    pub samples: Vec<Sample>,
    /// Calibration choices.
    pub calibration: Calibration,
    /// k in use.
    pub k: usize,
    classifier: Classifier,
}

impl RefSet {
    /// Builds and calibrates a reference set from labelled samples; `hands_of` gives the hand
    /// count of a class (1 when unknown).
    pub fn build(
        mut samples: Vec<Sample>,
        hands_of: &dyn Fn(&str) -> u8,
        calibration: Calibration,
    ) -> Result<RefSet, RecognizeError> {
        if !(0.0..=1.0).contains(&calibration.quantile) {
            return Err(RecognizeError::Invalid(format!(
                "gate quantile {} is not in [0, 1]",
                calibration.quantile
            )));
        }
        if let Some(k) = calibration.k {
            if k == 0 || k > crate::knn::K_MAX {
                return Err(RecognizeError::Invalid(format!("k = {k} must be in 1..={}", crate::knn::K_MAX)));
            }
        }
        let mut names: Vec<String> = Vec::new();
        let mut index: HashMap<String, u16> = HashMap::new();
        let mut groups: HashMap<String, u32> = HashMap::new();
        let mut sessions: HashMap<String, u32> = HashMap::new();
        let mut tables = Tables::new();
        let mut counts: Vec<usize> = Vec::new();
        for s in &mut samples {
            if s.group.is_empty() {
                s.group = s.origin.clone();
            }
        }
        for s in &samples {
            let label = s.label.as_deref().ok_or_else(|| {
                RecognizeError::Invalid(format!("{}: reference row without a label", s.origin))
            })?;
            let c = match index.get(label) {
                Some(&c) => c,
                None => {
                    if names.iter().any(|n| n.eq_ignore_ascii_case(label)) {
                        return Err(RecognizeError::Invalid(format!(
                            "{}: class {label:?} differs only in case from an existing class",
                            s.origin
                        )));
                    }
                    names.push(label.to_string());
                    counts.push(0);
                    index.insert(label.to_string(), (names.len() - 1) as u16);
                    (names.len() - 1) as u16
                }
            };
            counts[c as usize] += 1;
            let next = groups.len() as u32;
            let g = *groups.entry(s.group.clone()).or_insert(next);
            let next = sessions.len() as u32;
            let unit = match calibration.by {
                CalibrateBy::Group => &s.group,
                CalibrateBy::Session if s.session.is_empty() => &s.group,
                CalibrateBy::Session => &s.session,
            };
            let sess = *sessions.entry(unit.clone()).or_insert(next);
            let two = hands_of(label) == 2;
            tables
                .add(&s.obs.hands, s.obs.width, s.obs.height, c, two, g, sess)
                .map_err(|e| RecognizeError::Invalid(format!("{}: {e}", s.origin)))?;
        }
        if names.is_empty() {
            return Err(RecognizeError::Invalid("reference set has no rows".into()));
        }
        if let Some((c, _)) = counts.iter().enumerate().find(|(_, &n)| n < 2) {
            return Err(RecognizeError::Invalid(format!(
                "class {:?} has {} reference row(s); at least 2 are needed to calibrate its gate",
                names[c], counts[c]
            )));
        }
        let n_classes = names.len();
        let single_stats = logo_stats(&tables.single, &tables.single_groups, &tables.single_sessions);
        let pair_stats = logo_stats(&tables.pair, &tables.pair_groups, &tables.pair_sessions);
        let k = match calibration.k {
            Some(k) => k,
            None if tables.single.is_empty() => 1,
            None => choose_k(&tables.single, &single_stats, n_classes),
        };
        let mut gates: Vec<Option<f32>> = vec![None; n_classes];
        gates_from(&tables.single, &single_stats, n_classes, calibration.quantile, &mut gates);
        gates_from(&tables.pair, &pair_stats, n_classes, calibration.quantile, &mut gates);
        let gates: Vec<f32> = gates.into_iter().map(|g| g.unwrap_or(0.0)).collect();
        let hands: Vec<u8> = names.iter().map(|n| hands_of(n)).collect();
        let classes = names
            .iter()
            .enumerate()
            .map(|(i, n)| ClassInfo { name: n.clone(), hands: hands[i], gate: gates[i], n: counts[i] })
            .collect();
        let classifier = Classifier::new(names, hands, gates, k, tables);
        Ok(RefSet { classes, samples, calibration, k, classifier })
    }

    /// Multiplies every gate by `factor` (∞ disables the gate); for trade-off studies.
    pub fn scale_gates(&mut self, factor: f32) {
        for c in &mut self.classes {
            c.gate *= factor;
        }
        self.classifier.gates.iter_mut().for_each(|g| *g *= factor);
    }

    /// The classifier of this set.
    pub fn classifier(&self) -> &Classifier {
        &self.classifier
    }

    /// A class's index by name.
    pub fn class_index(&self, name: &str) -> Option<usize> {
        self.classes.iter().position(|c| c.name == name)
    }

    /// The same rows plus `more`, recalibrated.
    pub fn with_added(&self, more: Vec<Sample>) -> Result<RefSet, RecognizeError> {
        let mut all = self.samples.clone();
        all.extend(more);
        self.rebuild(all)
    }

    /// The rows without class `name`, recalibrated.
    pub fn without_class(&self, name: &str) -> Result<RefSet, RecognizeError> {
        if self.class_index(name).is_none() {
            return Err(RecognizeError::Invalid(format!("no class {name:?} in the reference set")));
        }
        self.rebuild(self.samples.iter().filter(|s| s.label.as_deref() != Some(name)).cloned().collect())
    }

    fn rebuild(&self, samples: Vec<Sample>) -> Result<RefSet, RecognizeError> {
        let hands: HashMap<String, u8> = self.classes.iter().map(|c| (c.name.clone(), c.hands)).collect();
        RefSet::build(samples, &|n| hands.get(n).copied().unwrap_or(1), self.calibration)
    }

    /// The file text.
    pub fn to_text(&self) -> String {
        let two = self.classes.iter().any(|c| c.hands == 2);
        let mut t = String::new();
        let _ = writeln!(t, "# diversign-refset {FORMAT_VERSION}");
        let _ = writeln!(t, "# feature {FEATURE_ID}");
        let _ = writeln!(t, "# k {}{}", self.k, if self.calibration.k.is_none() { " auto" } else { "" });
        let _ = writeln!(t, "# gate-quantile {}", self.calibration.quantile);
        let _ = writeln!(t, "# calibrate-by {}", self.calibration.by.as_str());
        for c in &self.classes {
            let _ = writeln!(t, "# class {} hands={} n={} gate={}", c.name, c.hands, c.n, c.gate);
        }
        let _ = writeln!(t, "{}", csv_header(two));
        for s in &self.samples {
            let _ = writeln!(t, "{}", csv_line(s, two));
        }
        t
    }

    /// Writes the file.
    pub fn save(&self, path: &Path) -> Result<(), RecognizeError> {
        std::fs::write(path, self.to_text())
            .map_err(|source| RecognizeError::Io { file: path.display().to_string(), err: source })
    }

    /// Reads a reference-set file.
    pub fn load(path: &Path) -> Result<RefSet, RecognizeError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|source| RecognizeError::Io { file: file.clone(), err: source })?;
        RefSet::parse(&text, &file)
    }

    /// Parses reference-set text; `file` names it in errors.
    ///
    /// The stored gates and k are used as they are (no recalibration at load time), after checking
    /// that the header matches the rows.
    pub fn parse(text: &str, file: &str) -> Result<RefSet, RecognizeError> {
        let err = |line: usize, msg: String| RecognizeError::line(file, line, msg);
        let mut version = None;
        let mut feature = None;
        let mut k: Option<(usize, bool)> = None;
        let mut quantile = DEFAULT_QUANTILE;
        let mut by = CalibrateBy::Group;
        let mut declared: Vec<(ClassInfo, usize)> = Vec::new();
        for (i, l) in text.lines().enumerate() {
            let line = i + 1;
            let Some(rest) = l.strip_prefix('#') else { break };
            let words: Vec<&str> = rest.split_whitespace().collect();
            match words.as_slice() {
                ["diversign-refset", v] => {
                    let v: u32 = v.parse().map_err(|_| err(line, format!("bad format version {v:?}")))?;
                    if v != FORMAT_VERSION {
                        return Err(err(
                            line,
                            format!("format version {v}; this diversign reads version {FORMAT_VERSION}"),
                        ));
                    }
                    version = Some(v);
                }
                ["feature", f] => {
                    if *f != FEATURE_ID {
                        return Err(err(
                            line,
                            format!("feature definition {f:?} differs from this classifier's {FEATURE_ID:?}; rebuild the set with `diversign refset build`"),
                        ));
                    }
                    feature = Some(());
                }
                ["k", v, rest @ ..] => {
                    let v: usize = v.parse().map_err(|_| err(line, format!("bad k {v:?}")))?;
                    if v == 0 || v > crate::knn::K_MAX {
                        return Err(err(line, format!("k = {v} must be in 1..={}", crate::knn::K_MAX)));
                    }
                    k = Some((v, rest.first() == Some(&"auto")));
                }
                ["gate-quantile", v] => {
                    quantile = v
                        .parse::<f64>()
                        .ok()
                        .filter(|q| (0.0..=1.0).contains(q))
                        .ok_or_else(|| err(line, format!("bad gate quantile {v:?}")))?;
                }
                ["calibrate-by", v] => {
                    by = CalibrateBy::parse(v)
                        .ok_or_else(|| err(line, format!("bad calibrate-by {v:?} (group or session)")))?;
                }
                ["class", name, fields @ ..] => {
                    let mut info = ClassInfo { name: name.to_string(), hands: 1, gate: f32::NAN, n: 0 };
                    for f in fields {
                        match f.split_once('=') {
                            Some(("hands", v)) if v == "1" || v == "2" => {
                                info.hands = if v == "2" { 2 } else { 1 }
                            }
                            Some(("n", v)) => {
                                info.n = v.parse().map_err(|_| err(line, format!("bad n {v:?}")))?
                            }
                            Some(("gate", v)) => {
                                info.gate = v
                                    .parse::<f32>()
                                    .ok()
                                    .filter(|g| g.is_finite() && *g >= 0.0)
                                    .ok_or_else(|| err(line, format!("bad gate {v:?}")))?
                            }
                            _ => return Err(err(line, format!("bad class field {f:?}"))),
                        }
                    }
                    if info.gate.is_nan() {
                        return Err(err(line, format!("class {name} has no gate")));
                    }
                    if declared.iter().any(|(c, _)| c.name.eq_ignore_ascii_case(name)) {
                        return Err(err(line, format!("duplicate class name {name:?}")));
                    }
                    declared.push((info, line));
                }
                _ => {}
            }
        }
        if version.is_none() {
            return Err(err(1, "not a diversign reference set (no `# diversign-refset 1` line)".into()));
        }
        if feature.is_none() {
            return Err(err(1, "no `# feature` line".into()));
        }
        let (k, k_auto) = k.ok_or_else(|| err(1, "no `# k` line".into()))?;
        let samples = parse_csv(text, file)?;
        let mut tables = Tables::new();
        let mut counts = vec![0usize; declared.len()];
        let mut groups: HashMap<&str, u32> = HashMap::new();
        for s in &samples {
            let label = s
                .label
                .as_deref()
                .ok_or_else(|| RecognizeError::Invalid(format!("{}: row without a label", s.origin)))?;
            let c = declared.iter().position(|(d, _)| d.name == label).ok_or_else(|| {
                RecognizeError::Invalid(format!("{}: label {label:?} is not a declared class", s.origin))
            })?;
            counts[c] += 1;
            let next = groups.len() as u32;
            let g = *groups.entry(&s.group).or_insert(next);
            tables
                .add(&s.obs.hands, s.obs.width, s.obs.height, c as u16, declared[c].0.hands == 2, g, 0)
                .map_err(|e| RecognizeError::Invalid(format!("{}: {e}", s.origin)))?;
        }
        for (c, (d, line)) in declared.iter().enumerate() {
            if counts[c] == 0 {
                return Err(err(*line, format!("class {} is empty (no rows)", d.name)));
            }
            if d.n != counts[c] {
                return Err(err(
                    *line,
                    format!(
                        "class {} declares n={} but has {} rows; recalibrate with `diversign refset build`",
                        d.name, d.n, counts[c]
                    ),
                ));
            }
        }
        let classes: Vec<ClassInfo> = declared.into_iter().map(|(c, _)| c).collect();
        let classifier = Classifier::new(
            classes.iter().map(|c| c.name.clone()).collect(),
            classes.iter().map(|c| c.hands).collect(),
            classes.iter().map(|c| c.gate).collect(),
            k,
            tables,
        );
        Ok(RefSet {
            classes,
            samples,
            calibration: Calibration { k: (!k_auto).then_some(k), quantile, by },
            k,
            classifier,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{read_samples, Outcome};

    fn sparrow() -> Vec<Sample> {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/landmarks/sparrow/landmarks.csv");
        read_samples(&p).unwrap()
    }

    #[test]
    fn save_and_load_keep_gates_and_predictions() {
        let (known, unknown): (Vec<Sample>, Vec<Sample>) =
            sparrow().into_iter().partition(|s| s.label.as_deref() != Some("horns"));
        let r = RefSet::build(known.clone(), &|_| 1, Calibration::default()).unwrap();
        assert_eq!(r.classes.len(), 4);
        assert!(r.classes.iter().all(|c| c.gate > 0.0 && c.n == 60));
        let again = RefSet::parse(&r.to_text(), "mem").unwrap();
        assert_eq!(again.k, r.k);
        assert_eq!(again.classes, r.classes);
        for s in known.iter().chain(&unknown) {
            assert_eq!(r.classifier().classify(&s.obs), again.classifier().classify(&s.obs));
        }
        // The horns (index + little finger) of the same person are not one of the four classes.
        let accepted = unknown
            .iter()
            .filter(|s| matches!(r.classifier().classify(&s.obs).outcome, Outcome::Class(_)))
            .count();
        assert!(accepted <= 3, "{accepted} of 60 horns accepted");
    }

    #[test]
    fn removing_and_adding_recalibrates() {
        let known: Vec<Sample> =
            sparrow().into_iter().filter(|s| s.label.as_deref() != Some("horns")).collect();
        let r = RefSet::build(known, &|_| 1, Calibration { k: Some(3), ..Calibration::default() }).unwrap();
        let without = r.without_class("Tracking").unwrap();
        assert_eq!(without.classes.len(), 3);
        assert_eq!(without.k, 3, "a fixed k stays fixed");
        assert!(r.without_class("Nope").is_err());
        let back = without
            .with_added(
                r.samples.iter().filter(|s| s.label.as_deref() == Some("Tracking")).cloned().collect(),
            )
            .unwrap();
        assert_eq!(back.classes.len(), 4);
        assert_eq!(back.classes.iter().find(|c| c.name == "Tracking").map(|c| c.n), Some(60));
    }
}
