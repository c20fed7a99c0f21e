//! The wire schema: one set of serde types for every message a run emits, written by the
//! recorder (`recognitions.jsonl`, `commands.jsonl`, `states.jsonl`, `end.json`), the console
//! (`/api/state`, its events) and the Zenoh publisher (`diversign/NAME/…`), and read back typed by
//! the shore watcher and tests. A field means the same thing, has the same name and the same
//! rounding wherever it appears:
//!
//! - `frame` is the frame's 0-based index in the run, `name` the frame's own name (a file, or
//!   `frame N` of a stream);
//! - `candidate` is the class the recognizer's decision was about (accepted or not);
//! - distances, gates and ratios have four decimals, boxes a tenth of a pixel, stage times a
//!   microsecond.
//!
//! The recording keeps each hand's landmarks ([`Recognition::new`]); the console and Zenoh carry
//! only the boxes ([`Recognition::boxes`]).

use crate::{CommandEvent, EndEvent, FrameEvent};
use diversign_hands::landmark::HandLandmarks;
pub use diversign_interact::PhaseName;
use diversign_interact::StateView;
use diversign_recognize::Hand;
use diversign_vehicle::{Setpoint, VehicleStatus};
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// A distance or ratio as recorded and published: four decimals.
pub fn round4(v: f32) -> f64 {
    (v as f64 * 1e4).round() / 1e4
}

/// A time in ms as recorded and published: to the microsecond.
pub fn round3(ms: f64) -> f64 {
    (ms * 1e3).round() / 1e3
}

/// A length in pixels as recorded and published: to a tenth of a pixel.
pub fn round1(v: f32) -> f64 {
    (v as f64 * 10.0).round() / 10.0
}

/// A box in pixels as recorded and published: to a tenth of a pixel.
pub fn round_box(b: [f32; 4]) -> [f64; 4] {
    b.map(round1)
}

/// The box of a hand in pixels `[x0, y0, x1, y1]`, to a tenth of a pixel (landmarks are
/// normalised to the frame).
pub fn hand_box(p: &[[f32; 3]; 21], size: (u32, u32)) -> [f64; 4] {
    round_box(Hand { points: *p }.bbox_px(size.0, size.1))
}

/// A `null` read as the type's default.
fn null_as_default<'de, D: serde::Deserializer<'de>, T: Default + Deserialize<'de>>(
    d: D,
) -> Result<T, D::Error> {
    Ok(Option::<T>::deserialize(d)?.unwrap_or_default())
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn yes() -> bool {
    true
}

/// A person in view on a frame where no hand is found (a diver whose hands are gloved in black,
/// too small or hidden): what the person detector saw.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct PersonSample {
    /// The detector's score (0.5–1).
    pub score: f64,
    /// The diameter of the circle around the whole body, pixels (a tenth of a pixel).
    pub body_px: f64,
}

impl PersonSample {
    /// What perception reported.
    pub fn new(p: &diversign_hands::pose::PersonSeen) -> PersonSample {
        PersonSample { score: round4(p.score), body_px: round1(p.body_px) }
    }
}

/// One hand of a [`Recognition`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct HandSample {
    /// Its box in pixels, `[x0, y0, x1, y1]`.
    #[serde(rename = "box")]
    pub bbox: [f64; 4],
    /// `Left` or `Right` as MediaPipe reports it (it assumes a mirrored image); recordings only.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub handedness: Option<String>,
    /// Score of that handedness; recordings only.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub handedness_score: Option<f32>,
    /// 21 image-normalised landmarks (x, y; z relative depth on the scale of x); recordings only.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub landmarks: Option<Vec<[f32; 3]>>,
    /// 21 world landmarks, metres; recordings only.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub world_landmarks: Option<Vec<[f32; 3]>>,
    /// The landmark model's hand presence score; recordings only.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub presence: Option<f32>,
    /// The region the landmarks were computed in (image-normalised centre and size, rotation in
    /// radians); recordings only.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub roi: Option<RoiSample>,
}

/// The region a hand's landmarks were computed in.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
pub struct RoiSample {
    /// Centre x over the image width.
    pub x_center: f32,
    /// Centre y over the image height.
    pub y_center: f32,
    /// Width over the image width.
    pub width: f32,
    /// Height over the image height.
    pub height: f32,
    /// Rotation, radians.
    pub rotation: f32,
}

impl HandSample {
    /// A hand known by its box only (what the console and Zenoh carry).
    pub fn boxed(bbox: [f64; 4]) -> HandSample {
        HandSample {
            bbox,
            handedness: None,
            handedness_score: None,
            landmarks: None,
            world_landmarks: None,
            presence: None,
            roi: None,
        }
    }

    /// A hand found in a frame of `size` pixels, with its landmarks.
    pub fn new(h: &HandLandmarks, size: (u32, u32)) -> HandSample {
        HandSample {
            bbox: hand_box(&h.landmarks, size),
            handedness: Some(h.handedness.to_string()),
            handedness_score: Some(h.handedness_score),
            landmarks: Some(h.landmarks.to_vec()),
            world_landmarks: Some(h.world_landmarks.to_vec()),
            presence: Some(h.presence),
            roi: Some(RoiSample {
                x_center: h.roi.x_center,
                y_center: h.roi.y_center,
                width: h.roi.width,
                height: h.roi.height,
                rotation: h.roi.rotation,
            }),
        }
    }
}

/// Stage times of one frame, ms.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct TimingsSample {
    /// Hands (palm detection, landmarks, tracking).
    pub hands: f64,
    /// Recognition.
    pub recognize: f64,
}

/// One frame: a `recognitions.jsonl` line, a `…/recognition` sample, the frame part of the
/// console's state.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Recognition {
    /// Seconds on the run's clock.
    pub t: f64,
    /// The frame's index in the run, 0-based.
    pub frame: u64,
    /// The frame's name (a file, or `frame N` of a stream).
    #[serde(default)]
    pub name: String,
    /// The label handed to the logic (a gesture, `REJECT`, `NONE`).
    pub label: String,
    /// The class the recognizer's decision was about (accepted or not).
    #[serde(default)]
    pub candidate: Option<String>,
    /// Distance to the nearest reference of that class.
    #[serde(default)]
    pub distance: Option<f64>,
    /// That class's gate (the distance it accepts).
    #[serde(default)]
    pub gate: Option<f64>,
    /// Distance over gate (≤ 1 accepted).
    #[serde(default)]
    pub gate_ratio: Option<f64>,
    /// Vote margin (winner's votes − runner-up's).
    #[serde(default)]
    pub margin: Option<u32>,
    /// Width, pixels.
    #[serde(default)]
    pub width: u32,
    /// Height, pixels.
    #[serde(default)]
    pub height: u32,
    /// The hands found.
    #[serde(default)]
    pub hands: Vec<HandSample>,
    /// Box of the hands the recognizer used, pixels (a tenth of a pixel).
    #[serde(default)]
    pub bbox: Option<[f64; 4]>,
    /// Stage times, ms (to the microsecond).
    #[serde(default)]
    pub timings_ms: TimingsSample,
    /// What was wrong with a frame that was decoded anyway.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub damaged: Option<String>,
    /// The frame was conditioned for water before perception (absent: it was not).
    #[serde(skip_serializing_if = "is_false", default)]
    pub enhanced: bool,
    /// Why the landmark-quality gate made the frame `REJECT` (absent: it did not).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub poor: Option<String>,
    /// No hand is found but a person (a diver) is in view (absent: a hand is found, nobody is
    /// seen, or the person detector is off).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub person: Option<PersonSample>,
}

impl Recognition {
    /// One processed frame, its hands with their landmarks (the recording's line).
    pub fn new(f: &FrameEvent) -> Recognition {
        Recognition::with_hands(f, |h| HandSample::new(h, f.size))
    }

    /// One processed frame, its hands as their boxes only (what the console and Zenoh carry).
    pub fn boxes(f: &FrameEvent) -> Recognition {
        Recognition::with_hands(f, |h| HandSample::boxed(hand_box(&h.landmarks, f.size)))
    }

    fn with_hands(f: &FrameEvent, hand: impl Fn(&HandLandmarks) -> HandSample) -> Recognition {
        let d = f.prediction.decision;
        Recognition {
            t: f.t.secs(),
            frame: f.index as u64,
            name: f.name.to_string(),
            label: f.label_name.to_string(),
            candidate: f.candidate.map(str::to_string),
            distance: d.map(|d| round4(d.distance)),
            gate: d.filter(|d| d.gate_ratio > 0.0).map(|d| round4(d.gate())),
            gate_ratio: d.map(|d| round4(d.gate_ratio)),
            margin: d.map(|d| d.margin),
            width: f.size.0,
            height: f.size.1,
            hands: f.hands.iter().map(hand).collect(),
            bbox: f.prediction.bbox.map(round_box),
            timings_ms: TimingsSample {
                hands: round3(f.timings.hands),
                recognize: round3(f.timings.recognize),
            },
            damaged: f.image.and(f.problem).map(str::to_string),
            enhanced: f.enhanced.is_some(),
            poor: f.prediction.poor.map(|p| p.to_string()),
            person: f.person.as_ref().map(PersonSample::new),
        }
    }
}

/// A command: a `commands.jsonl` line, a `…/command` sample, an item of the console's list.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CommandRecord {
    /// Seconds on the run's clock.
    pub t: f64,
    /// The command (its name on the wire).
    pub command: diversign_core::Command,
    /// Session (always null in a live recording; replays fill it).
    #[serde(default)]
    pub session: Option<Value>,
    /// Why, for a safety command.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub safety: Option<String>,
    /// False while gesture control was paused or the vehicle not the diver's (logged, not sent):
    /// `delivery` is not `withheld`. Kept on the wire for the recordings made before `delivery`
    /// existed, where it is all there is.
    #[serde(default = "yes")]
    pub sent: bool,
    /// What became of it when issued: `sent`, `pending` (a mode request: its answer is in the
    /// vehicle status's `deliveries`), `withheld`, … (absent in recordings made before it existed).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub delivery: Option<diversign_vehicle::sink::Delivery>,
    /// Why, when withheld or refused.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub why: Option<String>,
}

impl CommandRecord {
    /// A command as the pipeline issued it.
    pub fn new(c: &CommandEvent) -> CommandRecord {
        CommandRecord {
            t: c.t.secs(),
            command: c.command,
            session: None,
            safety: c.safety.clone(),
            sent: c.sent,
            delivery: Some(c.delivery),
            why: c.why.clone(),
        }
    }
}

/// The logic's state, as every message carries it.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct LogicState {
    /// `idle`, `authorised`, `confirming`, `tracking`.
    pub phase: PhaseName,
    /// Holding station.
    pub holding: bool,
    /// Authorisation deadline, seconds on the run's clock, when authorised or confirming.
    #[serde(default)]
    pub auth_deadline: Option<f64>,
    /// The gesture being confirmed.
    #[serde(default)]
    pub confirming: Option<String>,
    /// First recognition of the gesture being confirmed, seconds.
    #[serde(default)]
    pub confirming_since: Option<f64>,
    /// Tracking deadline, seconds, when tracking with persistence.
    #[serde(default)]
    pub tracking_until: Option<f64>,
}

impl From<&StateView<'_>> for LogicState {
    fn from(s: &StateView<'_>) -> LogicState {
        LogicState {
            phase: s.phase,
            holding: s.holding,
            auth_deadline: s.auth_deadline,
            confirming: s.confirming.map(str::to_string),
            confirming_since: s.confirming_since,
            tracking_until: s.tracking_until,
        }
    }
}

/// The logic's state with what the operator needs of it: the `…/state` sample (published when it
/// changes), and the state part of the console's state.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Phase {
    /// The logic's state.
    #[serde(flatten)]
    pub state: LogicState,
    /// When the phase ends unless something happens (the authorisation or tracking deadline).
    #[serde(default)]
    pub deadline_s: Option<f64>,
    /// Gesture control is paused (the vehicle neutral, commands logged, not sent): by the
    /// operator, or because the vehicle is not the diver's.
    #[serde(default)]
    pub paused: bool,
    /// Why it is paused.
    #[serde(default)]
    pub paused_why: Option<String>,
}

impl Phase {
    /// The state after a frame.
    pub fn new(f: &FrameEvent) -> Phase {
        Phase {
            state: LogicState::from(&f.state),
            deadline_s: f.state.auth_deadline.or(f.state.tracking_until),
            paused: f.paused,
            paused_why: f.paused_why.map(str::to_string),
        }
    }
}

/// A `…/state` sample: the time and the [`Phase`].
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct StateChange {
    /// Seconds on the run's clock.
    pub t: f64,
    /// The state.
    #[serde(flatten)]
    pub phase: Phase,
}

/// A `…/vehicle` sample.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct VehicleSample {
    /// Seconds on the run's clock.
    pub t: f64,
    /// The setpoint in force.
    pub setpoint: Setpoint,
    /// The vehicle's pose `[north m, east m, depth m, heading rad]`, when known (the simulator).
    #[serde(default)]
    pub pose: Option<[f32; 4]>,
    /// The sink's status.
    pub status: VehicleStatus,
}

/// One line of `states.jsonl`, once per frame.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StateRecord {
    /// Seconds on the run's clock.
    pub t: f64,
    /// The logic's state.
    pub state: LogicState,
    /// The setpoint in force (read as neutral where a shore recording had none yet).
    #[serde(default, deserialize_with = "null_as_default")]
    pub setpoint: Setpoint,
    /// The vehicle's pose, when known.
    #[serde(default)]
    pub pose: Option<[f32; 4]>,
    /// A MAVLink vehicle's status (absent for the simulator and the log).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub vehicle: Option<VehicleStatus>,
    /// Gesture control was paused (by the operator, or the pilot took over), and why.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub paused: Option<String>,
}

impl StateRecord {
    /// The line of a frame.
    pub fn new(f: &FrameEvent) -> StateRecord {
        StateRecord {
            t: f.t.secs(),
            state: LogicState::from(&f.state),
            setpoint: f.setpoint,
            pose: f.pose,
            vehicle: (f.vehicle.kind == "mavlink").then(|| f.vehicle.clone()),
            paused: f.paused.then(|| f.paused_why.unwrap_or("paused").to_string()),
        }
    }

    /// The line a shore watcher makes of the latest state and vehicle samples.
    pub fn heard(t: f64, phase: &Phase, vehicle: &VehicleSample) -> StateRecord {
        StateRecord {
            t,
            state: phase.state.clone(),
            setpoint: vehicle.setpoint,
            pose: vehicle.pose,
            vehicle: (vehicle.status.kind == "mavlink").then(|| vehicle.status.clone()),
            paused: phase.paused.then(|| phase.paused_why.clone().unwrap_or_else(|| "paused".into())),
        }
    }
}

/// An operator's marker (`marks.jsonl`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MarkRecord {
    /// Seconds on the run's clock (the last frame's).
    pub t: f64,
    /// The text.
    pub mark: String,
}

/// The end of a run: `end.json`, the `…/end` sample, the console's `end`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct EndRecord {
    /// The last frame's time, seconds.
    pub t: f64,
    /// Why the run ended.
    pub reason: String,
    /// Frames processed.
    pub frames: usize,
    /// The neutral setpoint the vehicle was left with.
    #[serde(default)]
    pub setpoint: Setpoint,
    /// Commands issued.
    pub commands: usize,
}

impl EndRecord {
    /// The end of a run.
    pub fn new(e: &EndEvent) -> EndRecord {
        EndRecord {
            t: e.t.secs(),
            reason: e.reason.to_string(),
            frames: e.frames,
            setpoint: e.setpoint,
            commands: e.commands,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use diversign_vehicle::control::Control;

    fn round_trip<T: Serialize + for<'de> Deserialize<'de> + PartialEq + std::fmt::Debug>(v: &T) -> String {
        let text = serde_json::to_string(v).unwrap_or_else(|e| panic!("{e}"));
        let back: T = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}: {text}"));
        assert_eq!(&back, v, "{text}");
        text
    }

    #[test]
    fn a_recognition_comes_back_as_it_went() {
        let hand = HandSample {
            bbox: [1.5, 2.0, 30.1, 40.0],
            handedness: Some("Left".into()),
            handedness_score: Some(0.97),
            landmarks: Some(vec![[0.25, 0.5, -0.01]; 21]),
            world_landmarks: Some(vec![[0.01, -0.02, 0.003]; 21]),
            presence: Some(0.99),
            roi: Some(RoiSample { x_center: 0.5, y_center: 0.4, width: 0.3, height: 0.3, rotation: -0.1 }),
        };
        let r = Recognition {
            t: 1.25,
            frame: 7,
            name: "a.jpg".into(),
            label: "REJECT".into(),
            candidate: Some("Hold".into()),
            distance: Some(0.8123),
            gate: Some(0.7),
            gate_ratio: Some(1.1604),
            margin: Some(2),
            width: 640,
            height: 480,
            hands: vec![hand],
            bbox: Some([1.0, 2.0, 3.0, 4.0]),
            timings_ms: TimingsSample { hands: 12.5, recognize: 0.25 },
            damaged: Some("truncated".into()),
            enhanced: true,
            poor: Some("landmarks unsure (handedness 0.81)".into()),
            person: Some(PersonSample { score: 0.8389, body_px: 2566.9 }),
        };
        round_trip(&r);
        let light =
            round_trip(&Recognition { hands: vec![HandSample::boxed([1.5, 2.0, 30.1, 40.0])], ..r.clone() });
        assert!(light.contains(r#""hands":[{"box":[1.5,2.0,30.1,40.0]}]"#), "{light}");
        // Absent optional fields read back as absent.
        let r: Recognition =
            serde_json::from_str(r#"{"t":0.5,"frame":0,"label":"NONE"}"#).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((r.hands.len(), r.candidate, r.enhanced, r.poor, r.person), (0, None, false, None, None));
    }

    #[test]
    fn commands_states_vehicles_and_ends_come_back_as_they_went() {
        let c = CommandRecord {
            t: 2.0,
            command: diversign_core::Command::Ascend,
            session: None,
            safety: None,
            sent: false,
            delivery: Some(diversign_vehicle::sink::Delivery::Withheld),
            why: Some("paused".into()),
        };
        round_trip(&c);
        let old: CommandRecord = serde_json::from_str(r#"{"t":1,"command":"hold","session":null}"#)
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(old.sent, "a line from before `sent` existed was sent");
        // Typed: a command or a delivery the wire does not know is refused, by name.
        let bad =
            serde_json::from_str::<CommandRecord>(r#"{"t":1,"command":"fly"}"#).unwrap_err().to_string();
        assert!(bad.starts_with("unknown variant `fly`, expected one of `hold`, `descend`"), "{bad}");
        let bad = serde_json::from_str::<CommandRecord>(r#"{"t":1,"command":"hold","delivery":"lost"}"#)
            .unwrap_err()
            .to_string();
        assert!(bad.starts_with("unknown variant `lost`, expected one of `sent`, `pending`"), "{bad}");
        let st = LogicState {
            phase: PhaseName::Confirming,
            holding: true,
            auth_deadline: Some(6.0),
            confirming: Some("Surfacing".into()),
            confirming_since: Some(1.5),
            tracking_until: None,
        };
        let ch = StateChange {
            t: 1.6,
            phase: Phase {
                state: st.clone(),
                deadline_s: Some(6.0),
                paused: true,
                paused_why: Some("operator".into()),
            },
        };
        let text = round_trip(&ch);
        assert!(text.starts_with(r#"{"t":1.6,"phase":"confirming","holding":true"#), "flattened: {text}");
        let status = VehicleStatus {
            kind: "mavlink".into(),
            mode: "ALT_HOLD".into(),
            control: Control::Diver,
            armed: Some(true),
            depth_m: Some(3.2),
            alarms: vec!["x".into()],
            ..VehicleStatus::default()
        };
        let v = VehicleSample {
            t: 1.6,
            setpoint: Setpoint { surge: 0.5, ..Setpoint::default() },
            pose: None,
            status,
        };
        round_trip(&v);
        let rec = StateRecord::heard(1.6, &ch.phase, &v);
        assert_eq!(rec.paused.as_deref(), Some("operator"));
        round_trip(&rec);
        round_trip(&EndRecord {
            t: 9.0,
            reason: "end of the source".into(),
            frames: 90,
            setpoint: Setpoint::default(),
            commands: 3,
        });
        round_trip(&MarkRecord { t: 1.0, mark: "buddy in view".into() });
    }
}
