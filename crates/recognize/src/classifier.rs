//! The KNN classifier with a per-class, two-part rejection gate, and its calibration.
//!
//! - Vote: the k nearest references vote; most votes wins; a tie goes to the tied class with the
//!   nearest single reference. The vote margin is winner votes − runner-up votes.
//! - Gate: the prediction is measured against the nearest reference *of the winning class*, once
//!   over the feature's shape block (finger curls, thumb out) and once over its pose block
//!   (directions, palm normal). It is accepted when both distances are within the class's gates:
//!   `gate_ratio = max(d_shape / g_shape, d_pose / g_pose) ≤ 1`, else the output is `REJECT`. Two
//!   gates, because a class's genuine variation and an impostor's difference lie in different
//!   blocks: thumbs-up of different people differ in pose; a fist differs from a thumbs-up in
//!   shape only.
//! - Calibration: for every reference of class c, its nearest same-class reference from another
//!   *session* (person, recording) when c has several sessions, else from another *group* (video
//!   sequence, photo), else any other reference: near-duplicate frames of one clip must not vouch
//!   for each other, and the gate should reflect how far a new diver's genuine gesture lies from
//!   other people's. Each gate of c is the `q`-quantile of those neighbours' block distances. A
//!   class seen in one session only cannot measure that spread; with `--calibrate-by session` it
//!   borrows the median gates of the classes that were (never tighter than its own).
//! - k: chosen by leave-one-group-out accuracy over the reference set among 1, 3, 5, 7, 9, 11
//!   (smallest best), unless fixed.
//! - Editing: references outvoted by their k = 3 nearest neighbours from other groups can be
//!   dropped before calibration (Wilson editing), so mislabelled or transitional frames neither
//!   vote nor widen a gate.

use crate::calibration::CalibrateBy;
use crate::features::{
    centred, hand_feature, is_pair_shape_dim, is_shape_dim, pair_feature, palm_size, wrist_px, HAND_DIM,
    PAIR_DIM,
};
use crate::knn::{Neighbours, Table, K_MAX};
use crate::landmarks::{Hand, Observation};
use crate::quality::Poor;
use diversign_core::stats::quantile_f32 as quantile;

/// Candidate values of k for the cross-validated choice.
pub const K_CANDIDATES: [usize; 6] = [1, 3, 5, 7, 9, 11];
/// Neighbours consulted by the editing step.
pub const EDIT_K: usize = 3;

/// A class's two gates (Euclidean feature distance over each block).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gate {
    /// Gate over the shape block.
    pub shape: f32,
    /// Gate over the pose block.
    pub pose: f32,
}

impl Gate {
    /// `max(shape / gate.shape, pose / gate.pose)`: ≤ 1 inside the gate.
    pub fn ratio(&self, shape: f32, pose: f32) -> f32 {
        let r = |d: f32, g: f32| {
            if g > 0.0 {
                d / g
            } else if d == 0.0 {
                0.0
            } else {
                f32::INFINITY
            }
        };
        r(shape, self.shape).max(r(pose, self.pose))
    }
}

/// Where a class's gate distances were measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GateUnit {
    /// Against references of other sessions.
    Session,
    /// Against references of other groups (the class has one session).
    Group,
    /// Against any other reference (the class has one group).
    Row,
}

impl GateUnit {
    /// The name used in files and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            GateUnit::Session => "session",
            GateUnit::Group => "group",
            GateUnit::Row => "row",
        }
    }

    /// Parses a name written by [`GateUnit::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "session" => Some(GateUnit::Session),
            "group" => Some(GateUnit::Group),
            "row" => Some(GateUnit::Row),
            _ => None,
        }
    }
}

/// A calibrated gate with where it came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibratedGate {
    /// The gates.
    pub gate: Gate,
    /// Unit of the leave-out.
    pub unit: GateUnit,
    /// Whether the gate was widened to the median of the session-calibrated classes.
    pub borrowed: bool,
    /// Median of the calibration distances (shape, pose): how tight the class is.
    pub median: (f32, f32),
}

/// One classification decision within one table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    /// Winning class index.
    pub class: u16,
    /// Distance to the nearest reference of the winning class (whole feature).
    pub distance: f32,
    /// Winner votes minus runner-up votes.
    pub margin: u32,
    /// Whether the gate accepted it.
    pub accepted: bool,
    /// `max(d_shape / g_shape, d_pose / g_pose)` (≤ 1 when accepted).
    pub gate_ratio: f32,
}

impl Decision {
    /// The distance at which this decision would sit exactly on its class's gate
    /// (`distance / gate_ratio`): accepted ⟺ `distance ≤ gate`.
    pub fn gate(&self) -> f32 {
        if self.gate_ratio > 0.0 {
            self.distance / self.gate_ratio
        } else {
            f32::INFINITY
        }
    }
}

/// What a frame was recognised as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// A class (index into the classifier's class list).
    Class(u16),
    /// A hand was seen, but no class was confident.
    Reject,
    /// No hand.
    None,
}

/// The classifier's output for one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    /// The outcome.
    pub outcome: Outcome,
    /// The decision behind it (absent for `None`).
    pub decision: Option<Decision>,
    /// Indices of the hands used (one, or two for a two-hand gesture).
    pub hands: [Option<usize>; 2],
    /// Box of the hands used, pixels `[x0, y0, x1, y1]`.
    pub bbox: Option<[f32; 4]>,
    /// Why the hand used was judged too poor to classify (then the outcome is `REJECT`).
    pub poor: Option<Poor>,
}

/// A KNN classifier over single-hand and two-hand reference tables.
#[derive(Clone, Debug)]
pub struct Classifier {
    /// Class names.
    pub classes: Vec<String>,
    /// Hands per class (1 or 2).
    pub class_hands: Vec<u8>,
    /// Gates per class.
    pub gates: Vec<Gate>,
    /// k.
    pub k: usize,
    /// Per class: for a two-hand class composed of one-hand classes, their indices.
    pub parts: Vec<Option<[u16; 2]>>,
    single: Table,
    pair: Table,
}

/// Two hands can be one diver's pair when their wrists are at least this many palm sizes apart
/// (closer, one of the detections is spurious: a hand found twice, 0.16–0.29 on the recorded
/// scuba doubles, or a second box on part of one hand, 1.15–1.32 in the Pixabay clip)…
pub const PAIR_MIN_OFFSET: f32 = 2.0;
/// …and at most this many (two arms' reach at the hands' scale; the recorded pairs: 3.1–4.8).
pub const PAIR_MAX_OFFSET: f32 = 10.0;
/// The larger palm at most this many times the smaller (perspective of one diver's two hands;
/// the recorded pairs: up to 2.04; a buddy farther away looks smaller).
pub const PAIR_MAX_SCALE: f32 = 3.0;

/// Whether two hands are placed as one diver's pair (see [`PAIR_MIN_OFFSET`]).
pub fn plausible_pair(a: &Hand, b: &Hand, width: u32, height: u32) -> bool {
    let (pa, pb) = (palm_size(&centred(a, width, height)), palm_size(&centred(b, width, height)));
    if !(pa > 1e-3 && pb > 1e-3 && pa.is_finite() && pb.is_finite()) {
        return false;
    }
    let (wa, wb) = (wrist_px(a, width, height), wrist_px(b, width, height));
    let offset = ((wa[0] - wb[0]).powi(2) + (wa[1] - wb[1]).powi(2)).sqrt() / ((pa + pb) / 2.0);
    (PAIR_MIN_OFFSET..=PAIR_MAX_OFFSET).contains(&offset) && pa.max(pb) / pa.min(pb) <= PAIR_MAX_SCALE
}

/// Shape and pose distances between `q` and row `row` of `t` (`pair`: a two-hand table).
pub fn block_distances(t: &Table, row: usize, q: &[f32], pair: bool) -> (f32, f32) {
    let (mut s, mut p) = (0f32, 0f32);
    for (d, (a, b)) in t.row(row).iter().zip(q).enumerate() {
        let x = (a - b) * (a - b);
        let shape = if pair { is_pair_shape_dim(d) } else { is_shape_dim(d) };
        if shape {
            s += x;
        } else {
            p += x;
        }
    }
    (s.sqrt(), p.sqrt())
}

/// Per-reference leave-out statistics from which k and the gates are calibrated.
#[derive(Clone, Debug)]
pub struct LogoStats {
    /// Per row: the nearest same-class row from another unit (see [`LogoStats::unit`]).
    pub same_class_nn: Vec<Option<u32>>,
    /// Per class index: the unit its rows were compared across (`None`: the class has one row).
    pub unit: Vec<Option<GateUnit>>,
    /// Per row: the K_MAX nearest rows from other groups.
    pub neighbours: Vec<Neighbours>,
}

/// Computes leave-out statistics for a table; `groups[i]` and `sessions[i]` are row i's group and
/// session ids; `by` chooses whether classes with several sessions are compared across sessions.
pub fn logo_stats(
    t: &Table,
    groups: &[u32],
    sessions: &[u32],
    by: CalibrateBy,
    n_classes: usize,
) -> LogoStats {
    let n = t.len();
    let mut dists = vec![0f32; n];
    let mut same = Vec::with_capacity(n);
    let mut neigh = Vec::with_capacity(n);
    // Per class: first session / group seen, and whether another one appears.
    let mut first: Vec<Option<(u32, u32, usize)>> = vec![None; n_classes];
    let (mut multi_session, mut multi_group) = (vec![false; n_classes], vec![false; n_classes]);
    for i in 0..n {
        let c = t.class(i) as usize;
        match first[c] {
            None => first[c] = Some((sessions[i], groups[i], 1)),
            Some((s, g, k)) => {
                multi_session[c] |= s != sessions[i];
                multi_group[c] |= g != groups[i];
                first[c] = Some((s, g, k + 1));
            }
        }
    }
    let unit: Vec<Option<GateUnit>> = (0..n_classes)
        .map(|c| match first[c] {
            None | Some((_, _, 1)) => None,
            _ if by == CalibrateBy::Session && multi_session[c] => Some(GateUnit::Session),
            _ if multi_group[c] => Some(GateUnit::Group),
            _ => Some(GateUnit::Row),
        })
        .collect();
    for i in 0..n {
        t.distances(t.row(i), &mut dists);
        let c = t.class(i);
        let mut best = (f32::INFINITY, None);
        for (j, &d) in dists.iter().enumerate() {
            if j == i || t.class(j) != c || d >= best.0 {
                continue;
            }
            let excluded = match unit[c as usize] {
                Some(GateUnit::Session) => sessions[j] == sessions[i],
                Some(GateUnit::Group) => groups[j] == groups[i],
                _ => false,
            };
            if !excluded {
                best = (d, Some(j as u32));
            }
        }
        same.push(best.1);
        neigh.push(Table::nearest_from(&dists, K_MAX, |j| j == i || groups[j] == groups[i]));
    }
    LogoStats { same_class_nn: same, unit, neighbours: neigh }
}

/// Rows to keep after Wilson editing: a row whose [`EDIT_K`] nearest rows from other groups
/// vote for another class is dropped (rows with no such neighbours are kept).
pub fn edit_keep(t: &Table, groups: &[u32], n_classes: usize) -> Vec<bool> {
    let n = t.len();
    let mut dists = vec![0f32; n];
    let mut counts = Vec::new();
    (0..n)
        .map(|i| {
            t.distances(t.row(i), &mut dists);
            let nb = Table::nearest_from(&dists, EDIT_K, |j| groups[j] == groups[i]);
            match vote(t, &nb, EDIT_K, n_classes, &mut counts) {
                Some((c, _, _, _)) => c == t.class(i),
                None => true,
            }
        })
        .collect()
}

/// The vote among the first `k` neighbours: `(class, margin, nearest distance² of the class,
/// that nearest row)`.
fn vote(
    t: &Table,
    n: &Neighbours,
    k: usize,
    n_classes: usize,
    counts: &mut Vec<u32>,
) -> Option<(u16, u32, f32, u32)> {
    counts.clear();
    counts.resize(n_classes, 0);
    // Neighbours come nearest first, so a class's first neighbour is its nearest.
    let mut nearest: [Option<(f32, u32)>; K_MAX] = [None; K_MAX];
    let mut order: [u16; K_MAX] = [0; K_MAX];
    let mut seen = 0usize;
    for (row, d2) in n.iter().take(k) {
        let c = t.class(row as usize);
        if counts[c as usize] == 0 {
            order[seen] = c;
            nearest[seen] = Some((d2, row));
            seen += 1;
        }
        counts[c as usize] += 1;
    }
    // Candidates in order of their nearest neighbour: the first with the most votes wins, which
    // breaks ties towards the nearest reference.
    let mut best: Option<usize> = None;
    for s in 0..seen {
        let c = order[s] as usize;
        if best.is_none_or(|b| counts[c] > counts[order[b] as usize]) {
            best = Some(s);
        }
    }
    let b = best?;
    let bc = order[b] as usize;
    let runner = (0..seen).filter(|&s| s != b).map(|s| counts[order[s] as usize]).max().unwrap_or(0);
    let (d2, row) = nearest[b]?;
    Some((bc as u16, counts[bc] - runner, d2, row))
}

/// Reference rows as feature tables, with each row's group, session and origin.
#[derive(Clone, Debug, Default)]
pub struct Tables {
    /// Single-hand rows.
    pub single: Table,
    /// Two-hand rows.
    pub pair: Table,
    /// Per single-hand row: (group, session, sample index, variant).
    pub single_rows: Vec<RowInfo>,
    /// Per two-hand row: (group, session, sample index, variant).
    pub pair_rows: Vec<RowInfo>,
}

/// Where a table row came from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RowInfo {
    /// Group id.
    pub group: u32,
    /// Session id.
    pub session: u32,
    /// Index of the recorded reference row.
    pub sample: u32,
    /// Variant of that row (see [`crate::augment`]).
    pub variant: u8,
}

impl Tables {
    /// Empty tables.
    pub fn new() -> Self {
        Tables { single: Table::new(HAND_DIM), pair: Table::new(PAIR_DIM), ..Default::default() }
    }

    /// Group ids of the single-hand rows.
    pub fn groups(&self, pair: bool) -> Vec<u32> {
        self.rows(pair).iter().map(|r| r.group).collect()
    }

    /// Session ids of the single-hand (or two-hand) rows.
    pub fn sessions(&self, pair: bool) -> Vec<u32> {
        self.rows(pair).iter().map(|r| r.session).collect()
    }

    /// Row infos of one table.
    pub fn rows(&self, pair: bool) -> &[RowInfo] {
        if pair {
            &self.pair_rows
        } else {
            &self.single_rows
        }
    }

    /// The table itself.
    pub fn table(&self, pair: bool) -> &Table {
        if pair {
            &self.pair
        } else {
            &self.single
        }
    }

    /// Appends a single-hand row.
    pub fn push_single(&mut self, f: &[f32; HAND_DIM], class: u16, info: RowInfo) {
        self.single.push(f, class);
        self.single_rows.push(info);
    }

    /// Appends a two-hand row.
    pub fn push_pair(&mut self, f: &[f32; PAIR_DIM], class: u16, info: RowInfo) {
        self.pair.push(f, class);
        self.pair_rows.push(info);
    }

    /// The tables with only the rows where `keep_single` / `keep_pair` are true.
    pub fn filtered(&self, keep_single: &[bool], keep_pair: &[bool]) -> Tables {
        let mut t = Tables::new();
        for (i, info) in self.single_rows.iter().enumerate() {
            if keep_single[i] {
                t.single.push(self.single.row(i), self.single.class(i));
                t.single_rows.push(*info);
            }
        }
        for (i, info) in self.pair_rows.iter().enumerate() {
            if keep_pair[i] {
                t.pair.push(self.pair.row(i), self.pair.class(i));
                t.pair_rows.push(*info);
            }
        }
        t
    }
}

/// Rows to keep after condensation: within each (class, group), in order, a row closer than
/// `eps` to a row already kept is dropped.
pub fn condense_keep(t: &Table, rows: &[RowInfo], eps: f32) -> Vec<bool> {
    let n = t.len();
    if eps <= 0.0 {
        return vec![true; n];
    }
    let mut keep = vec![false; n];
    let mut by: std::collections::HashMap<(u16, u32), Vec<usize>> = std::collections::HashMap::new();
    let eps2 = eps * eps;
    for i in 0..n {
        let kept = by.entry((t.class(i), rows[i].group)).or_default();
        let r = t.row(i);
        let near =
            kept.iter().any(|&j| t.row(j).iter().zip(r).map(|(a, b)| (a - b) * (a - b)).sum::<f32>() < eps2);
        if !near {
            kept.push(i);
            keep[i] = true;
        }
    }
    keep
}

/// Chooses k by leave-one-group-out accuracy (ties: the smaller k).
pub fn choose_k(t: &Table, stats: &LogoStats, n_classes: usize) -> usize {
    let mut counts = Vec::new();
    let mut best = (1usize, -1i64);
    for &k in &K_CANDIDATES {
        let correct = (0..t.len())
            .filter(|&i| {
                vote(t, &stats.neighbours[i], k, n_classes, &mut counts).is_some_and(|v| v.0 == t.class(i))
            })
            .count() as i64;
        if correct > best.1 {
            best = (k, correct);
        }
    }
    best.0
}

/// Gates per class from the leave-out neighbours: the `q`-quantile of the shape and of the pose
/// distances. With `borrow`, a class not calibrated across sessions takes, per block, the larger
/// of its own gate and the median gate of the classes that were.
pub fn calibrate_gates(
    t: &Table,
    stats: &LogoStats,
    pair: bool,
    n_classes: usize,
    q: f64,
    borrow: bool,
    out: &mut [Option<CalibratedGate>],
) {
    let mut shape: Vec<Vec<f32>> = vec![Vec::new(); n_classes];
    let mut pose: Vec<Vec<f32>> = vec![Vec::new(); n_classes];
    for (i, j) in stats.same_class_nn.iter().enumerate() {
        if let Some(j) = j {
            let (s, p) = block_distances(t, *j as usize, t.row(i), pair);
            shape[t.class(i) as usize].push(s);
            pose[t.class(i) as usize].push(p);
        }
    }
    let mut computed: Vec<(usize, CalibratedGate)> = Vec::new();
    for c in 0..n_classes {
        let Some(unit) = stats.unit[c] else { continue };
        let (Some(ms), Some(mp)) = (quantile(&mut shape[c], 0.5), quantile(&mut pose[c], 0.5)) else {
            continue;
        };
        let (Some(gs), Some(gp)) = (quantile(&mut shape[c], q), quantile(&mut pose[c], q)) else { continue };
        computed.push((
            c,
            CalibratedGate { gate: Gate { shape: gs, pose: gp }, unit, borrowed: false, median: (ms, mp) },
        ));
    }
    if borrow {
        let mut s: Vec<f32> =
            computed.iter().filter(|(_, g)| g.unit == GateUnit::Session).map(|(_, g)| g.gate.shape).collect();
        let mut p: Vec<f32> =
            computed.iter().filter(|(_, g)| g.unit == GateUnit::Session).map(|(_, g)| g.gate.pose).collect();
        if let (Some(ms), Some(mp)) = (quantile(&mut s, 0.5), quantile(&mut p, 0.5)) {
            for (_, g) in computed.iter_mut().filter(|(_, g)| g.unit != GateUnit::Session) {
                if g.gate.shape < ms || g.gate.pose < mp {
                    g.gate = Gate { shape: g.gate.shape.max(ms), pose: g.gate.pose.max(mp) };
                    g.borrowed = true;
                }
            }
        }
    }
    for (c, g) in computed {
        out[c] = Some(g);
    }
}

impl Classifier {
    /// A classifier from feature tables, classes and their gates.
    pub fn new(
        classes: Vec<String>,
        class_hands: Vec<u8>,
        gates: Vec<Gate>,
        k: usize,
        tables: Tables,
    ) -> Self {
        let parts = vec![None; classes.len()];
        Classifier {
            classes,
            class_hands,
            gates,
            k: k.clamp(1, K_MAX),
            parts,
            single: tables.single,
            pair: tables.pair,
        }
    }

    /// The same classifier recognising two-hand class `c` also as its two parts `parts[c]`
    /// accepted one on each hand (entries past the class count are ignored).
    pub fn with_parts(mut self, parts: &[Option<[u16; 2]>]) -> Self {
        self.set_parts(parts);
        self
    }

    /// Sets the parts of each class in place (see [`Classifier::with_parts`]).
    pub fn set_parts(&mut self, parts: &[Option<[u16; 2]>]) {
        let n = self.classes.len() as u16;
        for (dst, src) in self.parts.iter_mut().zip(parts) {
            *dst = src.filter(|p| p.iter().all(|&i| i < n));
        }
    }

    /// Number of single-hand and two-hand references.
    pub fn sizes(&self) -> (usize, usize) {
        (self.single.len(), self.pair.len())
    }

    /// The single-hand table.
    pub fn single_table(&self) -> &Table {
        &self.single
    }

    /// The two-hand table.
    pub fn pair_table(&self) -> &Table {
        &self.pair
    }

    fn decide(
        &self,
        pair: bool,
        q: &[f32],
        scratch: &mut Vec<f32>,
        counts: &mut Vec<u32>,
    ) -> Option<Decision> {
        let t = if pair { &self.pair } else { &self.single };
        if t.is_empty() {
            return None;
        }
        let n = t.nearest(q, self.k, scratch);
        let (class, margin, d2, row) = vote(t, &n, self.k, self.classes.len(), counts)?;
        let (ds, dp) = block_distances(t, row as usize, q, pair);
        let gate_ratio = self.gates[class as usize].ratio(ds, dp);
        Some(Decision { class, distance: d2.sqrt(), margin, accepted: gate_ratio <= 1.0, gate_ratio })
    }

    /// Classifies one single-hand feature.
    pub fn classify_feature(&self, f: &[f32; HAND_DIM]) -> Option<Decision> {
        self.decide(false, f, &mut Vec::new(), &mut Vec::new())
    }

    /// Classifies one two-hand feature.
    pub fn classify_pair_feature(&self, f: &[f32; PAIR_DIM]) -> Option<Decision> {
        self.decide(true, f, &mut Vec::new(), &mut Vec::new())
    }

    /// Classifies a frame.
    ///
    /// With two or more hands and two-hand references, the two largest hands are first tried as a
    /// two-hand gesture; if that is not accepted, each of the two largest hands is classified
    /// alone. When both are accepted as the two parts of a two-hand class and are placed as one
    /// diver's pair ([`plausible_pair`]), the frame is that class (its decision: the worse hand's
    /// distance and gate ratio, the smaller margin). Otherwise the accepted hand with the smallest
    /// `gate_ratio` wins. Nothing accepted: `REJECT` (with the best candidate's decision); no
    /// hand: `NONE`.
    pub fn classify(&self, obs: &Observation) -> Prediction {
        self.classify_with(obs, &[])
    }

    /// [`Classifier::classify`] with the landmark-quality gate's verdict per hand (`poor[i]` for
    /// `obs.hands[i]`; missing entries are good): a poor hand is never accepted, alone or in a
    /// pair, and when the frame comes out `REJECT` on a poor hand the prediction says why.
    pub fn classify_with(&self, obs: &Observation, poor: &[Option<Poor>]) -> Prediction {
        let poor_of = |i: usize| poor.get(i).copied().flatten();
        let mut scratch = Vec::new();
        let mut counts = Vec::new();
        let none = Prediction {
            outcome: Outcome::None,
            decision: None,
            hands: [None, None],
            bbox: None,
            poor: None,
        };
        if obs.hands.is_empty() {
            return none;
        }
        let (w, h) = (obs.width, obs.height);
        let mut order: Vec<usize> = (0..obs.hands.len()).collect();
        order.sort_by(|&a, &b| obs.hands[b].area_px(w, h).total_cmp(&obs.hands[a].area_px(w, h)));
        order.truncate(2);
        let union = |idx: &[usize]| {
            let mut b = [f32::INFINITY, f32::INFINITY, f32::NEG_INFINITY, f32::NEG_INFINITY];
            for &i in idx {
                let x = obs.hands[i].bbox_px(w, h);
                b = [b[0].min(x[0]), b[1].min(x[1]), b[2].max(x[2]), b[3].max(x[3])];
            }
            b
        };
        if order.len() == 2
            && !self.pair.is_empty()
            && poor_of(order[0]).is_none()
            && poor_of(order[1]).is_none()
        {
            if let Ok(f) = pair_feature(&obs.hands[order[0]], &obs.hands[order[1]], w, h) {
                if let Some(d) = self.decide(true, &f, &mut scratch, &mut counts) {
                    if d.accepted {
                        return Prediction {
                            outcome: Outcome::Class(d.class),
                            decision: Some(d),
                            hands: [Some(order[0]), Some(order[1])],
                            bbox: Some(union(&order)),
                            poor: None,
                        };
                    }
                }
            }
        }
        let mut best: Option<(Decision, usize)> = None;
        // The accepted single-hand decisions (at most the two largest hands).
        let (mut accepted, mut n_accepted) = ([None::<(Decision, usize)>; 2], 0);
        for &i in &order {
            let Ok(f) = hand_feature(&obs.hands[i], w, h) else { continue };
            if let Some(mut d) = self.decide(false, &f, &mut scratch, &mut counts) {
                d.accepted &= poor_of(i).is_none();
                if d.accepted {
                    accepted[n_accepted] = Some((d, i));
                    n_accepted += 1;
                }
                let better = match &best {
                    None => true,
                    Some((b, _)) => {
                        (d.accepted && !b.accepted)
                            || (d.accepted == b.accepted && d.gate_ratio < b.gate_ratio)
                    }
                };
                if better {
                    best = Some((d, i));
                }
            }
        }
        if let [Some((a, i)), Some((b, j))] = &accepted {
            let composed = self.parts.iter().position(|p| {
                p.is_some_and(|[x, y]| (x, y) == (a.class, b.class) || (y, x) == (a.class, b.class))
            });
            if let Some(c) = composed {
                if plausible_pair(&obs.hands[*i], &obs.hands[*j], w, h) {
                    let d = Decision {
                        class: c as u16,
                        distance: a.distance.max(b.distance),
                        margin: a.margin.min(b.margin),
                        accepted: true,
                        gate_ratio: a.gate_ratio.max(b.gate_ratio),
                    };
                    return Prediction {
                        outcome: Outcome::Class(d.class),
                        decision: Some(d),
                        hands: [Some(order[0]), Some(order[1])],
                        bbox: Some(union(&order)),
                        poor: None,
                    };
                }
            }
        }
        match best {
            Some((d, i)) => Prediction {
                outcome: if d.accepted { Outcome::Class(d.class) } else { Outcome::Reject },
                decision: Some(d),
                hands: [Some(i), None],
                bbox: Some(union(&[i])),
                poor: if d.accepted { None } else { poor_of(i) },
            },
            None => Prediction {
                outcome: Outcome::Reject,
                decision: None,
                hands: [Some(order[0]), None],
                bbox: Some(union(&order[..1])),
                poor: poor_of(order[0]),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vote_breaks_ties_by_distance() {
        let mut t = Table::new(8);
        t.push(&[1.0; 8], 0);
        t.push(&[0.9; 8], 1);
        t.push(&[5.0; 8], 0);
        t.push(&[5.1; 8], 1);
        let n = t.nearest(&[0.0; 8], 4, &mut Vec::new());
        let (c, margin, _, row) = vote(&t, &n, 4, 2, &mut Vec::new()).unwrap();
        assert_eq!((c, margin, row), (1, 0, 1), "2–2 tie goes to the class with the nearest reference");
        let (c, margin, _, row) = vote(&t, &n, 3, 2, &mut Vec::new()).unwrap();
        assert_eq!((c, margin, row), (0, 1, 0), "2–1 majority");
    }

    #[test]
    fn gate_ratio_is_the_worse_block() {
        let g = Gate { shape: 0.5, pose: 2.0 };
        assert_eq!(g.ratio(0.25, 1.0), 0.5);
        assert_eq!(g.ratio(0.25, 3.0), 1.5);
        assert_eq!(Gate { shape: 0.0, pose: 1.0 }.ratio(0.0, 0.5), 0.5);
        assert!(Gate { shape: 0.0, pose: 1.0 }.ratio(0.1, 0.5).is_infinite());
    }

    #[test]
    fn editing_drops_a_mislabelled_row() {
        // Class 0 near the origin in three groups, class 1 far away; one class-1 row sits among
        // the class-0 rows.
        let mut t = Table::new(8);
        let mut groups = Vec::new();
        for (i, x) in [0.0f32, 0.1, 0.2, 0.05].iter().enumerate() {
            t.push(&[*x; 8], 0);
            groups.push(i as u32);
        }
        for (i, x) in [5.0f32, 5.1, 5.2].iter().enumerate() {
            t.push(&[*x; 8], 1);
            groups.push(10 + i as u32);
        }
        t.push(&[0.12; 8], 1);
        groups.push(20);
        let keep = edit_keep(&t, &groups, 2);
        assert_eq!(keep, [true, true, true, true, true, true, true, false]);
    }

    #[test]
    fn condensing_keeps_distinct_rows_per_group() {
        let mut t = Table::new(8);
        let info = |g| RowInfo { group: g, ..RowInfo::default() };
        let rows = [info(0), info(0), info(0), info(1)];
        t.push(&[0.0; 8], 0);
        t.push(&[0.01; 8], 0);
        t.push(&[1.0; 8], 0);
        t.push(&[0.01; 8], 0);
        assert_eq!(condense_keep(&t, &rows, 0.1), [true, false, true, true]);
        assert_eq!(condense_keep(&t, &rows, 0.0), [true; 4]);
    }
}
