//! The KNN classifier with a per-class, distance-based rejection gate, and its calibration.
//!
//! - Vote: the k nearest references vote; most votes wins; a tie goes to the tied class with the
//!   nearest single reference. The vote margin is winner votes − runner-up votes.
//! - Gate: the prediction's distance is the distance to the nearest reference *of the winning
//!   class*. It is accepted when that distance is ≤ the class's gate, else the output is `REJECT`.
//! - Calibration: for every reference of class c, its nearest same-class reference from another
//!   *session* (person / recording) when c has references from several sessions, else from another
//!   *group* (video sequence, photo), else any other reference: near-duplicate frames of one
//!   sequence must not vouch for each other, and the gate should reflect how far a new diver's
//!   genuine gesture lies from the references of other people. The gate of c is the `q`-quantile of
//!   those distances: a new genuine sample of c is then accepted with probability ≈ q if the reference
//!   set represents it, while a shape that is not in the vocabulary, lying farther from every
//!   class than class-mates lie from each other, is refused. q trades known-gesture recall against
//!   unknown-shape acceptance; the README reports the measured trade-off.
//! - k: chosen by leave-one-group-out accuracy over the reference set among 1, 3, 5, 7, 9, 11
//!   (smallest best), unless fixed.

use crate::features::{hand_feature, pair_feature, HAND_DIM, PAIR_DIM};
use crate::knn::{Neighbours, Table, K_MAX};
use crate::landmarks::{Hand, Observation};
use crate::RecognizeError;

/// Candidate values of k for the cross-validated choice.
pub const K_CANDIDATES: [usize; 6] = [1, 3, 5, 7, 9, 11];

/// One classification decision within one table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    /// Winning class index.
    pub class: u16,
    /// Distance to the nearest reference of the winning class.
    pub distance: f32,
    /// Winner votes minus runner-up votes.
    pub margin: u32,
    /// Whether the gate accepted it.
    pub accepted: bool,
    /// `distance / gate` (≤ 1 when accepted).
    pub gate_ratio: f32,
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
}

/// A KNN classifier over single-hand and two-hand reference tables.
#[derive(Clone, Debug)]
pub struct Classifier {
    /// Class names.
    pub classes: Vec<String>,
    /// Hands per class (1 or 2).
    pub class_hands: Vec<u8>,
    /// Gate per class (Euclidean feature distance).
    pub gates: Vec<f32>,
    /// k.
    pub k: usize,
    single: Table,
    pair: Table,
}

/// Per-reference leave-one-group-out statistics from which k and the gates are calibrated.
#[derive(Clone, Debug)]
pub struct LogoStats {
    /// Per row: nearest same-class distance from another group (`None` if the class has no other
    /// row to compare with).
    pub same_class_nn: Vec<Option<f32>>,
    /// Per row: the K_MAX nearest rows from other groups.
    pub neighbours: Vec<Neighbours>,
}

/// Computes leave-one-out statistics for a table; `groups[i]` and `sessions[i]` are row i's
/// group and session ids.
pub fn logo_stats(t: &Table, groups: &[u32], sessions: &[u32]) -> LogoStats {
    let n = t.len();
    let mut dists = vec![0f32; n];
    let mut same = Vec::with_capacity(n);
    let mut neigh = Vec::with_capacity(n);
    // Per class: does it span several sessions / several groups?
    let mut span = std::collections::HashMap::<u16, (u32, bool, u32, bool)>::new();
    for i in 0..n {
        let e = span.entry(t.class(i)).or_insert((sessions[i], false, groups[i], false));
        e.1 |= e.0 != sessions[i];
        e.3 |= e.2 != groups[i];
    }
    for i in 0..n {
        t.distances(t.row(i), &mut dists);
        let c = t.class(i);
        let (_, by_session, _, by_group) = span.get(&c).copied().unwrap_or((0, false, 0, false));
        let mut best = f32::INFINITY;
        for j in 0..n {
            let excluded = if by_session {
                sessions[j] == sessions[i]
            } else if by_group {
                groups[j] == groups[i]
            } else {
                j == i
            };
            if j == i || t.class(j) != c || excluded {
                continue;
            }
            best = best.min(dists[j]);
        }
        same.push(best.is_finite().then(|| best.sqrt()));
        neigh.push(Table::nearest_from(&dists, K_MAX, |j| j == i || groups[j] == groups[i]));
    }
    LogoStats { same_class_nn: same, neighbours: neigh }
}

/// The vote among the first `k` neighbours: `(class, margin, nearest distance² of the class)`.
fn vote(
    t: &Table,
    n: &Neighbours,
    k: usize,
    n_classes: usize,
    counts: &mut Vec<u32>,
) -> Option<(u16, u32, f32)> {
    counts.clear();
    counts.resize(n_classes, 0);
    let mut nearest = [f32::INFINITY; 64];
    let mut near_big: Vec<f32> = Vec::new();
    if n_classes > 64 {
        near_big.resize(n_classes, f32::INFINITY);
    }
    for (row, d2) in n.iter().take(k) {
        let c = t.class(row as usize) as usize;
        counts[c] += 1;
        let slot = if n_classes > 64 { &mut near_big[c] } else { &mut nearest[c] };
        *slot = slot.min(d2);
    }
    let near = |c: usize| if n_classes > 64 { near_big[c] } else { nearest[c] };
    let mut best: Option<usize> = None;
    for c in 0..n_classes {
        if counts[c] == 0 {
            continue;
        }
        best = match best {
            None => Some(c),
            Some(b) if counts[c] > counts[b] || (counts[c] == counts[b] && near(c) < near(b)) => Some(c),
            keep => keep,
        };
    }
    let b = best?;
    let runner = (0..n_classes).filter(|&c| c != b).map(|c| counts[c]).max().unwrap_or(0);
    Some((b as u16, counts[b] - runner, near(b)))
}

/// The `q`-quantile (linear interpolation between order statistics) of `v`.
pub fn quantile(v: &mut [f32], q: f64) -> Option<f32> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f32::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    let frac = (pos - lo as f64) as f32;
    Some(v[lo] + (v[hi] - v[lo]) * frac)
}

/// Reference rows as feature tables.
#[derive(Clone, Debug, Default)]
pub struct Tables {
    /// Single-hand rows.
    pub single: Table,
    /// Group id per single-hand row.
    pub single_groups: Vec<u32>,
    /// Session id per single-hand row.
    pub single_sessions: Vec<u32>,
    /// Two-hand rows.
    pub pair: Table,
    /// Group id per two-hand row.
    pub pair_groups: Vec<u32>,
    /// Session id per two-hand row.
    pub pair_sessions: Vec<u32>,
}

impl Tables {
    /// Empty tables.
    pub fn new() -> Self {
        Tables { single: Table::new(HAND_DIM), pair: Table::new(PAIR_DIM), ..Default::default() }
    }

    /// Adds one reference: a single hand, or two hands for a two-hand class.
    #[allow(clippy::too_many_arguments)]
    pub fn add(
        &mut self,
        hands: &[Hand],
        width: u32,
        height: u32,
        class: u16,
        two: bool,
        group: u32,
        session: u32,
    ) -> Result<(), RecognizeError> {
        if two {
            let [a, b, ..] = hands else {
                return Err(RecognizeError::Invalid("two-hand class row with fewer than two hands".into()));
            };
            self.pair.push(&pair_feature(a, b, width, height)?, class);
            self.pair_groups.push(group);
            self.pair_sessions.push(session);
        } else {
            let h =
                hands.first().ok_or_else(|| RecognizeError::Invalid("reference row with no hand".into()))?;
            self.single.push(&hand_feature(h, width, height)?, class);
            self.single_groups.push(group);
            self.single_sessions.push(session);
        }
        Ok(())
    }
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

/// Gate per class: the `q`-quantile of the leave-one-group-out same-class distances.
pub fn gates_from(t: &Table, stats: &LogoStats, n_classes: usize, q: f64, gates: &mut [Option<f32>]) {
    let mut per: Vec<Vec<f32>> = vec![Vec::new(); n_classes];
    for (i, d) in stats.same_class_nn.iter().enumerate() {
        if let Some(d) = d {
            per[t.class(i) as usize].push(*d);
        }
    }
    for (c, v) in per.iter_mut().enumerate() {
        if let Some(g) = quantile(v, q) {
            gates[c] = Some(g);
        }
    }
}

impl Classifier {
    /// A classifier from feature tables, classes and their gates.
    pub fn new(
        classes: Vec<String>,
        class_hands: Vec<u8>,
        gates: Vec<f32>,
        k: usize,
        tables: Tables,
    ) -> Self {
        Classifier {
            classes,
            class_hands,
            gates,
            k: k.clamp(1, K_MAX),
            single: tables.single,
            pair: tables.pair,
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
        t: &Table,
        q: &[f32],
        scratch: &mut Vec<f32>,
        counts: &mut Vec<u32>,
    ) -> Option<Decision> {
        if t.is_empty() {
            return None;
        }
        let n = t.nearest(q, self.k, scratch);
        let (class, margin, d2) = vote(t, &n, self.k, self.classes.len(), counts)?;
        let distance = d2.sqrt();
        let gate = self.gates[class as usize];
        let gate_ratio = if gate > 0.0 {
            distance / gate
        } else if distance == 0.0 {
            0.0
        } else {
            f32::INFINITY
        };
        Some(Decision { class, distance, margin, accepted: distance <= gate, gate_ratio })
    }

    /// Classifies one single-hand feature.
    pub fn classify_feature(&self, f: &[f32; HAND_DIM]) -> Option<Decision> {
        self.decide(&self.single, f, &mut Vec::new(), &mut Vec::new())
    }

    /// Classifies one two-hand feature.
    pub fn classify_pair_feature(&self, f: &[f32; PAIR_DIM]) -> Option<Decision> {
        self.decide(&self.pair, f, &mut Vec::new(), &mut Vec::new())
    }

    /// Classifies a frame.
    ///
    /// With two or more hands and two-hand references, the two largest hands are first tried as a
    /// two-hand gesture; if that is not accepted, each of the two largest hands is classified alone
    /// and the accepted one with the smallest `distance / gate` wins. Nothing accepted: `REJECT`
    /// (with the best candidate's decision); no hand: `NONE`.
    pub fn classify(&self, obs: &Observation) -> Prediction {
        let mut scratch = Vec::new();
        let mut counts = Vec::new();
        let none = Prediction { outcome: Outcome::None, decision: None, hands: [None, None], bbox: None };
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
        if order.len() == 2 && !self.pair.is_empty() {
            if let Ok(f) = pair_feature(&obs.hands[order[0]], &obs.hands[order[1]], w, h) {
                if let Some(d) = self.decide(&self.pair, &f, &mut scratch, &mut counts) {
                    if d.accepted {
                        return Prediction {
                            outcome: Outcome::Class(d.class),
                            decision: Some(d),
                            hands: [Some(order[0]), Some(order[1])],
                            bbox: Some(union(&order)),
                        };
                    }
                }
            }
        }
        let mut best: Option<(Decision, usize)> = None;
        for &i in &order {
            let Ok(f) = hand_feature(&obs.hands[i], w, h) else { continue };
            if let Some(d) = self.decide(&self.single, &f, &mut scratch, &mut counts) {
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
        match best {
            Some((d, i)) => Prediction {
                outcome: if d.accepted { Outcome::Class(d.class) } else { Outcome::Reject },
                decision: Some(d),
                hands: [Some(i), None],
                bbox: Some(union(&[i])),
            },
            None => Prediction {
                outcome: Outcome::Reject,
                decision: None,
                hands: [Some(order[0]), None],
                bbox: Some(union(&order[..1])),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_interpolates() {
        let mut v = vec![4.0, 1.0, 3.0, 2.0];
        assert_eq!(quantile(&mut v, 0.0), Some(1.0));
        assert_eq!(quantile(&mut v, 1.0), Some(4.0));
        assert_eq!(quantile(&mut v, 0.5), Some(2.5));
        assert_eq!(quantile(&mut [], 0.5), None);
    }

    #[test]
    fn vote_breaks_ties_by_distance() {
        let mut t = Table::new(8);
        t.push(&[1.0; 8], 0);
        t.push(&[0.9; 8], 1);
        t.push(&[5.0; 8], 0);
        t.push(&[5.1; 8], 1);
        let n = t.nearest(&[0.0; 8], 4, &mut Vec::new());
        let (c, margin, _) = vote(&t, &n, 4, 2, &mut Vec::new()).unwrap();
        assert_eq!((c, margin), (1, 0), "2–2 tie goes to the class with the nearest reference");
        let (c, margin, _) = vote(&t, &n, 3, 2, &mut Vec::new()).unwrap();
        assert_eq!((c, margin), (0, 1), "2–1 majority");
    }
}
