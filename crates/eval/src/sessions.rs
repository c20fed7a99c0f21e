//! Evaluation sessions assembled from real landmark clips.
//!
//! A clip is one recorded sequence (rows of one `group`, in file order). A session strings clips
//! into Hold–task interactions the way a diver performs them — idle (nothing, or a distracting
//! hand shape), a Hold clip, a short gap, a task clip — with a seeded generator, classifies every
//! real frame with the given recognizer, and writes the recognition log and trial annotations that
//! `diversign replay` and `diversign sweep` read. Nothing about the labels is invented: every frame's
//! label is the recognizer's output on real landmarks; the plan only decides which clips follow
//! which, and the trial windows follow from it.

use crate::scoring::SplitMix64;
use diversign_core::{NONE, REJECT};
use diversign_recognize::{Classifier, Outcome, Sample};
use diversign_wire::SessionLine;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// One recorded sequence.
#[derive(Clone, Debug)]
pub struct Clip {
    /// The group (sequence id).
    pub group: String,
    /// Its label (a gesture, or another hand shape).
    pub label: String,
    /// Its frames in order.
    pub frames: Vec<Sample>,
}

/// Groups samples into clips (rows of one group, in order of appearance).
pub fn clips_from(samples: Vec<Sample>) -> Vec<Clip> {
    let mut order: Vec<String> = Vec::new();
    let mut by: BTreeMap<String, Clip> = BTreeMap::new();
    for s in samples {
        let label = s.label.clone().unwrap_or_default();
        let e = by.entry(s.group.clone()).or_insert_with(|| {
            order.push(s.group.clone());
            Clip { group: s.group.clone(), label, frames: Vec::new() }
        });
        e.frames.push(s);
    }
    order.into_iter().filter_map(|g| by.remove(&g)).collect()
}

/// How sessions are laid out.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Session names (one session each).
    pub sessions: Vec<String>,
    /// Trials per session.
    pub trials: usize,
    /// Seconds per frame of the clips.
    pub frame_period: f64,
    /// Task gestures, taken in turn.
    pub intents: Vec<String>,
    /// The authorisation gesture's label.
    pub hold: String,
    /// Labels of distracting hand shapes shown while idle.
    pub distractors: Vec<String>,
    /// Seed of the generator.
    pub seed: u64,
    /// Simulate the tracker's re-detection cadence: with fewer hands tracked than are in view,
    /// an extra hand is found only on every n-th frame (1 = every frame, MediaPipe's behaviour).
    pub redetect_every: u32,
    /// Labels whose recognition requests detection on the next frame (the trigger of
    /// `HandTracker::request_detection`, e.g. a single thumbs-up that may become two).
    pub detect_on: Vec<String>,
}

/// The simulated perception state behind [`Plan::redetect_every`].
struct Cadence {
    tracked: usize,
    since: u32,
    requested: bool,
}

impl Cadence {
    /// How many of the `visible` hands perception reports this frame.
    fn step(&mut self, visible: usize, every: u32) -> usize {
        let due = self.tracked == 0 || self.requested || self.since + 1 >= every.max(1);
        if visible > self.tracked && due {
            self.tracked = visible.min(2);
            self.since = 0;
            self.requested = false;
        } else {
            self.since = self.since.saturating_add(1);
            self.tracked = self.tracked.min(visible);
        }
        self.tracked.min(visible)
    }
}

/// The assembled log (JSONL text) and trials (CSV text), and a per-session summary.
pub struct Assembled {
    /// Recognition log.
    pub log: String,
    /// Trial annotations.
    pub trials: String,
    /// Frames per session.
    pub frames: Vec<(String, usize)>,
}

fn pick<'a>(clips: &'a [&'a Clip], rng: &mut SplitMix64) -> Option<&'a Clip> {
    (!clips.is_empty()).then(|| clips[rng.below(clips.len())])
}

/// Builds the sessions. Errors name a label with no clip.
pub fn assemble(clips: &[Clip], plan: &Plan, cls: &Classifier) -> Result<Assembled, String> {
    let of =
        |l: &str| -> Vec<&Clip> { clips.iter().filter(|c| c.label == l && !c.frames.is_empty()).collect() };
    let holds = of(&plan.hold);
    if holds.is_empty() {
        return Err(format!("no clip labelled {:?}", plan.hold));
    }
    let intents: Vec<(String, Vec<&Clip>)> = plan.intents.iter().map(|i| (i.clone(), of(i))).collect();
    if let Some((i, _)) = intents.iter().find(|(_, c)| c.is_empty()) {
        return Err(format!("no clip labelled {i:?}"));
    }
    let distractors: Vec<&Clip> = plan.distractors.iter().flat_map(|d| of(d)).collect();
    let mut rng = SplitMix64(plan.seed);
    let (mut log, mut trials) = (String::new(), String::from("session,start,end,intent\n"));
    let mut frames = Vec::new();
    for session in &plan.sessions {
        let mut k: u64 = 0;
        let mut n_frames = 0;
        let mut cadence = Cadence { tracked: 0, since: 0, requested: false };
        let mut emit =
            |s: Option<(usize, &Sample)>, truth: &str, clip: &str, k: &mut u64, log: &mut String| {
                let t = *k as f64 * plan.frame_period;
                *k += 1;
                let mut line = SessionLine {
                    t: (t * 1e6).round() / 1e6,
                    session,
                    label: NONE,
                    distance: None,
                    margin: None,
                    candidate: None,
                    gate_ratio: None,
                    hands: None,
                    clip_frame: None,
                    truth,
                    clip,
                };
                let visible = s.map_or(0, |(_, s)| s.obs.hands.len());
                let seen = cadence.step(visible, plan.redetect_every);
                if let Some((idx, s)) = s.filter(|_| seen > 0) {
                    let mut obs = s.obs.clone();
                    obs.hands.truncate(seen);
                    let p = cls.classify(&obs);
                    line.label = match p.outcome {
                        Outcome::Class(c) => cls.classes[c as usize].as_str(),
                        Outcome::Reject => REJECT,
                        Outcome::None => NONE,
                    };
                    if plan.detect_on.iter().any(|d| d == line.label) {
                        cadence.requested = true;
                    }
                    if let Some(d) = p.decision {
                        line.distance = Some((d.distance as f64 * 1e4).round() / 1e4);
                        line.margin = Some(d.margin);
                        line.candidate = Some(cls.classes[d.class as usize].as_str());
                        line.gate_ratio = Some((d.gate_ratio as f64 * 1e4).round() / 1e4);
                    }
                    line.hands = Some(seen);
                    line.clip_frame = Some(idx);
                }
                let _ = writeln!(log, "{}", serde_json::to_string(&line).unwrap_or_default());
            };
        let seconds = |rng: &mut SplitMix64, lo: f64, hi: f64| -> usize {
            let f = lo + (hi - lo) * (rng.next_u64() % 1000) as f64 / 1000.0;
            (f / plan.frame_period).round().max(1.0) as usize
        };
        for i in 0..plan.trials {
            // Idle: nothing in view, or a distracting hand shape.
            let idle = seconds(&mut rng, 1.0, 2.0);
            match (rng.below(2), pick(&distractors, &mut rng)) {
                (0, Some(c)) => {
                    for (j, s) in c.frames.iter().enumerate().cycle().take(idle) {
                        emit(Some((j, s)), &c.label, &c.group, &mut k, &mut log);
                    }
                }
                _ => {
                    for _ in 0..idle {
                        emit(None, NONE, "", &mut k, &mut log);
                    }
                }
            }
            let start = k as f64 * plan.frame_period;
            let hold = pick(&holds, &mut rng).ok_or("no hold clip")?;
            for (j, s) in hold.frames.iter().enumerate().take(seconds(&mut rng, 1.0, 2.0)) {
                emit(Some((j, s)), &hold.label, &hold.group, &mut k, &mut log);
            }
            for _ in 0..rng.below(4) {
                emit(None, NONE, "", &mut k, &mut log);
            }
            let (intent, pool) = &intents[i % intents.len()];
            let task = pick(pool, &mut rng).ok_or("no task clip")?;
            let len = seconds(&mut rng, 1.5, 2.5).min(task.frames.len());
            for (j, s) in task.frames.iter().enumerate().take(len) {
                emit(Some((j, s)), &task.label, &task.group, &mut k, &mut log);
            }
            let end = k as f64 * plan.frame_period + 0.5;
            let _ = writeln!(trials, "{session},{start:.3},{end:.3},{intent}");
            for _ in 0..(0.6 / plan.frame_period).ceil() as usize {
                emit(None, NONE, "", &mut k, &mut log);
            }
        }
        n_frames += k as usize;
        frames.push((session.clone(), n_frames));
    }
    Ok(Assembled { log, trials, frames })
}

/// Checks session names for trials.csv, which has no quoting and trims its fields: each
/// non-empty, without quotes or line breaks, without spaces at its ends, and given once.
pub fn check_names(names: &[String]) -> Result<(), String> {
    use diversign_core::text::quoted;
    for (i, s) in names.iter().enumerate() {
        if s.trim().is_empty() {
            return Err(format!("--sessions: session {} has an empty name", i + 1));
        }
        if let Some(c) = s.chars().find(|c| matches!(c, '"' | '\n' | '\r')) {
            let what = if c == '"' { "a quote" } else { "a line break" };
            return Err(format!(
                "--sessions: {} contains {what}, which trials.csv cannot hold: choose another name",
                quoted(s)
            ));
        }
        if s.trim() != s {
            return Err(format!(
                "--sessions: {} starts or ends with a space, which trials.csv would lose: choose another name",
                quoted(s)
            ));
        }
        if names[..i].contains(s) {
            return Err(format!(
                "--sessions: {} is given twice (each session needs its own name)",
                quoted(s)
            ));
        }
    }
    Ok(())
}
