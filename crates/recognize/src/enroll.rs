//! Enrollment's decisions: when a diver's hand is steady enough to start a capture, whether a
//! capture is accepted (and which of its frames become reference rows) or refused with a
//! [`Refusal`] that says why, and the `START END GESTURE` script a recorded clip is enrolled by.
//! `diversign enroll` prompts, shows and writes; what it decides comes from here.

use crate::{Observation, Outcome, RecognizeError, RefSet};
use diversign_core::Vocabulary;

/// The share of a capture's frames that must pass each check (hands seen, the right number of
/// hands, nearest the gesture captured).
pub const ACCEPT_FRACTION: f64 = 0.6;

/// Largest wrist motion between consecutive frames (per hand size) that still counts as steady.
pub const STEADY_MOTION: f32 = 0.15;

/// Why a capture was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum Refusal {
    /// The capture had no frames.
    NoFrames,
    /// Too many frames without a hand.
    NoHand {
        /// Frames without a hand.
        missing: usize,
        /// Frames in the capture.
        of: usize,
    },
    /// Too many frames with another number of hands than the gesture needs.
    HandCount {
        /// The gesture.
        gesture: String,
        /// Hands it is shown with.
        need: usize,
        /// Frames with another number.
        other: usize,
        /// Frames in the capture.
        of: usize,
    },
    /// A gesture the set knows: too many frames nearer another class.
    NearerOther {
        /// The gesture.
        gesture: String,
        /// The class they were nearer.
        other: String,
        /// Frames nearer it.
        count: usize,
        /// Frames with the right number of hands.
        of: usize,
        /// What the gesture looks like (the vocabulary's shape).
        shape: String,
    },
    /// A gesture new to the set: too many frames recognised as an existing class.
    KnownAs {
        /// The class they were recognised as.
        other: String,
        /// Frames recognised as it.
        count: usize,
        /// Frames with the right number of hands.
        of: usize,
    },
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::NoFrames => write!(f, "no frames in the capture"),
            Refusal::NoHand { missing, of } => write!(f, "no hand in {missing} of {of} frames"),
            Refusal::HandCount { gesture, need, other, of } => write!(
                f,
                "{gesture} is shown with {need} hand{}, but {other} of {of} frames had {}",
                if *need == 1 { "" } else { "s" },
                if *need == 1 { "none or two" } else { "fewer or more" }
            ),
            Refusal::NearerOther { gesture, other, count, of, shape } => {
                write!(f, "it is nearer {other} than {gesture} in {count} of {of} frames: show {gesture} again ({shape})")
            }
            Refusal::KnownAs { other, count, of } => write!(
                f,
                "the reference set recognises it as {other} in {count} of {of} frames: a new gesture must look different from the existing ones"
            ),
        }
    }
}

fn enough(k: usize, n: usize) -> bool {
    k as f64 >= ACCEPT_FRACTION * n as f64
}

/// Checks a capture of `gesture` (shown with `need` hands) against the base set: its usable
/// frames `(t, observation)`, or why it is refused. A gesture the set knows keeps only the frames
/// nearest to it (a capture that caught the end of another gesture loses those frames); one it
/// does not know must not be recognised as another.
pub fn check_capture(
    vocab: &Vocabulary,
    gesture: &str,
    need: usize,
    frames: &[(f64, &Observation)],
    base: &RefSet,
) -> Result<Vec<(f64, Observation)>, Refusal> {
    let n = frames.len();
    if n == 0 {
        return Err(Refusal::NoFrames);
    }
    let with_hands = frames.iter().filter(|(_, o)| !o.hands.is_empty()).count();
    if !enough(with_hands, n) {
        return Err(Refusal::NoHand { missing: n - with_hands, of: n });
    }
    let good: Vec<&(f64, &Observation)> = frames.iter().filter(|(_, o)| o.hands.len() == need).collect();
    if !enough(good.len(), n) {
        return Err(Refusal::HandCount { gesture: gesture.to_string(), need, other: n - good.len(), of: n });
    }
    let cls = base.classifier();
    let own = base.class_index(gesture);
    let mut votes = vec![0usize; cls.classes.len()];
    let mut kept = Vec::new();
    for (t, obs) in &good {
        let p = cls.classify(obs);
        let nearest = p.decision.map(|d| d.class as usize);
        let keep = match own {
            Some(o) => nearest == Some(o),
            None => !matches!(p.outcome, Outcome::Class(_)),
        };
        if keep {
            kept.push((*t, (*obs).clone()));
        } else if let Some(c) = nearest {
            votes[c] += 1;
        }
    }
    let m = good.len();
    if enough(kept.len(), m) {
        return Ok(kept);
    }
    let (b, count) =
        votes.iter().enumerate().max_by_key(|(_, v)| **v).map(|(i, v)| (i, *v)).unwrap_or((0, 0));
    let other = cls.classes.get(b).cloned().unwrap_or_default();
    Err(match own {
        Some(_) => Refusal::NearerOther {
            gesture: gesture.to_string(),
            other,
            count,
            of: m,
            shape: vocab.id(gesture).map(|id| vocab.get(id).shape.clone()).unwrap_or_default(),
        },
        None => Refusal::KnownAs { other, count, of: m },
    })
}

/// The largest motion of a wrist between two frames, over the hand's size (image-normalised).
pub fn motion(a: &Observation, b: &Observation) -> f32 {
    a.hands
        .iter()
        .zip(&b.hands)
        .map(|(x, y)| {
            let bx = x.bbox_px(a.width, a.height);
            let size = ((bx[2] - bx[0]).max(bx[3] - bx[1])).max(1.0);
            let dx = (x.points[0][0] - y.points[0][0]) * a.width as f32;
            let dy = (x.points[0][1] - y.points[0][1]) * a.height as f32;
            (dx * dx + dy * dy).sqrt() / size
        })
        .fold(0.0, f32::max)
}

/// Whether the diver holds `need` hands steady, frame after frame.
#[derive(Clone, Debug, Default)]
pub struct Steadiness {
    since: Option<f64>,
    prev: Option<Observation>,
}

impl Steadiness {
    /// Takes in the frame at `t`; returns for how many seconds `need` hands have been steady
    /// (`None`: not steady now).
    pub fn push(&mut self, t: f64, obs: &Observation, need: usize) -> Option<f64> {
        let ok = obs.hands.len() == need
            && self.prev.as_ref().is_none_or(|p| p.hands.len() == need && motion(p, obs) < STEADY_MOTION);
        self.since = if ok { Some(self.since.unwrap_or(t)) } else { None };
        self.prev = Some(obs.clone());
        self.since.map(|s| t - s)
    }
}

/// A script line: capture `gesture` from `start` to `end` seconds.
#[derive(Clone, Debug, PartialEq)]
pub struct ScriptLine {
    /// Seconds on the source's clock.
    pub start: f64,
    /// Seconds on the source's clock.
    pub end: f64,
    /// The gesture captured.
    pub gesture: String,
    /// 1-based line in the script.
    pub line: usize,
}

/// An enrollment script: `START END GESTURE` lines in time order, not overlapping; `#` comments.
pub fn parse_script(text: &str, file: &str, vocab: &Vocabulary) -> Result<Vec<ScriptLine>, RecognizeError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut out: Vec<ScriptLine> = Vec::new();
    let err = |line: usize, msg: String| RecognizeError::line(file, line, msg);
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let l = raw.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = l.split_whitespace().collect();
        let [start, end, gesture] = f.as_slice() else {
            return Err(err(line, "expected `START END GESTURE` (seconds, seconds, a gesture name)".into()));
        };
        let num = |v: &str, what: &str| {
            v.parse::<f64>().ok().filter(|x| x.is_finite() && *x >= 0.0 && *x < 1e7).ok_or_else(|| {
                err(line, format!("{what} {} is not a time in seconds", diversign_core::text::quoted(v)))
            })
        };
        let (start, end) = (num(start, "START")?, num(end, "END")?);
        if end <= start {
            return Err(err(line, format!("END {end} must come after START {start}")));
        }
        if vocab.id(gesture).is_none() {
            return Err(err(
                line,
                format!("{} is not a gesture of the vocabulary", diversign_core::text::quoted(gesture)),
            ));
        }
        if let Some(p) = out.last() {
            if start < p.end {
                return Err(err(
                    line,
                    format!(
                        "this range starts before the one on line {} ends (ranges in time order, not overlapping)",
                        p.line
                    ),
                ));
            }
        }
        out.push(ScriptLine { start, end, gesture: gesture.to_string(), line });
    }
    if out.is_empty() {
        return Err(RecognizeError::Invalid(format!("{file}: no `START END GESTURE` lines")));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Hand;

    #[test]
    fn script_lines_are_checked() {
        let v = Vocabulary::default_set();
        let s = parse_script("# comment\n0 1.5 Hold\n2 3 Surfacing\n", "s.txt", &v)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.len(), 2);
        assert_eq!(s[1], ScriptLine { start: 2.0, end: 3.0, gesture: "Surfacing".into(), line: 3 });
        for (text, needle) in [
            ("0 1 Swim\n", "s.txt:1: \"Swim\" is not a gesture"),
            ("1 0 Hold\n", "s.txt:1: END 0 must come after START 1"),
            ("0 2 Hold\n1 3 Diving\n", "s.txt:2: this range starts before"),
            ("0 x Hold\n", "s.txt:1: END \"x\" is not a time"),
            ("0 1\n", "s.txt:1: expected `START END GESTURE`"),
            ("\n# nothing\n", "s.txt: no `START END GESTURE` lines"),
        ] {
            let e = parse_script(text, "s.txt", &v).err().map(|e| e.to_string()).unwrap_or_default();
            assert!(e.starts_with(needle), "{text:?}: {e}");
        }
    }

    fn hand_at(x: f32, y: f32) -> Observation {
        let mut points = [[0.0f32; 3]; 21];
        for (k, p) in points.iter_mut().enumerate() {
            *p = [x + 0.01 * (k % 5) as f32, y + 0.01 * (k / 5) as f32, 0.0];
        }
        Observation { width: 640, height: 480, hands: vec![Hand { points }] }
    }

    #[test]
    fn a_hand_is_steady_until_it_moves_or_a_second_one_comes() {
        let mut s = Steadiness::default();
        assert_eq!(s.push(0.0, &hand_at(0.5, 0.5), 1), Some(0.0));
        assert_eq!(s.push(0.1, &hand_at(0.5005, 0.5), 1), Some(0.1));
        assert_eq!(s.push(0.2, &hand_at(0.6, 0.5), 1), None, "a jump of about twice the hand's size");
        assert_eq!(s.push(0.3, &hand_at(0.6, 0.5), 1), Some(0.0), "steady again from here");
        let mut two = hand_at(0.6, 0.5);
        two.hands.push(two.hands[0]);
        assert_eq!(s.push(0.4, &two, 1), None, "two hands for a one-hand gesture");
    }

    #[test]
    fn captures_without_enough_hands_are_refused_with_why() {
        let v = Vocabulary::default_set();
        let set = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/refset/default.csv");
        let base = RefSet::load(&set).unwrap_or_else(|e| panic!("{e}"));
        let empty = Observation { width: 640, height: 480, hands: vec![] };
        let hand = hand_at(0.5, 0.5);
        let frames: Vec<(f64, &Observation)> =
            (0..10).map(|k| (k as f64 / 10.0, if k < 5 { &empty } else { &hand })).collect();
        assert_eq!(check_capture(&v, "Hold", 1, &frames, &base), Err(Refusal::NoHand { missing: 5, of: 10 }));
        assert_eq!(
            check_capture(&v, "Hold", 1, &frames, &base).err().map(|r| r.to_string()).as_deref(),
            Some("no hand in 5 of 10 frames")
        );
        let frames: Vec<(f64, &Observation)> = (0..10).map(|k| (k as f64 / 10.0, &hand)).collect();
        let r = check_capture(&v, "SurfacingTop", 2, &frames, &base);
        assert_eq!(
            r.err().map(|r| r.to_string()).as_deref(),
            Some("SurfacingTop is shown with 2 hands, but 10 of 10 frames had fewer or more")
        );
        assert_eq!(check_capture(&v, "Hold", 1, &[], &base), Err(Refusal::NoFrames));
    }
}
