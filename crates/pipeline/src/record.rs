//! The recording schema, one set of serde structs for writing (here) and reading (a replay reads
//! `recognitions.jsonl` through `diversign_eval::log`, which takes `t`, `label`, `session`,
//! `candidate` and `gate_ratio` of these records), and the recorder: an [`Observer`] that
//! appends and flushes one record per line.
//!
//! - `recognitions.jsonl`: one [`RecognitionRecord`] per frame (the replay format);
//! - `commands.jsonl`: one [`CommandRecord`] per command (a `safety` field for the stall hold and
//!   a stop; `sent: false` while gesture control was paused or the vehicle not the diver's;
//!   `delivery` what became of it when issued, with `why`);
//! - `states.jsonl`: one [`StateRecord`] per frame (the logic's state, the setpoint, the pose; on
//!   a MAVLink vehicle its status too: control, link, armed, modes, telemetry, alarms, and what
//!   became of the newest commands);
//! - `marks.jsonl`: operator's markers ([`MarkRecord`]);
//! - `config.json` at the start, `end.json` at the end ([`EndRecord`]).

use crate::{CommandEvent, EndEvent, FrameEvent, Observer, PipelineError};
use diversign_hands::landmark::HandLandmarks;
use diversign_interact::StateView;
use diversign_vehicle::{Setpoint, VehicleStatus};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::Path;

/// One frame of `recognitions.jsonl`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RecognitionRecord {
    /// Seconds on the source's clock.
    pub t: f64,
    /// The label handed to the logic.
    pub label: String,
    /// Distance to the nearest reference of the decided class.
    pub distance: Option<f64>,
    /// Vote margin.
    pub margin: Option<u32>,
    /// The decided class (accepted or not).
    pub candidate: Option<String>,
    /// Distance over the class's gates (≤ 1 accepted).
    pub gate_ratio: Option<f64>,
    /// The frame's name.
    pub frame: String,
    /// What was wrong with a frame that was decoded anyway.
    pub damaged: Option<String>,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// The hands, in the shape of MediaPipe's reference files.
    pub hands: Vec<Value>,
    /// Box of the hands used, pixels.
    pub bbox: Option<[f32; 4]>,
    /// Stage times, ms.
    pub timings_ms: TimingsRecord,
    /// The frame was conditioned for water before perception (absent: it was not).
    #[serde(skip_serializing_if = "is_false", default)]
    pub enhanced: bool,
}

/// Stage times of one frame in `recognitions.jsonl`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TimingsRecord {
    /// Hands.
    pub hands: f64,
    /// Recognition.
    pub recognize: f64,
}

/// One line of `commands.jsonl`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CommandRecord {
    /// Seconds.
    pub t: f64,
    /// The command's name.
    pub command: String,
    /// Session (always null in a live recording; replays fill it).
    pub session: Option<Value>,
    /// Why, for a safety command.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub safety: Option<String>,
    /// False while gesture control was paused or the vehicle not the diver's (logged, not sent).
    #[serde(skip_serializing_if = "is_true", default = "yes")]
    pub sent: bool,
    /// What became of it when issued: `sent`, `pending` (a mode request: its answer is in the
    /// states' `vehicle.deliveries`), `withheld`, … (absent in recordings made before it existed).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub delivery: Option<String>,
    /// Why, when withheld or refused.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub why: Option<String>,
}

fn is_true(b: &bool) -> bool {
    *b
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn yes() -> bool {
    true
}

/// One line of `states.jsonl`.
#[derive(Clone, Debug, Serialize)]
pub struct StateRecord<'a> {
    /// Seconds.
    pub t: f64,
    /// The logic's state.
    pub state: StateView<'a>,
    /// The setpoint in force.
    pub setpoint: Setpoint,
    /// The vehicle's pose, when known.
    pub pose: Option<[f32; 4]>,
    /// A MAVLink vehicle's status (absent for the simulator and the log).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<&'a VehicleStatus>,
    /// Gesture control was paused (by the operator, or the pilot took over), and why.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paused: Option<&'a str>,
}

/// An operator's marker (`marks.jsonl`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MarkRecord {
    /// Seconds on the source's clock (the last frame's).
    pub t: f64,
    /// The text.
    pub mark: String,
}

/// `end.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct EndRecord {
    /// The last frame's time, seconds.
    pub t: f64,
    /// Why the run ended.
    pub reason: String,
    /// Frames processed.
    pub frames: usize,
    /// The neutral setpoint the vehicle was left with.
    pub setpoint: Setpoint,
    /// Commands issued.
    pub commands: usize,
}

/// A distance or ratio as recorded and published: four decimals.
pub fn round4(v: f32) -> f64 {
    (v as f64 * 1e4).round() / 1e4
}

/// One frame as its `recognitions.jsonl` record; `hand` turns a hand into its JSON.
pub fn recognition_record(f: &FrameEvent, hand: &dyn Fn(&HandLandmarks) -> Value) -> RecognitionRecord {
    let d = f.prediction.decision;
    RecognitionRecord {
        t: f.t.secs(),
        label: f.label_name.to_string(),
        distance: d.map(|d| round4(d.distance)),
        margin: d.map(|d| d.margin),
        candidate: f.candidate.map(str::to_string),
        gate_ratio: d.map(|d| round4(d.gate_ratio)),
        frame: f.name.to_string(),
        damaged: f.image.and(f.problem).map(str::to_string),
        width: f.size.0,
        height: f.size.1,
        hands: f.hands.iter().map(hand).collect(),
        bbox: f.prediction.bbox,
        timings_ms: TimingsRecord { hands: f.timings.hands, recognize: f.timings.recognize },
        enhanced: f.enhanced.is_some(),
    }
}

/// A command as its `commands.jsonl` record.
pub fn command_record(c: &CommandEvent) -> CommandRecord {
    CommandRecord {
        t: c.t.secs(),
        command: c.command.as_str().to_string(),
        session: None,
        safety: c.safety.clone(),
        sent: c.sent,
        delivery: Some(c.delivery.as_str().to_string()),
        why: c.why.clone(),
    }
}

/// The end of a run as its `end.json`.
pub fn end_record(e: &EndEvent) -> EndRecord {
    EndRecord {
        t: e.t.secs(),
        reason: e.reason.to_string(),
        frames: e.frames,
        setpoint: e.setpoint,
        commands: e.commands,
    }
}

fn out(e: std::io::Error) -> PipelineError {
    PipelineError::Output(e.to_string())
}

/// Records a run into a folder.
pub struct Recorder {
    rec: diversign_media::Recorder,
    hand: Box<dyn Fn(&HandLandmarks) -> Value + Send>,
    /// Whether frames are being recorded (the console can stop and start).
    pub active: bool,
    /// end.json is written.
    ended: bool,
    /// The last frame's time, the frames and commands seen (for an end.json written on drop).
    last: (f64, usize, usize),
}

impl Recorder {
    /// Creates the recording in `dir` (new or empty) with `config`; `hand` turns a hand into its
    /// JSON.
    pub fn create(
        dir: &Path,
        config: &Value,
        hand: Box<dyn Fn(&HandLandmarks) -> Value + Send>,
    ) -> Result<Recorder, PipelineError> {
        let rec = diversign_media::Recorder::create(dir, config)
            .map_err(|e| PipelineError::Output(format!("recording into {}: {e}", dir.display())))?;
        Ok(Recorder { rec, hand, active: true, ended: false, last: (0.0, 0, 0) })
    }

    /// The recording's folder.
    pub fn dir(&self) -> &Path {
        self.rec.dir()
    }

    /// Writes an operator's marker.
    pub fn mark(&mut self, t: f64, text: &str) -> Result<(), PipelineError> {
        let v = serde_json::to_value(MarkRecord { t, mark: text.to_string() })
            .map_err(|e| PipelineError::Output(e.to_string()))?;
        self.rec.mark(&v).map_err(out)
    }
}

fn json<T: Serialize>(v: &T) -> Result<Value, PipelineError> {
    serde_json::to_value(v).map_err(|e| PipelineError::Output(e.to_string()))
}

impl Observer for Recorder {
    fn frame(&mut self, f: &FrameEvent) -> Result<(), PipelineError> {
        self.last = (f.t.secs(), f.index + 1, self.last.2 + f.commands.len());
        if !self.active {
            return Ok(());
        }
        for c in f.commands {
            self.rec.command(&json(&command_record(c))?).map_err(out)?;
        }
        self.rec.recognition(&json(&recognition_record(f, &*self.hand))?).map_err(out)?;
        let st = StateRecord {
            t: f.t.secs(),
            state: f.state.clone(),
            setpoint: f.setpoint,
            pose: f.pose,
            vehicle: (f.vehicle.kind == "mavlink").then_some(&f.vehicle),
            paused: f.paused.then(|| f.paused_why.unwrap_or("paused")),
        };
        self.rec.state(&json(&st)?).map_err(out)
    }

    fn command(&mut self, c: &CommandEvent) -> Result<(), PipelineError> {
        self.rec.command(&json(&command_record(c))?).map_err(out)
    }

    fn end(&mut self, e: &EndEvent) -> Result<(), PipelineError> {
        self.ended = true;
        self.rec.end(&json(&end_record(e))?).map_err(out)
    }
}

impl Drop for Recorder {
    /// A recording dropped before its end (a panic unwinding) still says how it ended.
    fn drop(&mut self) {
        if !self.ended {
            let (t, frames, commands) = self.last;
            let e = EndRecord {
                t,
                reason: "the run was cut short (a panic or an unhandled error): the vehicle was sent \
                         neutral"
                    .into(),
                frames,
                setpoint: Setpoint::default(),
                commands,
            };
            if let Ok(v) = serde_json::to_value(e) {
                let _ = self.rec.end(&v);
            }
        }
    }
}
