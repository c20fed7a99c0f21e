//! Trial metrics (docs/design.md §4) from commands, trial annotations and the recognition frames.
//!
//! - A trial's window is closed, `[start, end]`; an inter-trial interval is open, `(end, next start)`,
//!   between consecutive trials of one session.
//! - MTR: trials with no command matching the intent in the window / trials.
//! - IFTR: intervals in which any task command (not `hold`, not `track_end`) was issued / intervals.
//! - Incorrect output: trials in which a task command other than the intent's was issued / trials.
//! - Per gesture: true-trigger rate over its trials; false-trigger rate of its command over trials of
//!   other intents.
//! - Response delay: from the **first correct recognition** (first frame in the window labelled with
//!   the intent) to the first matching command; also reported from the trial start.
//! - Tracking premature interruption: among Tracking trials whose `track` was issued and later ended
//!   by a Hold (a `hold` command after it in the session), those in which `track_end` came strictly
//!   before that `hold`.

use crate::{Frame, Trial};
use diversign_core::stats::median;
use diversign_core::{Command, CommandEvent, Label, Timestamp, Vocabulary};
use serde::Serialize;
use std::collections::BTreeMap;

/// One session's inputs to the metrics.
#[derive(Clone, Copy, Debug)]
pub struct SessionRun<'a> {
    /// The session name (for per-trial outcomes).
    pub session: &'a str,
    /// Recognition frames, in time order.
    pub frames: &'a [Frame],
    /// Commands issued, in time order.
    pub commands: &'a [CommandEvent],
    /// The session's trials, sorted by start.
    pub trials: &'a [Trial],
}

/// What happened in one trial.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct TrialOutcome {
    /// Session name.
    pub session: String,
    /// Window start, seconds.
    pub start: f64,
    /// Window end, seconds.
    pub end: f64,
    /// Intended gesture.
    pub intent: String,
    /// A matching command was issued in the window.
    pub triggered: bool,
    /// A task command other than the intent's was issued in the window.
    pub incorrect: bool,
    /// The first task command in the window, if any.
    pub first_task_command: Option<&'static str>,
    /// First correct recognition to first matching command, seconds.
    pub delay_s: Option<f64>,
    /// Trial start to first matching command, seconds.
    pub delay_from_start_s: Option<f64>,
}

/// Per-gesture trigger figures.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct GestureMetrics {
    /// Trials with this intent.
    pub n_trials: usize,
    /// Of those, triggered.
    pub n_triggered: usize,
    /// `n_triggered / n_trials`.
    pub true_trigger_rate: Option<f64>,
    /// Trials with another intent.
    pub n_other_trials: usize,
    /// Of those, trials in which this gesture's command was issued.
    pub n_false_triggered: usize,
    /// `n_false_triggered / n_other_trials`.
    pub false_trigger_rate: Option<f64>,
    /// Mean delay from first correct recognition to the command over triggered trials, seconds.
    pub mean_delay_s: Option<f64>,
}

/// Response-delay summary.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct DelayMetrics {
    /// How the delay is measured.
    pub definition: &'static str,
    /// Triggered trials with a delay.
    pub n: usize,
    /// Mean, seconds.
    pub mean_s: Option<f64>,
    /// Median, seconds.
    pub median_s: Option<f64>,
    /// Mean from the trial start, seconds.
    pub mean_from_trial_start_s: Option<f64>,
}

/// Tracking premature-interruption figures.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct TrackingMetrics {
    /// Tracking trials whose tracking was started and later ended by a Hold.
    pub n_trials_ended_by_hold: usize,
    /// Of those, trials where tracking stopped before that Hold.
    pub n_premature: usize,
    /// `n_premature / n_trials_ended_by_hold`.
    pub premature_interruption_rate: Option<f64>,
}

/// All trial metrics of one replay.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Metrics {
    /// Number of trials.
    pub n_trials: usize,
    /// Number of inter-trial intervals.
    pub n_intervals: usize,
    /// Missed trigger rate.
    pub mtr: Option<f64>,
    /// Inter-trial false trigger rate.
    pub iftr: Option<f64>,
    /// Incorrect-output rate.
    pub incorrect: Option<f64>,
    /// Missed trials.
    pub n_missed: usize,
    /// Intervals with a task command.
    pub n_false_intervals: usize,
    /// Trials with an incorrect task command.
    pub n_incorrect: usize,
    /// Per task gesture, by name.
    pub per_gesture: BTreeMap<String, GestureMetrics>,
    /// Response delay.
    pub response_delay: DelayMetrics,
    /// Tracking premature interruption.
    pub tracking: TrackingMetrics,
    /// Per-trial outcomes.
    pub trials: Vec<TrialOutcome>,
}

fn ratio(n: usize, d: usize) -> Option<f64> {
    (d > 0).then(|| n as f64 / d as f64)
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Commands with `lo <= t <= hi`.
fn in_closed(cmds: &[CommandEvent], lo: Timestamp, hi: Timestamp) -> &[CommandEvent] {
    let a = cmds.partition_point(|c| c.t < lo);
    let b = cmds.partition_point(|c| c.t <= hi);
    &cmds[a..b.max(a)]
}

/// Computes every trial metric over the sessions of one replay.
pub fn compute_metrics(vocab: &Vocabulary, runs: &[SessionRun<'_>]) -> Metrics {
    let mut outcomes = Vec::new();
    let (mut n_intervals, mut n_false_intervals) = (0, 0);
    let (mut n_track_ended, mut n_premature) = (0, 0);
    // Per trial: which commands appeared in its window.
    let mut issued_sets: Vec<(diversign_core::GestureId, Vec<Command>)> = Vec::new();
    for run in runs {
        for (k, trial) in run.trials.iter().enumerate() {
            let (outcome, tasks) = trial_outcome(vocab, run, trial);
            if vocab.command(trial.intent) == Command::Track && outcome.triggered {
                if let Some(premature) = tracking_ended_by_hold(run, trial) {
                    n_track_ended += 1;
                    n_premature += premature as usize;
                }
            }
            outcomes.push(outcome);
            issued_sets.push((trial.intent, tasks));
            if let Some(next) = run.trials.get(k + 1) {
                n_intervals += 1;
                let a = run.commands.partition_point(|c| c.t <= trial.end);
                if run.commands[a..].iter().take_while(|c| c.t < next.start).any(|c| c.command.is_task()) {
                    n_false_intervals += 1;
                }
            }
        }
    }
    let n_trials = outcomes.len();
    let n_missed = outcomes.iter().filter(|o| !o.triggered).count();
    let n_incorrect = outcomes.iter().filter(|o| o.incorrect).count();
    let per_gesture = per_gesture(vocab, &outcomes, &issued_sets);
    let mut delays: Vec<f64> = outcomes.iter().filter_map(|o| o.delay_s).collect();
    let from_start: Vec<f64> = outcomes.iter().filter_map(|o| o.delay_from_start_s).collect();
    Metrics {
        n_trials,
        n_intervals,
        mtr: ratio(n_missed, n_trials),
        iftr: ratio(n_false_intervals, n_intervals),
        incorrect: ratio(n_incorrect, n_trials),
        n_missed,
        n_false_intervals,
        n_incorrect,
        per_gesture,
        response_delay: DelayMetrics {
            definition: "first correct recognition in the trial window to the first matching command",
            n: delays.len(),
            mean_s: mean(&delays),
            median_s: median(&mut delays),
            mean_from_trial_start_s: mean(&from_start),
        },
        tracking: TrackingMetrics {
            n_trials_ended_by_hold: n_track_ended,
            n_premature,
            premature_interruption_rate: ratio(n_premature, n_track_ended),
        },
        trials: outcomes,
    }
}

/// One trial's outcome, and the task commands issued in its window.
fn trial_outcome(vocab: &Vocabulary, run: &SessionRun<'_>, trial: &Trial) -> (TrialOutcome, Vec<Command>) {
    let want = vocab.command(trial.intent);
    let window = in_closed(run.commands, trial.start, trial.end);
    let first_match = window.iter().find(|c| c.command == want);
    let tasks: Vec<Command> = window.iter().map(|c| c.command).filter(|c| c.is_task()).collect();
    let first_frame = {
        let a = run.frames.partition_point(|f| f.t < trial.start);
        run.frames[a..]
            .iter()
            .take_while(|f| f.t <= trial.end)
            .find(|f| f.label == Label::Gesture(trial.intent))
    };
    let delay = match (first_match, first_frame) {
        (Some(c), Some(f)) => Some((c.t.0 - f.t.0) as f64 / 1e6),
        _ => None,
    };
    let outcome = TrialOutcome {
        session: run.session.to_string(),
        start: trial.start.secs(),
        end: trial.end.secs(),
        intent: vocab.get(trial.intent).name.clone(),
        triggered: first_match.is_some(),
        incorrect: tasks.iter().any(|&c| c != want),
        first_task_command: tasks.first().map(|c| c.as_str()),
        delay_s: delay,
        delay_from_start_s: first_match.map(|c| (c.t.0 - trial.start.0) as f64 / 1e6),
    };
    (outcome, tasks)
}

/// A Tracking trial that was triggered: when a later Hold ended the tracking, whether a
/// TrackEnd came first (a premature interruption); None when no Hold followed.
fn tracking_ended_by_hold(run: &SessionRun<'_>, trial: &Trial) -> Option<bool> {
    let window = in_closed(run.commands, trial.start, trial.end);
    let track = window.iter().find(|c| c.command == Command::Track)?;
    let after = run.commands.partition_point(|c| c.t < track.t);
    let later = &run.commands[after..];
    let hold = later.iter().find(|c| c.command == Command::Hold)?;
    Some(later.iter().any(|c| c.command == Command::TrackEnd && c.t < hold.t))
}

/// True and false trigger rates and delays per task gesture.
fn per_gesture(
    vocab: &Vocabulary,
    outcomes: &[TrialOutcome],
    issued_sets: &[(diversign_core::GestureId, Vec<Command>)],
) -> BTreeMap<String, GestureMetrics> {
    let mut per_gesture = BTreeMap::new();
    for (g, _) in vocab.iter().filter(|(_, g)| g.command.is_task()) {
        let cmd = vocab.command(g);
        let mine: Vec<&TrialOutcome> =
            outcomes.iter().zip(issued_sets).filter(|(_, (i, _))| *i == g).map(|(o, _)| o).collect();
        let others: Vec<&Vec<Command>> =
            issued_sets.iter().filter(|(i, _)| vocab.command(*i) != cmd).map(|(_, c)| c).collect();
        let n_triggered = mine.iter().filter(|o| o.triggered).count();
        let n_false = others.iter().filter(|c| c.contains(&cmd)).count();
        let delays: Vec<f64> = mine.iter().filter_map(|o| o.delay_s).collect();
        per_gesture.insert(
            vocab.get(g).name.clone(),
            GestureMetrics {
                n_trials: mine.len(),
                n_triggered,
                true_trigger_rate: ratio(n_triggered, mine.len()),
                n_other_trials: others.len(),
                n_false_triggered: n_false,
                false_trigger_rate: ratio(n_false, others.len()),
                mean_delay_s: mean(&delays),
            },
        );
    }
    per_gesture
}

#[cfg(test)]
mod tests;
