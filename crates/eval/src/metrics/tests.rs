//! Metrics against hand-computed answers.

use super::*;

fn ts(s: f64) -> Timestamp {
    Timestamp::from_secs(s).unwrap()
}

fn cmds(list: &[(f64, Command)]) -> Vec<CommandEvent> {
    list.iter().map(|&(t, command)| CommandEvent { t: ts(t), command }).collect()
}

fn trial(v: &Vocabulary, session: &str, start: f64, end: f64, intent: &str) -> Trial {
    Trial { session: session.into(), start: ts(start), end: ts(end), intent: v.id(intent).unwrap(), line: 0 }
}

fn frames(v: &Vocabulary, list: &[(f64, &str)]) -> Vec<Frame> {
    list.iter()
        .map(|&(t, l)| Frame {
            t: ts(t),
            label: v.label(l).unwrap(),
            line: 0,
            candidate: None,
            gate_ratio: None,
        })
        .collect()
}

#[test]
fn hand_computed_example_with_sessions() {
    use Command::*;
    let v = Vocabulary::default_set();
    // Session a: Diving hit; Surfacing missed with a wrong `left`; Tracking interrupted early.
    let a_cmds = cmds(&[
        (0.0, Hold),
        (2.0, Descend),
        (7.0, Left), // in the interval (5, 10): a false trigger
        (10.0, Hold),
        (11.0, Left),
        (20.0, Hold),
        (21.0, Track),
        (25.0, TrackEnd),
        (31.0, Hold),
    ]);
    let a_trials = [
        trial(&v, "a", 0.0, 5.0, "Diving"),
        trial(&v, "a", 10.0, 15.0, "Surfacing"),
        trial(&v, "a", 20.0, 30.0, "Tracking"),
    ];
    let a_frames = frames(&v, &[(0.0, "Hold"), (1.5, "Diving"), (2.0, "Diving"), (21.0, "Tracking")]);
    // Session b: a command exactly on the closed window's end counts.
    let b_cmds = cmds(&[(5.0, Left)]);
    let b_trials = [trial(&v, "b", 0.0, 5.0, "Left")];
    let b_frames = frames(&v, &[(4.8, "Left")]);
    // Session c: commands but no trials.
    let c_cmds = cmds(&[(1.0, Descend)]);
    let runs = [
        SessionRun { session: "a", frames: &a_frames, commands: &a_cmds, trials: &a_trials },
        SessionRun { session: "b", frames: &b_frames, commands: &b_cmds, trials: &b_trials },
        SessionRun { session: "c", frames: &[], commands: &c_cmds, trials: &[] },
    ];
    let m = compute_metrics(&v, &runs);
    assert_eq!((m.n_trials, m.n_intervals), (4, 2));
    assert_eq!((m.n_missed, m.n_false_intervals, m.n_incorrect), (1, 1, 1));
    assert_eq!(m.mtr, Some(0.25));
    assert_eq!(m.iftr, Some(0.5));
    assert_eq!(m.incorrect, Some(0.25));
    let g = |n: &str| &m.per_gesture[n];
    assert_eq!(g("Diving").true_trigger_rate, Some(1.0));
    assert_eq!(g("Diving").false_trigger_rate, Some(0.0));
    assert_eq!(g("Left").true_trigger_rate, Some(1.0));
    assert_eq!(g("Left").n_false_triggered, 1);
    assert_eq!(g("Left").false_trigger_rate, Some(1.0 / 3.0));
    assert_eq!(g("Surfacing").true_trigger_rate, Some(0.0));
    assert_eq!(g("Right").true_trigger_rate, None);
    assert_eq!(g("Right").n_other_trials, 4);
    assert!(!m.per_gesture.contains_key("Hold"));
    assert_eq!(m.tracking.n_trials_ended_by_hold, 1);
    assert_eq!(m.tracking.premature_interruption_rate, Some(1.0));
    // Delays: Diving 2.0 - 1.5, Tracking 0, Left 5.0 - 4.8.
    assert_eq!(m.response_delay.n, 3);
    assert!((m.response_delay.mean_s.unwrap() - 0.7 / 3.0).abs() < 1e-9);
    assert!((m.response_delay.median_s.unwrap() - 0.2).abs() < 1e-9);
    assert!((m.response_delay.mean_from_trial_start_s.unwrap() - (2.0 + 1.0 + 5.0) / 3.0).abs() < 1e-9);
    assert_eq!(m.trials[1].first_task_command, Some("left"));
    assert!(m.trials[1].incorrect && !m.trials[1].triggered);
}

#[test]
fn interval_is_open_and_window_is_closed() {
    use Command::*;
    let v = Vocabulary::default_set();
    // Commands exactly at a trial's end and at the next trial's start are inside the trials.
    let c = cmds(&[(5.0, Left), (10.0, Right)]);
    let t = [trial(&v, "", 0.0, 5.0, "Left"), trial(&v, "", 10.0, 12.0, "Right")];
    let m = compute_metrics(&v, &[SessionRun { session: "", frames: &[], commands: &c, trials: &t }]);
    assert_eq!(m.iftr, Some(0.0));
    assert_eq!(m.mtr, Some(0.0));
    // `hold` and `track_end` in an interval are not false triggers.
    let c = cmds(&[(6.0, Hold), (7.0, TrackEnd)]);
    let m = compute_metrics(&v, &[SessionRun { session: "", frames: &[], commands: &c, trials: &t }]);
    assert_eq!((m.n_false_intervals, m.n_intervals), (0, 1));
    assert_eq!(m.mtr, Some(1.0));
}

#[test]
fn empty_trials_give_undefined_rates() {
    let v = Vocabulary::default_set();
    let m = compute_metrics(&v, &[]);
    assert_eq!((m.n_trials, m.n_intervals), (0, 0));
    assert_eq!((m.mtr, m.iftr, m.incorrect), (None, None, None));
    assert_eq!(m.response_delay.mean_s, None);
    assert_eq!(m.tracking.premature_interruption_rate, None);
    // One trial: no intervals, IFTR undefined, MTR defined.
    let t = [trial(&v, "", 0.0, 1.0, "Diving")];
    let m = compute_metrics(&v, &[SessionRun { session: "", frames: &[], commands: &[], trials: &t }]);
    assert_eq!((m.n_trials, m.n_intervals, m.mtr, m.iftr), (1, 0, Some(1.0), None));
    let json = serde_json::to_value(&m).unwrap();
    assert!(json["iftr"].is_null());
}

#[test]
fn tracking_without_a_later_hold_is_not_counted() {
    use Command::*;
    let v = Vocabulary::default_set();
    let c = cmds(&[(0.0, Hold), (1.0, Track), (4.0, TrackEnd)]);
    let t = [trial(&v, "", 0.0, 10.0, "Tracking")];
    let m = compute_metrics(&v, &[SessionRun { session: "", frames: &[], commands: &c, trials: &t }]);
    assert_eq!(m.tracking.n_trials_ended_by_hold, 0);
    // Ended by Hold at the same instant as the track_end: not premature.
    let c = cmds(&[(0.0, Hold), (1.0, Track), (9.0, TrackEnd), (9.0, Hold)]);
    let m = compute_metrics(&v, &[SessionRun { session: "", frames: &[], commands: &c, trials: &t }]);
    assert_eq!((m.tracking.n_trials_ended_by_hold, m.tracking.n_premature), (1, 0));
}
