//! The pipeline on scripted timelines, as the interaction logic's own tests are: frames from a
//! scripted source (images, silences), hands from a scripted perception (real recorded hands: the
//! bundled reference set's own rows, which the bundled classifier recognises), the bundled
//! vocabulary, reference set and default logic, and a sink that records every call. What is
//! checked is what the pipeline adds to the logic: the stall safety hold, pause, the pilot's
//! takeover (the sink saying the vehicle is the pilot's), a panic mid-run (the vehicle still
//! stopped), and a track
//! driven by the diver's image error until its persistence runs out.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use diversign_core::image::RgbImage;
use diversign_core::{Command, Label, Timestamp, Vocabulary};
use diversign_hands::landmark::HandLandmarks;
use diversign_hands::roi::NormRect;
use diversign_hands::HandsError;
use diversign_media::{Frame, FrameSource, SourceSpec};
use diversign_pipeline::wire::RunInfo;
use diversign_pipeline::{
    CommandEvent, Config, EndEvent, EndReason, FrameEvent, Observer, Perception, Pipeline, PipelineError,
};
use diversign_recognize::RefSet;
use diversign_vehicle::control::Control;
use diversign_vehicle::mavlink::VehicleError;
use diversign_vehicle::sink::{Delivery, Stopped};
use diversign_vehicle::{CommandSink, Setpoint, VehicleStatus};
use std::collections::VecDeque;
use std::path::Path;
use std::sync::{Arc, Mutex};

fn data(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data").join(p)
}

/// A recorded hand of `class` from the reference set (its first one-hand row, as the set's own
/// reader read it), with the size of the image it was recorded in.
fn recorded_hand(refset: &RefSet, class: &str) -> (HandLandmarks, u32, u32) {
    let sample = refset
        .samples
        .iter()
        .find(|x| x.label.as_deref() == Some(class) && x.obs.hands.len() == 1)
        .unwrap_or_else(|| panic!("no one-hand {class} row in the reference set"));
    let hand = HandLandmarks {
        landmarks: sample.obs.hands[0].points,
        world_landmarks: [[0.0; 3]; 21],
        handedness: "Right",
        handedness_score: 1.0,
        presence: 1.0,
        roi: NormRect { x_center: 0.5, y_center: 0.5, width: 0.5, height: 0.5, rotation: 0.0 },
    };
    (hand, sample.obs.width, sample.obs.height)
}

/// What the camera shows at a moment.
#[derive(Clone, Copy)]
enum Shot {
    /// A hand making this gesture.
    Hand(&'static str),
    /// An image with no hand.
    Empty,
    /// Nothing arrives (a live source's silence).
    Stall,
}

/// Frames every 100 ms: `(seconds, shot)` ranges, end exclusive.
fn script(parts: &[(f64, f64, Shot)]) -> Vec<(Timestamp, Shot)> {
    let mut out = Vec::new();
    for &(a, b, shot) in parts {
        let mut k = (a * 10.0).round() as i64;
        while (k as f64) < (b * 10.0).round() {
            out.push((Timestamp::from_micros(k * 100_000), shot));
            k += 1;
        }
    }
    out
}

struct ScriptedSource(VecDeque<Frame>);

impl FrameSource for ScriptedSource {
    fn next_frame(&mut self) -> Option<Frame> {
        self.0.pop_front()
    }
    fn len_hint(&self) -> Option<usize> {
        Some(self.0.len())
    }
}

/// Hands handed out in order, one entry per image the pipeline asks about.
struct ScriptedHands {
    queue: VecDeque<Vec<HandLandmarks>>,
    resets: Arc<Mutex<usize>>,
}

impl Perception for ScriptedHands {
    fn process_into(&mut self, _image: &RgbImage, out: &mut Vec<HandLandmarks>) -> Result<(), HandsError> {
        out.clear();
        out.extend(self.queue.pop_front().expect("one scripted entry per image"));
        Ok(())
    }
    fn reset(&mut self) {
        *self.resets.lock().unwrap() += 1;
    }
    fn request_detection(&mut self) {}
    fn backend_name(&self) -> &str {
        "scripted"
    }
}

/// Every call the pipeline makes on the vehicle.
#[derive(Clone, Debug, PartialEq)]
enum Call {
    Command(f64, Command),
    Update(f64, Option<[f32; 2]>),
    Stop(f64, String),
    TakeControl,
}

/// Who has the vehicle, as the sink reports it (a test hands it to the pilot and back).
type Who = Arc<Mutex<(Control, String)>>;

struct RecordingSink(Arc<Mutex<Vec<Call>>>, Who);

impl CommandSink for RecordingSink {
    fn command(&mut self, t: Timestamp, c: Command) -> Result<(Delivery, Option<String>), VehicleError> {
        self.0.lock().unwrap().push(Call::Command(t.secs(), c));
        Ok((Delivery::Sent, None))
    }
    fn control(&self) -> (Control, String) {
        self.1.lock().unwrap().clone()
    }
    fn update(&mut self, t: Timestamp, error: Option<[f32; 2]>, _dt: f32) -> Result<Setpoint, VehicleError> {
        self.0.lock().unwrap().push(Call::Update(t.secs(), error));
        Ok(Setpoint { yaw: error.map_or(0.0, |e| e[0]), ..Setpoint::default() })
    }
    fn describe(&self) -> String {
        "recording sink".into()
    }
    fn status(&self) -> VehicleStatus {
        VehicleStatus::default()
    }
    fn stop(&mut self, t: Timestamp, why: &str) -> Result<Stopped, VehicleError> {
        self.0.lock().unwrap().push(Call::Stop(t.secs(), why.to_string()));
        Ok(Stopped { setpoint: Setpoint::default(), delivery: Delivery::Sent, why: None })
    }
    fn take_control(&mut self, _by: &str) -> Result<(), String> {
        self.0.lock().unwrap().push(Call::TakeControl);
        Ok(())
    }
}

/// What the observers were told, frame by frame, and at the end.
#[derive(Default)]
struct Seen {
    frames: Vec<(f64, String, bool, bool, f64, f32)>,
    commands: Vec<CommandEvent>,
    ends: Vec<EndEvent>,
}

impl Observer for Seen {
    fn frame(&mut self, f: &FrameEvent) -> Result<(), PipelineError> {
        self.frames.push((
            f.t.secs(),
            f.label_name.to_string(),
            f.stalled,
            f.paused,
            f.frame_age_s,
            f.setpoint.yaw,
        ));
        self.commands.extend(f.commands.iter().cloned());
        Ok(())
    }
    fn command(&mut self, c: &CommandEvent) -> Result<(), PipelineError> {
        self.commands.push(c.clone());
        Ok(())
    }
    fn end(&mut self, e: &EndEvent) -> Result<(), PipelineError> {
        self.ends.push(e.clone());
        Ok(())
    }
}

struct Run {
    pipeline: Pipeline,
    calls: Arc<Mutex<Vec<Call>>>,
    who: Who,
    resets: Arc<Mutex<usize>>,
    seen: Seen,
    vocab: Vocabulary,
}

fn start(timeline: &[(Timestamp, Shot)]) -> Run {
    start_with(timeline, |h| Box::new(h))
}

/// [`start`], perception being what `wrap` makes of the scripted hands.
fn start_with(
    timeline: &[(Timestamp, Shot)],
    wrap: impl FnOnce(ScriptedHands) -> Box<dyn Perception>,
) -> Run {
    let vocab = Vocabulary::load(&data("vocabulary.csv")).unwrap();
    let refset = RefSet::load(&data("refset/default.csv")).unwrap();
    let mut frames = VecDeque::new();
    let mut hands = VecDeque::new();
    for &(t, shot) in timeline {
        let (image, stalled, error) = match shot {
            Shot::Hand(class) => {
                let (hand, w, h) = recorded_hand(&refset, class);
                hands.push_back(vec![hand]);
                (Some(RgbImage { width: w, height: h, data: vec![0; (w * h * 3) as usize] }), false, None)
            }
            Shot::Empty => {
                hands.push_back(Vec::new());
                (Some(RgbImage { width: 480, height: 360, data: vec![0; 480 * 360 * 3] }), false, None)
            }
            Shot::Stall => (None, true, Some("no frame for 1.0 s".to_string())),
        };
        frames.push_back(Frame { t, image, name: format!("{}", t.secs()), error, stalled });
    }
    let mut config = Config::new(SourceSpec::Image("scripted timeline".into()));
    config.enhance = diversign_enhance::Mode::Off;
    let calls = Arc::new(Mutex::new(Vec::new()));
    let who: Who = Arc::new(Mutex::new((Control::Diver, String::new())));
    let resets = Arc::new(Mutex::new(0));
    let pipeline = Pipeline::with_parts(
        config,
        vocab.clone(),
        refset,
        Box::new(ScriptedSource(frames)),
        wrap(ScriptedHands { queue: hands, resets: resets.clone() }),
        Box::new(RecordingSink(calls.clone(), who.clone())),
    );
    Run { pipeline, calls, who, resets, seen: Seen::default(), vocab }
}

impl Run {
    /// Steps `n` frames (all, with `usize::MAX`).
    fn step(&mut self, n: usize) {
        for _ in 0..n {
            if !self.pipeline.step(&mut [&mut self.seen]).unwrap() {
                break;
            }
        }
    }
    fn commands(&self) -> Vec<(f64, Command, bool, Option<String>)> {
        self.seen.commands.iter().map(|c| (round(c.t.secs()), c.command, c.sent, c.safety.clone())).collect()
    }
    fn calls(&self) -> Vec<Call> {
        self.calls.lock().unwrap().clone()
    }
    fn sink_commands(&self) -> Vec<(f64, Command)> {
        self.calls()
            .into_iter()
            .filter_map(|c| match c {
                Call::Command(t, c) => Some((round(t), c)),
                _ => None,
            })
            .collect()
    }
}

fn round(t: f64) -> f64 {
    (t * 1000.0).round() / 1000.0
}

#[test]
fn the_scripted_hands_are_recognised_as_their_gestures() {
    let mut r = start(&script(&[
        (0.0, 0.3, Shot::Hand("Hold")),
        (0.3, 0.6, Shot::Hand("Diving")),
        (0.6, 0.9, Shot::Hand("Tracking")),
        (0.9, 1.0, Shot::Empty),
    ]));
    r.step(usize::MAX);
    let labels: Vec<&str> = r.seen.frames.iter().map(|f| f.1.as_str()).collect();
    assert_eq!(
        labels,
        ["Hold", "Hold", "Hold", "Diving", "Diving", "Diving", "Tracking", "Tracking", "Tracking", "NONE"]
    );
    assert_eq!(r.vocab.label("Hold"), Some(Label::Gesture(r.vocab.id("Hold").unwrap())));
}

/// A live source's silence makes the vehicle hold station once per silence, with the reason, even
/// when the logic has nothing to say; tracking is reset on every frame without an image, and the
/// frames say how old the last image is.
#[test]
fn a_silence_holds_the_vehicle_once_and_a_new_silence_again() {
    let mut r = start(&script(&[
        (0.0, 1.0, Shot::Empty),
        (1.0, 1.5, Shot::Stall),
        (1.5, 2.0, Shot::Empty),
        (2.0, 2.3, Shot::Stall),
        (2.3, 2.5, Shot::Empty),
    ]));
    r.step(usize::MAX);
    let safety: Vec<_> = r.commands().into_iter().filter(|c| c.3.is_some()).collect();
    assert_eq!(
        safety,
        [
            (1.0, Command::Hold, true, Some("no frame for 1.0 s".into())),
            (2.0, Command::Hold, true, Some("no frame for 1.0 s".into()))
        ]
    );
    assert_eq!(
        r.sink_commands(),
        [(1.0, Command::Hold), (2.0, Command::Hold)],
        "the vehicle was told both times"
    );
    assert_eq!(*r.resets.lock().unwrap(), 8, "perception reset on each of the 8 silent frames");
    let at = |t: f64| r.seen.frames.iter().find(|f| round(f.0) == t).unwrap().clone();
    assert!(at(1.4).2 && (at(1.4).4 - 0.5).abs() < 1e-9, "1.4 s: stalled, the last image 0.5 s old");
    assert!(!at(1.5).2 && at(1.5).4 == 0.0);
    assert_eq!(r.seen.frames.len(), 25);
}

/// Paused, the logic still runs and its commands are logged but withheld with why; the vehicle is
/// stopped once at the pause and told nothing else; resuming gives the diver control again and
/// the next command authorised after it reaches the vehicle.
#[test]
fn pause_withholds_the_commands_and_resume_gives_control_back() {
    let mut r = start(&script(&[
        (0.0, 1.0, Shot::Hand("Hold")),
        (1.0, 3.0, Shot::Hand("Diving")),
        (3.0, 3.5, Shot::Hand("Hold")),
        (3.5, 6.0, Shot::Hand("Diving")),
    ]));
    r.step(5); // 0.0–0.4 s: Hold
    r.pipeline.set_paused(true, "the operator").unwrap();
    r.step(25); // 0.5–2.9 s: Hold (authorised again, paused: the logic restarted), Diving
    let paused_calls = r.calls();
    r.pipeline.set_paused(false, "the operator").unwrap();
    r.step(usize::MAX);
    let cmds = r.commands();
    assert_eq!(cmds[0], (0.0, Command::Hold, true, None), "{cmds:?}");
    let descends: Vec<_> = cmds.iter().filter(|c| c.1 == Command::Descend).collect();
    assert_eq!(descends.len(), 2, "{cmds:?}");
    assert!(!descends[0].2 && descends[0].0 < 3.0, "the first descend, paused, withheld: {cmds:?}");
    assert!(descends[1].2 && descends[1].0 > 3.5, "the second, after resuming, sent: {cmds:?}");
    let why = r.seen.commands.iter().find(|c| c.command == Command::Descend).unwrap().why.clone();
    assert_eq!(why.as_deref(), Some("paused by the operator"));
    // The vehicle: the hold, then one stop at the pause, then nothing but time until resumed.
    let told: Vec<&Call> = paused_calls.iter().filter(|c| !matches!(c, Call::Update(..))).collect();
    assert_eq!(told, [&Call::Command(0.0, Command::Hold), &Call::Stop(0.4, "gesture control paused".into())]);
    assert!(
        paused_calls.iter().all(|c| !matches!(c, Call::Update(t, Some(_)) if *t > 0.45)),
        "no steering while paused"
    );
    let after = &r.calls()[paused_calls.len()..];
    assert_eq!(after[0], Call::TakeControl);
    assert!(after.iter().any(|c| matches!(c, Call::Command(t, Command::Descend) if *t > 3.5)), "{after:?}");
    assert!(r.seen.frames.iter().filter(|f| f.3).count() == 25, "25 frames reported paused");
}

/// The pilot's takeover as the pipeline sees it (the sink says the vehicle is the pilot's): the
/// vehicle is stopped once, with the sink's why; every command while the pilot has it is logged,
/// withheld with that why, and never reaches the vehicle; the frames say paused. When the vehicle
/// becomes the diver's again (a `--take-control` granted by the link, say), nothing the diver
/// signed before or during the pilot's time carries over: only a descend authorised afterwards
/// is sent.
#[test]
fn the_pilot_taking_over_stops_the_vehicle_once_and_withholds_everything_with_why() {
    let mut r = start(&script(&[
        (0.0, 0.5, Shot::Hand("Hold")),
        (0.5, 2.0, Shot::Hand("Diving")),
        (2.0, 2.5, Shot::Hand("Hold")),
        (2.5, 4.5, Shot::Hand("Diving")),
        (4.5, 5.0, Shot::Hand("Hold")),
        (5.0, 7.0, Shot::Hand("Diving")),
    ]));
    r.step(15); // 0.0–1.4 s: Hold, then the descend it authorised
    let sent_before = r.sink_commands();
    assert!(sent_before.iter().any(|c| c.1 == Command::Descend), "{sent_before:?}");
    let why = "the pilot's joystick took over (MANUAL_CONTROL from 255/240)";
    let before = r.calls().len();
    *r.who.lock().unwrap() = (Control::Pilot, why.to_string());
    r.step(30); // 1.5–4.4 s: the pilot has it; the diver holds and asks to descend again
    let during = r.calls().len();
    *r.who.lock().unwrap() = (Control::Diver, "given control by run --take-control".into());
    r.step(usize::MAX); // 4.5–6.9 s: the diver's again
    let calls = r.calls();
    let stops: Vec<&Call> = calls.iter().filter(|c| matches!(c, Call::Stop(..))).collect();
    assert_eq!(stops, [&Call::Stop(1.4, why.into())], "stopped once, at the takeover, with the sink's why");
    let told_during: Vec<&Call> =
        calls[before..during].iter().filter(|c| matches!(c, Call::Command(..))).collect();
    assert!(told_during.is_empty(), "commands reached the pilot's vehicle: {told_during:?}");
    let withheld: Vec<&CommandEvent> =
        r.seen.commands.iter().filter(|c| c.t.secs() > 1.45 && c.t.secs() < 4.45).collect();
    assert!(
        withheld.iter().any(|c| c.command == Command::Descend),
        "the diver's descend was seen: {withheld:?}"
    );
    for c in &withheld {
        assert!(!c.sent && c.delivery == Delivery::Withheld, "{c:?}");
        assert_eq!(c.why.as_deref(), Some(why), "{c:?}");
    }
    let paused: Vec<f64> = r.seen.frames.iter().filter(|f| f.3).map(|f| round(f.0)).collect();
    assert_eq!((paused.first(), paused.last(), paused.len()), (Some(&1.5), Some(&4.4), 30), "{paused:?}");
    // Back with the diver: the Diving still under way from 2.5 s (authorised while the pilot had
    // the vehicle) is no command; the one after the Hold at 4.5 s is.
    let after: Vec<(f64, Command)> = calls[during..]
        .iter()
        .filter_map(|c| if let Call::Command(t, c) = c { Some((round(*t), *c)) } else { None })
        .collect();
    let descends: Vec<f64> = after.iter().filter(|c| c.1 == Command::Descend).map(|c| c.0).collect();
    assert_eq!(descends.len(), 1, "{after:?}");
    assert!(descends[0] > 5.0, "{after:?}");
}

/// An authorisation made before a handover does not carry over it: the diver's Hold, then the
/// operator pauses and gives control back at once; the Diving that follows is not a command
/// until the diver holds again. Nor does one made while the diver did not have control.
#[test]
fn no_authorisation_carries_over_a_handover() {
    let mut r = start(&script(&[
        (0.0, 0.5, Shot::Hand("Hold")),
        (0.5, 2.5, Shot::Hand("Diving")),
        (2.5, 3.0, Shot::Hand("Hold")),
        (3.0, 5.0, Shot::Hand("Diving")),
        (5.0, 5.5, Shot::Hand("Hold")),
        (5.5, 7.5, Shot::Hand("Diving")),
    ]));
    r.step(5); // 0.0–0.4 s: Hold, authorised
    r.pipeline.set_paused(true, "the operator").unwrap();
    r.pipeline.set_paused(false, "the operator").unwrap();
    r.step(25); // 0.5–2.9 s: Diving (not authorised since the handover), then Hold
    r.pipeline.set_paused(true, "the operator").unwrap();
    r.step(22); // 3.0–5.1 s: Diving, paused (withheld), then Hold while paused
    r.pipeline.set_paused(false, "the operator").unwrap();
    r.step(usize::MAX); // 5.2–7.4 s: the rest of the Hold, Diving
    let cmds = r.commands();
    let descends: Vec<_> = cmds.iter().filter(|c| c.1 == Command::Descend).collect();
    // The Diving at 0.5 s is no command (its Hold was before a handover); the one at 3.0 s,
    // authorised by the Hold at 2.5 s, comes while paused (withheld); the one at 5.5 s was
    // authorised by a Hold made while paused, which does not count either, unless it goes on
    // after the resume: the only descend sent is authorised after the last handover.
    let sent: Vec<_> = descends.iter().filter(|c| c.2).collect();
    assert!(descends.iter().all(|c| c.0 > 5.0), "nothing from a Hold before a handover: {cmds:?}");
    assert_eq!(sent.len(), 1, "{cmds:?}");
    assert!(sent[0].0 > 5.5, "{cmds:?}");
    // A Hold made wholly while paused authorises nothing after the resume.
    let mut r = start(&script(&[
        (0.0, 0.5, Shot::Hand("Hold")),
        (0.5, 1.0, Shot::Empty),
        (1.0, 3.0, Shot::Hand("Diving")),
    ]));
    r.pipeline.set_paused(true, "the operator").unwrap();
    r.step(9); // 0.0–0.8 s: the Hold, paused
    r.pipeline.set_paused(false, "the operator").unwrap();
    r.step(usize::MAX);
    let cmds = r.commands();
    assert!(cmds.iter().all(|c| c.1 != Command::Descend), "{cmds:?}");
    assert!(cmds.iter().any(|c| c.1 == Command::Hold && !c.2), "the Hold was seen, withheld: {cmds:?}");
}

/// A track survives a dropout shorter than its persistence and ends at the persistence after the
/// last V sign; meanwhile the drive stage hands the vehicle the diver's image error on every frame
/// with a hand and none without one (what the vehicle's tracking controller steers by), and the
/// frame reports the sink's setpoint.
#[test]
fn a_track_follows_the_diver_through_a_dropout_and_ends_after_its_persistence() {
    let persistence =
        diversign_interact::Settings::from_vocabulary(&Vocabulary::load(&data("vocabulary.csv")).unwrap())
            .track_persistence_us as f64
            / 1e6;
    assert!(persistence >= 2.0, "{persistence}");
    let gap = persistence - 1.0;
    let back = 3.0 + gap;
    let mut r = start(&script(&[
        (0.0, 0.5, Shot::Hand("Hold")),
        (0.5, 3.0, Shot::Hand("Tracking")),
        (3.0, back, Shot::Empty),
        (back, back + 0.5, Shot::Hand("Tracking")),
        (back + 0.5, back + 0.5 + persistence + 1.0, Shot::Empty),
    ]));
    r.step(usize::MAX);
    let cmds: Vec<(f64, Command)> = r.commands().into_iter().map(|c| (c.0, c.1)).collect();
    let track = cmds.iter().find(|c| c.1 == Command::Track).unwrap_or_else(|| panic!("{cmds:?}")).0;
    assert!(track > 0.5 && track < 3.0, "{cmds:?}");
    let ends: Vec<f64> = cmds.iter().filter(|c| c.1 == Command::TrackEnd).map(|c| c.0).collect();
    let last_v = round(back + 0.4);
    assert_eq!(ends.len(), 1, "one end, not at the dropout: {cmds:?}");
    assert!(
        ends[0] >= last_v + persistence - 1e-6 && ends[0] <= last_v + persistence + 0.1 + 1e-6,
        "track_end {} after the last V sign at {last_v} + {persistence} s",
        ends[0]
    );
    // Steering: an image error on the V-sign frames of the track, none in the dropout.
    let updates: Vec<(f64, Option<[f32; 2]>)> = r
        .calls()
        .into_iter()
        .filter_map(|c| match c {
            Call::Update(t, e) => Some((round(t), e)),
            _ => None,
        })
        .collect();
    let during = |a: f64, b: f64| updates.iter().filter(move |u| u.0 > a && u.0 < b);
    assert!(during(track, 3.0).count() >= 3 && during(track, 3.0).all(|u| u.1.is_some()), "{updates:?}");
    assert!(during(3.0, back - 0.05).all(|u| u.1.is_none()), "no error without a hand");
    let yaw = r.seen.frames.iter().find(|f| f.0 > track && f.0 < 3.0).unwrap().5;
    assert!(yaw != 0.0, "the sink's setpoint is reported on the frame");
}

/// Every exit leaves the vehicle neutral: the source's end stops the vehicle with that reason; a
/// signal also records a safety hold; an error likewise, with its message; the reason is a typed
/// value, written as the text end.json and the console show.
#[test]
fn every_end_stops_the_vehicle_and_a_stop_is_a_safety_hold() {
    for (stopped, text, hold) in [
        (None, "end of the source", false),
        (Some(EndReason::Signal("SIGTERM".into())), "SIGTERM", true),
        (Some(EndReason::Error("the camera went away".into())), "error: the camera went away", true),
    ] {
        let mut r = start(&script(&[(0.0, 0.5, Shot::Hand("Hold"))]));
        r.step(usize::MAX);
        let e = r.pipeline.finish(stopped.clone(), &mut [&mut r.seen]).unwrap();
        assert_eq!(e.reason.to_string(), text);
        assert_eq!(r.seen.ends, std::slice::from_ref(&e), "the observers heard the end once");
        assert_eq!(e.frames, 5);
        assert_eq!(r.calls().last(), Some(&Call::Stop(0.4, text.to_string())), "the vehicle stopped: {text}");
        let safety: Vec<_> = r.commands().into_iter().filter(|c| c.3.is_some()).collect();
        if hold {
            assert_eq!(safety, [(0.4, Command::Hold, true, Some(format!("stopped by {text}")))]);
        } else {
            assert!(safety.is_empty(), "{safety:?}");
        }
    }
}

/// Controls between frames, as the console and Zenoh send them: a request that cannot be done
/// whole does nothing; recordings start in the first free rec-NNN (a user's folder is never
/// touched), take markers, and end with why; a pause withholds the commands that follow.
#[test]
fn controls_are_all_or_nothing_and_recordings_never_touch_a_users_folder() {
    use diversign_pipeline::control::{ControlRequest, Controller, Operator, Origin};
    let root = std::env::temp_dir().join(format!("diversign-controls-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(root.join("rec-001")).unwrap();
    std::fs::write(root.join("rec-001/mine.txt"), "the user's").unwrap();
    let controller =
        Controller::new(root.clone(), RunInfo { source: "scripted".into(), ..RunInfo::default() });
    // (The Hold goes on after the pause: the logic restarts at a handover, and the diver
    // authorises again while paused.)
    let mut r = start(&script(&[(0.0, 1.0, Shot::Hand("Hold")), (1.0, 3.0, Shot::Hand("Diving"))]));
    let mut rec = None;
    let ask = |r: &mut Run, rec: &mut Option<_>, controls: Vec<Operator>| {
        let (req, answer) = ControlRequest::new(controls, Origin::Console);
        let log = controller.apply(None, vec![req], &mut r.pipeline, rec);
        (answer.try_recv().unwrap(), log)
    };
    r.step(5);
    // A marker while not recording: refused, and the pause asked with it is not done either.
    let (a, log) = ask(&mut r, &mut rec, vec![Operator::Pause(true), Operator::Mark("buddy".into())]);
    assert_eq!(
        a,
        Err("not recording: start a recording to write a marker (nothing in this request was done)".into())
    );
    assert!(log.is_empty() && !r.pipeline.paused());
    let (a, log) = ask(&mut r, &mut rec, vec![Operator::Record(true), Operator::Mark("diver OK".into())]);
    let dir = root.join("rec-002");
    let done = a.unwrap();
    assert_eq!(
        done["done"],
        serde_json::json!([format!("recording into {}", dir.display()), "marker at 0.40 s"])
    );
    assert_eq!(log, [format!("recording into {} from 0.40 s", dir.display())]);
    assert_eq!(std::fs::read_to_string(root.join("rec-001/mine.txt")).unwrap(), "the user's");
    let (a, _) = ask(&mut r, &mut rec, vec![Operator::Pause(true)]);
    assert_eq!(a.unwrap()["done"][0], "gesture control paused: the vehicle is neutral");
    r.step(usize::MAX);
    let (a, log) = ask(&mut r, &mut rec, vec![Operator::Record(false)]);
    assert_eq!(a.unwrap()["done"][0], format!("recording stopped ({})", dir.display()));
    assert!(log[0].starts_with(&format!("recording into {} stopped at", dir.display())), "{log:?}");
    assert!(rec.is_none());
    let end: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("end.json")).unwrap()).unwrap();
    assert_eq!(end["reason"], EndReason::RecordingStopped.to_string());
    let marks = std::fs::read_to_string(dir.join("marks.jsonl")).unwrap();
    assert_eq!(marks.trim(), r#"{"t":0.4,"mark":"diver OK"}"#);
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("config.json")).unwrap()).unwrap();
    assert_eq!(
        (config["source"].as_str(), config["started_by"].as_str()),
        (Some("scripted"), Some("console"))
    );
    assert!(
        r.commands().iter().any(|c| c.1 == Command::Descend && !c.2),
        "the descend after the pause is withheld"
    );
    let _ = std::fs::remove_dir_all(&root);
}

/// An observer that fails on its `n`-th frame (a disk that filled up).
struct FailAt(usize);

impl Observer for FailAt {
    fn frame(&mut self, _: &FrameEvent) -> Result<(), PipelineError> {
        self.0 -= 1;
        if self.0 == 0 {
            return Err(PipelineError::Output("disk full".into()));
        }
        Ok(())
    }
}

/// An outlet that hands the drive one scripted control request before a given frame.
struct Asks {
    frames: usize,
    at: usize,
    controls: Vec<diversign_pipeline::control::Operator>,
    answer: Option<std::sync::mpsc::Receiver<Result<serde_json::Value, String>>>,
}

impl Observer for Asks {
    fn frame(&mut self, _: &FrameEvent) -> Result<(), PipelineError> {
        self.frames += 1;
        Ok(())
    }
}

impl diversign_pipeline::session::Outlet for Asks {
    fn take_controls(&mut self) -> Vec<diversign_pipeline::control::ControlRequest> {
        if self.frames != self.at || self.answer.is_some() {
            return Vec::new();
        }
        let (req, rx) = diversign_pipeline::control::ControlRequest::new(
            std::mem::take(&mut self.controls),
            diversign_pipeline::control::Origin::Console,
        );
        self.answer = Some(rx);
        vec![req]
    }
}

/// The drive loop as `run` uses it: a stop ends the run with its reason and a safety hold; an
/// outlet's control is applied between frames; an error mid-run finishes the run like a stop
/// (every other observer hears the end, with why) and is then returned.
#[test]
fn a_drive_ends_on_a_stop_applies_controls_and_finishes_an_error_like_a_stop() {
    use diversign_pipeline::control::{Controller, Operator};
    use diversign_pipeline::session::{drive, Drive};
    let mut r = start(&script(&[(0.0, 0.5, Shot::Hand("Hold")), (0.5, 3.0, Shot::Hand("Diving"))]));
    let calls = std::cell::Cell::new(0);
    let stop = || {
        calls.set(calls.get() + 1);
        (calls.get() > 12).then(|| EndReason::Signal("SIGTERM".into()))
    };
    let controller = Controller::new(std::env::temp_dir().join("diversign-drive-unused"), RunInfo::default());
    let mut asks = Asks { frames: 0, at: 5, controls: vec![Operator::Pause(true)], answer: None };
    let mut rec = None;
    let mut log = Vec::new();
    let end = {
        let mut d = Drive {
            observers: vec![&mut r.seen],
            recorder: &mut rec,
            outlets: vec![&mut asks],
            controller: Some(&controller),
        };
        drive(&mut r.pipeline, &mut d, &stop, &mut |l| log.push(l)).unwrap()
    };
    assert_eq!((end.reason.clone(), end.frames), (EndReason::Signal("SIGTERM".into()), 12));
    assert_eq!(
        log,
        [
            "control: gesture control paused (vehicle neutral) at 0.40 s by the operator (console)",
            "stopped by a signal (SIGTERM) after 12 frames; finishing the outputs"
        ]
    );
    assert_eq!(
        asks.answer.unwrap().try_recv().unwrap().unwrap()["done"][0],
        "gesture control paused: the vehicle is neutral"
    );
    assert!(r.pipeline.paused(), "the control was applied");
    let last = r.seen.commands.last().unwrap();
    assert_eq!((last.command, last.safety.as_deref()), (Command::Hold, Some("stopped by SIGTERM")));

    let mut r = start(&script(&[(0.0, 1.0, Shot::Hand("Hold"))]));
    let mut fail = FailAt(4);
    let mut log = Vec::new();
    let e = {
        let mut d = Drive {
            observers: vec![&mut r.seen, &mut fail],
            recorder: &mut rec,
            outlets: vec![],
            controller: None,
        };
        drive(&mut r.pipeline, &mut d, &|| None, &mut |l| log.push(l)).unwrap_err()
    };
    assert_eq!(e.to_string(), "disk full");
    assert_eq!(log, ["error: disk full; the vehicle is sent neutral and the outputs finished"]);
    assert_eq!(r.seen.ends.len(), 1, "the end is heard once");
    assert_eq!(r.seen.ends[0].reason, EndReason::Error("disk full".into()));
    assert_eq!(
        r.calls().last(),
        Some(&Call::Stop(0.3, "error: disk full".into())),
        "the vehicle told to stop, with why"
    );
}

/// Hands that make perception panic on the `at`-th image (a bug, not an input: nothing the
/// pipeline reads is allowed to panic, so the only way to get one is to plant it).
struct PanickingHands {
    inner: ScriptedHands,
    at: usize,
    seen: usize,
}

impl Perception for PanickingHands {
    fn process_into(&mut self, image: &RgbImage, out: &mut Vec<HandLandmarks>) -> Result<(), HandsError> {
        self.seen += 1;
        assert!(self.seen < self.at, "a planted panic in perception");
        self.inner.process_into(image, out)
    }
    fn reset(&mut self) {
        self.inner.reset()
    }
    fn request_detection(&mut self) {}
    fn backend_name(&self) -> &str {
        "panicking"
    }
}

/// A panic mid-run, while the vehicle descends: unwinding drops the pipeline, which stops the
/// vehicle (neutral, released) with the reason, after the descend and nothing after it.
#[test]
fn a_panic_mid_run_leaves_the_vehicle_stopped() {
    let timeline = script(&[(0.0, 0.5, Shot::Hand("Hold")), (0.5, 3.0, Shot::Hand("Diving"))]);
    // Perception panics on the 20th image (1.9 s).
    let r = start_with(&timeline, |h| Box::new(PanickingHands { inner: h, at: 20, seen: 0 }));
    let calls = r.calls.clone();
    let mut p = r.pipeline;
    let outcome =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || while p.step(&mut []).unwrap() {}));
    assert!(outcome.is_err(), "the planted panic happened");
    let calls = calls.lock().unwrap().clone();
    let descend =
        calls.iter().position(|c| matches!(c, Call::Command(_, Command::Descend))).expect("descended");
    let stop = calls.iter().position(|c| matches!(c, Call::Stop(..))).expect("stopped");
    assert!(descend < stop, "{calls:?}");
    assert_eq!(calls[stop], Call::Stop(1.8, "the run was cut short (a panic or an unhandled error)".into()));
    assert!(calls[stop + 1..].iter().all(|c| !matches!(c, Call::Command(..))), "{calls:?}");
}
