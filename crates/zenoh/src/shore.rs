//! What a shore-side watcher keeps of one vehicle: the samples it hears written back in the
//! recording's own schema (`recognitions.jsonl`, `commands.jsonl`, `states.jsonl`, `config.json`,
//! `end.json`: the same `diversign_pipeline::wire` types), so that `replay` and `report` read a
//! session recorded from the shore; the compact status line `watch` prints; and the [`Fleet`]:
//! every vehicle heard, whether a vehicle heard again is the same run or a new one, when a
//! recording starts and ends, and the one control `watch --control` sends, told to its owner as
//! [`Event`]s.

use crate::publish::Topic;
use crate::watch::{Heard, Message, Watcher};
use crate::ZenohError;
use diversign_pipeline::wire::{
    CommandRecord, EndRecord, HeardByWatch, Phase, Recognition, StateRecord, VehicleSample,
};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// One vehicle as the watcher knows it.
#[derive(Default)]
pub struct Vehicle {
    /// Its name (`diversign/NAME/…`).
    pub name: String,
    /// Its liveliness token is there.
    pub up: bool,
    /// Its run said it ended (an `end` sample).
    pub ended: bool,
    /// The run the samples belong to (`run` of its `info`), when known.
    pub run: Option<String>,
    /// Frames heard.
    pub frames: u64,
    /// Commands heard.
    pub commands: u64,
    /// Recognitions of this run went back in time: two runs publish under one name.
    pub interleaved: bool,
    /// Frames heard of the current run, and the first one's number.
    run_frames: u64,
    first_frame: Option<u64>,
    last_t: Option<f64>,
    /// The recording, with `--record`.
    pub recording: Option<diversign_media::Recorder>,
    /// A recording of this run whose files were closed while the vehicle was gone.
    pub suspended: Option<PathBuf>,
    /// When the fleet last heard of it (its count of things heard).
    last_heard: u64,
    /// Its liveliness token was seen at least once.
    seen_up: bool,
    state: Option<Phase>,
    vehicle: Option<VehicleSample>,
    recognition: Option<Recognition>,
    last_command: Option<(f64, diversign_core::Command)>,
    recent_t: std::collections::VecDeque<f64>,
}

/// The first free folder for `name` under `root`: `NAME`, then `NAME-2`, `NAME-3`, …
pub fn free_dir(root: &Path, name: &str) -> PathBuf {
    let mut k = 1;
    loop {
        let d = if k == 1 { root.join(name) } else { root.join(format!("{name}-{k}")) };
        if !d.exists() {
            return d;
        }
        k += 1;
    }
}

impl Vehicle {
    /// A vehicle heard for the first time.
    pub fn new(name: &str) -> Vehicle {
        Vehicle { name: name.to_string(), ..Vehicle::default() }
    }

    /// Takes in a message; returns the command it carries, if it is one. Writes it into the
    /// recording when there is one.
    pub fn hear<'m>(&mut self, m: &'m Message) -> std::io::Result<Option<&'m CommandRecord>> {
        match m {
            Message::Recognition(r) => {
                self.frames += 1;
                self.run_frames += 1;
                self.first_frame.get_or_insert(r.frame);
                let t = r.t;
                if self.last_t.is_some_and(|l| t < l) {
                    self.interleaved = true;
                }
                self.last_t = Some(t);
                self.recent_t.push_back(t);
                while self.recent_t.len() > 2 && self.recent_t.front().is_some_and(|f| t - f > 2.0) {
                    self.recent_t.pop_front();
                }
                if let Some(rec) = &mut self.recording {
                    rec.recognition(r)?;
                }
                self.recognition = Some(r.clone());
            }
            Message::Command(c) => {
                self.commands += 1;
                self.last_command = Some((c.t, c.command));
                if let Some(r) = &mut self.recording {
                    r.command(c)?;
                }
                return Ok(Some(c));
            }
            Message::State(s) => {
                self.state = Some(s.phase.clone());
                self.record_state(s.t)?;
            }
            Message::Vehicle(v) => {
                let t = v.t;
                self.vehicle = Some(v.clone());
                self.record_state(t)?;
            }
            Message::End(e) => {
                self.ended = true;
                if let Some(mut r) = self.recording.take() {
                    let heard = HeardByWatch {
                        frames: self.run_frames,
                        first_frame: self.first_frame,
                        missing: self.missing(e),
                    };
                    r.end(&EndRecord { heard_by_watch: Some(heard), ..e.clone() })?;
                }
            }
            Message::ControlResult(_) => {}
        }
        Ok(None)
    }

    /// A `states.jsonl` line from the latest state and vehicle samples, once both were heard.
    fn record_state(&mut self, t: f64) -> std::io::Result<()> {
        if let (Some(r), Some(p), Some(v)) = (&mut self.recording, &self.state, &self.vehicle) {
            r.state(&StateRecord::heard(t, p, v))?;
        }
        Ok(())
    }

    /// Closes its recording, open or closed while it was gone; returns the recording's folder.
    fn close_recording(&mut self) -> Option<PathBuf> {
        self.recording.take().map(|r| r.dir().to_path_buf()).or(self.suspended.take())
    }

    /// A new run begins under this name: its own counts start again.
    pub fn new_run(&mut self) {
        self.ended = false;
        self.interleaved = false;
        self.run_frames = 0;
        self.first_frame = None;
        self.last_t = None;
    }

    /// Frames the run says it had that this watcher did not hear (it joined late, or a link
    /// was down), once the run has ended.
    pub fn missing(&self, end: &EndRecord) -> u64 {
        (end.frames as u64).saturating_sub(self.run_frames)
    }

    /// Frames a second over the last two seconds of the run's clock.
    pub fn fps(&self) -> Option<f64> {
        let (a, b) = (self.recent_t.front()?, self.recent_t.back()?);
        (b > a).then(|| (self.recent_t.len() - 1) as f64 / (b - a))
    }

    /// The compact status line.
    pub fn status(&self) -> String {
        let mut s = format!("{}: ", self.name);
        s += match (self.up, self.ended) {
            (_, true) => "ended",
            (true, _) => "up",
            (false, _) => "gone",
        };
        if let Some(r) = &self.recognition {
            s += &format!(", t {:.1} s", r.t);
        }
        if let Some(p) = &self.state {
            s += &format!(", {}", p.state.phase);
            if let Some(d) = p.deadline_s {
                s += &format!(" until {d:.1} s");
            }
            if p.paused {
                s += " (paused)";
            }
        }
        if let Some(r) = &self.recognition {
            s += &format!(", {}", r.label);
            match (r.distance, r.gate) {
                (Some(d), Some(g)) => s += &format!(" {d:.2}/{g:.2}"),
                (Some(d), None) => s += &format!(" {d:.2}"),
                _ => {}
            }
            let n = r.hands.len();
            s += &format!(", {n} hand{}", if n == 1 { "" } else { "s" });
        }
        if let Some(f) = self.fps() {
            s += &format!(", {f:.1} fps");
        }
        if let Some(v) = &self.vehicle {
            let vs = &v.status;
            s += &format!(", {}", vs.reported_mode.as_deref().unwrap_or(vs.mode.name()));
            if vs.armed == Some(true) {
                s += " armed";
            }
        }
        match &self.last_command {
            Some((t, c)) => s += &format!(", last {c} at {t:.1} s"),
            None => s += ", no command yet",
        }
        let plural = |n: u64| if n == 1 { "" } else { "s" };
        s += &format!(
            " ({} frame{}, {} command{} heard)",
            self.frames,
            plural(self.frames),
            self.commands,
            plural(self.commands)
        );
        if let Some(r) = &self.recording {
            s += &format!(" → {}", r.dir().display());
        }
        s
    }
}

/// What a watcher does for the fleet: ask a vehicle what it runs, send it a control.
pub trait Shore {
    /// The vehicle's `info` (its description and `run` id), if it answers: as it came, untyped,
    /// because the vehicle may run another version of diversign, whose description this build's
    /// [`RunInfo`](diversign_pipeline::wire::RunInfo) must neither fill in with its own defaults nor refuse.
    fn info(&self, name: &str) -> Option<Value>;
    /// Publishes a control to the vehicle.
    fn control(&self, name: &str, body: &Value) -> Result<(), ZenohError>;
}

impl Shore for Watcher {
    fn info(&self, name: &str) -> Option<Value> {
        Watcher::info(self, name, Duration::from_secs(2))
    }

    fn control(&self, name: &str, body: &Value) -> Result<(), ZenohError> {
        Watcher::control(self, name, body)
    }
}

/// What the fleet tells its owner.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A line for the operator.
    Note(String),
    /// Something the operator should act on.
    Warning(String),
    /// A command heard.
    Command {
        /// The vehicle.
        name: String,
        /// The command.
        command: CommandRecord,
    },
    /// The answer to a control.
    ControlAnswer {
        /// The vehicle.
        name: String,
        /// Its answer (`ok`, and what was done or `error`).
        answer: Value,
    },
}

/// Every vehicle heard, and what `--record` and `--control` ask of them.
#[derive(Default)]
pub struct Fleet {
    record: Option<PathBuf>,
    control: Option<Value>,
    /// The vehicles, by name.
    pub vehicles: BTreeMap<String, Vehicle>,
    /// The control was sent.
    pub control_sent: bool,
    /// The vehicle's answer to it.
    pub control_answer: Option<Value>,
    /// Vehicles and topics whose unreadable samples were warned about.
    warned: BTreeSet<(String, Topic)>,
    /// The most vehicles followed at once.
    max_vehicles: usize,
    /// New names not followed because `max_vehicles` were.
    pub refused: u64,
    /// Things heard so far (the clock of `Vehicle::last_heard`).
    heard: u64,
    /// Names forgotten to make room (bounded like the vehicles): refused later, they are warned
    /// about again.
    forgotten: BTreeSet<String>,
}

/// The most vehicles a watcher follows at once by default (names come from the network: a
/// stranger publishing under many names must not exhaust memory or file descriptors).
pub const MAX_VEHICLES: usize = 64;

/// One line about a vehicle's `info`: ` (source → condition → vehicle)`.
fn summary(info: &Value) -> String {
    let s = |k: &str| info[k].as_str().unwrap_or("?").to_string();
    format!(" ({} → {} → {})", s("source"), s("condition"), s("vehicle"))
}

/// The run id a vehicle's `info` carries ([`diversign_pipeline::wire::RunInfo::run`]).
fn run_id(info: Option<&Value>) -> Option<String> {
    info.and_then(|i| i["run"].as_str().map(str::to_string))
}

impl Fleet {
    /// A fleet that records each run under `record` (when given) and sends `control` to the
    /// vehicle once it is up (when given).
    pub fn new(record: Option<PathBuf>, control: Option<Value>) -> Fleet {
        Fleet { record, control, max_vehicles: MAX_VEHICLES, ..Fleet::default() }
    }

    /// Follows at most `n` (≥ 1) vehicles at once: a new name beyond them replaces the one heard
    /// of least recently among those gone, or is not followed (said once).
    pub fn with_max_vehicles(mut self, n: usize) -> Fleet {
        self.max_vehicles = n.max(1);
        self
    }

    /// Whether `name` is followed, making room for it when it is new: the vehicle heard of least
    /// recently among those gone (not up, no open recording) is forgotten; with none, the name
    /// is refused (told once).
    fn admit(&mut self, name: &str, events: &mut Vec<Event>) -> bool {
        self.heard += 1;
        if let Some(v) = self.vehicles.get_mut(name) {
            v.last_heard = self.heard;
            return true;
        }
        if self.vehicles.len() >= self.max_vehicles {
            // The one to forget: among those not up now, first those never seen up (a name that
            // only ever sent samples, which no token will ever report gone), then the one heard
            // of least recently; its recording, open or closed, ends cut (said).
            let oldest = self
                .vehicles
                .values()
                .filter(|v| !v.up)
                .min_by_key(|v| (v.seen_up, v.last_heard))
                .map(|v| v.name.clone());
            match oldest {
                Some(o) => {
                    if self.forgotten.len() < self.max_vehicles {
                        self.forgotten.insert(o.clone());
                    }
                    let gone = self.vehicles.remove(&o);
                    let dir = gone.and_then(|mut v| v.close_recording());
                    if let Some(d) = dir {
                        events.push(Event::Note(format!(
                            "{o}: forgotten for {name}; its recording {} ends cut",
                            d.display()
                        )));
                    }
                }
                None => {
                    // Told once, and again for a name that was followed before.
                    if self.refused == 0 || self.forgotten.contains(name) {
                        events.push(Event::Warning(format!(
                            "{} vehicles are followed, the most this watcher follows at once: {name} and any other new name are not (raise --max-vehicles)",
                            self.max_vehicles
                        )));
                        self.forgotten.remove(name);
                    }
                    self.refused += 1;
                    return false;
                }
            }
        }
        let mut v = Vehicle::new(name);
        v.last_heard = self.heard;
        self.vehicles.insert(name.to_string(), v);
        self.forgotten.remove(name);
        true
    }

    /// Takes in what the watcher heard; tells `events` what the owner should know.
    pub fn hear(&mut self, shore: &dyn Shore, h: Heard, events: &mut Vec<Event>) -> Result<(), ZenohError> {
        match h {
            Heard::Up(name) => {
                if !self.admit(&name, events) {
                    return Ok(());
                }
                self.up(shore, name, events)
            }
            Heard::Down(name) => {
                if let Some(v) = self.vehicles.get_mut(&name) {
                    v.up = false;
                    let why = if v.ended { "gone (its run ended)" } else { "gone (link lost)" };
                    events.push(Event::Note(format!("{name} is {why}")));
                    // Its files are closed until it is back (a gone vehicle holds no descriptor).
                    if let Some(r) = v.recording.take() {
                        events.push(Event::Note(format!(
                            "{name}: its recording {} is closed until it is back",
                            r.dir().display()
                        )));
                        v.suspended = Some(r.dir().to_path_buf());
                    }
                }
                Ok(())
            }
            Heard::Sample { name, message } => self.sample(shore, name, &message, events),
            Heard::Unreadable { name, topic, why } => {
                // Names come from the network: the warnings remembered are bounded too.
                if self.warned.len() < 4 * self.max_vehicles && self.warned.insert((name.clone(), topic)) {
                    events.push(Event::Warning(format!(
                        "{name}: a {} sample is not the message this watcher reads ({why}); is the vehicle running another version of diversign? Such samples are skipped (counted as lost)",
                        topic.name()
                    )));
                }
                Ok(())
            }
        }
    }

    fn up(&mut self, shore: &dyn Shore, name: String, events: &mut Vec<Event>) -> Result<(), ZenohError> {
        let info = shore.info(&name);
        let v = self.vehicles.entry(name.clone()).or_insert_with(|| Vehicle::new(&name));
        let run = run_id(info.as_ref());
        // The same run heard again (a router came back), or samples heard before the token.
        let same = v.run.is_none() || run.is_none() || v.run == run;
        let continuing = !v.ended && same && (v.frames > 0 || v.recording.is_some() || v.suspended.is_some());
        v.up = true;
        v.seen_up = true;
        let what = if continuing { "back" } else { "up" };
        events
            .push(Event::Note(format!("{name} is {what}{}", info.as_ref().map(summary).unwrap_or_default())));
        if !continuing {
            let last = v.close_recording();
            if let Some(d) = last {
                events.push(Event::Note(format!(
                    "{name}: a new run; the last one's recording {} ends cut",
                    d.display()
                )));
            }
            v.new_run();
            v.run = None;
        }
        resume_recording(v, events)?;
        if v.run.is_none() {
            v.run = run;
        }
        begin_recording(self.record.as_deref(), v, info, events)?;
        if let Some(body) = self.control.as_ref().filter(|_| !continuing) {
            shore.control(&name, body)?;
            self.control_sent = true;
            events.push(Event::Note(format!("sent {name} the control {body}")));
        }
        Ok(())
    }

    fn sample(
        &mut self,
        shore: &dyn Shore,
        name: String,
        message: &Message,
        events: &mut Vec<Event>,
    ) -> Result<(), ZenohError> {
        if !self.admit(&name, events) {
            return Ok(());
        }
        let record = self.record.as_deref();
        let v = self.vehicles.entry(name.clone()).or_insert_with(|| Vehicle::new(&name));
        let is_end = matches!(message, Message::End(_));
        if !v.ended {
            // Samples of a run whose recording was closed while it was gone.
            resume_recording(v, events)?;
        }
        if v.ended && !is_end {
            // A new run under the same name, heard before its token.
            v.new_run();
            adopt_run(shore, record, v, events)?;
        }
        if record.is_some()
            && v.recording.is_none()
            && v.suspended.is_none()
            && !v.ended
            && v.frames == 0
            && v.commands == 0
        {
            // Samples before the token: the run's configuration is asked for now.
            adopt_run(shore, record, v, events)?;
        }
        let recorded = v.recording.as_ref().map(|r| r.dir().display().to_string());
        let was_interleaved = v.interleaved;
        let heard = v.hear(message).map_err(|error| ZenohError::Record {
            name: name.clone(),
            dir: recorded.clone().unwrap_or_default(),
            error,
        })?;
        if v.interleaved && !was_interleaved {
            events.push(Event::Warning(format!(
                "{name}'s frames went back in time: two runs publish under that name; its recording mixes them (give each run its own --name)"
            )));
        }
        if let Some(c) = heard {
            events.push(Event::Command { name: name.clone(), command: c.clone() });
        }
        match message {
            Message::ControlResult(answer) => {
                events.push(Event::ControlAnswer { name, answer: answer.clone() });
                self.control_answer = Some(answer.clone());
            }
            Message::End(e) => {
                let into = recorded.map(|d| format!("; recorded into {d}")).unwrap_or_default();
                events.push(Event::Note(format!("{name} ended: {}{into}", e.reason)));
                let missing = v.missing(e);
                if missing > 0 {
                    events.push(Event::Warning(format!(
                        "{name}: {missing} of its {} frames were not heard (joined late or a link was down); the recording is partial and says so in end.json",
                        e.frames
                    )));
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Every vehicle has ended or gone (and at least one was heard).
    pub fn all_gone(&self) -> bool {
        !self.vehicles.is_empty() && self.vehicles.values().all(|v| v.ended || !v.up)
    }

    /// The watch ends: recordings of runs still going are closed, and said so.
    pub fn finish(&mut self, events: &mut Vec<Event>) {
        for v in self.vehicles.values_mut() {
            if let Some(d) = v.close_recording() {
                events.push(Event::Note(format!(
                    "{} stopped recording into {} before the run ended",
                    v.name,
                    d.display()
                )));
            }
        }
    }

    /// What became of the control: `Err` (why) unless it was sent and applied.
    pub fn control_verdict(&self, name: &str) -> Result<(), String> {
        let Some(c) = &self.control else { return Ok(()) };
        match (&self.control_sent, &self.control_answer) {
            (false, _) => Err(format!("--control {c}: {name} never appeared; the control was not sent")),
            (true, None) => Err(format!("--control {c}: sent to {name}, but no answer came back")),
            (true, Some(v)) if v["ok"] != true => Err(format!(
                "--control {c}: {name} refused it: {}",
                v["error"].as_str().unwrap_or("no reason given")
            )),
            _ => Ok(()),
        }
    }
}

/// Takes the vehicle's current run as its own: asks its `info`, keeps the run id, and starts
/// recording it (with a recording folder).
fn adopt_run(
    shore: &dyn Shore,
    record: Option<&Path>,
    v: &mut Vehicle,
    events: &mut Vec<Event>,
) -> Result<(), ZenohError> {
    let info = shore.info(&v.name);
    v.run = run_id(info.as_ref());
    begin_recording(record, v, info, events)
}

/// A recording of `v` in `dir` failed.
fn record_error(v: &Vehicle, dir: &Path, error: std::io::Error) -> ZenohError {
    ZenohError::Record { name: v.name.clone(), dir: dir.display().to_string(), error }
}

/// Opens again the recording of `v` closed while it was gone.
fn resume_recording(v: &mut Vehicle, events: &mut Vec<Event>) -> Result<(), ZenohError> {
    let Some(dir) = v.suspended.take() else { return Ok(()) };
    let r = diversign_media::Recorder::reopen(&dir).map_err(|e| record_error(v, &dir, e))?;
    events.push(Event::Note(format!("recording {} into {} again", v.name, dir.display())));
    v.recording = Some(r);
    Ok(())
}

fn begin_recording(
    record: Option<&Path>,
    v: &mut Vehicle,
    info: Option<Value>,
    events: &mut Vec<Event>,
) -> Result<(), ZenohError> {
    let Some(root) = record else { return Ok(()) };
    if v.recording.is_some() {
        return Ok(());
    }
    let dir = free_dir(root, &v.name);
    // The vehicle's description as it came (see [`Shore::info`]), with who recorded it.
    let mut config = info.unwrap_or_else(|| serde_json::json!({"name": v.name}));
    if let Value::Object(m) = &mut config {
        m.insert("recorded_by".into(), "diversign watch".into());
    }
    let r = diversign_media::Recorder::create(&dir, &config).map_err(|e| record_error(v, &dir, e))?;
    events.push(Event::Note(format!("recording {} into {}", v.name, dir.display())));
    v.recording = Some(r);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use diversign_pipeline::wire::{HandSample, LogicState};
    use serde_json::json;

    fn msg(topic: &str, v: serde_json::Value) -> Message {
        let t = topic.parse().unwrap_or_else(|e| panic!("{e}"));
        Message::parse(t, v.to_string().as_bytes()).unwrap_or_else(|e| panic!("{topic}: {e}"))
    }

    #[test]
    fn a_vehicle_records_what_it_hears_in_the_recording_schema_and_says_so() {
        let root = std::env::temp_dir().join(format!("diversign-shore-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let dir = free_dir(&root, "rov");
        assert_eq!(dir, root.join("rov"));
        let mut v = Vehicle::new("rov");
        v.up = true;
        v.recording = Some(
            diversign_media::Recorder::create(&dir, &json!({"name": "rov"}))
                .unwrap_or_else(|e| panic!("{e}")),
        );
        assert_eq!(free_dir(&root, "rov"), root.join("rov-2"));
        for (i, l) in ["Hold", "Hold", "Surfacing"].iter().enumerate() {
            let s = msg(
                "recognition",
                json!({"t": i as f64 / 10.0, "frame": i + 5, "label": l, "distance": 0.3, "gate": 0.7, "hands": [{"box": [0, 0, 9, 9]}]}),
            );
            assert!(v.hear(&s).unwrap_or_else(|e| panic!("{e}")).is_none());
        }
        let state = msg(
            "state",
            json!({"t": 0.1, "phase": "authorised", "holding": true, "auth_deadline": 5.1, "deadline_s": 5.1}),
        );
        v.hear(&state).unwrap_or_else(|e| panic!("{e}"));
        let vehicle = msg(
            "vehicle",
            json!({"t": 0.15, "setpoint": {"surge": 0.0, "sway": 0.0, "heave": 0.0, "yaw": 0.0}, "pose": null, "status": {"kind": "sim", "mode": "ALT_HOLD", "control": "diver"}}),
        );
        v.hear(&vehicle).unwrap_or_else(|e| panic!("{e}"));
        let c = msg("command", json!({"t": 0.2, "command": "ascend", "session": null, "sent": true}));
        assert_eq!(v.hear(&c).unwrap_or_else(|e| panic!("{e}")).map(|c| c.command.as_str()), Some("ascend"));
        let line = v.status();
        assert!(
            line.contains("authorised until 5.1 s")
                && line.contains("last ascend at 0.2 s")
                && line.contains(", 1 hand,"),
            "{line}"
        );
        assert!(line.contains("10.0 fps") && line.contains("ALT_HOLD"), "{line}");
        let end = msg("end", json!({"t": 0.3, "reason": "end of the source", "frames": 9, "commands": 1}));
        v.hear(&end).unwrap_or_else(|e| panic!("{e}"));
        assert!(v.ended && v.recording.is_none());
        // Every file reads back as the run's own recording would.
        let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap_or_default();
        let recs: Vec<Recognition> = read("recognitions.jsonl")
            .lines()
            .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
            .collect();
        assert_eq!(recs.iter().map(|r| r.frame).collect::<Vec<_>>(), [5, 6, 7]);
        assert_eq!(recs[0].hands, vec![HandSample::boxed([0.0, 0.0, 9.0, 9.0])]);
        let states: Vec<StateRecord> = read("states.jsonl")
            .lines()
            .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
            .collect();
        assert_eq!(states.len(), 1, "a state line once both the state and the vehicle were heard");
        assert_eq!(
            states[0].state,
            LogicState {
                phase: diversign_pipeline::wire::PhaseName::Authorised,
                holding: true,
                auth_deadline: Some(5.1),
                ..LogicState::default()
            }
        );
        assert_eq!(states[0].t, 0.15);
        let cmds: Vec<CommandRecord> = read("commands.jsonl")
            .lines()
            .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
            .collect();
        assert_eq!(cmds.len(), 1);
        let end: serde_json::Value =
            serde_json::from_str(&read("end.json")).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(end["heard_by_watch"], json!({"frames": 3, "first_frame": 5, "missing": 6}));
        assert_eq!(end["reason"], "end of the source");
        let _ = std::fs::remove_dir_all(&root);
    }

    /// A stand-in for the watcher: answers `info` with a run id that tests change.
    struct FakeShore {
        run: std::cell::RefCell<&'static str>,
        sent: std::cell::RefCell<Vec<(String, Value)>>,
    }

    impl Shore for FakeShore {
        fn info(&self, _: &str) -> Option<Value> {
            Some(json!({"source": "cam", "condition": "formed", "vehicle": "sim", "run": *self.run.borrow()}))
        }
        fn control(&self, name: &str, body: &Value) -> Result<(), ZenohError> {
            self.sent.borrow_mut().push((name.to_string(), body.clone()));
            Ok(())
        }
    }

    #[test]
    fn names_from_the_network_are_bounded_and_a_gone_vehicle_holds_no_open_file() {
        let root = std::env::temp_dir().join(format!("diversign-fleet-bound-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let shore = FakeShore { run: "a".into(), sent: Default::default() };
        let mut fleet = Fleet::new(Some(root.clone()), None).with_max_vehicles(2);
        let mut ev = Vec::new();
        let mut hear =
            |fleet: &mut Fleet, h: Heard| fleet.hear(&shore, h, &mut ev).unwrap_or_else(|e| panic!("{e}"));
        let frame = |name: &str, t: f64| Heard::Sample {
            name: name.into(),
            message: Box::new(msg(
                "recognition",
                json!({"t": t, "frame": (t * 10.0) as u64, "label": "NONE"}),
            )),
        };
        for n in ["rov", "s1", "s2", "s3"] {
            hear(&mut fleet, Heard::Up(n.into()));
            hear(&mut fleet, frame(n, 0.0));
        }
        assert_eq!(fleet.vehicles.keys().collect::<Vec<_>>(), ["rov", "s1"]);
        assert_eq!(fleet.refused, 4, "s2 and s3, up and one sample each");
        // s1 goes: its files are closed; a new name takes its place (it is gone, not recording).
        hear(&mut fleet, Heard::Down("s1".into()));
        assert!(fleet.vehicles["s1"].recording.is_none() && fleet.vehicles["s1"].suspended.is_some());
        hear(&mut fleet, Heard::Up("s4".into()));
        assert_eq!(fleet.vehicles.keys().collect::<Vec<_>>(), ["rov", "s4"]);
        // The real vehicle is gone for a while and back: the same recording goes on, appended.
        hear(&mut fleet, Heard::Down("rov".into()));
        assert!(fleet.vehicles["rov"].recording.is_none());
        hear(&mut fleet, frame("rov", 0.1));
        hear(&mut fleet, Heard::Up("rov".into()));
        hear(&mut fleet, frame("rov", 0.2));
        assert!(fleet.vehicles["rov"].recording.is_some());
        let lines = std::fs::read_to_string(root.join("rov/recognitions.jsonl")).unwrap_or_default();
        assert_eq!(lines.lines().count(), 3, "{lines}");
        let warnings: Vec<&Event> = ev.iter().filter(|e| matches!(e, Event::Warning(_))).collect();
        assert_eq!(
            warnings,
            [&Event::Warning(
                "2 vehicles are followed, the most this watcher follows at once: s2 and any other new name are not (raise --max-vehicles)".into()
            )]
        );
        assert!(
            ev.contains(&Event::Note(format!(
                "s1: forgotten for s4; its recording {} ends cut",
                root.join("s1").display()
            ))),
            "{ev:#?}"
        );
        // A name that only sends samples (no token: never reported gone) is forgotten before the
        // real vehicle whose link blinked; the real one, back, is followed still.
        let mut fleet = Fleet::new(Some(root.join("b")), None).with_max_vehicles(2);
        let mut ev = Vec::new();
        let mut hear =
            |fleet: &mut Fleet, h: Heard| fleet.hear(&shore, h, &mut ev).unwrap_or_else(|e| panic!("{e}"));
        hear(&mut fleet, Heard::Up("rov".into()));
        hear(&mut fleet, frame("x", 0.0));
        hear(&mut fleet, Heard::Down("rov".into()));
        hear(&mut fleet, Heard::Up("y".into()));
        assert_eq!(fleet.vehicles.keys().collect::<Vec<_>>(), ["rov", "y"]);
        hear(&mut fleet, Heard::Up("rov".into()));
        assert!(fleet.vehicles["rov"].up && fleet.vehicles["rov"].recording.is_some());
        // x again, with both followed up: refused, and warned about (it was followed once);
        // z after it: not warned again.
        hear(&mut fleet, frame("x", 0.1));
        hear(&mut fleet, frame("z", 0.1));
        let warned: Vec<&Event> = ev.iter().filter(|e| matches!(e, Event::Warning(_))).collect();
        assert_eq!(warned.len(), 1, "{warned:?}");
        assert!(matches!(warned[0], Event::Warning(w) if w.contains(": x and any other")), "{warned:?}");
    }

    #[test]
    fn the_fleet_tells_a_run_heard_again_from_a_new_run_and_records_each() {
        let root = std::env::temp_dir().join(format!("diversign-fleet-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let shore = FakeShore { run: "a".into(), sent: Default::default() };
        let mut fleet = Fleet::new(Some(root.clone()), Some(json!({"paused": true})));
        let mut ev = Vec::new();
        let frame = |t: f64| Heard::Sample {
            name: "rov".into(),
            message: Box::new(msg(
                "recognition",
                json!({"t": t, "frame": (t * 10.0) as u64, "label": "NONE"}),
            )),
        };
        fleet.hear(&shore, Heard::Up("rov".into()), &mut ev).unwrap_or_else(|e| panic!("{e}"));
        fleet.hear(&shore, frame(0.0), &mut ev).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(shore.sent.borrow().len(), 1, "the control goes once the vehicle is up");
        // The router restarts: the same run is heard again, and goes on into the same recording.
        fleet.hear(&shore, Heard::Down("rov".into()), &mut ev).unwrap_or_else(|e| panic!("{e}"));
        fleet.hear(&shore, Heard::Up("rov".into()), &mut ev).unwrap_or_else(|e| panic!("{e}"));
        fleet.hear(&shore, frame(0.1), &mut ev).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(shore.sent.borrow().len(), 1, "not sent again to the same run");
        // A new run under the same name: a new recording, the old one said to end cut.
        *shore.run.borrow_mut() = "b";
        fleet.hear(&shore, Heard::Up("rov".into()), &mut ev).unwrap_or_else(|e| panic!("{e}"));
        fleet.hear(&shore, frame(0.0), &mut ev).unwrap_or_else(|e| panic!("{e}"));
        let end = msg("end", json!({"t": 0.0, "reason": "end of the source", "frames": 1, "commands": 0}));
        fleet
            .hear(&shore, Heard::Sample { name: "rov".into(), message: Box::new(end) }, &mut ev)
            .unwrap_or_else(|e| panic!("{e}"));
        let notes: Vec<String> = ev
            .iter()
            .filter_map(|e| match e {
                Event::Note(n) => Some(n.clone()),
                _ => None,
            })
            .collect();
        let rov2 = root.join("rov-2").display().to_string();
        let rov = root.join("rov").display().to_string();
        assert_eq!(
            notes,
            [
                "rov is up (cam → formed → sim)".to_string(),
                format!("recording rov into {rov}"),
                "sent rov the control {\"paused\":true}".to_string(),
                "rov is gone (link lost)".to_string(),
                format!("rov: its recording {rov} is closed until it is back"),
                "rov is back (cam → formed → sim)".to_string(),
                format!("recording rov into {rov} again"),
                "rov is up (cam → formed → sim)".to_string(),
                format!("rov: a new run; the last one's recording {rov} ends cut"),
                format!("recording rov into {rov2}"),
                "sent rov the control {\"paused\":true}".to_string(),
                format!("rov ended: end of the source; recorded into {rov2}"),
            ]
        );
        assert_eq!(shore.sent.borrow().len(), 2, "a new run is sent the control too");
        // A vehicle of another version: its unreadable samples are said once per topic.
        let old = || Heard::Unreadable {
            name: "old".into(),
            topic: Topic::Recognition,
            why: "missing field `frame`".into(),
        };
        let mut warn = Vec::new();
        fleet.hear(&shore, old(), &mut warn).unwrap_or_else(|e| panic!("{e}"));
        fleet.hear(&shore, old(), &mut warn).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            warn,
            [Event::Warning("old: a recognition sample is not the message this watcher reads (missing field `frame`); is the vehicle running another version of diversign? Such samples are skipped (counted as lost)".into())]
        );
        assert!(fleet.all_gone());
        let lines = |d: &str| {
            std::fs::read_to_string(root.join(d).join("recognitions.jsonl"))
                .unwrap_or_default()
                .lines()
                .count()
        };
        assert_eq!((lines("rov"), lines("rov-2")), (2, 1));
        assert!(root.join("rov-2/end.json").is_file() && !root.join("rov/end.json").exists());
        assert_eq!(
            fleet.control_verdict("rov"),
            Err("--control {\"paused\":true}: sent to rov, but no answer came back".into())
        );
        let _ = std::fs::remove_dir_all(&root);
    }
}
