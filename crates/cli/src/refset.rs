//! `diversign refset …` and `diversign classify`: reference sets and the recognizer at the edge.

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use diversign_core::{Vocabulary, NONE, REJECT};
use diversign_recognize::audit::separability;
use diversign_recognize::evaluate::{draw_per_class, pct, predict_names, score, spread, Scores, SplitMix64};
use diversign_recognize::refset::DEFAULT_QUANTILE;
use diversign_recognize::{read_samples, CalibrateBy, Calibration, Outcome, RefSet, Sample};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The bundled default reference set.
pub fn default_refset_path() -> PathBuf {
    crate::data_dir().join("refset/default.csv")
}

fn load_vocab(p: &Option<PathBuf>) -> Result<Vocabulary> {
    Ok(match p {
        Some(p) => Vocabulary::load(p)?,
        None => Vocabulary::default_set(),
    })
}

/// Loads a reference set and checks its classes against the vocabulary.
pub fn load_refset(path: Option<&Path>, vocab: &Vocabulary) -> Result<RefSet> {
    let p = path.map(Path::to_path_buf).unwrap_or_else(default_refset_path);
    let r = RefSet::load(&p).with_context(|| format!("loading reference set {}", p.display()))?;
    for c in &r.classes {
        let Some(id) = vocab.id(&c.name) else {
            bail!("{}: class {:?} is not a gesture of the vocabulary", p.display(), c.name);
        };
        if vocab.get(id).hands != c.hands {
            bail!(
                "{}: class {:?} has hands={} but the vocabulary says {}",
                p.display(),
                c.name,
                c.hands,
                vocab.get(id).hands
            );
        }
    }
    Ok(r)
}

/// Arguments of `diversign classify` (a fixed interface).
#[derive(Args, Debug)]
pub struct ClassifyArgs {
    /// Reference set (default: the bundled one).
    #[arg(long)]
    pub refset: Option<PathBuf>,
    /// Landmarks: a landmark CSV or a hands JSONL.
    #[arg(long)]
    pub landmarks: PathBuf,
    /// Output CSV `row,label,distance,margin`.
    #[arg(long)]
    pub out: PathBuf,
    /// Vocabulary file (default: the bundled one).
    #[arg(long)]
    pub vocabulary: Option<PathBuf>,
}

/// Runs `diversign classify`.
pub fn classify(a: ClassifyArgs) -> Result<()> {
    let vocab = load_vocab(&a.vocabulary)?;
    let r = load_refset(a.refset.as_deref(), &vocab)?;
    let samples = read_samples(&a.landmarks)?;
    let cls = r.classifier();
    let mut w = String::from("row,label,distance,margin\n");
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    for (i, s) in samples.iter().enumerate() {
        let p = cls.classify(&s.obs);
        let label = match p.outcome {
            Outcome::Class(c) => cls.classes[c as usize].as_str(),
            Outcome::Reject => REJECT,
            Outcome::None => NONE,
        };
        *counts.entry(label.to_string()).or_default() += 1;
        match p.decision {
            Some(d) => writeln!(w, "{i},{label},{:.6},{}", d.distance, d.margin)?,
            None => writeln!(w, "{i},{label},,")?,
        }
    }
    std::fs::write(&a.out, w).with_context(|| format!("writing {}", a.out.display()))?;
    let summary: Vec<String> = counts.iter().map(|(k, v)| format!("{k} {v}")).collect();
    eprintln!("classified {} rows → {} ({})", samples.len(), a.out.display(), summary.join(", "));
    Ok(())
}

/// `diversign refset` subcommands.
#[derive(Subcommand, Debug)]
pub enum RefsetCmd {
    /// Build and calibrate a reference set from labelled landmark files.
    Build(BuildArgs),
    /// Add labelled rows to a reference set (recalibrates).
    Add(AddArgs),
    /// Remove a class from a reference set (recalibrates).
    Remove(RemoveArgs),
    /// Merge reference sets into one (recalibrates).
    Merge(MergeArgs),
    /// Per-class counts, gates and k.
    Stats(StatsArgs),
    /// Counts, separability matrix, least separable pairs, Hold warning.
    Audit(StatsArgs),
    /// Held-out accuracy, unknown-shape acceptance, gate trade-off and sample efficiency.
    Evaluate(EvaluateArgs),
}

/// Shared selection and calibration flags.
#[derive(Args, Debug, Clone)]
pub struct SelectArgs {
    /// Rename labels while reading, `FROM=TO` (repeatable).
    #[arg(long = "map", value_name = "FROM=TO")]
    pub maps: Vec<String>,
    /// Also add every row mirrored left–right (the other hand); `A=B` swaps classes A and B
    /// under mirroring (e.g. `Left=Right`), other classes keep their label (repeatable).
    #[arg(long, value_name = "A=B")]
    pub mirror: Vec<String>,
    /// Add mirrored rows even without a swap pair.
    #[arg(long)]
    pub mirror_all: bool,
    /// Vocabulary file (default: the bundled one).
    #[arg(long)]
    pub vocabulary: Option<PathBuf>,
}

/// Arguments of `refset build`.
#[derive(Args, Debug)]
pub struct BuildArgs {
    /// Labelled landmark files (CSV or JSONL).
    #[arg(long = "from", required = true, num_args = 1..)]
    pub from: Vec<PathBuf>,
    /// Output reference set.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub calibration: CalibrationArgs,
    #[command(flatten)]
    pub select: SelectArgs,
}

/// Calibration flags shared by `build` and `evaluate`.
#[derive(Args, Debug, Clone)]
pub struct CalibrationArgs {
    /// Fixed k (default: cross-validated).
    #[arg(long)]
    pub k: Option<usize>,
    /// Gate quantile of the leave-one-out distances.
    #[arg(long, default_value_t = DEFAULT_QUANTILE)]
    pub quantile: f64,
    /// Leave-out unit of the gate calibration: `group` (tight; the set holds the diver's own
    /// references) or `session` (wide; for divers the set has never seen).
    #[arg(long, default_value = "group", value_parser = parse_by)]
    pub calibrate_by: CalibrateBy,
}

impl CalibrationArgs {
    /// The calibration these flags ask for.
    pub fn get(&self) -> Calibration {
        Calibration { k: self.k, quantile: self.quantile, by: self.calibrate_by }
    }
}

fn parse_by(s: &str) -> Result<CalibrateBy, String> {
    CalibrateBy::parse(s).ok_or_else(|| format!("{s:?}: expected group or session"))
}

/// Arguments of `refset add`.
#[derive(Args, Debug)]
pub struct AddArgs {
    /// The reference set to extend (rewritten in place unless --out).
    pub refset: PathBuf,
    /// Labelled landmark files (CSV or JSONL).
    #[arg(long = "from", required = true, num_args = 1..)]
    pub from: Vec<PathBuf>,
    /// Give every added row this label.
    #[arg(long)]
    pub label: Option<String>,
    /// Write here instead of in place.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub select: SelectArgs,
}

/// Arguments of `refset remove`.
#[derive(Args, Debug)]
pub struct RemoveArgs {
    /// The reference set (rewritten in place unless --out).
    pub refset: PathBuf,
    /// Class to remove.
    #[arg(long)]
    pub class: String,
    /// Write here instead of in place.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Arguments of `refset merge`.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Reference sets to merge.
    #[arg(required = true, num_args = 2..)]
    pub refsets: Vec<PathBuf>,
    /// Output reference set.
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `refset stats` / `refset audit`.
#[derive(Args, Debug)]
pub struct StatsArgs {
    /// The reference set (default: the bundled one).
    pub refset: Option<PathBuf>,
}

/// Arguments of `refset evaluate`.
#[derive(Args, Debug)]
pub struct EvaluateArgs {
    /// Reference files to build the classifier from (labelled landmarks).
    #[arg(long = "train", required = true, num_args = 1..)]
    pub train: Vec<PathBuf>,
    /// Test files (labelled landmarks); labels outside the vocabulary are unknown shapes.
    #[arg(long = "test", num_args = 1..)]
    pub test: Vec<PathBuf>,
    /// Instead of --test: N-fold cross-validation by group over the --train files (a group —
    /// a sequence, photo or person — is never split across folds).
    #[arg(long, default_value_t = 0)]
    pub cv: usize,
    /// Test labels to leave out (e.g. ambiguous `no_class`).
    #[arg(long)]
    pub ignore: Vec<String>,
    /// Gate quantiles to report the trade-off at (comma-separated).
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.5, 0.8, 0.9, 0.95, 0.99, 1.0])]
    pub quantiles: Vec<f64>,
    /// Samples per class for the sample-efficiency curve (comma-separated; empty to skip).
    #[arg(long, value_delimiter = ',')]
    pub sample_efficiency: Vec<usize>,
    /// Random draws per sample-efficiency point.
    #[arg(long, default_value_t = 10)]
    pub draws: usize,
    /// Seed of the draws.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub calibration: CalibrationArgs,
    /// Write scores.json here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub select: SelectArgs,
}

fn pairs(list: &[String], flag: &str) -> Result<Vec<(String, String)>> {
    list.iter()
        .map(|m| {
            m.split_once('=')
                .map(|(a, b)| (a.trim().to_string(), b.trim().to_string()))
                .filter(|(a, b)| !a.is_empty() && !b.is_empty())
                .with_context(|| format!("{flag} {m:?}: expected A=B"))
        })
        .collect()
}

/// Reads labelled samples, applies maps, and keeps rows usable as references of the vocabulary;
/// reports what was skipped.
fn read_references(
    files: &[PathBuf],
    sel: &SelectArgs,
    vocab: &Vocabulary,
    force_label: Option<&str>,
) -> Result<Vec<Sample>> {
    let maps = pairs(&sel.maps, "--map")?;
    let swaps = pairs(&sel.mirror, "--mirror")?;
    if let Some(l) = force_label {
        if vocab.id(l).is_none() {
            bail!("--label {l:?} is not a gesture of the vocabulary");
        }
    }
    let mut out = Vec::new();
    let mut skipped: BTreeMap<String, usize> = BTreeMap::new();
    for f in files {
        for mut s in read_samples(f)? {
            if let Some(l) = force_label {
                s.label = Some(l.to_string());
            }
            if let Some(l) = &s.label {
                if let Some((_, to)) = maps.iter().find(|(from, _)| from == l) {
                    s.label = Some(to.clone());
                }
            }
            let Some(label) = s.label.clone() else {
                *skipped.entry("(no label)".into()).or_default() += 1;
                continue;
            };
            let Some(id) = vocab.id(&label) else {
                *skipped.entry(format!("{label} (not in vocabulary)")).or_default() += 1;
                continue;
            };
            let need = vocab.get(id).hands as usize;
            if s.obs.hands.len() < need {
                *skipped.entry(format!("{label} (fewer than {need} hand(s))")).or_default() += 1;
                continue;
            }
            s.obs.hands.truncate(need);
            if s.group.is_empty() {
                s.group = s.origin.clone();
            }
            out.push(s);
        }
    }
    if !swaps.is_empty() || sel.mirror_all {
        let n = out.len();
        for i in 0..n {
            let mut m = out[i].clone();
            m.obs.hands = m.obs.hands.iter().map(|h| h.mirrored()).collect();
            let l = m.label.clone().unwrap_or_default();
            for (a, b) in &swaps {
                if &l == a {
                    m.label = Some(b.clone());
                } else if &l == b {
                    m.label = Some(a.clone());
                }
            }
            m.origin = format!("{} (mirrored)", m.origin);
            out.push(m);
        }
    }
    if !skipped.is_empty() {
        let s: Vec<String> = skipped.iter().map(|(k, v)| format!("{k}: {v}")).collect();
        eprintln!("skipped rows — {}", s.join("; "));
    }
    Ok(out)
}

fn hands_fn(vocab: &Vocabulary) -> impl Fn(&str) -> u8 + '_ {
    move |n: &str| vocab.id(n).map(|id| vocab.get(id).hands).unwrap_or(1)
}

fn save(r: &RefSet, path: &Path) -> Result<()> {
    // Write beside the target and rename, so an interrupted write never leaves half a file.
    let tmp = path.with_extension("csv.tmp");
    r.save(&tmp)?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "wrote {} ({} rows, {} classes, k = {})",
        path.display(),
        r.samples.len(),
        r.classes.len(),
        r.k
    );
    Ok(())
}

fn stats_text(r: &RefSet) -> String {
    let mut s = format!(
        "k = {}{}, gate quantile {}, calibrated by {}\n",
        r.k,
        if r.calibration.k.is_none() { " (cross-validated)" } else { "" },
        r.calibration.quantile,
        r.calibration.by.as_str()
    );
    s.push_str("| class | hands | rows | groups | gate |\n|---|---|---|---|---|\n");
    for c in &r.classes {
        let groups: std::collections::HashSet<&str> = r
            .samples
            .iter()
            .filter(|x| x.label.as_deref() == Some(&c.name))
            .map(|x| x.group.as_str())
            .collect();
        let _ = writeln!(s, "| {} | {} | {} | {} | {:.4} |", c.name, c.hands, c.n, groups.len(), c.gate);
    }
    s
}

/// The audit report text (also used by tests).
pub fn audit_text(r: &RefSet) -> String {
    let mut s = stats_text(r);
    let cls = r.classifier();
    let sep = separability(cls.single_table());
    let names: Vec<&str> = sep.classes.iter().map(|&c| cls.classes[c as usize].as_str()).collect();
    s.push_str("\nSeparability V_ij = (S_i + S_j) / D_ij over single-hand classes (larger = harder to separate):\n\n");
    let _ = writeln!(s, "| V | {} |", names.join(" | "));
    let _ = writeln!(s, "|---|{}", "---|".repeat(names.len()));
    for (i, n) in names.iter().enumerate() {
        let cells: Vec<String> = (0..names.len())
            .map(|j| if i == j { "–".into() } else { format!("{:.3}", sep.v[i][j]) })
            .collect();
        let _ = writeln!(s, "| {n} | {} |", cells.join(" | "));
    }
    let pairs = sep.pairs_by_difficulty();
    s.push_str("\nLeast separable pairs:\n");
    for (i, j, v) in pairs.iter().take(5) {
        let _ = writeln!(s, "  {} – {}: V = {:.3}", names[*i], names[*j], v);
    }
    let worst = (pairs.len() / 3).max(1);
    let holds: Vec<&str> = r.classes.iter().filter(|c| c.name == "Hold").map(|c| c.name.as_str()).collect();
    for h in holds {
        if pairs.iter().take(worst).any(|(i, j, _)| names[*i] == h || names[*j] == h) {
            let _ = writeln!(
                s,
                "\nWARNING: the authorisation gesture {h} is among the least separable classes (top {worst} of {} pairs): \
                 a false Hold reopens the command path. Add more varied {h} references or choose a more distinct hand shape.",
                pairs.len()
            );
        }
    }
    s
}

/// One train/test split of an evaluation.
struct Split {
    train: Vec<Sample>,
    test: Vec<Sample>,
    truth: Vec<String>,
}

fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// Test rows of `files`: labelled, not ignored, labels mapped.
fn read_tests(files: &[PathBuf], a: &EvaluateArgs) -> Result<Vec<(Sample, String)>> {
    let maps = pairs(&a.select.maps, "--map")?;
    let mut out = Vec::new();
    for f in files {
        for s in read_samples(f)? {
            let Some(l) = s.label.clone() else { continue };
            let l = maps.iter().find(|(from, _)| *from == l).map(|(_, t)| t.clone()).unwrap_or(l);
            if a.ignore.contains(&l) || s.obs.hands.is_empty() {
                // No hand found: a perception miss, not a recognition decision.
                continue;
            }
            let group = if s.group.is_empty() { s.origin.clone() } else { s.group.clone() };
            out.push((Sample { group, ..s }, l));
        }
    }
    Ok(out)
}

fn make_splits(a: &EvaluateArgs, vocab: &Vocabulary) -> Result<Vec<Split>> {
    let refs = read_references(&a.train, &a.select, vocab, None)?;
    if a.cv == 0 {
        if a.test.is_empty() {
            bail!("give --test FILES, or --cv N for a cross-validation by group over the --train files");
        }
        let (test, truth) = read_tests(&a.test, a)?.into_iter().unzip();
        return Ok(vec![Split { train: refs, test, truth }]);
    }
    if a.cv < 2 {
        bail!("--cv needs at least 2 folds");
    }
    let tests = read_tests(&a.train, a)?;
    let fold = |g: &str| (fnv1a(g) % a.cv as u64) as usize;
    Ok((0..a.cv)
        .map(|f| {
            let train = refs.iter().filter(|s| fold(&s.group) != f).cloned().collect();
            let (test, truth) = tests.iter().filter(|(s, _)| fold(&s.group) == f).cloned().unzip();
            Split { train, test, truth }
        })
        .collect())
}

/// Builds each split's reference set, classifies its test rows, and scores all predictions
/// together; returns the scores and the k of each split.
fn run_splits(
    splits: &[Split],
    vocab: &Vocabulary,
    cal: Calibration,
    gate_scale: f32,
) -> Result<(Scores, Vec<usize>)> {
    let (mut truth, mut pred, mut ks) = (Vec::new(), Vec::new(), Vec::new());
    let mut classes: Vec<String> = Vec::new();
    for sp in splits {
        let mut r = RefSet::build(sp.train.clone(), &hands_fn(vocab), cal)?;
        r.scale_gates(gate_scale);
        for c in &r.classes {
            if !classes.contains(&c.name) {
                classes.push(c.name.clone());
            }
        }
        ks.push(r.k);
        pred.extend(predict_names(r.classifier(), &sp.test));
        truth.extend(sp.truth.iter().cloned());
    }
    Ok((score(&classes, &truth, &pred), ks))
}

fn evaluate(a: EvaluateArgs) -> Result<()> {
    let vocab = load_vocab(&a.select.vocabulary)?;
    let splits = make_splits(&a, &vocab)?;
    let cal = a.calibration.get();
    let (sc, ks) = run_splits(&splits, &vocab, cal, 1.0)?;
    let mut out = String::new();
    let n_train: Vec<usize> = splits.iter().map(|s| s.train.len()).collect();
    let _ = writeln!(
        out,
        "{} split(s); reference rows {:?}; k {:?}; gate quantile {}",
        splits.len(),
        n_train,
        ks,
        cal.quantile
    );
    let _ = writeln!(
        out,
        "known gestures: {} test rows, accuracy {} (rejected {}, accuracy among accepted {}); unknown shapes: {} rows, accepted {}",
        sc.n_known,
        pct(sc.known_accuracy),
        pct(sc.known_rejected),
        pct(sc.accepted_accuracy),
        sc.n_unknown,
        pct(sc.unknown_accepted)
    );
    let _ = writeln!(
        out,
        "macro precision {}, recall {}, F1 {}",
        pct(sc.macro_precision),
        pct(sc.macro_recall),
        pct(sc.macro_f1)
    );
    out.push('\n');
    out.push_str(&sc.per_class_markdown());
    out.push('\n');
    out.push_str(&sc.confusion.to_markdown());
    let mut json =
        serde_json::json!({"main": &sc, "k": ks, "quantile": cal.quantile, "splits": splits.len()});
    out.push_str("\nGate trade-off:\n\n| gate | known accuracy | known rejected | unknown accepted |\n|---|---|---|---|\n");
    let mut trade = Vec::new();
    let mut row = |label: String, q: f64, scale: f32, out: &mut String| -> Result<()> {
        let (s, _) = run_splits(&splits, &vocab, Calibration { quantile: q, ..cal }, scale)?;
        let _ = writeln!(
            out,
            "| {label} | {} | {} | {} |",
            pct(s.known_accuracy),
            pct(s.known_rejected),
            pct(s.unknown_accepted)
        );
        trade.push(serde_json::json!({"quantile": q, "gate_scale": scale.is_finite().then_some(scale), "known_accuracy": s.known_accuracy, "known_rejected": s.known_rejected, "unknown_accepted": s.unknown_accepted}));
        Ok(())
    };
    for &q in &a.quantiles {
        row(format!("q = {q}"), q, 1.0, &mut out)?;
    }
    for scale in [1.25f32, 1.5, 2.0] {
        row(format!("q = 1, × {scale}"), 1.0, scale, &mut out)?;
    }
    row("no gate".into(), 1.0, f32::INFINITY, &mut out)?;
    json["gate_tradeoff"] = trade.into();
    if !a.sample_efficiency.is_empty() {
        out.push_str("\nSample efficiency (known accuracy; mean ± sd over draws):\n\n| per class | mean | sd | min | max |\n|---|---|---|---|---|\n");
        let mut rng = SplitMix64(a.seed);
        let mut curve = Vec::new();
        for &n in &a.sample_efficiency {
            let mut accs = Vec::new();
            for _ in 0..a.draws.max(1) {
                let sub: Vec<Split> = splits
                    .iter()
                    .map(|sp| Split {
                        train: draw_per_class(&sp.train, n, &mut rng),
                        test: sp.test.clone(),
                        truth: sp.truth.clone(),
                    })
                    .collect();
                match run_splits(&sub, &vocab, cal, 1.0) {
                    Ok((s, _)) => accs.push(s.known_accuracy.unwrap_or(0.0)),
                    Err(e) => eprintln!("sample efficiency n={n}: {e}"),
                }
            }
            let Some(sp) = spread(&accs) else { continue };
            let (m, sd, lo, hi) = (sp.mean, sp.sd, sp.min, sp.max);
            let _ = writeln!(
                out,
                "| {n} | {} | {:.2} pp | {} | {} |",
                pct(Some(m)),
                sd * 100.0,
                pct(Some(lo)),
                pct(Some(hi))
            );
            curve.push(
                serde_json::json!({"per_class": n, "mean": m, "sd": sd, "min": lo, "max": hi, "draws": accs}),
            );
        }
        json["sample_efficiency"] = curve.into();
    }
    print!("{out}");
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        std::fs::write(dir.join("scores.json"), serde_json::to_string_pretty(&json)? + "\n")?;
        std::fs::write(dir.join("report.md"), &out)?;
    }
    Ok(())
}

/// Runs a `diversign refset` subcommand.
pub fn run(cmd: RefsetCmd) -> Result<()> {
    match cmd {
        RefsetCmd::Build(a) => {
            let vocab = load_vocab(&a.select.vocabulary)?;
            let rows = read_references(&a.from, &a.select, &vocab, None)?;
            let r = RefSet::build(rows, &hands_fn(&vocab), a.calibration.get())?;
            save(&r, &a.out)?;
            print!("{}", stats_text(&r));
        }
        RefsetCmd::Add(a) => {
            let vocab = load_vocab(&a.select.vocabulary)?;
            let r = load_refset(Some(&a.refset), &vocab)?;
            let rows = read_references(&a.from, &a.select, &vocab, a.label.as_deref())?;
            let n = rows.len();
            let r = r.with_added(rows)?;
            save(&r, a.out.as_deref().unwrap_or(&a.refset))?;
            eprintln!("added {n} rows");
            print!("{}", stats_text(&r));
        }
        RefsetCmd::Remove(a) => {
            let r = RefSet::load(&a.refset)?.without_class(&a.class)?;
            save(&r, a.out.as_deref().unwrap_or(&a.refset))?;
            print!("{}", stats_text(&r));
        }
        RefsetCmd::Merge(a) => {
            let mut sets = a.refsets.iter().map(|p| RefSet::load(p).map_err(anyhow::Error::from));
            let first = sets.next().context("no reference sets")??;
            let mut rows = Vec::new();
            for s in sets {
                let s = s?;
                for c in &s.classes {
                    if let Some(f) = first.classes.iter().find(|f| f.name == c.name) {
                        if f.hands != c.hands {
                            bail!(
                                "class {} has hands={} in one set and {} in another",
                                c.name,
                                f.hands,
                                c.hands
                            );
                        }
                    }
                }
                rows.extend(s.samples);
            }
            let r = first.with_added(rows)?;
            save(&r, &a.out)?;
            print!("{}", stats_text(&r));
        }
        RefsetCmd::Stats(a) => {
            let r = RefSet::load(&a.refset.unwrap_or_else(default_refset_path))?;
            print!("{}", stats_text(&r));
        }
        RefsetCmd::Audit(a) => {
            let r = RefSet::load(&a.refset.unwrap_or_else(default_refset_path))?;
            print!("{}", audit_text(&r));
        }
        RefsetCmd::Evaluate(a) => evaluate(a)?,
    }
    std::io::stdout().flush()?;
    Ok(())
}
