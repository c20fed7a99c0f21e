//! Command sinks behind one trait: `log` (JSONL to a file or stdout), `sim` (the simulator) and
//! `mavlink:<connection>` (ArduSub). Each holds a [`Helm`] that turns commands into setpoints,
//! says what became of each command ([`Delivery`]) and who has control ([`Control`]).

use crate::control::Control;
use crate::helm::{Helm, Profile, Setpoint};
use crate::mavlink::Severity;
use crate::mavlink::{MavlinkConfig, MavlinkVehicle, RequestState, VehicleError};
use crate::sim::{Diver, SimConfig, Simulator};
use crate::ArduMode;
use diversign_core::{Command, Timestamp};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::collections::VecDeque;
use std::io::Write;
use std::path::PathBuf;

/// Which sink a run drives, parsed once from `--vehicle`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum VehicleSpec {
    /// The simulator.
    Sim,
    /// JSONL of commands and setpoints, to stdout (`None`) or appended to a file.
    Log(Option<PathBuf>),
    /// ArduSub over MAVLink (`udpout:HOST:PORT`, …).
    Mavlink(String),
}

impl std::str::FromStr for VehicleSpec {
    type Err = VehicleError;

    /// `sim`, `log`, `log:FILE` or `mavlink:CONNECTION` (the connection checked here).
    fn from_str(spec: &str) -> Result<VehicleSpec, VehicleError> {
        match spec.split_once(':') {
            None if spec == "sim" => Ok(VehicleSpec::Sim),
            None if spec == "log" => Ok(VehicleSpec::Log(None)),
            Some(("log", file)) if !file.is_empty() => Ok(VehicleSpec::Log(Some(PathBuf::from(file)))),
            Some(("mavlink", conn)) if crate::mavlink::valid_address(conn) => {
                Ok(VehicleSpec::Mavlink(conn.to_string()))
            }
            Some(("mavlink", conn)) => Err(VehicleError::Address(shorten(conn))),
            _ => Err(VehicleError::Sink(format!("{:?}", shorten(spec)))),
        }
    }
}

impl std::fmt::Display for VehicleSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            VehicleSpec::Sim => write!(f, "sim"),
            VehicleSpec::Log(None) => write!(f, "log"),
            VehicleSpec::Log(Some(p)) => write!(f, "log:{}", p.display()),
            VehicleSpec::Mavlink(c) => write!(f, "mavlink:{c}"),
        }
    }
}

fn shorten(s: &str) -> String {
    diversign_core::text::shorten(s, diversign_core::text::SHOWN)
}

/// What became of a command.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Delivery {
    /// Gone to the vehicle (sticks in MANUAL_CONTROL: MAVLink has no answer for those), or to the
    /// simulator or the log.
    Sent,
    /// A mode request on its way, no answer yet.
    Pending,
    /// The vehicle acknowledged it (COMMAND_ACK accepted).
    Acknowledged,
    /// The vehicle refused it (COMMAND_ACK said no).
    Refused,
    /// No answer came after every attempt.
    NotHeard,
    /// Not sent: diversign did not have control, the link was down or the vehicle disarmed (or
    /// gesture control was paused).
    Withheld,
}

impl Delivery {
    /// The name as recorded (`sent`, `acknowledged`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            Delivery::Sent => "sent",
            Delivery::Pending => "pending",
            Delivery::Acknowledged => "acknowledged",
            Delivery::Refused => "refused",
            Delivery::NotHeard => "not_heard",
            Delivery::Withheld => "withheld",
        }
    }
}

/// A command and what became of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CommandDelivery {
    /// When it was issued, seconds on the run's clock.
    pub t: f64,
    /// The command.
    pub command: Cow<'static, str>,
    /// What became of it.
    pub delivery: Delivery,
    /// Why, when withheld or refused.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
}

/// What a sink did when the run stopped or gesture control was paused: the setpoint now in force,
/// and what became of the stop's hold on the wire (`withheld`, with why, when the vehicle was
/// not diversign's to command).
#[derive(Clone, Debug, PartialEq)]
pub struct Stopped {
    /// The setpoint in force (neutral).
    pub setpoint: Setpoint,
    /// What became of the hold.
    pub delivery: Delivery,
    /// Why, when withheld.
    pub why: Option<String>,
}

impl Stopped {
    /// A hold that went out (the simulator, the log).
    pub fn sent(setpoint: Setpoint) -> Stopped {
        Stopped { setpoint, delivery: Delivery::Sent, why: None }
    }
}

/// Commands whose delivery a status lists (the newest).
pub const DELIVERIES_KEPT: usize = 8;

/// Which sink a status is of.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SinkKind {
    /// The simulator (the default sink).
    #[default]
    Sim,
    /// A log of setpoints.
    Log,
    /// A MAVLink vehicle (ArduSub).
    Mavlink,
}

/// What a sink can say about the vehicle, for a console, a publisher and the recording.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct VehicleStatus {
    /// `sim`, `log` or `mavlink`.
    pub kind: SinkKind,
    /// The flight mode diversign asks for (`ALT_HOLD`, `POSHOLD`, `SURFACE`).
    pub mode: ArduMode,
    /// Who may move the vehicle: `diver` (diversign), `pilot` (took over), `released`.
    pub control: Control,
    /// Why control is where it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub control_why: Option<String>,
    /// MAVLink: released after commanding, diversign keeps the vehicle at station with neutral
    /// sticks until the pilot's joystick is heard.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub keeping_station: Option<bool>,
    /// MAVLink: the vehicle was heard within the link timeout.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub heard: Option<bool>,
    /// MAVLink: seconds since the vehicle's last heartbeat.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub heartbeat_age_s: Option<f64>,
    /// MAVLink: it reports itself armed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub armed: Option<bool>,
    /// MAVLink: the mode it reports.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reported_mode: Option<String>,
    /// MAVLink: the last mode request, and its answer.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode_request: Option<crate::mavlink::ModeRequest>,
    /// MAVLink: the last MANUAL_CONTROL sticks sent `[x, y, z, r]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sticks: Option<[i16; 4]>,
    /// MAVLink: another station's joystick was last heard this many seconds ago (`from`: its
    /// system/component id).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub other_joystick_s: Option<f64>,
    /// MAVLink: that station, `system/component`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub other_joystick_from: Option<String>,
    /// MAVLink: depth from the autopilot's telemetry, m (down positive).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub depth_m: Option<f32>,
    /// MAVLink: heading from the autopilot's telemetry, degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub heading_deg: Option<i16>,
    /// MAVLink: battery voltage, V.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub battery_v: Option<f32>,
    /// MAVLink: battery charge remaining, % (when the autopilot knows).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub battery_pct: Option<i8>,
    /// MAVLink: why motion is refused right now.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refused: Option<String>,
    /// What needs the operator's eyes now: the asked and reported modes disagree, the link is
    /// lost, a mode request was refused or not answered.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub alarms: Vec<String>,
    /// The newest commands and what became of them.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub deliveries: Vec<CommandDelivery>,
}

/// The newest command deliveries of a sink.
#[derive(Default)]
struct Deliveries {
    list: VecDeque<CommandDelivery>,
}

impl Deliveries {
    fn push(
        &mut self,
        t: Timestamp,
        c: Command,
        delivery: Delivery,
        why: Option<String>,
    ) -> (Delivery, Option<String>) {
        if self.list.len() == DELIVERIES_KEPT {
            self.list.pop_front();
        }
        self.list.push_back(CommandDelivery {
            t: t.secs(),
            command: c.as_str().into(),
            delivery,
            why: why.clone(),
        });
        (delivery, why)
    }

    fn list(&self) -> Vec<CommandDelivery> {
        self.list.iter().cloned().collect()
    }
}

/// Where commands go.
pub trait CommandSink: Send {
    /// A command issued at `t`, and what became of it so far, with why when withheld (a mode
    /// request resolves later: see [`VehicleStatus::deliveries`]).
    fn command(&mut self, t: Timestamp, c: Command) -> Result<(Delivery, Option<String>), VehicleError>;
    /// Time passes to `t` (`dt` seconds since the last update); `error` is the diver's normalised
    /// image error when seen. Returns the setpoint now in force.
    fn update(&mut self, t: Timestamp, error: Option<[f32; 2]>, dt: f32) -> Result<Setpoint, VehicleError>;
    /// One line saying what this sink is and its state.
    fn describe(&self) -> String;
    /// The vehicle's pose `[north m, east m, depth m, heading rad]`, when the sink knows it.
    fn pose(&self) -> Option<[f32; 4]> {
        None
    }
    /// The vehicle's status (mode asked for, and what a real vehicle reports).
    fn status(&self) -> VehicleStatus;
    /// The run ends at `t` (`why`: a signal, the end of the source…): the vehicle holds station
    /// with neutral sticks, and a vehicle shared with a pilot is released. Returns that setpoint
    /// and what became of the hold.
    fn stop(&mut self, t: Timestamp, why: &str) -> Result<Stopped, VehicleError> {
        let _ = why;
        let (delivery, why) = self.command(t, Command::Hold)?;
        Ok(Stopped { setpoint: self.update(t, None, 0.0)?, delivery, why })
    }
    /// The operator pauses gesture control at `t`: as [`stop`](Self::stop), and a MAVLink
    /// `--take-control` still waiting to be granted is dropped.
    fn pause(&mut self, t: Timestamp) -> Result<Stopped, VehicleError> {
        self.stop(t, "gesture control paused")
    }
    /// The operator (`by`: who, e.g. `the operator (console)`) gives the diver control. Refused,
    /// with why, when the vehicle is not heard or a pilot's joystick is forwarding. (The simulator
    /// and the log have no pilot: always given.)
    fn take_control(&mut self, by: &str) -> Result<(), String> {
        let _ = by;
        Ok(())
    }
    /// Who has control now.
    fn control(&self) -> (Control, String) {
        (Control::Diver, String::new())
    }
}

/// JSONL of commands and setpoint changes.
pub struct LogSink {
    helm: Helm,
    out: Box<dyn Write + Send>,
    last: Option<Setpoint>,
}

impl LogSink {
    /// Logs to `out`.
    pub fn new(out: Box<dyn Write + Send>, profile: Profile) -> Self {
        LogSink { helm: Helm::new(profile), out, last: None }
    }
}

fn io(e: std::io::Error) -> VehicleError {
    VehicleError::Log { file: "output".into(), msg: e.to_string() }
}

/// How a sink is opened.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SinkOptions {
    /// A MAVLink vehicle is the diver's from the start (else it waits for the operator).
    pub take_control: bool,
    /// `log:FILE` may append to a file that exists (else only a new file is written).
    pub force: bool,
}

impl CommandSink for LogSink {
    fn command(&mut self, t: Timestamp, c: Command) -> Result<(Delivery, Option<String>), VehicleError> {
        self.helm.command(t, c);
        let line = serde_json::json!({"t": t.secs(), "command": c.as_str(), "mode": self.helm.mode().name()});
        writeln!(self.out, "{line}").and_then(|_| self.out.flush()).map_err(io)?;
        Ok((Delivery::Sent, None))
    }

    fn update(&mut self, t: Timestamp, error: Option<[f32; 2]>, dt: f32) -> Result<Setpoint, VehicleError> {
        let sp = self.helm.setpoint(t, error, dt);
        if self.last != Some(sp) {
            let line = serde_json::json!({"t": t.secs(), "setpoint": sp});
            writeln!(self.out, "{line}").and_then(|_| self.out.flush()).map_err(io)?;
            self.last = Some(sp);
        }
        Ok(sp)
    }

    fn describe(&self) -> String {
        format!("log sink, {:?}", self.helm.activity())
    }

    fn status(&self) -> VehicleStatus {
        VehicleStatus {
            kind: SinkKind::Log,
            mode: self.helm.mode(),
            control: Control::Diver,
            ..VehicleStatus::default()
        }
    }

    fn stop(&mut self, t: Timestamp, why: &str) -> Result<Stopped, VehicleError> {
        self.helm.command(t, Command::Hold);
        let sp = self.helm.setpoint(t, None, 0.0);
        let line =
            serde_json::json!({"t": t.secs(), "stop": why, "setpoint": sp, "mode": self.helm.mode().name()});
        writeln!(self.out, "{line}").and_then(|_| self.out.flush()).map_err(io)?;
        self.last = Some(sp);
        Ok(Stopped::sent(sp))
    }
}

/// The simulator, driven by the pilot.
pub struct SimSink {
    helm: Helm,
    /// The simulated vehicle and diver.
    pub sim: Simulator,
}

impl SimSink {
    /// A simulator sink with the diver 3 m ahead at the vehicle's depth.
    pub fn new(profile: Profile, cfg: SimConfig) -> Self {
        let diver = Diver { x: 3.0, y: 0.0, depth: 5.0, vel: [0.0; 3] };
        SimSink { helm: Helm::new(profile), sim: Simulator::new(cfg, 5.0, diver) }
    }
}

impl CommandSink for SimSink {
    fn command(&mut self, t: Timestamp, c: Command) -> Result<(Delivery, Option<String>), VehicleError> {
        self.helm.command(t, c);
        Ok((Delivery::Sent, None))
    }

    fn update(&mut self, t: Timestamp, error: Option<[f32; 2]>, dt: f32) -> Result<Setpoint, VehicleError> {
        // The simulator sees its own diver; an external error (from real perception) wins.
        let e = error.or_else(|| self.sim.diver_error());
        let sp = self.helm.setpoint(t, e, dt);
        self.sim.step(sp, dt);
        Ok(sp)
    }

    fn pose(&self) -> Option<[f32; 4]> {
        let s = self.sim.state;
        Some([s.x, s.y, s.depth, s.yaw])
    }

    fn status(&self) -> VehicleStatus {
        VehicleStatus {
            kind: SinkKind::Sim,
            mode: self.helm.mode(),
            control: Control::Diver,
            ..VehicleStatus::default()
        }
    }

    fn describe(&self) -> String {
        let s = self.sim.state;
        format!(
            "simulator: depth {:.2} m, ({:.2}, {:.2}) m, heading {:.1}°",
            s.depth,
            s.x,
            s.y,
            s.yaw.to_degrees()
        )
    }
}

/// ArduSub over MAVLink, shared with the pilot.
pub struct MavlinkSink {
    helm: Helm,
    link: MavlinkVehicle,
    deliveries: Deliveries,
    /// A command of this frame that changed the mode, waiting for the request the next update
    /// makes (its time).
    changed_mode: Option<Timestamp>,
    /// Commands waiting for the answer to their mode request: (time, the request's serial number).
    awaiting: Vec<(Timestamp, u64)>,
    /// The alarms the pilot's ground station was last told of (their kinds: digits left out).
    told_alarms: Vec<String>,
}

/// An alarm's kind: its text without the figures that change from frame to frame.
fn alarm_kind(a: &str) -> String {
    a.chars().filter(|c| !c.is_ascii_digit() && *c != '.').collect()
}

impl MavlinkSink {
    /// A sink on `link`.
    pub fn new(profile: Profile, link: MavlinkVehicle) -> Self {
        MavlinkSink {
            helm: Helm::new(profile),
            link,
            deliveries: Deliveries::default(),
            changed_mode: None,
            awaiting: Vec::new(),
            told_alarms: Vec::new(),
        }
    }

    fn settle(&mut self, t: Timestamp, d: Delivery, why: Option<String>) {
        if let Some(e) =
            self.deliveries.list.iter_mut().rev().find(|e| e.t == t.secs() && e.delivery == Delivery::Pending)
        {
            e.delivery = d;
            e.why = why;
        }
    }

    /// Follows the mode requests into the deliveries of the commands that caused them.
    fn follow(&mut self) {
        if self.awaiting.is_empty() {
            return;
        }
        let Some(r) = self.link.status().mode_request else { return };
        let waiting = std::mem::take(&mut self.awaiting);
        for (t, id) in waiting {
            if id < r.id {
                self.settle(t, Delivery::Withheld, Some("superseded by a later mode request".into()));
                continue;
            }
            let (d, why) = match r.state {
                RequestState::Pending => {
                    self.awaiting.push((t, id));
                    continue;
                }
                RequestState::Acknowledged => (Delivery::Acknowledged, None),
                RequestState::InForce => {
                    (Delivery::Acknowledged, Some("the vehicle already was in that mode".into()))
                }
                RequestState::Refused => (Delivery::Refused, r.answer.clone()),
                RequestState::Unanswered => {
                    (Delivery::NotHeard, Some(format!("no COMMAND_ACK after {} attempts", r.attempts)))
                }
                RequestState::Withheld => {
                    (Delivery::Withheld, Some("control was lost before it went out".into()))
                }
            };
            self.settle(t, d, why);
        }
    }
}

/// Why nothing of diversign's reaches the vehicle now, if nothing does: the control state (unless
/// `keeping_counts` and diversign keeps station), the link, the vehicle disarmed.
fn withheld_why(s: &crate::mavlink::MavlinkStatus, keeping_counts: bool) -> Option<String> {
    if s.control != Control::Diver && !(keeping_counts && s.keeping) {
        Some(format!("control: {} — {}", s.control.as_str(), s.control_why))
    } else if !s.heard {
        Some("the vehicle is not heard".to_string())
    } else if !s.armed {
        Some("the vehicle is disarmed (diversign never arms it)".to_string())
    } else {
        None
    }
}

impl CommandSink for MavlinkSink {
    fn command(&mut self, t: Timestamp, c: Command) -> Result<(Delivery, Option<String>), VehicleError> {
        if let Some(why) = withheld_why(&self.link.status(), false) {
            // Not applied either: a withheld command must not act later (when the link returns).
            self.link.say(Severity::Warning, &format!("{} withheld: {why}", c.as_str()));
            return Ok(self.deliveries.push(t, c, Delivery::Withheld, Some(why)));
        }
        self.link.say(Severity::Info, &format!("gesture command {}", c.as_str()));
        let before = self.helm.mode();
        self.helm.command(t, c);
        if self.helm.mode() != before {
            // A mode change: the link asks for it on the next update; its answer comes later.
            self.changed_mode = Some(t);
            return Ok(self.deliveries.push(t, c, Delivery::Pending, None));
        }
        Ok(self.deliveries.push(t, c, Delivery::Sent, None))
    }

    fn update(&mut self, t: Timestamp, error: Option<[f32; 2]>, dt: f32) -> Result<Setpoint, VehicleError> {
        let sp = self.helm.setpoint(t, error, dt);
        let made = self.link.set(sp, self.helm.mode());
        if let Some(ct) = self.changed_mode.take() {
            match made {
                Some(id) => self.awaiting.push((ct, id)),
                // The mode ended where it was (two changes in one frame), or control went.
                None => self.settle(ct, Delivery::Sent, Some("no mode change was needed".into())),
            }
        }
        self.follow();
        // A new alarm is told once, as a warning, until it clears.
        let alarms = self.status().alarms;
        let kinds: Vec<String> = alarms.iter().map(|a| alarm_kind(a)).collect();
        for (a, k) in alarms.iter().zip(&kinds) {
            if !self.told_alarms.contains(k) {
                self.link.say(Severity::Warning, a);
            }
        }
        self.told_alarms = kinds;
        Ok(sp)
    }

    fn describe(&self) -> String {
        let s = self.link.status();
        let mode = s.mode.map_or_else(|| "unknown".to_string(), crate::ArduMode::name_of);
        let link = if s.heard {
            format!("heard, {}, mode {mode}", if s.armed { "armed" } else { "disarmed" })
        } else if s.heartbeat_age_s.is_some() {
            "NOT HEARD (link lost)".to_string()
        } else {
            "NOT HEARD (no heartbeat from the vehicle yet)".to_string()
        };
        format!(
            "mavlink: {link}; control {} ({}); {} MANUAL_CONTROL, {} mode requests sent",
            s.control.as_str(),
            s.control_why,
            s.manual_sent,
            s.mode_requests_sent
        )
    }

    fn status(&self) -> VehicleStatus {
        let s = self.link.status();
        let reported = s.mode.map(crate::ArduMode::name_of);
        let mut alarms = Vec::new();
        if !s.heard {
            alarms.push(match s.heartbeat_age_s {
                Some(a) => format!("vehicle not heard for {a:.1} s"),
                None => "vehicle never heard: check the MAVLink endpoint".to_string(),
            });
        }
        // (While the request for the mode is on its way, the vehicle still reports the old one.)
        let asking = s.mode_request.as_ref().is_some_and(|r| r.state == RequestState::Pending);
        if s.control == Control::Diver && s.heard && !asking {
            if let Some(r) = reported.as_deref().filter(|r| *r != self.helm.mode().name()) {
                alarms.push(format!("mode asked {} but the vehicle reports {r}", self.helm.mode()));
            }
        }
        if let Some(r) = &s.mode_request {
            match r.state {
                RequestState::Refused => alarms.push(format!(
                    "the vehicle refused {} ({})",
                    r.mode,
                    r.answer.as_deref().unwrap_or("no reason")
                )),
                RequestState::Unanswered => alarms.push(format!("no answer to the {} request", r.mode)),
                _ => {}
            }
        }
        VehicleStatus {
            kind: SinkKind::Mavlink,
            mode: self.helm.mode(),
            control: s.control,
            control_why: Some(s.control_why.clone()),
            keeping_station: Some(s.keeping),
            heard: Some(s.heard),
            heartbeat_age_s: s.heartbeat_age_s.map(|a| (a * 100.0).round() / 100.0),
            armed: Some(s.armed),
            reported_mode: reported,
            mode_request: s.mode_request.clone(),
            sticks: Some(s.last_sticks),
            other_joystick_s: s.other_joystick.as_ref().map(|(a, _)| (a * 100.0).round() / 100.0),
            other_joystick_from: s.other_joystick.map(|(_, f)| f),
            depth_m: s.depth_m.map(|d| (d * 100.0).round() / 100.0),
            heading_deg: s.heading_deg,
            battery_v: s.battery.map(|b| b.0),
            battery_pct: s.battery.map(|b| b.1).filter(|p| *p >= 0),
            refused: s.refused,
            alarms,
            deliveries: self.deliveries.list(),
        }
    }

    fn stop(&mut self, t: Timestamp, why: &str) -> Result<Stopped, VehicleError> {
        // What the wire gets: neutral sticks when diversign commands (or keeps) a vehicle it hears
        // armed; nothing at all when the pilot has it, the link is down or it is disarmed.
        let withheld = withheld_why(&self.link.status(), true);
        self.helm.command(t, Command::Hold);
        let sp = self.helm.setpoint(t, None, 0.0);
        // Released first: the Hold's mode is then only remembered, not asked for.
        self.link.release_control(why);
        self.link.set(sp, self.helm.mode());
        Ok(match withheld {
            Some(why) => Stopped { setpoint: sp, delivery: Delivery::Withheld, why: Some(why) },
            None => Stopped::sent(sp),
        })
    }

    fn pause(&mut self, t: Timestamp) -> Result<Stopped, VehicleError> {
        self.link.cancel_take();
        self.stop(t, "gesture control paused")
    }

    fn take_control(&mut self, by: &str) -> Result<(), String> {
        self.link.take_control(by)
    }

    fn control(&self) -> (Control, String) {
        let s = self.link.status();
        (s.control, s.control_why)
    }
}

/// Opens the sink `spec` names.
pub fn open_sink(
    spec: &VehicleSpec,
    profile: Profile,
    opts: SinkOptions,
) -> Result<Box<dyn CommandSink>, VehicleError> {
    Ok(match spec {
        VehicleSpec::Log(None) => Box::new(LogSink::new(Box::new(std::io::stdout()), profile)),
        VehicleSpec::Sim => Box::new(SimSink::new(profile, SimConfig::default())),
        VehicleSpec::Log(Some(file)) => {
            let shown = file.display().to_string();
            if file.is_dir() {
                return Err(VehicleError::Log { file: shown, msg: "is a folder: name a file".into() });
            }
            if file.is_file() && !opts.force {
                return Err(VehicleError::Log {
                    file: shown,
                    msg: "exists, and diversign does not add to a file it did not create: name a new \
                          file, or pass --force to append to it"
                        .into(),
                });
            }
            let f = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(file)
                .map_err(|err| VehicleError::Log { file: shown, msg: err.to_string() })?;
            Box::new(LogSink::new(Box::new(f), profile))
        }
        VehicleSpec::Mavlink(conn) => Box::new(MavlinkSink::new(
            profile,
            MavlinkVehicle::connect(
                conn,
                MavlinkConfig { take_control: opts.take_control, ..MavlinkConfig::default() },
            )?,
        )),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinks_open_from_their_specs() {
        let dir = std::env::temp_dir().join(format!("diversign-sink-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("cmds.jsonl");
        let spec = |s: &str| s.parse::<VehicleSpec>().unwrap();
        let mut log =
            open_sink(&spec(&format!("log:{}", f.display())), Profile::default(), SinkOptions::default())
                .unwrap();
        log.command(Timestamp(0), Command::Descend).unwrap();
        assert!(log.update(Timestamp(100_000), None, 0.1).unwrap().heave < 0.0);
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(text.lines().next().unwrap().contains(r#""command":"descend""#), "{text}");
        let mut sim = open_sink(&spec("sim"), Profile::default(), SinkOptions::default()).unwrap();
        let e = open_sink(&spec(&format!("log:{}", f.display())), Profile::default(), SinkOptions::default())
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("exists") && e.contains("--force") && !e.contains("MAVLink"), "{e}");
        sim.command(Timestamp(0), Command::Ascend).unwrap();
        for k in 1..40 {
            sim.update(Timestamp(k * 100_000), None, 0.1).unwrap();
        }
        assert!(sim.describe().starts_with("simulator: depth 4."), "{}", sim.describe());
        assert_eq!(spec("sim").to_string(), "sim");
        assert_eq!(
            spec("mavlink:udpout:127.0.0.1:14550"),
            VehicleSpec::Mavlink("udpout:127.0.0.1:14550".into())
        );
        for bad in ["radio", "log:", "mavlink:nonsense", ""] {
            assert!(bad.parse::<VehicleSpec>().is_err(), "{bad}");
        }
    }
}
