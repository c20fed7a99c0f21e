//! The wire schema: one set of serde types for every message a run emits and every file record it
//! writes — the recording (`config.json`, `recognitions.jsonl`, `commands.jsonl`, `states.jsonl`,
//! `marks.jsonl`, `end.json`), the console (`/api/state`, its events) and the Zenoh publisher
//! (`diversign/NAME/…`) — and that the replay, the report, the console's recording browser and the
//! shore watcher read back. It sits below every writer (pipeline, console, zenoh) and every reader
//! (eval, console, zenoh), above the crates whose types a record carries (core's commands,
//! interact's phases, vehicle's setpoints and status, recognize's quality gate). A field means the
//! same thing, has the same name and the same rounding wherever it appears:
//!
//! - `frame` is the frame's 0-based index in the run, `name` the frame's own name (a file, or
//!   `frame N` of a stream);
//! - `candidate` is the class the recognizer's decision was about (accepted or not);
//! - distances, gates and ratios have four decimals, boxes a tenth of a pixel, stage times a
//!   microsecond.
//!
//! The recording keeps each hand's landmarks; the console and Zenoh carry only the boxes
//! ([`HandSample::boxed`]). What a frame, a command or an end was in the running pipeline becomes
//! a record in `diversign_pipeline::wire`, which owns those events.

mod end;
mod replay;
mod run;

pub use diversign_interact::PhaseName;
use diversign_interact::StateView;
pub use diversign_vehicle::sink::Delivery;
use diversign_vehicle::{Setpoint, SinkKind, VehicleStatus};
pub use end::{EndReason, EndRecord, HeardByWatch};
pub use replay::{HandsSeen, LabelLine, ReplayCommand, ReplayState, SessionLine};
pub use run::{GestureCard, RunInfo};
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// The recording's files, by name.
pub mod files {
    /// The run's description ([`crate::RunInfo`]).
    pub const CONFIG: &str = "config.json";
    /// One [`crate::Recognition`] per frame.
    pub const RECOGNITIONS: &str = "recognitions.jsonl";
    /// One [`crate::CommandRecord`] per command.
    pub const COMMANDS: &str = "commands.jsonl";
    /// One [`crate::StateRecord`] per frame.
    pub const STATES: &str = "states.jsonl";
    /// One [`crate::MarkRecord`] per operator's marker.
    pub const MARKS: &str = "marks.jsonl";
    /// The [`crate::EndRecord`].
    pub const END: &str = "end.json";
}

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

/// An `f32` of a record as the file shows it, read as an `f64` (widened, 3.2 would be
/// 3.200000047): the shortest decimal that is the `f32`, as JSON writes it.
pub fn as_written(v: f32) -> f64 {
    v.to_string().parse().unwrap_or(v as f64)
}

/// A box in pixels as recorded and published: to a tenth of a pixel.
pub fn round_box(b: [f32; 4]) -> [f64; 4] {
    b.map(round1)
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
    pub delivery: Option<Delivery>,
    /// Why, when withheld or refused.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub why: Option<String>,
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
    /// The line of the logic's `state` and the vehicle at `t`: a vehicle's status kept only for a
    /// MAVLink vehicle, and when gesture control is `paused`, why (`paused` when nobody said).
    pub fn of(
        t: f64,
        state: LogicState,
        setpoint: Setpoint,
        pose: Option<[f32; 4]>,
        status: &VehicleStatus,
        paused: bool,
        why: Option<&str>,
    ) -> StateRecord {
        StateRecord {
            t,
            state,
            setpoint,
            pose,
            vehicle: (status.kind == SinkKind::Mavlink).then(|| status.clone()),
            paused: paused.then(|| why.unwrap_or("paused").to_string()),
        }
    }

    /// The line a shore watcher makes of the latest state and vehicle samples.
    pub fn heard(t: f64, phase: &Phase, vehicle: &VehicleSample) -> StateRecord {
        let v = vehicle;
        StateRecord::of(
            t,
            phase.state.clone(),
            v.setpoint,
            v.pose,
            &v.status,
            phase.paused,
            phase.paused_why.as_deref(),
        )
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
            delivery: Some(Delivery::Withheld),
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
            kind: diversign_vehicle::SinkKind::Mavlink,
            mode: diversign_vehicle::ArduMode::AltHold,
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
            reason: EndReason::EndOfSource,
            frames: 90,
            setpoint: Setpoint::default(),
            commands: 3,
            heard_by_watch: None,
        });
        round_trip(&MarkRecord { t: 1.0, mark: "buddy in view".into() });
    }
}
