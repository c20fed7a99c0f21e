//! Reference sets: the file format, building (augmentation, editing, condensation), editing by
//! the user (add, remove, merge) and calibration.
//!
//! A reference set is one CSV file. It starts with `#` header lines that record the format
//! version, the feature definition, k, what was done to the references and the calibrated gates,
//! then a landmark-CSV table of the *recorded* reference rows:
//!
//! ```text
//! # diversign-refset 2
//! # feature diversign-hand-v2
//! # k 3 auto
//! # gate-quantile 0.98
//! # calibrate-by session
//! # augment copies=3 mirror=on edit=on condense=0.1
//! # class Hold hands=1 n=584 rows=3521 gate-shape=0.31 gate-pose=0.52 unit=session roll=15 pitch=15 yaw=20 mirror=Hold
//! label,group,session,variants,width,height,x0,y0,z0,…,x20,y20,z20,x0_b,…,z20_b
//! Hold,sparrow/open_palm/0.jpg,sparrow,ff,480,360,0.4853,0.8801,…
//! ```
//!
//! Rows hold MediaPipe's image-normalised landmarks, so that features can be recomputed when their
//! definition changes; `group` groups rows that are not independent (one video sequence, one
//! photo), `session` names the recording session or person. `variants` is the hexadecimal mask of
//! the row's augmented variants that the set keeps (see [`crate::augment`]): a loader regenerates
//! exactly those, so the file stays small and the classifier identical. `n` counts a class's
//! recorded rows, `rows` the references it has after augmentation, editing and condensation
//! (mirrored rows of a partner class count for that class). Every edit (`add`, `remove`, `merge`)
//! rebuilds and recalibrates.

use crate::augment::{variant_feature, Augmentation, ClassAugment, VariantFeature, MAX_COPIES};
use crate::classifier::{
    calibrate_gates, choose_k, condense_keep, edit_keep, logo_stats, CalibratedGate, Classifier, Gate,
    GateUnit, RowInfo, Tables,
};
use crate::features::FEATURE_ID;
use crate::landmarks::{column_values, csv_header_with, csv_line_with, parse_csv, Sample};
use crate::RecognizeError;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

/// Format version written in the first header line.
pub const FORMAT_VERSION: u32 = 2;
pub use crate::calibration::{CalibrateBy, Calibration, DEFAULT_QUANTILE};

/// What a reference set needs to know of a class when it is built: its hand count and how its
/// references may be augmented (from the vocabulary).
#[derive(Clone, Debug, PartialEq)]
pub struct ClassSpec {
    /// Hands the gesture uses (1 or 2).
    pub hands: u8,
    /// Augmentation ranges and mirror partner.
    pub augment: ClassAugment,
    /// For a two-hand gesture, the one-hand gesture each hand shows (the vocabulary's `pair`);
    /// empty otherwise.
    pub parts: Vec<String>,
}

impl ClassSpec {
    /// The spec of gesture `name` in `vocab` (`None`: not a gesture of it).
    pub fn of(vocab: &diversign_core::Vocabulary, name: &str) -> Option<ClassSpec> {
        let g = vocab.get(vocab.id(name)?);
        let [roll, pitch, yaw] = g.rotation_deg;
        Some(ClassSpec {
            hands: g.hands,
            augment: ClassAugment { roll, pitch, yaw, mirror: g.mirror.clone() },
            parts: g.parts.clone(),
        })
    }
}

/// A class of a reference set.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassInfo {
    /// Name (a gesture of the vocabulary).
    pub name: String,
    /// Hands the gesture uses.
    pub hands: u8,
    /// Calibrated gates.
    pub gate: Gate,
    /// Where the gates were measured (`None` in files that do not say).
    pub unit: Option<GateUnit>,
    /// Whether the gates were borrowed from the session-calibrated classes.
    pub borrowed: bool,
    /// Recorded rows with this label.
    pub n: usize,
    /// References after augmentation, editing and condensation.
    pub rows: usize,
    /// Augmentation ranges and mirror partner.
    pub augment: ClassAugment,
    /// For a two-hand class, the one-hand class each hand shows (empty: not composed).
    pub parts: Vec<String>,
}

/// A reference set: recorded rows, the variants kept of each, and their calibration.
#[derive(Clone, Debug)]
pub struct RefSet {
    /// Classes in order of first appearance.
    pub classes: Vec<ClassInfo>,
    /// The recorded rows (every label is a class name).
    pub samples: Vec<Sample>,
    /// Per recorded row: the mask of its variants kept as references.
    pub variants: Vec<u16>,
    /// Calibration choices.
    pub calibration: Calibration,
    /// What was done to the references.
    pub augmentation: Augmentation,
    /// k in use.
    pub k: usize,
    /// Median calibration distances per class (shape, pose), where known.
    pub medians: Vec<Option<(f32, f32)>>,
    classifier: Classifier,
}

/// Interned ids of groups and sessions.
#[derive(Default)]
struct Ids {
    groups: HashMap<String, u32>,
    sessions: HashMap<String, u32>,
}

impl Ids {
    fn of(&mut self, s: &Sample) -> (u32, u32) {
        let next = self.groups.len() as u32;
        let g = *self.groups.entry(s.group.clone()).or_insert(next);
        let next = self.sessions.len() as u32;
        let unit = if s.session.is_empty() { &s.group } else { &s.session };
        let sess = *self.sessions.entry(unit.clone()).or_insert(next);
        (g, sess)
    }
}

/// What the expansion of rows into references needs to know of the set.
struct Expand<'a> {
    aug: &'a Augmentation,
    classes: &'a [ClassInfo],
    partner: &'a [Option<u16>],
}

/// Adds the variants in `mask` of sample `i` (class `c`, group and session ids `ids`) to
/// `tables`; returns the mask of the variants that could be computed. A failing recorded
/// (unrotated, unmirrored) variant is an error.
fn push_variants(
    x: &Expand,
    tables: &mut Tables,
    (i, s, c): (usize, &Sample, u16),
    ids: (u32, u32),
    mask: u16,
) -> Result<u16, RecognizeError> {
    let Expand { aug, classes, partner } = *x;
    let two = classes[c as usize].hands == 2;
    let mut done = 0u16;
    for v in 0..aug.variants() {
        if mask & (1 << v) == 0 {
            continue;
        }
        let (mirrored, copy) = aug.split(v);
        let class = if mirrored {
            match partner[c as usize] {
                Some(p) => p,
                None => continue,
            }
        } else {
            c
        };
        let f = match variant_feature(aug, i, &s.obs, two, mirrored, copy, &classes[class as usize].augment) {
            Ok(f) => f,
            Err(e) if v == 0 => return Err(RecognizeError::Invalid(format!("{}: {e}", s.origin))),
            Err(_) => continue,
        };
        let info = RowInfo { group: ids.0, session: ids.1, sample: i as u32, variant: v as u8 };
        match f {
            VariantFeature::Single(f) => tables.push_single(&f, class, info),
            VariantFeature::Pair(f) => tables.push_pair(&f, class, info),
        }
        done |= 1 << v;
    }
    Ok(done)
}

fn check_calibration(calibration: &Calibration, aug: &Augmentation) -> Result<(), RecognizeError> {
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
    if aug.copies > MAX_COPIES {
        return Err(RecognizeError::Invalid(format!("{} rotated copies: at most {MAX_COPIES}", aug.copies)));
    }
    if !(aug.condense.is_finite() && aug.condense >= 0.0) {
        return Err(RecognizeError::Invalid(format!("condensation radius {} must be >= 0", aug.condense)));
    }
    Ok(())
}

/// The partner class index of each class (mirrored rows become that class), when mirroring.
fn partners(classes: &[ClassInfo], aug: &Augmentation) -> Vec<Option<u16>> {
    classes
        .iter()
        .map(|c| {
            if !aug.mirror {
                return None;
            }
            let p = c.augment.mirror.as_deref()?;
            classes.iter().position(|d| d.name == p).map(|i| i as u16)
        })
        .collect()
}

impl RefSet {
    /// Builds and calibrates a reference set from labelled samples; `spec_of` gives a class's
    /// hand count and augmentation (`None`: not a known gesture).
    pub fn build(
        mut samples: Vec<Sample>,
        spec_of: &dyn Fn(&str) -> Option<ClassSpec>,
        calibration: Calibration,
        augmentation: Augmentation,
    ) -> Result<RefSet, RecognizeError> {
        check_calibration(&calibration, &augmentation)?;
        for s in &mut samples {
            if s.group.is_empty() {
                s.group = s.origin.clone();
            }
        }
        // Classes in order of first appearance; mirror partners right after.
        let mut classes: Vec<ClassInfo> = Vec::new();
        let add_class =
            |name: &str, origin: &str, classes: &mut Vec<ClassInfo>| -> Result<u16, RecognizeError> {
                if let Some(i) = classes.iter().position(|c| c.name == name) {
                    return Ok(i as u16);
                }
                if classes.iter().any(|c| c.name.eq_ignore_ascii_case(name)) {
                    return Err(RecognizeError::Invalid(format!(
                        "{origin}: class {name:?} differs only in case from an existing class"
                    )));
                }
                let spec = spec_of(name).ok_or_else(|| {
                    RecognizeError::Invalid(format!("{origin}: class {name:?} is not a known gesture"))
                })?;
                classes.push(ClassInfo {
                    name: name.to_string(),
                    hands: spec.hands,
                    gate: Gate { shape: 0.0, pose: 0.0 },
                    unit: None,
                    borrowed: false,
                    n: 0,
                    rows: 0,
                    augment: spec.augment,
                    parts: spec.parts,
                });
                Ok((classes.len() - 1) as u16)
            };
        let mut labels = Vec::with_capacity(samples.len());
        for s in &samples {
            let label = s.label.as_deref().ok_or_else(|| {
                RecognizeError::Invalid(format!("{}: reference row without a label", s.origin))
            })?;
            let c = add_class(label, &s.origin, &mut classes)?;
            classes[c as usize].n += 1;
            if augmentation.mirror {
                if let Some(p) = classes[c as usize].augment.mirror.clone() {
                    let pc = add_class(&p, &s.origin, &mut classes)?;
                    if classes[pc as usize].hands != classes[c as usize].hands {
                        return Err(RecognizeError::Invalid(format!(
                            "class {label} mirrors to {p}, which uses a different number of hands"
                        )));
                    }
                }
            }
            labels.push(c);
        }
        if classes.is_empty() {
            return Err(RecognizeError::Invalid("reference set has no rows".into()));
        }
        if let Some(c) = classes.iter().find(|c| c.n == 1) {
            return Err(RecognizeError::Invalid(format!(
                "class {:?} has 1 reference row; at least 2 are needed to calibrate its gate",
                c.name
            )));
        }
        let partner = partners(&classes, &augmentation);
        // Condensation of the recorded rows: within one class and group (a clip), a row whose
        // feature lies within the radius of a row already kept adds nothing. Its variants go
        // with it (it stays in the file, with an empty mask, for later rebuilds).
        let x = Expand { aug: &augmentation, classes: &classes, partner: &partner };
        let mut ids = Ids::default();
        let sample_ids: Vec<(u32, u32)> = samples.iter().map(|s| ids.of(s)).collect();
        let mut base = Tables::new();
        for (i, s) in samples.iter().enumerate() {
            push_variants(&x, &mut base, (i, s, labels[i]), sample_ids[i], 1)?;
        }
        let mut wanted = vec![false; samples.len()];
        for pair in [false, true] {
            let keep = condense_keep(base.table(pair), base.rows(pair), augmentation.condense);
            for (r, k) in base.rows(pair).iter().zip(keep) {
                wanted[r.sample as usize] = k;
            }
        }
        // Every variant of the rows kept, then editing.
        let mut all = Tables::new();
        for (i, s) in samples.iter().enumerate() {
            if wanted[i] {
                let mask = augmentation.all_variants(partner[labels[i] as usize].is_some());
                push_variants(&x, &mut all, (i, s, labels[i]), sample_ids[i], mask)?;
            }
        }
        let n_classes = classes.len();
        let mut keep = [vec![true; all.single.len()], vec![true; all.pair.len()]];
        if augmentation.edit {
            for (pair, k) in keep.iter_mut().enumerate() {
                let pair = pair == 1;
                let t = all.table(pair);
                let edited = edit_keep(t, &all.groups(pair), n_classes);
                // Editing may thin a class, never empty it.
                for c in 0..n_classes as u16 {
                    let any = (0..t.len()).any(|i| t.class(i) == c && edited[i]);
                    for (i, e) in edited.iter().enumerate() {
                        if t.class(i) == c {
                            k[i] &= *e || !any;
                        }
                    }
                }
            }
        }
        let tables = all.filtered(&keep[0], &keep[1]);
        let mut variants = vec![0u16; samples.len()];
        for r in tables.single_rows.iter().chain(&tables.pair_rows) {
            variants[r.sample as usize] |= 1 << r.variant;
        }
        Self::calibrate(samples, variants, classes, tables, calibration, augmentation)
    }

    /// Chooses k and the gates over built tables.
    fn calibrate(
        samples: Vec<Sample>,
        variants: Vec<u16>,
        mut classes: Vec<ClassInfo>,
        tables: Tables,
        calibration: Calibration,
        augmentation: Augmentation,
    ) -> Result<RefSet, RecognizeError> {
        let n_classes = classes.len();
        let mut gates: Vec<Option<CalibratedGate>> = vec![None; n_classes];
        let borrow = calibration.by == CalibrateBy::Session;
        let mut k = calibration.k;
        for pair in [false, true] {
            let t = tables.table(pair);
            if t.is_empty() {
                continue;
            }
            let stats =
                logo_stats(t, &tables.groups(pair), &tables.sessions(pair), calibration.by, n_classes);
            if k.is_none() && (!pair || tables.single.is_empty()) {
                k = Some(choose_k(t, &stats, n_classes));
            }
            calibrate_gates(t, &stats, pair, n_classes, calibration.quantile, borrow, &mut gates);
        }
        for (c, info) in classes.iter_mut().enumerate() {
            let t = if info.hands == 2 { &tables.pair } else { &tables.single };
            info.rows = (0..t.len()).filter(|&i| t.class(i) as usize == c).count();
            let g = gates[c].ok_or_else(|| {
                RecognizeError::Invalid(format!(
                    "class {:?} has {} reference(s) after editing; at least 2 are needed to calibrate its gate",
                    info.name, info.rows
                ))
            })?;
            info.gate = g.gate;
            info.unit = Some(g.unit);
            info.borrowed = g.borrowed;
        }
        let medians = gates.iter().map(|g| g.map(|g| g.median)).collect();
        let k = k.unwrap_or(1);
        let classifier = Classifier::new(
            classes.iter().map(|c| c.name.clone()).collect(),
            classes.iter().map(|c| c.hands).collect(),
            classes.iter().map(|c| c.gate).collect(),
            k,
            tables,
        )
        .with_parts(&part_indices(&classes));
        Ok(RefSet { classes, samples, variants, calibration, augmentation, k, medians, classifier })
    }

    /// Multiplies every gate by `factor` (∞ disables the gate); for trade-off studies.
    pub fn scale_gates(&mut self, factor: f32) {
        for c in &mut self.classes {
            c.gate = Gate { shape: c.gate.shape * factor, pose: c.gate.pose * factor };
        }
        self.classifier
            .gates
            .iter_mut()
            .for_each(|g| *g = Gate { shape: g.shape * factor, pose: g.pose * factor });
    }

    /// The classifier of this set.
    pub fn classifier(&self) -> &Classifier {
        &self.classifier
    }

    /// A class's index by name.
    pub fn class_index(&self, name: &str) -> Option<usize> {
        self.classes.iter().position(|c| c.name == name)
    }

    /// The class specs recorded in this set, falling back to `spec_of` for other names.
    fn specs<'a>(
        &'a self,
        spec_of: &'a dyn Fn(&str) -> Option<ClassSpec>,
    ) -> impl Fn(&str) -> Option<ClassSpec> + 'a {
        move |n: &str| match self.classes.iter().find(|c| c.name == n) {
            Some(c) => Some(ClassSpec { hands: c.hands, augment: c.augment.clone(), parts: c.parts.clone() }),
            None => spec_of(n),
        }
    }

    /// Adds two-hand class `name`, recognised only from `parts` (one-hand classes of the set, one
    /// on each hand, placed as a pair), when the set lacks it: an evaluation that holds out every
    /// recorded pair still judges the gesture. Returns whether it was added.
    pub fn compose(&mut self, name: &str, parts: &[String]) -> bool {
        let one_hand = |n: &str| self.classes.iter().any(|c| c.name == n && c.hands == 1);
        if self.class_index(name).is_some() || parts.len() != 2 || !parts.iter().all(|p| one_hand(p)) {
            return false;
        }
        self.classes.push(ClassInfo {
            name: name.to_string(),
            hands: 2,
            gate: Gate { shape: 0.0, pose: 0.0 },
            unit: None,
            borrowed: false,
            n: 0,
            rows: 0,
            augment: ClassAugment { mirror: None, ..ClassAugment::default() },
            parts: parts.to_vec(),
        });
        self.medians.push(None);
        let c = &mut self.classifier;
        c.classes.push(name.to_string());
        c.class_hands.push(2);
        c.gates.push(Gate { shape: 0.0, pose: 0.0 });
        c.parts.push(None);
        self.classifier.set_parts(&part_indices(&self.classes));
        true
    }

    /// `more` without the rows this set already records (same label, group, session and
    /// landmarks: adding a set to itself, or a file twice), and how many were left out.
    pub fn unrecorded(&self, more: Vec<Sample>) -> (Vec<Sample>, usize) {
        let key = |s: &Sample| {
            let mut k = format!(
                "{:?}\u{1f}{}\u{1f}{}\u{1f}{}x{}",
                s.label, s.group, s.session, s.obs.width, s.obs.height
            );
            for h in &s.obs.hands {
                for p in &h.points {
                    for v in p {
                        k.push_str(&format!(",{:x}", v.to_bits()));
                    }
                }
                k.push('|');
            }
            k
        };
        let mut seen: std::collections::HashSet<String> = self.samples.iter().map(key).collect();
        let n = more.len();
        let kept: Vec<Sample> = more.into_iter().filter(|s| seen.insert(key(s))).collect();
        let dropped = n - kept.len();
        (kept, dropped)
    }

    /// The same rows plus `more`, rebuilt and recalibrated; `spec_of` describes new classes.
    pub fn with_added(
        &self,
        more: Vec<Sample>,
        spec_of: &dyn Fn(&str) -> Option<ClassSpec>,
    ) -> Result<RefSet, RecognizeError> {
        let mut all = self.samples.clone();
        all.extend(more);
        RefSet::build(all, &self.specs(spec_of), self.calibration, self.augmentation)
    }

    /// The rows without class `name` (recorded rows with that label; mirrored references of it
    /// made from a partner class go too), rebuilt and recalibrated.
    pub fn without_class(&self, name: &str) -> Result<RefSet, RecognizeError> {
        if self.class_index(name).is_none() {
            return Err(RecognizeError::Invalid(format!("no class {name:?} in the reference set")));
        }
        let none = |_: &str| None;
        let specs = |n: &str| {
            self.specs(&none)(n).map(|mut s| {
                if s.augment.mirror.as_deref() == Some(name) {
                    s.augment.mirror = None;
                }
                s
            })
        };
        let rows = self.samples.iter().filter(|s| s.label.as_deref() != Some(name)).cloned().collect();
        RefSet::build(rows, &specs, self.calibration, self.augmentation)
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
        let a = &self.augmentation;
        let onoff = |b: bool| if b { "on" } else { "off" };
        let _ = writeln!(
            t,
            "# augment copies={} mirror={} edit={} condense={}",
            a.copies,
            onoff(a.mirror),
            onoff(a.edit),
            a.condense
        );
        for c in &self.classes {
            let pair = match c.parts.as_slice() {
                [] => String::new(),
                parts => format!(" pair={}", diversign_core::pair_text(parts)),
            };
            let unit = match (c.unit, c.borrowed) {
                (Some(u), true) => format!(" unit={}+borrowed", u.as_str()),
                (Some(u), false) => format!(" unit={}", u.as_str()),
                (None, _) => String::new(),
            };
            let _ = writeln!(
                t,
                "# class {} hands={} n={} rows={} gate-shape={} gate-pose={}{unit} roll={} pitch={} yaw={} mirror={}{pair}",
                c.name,
                c.hands,
                c.n,
                c.rows,
                c.gate.shape,
                c.gate.pose,
                c.augment.roll,
                c.augment.pitch,
                c.augment.yaw,
                c.augment.mirror.as_deref().unwrap_or("-")
            );
        }
        let _ = writeln!(t, "{}", csv_header_with(two, &["variants"]));
        for (s, v) in self.samples.iter().zip(&self.variants) {
            let _ = writeln!(t, "{}", csv_line_with(s, two, &[&format!("{v:x}")]));
        }
        t
    }

    /// Refuses a set whose labels, groups or sessions could not be read back from its CSV (a
    /// comma, a quote or a line break in a name, from a file name like `a,b.csv` or a session
    /// name): the error names the field and the value.
    pub fn check_names(&self) -> Result<(), RecognizeError> {
        for s in &self.samples {
            for (field, v) in
                [("label", s.label.as_deref().unwrap_or("")), ("group", &s.group), ("session", &s.session)]
            {
                if let Some(c) = v.chars().find(|c| matches!(c, ',' | '"' | '\n' | '\r')) {
                    let what = match c {
                        ',' => "a comma",
                        '"' => "a quote",
                        _ => "a line break",
                    };
                    let shown: String = v.chars().take(80).collect();
                    return Err(RecognizeError::Invalid(format!(
                        "{field} {shown:?} contains {what}, which a reference set's CSV cannot hold: \
                         rename it (the file it came from, or the name given)"
                    )));
                }
            }
        }
        Ok(())
    }

    /// Writes the file (refused, before anything is written, when a name cannot be read back).
    pub fn save(&self, path: &Path) -> Result<(), RecognizeError> {
        self.check_names()?;
        std::fs::write(path, self.to_text())
            .map_err(|source| diversign_core::text::FileError::io(&path.display().to_string(), source).into())
    }

    /// Reads a reference-set file.
    pub fn load(path: &Path) -> Result<RefSet, RecognizeError> {
        let file = path.display().to_string();
        let text = diversign_core::text::read_utf8(path).map_err(|e| RecognizeError::text(&file, e))?;
        RefSet::parse(&text, &file)
    }

    /// Parses reference-set text; `file` names it in errors.
    ///
    /// The stored gates and k are used as they are (no recalibration at load time), after checking
    /// that the header matches the rows; the kept variants of every row are regenerated.
    pub fn parse(text: &str, file: &str) -> Result<RefSet, RecognizeError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let header = Header::parse(text, file)?;
        let samples = parse_csv(text, file)?;
        let masks = column_values(text, file, "variants")?
            .ok_or_else(|| RecognizeError::line(file, header.table_line, "missing column `variants`"))?;
        let mut classes: Vec<ClassInfo> = header.classes.iter().map(|(c, _)| c.clone()).collect();
        let aug = header.augmentation;
        let (tables, variants, counts) = expand_rows(&samples, &masks, &classes, &aug, file)?;
        check_counts(&header, &tables, &counts, &mut classes, file)?;
        let classifier = Classifier::new(
            classes.iter().map(|c| c.name.clone()).collect(),
            classes.iter().map(|c| c.hands).collect(),
            classes.iter().map(|c| c.gate).collect(),
            header.k,
            tables,
        )
        .with_parts(&part_indices(&classes));
        let medians = vec![None; classes.len()];
        Ok(RefSet {
            classes,
            samples,
            variants,
            calibration: Calibration {
                k: (!header.k_auto).then_some(header.k),
                quantile: header.quantile,
                by: header.by,
            },
            augmentation: aug,
            k: header.k,
            medians,
            classifier,
        })
    }
}

/// Per class, the indices of the one-hand classes its two hands show, when it is a two-hand class
/// whose parts are both one-hand classes of the set.
fn part_indices(classes: &[ClassInfo]) -> Vec<Option<[u16; 2]>> {
    let one_hand = |n: &str| classes.iter().position(|c| c.name == n && c.hands == 1).map(|i| i as u16);
    classes
        .iter()
        .map(|c| match c.parts.as_slice() {
            [a, b] if c.hands == 2 => Some([one_hand(a)?, one_hand(b)?]),
            _ => None,
        })
        .collect()
}

/// Rows, their variants masks and the class counts: every kept variant of every row into the
/// tables.
fn expand_rows(
    samples: &[Sample],
    masks: &[(usize, String)],
    classes: &[ClassInfo],
    aug: &Augmentation,
    file: &str,
) -> Result<(Tables, Vec<u16>, Vec<usize>), RecognizeError> {
    let partner = partners(classes, aug);
    let mut tables = Tables::new();
    let mut ids = Ids::default();
    let mut counts = vec![0usize; classes.len()];
    let mut variants = Vec::with_capacity(samples.len());
    for (i, (s, (line, m))) in samples.iter().zip(masks).enumerate() {
        let label = s
            .label
            .as_deref()
            .ok_or_else(|| RecognizeError::Invalid(format!("{}: row without a label", s.origin)))?;
        let c = classes.iter().position(|d| d.name == label).ok_or_else(|| {
            RecognizeError::Invalid(format!("{}: label {label:?} is not a declared class", s.origin))
        })?;
        let mask = u16::from_str_radix(m, 16)
            .ok()
            .filter(|v| (*v as u32) < (1u32 << aug.variants()))
            .ok_or_else(|| RecognizeError::line(file, *line, format!("bad variants mask {m:?}")))?;
        counts[c] += 1;
        let need = classes[c].hands as usize;
        if s.obs.hands.len() < need {
            return Err(RecognizeError::Invalid(format!("{}: class {label} needs {need} hand(s)", s.origin)));
        }
        let x = Expand { aug, classes, partner: &partner };
        push_variants(&x, &mut tables, (i, s, c as u16), ids.of(s), mask)?;
        variants.push(mask);
    }
    Ok((tables, variants, counts))
}

/// Each declared class has as many rows as its header says, and references.
fn check_counts(
    header: &Header,
    tables: &Tables,
    counts: &[usize],
    classes: &mut [ClassInfo],
    file: &str,
) -> Result<(), RecognizeError> {
    for (c, (d, line)) in header.classes.iter().enumerate() {
        if d.n != counts[c] {
            return Err(RecognizeError::line(
                file,
                *line,
                format!(
                    "class {} declares n={} but has {} rows; rebuild the set with `diversign refset build`",
                    d.name, d.n, counts[c]
                ),
            ));
        }
        let t = if d.hands == 2 { &tables.pair } else { &tables.single };
        let rows = (0..t.len()).filter(|&i| t.class(i) as usize == c).count();
        if rows == 0 && d.parts.is_empty() {
            return Err(RecognizeError::line(file, *line, format!("class {} is empty (no rows)", d.name)));
        }
        classes[c].rows = rows;
    }
    // A class recognised only from its parts needs them.
    let parts = part_indices(classes);
    for (((d, line), p), c) in header.classes.iter().zip(parts).zip(classes.iter()) {
        if c.rows == 0 && p.is_none() {
            return Err(RecognizeError::line(
                file,
                *line,
                format!(
                    "class {} has no rows and its pair parts are not one-hand classes of the set",
                    d.name
                ),
            ));
        }
    }
    Ok(())
}

/// The `#` header of a reference-set file.
struct Header {
    k: usize,
    k_auto: bool,
    quantile: f64,
    by: CalibrateBy,
    augmentation: Augmentation,
    classes: Vec<(ClassInfo, usize)>,
    table_line: usize,
}

fn parse_class(
    name: &str,
    fields: &[&str],
    err: &dyn Fn(String) -> RecognizeError,
) -> Result<ClassInfo, RecognizeError> {
    let mut info = ClassInfo {
        name: name.to_string(),
        hands: 1,
        gate: Gate { shape: f32::NAN, pose: f32::NAN },
        unit: None,
        borrowed: false,
        n: 0,
        rows: 0,
        augment: ClassAugment::default(),
        parts: Vec::new(),
    };
    let gate = |v: &str| v.parse::<f32>().ok().filter(|g| g.is_finite() && *g >= 0.0);
    let angle = |v: &str| v.parse::<f32>().ok().filter(|a| a.is_finite() && (0.0..=180.0).contains(a));
    for f in fields {
        match f.split_once('=') {
            Some(("hands", v)) if v == "1" || v == "2" => info.hands = if v == "2" { 2 } else { 1 },
            Some(("n", v)) => info.n = v.parse().map_err(|_| err(format!("bad n {v:?}")))?,
            Some(("rows", v)) => info.rows = v.parse().map_err(|_| err(format!("bad rows {v:?}")))?,
            Some(("gate-shape", v)) => {
                info.gate.shape = gate(v).ok_or_else(|| err(format!("bad gate-shape {v:?}")))?
            }
            Some(("gate-pose", v)) => {
                info.gate.pose = gate(v).ok_or_else(|| err(format!("bad gate-pose {v:?}")))?
            }
            Some(("unit", v)) => {
                let (u, b) = v.strip_suffix("+borrowed").map(|u| (u, true)).unwrap_or((v, false));
                info.unit = Some(GateUnit::parse(u).ok_or_else(|| err(format!("bad unit {v:?}")))?);
                info.borrowed = b;
            }
            Some(("roll", v)) => {
                info.augment.roll = angle(v).ok_or_else(|| err(format!("bad roll {v:?}")))?
            }
            Some(("pitch", v)) => {
                info.augment.pitch = angle(v).ok_or_else(|| err(format!("bad pitch {v:?}")))?
            }
            Some(("yaw", v)) => info.augment.yaw = angle(v).ok_or_else(|| err(format!("bad yaw {v:?}")))?,
            Some(("mirror", v)) => info.augment.mirror = (v != "-").then(|| v.to_string()),
            Some(("pair", v)) => {
                info.parts = diversign_core::split_pair(v)
                    .filter(|names| names.iter().all(|n| !n.is_empty()))
                    .ok_or_else(|| err(format!("bad pair {v:?} (one class, or two joined by +)")))?;
            }
            _ => return Err(err(format!("bad class field {f:?}"))),
        }
    }
    if info.gate.shape.is_nan() || info.gate.pose.is_nan() {
        return Err(err(format!("class {name} has no gate-shape and gate-pose")));
    }
    Ok(info)
}

fn parse_onoff(v: &str, err: &dyn Fn(String) -> RecognizeError) -> Result<bool, RecognizeError> {
    match v {
        "on" => Ok(true),
        "off" => Ok(false),
        _ => Err(err(format!("expected on or off, found {v:?}"))),
    }
}

impl Header {
    fn parse(text: &str, file: &str) -> Result<Header, RecognizeError> {
        let err = |line: usize, msg: String| RecognizeError::line(file, line, msg);
        let mut version = None;
        let mut feature = None;
        let mut k: Option<(usize, bool)> = None;
        let mut quantile = DEFAULT_QUANTILE;
        let mut by = CalibrateBy::Session;
        let mut augmentation = None;
        let mut classes: Vec<(ClassInfo, usize)> = Vec::new();
        let mut table_line = 1;
        for (i, l) in text.lines().enumerate() {
            let line = i + 1;
            let Some(rest) = l.strip_prefix('#') else {
                table_line = line;
                break;
            };
            let words: Vec<&str> = rest.split_whitespace().collect();
            let e = |m: String| err(line, m);
            match words.as_slice() {
                ["diversign-refset", v] => {
                    let v: u32 = v.parse().map_err(|_| e(format!("bad format version {v:?}")))?;
                    if v == 1 {
                        return Err(e(format!(
                            "a version-1 reference set (feature diversign-hand-v1); this diversign reads version \
                             {FORMAT_VERSION}. Rebuild it from its own rows: `diversign refset build --from {file} \
                             --no-mirror --out NEW.csv` (its rows already include any mirrored copies)"
                        )));
                    }
                    if v != FORMAT_VERSION {
                        return Err(e(format!(
                            "format version {v}; this diversign reads version {FORMAT_VERSION}"
                        )));
                    }
                    version = Some(v);
                }
                ["feature", f] => {
                    if *f != FEATURE_ID {
                        return Err(e(format!(
                            "feature definition {f:?} differs from this classifier's {FEATURE_ID:?}; rebuild the set \
                             from its rows with `diversign refset build --from {file} --out NEW.csv`"
                        )));
                    }
                    feature = Some(());
                }
                ["k", v, rest @ ..] => {
                    let v: usize = v.parse().map_err(|_| e(format!("bad k {v:?}")))?;
                    if v == 0 || v > crate::knn::K_MAX {
                        return Err(e(format!("k = {v} must be in 1..={}", crate::knn::K_MAX)));
                    }
                    k = Some((v, rest.first() == Some(&"auto")));
                }
                ["gate-quantile", v] => {
                    quantile = v
                        .parse::<f64>()
                        .ok()
                        .filter(|q| (0.0..=1.0).contains(q))
                        .ok_or_else(|| e(format!("bad gate quantile {v:?}")))?;
                }
                ["calibrate-by", v] => {
                    by = CalibrateBy::parse(v)
                        .ok_or_else(|| e(format!("bad calibrate-by {v:?} (group or session)")))?;
                }
                ["augment", fields @ ..] => {
                    let mut a = Augmentation::none();
                    for f in fields {
                        match f.split_once('=') {
                            Some(("copies", v)) => {
                                a.copies = v
                                    .parse()
                                    .ok()
                                    .filter(|c| *c <= MAX_COPIES)
                                    .ok_or_else(|| e(format!("bad copies {v:?} (0..={MAX_COPIES})")))?
                            }
                            Some(("mirror", v)) => a.mirror = parse_onoff(v, &e)?,
                            Some(("edit", v)) => a.edit = parse_onoff(v, &e)?,
                            Some(("condense", v)) => {
                                a.condense = v
                                    .parse::<f32>()
                                    .ok()
                                    .filter(|c| c.is_finite() && *c >= 0.0)
                                    .ok_or_else(|| e(format!("bad condense {v:?}")))?
                            }
                            _ => return Err(e(format!("bad augment field {f:?}"))),
                        }
                    }
                    augmentation = Some(a);
                }
                ["class", name, fields @ ..] => {
                    let info = parse_class(name, fields, &e)?;
                    if classes.iter().any(|(c, _)| c.name.eq_ignore_ascii_case(name)) {
                        return Err(e(format!("duplicate class name {name:?}")));
                    }
                    classes.push((info, line));
                }
                _ => {}
            }
        }
        if version.is_none() {
            return Err(err(
                1,
                format!("not a diversign reference set (no `# diversign-refset {FORMAT_VERSION}` line)"),
            ));
        }
        if feature.is_none() {
            return Err(err(1, "no `# feature` line".into()));
        }
        let (k, k_auto) = k.ok_or_else(|| err(1, "no `# k` line".into()))?;
        let augmentation = augmentation.ok_or_else(|| err(1, "no `# augment` line".into()))?;
        Ok(Header { k, k_auto, quantile, by, augmentation, classes, table_line })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{read_samples, Observation, Outcome};

    fn sparrow() -> Vec<Sample> {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/landmarks/sparrow/landmarks.csv");
        read_samples(&p).unwrap()
    }

    fn spec(_: &str) -> Option<ClassSpec> {
        Some(ClassSpec {
            hands: 1,
            augment: ClassAugment { mirror: None, ..ClassAugment::default() },
            parts: Vec::new(),
        })
    }

    /// A two-hand gesture with parts is also recognised as its two parts, one on each hand, placed
    /// as one diver's pair; the parts survive a save and load.
    #[test]
    fn a_pair_is_recognised_from_its_parts_placed_as_a_pair() {
        let vocab = diversign_core::Vocabulary::default_set();
        // Real thumbs up (Surfacing), thumbs down (Diving) and open palm (Hold) photos, one hand
        // each. The class's own two-hand references are two open palms, so that its two-hand
        // table never accepts two thumbs: every SurfacingTop below comes from the parts.
        let rows: Vec<Sample> = sparrow()
            .into_iter()
            .filter(|s| matches!(s.label.as_deref(), Some("Surfacing" | "Diving" | "Hold")))
            .collect();
        let palms: Vec<&Sample> = rows.iter().filter(|s| s.label.as_deref() == Some("Hold")).collect();
        let up = rows.iter().find(|s| s.label.as_deref() == Some("Surfacing")).unwrap().clone();
        let down = rows.iter().find(|s| s.label.as_deref() == Some("Diving")).unwrap().clone();
        // A second hand `dx` to the right (these photos' palm size is ~0.23–0.26 of the width, so
        // 0.8 is ~3.3 palm sizes: one diver's two hands; 0.02 and 0.3 are spurious second boxes).
        let beside = |s: &Sample, dx: f32, scale: f32| {
            let mut o = s.obs.clone();
            let mut b = o.hands[0];
            let w = b.points[0];
            for p in &mut b.points {
                *p = [w[0] + (p[0] - w[0]) * scale + dx, w[1] + (p[1] - w[1]) * scale, p[2] * scale];
            }
            o.hands.push(b);
            o
        };
        let mut pairs: Vec<Sample> = (0..4)
            .map(|i| Sample {
                label: Some("SurfacingTop".into()),
                group: format!("pair/{i}"),
                obs: beside(palms[10 + i], 0.3, 1.0),
                ..up.clone()
            })
            .collect();
        pairs.extend(rows.iter().cloned());
        let spec = |n: &str| ClassSpec::of(&vocab, n);
        // Without any two-hand reference, the class is composed from its parts; it loads again.
        let mut only = RefSet::build(rows, &spec, Calibration::default(), Augmentation::default()).unwrap();
        let two = vec!["Surfacing".to_string(); 2];
        assert!(only.compose("SurfacingTop", &two));
        assert!(!only.compose("SurfacingTop", &two), "once");
        assert!(!only.compose("Other", &["Surfacing".into(), "Nope".into()]), "parts must be classes");
        let c = only.class_index("SurfacingTop").unwrap() as u16;
        let loaded = RefSet::parse(&only.to_text(), "mem").unwrap();
        for r in [&only, &loaded] {
            assert_eq!(r.classifier().classify(&beside(&up, 0.8, 1.0)).outcome, Outcome::Class(c));
            assert_ne!(r.classifier().classify(&beside(&down, 0.8, 1.0)).outcome, Outcome::Class(c));
        }
        let text = only.to_text().replace(" pair=Surfacing", "");
        let e = RefSet::parse(&text, "mem.csv").unwrap_err().to_string();
        assert!(e.contains("mem.csv:") && e.contains("class SurfacingTop is empty"), "{e}");
        let r = RefSet::build(pairs, &spec, Calibration::default(), Augmentation::default()).unwrap();
        let top = r.class_index("SurfacingTop").unwrap() as u16;
        assert_eq!(r.classes[top as usize].parts, ["Surfacing", "Surfacing"]);
        let classify = |r: &RefSet, o: &Observation| r.classifier().classify(o).outcome;
        for r in [r.clone(), RefSet::parse(&r.to_text(), "mem").unwrap()] {
            assert_eq!(classify(&r, &beside(&up, 0.8, 1.0)), Outcome::Class(top), "two thumbs up");
            assert_ne!(classify(&r, &beside(&down, 0.8, 1.0)), Outcome::Class(top), "two thumbs down");
            assert_ne!(classify(&r, &beside(&up, 0.02, 1.0)), Outcome::Class(top), "one hand found twice");
            assert_ne!(classify(&r, &beside(&up, 0.3, 1.0)), Outcome::Class(top), "a box on part of it");
            assert_ne!(classify(&r, &beside(&up, 0.8, 0.25)), Outcome::Class(top), "a far smaller hand");
        }
    }

    #[test]
    fn save_and_load_keep_gates_and_predictions() {
        let (known, unknown): (Vec<Sample>, Vec<Sample>) =
            sparrow().into_iter().partition(|s| s.label.as_deref() != Some("horns"));
        let r = RefSet::build(known.clone(), &spec, Calibration::default(), Augmentation::default()).unwrap();
        assert_eq!(r.classes.len(), 4);
        assert!(r
            .classes
            .iter()
            .all(|c| c.gate.shape > 0.0 && c.gate.pose > 0.0 && c.n == 60 && c.rows > 60));
        let again = RefSet::parse(&r.to_text(), "mem").unwrap();
        assert_eq!(again.k, r.k);
        assert_eq!(again.classes, r.classes);
        assert_eq!(again.classifier().sizes(), r.classifier().sizes());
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
    fn mirroring_creates_the_partner_class() {
        let left: Vec<Sample> = sparrow()
            .into_iter()
            .filter(|s| s.label.as_deref() == Some("Hold") || s.label.as_deref() == Some("Surfacing"))
            .map(|mut s| {
                if s.label.as_deref() == Some("Surfacing") {
                    s.label = Some("A".into());
                }
                s
            })
            .collect();
        let spec = |n: &str| {
            let mirror = Some(
                if n == "A" {
                    "B"
                } else if n == "B" {
                    "A"
                } else {
                    n
                }
                .to_string(),
            );
            Some(ClassSpec {
                hands: 1,
                augment: ClassAugment { mirror, ..ClassAugment::default() },
                parts: Vec::new(),
            })
        };
        let r = RefSet::build(left, &spec, Calibration::default(), Augmentation::default()).unwrap();
        let names: Vec<&str> = r.classes.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["Hold", "A", "B"]);
        assert_eq!(r.classes[2].n, 0);
        assert!(r.classes[2].rows > 0);
        let again = RefSet::parse(&r.to_text(), "mem").unwrap();
        assert_eq!(again.classes, r.classes);
    }

    #[test]
    fn removing_and_adding_recalibrates() {
        let known: Vec<Sample> =
            sparrow().into_iter().filter(|s| s.label.as_deref() != Some("horns")).collect();
        let cal = Calibration { k: Some(3), ..Calibration::default() };
        let r = RefSet::build(known, &spec, cal, Augmentation::default()).unwrap();
        let without = r.without_class("Tracking").unwrap();
        assert_eq!(without.classes.len(), 3);
        assert_eq!(without.k, 3, "a fixed k stays fixed");
        assert!(r.without_class("Nope").is_err());
        let back = without
            .with_added(
                r.samples.iter().filter(|s| s.label.as_deref() == Some("Tracking")).cloned().collect(),
                &spec,
            )
            .unwrap();
        assert_eq!(back.classes.len(), 4);
        assert_eq!(back.classes.iter().find(|c| c.name == "Tracking").map(|c| c.n), Some(60));
    }

    #[test]
    fn version_1_sets_are_refused_with_the_rebuild_command() {
        let e = RefSet::parse("# diversign-refset 1\n# feature diversign-hand-v1\n", "old.csv")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("old.csv:1:"), "{e}");
        assert!(e.contains("refset build --from old.csv --no-mirror"), "{e}");
    }
}
