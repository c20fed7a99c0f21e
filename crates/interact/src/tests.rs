//! Unit tests: one small timeline per rule of docs/design.md §3.

use super::*;

fn vocab() -> Vocabulary {
    Vocabulary::default_set()
}

/// Runs `frames` (`(seconds, label)`) through a fresh machine and returns `(seconds, command)`.
fn run_with(settings: Settings, cond: Condition, frames: &[(f64, &str)]) -> Vec<(f64, &'static str)> {
    let v = vocab();
    let mut m = Machine::new(&v, &settings, cond);
    let mut out = Vec::new();
    for &(t, l) in frames {
        let label = v.label(l).unwrap_or_else(|| panic!("label {l}"));
        m.step(Timestamp::from_secs(t).unwrap(), label, &mut out).unwrap();
    }
    out.iter().map(|e| (e.t.secs(), e.command.as_str())).collect()
}

fn run(cond: Condition, frames: &[(f64, &str)]) -> Vec<(f64, &'static str)> {
    run_with(Settings::from_vocabulary(&vocab()), cond, frames)
}

/// `n` frames of `label` at 30 fps starting at `t0`.
fn clip(t0: f64, secs: f64, label: &'static str) -> Vec<(f64, &'static str)> {
    let n = (secs * 30.0).round() as usize;
    (0..n).map(|i| (t0 + i as f64 / 30.0, label)).collect()
}

fn cat(parts: &[Vec<(f64, &'static str)>]) -> Vec<(f64, &'static str)> {
    parts.concat()
}

use Condition::*;

#[test]
fn hold_then_diving_within_window_issues() {
    let c = run(Full, &[(0.0, "Hold"), (4.9, "Diving")]);
    assert_eq!(c, [(0.0, "hold"), (4.9, "descend")]);
}

#[test]
fn diving_after_window_does_not_issue() {
    let c = run(Full, &[(0.0, "Hold"), (5.1, "Diving")]);
    assert_eq!(c, [(0.0, "hold")]);
}

#[test]
fn diving_exactly_at_deadline_issues() {
    // The deadline has passed only when t > d.
    let c = run(Full, &[(0.0, "Hold"), (5.0, "Diving")]);
    assert_eq!(c, [(0.0, "hold"), (5.0, "descend")]);
}

#[test]
fn task_gesture_without_hold_does_nothing() {
    for cond in [Hold, HoldConfirm, Full] {
        assert!(run(cond, &[(0.0, "Diving"), (1.0, "Left"), (2.0, "Tracking")]).is_empty());
    }
}

#[test]
fn authorisation_is_consumed_by_one_task_command() {
    let c = run(Full, &[(0.0, "Hold"), (1.0, "Diving"), (1.5, "NONE"), (2.0, "Left")]);
    assert_eq!(c, [(0.0, "hold"), (1.0, "descend")]);
}

#[test]
fn repeated_hold_emits_hold_once_and_reopens_window() {
    let c = run(Full, &[(0.0, "Hold"), (4.0, "Hold"), (8.5, "Left")]);
    assert_eq!(c, [(0.0, "hold"), (8.5, "left")]);
}

#[test]
fn hold_after_task_command_emits_hold_again() {
    let c = run(Full, &[(0.0, "Hold"), (1.0, "Left"), (2.0, "Hold")]);
    assert_eq!(c, [(0.0, "hold"), (1.0, "left"), (2.0, "hold")]);
}

#[test]
fn authorisation_expires_without_a_command() {
    let v = vocab();
    let mut m = Machine::new(&v, &Settings::from_vocabulary(&v), Full);
    let mut out = Vec::new();
    m.step(Timestamp::from_secs(0.0).unwrap(), Label::Gesture(v.id("Hold").unwrap()), &mut out).unwrap();
    m.tick(Timestamp::from_secs(5.0).unwrap(), &mut out).unwrap();
    assert!(matches!(m.state().phase, Phase::Authorised { .. }));
    m.tick(Timestamp::from_secs(5.000001).unwrap(), &mut out).unwrap();
    assert_eq!(m.state().phase, Phase::Idle);
    assert!(m.state().holding, "expiry does not stop holding station");
}

#[test]
fn surfacing_held_029s_does_not_issue_031s_does() {
    let short = [
        (0.0, "Hold"),
        (1.0, "Surfacing"),
        (1.1, "Surfacing"),
        (1.2, "Surfacing"),
        (1.29, "Surfacing"),
        (1.32, "NONE"),
    ];
    assert_eq!(run(Full, &short), [(0.0, "hold")]);
    let long = [
        (0.0, "Hold"),
        (1.0, "Surfacing"),
        (1.1, "Surfacing"),
        (1.2, "Surfacing"),
        (1.29, "Surfacing"),
        (1.31, "Surfacing"),
    ];
    assert_eq!(run(Full, &long), [(0.0, "hold"), (1.31, "ascend")]);
}

#[test]
fn confirmation_is_exact_on_thirty_fps_float_steps() {
    // Frames accumulated as float sums of 1/30 s: the 10th frame is 0.3 s after the first.
    let mut frames = vec![(0.0, "Hold")];
    let mut t = 1.0f64;
    for _ in 0..10 {
        frames.push((t, "Surfacing"));
        t += 1.0 / 30.0;
    }
    let c = run(Full, &frames);
    assert_eq!(c.last().map(|x| x.1), Some("ascend"));
}

#[test]
fn reject_inside_confirmation_cancels_and_window_still_works() {
    let frames = cat(&[
        vec![(0.0, "Hold")],
        clip(1.0, 0.2, "Surfacing"),
        vec![(1.2, "REJECT")],
        clip(1.3, 0.4, "Surfacing"),
    ]);
    let c = run(Full, &frames);
    assert_eq!(c.len(), 2, "{c:?}");
    assert_eq!(c[1].1, "ascend");
    // Issued 0.3 s after the restart at 1.3, not after the first onset at 1.0.
    assert!((c[1].0 - 1.6).abs() < 1e-9, "{c:?}");
}

#[test]
fn other_task_gesture_cancels_confirmation_and_is_itself_the_first_task_gesture() {
    let frames = cat(&[vec![(0.0, "Hold")], clip(1.0, 0.1, "Surfacing"), vec![(1.2, "Diving")]]);
    assert_eq!(run(Full, &frames), [(0.0, "hold"), (1.2, "descend")]);
}

#[test]
fn confirmation_completing_after_deadline_does_not_issue() {
    let frames = cat(&[vec![(0.0, "Hold")], clip(4.9, 0.5, "Surfacing")]);
    assert_eq!(run(Full, &frames), [(0.0, "hold")]);
}

#[test]
fn confirmation_completing_exactly_at_deadline_issues() {
    let frames = [(0.0, "Hold"), (4.7, "Surfacing"), (5.0, "Surfacing")];
    assert_eq!(run(Full, &frames), [(0.0, "hold"), (5.0, "ascend")]);
}

#[test]
fn hold_condition_ignores_confirmation() {
    let frames = [(0.0, "Hold"), (1.0, "Surfacing")];
    assert_eq!(run(Hold, &frames), [(0.0, "hold"), (1.0, "ascend")]);
    assert_eq!(run(HoldConfirm, &frames), [(0.0, "hold")]);
}

#[test]
fn tracking_survives_29s_dropout_and_ends_at_3s() {
    let frames = [(0.0, "Hold"), (1.0, "Tracking"), (3.9, "NONE"), (3.95, "Tracking"), (7.0, "NONE")];
    let c = run(Full, &frames);
    // Dropout from 1.0 to 3.95 (2.95 s) keeps tracking; the last Tracking at 3.95 expires at 6.95.
    assert_eq!(c, [(0.0, "hold"), (1.0, "track"), (6.95, "track_end")]);
}

#[test]
fn tracking_ends_with_deadline_timestamp_on_tick() {
    let v = vocab();
    let mut m = Machine::new(&v, &Settings::from_vocabulary(&v), Full);
    let mut out = Vec::new();
    let l = |n: &str| v.label(n).unwrap();
    m.step(Timestamp::from_secs(0.0).unwrap(), l("Hold"), &mut out).unwrap();
    m.step(Timestamp::from_secs(1.0).unwrap(), l("Tracking"), &mut out).unwrap();
    m.tick(Timestamp::from_secs(4.0).unwrap(), &mut out).unwrap();
    assert_eq!(out.len(), 2, "still tracking at exactly the deadline");
    m.tick(Timestamp::from_secs(10.0).unwrap(), &mut out).unwrap();
    assert_eq!(out[2], CommandEvent { t: Timestamp::from_secs(4.0).unwrap(), command: Command::TrackEnd });
}

#[test]
fn hold_ends_tracking_at_once() {
    let frames = [(0.0, "Hold"), (1.0, "Tracking"), (1.5, "Tracking"), (2.0, "Hold")];
    assert_eq!(run(Full, &frames), [(0.0, "hold"), (1.0, "track"), (2.0, "track_end"), (2.0, "hold")]);
}

#[test]
fn other_task_gestures_do_nothing_while_tracking() {
    let frames = [(0.0, "Hold"), (1.0, "Tracking"), (1.5, "Diving"), (2.0, "Tracking")];
    assert_eq!(run(Full, &frames), [(0.0, "hold"), (1.0, "track")]);
}

#[test]
fn without_persistence_tracking_ends_on_first_non_tracking_frame() {
    let frames = [(0.0, "Hold"), (1.0, "Tracking"), (1.1, "Tracking"), (1.2, "REJECT"), (1.3, "Tracking")];
    for cond in [Hold, HoldConfirm] {
        assert_eq!(run(cond, &frames), [(0.0, "hold"), (1.0, "track"), (1.2, "track_end")], "{cond}");
    }
    let diving = [(0.0, "Hold"), (1.0, "Tracking"), (1.2, "Diving")];
    assert_eq!(run(Hold, &diving), [(0.0, "hold"), (1.0, "track"), (1.2, "track_end")]);
}

#[test]
fn persistence_setting_changes_the_timeout() {
    let v = vocab();
    let mut s = Settings::from_vocabulary(&v);
    s.track_persistence_us = 500_000;
    let c = run_with(s, Full, &[(0.0, "Hold"), (1.0, "Tracking"), (2.0, "NONE")]);
    assert_eq!(c, [(0.0, "hold"), (1.0, "track"), (1.5, "track_end")]);
}

#[test]
fn auth_window_setting_changes_the_window() {
    let v = vocab();
    let mut s = Settings::from_vocabulary(&v);
    s.auth_window_us = 1_000_000;
    assert_eq!(run_with(s, Full, &[(0.0, "Hold"), (1.5, "Left")]), [(0.0, "hold")]);
}

#[test]
fn direct_issues_every_onset_without_state() {
    let frames = [
        (0.0, "Diving"),
        (0.1, "Diving"),
        (0.2, "REJECT"),
        (0.3, "Diving"),
        (0.4, "Hold"),
        (0.5, "Tracking"),
        (0.6, "NONE"),
    ];
    assert_eq!(run(Direct, &frames), [(0.0, "descend"), (0.3, "descend"), (0.4, "hold"), (0.5, "track")]);
}

#[test]
fn time_going_backwards_is_an_error() {
    let v = vocab();
    let mut m = Machine::new(&v, &Settings::from_vocabulary(&v), Full);
    let mut out = Vec::new();
    m.step(Timestamp(10), Label::None, &mut out).unwrap();
    assert!(matches!(
        m.step(Timestamp(9), Label::None, &mut out),
        Err(InteractError::TimeWentBackwards { .. })
    ));
    assert!(m.step(Timestamp(10), Label::None, &mut out).is_ok(), "equal times are allowed");
    assert!(m.step(Timestamp(11), Label::Gesture(GestureId(99)), &mut out).is_err());
}

#[test]
fn state_view_names_the_confirming_gesture() {
    let v = vocab();
    let mut m = Machine::new(&v, &Settings::from_vocabulary(&v), Full);
    let mut out = Vec::new();
    m.step(Timestamp(0), v.label("Hold").unwrap(), &mut out).unwrap();
    m.step(Timestamp(1_000_000), v.label("Surfacing").unwrap(), &mut out).unwrap();
    let view = m.state().view(&v);
    assert_eq!((view.phase, view.phase.as_str()), (PhaseName::Confirming, "confirming"));
    assert_eq!(view.confirming, Some("Surfacing"));
    assert_eq!(view.auth_deadline, Some(5.0));
    assert!(view.holding);
}

/// The recorded failure of a Hold clip: one transitional frame reads as Left (10 fps).
#[test]
fn formed_ignores_a_one_frame_transitional_gesture() {
    let frames = [(0.0, "Hold"), (0.1, "Hold"), (0.2, "Left"), (0.3, "Hold"), (0.4, "NONE"), (0.5, "Diving")];
    assert_eq!(run(Full, &frames), [(0.0, "hold"), (0.2, "left"), (0.3, "hold"), (0.5, "descend")]);
    let more = [(0.6, "Diving"), (0.7, "Diving")];
    let c = run(Formed, &[&frames[..], &more[..]].concat());
    // T_form 0.2 s of unbroken Diving: 0.5, 0.6, 0.7.
    assert_eq!(c, [(0.0, "hold"), (0.7, "descend")]);
}

/// The recorded failure of SurfacingTop: one thumb up for 0.7 s before the second hand.
#[test]
fn formed_waits_for_the_second_hand_of_a_pair() {
    let mut frames = vec![(0.0, "Hold")];
    frames.extend((0..7).map(|i| (0.2 + 0.1 * i as f64, "Surfacing")));
    frames.extend((0..4).map(|i| (0.9 + 0.1 * i as f64, "SurfacingTop")));
    assert_eq!(run(Full, &frames), [(0.0, "hold"), (0.5, "ascend")]);
    let c = run(Formed, &frames);
    assert_eq!(c.len(), 2, "{c:?}");
    // The pair's own confirmation (T_form) completes before the part's T_pair would have.
    assert_eq!(c[1].1, "surface");
    assert!((c[1].0 - 1.1).abs() < 1e-9, "{c:?}");
    // A thumbs up with no second hand still ascends, after T_pair.
    let mut alone = vec![(0.0, "Hold")];
    alone.extend((0..15).map(|i| (0.2 + 0.1 * i as f64, "Surfacing")));
    let c = run(Formed, &alone);
    assert_eq!(c.last().map(|x| x.1), Some("ascend"));
    assert!((c[1].0 - 1.2).abs() < 1e-9, "{c:?}");
}

#[test]
fn formed_settings_are_what_the_condition_puts_in_effect() {
    let v = vocab();
    let mut s = Settings::from_vocabulary(&v);
    let e = s.effective(&v, Formed);
    let ms: Vec<i64> = e.confirm_us.iter().map(|us| us / 1000).collect();
    // Hold, Diving, Surfacing (a part of SurfacingTop), Tracking, Left, Right, SurfacingTop.
    assert_eq!(ms, [0, 200, 1000, 200, 200, 200, 200]);
    assert_eq!((e.track_persistence_us, e.gap_us), (Some(3_000_000), 200_000));
    assert_eq!(e.parts[6], [2, 2]);
    assert!(e.parts[..6].iter().all(Vec::is_empty));
    let full = s.effective(&v, Full);
    assert_eq!((full.gap_us, full.parts.iter().all(Vec::is_empty)), (0, true));
    s.form_us = 0;
    s.pair_wait_us = 0;
    assert_eq!(s.effective(&v, Formed).confirm_us, full.confirm_us);
    assert_eq!("formed".parse::<Condition>().unwrap(), Formed);
}

/// A pair read as one of its hands on a frame (the second hand's shape misread) is a gap in the
/// pair's confirmation; a single pair frame followed by its part held alone is the part.
#[test]
fn formed_treats_a_lone_part_frame_in_a_pair_as_a_gap() {
    let flicker = [(0.0, "Hold"), (0.2, "SurfacingTop"), (0.3, "Surfacing"), (0.4, "SurfacingTop")];
    assert_eq!(run(Formed, &flicker), [(0.0, "hold"), (0.4, "surface")]);
    let mut s = Settings::from_vocabulary(&vocab());
    s.confirm_us[6] = 200_000;
    assert_eq!(run_with(s, Full, &flicker), [(0.0, "hold")], "full: the part frame cancels");
    // One pair frame at the start of a thumbs up held alone (a clip boundary): `ascend`, after
    // the part's own T_pair from the frame that ended the gap.
    let mut frames = vec![(0.0, "Hold"), (0.2, "SurfacingTop")];
    frames.extend((0..16).map(|i| (0.3 + 0.1 * i as f64, "Surfacing")));
    let c = run(Formed, &frames);
    assert_eq!(c.len(), 2, "{c:?}");
    assert_eq!(c[1].1, "ascend");
    assert!((c[1].0 - 1.5).abs() < 1e-9, "{c:?}");
}

/// A one-frame REJECT inside a gesture leaves its confirmation standing under `formed` (T_gap);
/// a longer gap, or any gap under `hold_confirm`/`full`, cancels it.
#[test]
fn formed_tolerates_a_short_dropout() {
    let frames = [(0.0, "Hold"), (0.2, "Diving"), (0.3, "REJECT"), (0.4, "Diving"), (0.5, "Diving")];
    assert_eq!(run(Formed, &frames), [(0.0, "hold"), (0.4, "descend")]);
    let long = [
        (0.0, "Hold"),
        (0.2, "Diving"),
        (0.3, "REJECT"),
        (0.4, "NONE"),
        (0.5, "NONE"),
        (0.6, "Diving"),
        (0.7, "Diving"),
    ];
    assert_eq!(run(Formed, &long), [(0.0, "hold")]);
    let mut s = Settings::from_vocabulary(&vocab());
    s.confirm_us[1] = 200_000;
    assert_eq!(run_with(s, Full, &frames), [(0.0, "hold")]);
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    /// A random stream: labels drawn from the vocabulary plus REJECT/NONE, with random gaps.
    fn stream() -> impl Strategy<Value = Vec<(i64, Label)>> {
        let n = Vocabulary::default_set().len() as u16;
        let label = prop_oneof![
            (0..n).prop_map(|g| Label::Gesture(GestureId(g))),
            Just(Label::Reject),
            Just(Label::None),
        ];
        proptest::collection::vec((0i64..400_000, label), 0..300).prop_map(|v| {
            let mut t = 0;
            v.into_iter()
                .map(|(dt, l)| {
                    t += dt;
                    (t, l)
                })
                .collect()
        })
    }

    /// A random stream of runs: each label held for 0.1–3 s at 10 frames a second (so that
    /// gestures are formed and confirmed, which a stream of single frames rarely does).
    fn runs() -> impl Strategy<Value = Vec<(i64, Label)>> {
        let n = Vocabulary::default_set().len() as u16;
        let label = prop_oneof![
            3 => (0..n).prop_map(|g| Label::Gesture(GestureId(g))),
            1 => Just(Label::Reject),
            1 => Just(Label::None),
        ];
        proptest::collection::vec((1usize..30, label), 0..40).prop_map(|v| {
            let mut t = 0;
            let mut out = Vec::new();
            for (frames, l) in v {
                for _ in 0..frames {
                    out.push((t, l));
                    t += 100_000;
                }
            }
            out
        })
    }

    fn replay(cond: Condition, s: &[(i64, Label)]) -> Vec<CommandEvent> {
        let v = vocab();
        let mut m = Machine::new(&v, &Settings::from_vocabulary(&v), cond);
        let mut out = Vec::new();
        for &(t, l) in s {
            m.step(Timestamp(t), l, &mut out).unwrap();
        }
        out
    }

    proptest! {
        #[test]
        fn full_never_issues_a_task_without_a_recent_hold(s in stream()) {
            let v = vocab();
            let holds: Vec<i64> = s.iter()
                .filter(|(_, l)| matches!(l, Label::Gesture(g) if v.command(*g) == Command::Hold))
                .map(|(t, _)| *t).collect();
            for e in replay(Full, &s) {
                if e.command.is_task() {
                    let ok = holds.iter().any(|&h| h <= e.t.0 && e.t.0 - h <= 5_000_000);
                    prop_assert!(ok, "task {:?} at {} with no Hold in the preceding 5 s", e.command, e.t);
                }
            }
        }

        #[test]
        fn formed_never_issues_a_task_without_a_recent_hold(s in runs()) {
            // `formed` (the default of `run`): every task command follows a Hold recognition
            // within the authorisation window (plus the time to form and confirm a gesture).
            let v = vocab();
            let set = Settings::from_vocabulary(&v);
            let reach = set.auth_window_us + set.form_us + set.confirm_us.iter().max().copied().unwrap_or(0);
            let holds: Vec<i64> = s.iter()
                .filter(|(_, l)| matches!(l, Label::Gesture(g) if v.command(*g) == Command::Hold))
                .map(|(t, _)| *t).collect();
            let cmds = replay(Formed, &s);
            for e in &cmds {
                if e.command.is_task() {
                    let ok = holds.iter().any(|&h| h <= e.t.0 && e.t.0 - h <= reach);
                    prop_assert!(ok, "task {:?} at {} with no Hold in the preceding {} µs", e.command, e.t, reach);
                }
            }
        }

        #[test]
        fn runs_of_gestures_do_give_formed_commands(s in runs()) {
            // (That the property above is not empty: a run of Hold then a task gesture, each held
            // 1.5 s, is a Hold and the task command under `formed`.)
            let v = vocab();
            let hold = v.iter().find(|(id, _)| v.command(*id) == Command::Hold).map(|(id, _)| id).unwrap();
            let task = v.iter().find(|(id, _)| v.command(*id).is_task()).map(|(id, _)| id).unwrap();
            let mut lead: Vec<(i64, Label)> = (0..15).map(|i| (i * 100_000, Label::Gesture(hold))).collect();
            lead.extend((15..30).map(|i| (i * 100_000, Label::Gesture(task))));
            let off = 3_000_000 + 1_000_000;
            lead.extend(s.iter().map(|&(t, l)| (t + off, l)));
            let cmds = replay(Formed, &lead);
            prop_assert!(cmds.iter().any(|e| e.command == Command::Hold && e.t.0 < 1_500_000), "{cmds:?}");
            prop_assert!(cmds.iter().any(|e| e.command.is_task() && e.t.0 < 3_000_000), "{cmds:?}");
        }

        #[test]
        fn at_most_one_task_command_per_authorisation(s in stream()) {
            // Between two task commands there must be a Hold recognition.
            let v = vocab();
            for cond in [Condition::Hold, Condition::HoldConfirm, Condition::Full, Condition::Formed] {
                let cmds = replay(cond, &s);
                let tasks: Vec<i64> = cmds.iter().filter(|e| e.command.is_task()).map(|e| e.t.0).collect();
                for w in tasks.windows(2) {
                    let hold_between = s.iter().any(|(t, l)| *t > w[0] && *t <= w[1]
                        && matches!(l, Label::Gesture(g) if v.command(*g) == Command::Hold));
                    prop_assert!(hold_between, "{cond}: two task commands at {} and {} without a Hold", w[0], w[1]);
                }
            }
        }

        #[test]
        fn replay_is_deterministic(s in stream()) {
            for cond in Condition::ALL {
                prop_assert_eq!(replay(cond, &s), replay(cond, &s));
            }
        }

        #[test]
        fn direct_never_misses_an_onset(s in stream()) {
            let v = vocab();
            let mut expected = Vec::new();
            let mut prev = Label::None;
            for &(t, l) in &s {
                if let Label::Gesture(g) = l {
                    if l != prev {
                        expected.push(CommandEvent { t: Timestamp(t), command: v.command(g) });
                    }
                }
                prev = l;
            }
            prop_assert_eq!(replay(Condition::Direct, &s), expected);
        }

        #[test]
        fn commands_are_in_time_order_and_tracking_is_balanced(s in stream()) {
            for cond in [Condition::Hold, Condition::HoldConfirm, Condition::Full, Condition::Formed] {
                let cmds = replay(cond, &s);
                prop_assert!(cmds.windows(2).all(|w| w[0].t <= w[1].t), "{cond}: out of order");
                let mut tracking = false;
                for e in &cmds {
                    match e.command {
                        Command::Track => { prop_assert!(!tracking); tracking = true; }
                        Command::TrackEnd => { prop_assert!(tracking); tracking = false; }
                        c if c.is_task() => prop_assert!(!tracking, "{cond}: {c} while tracking"),
                        _ => {}
                    }
                }
            }
        }
    }
}

#[test]
fn the_machine_says_when_a_confirmation_completes_and_it_completes_then() {
    let v = vocab();
    let mut m = Machine::new(&v, &Settings::from_vocabulary(&v), Full);
    let mut out = Vec::new();
    let at = |s: f64| Timestamp::from_secs(s).unwrap();
    m.step(at(0.0), v.label("Hold").unwrap(), &mut out).unwrap();
    assert_eq!(m.confirms_at(), None, "authorised: nothing is being confirmed");
    m.step(at(1.0), v.label("Surfacing").unwrap(), &mut out).unwrap();
    let due = m.confirms_at().expect("Surfacing is being confirmed");
    assert!(due > at(1.0), "{due:?}");
    // Just before the moment it says, nothing; at it, the command.
    let mut t = 1.0;
    while at(t + 1.0 / 30.0) < due {
        t += 1.0 / 30.0;
        m.step(at(t), v.label("Surfacing").unwrap(), &mut out).unwrap();
    }
    assert_eq!(out.iter().map(|e| e.command).collect::<Vec<_>>(), [Command::Hold]);
    m.step(due, v.label("Surfacing").unwrap(), &mut out).unwrap();
    assert_eq!(out.last().map(|e| (e.t, e.command)), Some((due, Command::Ascend)));
    assert_eq!(m.confirms_at(), None);
}
